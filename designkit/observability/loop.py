"""The input u(t) = u(ẑ₂(t), ẑ₃(t)) along a closed-loop trajectory of (7), as data.

:class:`ClosedLoopInput` holds the samples of one trajectory of the coupled system (7) and turns
them into the :class:`~designkit.observability.gramian.InputSignal` that the Gramian along the loop
needs; :func:`z0_from_original_state` maps an original-frame state by (3).  The trajectory itself
is computed above the simulator, by :func:`designkit.analysis.loop_input.closed_loop_input`
(observability sits below simulation in the pipeline, so it never runs the loop itself).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.interpolate import CubicSpline

from designkit.observability.gramian import InputSignal
from designkit.systems import Problem

__all__ = ["ClosedLoopInput", "z0_from_original_state", "PAPER_X0", "PAPER_ZHAT0"]

PAPER_X0 = (3.0, 5.0, float(np.pi / 4))
"""Initial state (x₀, y₀, θ₀) = (3, 5, π/4) of the paper's Figure 2 (Section 4)."""
PAPER_ZHAT0 = (-7.0, 5.0, 4.0)
"""Initial observer state ẑ₀ = (−7, 5, 4) of the paper's Figure 2."""


@dataclass(frozen=True)
class ClosedLoopInput:
    """u(t) along one trajectory of (7).

    Attributes
    ----------
    t, u : (m,) samples
    z, zhat : (m, n) plant and observer states
    engine : "designkit" or "scipy"
    status : str, the simulator's status (or "ok" / the scipy message)
    dense_u : callable t ↦ u(t) from the integrator's dense output, or None
    """

    t: np.ndarray
    u: np.ndarray
    z: np.ndarray
    zhat: np.ndarray
    engine: str
    status: str
    dense_u: Callable[[np.ndarray], np.ndarray] | None = None

    def signal(self) -> InputSignal:
        """The input as an :class:`InputSignal`: the dense output if any, else the cubic spline of
        the samples (clipped to the sampled range of u, so it cannot overshoot the bounds)."""
        if self.dense_u is not None:
            return InputSignal(self.dense_u, float(self.t[0]), float(self.t[-1]),
                               f"closed-loop input ({self.engine}, dense output)")
        spline = CubicSpline(self.t, self.u)
        lo, hi = float(np.min(self.u)), float(np.max(self.u))
        return InputSignal(lambda s: np.clip(spline(s), lo, hi), float(self.t[0]),
                           float(self.t[-1]), f"closed-loop input ({self.engine}, cubic spline "
                           f"of {self.t.size} samples)")

    def zero_crossings(self) -> np.ndarray:
        """Times where u changes sign (linear interpolation between samples)."""
        s = np.sign(self.u)
        idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
        t0, t1, u0, u1 = self.t[idx], self.t[idx + 1], self.u[idx], self.u[idx + 1]
        return t0 - u0 * (t1 - t0) / (u1 - u0)


def z0_from_original_state(problem: Problem, x0: Sequence[float]) -> np.ndarray:
    """z(0) from an original-frame state (x, y, θ): (x̃, ỹ) = R(θ)(x, y) by (3), z = z(x̃, ỹ).

    Parameters
    ----------
    problem : Problem
        A problem with an original planar model (x, y, θ) and the embedding z(x̃, ỹ).
    x0 : sequence of 3 floats
        The original-frame state (x, y, θ).

    Returns
    -------
    ndarray
        z(0), shape (n,).

    Raises
    ------
    ValueError
        If the problem has no original model or ``x0`` is not three finite numbers.
    """
    if problem.reduced is None or problem.coordinates is None or problem.original is None:
        raise ValueError(f"problem {problem.name!r} has no original model; give z0 instead of x0")
    x = np.asarray(x0, dtype=float).reshape(-1)
    if x.shape != (len(problem.original.states),) or x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be three finite numbers (x, y, θ); got {x0!r}")
    c, s = np.cos(x[2]), np.sin(x[2])
    w = (c * x[0] + s * x[1], -s * x[0] + c * x[1])
    f = sp.lambdify(problem.reduced.states, list(problem.coordinates), "math")
    return np.array(f(*w), dtype=float)
