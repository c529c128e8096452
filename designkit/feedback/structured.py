"""The structure-preserving rational family of C² laws that ``synthesize`` optimizes.

In the normalized coordinates X = x̄/r, Y = ȳ/r (x̄ = x̃ − x̃*, ȳ = ỹ − ỹ*, for the drone's target
(x̃*, ỹ*) = (0, −r), r = 1/u_max) and with
m = max(0, −X), the law is

    u = u_max (1 − 2 s),   s = T / (1 + T),   T = m³ N(X, Y) / D(X, Y),

    N = e^{a₀} + (a₁ + a₂ Y + a₃ m)²,
    D = e^{b₀} + e^{b₁} (X² + Y²) + m³ (e^{b₂} + (b₃ + b₄ Y + b₅ m)²),

θ = (a₀, …, a₃, b₀, …, b₅) ∈ ℝ¹⁰.  For every θ:

* N > 0 and D > 0 on the whole plane, so T ≥ 0, 0 ≤ s < 1 and −u_max < u ≤ u_max: the law is
  bounded by construction;
* T = 0 exactly on {x̄ ≥ 0} (m = 0) and T > 0 on {x̄ < 0}: u = u_max on the closed right
  half-plane (in particular at the target) and u < u_max on the open left half-plane;
* u is C² and not C³: m³ is C² with a jump of its third derivative at x̄ = 0, every other factor
  of T is smooth or carries a further power of m (m³·m, m³·m² are C³, C⁴), and D > 0;
* on {x̄ < 0}, where m = −X, u = u_max (D − m³N)/(D + m³N) is a single rational function, so
  the sympy view is a ``Piecewise`` of two rational pieces.

With V = x̄² + ȳ², along (9) V̇ = 2x̄(1 − r u) = 4x̄ s ≤ 0 with equality exactly on {x̄ ≥ 0},
where the flow is the rotation about (0, −r): global asymptotic stability by LaSalle, for every
θ (checked by :func:`designkit.feedback.gas.half_plane_gas_certificate`).  Near the target T is
O(m³), so — as for every smooth law, whose linearization at the target is the rotation with
eigenvalues ±i u_max — convergence there is not exponential; the small e^{b₀} makes the
approach fast down to ‖(x̄, ȳ)‖ ≈ e^{b₀/2} r.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from designkit.feedback.law import FeedbackLaw, register_law_kind

__all__ = ["THETA_NAMES", "THETA_DIM", "THETA_START", "structured_law", "structured_parts",
           "structured_casadi"]

THETA_NAMES = ("a0", "a1", "a2", "a3", "b0", "b1", "b2", "b3", "b4", "b5")
THETA_DIM = len(THETA_NAMES)

# A hand-tuned starting point (median time to 0.05 r about 12 r on the evaluation set).
THETA_START = (1.0, 0.0, 1.0, 1.0, -6.0, 0.0, 0.0, 0.0, -1.0, 1.0)

_KERNEL = '''
def law_u(xt, yt, p):
    # p = (u_max, r, eA0, a1, a2, a3, eB0, eB1, eB2, b3, b4, b5, cx, cy); structured rational C2 law
    X = (xt - p[12]) / p[1]
    if X >= 0.0:
        return p[0]
    Y = (yt - p[13]) / p[1]
    m = -X
    m3 = m * m * m
    la = p[3] + p[4] * Y + p[5] * m
    lb = p[9] + p[10] * Y + p[11] * m
    N = p[2] + la * la
    D = p[6] + p[7] * (X * X + Y * Y) + m3 * (p[8] + lb * lb)
    q = m3 * N
    return p[0] * ((D - q) / (D + q))
'''


def _check_theta(theta: Any) -> tuple[float, ...]:
    try:
        th = tuple(float(v) for v in theta)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"theta must be {THETA_DIM} real numbers; got {theta!r}") from exc
    if len(th) != THETA_DIM:
        raise ValueError(f"theta must have {THETA_DIM} entries {THETA_NAMES}; got {len(th)}")
    if not all(math.isfinite(v) for v in th):
        raise ValueError(f"theta must be finite; got {th}")
    for nm, v in zip(THETA_NAMES, th, strict=True):
        if nm in ("a0", "b0", "b1", "b2") and abs(v) > 50:
            raise ValueError(f"theta[{nm}] = {v} is an exponent; |{nm}| ≤ 50 keeps e^{nm} finite")
    return th


def structured_parts(u_max: float, theta: Any) -> dict[str, float]:
    """The float coefficients that define the law (shared by every view, so all views agree).

    Parameters
    ----------
    u_max : float
        The input bound.
    theta : sequence of float
        θ (``THETA_DIM`` numbers).

    Returns
    -------
    dict
        The named coefficients (``r``, ``eA0``, ``a1``, …).
    """
    th = _check_theta(theta)
    a0, a1, a2, a3, b0, b1, b2, b3, b4, b5 = th
    return {"u_max": float(u_max), "r": 1.0 / float(u_max), "eA0": math.exp(a0), "a1": a1,
            "a2": a2, "a3": a3, "eB0": math.exp(b0), "eB1": math.exp(b1), "eB2": math.exp(b2),
            "b3": b3, "b4": b4, "b5": b5}


def _check_center(center: Any, r: float) -> tuple[float, float]:
    """The target (x̃*, ỹ*) the law is centred on; (0, −r) (the drone's) by default."""
    if center is None:
        return 0.0, -r
    try:
        cx, cy = (float(v) for v in center)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"center must be two real numbers (x̃*, ỹ*); got {center!r}") from exc
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise ValueError(f"center must be finite; got {center!r}")
    return cx, cy


