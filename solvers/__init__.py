"""Solvers behind one interface: ``get(id, **options).solve(grasp, settings, warm_start)``."""

from .base import PROFILES, STATUSES, Result, Solver
from .registry import REGISTRY, UnknownSolver, available, get

__all__ = ["PROFILES", "REGISTRY", "STATUSES", "Result", "Solver", "UnknownSolver",
           "available", "get"]
