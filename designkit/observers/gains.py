"""The paper's observer gain and the error dynamics of (6)/(8)."""

from __future__ import annotations

import numpy as np

from designkit.observers.constant_gain import ConstantGainObserver
from designkit.systems import StateAffineSystem

__all__ = ["paper_gain", "observer_error_matrix"]


def paper_gain(system: StateAffineSystem, alpha: float) -> np.ndarray:
    """The gain K = (α I + A') C' of the paper's observer, shape (n, p).

    For the drone (C = e₁', A = 2 e₁₂) this is K' = (α, 2, 0) of Section 2.2, and
    KC = A' + α e₁₁ as used in Section 3.1.  For a single output with A' C' C = A' (as for the
    drone) the symmetric part of A + uB − KC is −α C'C whenever B is skew-symmetric, which is
    identity (10).

    Kept for the callers that hold a bare α; new code takes
    ``ConstantGainObserver.paper(system).at(alpha)`` (this function returns exactly that).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    alpha : float
        α > 0.

    Returns
    -------
    ndarray
        K, shape (n, p), writable copy.

    Raises
    ------
    ValueError
        If α is not positive and finite.
    """
    return np.array(ConstantGainObserver.paper(system).at(alpha))


def observer_error_matrix(system: StateAffineSystem, K: np.ndarray, u: float) -> np.ndarray:
    """M(u) = A + u B − K C, the matrix of the error dynamics ε̇ = M(u) ε of (8).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    K : (n, p) array_like
        The gain (a 1-D array is a column for p = 1).
    u : float
        The frozen input.

    Returns
    -------
    ndarray
        M(u), shape (n, n).

    Raises
    ------
    ValueError
        If ``K`` has the wrong shape or a non-finite entry.
    """
    K = np.asarray(K, dtype=float)
    if K.ndim == 1:
        K = K.reshape(-1, 1)
    if K.shape != (system.n, system.p):
        raise ValueError(f"K must have shape ({system.n}, {system.p}); got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError("K has non-finite entries")
    return system.A + float(u) * system.B - K @ system.C