def _interval_sq(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact enclosure of {v² : v ∈ [lo, hi]} (before rounding)."""
    sq_lo = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(lo * lo, hi * hi))
    sq_hi = np.maximum(lo * lo, hi * hi)
    return sq_lo, sq_hi


def _interval_affine(c0: float, cy: float, cm: float, ylo, yhi, mlo, mhi):
    """Enclosure of c0 + cy Y + cm m for Y ∈ [ylo, yhi], m ∈ [mlo, mhi]."""
    lo = c0 + np.minimum(cy * ylo, cy * yhi) + np.minimum(cm * mlo, cm * mhi)
    hi = c0 + np.maximum(cy * ylo, cy * yhi) + np.maximum(cm * mlo, cm * mhi)
    return lo, hi


@register_law_kind("structured")
def _structured(u_max: float, theta: Any = THETA_START, trained_on: Any = None,
                center: Any = None) -> FeedbackLaw:
    um = float(u_max)
    if not math.isfinite(um) or um <= 0:
        raise ValueError(f"u_max must be a positive finite number; got {u_max!r}")
    c = structured_parts(um, theta)
    th = _check_theta(theta)
    r = c["r"]
    cx, cy = _check_center(center, r)

    def numpy_fn(xt: np.ndarray, yt: np.ndarray) -> np.ndarray:
        """u(x̃ = xt, ỹ = yt), vectorized."""
        X = (np.asarray(xt, float) - cx) / r + 0.0 * np.asarray(yt, float)
        Y = (np.asarray(yt, float) - cy) / r + 0.0 * X
        m = np.maximum(0.0, -X)
        m3 = m * m * m
        N = c["eA0"] + (c["a1"] + c["a2"] * Y + c["a3"] * m) ** 2
        D = (c["eB0"] + c["eB1"] * (X * X + Y * Y)
             + m3 * (c["eB2"] + (c["b3"] + c["b4"] * Y + c["b5"] * m) ** 2))
        q = m3 * N
        return um * ((D - q) / (D + q))  # the ratio lies in [−1, 1] in floating point

    def casadi_fn(xt: Any, yt: Any) -> Any:
        """u(x̃ = xt, ỹ = yt) as a CasADi expression."""
        X = (xt - cx) / r + 0 * yt
        Y = (yt - cy) / r + 0 * xt
        m = ca.fmax(0.0, -X)
        m3 = m * m * m
        la = c["a1"] + c["a2"] * Y + c["a3"] * m
        lb = c["b3"] + c["b4"] * Y + c["b5"] * m
        N = c["eA0"] + la * la
        D = c["eB0"] + c["eB1"] * (X * X + Y * Y) + m3 * (c["eB2"] + lb * lb)
        q = m3 * N
        return um * ((D - q) / (D + q))  # the ratio lies in [−1, 1] in floating point

    def sympy_fn(xt: sp.Expr, yt: sp.Expr) -> sp.Expr:
        """u(x̃ = xt, ỹ = yt) as a sympy Piecewise."""
        R = {k: sp.Rational(v) for k, v in c.items()}  # exact binary values of the floats
        CX, CY = sp.Rational(cx), sp.Rational(cy)
        X = (xt - CX) / R["r"]
        Y = (yt - CY) / R["r"]
        m = -X  # on the branch x̄ < 0
        N = R["eA0"] + (R["a1"] + R["a2"] * Y + R["a3"] * m) ** 2
        D = (R["eB0"] + R["eB1"] * (X**2 + Y**2)
             + m**3 * (R["eB2"] + (R["b3"] + R["b4"] * Y + R["b5"] * m) ** 2))
        q = m**3 * N
        return sp.Piecewise((R["u_max"], xt >= CX), (R["u_max"] * (D - q) / (D + q), True))

    def interval_fn(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray):
        # overflow on absurdly large boxes gives inf/NaN bounds, which end as the trivial ±u_max
        """[ulo, uhi] ⊇ u([xlo, xhi] × [ylo, yhi])."""
        with np.errstate(over="ignore", invalid="ignore"):
            return _enclose(xlo, xhi, ylo, yhi)

    def _enclose(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray):
        Xlo, Xhi = (xlo - cx) / r, (xhi - cx) / r
        Ylo, Yhi = (ylo - cy) / r, (yhi - cy) / r
        mlo, mhi = np.maximum(0.0, -Xhi), np.maximum(0.0, -Xlo)
        la_lo, la_hi = _interval_affine(c["a1"], c["a2"], c["a3"], Ylo, Yhi, mlo, mhi)
        lb_lo, lb_hi = _interval_affine(c["b3"], c["b4"], c["b5"], Ylo, Yhi, mlo, mhi)
        la2 = _interval_sq(la_lo, la_hi)
        lb2 = _interval_sq(lb_lo, lb_hi)
        x2 = _interval_sq(Xlo, Xhi)
        y2 = _interval_sq(Ylo, Yhi)
        m3lo, m3hi = mlo**3, mhi**3
        Nlo, Nhi = c["eA0"] + la2[0], c["eA0"] + la2[1]
        Dlo = c["eB0"] + c["eB1"] * (x2[0] + y2[0]) + m3lo * (c["eB2"] + lb2[0])
        Dhi = c["eB0"] + c["eB1"] * (x2[1] + y2[1]) + m3hi * (c["eB2"] + lb2[1])
        # every quantity above is ≥ 0 and built from +, ×, /; rounding errors are a few tens of
        # ulp relative, absorbed by the relative widening of T below.
        widen = 1e-12
        Tlo = np.maximum(m3lo * Nlo / Dhi * (1 - widen), 0.0)
        Thi = m3hi * Nhi / Dlo * (1 + widen)
        # u = u_max (2/(1 + T) − 1) is decreasing in T (and → −u_max as T → ∞, also for T = inf)
        pad = 1e-13 * um
        ulo = um * (2.0 / (1.0 + Thi) - 1.0) - pad
        uhi = um * (2.0 / (1.0 + Tlo) - 1.0) + pad
        ulo = np.where(np.isnan(ulo), -um, ulo)
        uhi = np.where(np.isnan(uhi), um, uhi)
        return np.maximum(ulo, -um), np.minimum(uhi, um)

    params: dict[str, Any] = {"theta": list(th)}
    if trained_on is not None:
        params["trained_on"] = trained_on
    if (cx, cy) != (0.0, -r):
        params["center"] = [cx, cy]
    return FeedbackLaw(
        name="synthesized structured C² law",
        kind="structured",
        u_max=um,
        target=(cx, cy),
        params=params,
        smoothness=2,
        numpy_fn=numpy_fn,
        casadi_fn=casadi_fn,
        sympy_fn=sympy_fn,
        kernel_source=_KERNEL,
        kernel_params=(um, r, c["eA0"], c["a1"], c["a2"], c["a3"], c["eB0"], c["eB1"], c["eB2"],
                       c["b3"], c["b4"], c["b5"], cx, cy),
        interval_fn=interval_fn,
    )


def structured_law(u_max: float, theta: Any = THETA_START, trained_on: Any = None,
                   center: Any = None) -> FeedbackLaw:
    """The structured rational C² law (module docstring) for bound ``u_max`` and parameters θ.

    θ is scale-free (it acts on X = x̄/r, Y = ȳ/r), so one θ serves every u_max: the law for
    u_max is the law for u_max = 1 with (x̃, ỹ) scaled by r and u by u_max.  ``center`` is the
    target (x̃*, ỹ*) with x̄ = x̃ − x̃*, ȳ = ỹ − ỹ* (default (0, −r), the drone's).

    Parameters
    ----------
    u_max : float
        The input bound.
    theta : sequence of float
        θ (``THETA_DIM`` numbers; default the starting point ``THETA_START``).
    trained_on : any or None
        A JSON-ready record of the training set, stored in the law's parameters.
    center : (float, float) or None
        The target (x̃*, ỹ*).

    Returns
    -------
    FeedbackLaw

    Raises
    ------
    ValueError
        If θ or the centre is not finite or of the wrong length.
    """
    return _structured(u_max, theta=theta, trained_on=trained_on, center=center)


def structured_casadi(X: Any, Y: Any, theta: Any) -> Any:
    """The normalized law u/u_max = (D − m³N)/(D + m³N) as a CasADi expression of (X, Y, θ).

    Used by :func:`designkit.feedback.synthesis.synthesize` with θ symbolic; same formula as the
    law's CasADi view (module docstring).

    Parameters
    ----------
    X : casadi.SX or casadi.MX
        X = x̄/r.
    Y : casadi.SX or casadi.MX
        Y = ȳ/r.
    theta : casadi.SX, casadi.MX or sequence of float
        θ.

    Returns
    -------
    casadi expression
    """
    a0, a1, a2, a3, b0, b1, b2, b3, b4, b5 = (theta[i] for i in range(THETA_DIM))
    m = ca.fmax(0.0, -X)
    m3 = m * m * m
    la = a1 + a2 * Y + a3 * m
    lb = b3 + b4 * Y + b5 * m
    N = ca.exp(a0) + la * la
    D = ca.exp(b0) + ca.exp(b1) * (X * X + Y * Y) + m3 * (ca.exp(b2) + lb * lb)
    q = m3 * N
    return (D - q) / (D + q)
