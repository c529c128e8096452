"""Built-in problems and problem files.

``drone(u_max)`` is the paper's kinematic drone (1)/(4)/(5); ``rotor()`` Brivadis & Sacchelli's
rotor with an input vector b_u and a singular input inside the range; ``oscillator()`` their oscillator
with the norm output, unobservable at its target; ``load_problem(spec)`` resolves a
``--problem`` argument ("drone" or a TOML file, see :mod:`designkit.problems.toml_problem`).
"""

from designkit.problems.drone import drone
from designkit.problems.oscillator import oscillator
from designkit.problems.registry import load_problem
from designkit.problems.rotor import rotor
from designkit.problems.toml_problem import load_toml_problem

__all__ = ["drone", "load_problem", "load_toml_problem", "oscillator", "rotor"]
