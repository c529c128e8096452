"""Constant-gain (Luenberger-type) observers (6) for state-affine systems."""

from designkit.observers.gains import observer_error_matrix, paper_gain

__all__ = ["paper_gain", "observer_error_matrix"]
