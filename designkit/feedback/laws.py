"""Built-in smooth bounded stabilizing laws for the feedback system (9).

Both families share one Lyapunov structure.  With x̄ = x̃, ȳ = ỹ + r and V = x̄² + ȳ², along (9)

    V̇ = 2x̄(u ỹ + 1) − 2ȳ u x̃ = 2x̄(1 − r u).

A law with u = u_max on {x̄ ≥ 0} and u < u_max on {x̄ < 0} makes V̇ ≤ 0, with V̇ = 0 exactly on
{x̄ ≥ 0}; there the flow is the rotation about (0, −r), which leaves that half-plane unless it
sits at the target, so LaSalle's principle gives global asymptotic stability of (0, −r).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from designkit.feedback.law import FeedbackLaw, register_law_kind
from designkit.systems import Problem

__all__ = ["maillot_law", "smooth_step_law", "maillot_band_margin", "monotone_in_x_interval"]


def _check_u_max(u_max: float) -> float:
    try:
        um = float(u_max)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"u_max must be a positive real number; got {u_max!r}") from exc
    if not math.isfinite(um) or um <= 0:
        raise ValueError(f"u_max must be a positive finite number; got {u_max!r}")
    return um


def monotone_in_x_interval(numpy_fn: Any, u_max: float) -> Any:
    """Enclosure of a law u(x̄) that depends on x̄ only and is non-decreasing in x̄.

    u([xlo, xhi] × ·) = [u(xlo), u(xhi)]; widened outward by 4 ulp-scaled units and clipped to
    [−u_max, u_max] (the laws are bounded by construction).

    Parameters
    ----------
    numpy_fn : callable (xt, yt) -> u
        The law's numpy view.
    u_max : float
        The bound of the law.

    Returns
    -------
    callable (xlo, xhi, ylo, yhi) -> (ulo, uhi)
        The enclosure, vectorized over boxes.
    """

    def interval_fn(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray):
        """[ulo, uhi] ⊇ u([xlo, xhi] × [ylo, yhi])."""
        lo = numpy_fn(xlo, ylo)
        hi = numpy_fn(xhi, yhi)
        pad = 8 * np.finfo(float).eps * u_max
        return np.maximum(lo - pad, -u_max), np.minimum(hi + pad, u_max)

    return interval_fn


def _problem_u_max(problem: Problem | float) -> float:
    return _check_u_max(problem.u_max if isinstance(problem, Problem) else problem)


# ---------------------------------------------------------------------------------------------
# The paper's C^∞ law (its reference [18]).
# ---------------------------------------------------------------------------------------------


def maillot_band_margin(eps: float, g_clip: float = 40.0) -> float:
    """δ > 0 with g(−δ) = −g_clip and g(−ε + δ) = +g_clip, where g(x̄) = 1/(x̄ + ε) + 1/x̄.

    On (−ε, −ε + δ] ∪ [−δ, 0) the logistic 1/(1 + e^g) is within e^{−g_clip} (≈ 4e−18 for the
    default) of 0 or 1; the CasADi view uses the exact value 0 or 1 there so that its derivatives
    stay finite.  Smaller root of g_clip δ² − (g_clip ε + 2)δ + ε = 0.

    Parameters
    ----------
    eps : float
        ε > 0, the width of the transition band.
    g_clip : float
        The clip level of g.

    Returns
    -------
    float
        δ.
    """
    c = float(g_clip)
    q = c * eps + 2.0
    return (q - math.sqrt(q * q - 4.0 * c * eps)) / (2.0 * c)


_MAILLOT_KERNEL = '''
def law_u(xt, yt, p):
    # p = (u_max, a, eps); the paper's C-infinity law, x̄ = xt
    if xt >= 0.0:
        return p[0]
    if xt <= -p[2]:
        return p[1]
    g = 1.0 / (xt + p[2]) + 1.0 / xt
    return p[1] + (p[0] - p[1]) * 0.5 * (1.0 - math.tanh(0.5 * g))
'''


@register_law_kind("maillot")
def _maillot(u_max: float, a: float = 0.1, eps: float = 2.0) -> FeedbackLaw:
    um = _check_u_max(u_max)
    a = float(a)
    eps = float(eps)
    if not (math.isfinite(a) and -um <= a < um):
        raise ValueError(f"a must lie in [−u_max, u_max) = [{-um:g}, {um:g}); got a={a!r}")
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a positive finite number; got eps={eps!r}")
    r = 1.0 / um

    def sigma_np(xb: np.ndarray) -> np.ndarray:
        """The logistic transition at x̄ = ``xb``."""
        band = (xb < 0) & (xb > -eps)
        xs = np.where(band, xb, -0.5 * eps)
        g = 1.0 / (xs + eps) + 1.0 / xs
        s = 0.5 * (1.0 - np.tanh(0.5 * g))
        return np.where(xb >= 0, 1.0, np.where(xb <= -eps, 0.0, s))

    def numpy_fn(xt: np.ndarray, yt: np.ndarray) -> np.ndarray:
        """u(x̃ = xt, ỹ = yt), vectorized."""
        xb = np.asarray(xt, float) + 0.0 * np.asarray(yt, float)
        return a + (um - a) * sigma_np(xb)

    delta = maillot_band_margin(eps)

    def casadi_fn(xt: Any, yt: Any) -> Any:
        """u(x̃ = xt, ỹ = yt) as a CasADi expression."""
        xb = xt + 0 * yt
        band = ca.logic_and(xb < -delta, xb > -eps + delta)
        xs = ca.if_else(band, xb, -0.5 * eps)
        g = 1.0 / (xs + eps) + 1.0 / xs
        s = 0.5 * (1.0 - ca.tanh(0.5 * g))
        sig = ca.if_else(xb >= -delta, 1.0, ca.if_else(xb <= -eps + delta, 0.0, s))
        return a + (um - a) * sig

    def sympy_fn(xt: sp.Expr, yt: sp.Expr) -> sp.Expr:
        """u(x̃ = xt, ỹ = yt) as a sympy Piecewise."""
        A, U, E = sp.nsimplify(a), sp.nsimplify(um), sp.nsimplify(eps)
        return sp.Piecewise(
            (U, xt >= 0),
            (A, xt <= -E),
            (A + (U - A) / (1 + sp.exp(1 / (xt + E) + 1 / xt)), True),
        )

    return FeedbackLaw(
        name=f"paper's C∞ law (a={a:g}, ε={eps:g})",
        kind="maillot",
        u_max=um,
        target=(0.0, -r),
        params={"a": a, "eps": eps},
        smoothness=math.inf,
        numpy_fn=numpy_fn,
        casadi_fn=casadi_fn,
        sympy_fn=sympy_fn,
        kernel_source=_MAILLOT_KERNEL,
        kernel_params=(um, a, eps),
        interval_fn=monotone_in_x_interval(numpy_fn, um),
    )


def maillot_law(problem: Problem | float, a: float = 0.1, eps: float = 2.0) -> FeedbackLaw:
    """The paper's smooth law (reference [18], Maillot–Boscain–Gauthier–Serres).

    u = u_max on x̄ ≥ 0, u = a on x̄ ≤ −ε, and on −ε < x̄ < 0 the C^∞ transition

        u = a + (u_max − a) / (1 + exp(1/(x̄ + ε) + 1/x̄)),

    with x̄ = x̃, a ∈ [−u_max, u_max), ε > 0.  GAS at (0, −r) by V = x̄² + ȳ², V̇ = 2x̄(1 − r u)
    and LaSalle (module docstring).  The law is infinitely flat at x̄ = 0 (u_max − u vanishes to
    all orders there), so V̇ = 2x̄(1 − r u) is tiny near the target and trajectories approach it
    very slowly (the linearization at the target has eigenvalues ±i u_max): in
    ``benchmarks/feedback.py`` none of the 200 evaluation states enters the 0.05 r neighbourhood
    within t = 3000 (median final distance 0.093 r for u_max = 1, 0.18 r for u_max = 2 — ε is
    absolute, so the band is relatively wider for larger u_max).

    Parameters
    ----------
    problem : Problem or float
        The problem (its u_max) or u_max itself.
    a : float
        The input a ∈ [−u_max, u_max) on x̄ ≤ −ε.
    eps : float
        ε > 0.

    Returns
    -------
    FeedbackLaw

    Raises
    ------
    ValueError
        If u_max, a or ε is out of range.
    """
    return _maillot(_problem_u_max(problem), a=a, eps=eps)


# ---------------------------------------------------------------------------------------------
# Finite-smoothness family u = u_max (1 − 2 s(x̄)).
# ---------------------------------------------------------------------------------------------

_SMOOTH_STEP_KERNEL = '''
def law_u(xt, yt, p):
    # p = (u_max, k, w*r); u = u_max (1 - 2 t^k / (1 + t^k)), t = max(0, -xt / (w r))
    if xt >= 0.0:
        return p[0]
    t = -xt / p[2]
    tk = t ** p[1]
    return p[0] * (1.0 - 2.0 * tk / (1.0 + tk))
'''


@register_law_kind("smooth_step")
def _smooth_step(u_max: float, k: int = 3, w: float = 0.3) -> FeedbackLaw:
    um = _check_u_max(u_max)
    if int(k) != k or int(k) < 1:
        raise ValueError(f"k must be a positive integer; got k={k!r}")
    k = int(k)
    w = float(w)
    if not (math.isfinite(w) and w > 0):
        raise ValueError(f"w must be a positive finite number; got w={w!r}")
    r = 1.0 / um
    wr = w * r

    def numpy_fn(xt: np.ndarray, yt: np.ndarray) -> np.ndarray:
        """u(x̃ = xt, ỹ = yt), vectorized."""
        xb = np.asarray(xt, float) + 0.0 * np.asarray(yt, float)
        t = np.maximum(0.0, -xb / wr)
        tk = t**k
        return um * (1.0 - 2.0 * tk / (1.0 + tk))

    def casadi_fn(xt: Any, yt: Any) -> Any:
        """u(x̃ = xt, ỹ = yt) as a CasADi expression."""
        xb = xt + 0 * yt
        t = ca.fmax(0.0, -xb / wr)
        tk = t
        for _ in range(k - 1):
            tk = tk * t
        return um * (1.0 - 2.0 * tk / (1.0 + tk))

    def sympy_fn(xt: sp.Expr, yt: sp.Expr) -> sp.Expr:
        """u(x̃ = xt, ỹ = yt) as a sympy Piecewise."""
        U, W = sp.nsimplify(um), sp.nsimplify(wr)
        t = -xt / W
        return sp.Piecewise((U, xt >= 0), (U * (1 - 2 * t**k / (1 + t**k)), True))

    return FeedbackLaw(
        name=f"smooth step (k={k}, w={w:g})",
        kind="smooth_step",
        u_max=um,
        target=(0.0, -r),
        params={"k": k, "w": w},
        smoothness=k - 1,
        numpy_fn=numpy_fn,
        casadi_fn=casadi_fn,
        sympy_fn=sympy_fn,
        kernel_source=_SMOOTH_STEP_KERNEL,
        kernel_params=(um, float(k), wr),
        interval_fn=monotone_in_x_interval(numpy_fn, um),
    )


def smooth_step_law(problem: Problem | float, k: int = 3, w: float = 0.3) -> FeedbackLaw:
    """u = u_max (1 − 2 s), s = t^k/(1 + t^k), t = max(0, −x̄/(w r)): C^{k−1}, GAS like the paper's law.

    u = u_max on x̄ ≥ 0 and −u_max < u < u_max on x̄ < 0, so V̇ = 2x̄(1 − r u) = 4x̄ s ≤ 0 with
    equality only on {x̄ ≥ 0}; LaSalle as in the module docstring.  k = 3, w = 0.3 is designkit's
    baseline law.

    Parameters
    ----------
    problem : Problem or float
        The problem (its u_max) or u_max itself.
    k : int
        The exponent k ≥ 1 (the law is C^{k−1}).
    w : float
        Width w > 0 of the transition, in units of r.

    Returns
    -------
    FeedbackLaw

    Raises
    ------
    ValueError
        If u_max, k or w is out of range.
    """
    return _smooth_step(_problem_u_max(problem), k=k, w=w)
