"""The grasp model, constraint functions, checker, file format and instances."""

from .grasp import Contact, Equilibrium, Grasp, Hand

__all__ = ["Contact", "Equilibrium", "Grasp", "Hand"]
