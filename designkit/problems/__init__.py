"""Built-in problems.  ``drone(u_max)`` is the paper's kinematic drone (1)/(4)/(5)."""

from designkit.problems.drone import drone
from designkit.problems.registry import load_problem

__all__ = ["drone", "load_problem"]
