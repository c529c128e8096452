"""Lemma 1's bound on the output error and the threshold α₀ it gives (Section 3.3).

Along (8) with the paper's gain K' = (α, 2, 0), identity (10) gives ‖ε(t)‖ ≤ ‖ε(0)‖ and the first
row of the error dynamics is ε̇₁ = −αε₁ + c₁·ε_{2:} (c₁ = 2 for the drone), so

    |ε₁(t)| ≤ e^{−αt}|ε₁(0)| + c₁‖ε(0)‖(1 − e^{−αt})/α                                (Lemma 1)

and, with |ε₁(0)|, ‖ε(0)‖ ≤ ψ,

    sup_{t>τ} b_α(t)/ψ = e^{−ατ}(1 − c₁/α) + c₁/α   for α > c₁ (decreasing in t),
                       = c₁/α                       for α ≤ c₁ (increasing, not attained).

The map α ↦ sup_{t>τ} b_α(t) is strictly decreasing, so the Section 3.3 condition
k₁Gψ·sup_{t>τ} b_α(t)/ψ ≤ m holds exactly for α > α₀ (:func:`alpha_threshold`).

**Lemma 1 in a P-norm.**  For a family K(α) = K₀ + αK₁ with PK₁ = νC' (ν > 0, one output) the
output error e = Cε obeys ė = −ανWe + CM₀(u)ε with W = CP⁻¹C' and M₀ = A + uB − K₀C, and
w = |e|_{W⁻¹} ≤ ‖ε‖_P ≤ ψ obeys ẇ ≤ −αμw + cψ with μ = νλ_min(W)
(:func:`designkit.certificates.semiglobal.pnorm_constants`): the same bound with the rate α
replaced by αμ, w(t)/ψ ≤ ``lemma1_bound(αμ, τ, c)``.  The threshold of the rescaled chain,
a₀ = :func:`alpha_threshold`, is a threshold on αμ, so α₀ = a₀/μ (:func:`lemma1_bound_iv`
encloses the bound at αμ with ``rate_factor`` = μ).  For the paper's family μ = 1.

This module is the bottom of the semi-global chain: it needs no certificate, no cell and no
simulator, so the strict-W search (:mod:`designkit.certificates.strict_search`), the Theorem 2
certificate (:mod:`designkit.certificates.semiglobal`) and the analyses above them all import it.
"""

from __future__ import annotations

import math
from typing import Any

from mpmath import iv
from scipy.optimize import brentq

__all__ = ["lemma1_bound", "lemma1_bound_iv", "alpha_threshold"]


def lemma1_bound(alpha: float, tau: float, c1: float = 2.0) -> float:
    """sup_{t>τ} [e^{−αt} + c₁(1 − e^{−αt})/α]: Lemma 1's bound on |ε₁(t)|/ψ after τ.

    For α ≤ c₁ the bracket increases to c₁/α (its supremum, not attained); for α > c₁ it
    decreases, so the supremum is its value at t = τ.

    Parameters
    ----------
    alpha : float
        The observer's tuning parameter α > 0 (K' = (α, 2, 0)).
    tau : float
        The time τ ≥ 0 after which the bound is taken.
    c1 : float, optional
        The constant of ε̇₁ = −αε₁ + c₁·ε_{2:} (2 for the drone).

    Returns
    -------
    float
        sup_{t>τ} b_α(t)/ψ.

    Raises
    ------
    ValueError
        If α ≤ 0 or τ < 0.
    """
    if not (alpha > 0 and tau >= 0):
        raise ValueError(f"alpha must be > 0 and tau >= 0; got alpha={alpha!r}, tau={tau!r}")
    if alpha <= c1:
        return c1 / alpha
    return math.exp(-alpha * tau) * (1 - c1 / alpha) + c1 / alpha


def lemma1_bound_iv(alpha: float, tau: float, c1: float, rate_factor: float = 1.0) -> Any:
    """:func:`lemma1_bound` at the rate αμ in ``mpmath.iv`` interval arithmetic (an enclosure).

    With ``rate_factor`` μ ≠ 1 the rate a = αμ is itself an interval (the product is enclosed);
    where it straddles c₁ both branches are enclosed and their hull returned (each branch is an
    upper bound of the supremum on its side, and the supremum is continuous in a).

    Parameters
    ----------
    alpha : float
        α > 0.
    tau : float
        τ ≥ 0.
    c1 : float
        The constant c₁ of Lemma 1 (c of the P-norm chain).
    rate_factor : float, optional
        μ > 0 of the P-norm chain (the rate of Lemma 1 is αμ); 1 for the paper's family.

    Returns
    -------
    mpmath.iv.mpf
        An interval containing sup_{t>τ} b_{αμ}(t)/ψ (exp enclosed by mpmath's interval exp).
    """
    if rate_factor == 1.0:
        a = iv.mpf(alpha)
        if alpha <= c1:
            return iv.mpf(c1) / a
        return iv.exp(-a * iv.mpf(tau)) * (1 - iv.mpf(c1) / a) + iv.mpf(c1) / a
    a = iv.mpf(alpha) * iv.mpf(rate_factor)
    low = iv.mpf(c1) / a
    high = iv.exp(-a * iv.mpf(tau)) * (1 - iv.mpf(c1) / a) + iv.mpf(c1) / a
    if a.b <= c1:
        return low
    if a.a > c1:
        return high
    return iv.mpf([min(low.a, high.a), max(low.b, high.b)])


def alpha_threshold(*, m: float, G: float, psi: float, tau: float, k1: float = 2.0, c1: float = 2.0
                    ) -> float:
    """The smallest α₀ with k₁ G ψ · lemma1_bound(α, τ) ≤ m for all α > α₀ (k₁ = 2 for (8)).

    With θ = m/(k₁Gψ): if θ ≥ 1, α₀ = c₁/θ (closed form, the α ≤ c₁ branch); else the root of
    lemma1_bound(α, τ) = θ on (c₁, ∞) by Brent's method to 1e−12 relative, then moved up by
    1e−9 relative so that the inequality holds strictly at the returned value.

    Parameters
    ----------
    m : float
        inf −L_f V on the annulus D_{k+1} \\ D_k (certified lower bound).
    G : float
        sup |∂V/∂x̃| on the annulus (certified upper bound).
    psi : float
        ψ ≥ ‖ε(0)‖, the radius of the initial errors in B.
    tau : float
        τ: the time during which Π(ẑ(t)) stays in D_{k+1} whatever α.
    k1 : float, optional
        The injection gain of ε₁ into the feedback coordinates (2 for (8)).
    c1 : float, optional
        The constant c₁ of Lemma 1 (2 for the drone).

    Returns
    -------
    float
        α₀ (an upper bound of the exact threshold), or ∞ when m ≤ 0 or an input is degenerate.
    """
    if not (m > 0 and G > 0 and psi > 0 and tau > 0) or not all(
            math.isfinite(v) for v in (m, G, psi, tau)):
        return math.inf
    theta = m / (k1 * G * psi)
    if theta >= 1:
        return c1 / theta * (1 + 1e-9)

    def _gap(a: float) -> float:
        return lemma1_bound(a, tau, c1) - theta

    hi = 2 * c1
    while _gap(hi) > 0:
        hi *= 2
        if hi > 1e15:
            return math.inf
    return brentq(_gap, c1, hi, xtol=1e-14, rtol=1e-13) * (1 + 1e-9)
