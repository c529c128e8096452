"""The smooth bounded family for a target (z_F*, u*) anywhere in [u_min, u_max] (law kind ``smooth_bounded``).

With ξ = (z_F − z_F*)/ℓ (ℓ > 0 a power of two, so the scaling is exact in floating point) and the
polynomials vanishing at ξ = 0

    q(ξ; c) = c₁ξ₁ + c₂ξ₂ + c₃ξ₁² + c₄ξ₁ξ₂ + c₅ξ₂²,

the family has two forms (a = u* − u_min, b = u_max − u*, Δ = a + b = u_max − u_min):

* **interior target** (u_min < u* < u_max), θ = c ∈ ℝ⁵:

      u = u_min + Δ σ(v₀ + q(ξ; θ)),   σ the logistic,  e^{v₀} = a/b,

  equivalently u = u* + a b (e^q − 1)/(b + a e^q).  Then u_min < u < u_max for every ξ and θ,
  λ(z_F*) = u* exactly (q = 0), u is C^∞, and ∇λ(z_F*) = (a b/Δ) ∇q(0)/ℓ = (a b/Δ)(θ₁, θ₂)/ℓ
  (a rational number when the data are);
* **target at a bound** (u* = u_max or u* = u_min), θ = (c, c') ∈ ℝ¹⁰:

      u = u* ∓ Δ Q/(1 + Q),   Q = q(ξ; c)² + q(ξ; c')² ≥ 0,

  (− for u* = u_max, + for u* = u_min).  Then u stays in [u_min, u_max] (strictly inside except
  u = u* where Q = 0), λ(z_F*) = u* exactly, u is C^∞ — and ∇λ(z_F*) = 0: every smooth law that
  attains a bound at z_F* has zero gradient there, so the linearization of (9) at the target is
  the open loop A + u*B (the drone's rotation, for instance).

The numpy view and the compiled kernel evaluate these formulas in floating point (a few ulp from
the real function) and clamp to [u_min, u_max], an identity in exact arithmetic that keeps the
floating-point values inside the bounds too.  ``interval_fn`` and ``jacobian_interval_fn``
enclose the real function and its gradient over boxes (outward-rounded arithmetic of
:mod:`designkit.feedback.enclosures`; exp padded by a relative 1e−12).

:func:`lqr_start` maps an LQR gain of the linearization of (9) at (z_F*, u*) into the interior
form (chain rule through σ: u − u* ≈ (a b/Δ)(θ₁ξ₁ + θ₂ξ₂) = −K δz).  At a bound it starts from
Q = ξ₁² + ξ₂², and when the open loop A + u*B is a centre it moves one quadratic coefficient so
that the weak-focus coefficient c₄(θ) (:func:`bound_weak_focus_c4`, V̇ = c₄V₂² + O(|δ|⁵)) is
twice :func:`centre_c4_bound`: an asymptotically stable weak focus, which the training keeps.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import control
import numpy as np
import sympy as sp

from designkit.feedback import enclosures as ivl
from designkit.feedback.law import FeedbackLaw, register_law_kind
from designkit.feedback.subsystem import FeedbackSubsystem, feedback_subsystem
from designkit.feedback.weak_focus import weak_focus_c4
from designkit.systems import Problem

__all__ = ["smooth_bounded_law", "smooth_bounded_casadi", "lqr_start", "family_mode", "theta_names",
           "power_of_two_scale", "problem_length", "bound_weak_focus_c4", "KIND"]

KIND = "smooth_bounded"
_PAD = 1e-12

_KERNEL_INTERIOR = '''
def law_u(xt, yt, p):
    # p = (u*, a, b, cx, cy, 1/l, c1..c5, u_min, u_max); u = u* + a b (e^q - 1)/(b + a e^q)
    X = (xt - p[3]) * p[5]
    Y = (yt - p[4]) * p[5]
    q = p[6] * X + p[7] * Y + p[8] * X * X + p[9] * X * Y + p[10] * Y * Y
    e = math.exp(-abs(q))
    if q <= 0.0:
        u = p[0] + p[1] * p[2] * (e - 1.0) / (p[2] + p[1] * e)
    else:
        u = p[0] + p[1] * p[2] * (1.0 - e) / (p[2] * e + p[1])
    return min(max(u, p[11]), p[12])
'''

_KERNEL_BOUND = '''
def law_u(xt, yt, p):
    # p = (u*, -+Delta, cx, cy, 1/l, c1..c5, c'1..c'5, u_min, u_max); u = u* -+ Delta Q/(1 + Q)
    X = (xt - p[2]) * p[4]
    Y = (yt - p[3]) * p[4]
    q1 = p[5] * X + p[6] * Y + p[7] * X * X + p[8] * X * Y + p[9] * Y * Y
    q2 = p[10] * X + p[11] * Y + p[12] * X * X + p[13] * X * Y + p[14] * Y * Y
    Q = q1 * q1 + q2 * q2
    u = p[0] + p[1] * (1.0 - 1.0 / (1.0 + Q))
    return min(max(u, p[15]), p[16])
'''


def family_mode(u_min: float, u_max: float, u_target: float) -> str:
    """``"interior"``, ``"upper"`` (u* = u_max) or ``"lower"`` (u* = u_min).

    Parameters
    ----------
    u_min, u_max : float
        The input bounds.
    u_target : float
        u*.

    Returns
    -------
    str
        The form of the family (module docstring).
    """
    if u_target == u_max:
        return "upper"
    if u_target == u_min:
        return "lower"
    return "interior"


def theta_names(mode: str) -> tuple[str, ...]:
    """Names of θ for the form ``mode`` (c1…c5, and c'1…c'5 at a bound).

    Parameters
    ----------
    mode : str
        ``"interior"``, ``"upper"`` or ``"lower"``.

    Returns
    -------
    tuple of str
    """
    base = tuple(f"c{i}" for i in range(1, 6))
    return base if mode == "interior" else base + tuple(f"d{i}" for i in range(1, 6))


def problem_length(problem: Problem) -> float:
    """The problem's length scale before rounding: its parameter ``r`` if it names one, else
    1/max(|u_min|, |u_max|) (= r = 1/u_max for a symmetric range).

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    float
        A positive length.
    """
    r = problem.parameters.get("r")
    if isinstance(r, int | float) and not isinstance(r, bool) and math.isfinite(r) and r > 0:
        return float(r)
    s = problem.system
    return 1.0 / max(abs(s.u_min), abs(s.u_max))


def power_of_two_scale(length: float) -> float:
    """The power of two nearest to ``length`` (in log scale): ξ = δz/ℓ is then exact in floats.

    Parameters
    ----------
    length : float
        A positive length.

    Returns
    -------
    float
        2^round(log₂ length).
    """
    L = float(length)
    if not (math.isfinite(L) and L > 0):
        raise ValueError(f"scale must be a positive finite number; got {length!r}")
    return float(2.0 ** round(math.log2(L)))


def _poly_np(c: Any, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return c[0] * X + c[1] * Y + c[2] * X * X + c[3] * X * Y + c[4] * Y * Y


def _poly_iv(c: Any, X: ivl.Ivl, Y: ivl.Ivl) -> ivl.Ivl:
    """Enclosure of q(ξ; c) over X × Y (monomials enclosed separately: X², XY, Y²)."""
    terms = [ivl.scale(c[0], X), ivl.scale(c[1], Y), ivl.scale(c[2], ivl.sqr(X)),
             ivl.scale(c[3], ivl.mul(X, Y)), ivl.scale(c[4], ivl.sqr(Y))]
    out = terms[0]
    for t in terms[1:]:
        out = ivl.add(out, t)
    return out


def _grad_poly_iv(c: Any, X: ivl.Ivl, Y: ivl.Ivl) -> tuple[ivl.Ivl, ivl.Ivl]:
    """Enclosures of ∂q/∂ξ₁ = c₁ + 2c₃ξ₁ + c₄ξ₂ and ∂q/∂ξ₂ = c₂ + c₄ξ₁ + 2c₅ξ₂."""
    gx = ivl.add(ivl.add(ivl.const(c[0], X[0]), ivl.scale(2.0 * c[2], X)), ivl.scale(c[3], Y))
    gy = ivl.add(ivl.add(ivl.const(c[1], X[0]), ivl.scale(c[3], X)), ivl.scale(2.0 * c[4], Y))
    return gx, gy


def _widen(lo: np.ndarray, hi: np.ndarray, rel: float, absolute: float = 0.0) -> ivl.Ivl:
    return (lo - rel * np.abs(lo) - absolute, hi + rel * np.abs(hi) + absolute)


def _check_theta(theta: Any, mode: str) -> tuple[float, ...]:
    names = theta_names(mode)
    try:
        th = tuple(float(v) for v in theta)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"theta must be {len(names)} real numbers {names}; got {str(theta)[:60]!r}") from exc
    if len(th) != len(names):
        raise ValueError(f"theta must have {len(names)} entries {names} for a target "
                         f"{'inside the input range' if mode == 'interior' else 'at an input bound'}; "
                         f"got {len(th)}")
    if not all(math.isfinite(v) and abs(v) < 1e6 for v in th):
        raise ValueError(f"theta must be finite numbers of modulus < 1e6; got {th}")
    return th


@register_law_kind(KIND)
def _smooth_bounded(u_max: float, u_min: float | None = None, u_target: float = 0.0, center: Any = (0.0, 0.0),
                    scale: float = 1.0, theta: Any = (-1.0, -1.0, 0.0, 0.0, 0.0),
                    trained_on: Any = None) -> FeedbackLaw:
    um = float(u_max)
    lo = -um if u_min is None else float(u_min)
    us = float(u_target)
    if not (math.isfinite(um) and math.isfinite(lo) and lo < um):
        raise ValueError(f"the bounds must be finite with u_min < u_max; got u_min={u_min!r}, "
                         f"u_max={u_max!r}")
    if not (math.isfinite(us) and lo <= us <= um):
        raise ValueError(f"u_target must lie in [u_min, u_max] = [{lo:g}, {um:g}]; got {u_target!r}")
    try:
        cx, cy = (float(v) for v in center)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"center must be two real numbers (the target z_F*); "
                         f"got {str(center)[:60]!r}") from exc
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise ValueError(f"center must be finite; got {center!r}")
    ell = float(scale)
    if not (math.isfinite(ell) and ell > 0 and power_of_two_scale(ell) == ell):
        raise ValueError(f"scale must be a positive power of two (ξ = δz/ℓ exact); got {scale!r}")
    mode = family_mode(lo, um, us)
    th = _check_theta(theta, mode)
    inv = 1.0 / ell
    a, b = us - lo, um - us
    delta = um - lo
    c1, c2 = th[:5], th[5:]

    def xi_np(xt: Any, yt: Any) -> tuple[np.ndarray, np.ndarray]:
        X = (np.asarray(xt, float) - cx) * inv
        Y = (np.asarray(yt, float) - cy) * inv
        return X + 0.0 * Y, Y + 0.0 * X

    def xi_iv(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray) -> tuple[ivl.Ivl, ivl.Ivl]:
        X = ivl.scale(inv, ivl.sub((xlo, xhi), ivl.const(cx, xlo)))
        Y = ivl.scale(inv, ivl.sub((ylo, yhi), ivl.const(cy, ylo)))
        return X, Y

    if mode == "interior":
        v0 = math.log(a / b)

        def numpy_fn(xt: np.ndarray, yt: np.ndarray) -> np.ndarray:
            """u(z_F) = u* + a b (e^q − 1)/(b + a e^q), vectorized, clamped to the bounds."""
            X, Y = xi_np(xt, yt)
            q = _poly_np(c1, X, Y)
            e = np.exp(-np.abs(q))
            with np.errstate(invalid="ignore"):
                u = np.where(q <= 0, us + a * b * (e - 1.0) / (b + a * e),
                             us + a * b * (1.0 - e) / (b * e + a))
            return np.clip(u, lo, um)

        def casadi_fn(xt: Any, yt: Any) -> Any:
            """u(z_F) as a CasADi expression (the logistic as tanh: overflow-free)."""
            X, Y = (xt - cx) * inv, (yt - cy) * inv
            q = c1[0] * X + c1[1] * Y + c1[2] * X * X + c1[3] * X * Y + c1[4] * Y * Y
            return us + 0.5 * delta * (ca.tanh(0.5 * (v0 + q)) - math.tanh(0.5 * v0))

        def sympy_fn(xt: sp.Expr, yt: sp.Expr) -> sp.Expr:
            """u(z_F) in closed form with the exact binary values of the coefficients."""
            A_, B_ = sp.Rational(us) - sp.Rational(lo), sp.Rational(um) - sp.Rational(us)
            X = (xt - sp.Rational(cx)) / sp.Rational(ell)
            Y = (yt - sp.Rational(cy)) / sp.Rational(ell)
            C = [sp.Rational(v) for v in c1]
            q = C[0] * X + C[1] * Y + C[2] * X**2 + C[3] * X * Y + C[4] * Y**2
            return sp.Rational(us) + A_ * B_ * (sp.exp(q) - 1) / (B_ + A_ * sp.exp(q))

        def sigma_iv(q: ivl.Ivl) -> ivl.Ivl:
            """σ(v₀ + q) = a e^q/(b + a e^q), monotone in q, at both ends (relative pad)."""
            out = []
            for qq in q:
                e = np.exp(-np.abs(np.clip(qq, -1e300, 1e300)))
                with np.errstate(invalid="ignore", divide="ignore"):
                    s = np.where(qq <= 0, a * e / (b + a * e), a / (b * e + a))
                out.append(s)
            lo_s, hi_s = _widen(out[0], out[1], _PAD, 1e-300)
            return np.clip(lo_s, 0.0, 1.0), np.clip(hi_s, 0.0, 1.0)

        def interval_fn(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray) -> ivl.Ivl:
            """[ulo, uhi] ⊇ u(box): u = u_min + Δ σ(v₀ + q) is increasing in q."""
            X, Y = xi_iv(xlo, xhi, ylo, yhi)
            s = sigma_iv(_poly_iv(c1, X, Y))
            ulo, uhi = _widen(lo + delta * s[0], lo + delta * s[1], _PAD, _PAD * (abs(lo) + delta))
            return np.maximum(ulo, lo), np.minimum(uhi, um)

        def jacobian_interval_fn(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray):
            """∇u ∈ Δ σ(1 − σ) ∇q / ℓ over the box (σ(1 − σ) unimodal in σ, peak ¼ at σ = ½)."""
            X, Y = xi_iv(xlo, xhi, ylo, yhi)
            s_lo, s_hi = sigma_iv(_poly_iv(c1, X, Y))
            p_ends = np.minimum(s_lo * (1 - s_lo), s_hi * (1 - s_hi))
            mid = np.clip(0.5, s_lo, s_hi)
            g = _widen(np.maximum(p_ends, 0.0), mid * (1 - mid), _PAD, 1e-300)
            g = (np.maximum(g[0], 0.0) * delta * (1 - _PAD), g[1] * delta * (1 + _PAD))
            gx, gy = _grad_poly_iv(c1, X, Y)
            return ivl.scale(inv, ivl.mul(g, gx)), ivl.scale(inv, ivl.mul(g, gy))

        kernel, kparams = _KERNEL_INTERIOR, (us, a, b, cx, cy, inv, *c1, lo, um)
        name = "smooth bounded law (logistic of a quadratic, u* inside the range)"
    else:
        sgn = -1.0 if mode == "upper" else 1.0

        def numpy_fn(xt: np.ndarray, yt: np.ndarray) -> np.ndarray:
            """u(z_F) = u* ∓ Δ Q/(1 + Q), vectorized, clamped to the bounds."""
            X, Y = xi_np(xt, yt)
            with np.errstate(over="ignore"):
                Q = _poly_np(c1, X, Y) ** 2 + _poly_np(c2, X, Y) ** 2
            return np.clip(us + sgn * delta * (1.0 - 1.0 / (1.0 + Q)), lo, um)

        def casadi_fn(xt: Any, yt: Any) -> Any:
            """u(z_F) as a CasADi expression."""
            X, Y = (xt - cx) * inv, (yt - cy) * inv
            q1 = c1[0] * X + c1[1] * Y + c1[2] * X * X + c1[3] * X * Y + c1[4] * Y * Y
            q2 = c2[0] * X + c2[1] * Y + c2[2] * X * X + c2[3] * X * Y + c2[4] * Y * Y
            Q = q1 * q1 + q2 * q2
            return us + sgn * delta * Q / (1 + Q)

        def sympy_fn(xt: sp.Expr, yt: sp.Expr) -> sp.Expr:
            """u(z_F) in closed form with the exact binary values of the coefficients."""
            D = sp.Rational(um) - sp.Rational(lo)
            X = (xt - sp.Rational(cx)) / sp.Rational(ell)
            Y = (yt - sp.Rational(cy)) / sp.Rational(ell)

            def q(c: Any) -> sp.Expr:
                C = [sp.Rational(v) for v in c]
                return C[0] * X + C[1] * Y + C[2] * X**2 + C[3] * X * Y + C[4] * Y**2

            Q = q(c1) ** 2 + q(c2) ** 2
            return sp.Rational(us) + int(sgn) * D * Q / (1 + Q)

        def q_iv(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray):
            X, Y = xi_iv(xlo, xhi, ylo, yhi)
            p1, p2 = _poly_iv(c1, X, Y), _poly_iv(c2, X, Y)
            return X, Y, p1, p2, ivl.add(ivl.sqr(p1), ivl.sqr(p2))

        def interval_fn(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray) -> ivl.Ivl:
            """[ulo, uhi] ⊇ u(box): s = Q/(1 + Q) is increasing in Q ≥ 0."""
            Q = q_iv(xlo, xhi, ylo, yhi)[4]
            with np.errstate(invalid="ignore", over="ignore"):
                s = _widen(1.0 - 1.0 / (1.0 + np.maximum(Q[0], 0.0)), 1.0 - 1.0 / (1.0 + Q[1]), _PAD, 1e-16)
            s = (np.clip(s[0], 0.0, 1.0), np.clip(np.where(np.isnan(s[1]), 1.0, s[1]), 0.0, 1.0))
            pad = _PAD * (abs(us) + delta)
            if sgn < 0:
                ulo, uhi = us - delta * s[1] - pad, us - delta * s[0] + pad
            else:
                ulo, uhi = us + delta * s[0] - pad, us + delta * s[1] + pad
            return np.maximum(ulo, lo), np.minimum(uhi, um)

        def jacobian_interval_fn(xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray):
            """∇u ∈ ∓Δ (1 + Q)⁻² 2 (q₁∇q₁ + q₂∇q₂)/ℓ over the box."""
            X, Y, p1, p2, Q = q_iv(xlo, xhi, ylo, yhi)
            with np.errstate(over="ignore"):
                w = _widen(1.0 / (1.0 + Q[1]) ** 2, 1.0 / (1.0 + np.maximum(Q[0], 0.0)) ** 2, 4 * _PAD)
            w = (np.maximum(np.nan_to_num(w[0], nan=0.0), 0.0), np.nan_to_num(w[1], nan=1.0))
            g1x, g1y = _grad_poly_iv(c1, X, Y)
            g2x, g2y = _grad_poly_iv(c2, X, Y)
            k = 2.0 * sgn * delta * inv
            gx = ivl.scale(k, ivl.mul(w, ivl.add(ivl.mul(p1, g1x), ivl.mul(p2, g2x))))
            gy = ivl.scale(k, ivl.mul(w, ivl.add(ivl.mul(p1, g1y), ivl.mul(p2, g2y))))
            return gx, gy

        kernel, kparams = _KERNEL_BOUND, (us, sgn * delta, cx, cy, inv, *c1, *c2, lo, um)
        name = f"smooth bounded law (u* = {'u_max' if sgn < 0 else 'u_min'}, rational in a sum of squares)"

    params: dict[str, Any] = {"u_target": us, "center": [cx, cy], "scale": ell, "theta": list(th)}
    if trained_on is not None:
        params["trained_on"] = trained_on
    return FeedbackLaw(
        name=name, kind=KIND, u_max=um, target=(cx, cy), params=params, smoothness=math.inf,
        numpy_fn=numpy_fn, casadi_fn=casadi_fn, sympy_fn=sympy_fn, kernel_source=kernel,
        kernel_params=kparams, interval_fn=interval_fn, u_min=lo, u_target=us,
        jacobian_interval_fn=jacobian_interval_fn,
    )


def smooth_bounded_law(problem: Problem, theta: Any, scale: float | None = None,
                       trained_on: Any = None) -> FeedbackLaw:
    """The family's law (module docstring) for ``problem``'s bounds, target and parameters θ.

    Parameters
    ----------
    problem : Problem
        The problem: its bounds [u_min, u_max], u* = ``u_target`` and z_F* = ``feedback_target``.
    theta : sequence of float
        θ: 5 numbers (c₁…c₅) for an interior u*, 10 (c, c') for u* at a bound.
    scale : float or None
        ℓ, a power of two (default: the power of two nearest to :func:`problem_length`).
    trained_on : any or None
        A JSON-ready record of the training set, stored in the law's parameters.

    Returns
    -------
    FeedbackLaw

    Raises
    ------
    ValueError
        If θ has the wrong length or is not finite, or ``scale`` is not a power of two.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    sysm = problem.system
    ell = power_of_two_scale(problem_length(problem)) if scale is None else float(scale)
    zt = problem.feedback_target
    return _smooth_bounded(sysm.u_max, u_min=sysm.u_min, u_target=problem.u_target,
                           center=(float(zt[0]), float(zt[1])), scale=ell, theta=theta,
                           trained_on=trained_on)


def smooth_bounded_casadi(X: Any, Y: Any, theta: Any, u_min: float, u_max: float, u_target: float) -> Any:
    """u(ξ) of the family as a CasADi expression of (ξ₁, ξ₂, θ) (training with θ symbolic).

    Parameters
    ----------
    X, Y : casadi expression
        ξ₁, ξ₂.
    theta : casadi expression or sequence
        θ (5 or 10 entries, as :func:`family_mode` gives).
    u_min, u_max, u_target : float
        The bounds and u*.

    Returns
    -------
    casadi expression
    """
    mode = family_mode(u_min, u_max, u_target)

    def q(o: int) -> Any:
        return (theta[o] * X + theta[o + 1] * Y + theta[o + 2] * X * X + theta[o + 3] * X * Y
                + theta[o + 4] * Y * Y)

    delta = u_max - u_min
    if mode == "interior":
        v0 = math.log((u_target - u_min) / (u_max - u_target))
        return u_target + 0.5 * delta * (ca.tanh(0.5 * (v0 + q(0))) - math.tanh(0.5 * v0))
    Q = q(0) ** 2 + q(5) ** 2
    return u_target + (-1.0 if mode == "upper" else 1.0) * delta * Q / (1 + Q)


def _linearization(fs: FeedbackSubsystem, u_target: float) -> tuple[np.ndarray, np.ndarray]:
    """(M, g): δż = M δz + g δu, M = A + u*B, g = B z_F* + b_u (the linearization of (9))."""
    M = fs.A + u_target * fs.B
    g = fs.B @ fs.target + fs.b_u
    return M, g


def lqr_start(problem: Problem, scale: float | None = None) -> tuple[tuple[float, ...], dict[str, Any]]:
    """The family's starting θ: an LQR gain of the linearization of (9), mapped into the family.

    For an interior u*: with ξ = δz/ℓ and the normalized input w = δu/Δ the linearization at
    (z_F*, u*) is ξ̇ = M ξ + (Δ/ℓ) g w (M = A + u*B, g = B z_F* + b_u); ``control.lqr`` with
    weights I and 1 gives w = −K ξ, and the family's gradient at the target,
    δu ≈ (a b/Δ)(c₁ξ₁ + c₂ξ₂), matches it for (c₁, c₂) = −K Δ²/(a b) (quadratic terms 0).  When
    (M, g) is not stabilizable, or u* is at a bound (then ∇λ(z_F*) = 0 for every smooth law in
    the range, so no gain acts at first order), the start is a fixed θ and ``info`` says why.

    Parameters
    ----------
    problem : Problem
        The problem (its feedback subsystem (9) must be planar and closed).
    scale : float or None
        ℓ (default: the power of two nearest to :func:`problem_length`).

    Returns
    -------
    (tuple of float, dict)
        θ₀ and ``info``: ``method`` ("lqr" or "fixed"), ``message``, the linearization ``M``,
        ``g``, and for "lqr" the gain ``K`` and the closed-loop eigenvalues.
    """
    fs = feedback_subsystem(problem)
    sysm = problem.system
    ell = power_of_two_scale(problem_length(problem)) if scale is None else float(scale)
    lo, um, us = sysm.u_min, sysm.u_max, problem.u_target
    mode = family_mode(lo, um, us)
    M, g = _linearization(fs, us)
    info: dict[str, Any] = {"M": M.tolist(), "g": g.tolist(), "scale": ell}
    if mode != "interior":
        base = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        info |= {"method": "fixed",
                 "message": (f"u* = {us:g} is the input bound u_{'max' if mode == 'upper' else 'min'}: every "
                             "smooth law inside [u_min, u_max] has ∇λ(z_F*) = 0 there, so no LQR gain acts "
                             "at first order; start from Q = ξ₁² + ξ₂²")}
        wf = bound_weak_focus_c4(problem, scale=ell)
        if wf["applies"]:
            th0, why = _centre_start(wf, base, centre_c4_bound(problem, ell))
            info |= {"method": "fixed", "message": info["message"] + why}
            return th0, info
        return base, info
    delta = um - lo
    a, b = us - lo, um - us
    Bn = (delta / ell) * g.reshape(2, 1)
    ctrb = np.hstack([Bn, M @ Bn])
    eig_open = np.linalg.eigvals(M)
    try:
        K, _, E = control.lqr(M, Bn, np.eye(2), np.eye(1))
    except Exception as exc:  # python-control raises ValueError/LinAlgError/ControlArgument
        unstable = [complex(v) for v in eig_open if v.real >= 0]
        info |= {"method": "fixed",
                 "message": (f"the linearization (M, g) at (z_F*, u*) is not stabilizable by LQR "
                             f"(rank of [g, Mg] = {np.linalg.matrix_rank(ctrb)}, open-loop eigenvalues with "
                             f"Re ≥ 0: {[str(v) for v in unstable]}; {str(exc)[:120]}); start from "
                             "c = (−1, −1, 0, 0, 0)")}
        return (-1.0, -1.0, 0.0, 0.0, 0.0), info
    K = np.asarray(K, dtype=float).ravel()
    c12 = -K * delta**2 / (a * b)
    info |= {"method": "lqr", "K": K.tolist(),
             "closed_loop_eigenvalues": [str(complex(v)) for v in np.asarray(E).ravel()],
             "message": (f"LQR (Q = I, R = 1 in ξ = δz/ℓ, w = δu/Δ) on the linearization at (z_F*, u*): "
                         f"K = {np.round(K, 6).tolist()}, closed-loop eigenvalues "
                         f"{[complex(round(v.real, 6), round(v.imag, 6)) for v in np.asarray(E).ravel()]}")}
    return (float(c12[0]), float(c12[1]), 0.0, 0.0, 0.0), info


def bound_weak_focus_c4(problem: Problem, scale: float | None = None) -> dict[str, Any]:
    """c₄(θ) of the bound form when the open loop A + u*B at z_F* is a centre: a polynomial in θ.

    At a bound u* the family has u = u* + sΔ Q/(1 + Q) (s = ∓1), Q = q(ξ; c)² + q(ξ; c')²,
    ξ = δ/ℓ, so ∇λ(z_F*) = 0 and the linearization of (9) is J = A + u*B.  With
    g = B z_F* + b_u, Q = Q₂ + Q₃ + Q₄ (homogeneous parts in δ: Q₂ = (c₁ξ₁ + c₂ξ₂)² +
    (c'₁ξ₁ + c'₂ξ₂)², Q₃ = 2(c₁ξ₁ + c₂ξ₂)(c₃ξ₁² + c₄ξ₁ξ₂ + c₅ξ₂²) + (the same for c')) and
    Q/(1 + Q) = Q₂ + Q₃ + O(|δ|⁴), the closed-loop field of (9) is

        δ̇ = Jδ + sΔ Q₂ g + sΔ (Q₃ g + Q₂ Bδ) + O(|δ|⁴),

    and :func:`designkit.feedback.weak_focus.weak_focus_c4` gives the weak-focus coefficient
    c₄(θ) (V̇ = c₄V₂² + O(|δ|⁵), V₂ = δ'Pδ, P of
    :func:`~designkit.feedback.weak_focus.centre_quadratic_form`), a polynomial of degree 4 in
    θ with rational coefficients.  c₄ < 0 is what makes the target an asymptotically stable weak
    focus of (9); the training constrains it (:mod:`designkit.feedback.general_synthesis`).

    Parameters
    ----------
    problem : Problem
        A problem with u* at an input bound and a planar closed feedback subsystem.
    scale : float or None
        ℓ (default: the power of two nearest to :func:`problem_length`).

    Returns
    -------
    dict
        ``applies`` (bool: u* at a bound and J a centre, exactly), ``message``, and when it
        applies ``c4`` (sympy polynomial in ``symbols``), ``symbols`` (θ as sympy symbols, in
        the order of :func:`theta_names`), ``J`` (sympy Matrix).
    """
    fs = feedback_subsystem(problem)
    sysm = problem.system
    mode = family_mode(sysm.u_min, sysm.u_max, problem.u_target)
    if mode == "interior":
        return {"applies": False, "message": "u* is inside the input range: the family's gradient acts at "
                                             "first order, no weak focus"}
    ell = power_of_two_scale(problem_length(problem)) if scale is None else float(scale)

    def rat(M: np.ndarray) -> sp.Matrix:
        return sp.Matrix([[sp.Rational(float(v)) for v in row] for row in np.atleast_2d(M)])

    us = sp.Rational(float(problem.u_target))
    J = rat(fs.A) + us * rat(fs.B)
    if sp.simplify(J.trace()) != 0 or not sp.simplify(J.det()) > 0:
        return {"applies": False, "J": J, "message": (
            f"J = A + u*B = {J.tolist()} is not a centre (tr J = {J.trace()}, det J = {J.det()})")}
    names = theta_names(mode)
    th = sp.symbols(" ".join(f"theta_{n}" for n in names), real=True)
    d1, d2 = sp.symbols("d1 d2", real=True)
    L = sp.Rational(ell)
    X, Y = d1 / L, d2 / L
    lin1, quad1 = th[0] * X + th[1] * Y, th[2] * X**2 + th[3] * X * Y + th[4] * Y**2
    lin2, quad2 = th[5] * X + th[6] * Y, th[7] * X**2 + th[8] * X * Y + th[9] * Y**2
    Q2 = sp.expand(lin1**2 + lin2**2)
    Q3 = sp.expand(2 * lin1 * quad1 + 2 * lin2 * quad2)
    sD = (-1 if mode == "upper" else 1) * (sp.Rational(float(sysm.u_max)) - sp.Rational(float(sysm.u_min)))
    g = rat(fs.B) * sp.Matrix([sp.Rational(float(v)) for v in fs.target]) + rat(fs.b_u.reshape(-1, 1))
    Bd = rat(fs.B) * sp.Matrix([d1, d2])
    f2 = [sp.expand(sD * Q2 * g[i]) for i in range(2)]
    f3 = [sp.expand(sD * (Q3 * g[i] + Q2 * Bd[i])) for i in range(2)]
    c4 = weak_focus_c4(J, f2, f3, (d1, d2))
    return {"applies": True, "c4": c4, "symbols": th, "J": J,
            "message": "c₄(θ) of the bound form (weak focus of (9) at z_F*)"}


#: the training's bound on the weak-focus coefficient in the centre case: c₄ ℓ²/Δ ≤ −CENTRE_C4_MARGIN
CENTRE_C4_MARGIN = 8.0


def centre_c4_bound(problem: Problem, scale: float) -> float:
    """The largest c₄ the centre-case training accepts: −CENTRE_C4_MARGIN Δ/ℓ².

    c₄ has the units of u·(1/length)² (V̇ = c₄V₂², V₂ quadratic in δ, f₂ ∝ Δ Q₂ with Q₂ ∝
    |δ/ℓ|²), so the bound is stated in the family's normalized units: c₄ℓ²/Δ ≤ −8.  A strictly
    negative bound, not c₄ < 0, keeps the trained law away from the degenerate weak focus c₄ = 0
    (which the start Q = |ξ|² has on the rotor) where the decay of V is of higher order and the
    interval proof of V̇ < 0 near z_F* has no margin.  The value 8 is measured on
    ``tests/data/rotor_target_at_umin.toml`` (ℓ = ½, Δ = 2): the trained law has c₄ = −8.9 and a
    certified radius ≈ 0.003 with the bound ½, c₄ = −65 and ≈ 0.024 with 8, c₄ = −514 and ≈ 0.014
    with 32 (a larger |c₄| is bought with larger quadratic coefficients, whose higher-order terms
    then limit the quartic V sooner).

    Parameters
    ----------
    problem : Problem
        The problem (its input range Δ = u_max − u_min).
    scale : float
        ℓ.

    Returns
    -------
    float
        The bound (negative).
    """
    return -CENTRE_C4_MARGIN * (problem.system.u_max - problem.system.u_min) / float(scale) ** 2


def _centre_start(wf: dict[str, Any], base: tuple[float, ...], bound: float) -> tuple[tuple[float, ...], str]:
    """The start θ₀ = base + t e_k with c₄(θ₀) = 2·bound (c₄ is affine in each quadratic coefficient
    c₃…c₅, c'₃…c'₅ alone, since they enter Q₃ linearly and Q₂ not at all)."""
    th = wf["symbols"]
    c4 = wf["c4"]
    at = dict(zip(th, [sp.Rational(v) for v in base], strict=True))
    c_base = c4.subs(at)
    for k in (2, 4, 7, 9, 3, 8):
        slope = sp.diff(c4, th[k]).subs(at)
        if slope != 0:
            t = float((2 * sp.Rational(bound) - c_base) / slope)
            out = list(base)
            out[k] += t
            return tuple(out), (f"; the open loop A + u*B is a centre, so the target is a weak focus of (9) "
                                f"with coefficient c₄(θ) (V̇ = c₄V₂² + …): Q = ξ₁² + ξ₂² has c₄ = "
                                f"{float(c_base):.4g}, so θ_{k + 1} is set to {out[k]:.6g}, giving "
                                f"c₄ = {2 * bound:.4g} < 0 (an asymptotically stable weak focus)")
    return base, (f"; the open loop is a centre but no quadratic coefficient moves c₄ "
                  f"(= {float(c_base):.4g}) "
                  "at this start")
