"""designkit — dynamic output stabilization of state-affine systems with observability singularities.

The pipeline of the paper "Dynamic output stabilization of control systems: an unobservable
kinematic drone model": symbolic forms (4)–(5), observability analysis, feedback design,
constant-gain observer (6), the coupled closed loop (7), certificates and a report.
"""

from designkit.systems import Problem, StateAffineSystem, SymbolicModel

__version__ = "0.1.0"

__all__ = ["Problem", "StateAffineSystem", "SymbolicModel", "__version__"]
