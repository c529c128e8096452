"""Strict Lyapunov candidates W for the feedback system (9): the β family and the harmonic family.

For the structured laws (u = u_max on {x̄ ≥ 0}, u < u_max on {x̄ < 0}: the paper's law and the
smooth-step family) V₀ = x̄² + ȳ² has L_f V₀ = 2x̄κ with κ = 1 − r u ≥ 0, which vanishes on
{x̄ ≥ 0}: m = 0, no α₀.  In polar coordinates about the target, x̄ = ρ sin φ, ȳ = ρ cos φ, one has
ρρ̇ = x̄κ and ρ²φ̇ = ρ²u + ȳκ.  designkit uses

    W = ρ² (1 + μ h(φ)),   h(φ) = cos φ − (β/2) sin 2φ,   i.e.   W = V₀ + μ (ρ ȳ − β x̄ ȳ),

    Ẇ = L_f W = 2x̄κ (1 + μh) + μ h'(φ)(ρ²u + ȳκ),   h' = −sin φ − β cos 2φ.

With 0 < β < 1, h' = 2β sin²φ − sin φ − β < 0 for sin φ ∈ [0, 1] (the right half-plane, where
u = u_max, κ = 0 and Ẇ = μ h' ρ² u_max < 0), and h' > 0 only where sin φ < s₋ ≈ −β, deep in the
left half-plane, where −2x̄κ > 0 dominates for μ small enough on a bounded annulus.  W is smooth
away from the target and 1 + μh > 0 when μ(1 + β/2) < 1.

The harmonic family W = ρ²(1 + h(φ)) with h a trigonometric polynomial of order J contains the
β family (a₁ = μ, b₂ = −μβ/2).  This module holds the candidates and the rigorous ranges of h
they rest on; the choice of their parameters for the smallest α₀ is
:mod:`designkit.certificates.strict_search`, their certification :mod:`designkit.certificates.cells`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.feedback_field import XT, YT
from designkit.systems import Problem

__all__ = [
    "strict_lyapunov_candidate",
    "h_range",
    "HARMONIC_ORDER",
    "harmonic_h",
    "harmonic_h_range",
    "harmonic_lyapunov_candidate",
]


def _exact(v: float) -> sp.Rational:
    return sp.Rational(float(v))  # exact binary value


def strict_lyapunov_candidate(problem: Problem, mu: float, beta: float) -> sp.Expr:
    """W = x̄² + ȳ² + μ(ρȳ − βx̄ȳ) = ρ²(1 + μ(cos φ − (β/2) sin 2φ)), in the symbols xt, yt.

    x̄ = x̃ − x̃*, ȳ = ỹ − ỹ* about the target (0, −r).  Requires 0 < β < 1 and 0 < μ(1 + β/2) < 1.

    Parameters
    ----------
    problem : Problem
        The problem (its feedback target).
    mu : float
        μ, with 0 < μ(1 + β/2) < 1.
    beta : float
        β ∈ (0, 1).

    Returns
    -------
    sympy expression
        W in the symbols ``xt``, ``yt`` (the parameters as exact binary rationals).

    Raises
    ------
    ValueError
        If β ∉ (0, 1) or μ(1 + β/2) ∉ (0, 1).
    """
    mu, beta = float(mu), float(beta)
    if not (0.0 < beta < 1.0):
        raise ValueError(f"beta must lie in (0, 1); got beta={beta!r}")
    if not (mu > 0 and mu * (1 + beta / 2) < 1):
        raise ValueError(f"mu must satisfy 0 < mu (1 + beta/2) < 1; got mu={mu!r}, beta={beta!r}")
    t1, t2 = (float(v) for v in problem.feedback_target)
    xb = XT - _exact(t1)
    yb = YT - _exact(t2)
    rho = sp.sqrt(xb**2 + yb**2)
    return xb**2 + yb**2 + _exact(mu) * (rho * yb - _exact(beta) * xb * yb)


def h_range(beta: float, n: int = 20001) -> tuple[float, float]:
    """Rigorous bounds [h⁻, h⁺] ⊇ h([0, 2π]) for h = cos φ − (β/2) sin 2φ.

    Method: values on a uniform grid of n points, widened by the Lipschitz bound
    |h'| ≤ 1 + β times half the spacing, plus 1e-12 for the float evaluation.

    Parameters
    ----------
    beta : float
        β.
    n : int, optional
        Number of grid points on [0, 2π].

    Returns
    -------
    (float, float)
        h⁻ ≤ min h and h⁺ ≥ max h.
    """
    phi = np.linspace(0.0, 2 * np.pi, n)
    h = np.cos(phi) - 0.5 * beta * np.sin(2 * phi)
    pad = (1 + beta) * (2 * np.pi / (n - 1)) / 2 + 1e-12
    return float(h.min() - pad), float(h.max() + pad)



# ---------------------------------------------------------------------------------------------
# The harmonic family W = ρ²(1 + h(φ)), h a trigonometric polynomial (chosen by a linear program)
# ---------------------------------------------------------------------------------------------

HARMONIC_ORDER = 4


def harmonic_h(coeffs: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h(φ) = Σ_j a_j cos jφ + b_j sin jφ and h'(φ); ``coeffs`` = (a₁, b₁, …, a_J, b_J).

    Parameters
    ----------
    coeffs : array_like
        (a₁, b₁, …, a_J, b_J).
    phi : ndarray
        Angles φ.

    Returns
    -------
    (ndarray, ndarray)
        h(φ) and h'(φ).
    """
    c = np.asarray(coeffs, float)
    h = np.zeros_like(phi)
    hp = np.zeros_like(phi)
    for j in range(1, len(c) // 2 + 1):
        a, b = c[2 * j - 2], c[2 * j - 1]
        h += a * np.cos(j * phi) + b * np.sin(j * phi)
        hp += j * (-a * np.sin(j * phi) + b * np.cos(j * phi))
    return h, hp


def harmonic_h_range(coeffs: np.ndarray, n: int = 20001) -> tuple[float, float]:
    """Rigorous [h⁻, h⁺] ⊇ h([0, 2π]): grid of n values widened by sup|h'| · spacing/2 + 1e-12,
    with sup|h'| ≤ Σ_j j(|a_j| + |b_j|).

    Parameters
    ----------
    coeffs : array_like
        (a₁, b₁, …, a_J, b_J).
    n : int, optional
        Number of grid points on [0, 2π].

    Returns
    -------
    (float, float)
        h⁻ ≤ min h and h⁺ ≥ max h.
    """
    c = np.asarray(coeffs, float)
    phi = np.linspace(0.0, 2 * np.pi, n)
    h, _ = harmonic_h(c, phi)
    lip = sum(j * (abs(c[2 * j - 2]) + abs(c[2 * j - 1])) for j in range(1, len(c) // 2 + 1))
    pad = lip * (2 * np.pi / (n - 1)) / 2 + 1e-12
    return float(h.min() - pad), float(h.max() + pad)


def harmonic_lyapunov_candidate(problem: Problem, coeffs: Any) -> sp.Expr:
    """W = ρ²(1 + Σ_j a_j cos jφ + b_j sin jφ) in xt, yt, with x̄ = ρ sin φ, ȳ = ρ cos φ:

    ρ² cos jφ = ρ^{2−j} Re (ȳ + i x̄)^j,   ρ² sin jφ = ρ^{2−j} Im (ȳ + i x̄)^j.

    The β family is the case a₁ = μ, b₂ = −μβ/2.  Requires max |h| < 1 (W > 0 off the target).

    Parameters
    ----------
    problem : Problem
        The problem (its feedback target).
    coeffs : array_like
        (a₁, b₁, …, a_J, b_J), finite, with max |h| < 1.

    Returns
    -------
    sympy expression
        W in the symbols ``xt``, ``yt``.

    Raises
    ------
    ValueError
        If the coefficients are not 2J finite numbers or give |h| ≥ 1 somewhere.
    """
    c = [float(v) for v in np.asarray(coeffs, float).ravel()]
    if len(c) % 2 or not c or not all(math.isfinite(v) for v in c):
        raise ValueError(f"coeffs must be 2J finite numbers (a1, b1, ..., aJ, bJ); got {coeffs!r}")
    hm, hp = harmonic_h_range(np.array(c))
    if not (hm > -1 and hp < 1):
        raise ValueError(f"coeffs give h ∈ [{hm:.3g}, {hp:.3g}]; need |h| < 1 so that W > 0")
    t1, t2 = (float(v) for v in problem.feedback_target)
    xb = XT - _exact(t1)
    yb = YT - _exact(t2)
    rho2 = xb**2 + yb**2
    W = rho2
    for j in range(1, len(c) // 2 + 1):
        re, im = sp.expand((yb + sp.I * xb) ** j).as_real_imag()
        fac = rho2 ** sp.Rational(2 - j, 2)
        a, b = _exact(c[2 * j - 2]), _exact(c[2 * j - 1])
        if a != 0:
            W += a * fac * re
        if b != 0:
            W += b * fac * im
    return W


