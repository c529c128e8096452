"""Observers of state-affine systems as objects, and the coupled closed loop (7)."""

from typing import Any

from designkit.observers.constant_gain import ClosedLoop, ConstantGainObserver, Observer, validate_alpha
from designkit.observers.gains import observer_error_matrix, paper_gain

__all__ = [
    "Observer",
    "ConstantGainObserver",
    "ClosedLoop",
    "validate_alpha",
    "paper_gain",
    "observer_error_matrix",
    "ObserverDesign",
    "design_observer",
]


def __getattr__(name: str) -> Any:
    """``design_observer`` and ``ObserverDesign`` on first use (PEP 562)."""
    if name in ("design_observer", "ObserverDesign"):
        # lazy: the design imports cvxpy, which the simulator and the CLI's listing do not need
        from designkit.observers import design

        return getattr(design, name)
    raise AttributeError(f"module 'designkit.observers' has no attribute {name!r}")
