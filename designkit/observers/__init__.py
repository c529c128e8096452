"""Observers of state-affine systems as objects, and the coupled closed loop (7)."""

from designkit.observers.constant_gain import ClosedLoop, ConstantGainObserver, Observer, validate_alpha
from designkit.observers.design import ObserverDesign, design_observer
from designkit.observers.gains import observer_error_matrix, paper_gain
from designkit.observers.input_affine import InputAffineObserver
from designkit.observers.kalman import KalmanLikeObserver

__all__ = [
    "Observer",
    "ConstantGainObserver",
    "ClosedLoop",
    "validate_alpha",
    "paper_gain",
    "observer_error_matrix",
    "ObserverDesign",
    "design_observer",
    "KalmanLikeObserver",
    "InputAffineObserver",
]

