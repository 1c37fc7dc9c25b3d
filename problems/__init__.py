"""The grasp model, constraint functions, checker, file format and instances."""

from .grasp import Contact, Equilibrium, Grasp, Hand
from .io import load, save

__all__ = ["Contact", "Equilibrium", "Grasp", "Hand", "load", "save"]
