"""The observability monitor along the loop: the discounted sliding-window Gramian.

For the observed system ż = A(u(t)) z + b(u(t)), s = C z with the applied input u(t), Brivadis and
Sacchelli's switched design monitors

    G(t) = ∫_{max(0, t − ΔT)}^{t} e^{−γ (t − τ)} Φ(τ, t)' C' C Φ(τ, t) dτ,                   (G1)

Φ(τ, t) the transition matrix of ż = A(u)z from t back to τ: the observability Gramian of the
window [t − ΔT, t], discounted at rate γ and measured at its end (so it bounds what the output on
the window says about z(t)).  With M(t) = A(u(t)) + (γ/2) I and R(t) = Ψ(t − ΔT, t) the damped
transition from t back to t − ΔT, it solves the delay equation of the authors' script

    Ġ = −M' G − G M + C' C − (C R)' (C R)     (for t > ΔT; without the last term before).   (G2)

designkit does not integrate the delay equation: on a step grid t_k = k h with ΔT = m h,

    G(t_{k+1}) = P_k' G(t_k) P_k + g_k − R_{k+1}' g_{k−m} R_{k+1},   R_{k+1} = P_{k−m+1} ⋯ P_k,   (G3)

where P_k = Ψ(t_k, t_{k+1}) and g_k (the Gramian (G1) of the one step [t_k, t_{k+1}]) come from
ODEs over the step alone, Q̇ = −Q M, ġ = −M'g − gM + C'C with Q(t_k) = I, g(t_k) = 0 (no delayed
argument inside a step).  (G3) is (G1) split at t_k and t_{k+1} − ΔT, exactly; the integrator
:func:`designkit.simulation.switched.simulate_switched` implements it.  This module holds the
parameters and the independent quadrature of (G1) the tests compare with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["WindowGramian", "window_gramian_quadrature", "lambda_min"]


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a positive finite number; got {name}={str(value)[:40]!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number; got {name}={value!r}")
    return v


@dataclass(frozen=True)
class WindowGramian:
    """The parameters of the monitor (G1): window length ΔT and discount rate γ.

    Parameters
    ----------
    window : float
        ΔT > 0.
    gamma : float
        γ ≥ 0 (0: no discount).

    Raises
    ------
    ValueError
        If ΔT is not positive and finite or γ is negative or not finite.
    """

    window: float = 1.0
    gamma: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "window", _positive(self.window, "window"))
        g = self.gamma
        if isinstance(g, bool) or not isinstance(g, int | float | np.integer | np.floating) \
                or not math.isfinite(float(g)) or float(g) < 0:
            raise ValueError(f"gamma must be a non-negative finite number; got gamma={str(g)[:40]!r}")
        object.__setattr__(self, "gamma", float(g))

    def to_dict(self) -> dict[str, float]:
        """JSON-ready description: window and gamma."""
        return {"window": self.window, "gamma": self.gamma}


def lambda_min(G: np.ndarray) -> np.ndarray:
    """The smallest eigenvalue of symmetric matrices.

    Parameters
    ----------
    G : (..., n, n) ndarray
        Symmetric matrices.

    Returns
    -------
    ndarray
        Shape (...).
    """
    G = np.asarray(G, float)
    return np.linalg.eigvalsh(0.5 * (G + np.swapaxes(G, -1, -2)))[..., 0]


def window_gramian_quadrature(A_of_t: Callable[[float], np.ndarray], C: np.ndarray, t: float, window: float,
                              gamma: float, n_nodes: int = 4001) -> np.ndarray:
    """(G1) by quadrature: Φ(τ, t) integrated backwards from t, composite Simpson in τ.

    An independent computation of the monitor for tests: Φ(τ, t) solves ∂Φ/∂τ = A(u(τ)) Φ,
    Φ(t, t) = I, integrated from τ = t down to max(0, t − ΔT) by RK4 on the quadrature nodes
    (A_of_t piecewise smooth between nodes).

    Parameters
    ----------
    A_of_t : callable
        τ ↦ A(u(τ)), (n, n).
    C : (p, n) ndarray
        The output matrix.
    t : float
        The window's end.
    window : float
        ΔT.
    gamma : float
        γ.
    n_nodes : int
        Odd number of Simpson nodes.

    Returns
    -------
    ndarray
        G(t), (n, n).
    """
    C = np.atleast_2d(np.asarray(C, float))
    n = C.shape[1]
    a = max(0.0, t - window)
    if t <= a:
        return np.zeros((n, n))
    m = n_nodes if n_nodes % 2 == 1 else n_nodes + 1
    taus = np.linspace(t, a, m)
    h = taus[1] - taus[0]  # negative
    Phi = np.eye(n)
    vals = []
    for k, tau in enumerate(taus):
        CP = C @ Phi
        vals.append(math.exp(-gamma * (t - tau)) * CP.T @ CP)
        if k + 1 < m:
            f = lambda s, P: A_of_t(s) @ P  # noqa: E731
            k1 = f(tau, Phi)
            k2 = f(tau + h / 2, Phi + h / 2 * k1)
            k3 = f(tau + h / 2, Phi + h / 2 * k2)
            k4 = f(tau + h, Phi + h * k3)
            Phi = Phi + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    w = np.ones(m)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return abs(h) / 3.0 * sum(wi * v for wi, v in zip(w, vals, strict=True))
