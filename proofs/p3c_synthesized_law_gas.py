"""Claim: every member of the structured C² family — in particular the shipped synthesized law — is GAS."""

from __future__ import annotations

import math

import sympy as sp

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import half_plane_gas_certificate, recommended_law
from designkit.feedback.gas import lyapunov_identity, rotation_invariant_set_check
from designkit.problems import drone

CLAIM_ID = "feedback_synthesized_law_gas"
STATEMENT = (
    "For every θ, the structured law u = u_max(1 − 2T/(1+T)), T = m³N/D, m = max(0, −x̄/r), "
    "N = e^{a0} + (a1 + a2Y + a3m)², D = e^{b0} + e^{b1}(X² + Y²) + m³(e^{b2} + (b3 + b4Y + b5m)²) is "
    "bounded (−u_max < u ≤ u_max), equals u_max on {x̄ ≥ 0}, is below u_max on {x̄ < 0}, and makes "
    "(0, −r) GAS for (9) by V = x̄² + ȳ² and LaSalle; so is the shipped synthesized law (any u_max)."
)
METHOD = (
    "exact sympy with θ symbolic (e^{a0}, e^{b0}, e^{b1}, e^{b2} positive symbols, a1…a3, b3…b5 real): "
    "u_max − u = 2u_max m³N/(D + m³N) and u_max + u = 2u_max D/(D + m³N) are positive for m = p > 0, and "
    "equal the family's rational branch identically; plus the structural certificate of the shipped "
    "law (exact rationals of its float coefficients) for u_max ∈ {0.5, 1, 2}"
)
SECTION = "feedback design (issue 5): structural GAS of the synthesized family"


def check() -> ClaimResult:
    """Symbolic-θ positivity and the per-law certificates."""

    def body() -> tuple[bool, dict, float | None]:
        p = sp.Symbol("p", positive=True)  # m = −X > 0
        Y = sp.Symbol("Y", real=True)
        U = sp.Symbol("u_max", positive=True)
        eA0, eB0, eB1, eB2 = sp.symbols("eA0 eB0 eB1 eB2", positive=True)
        a1, a2, a3, b3, b4, b5 = sp.symbols("a1 a2 a3 b3 b4 b5", real=True)
        N = eA0 + (a1 + a2 * Y + a3 * p) ** 2
        D = eB0 + eB1 * (p**2 + Y**2) + p**3 * (eB2 + (b3 + b4 * Y + b5 * p) ** 2)
        q = p**3 * N
        branch = U * (D - q) / (D + q)
        gap_hi = 2 * U * q / (D + q)  # u_max − u
        gap_lo = 2 * U * D / (D + q)  # u + u_max
        ident = (sp.cancel(U - branch - gap_hi) == 0, sp.cancel(branch + U - gap_lo) == 0)
        positive = (gap_hi.is_positive, gap_lo.is_positive)
        ev: dict = {"u_max - u": str(gap_hi), "u_max + u": str(gap_lo),
                    "identities": list(ident), "positive": [str(v) for v in positive]}
        ok = all(ident) and all(v is True for v in positive)
        generic = drone(1.0)
        ev["lyapunov_identity"] = lyapunov_identity(generic)["detail"]
        ev["invariant_set"] = rotation_invariant_set_check(generic)["detail"]
        for um in (0.5, 1.0, 2.0):
            prob = drone(um)
            law = recommended_law(prob)
            cert = half_plane_gas_certificate(prob, law)
            ev[f"shipped law, u_max={um:g}"] = cert["message"]
            ok = ok and cert["ok"] and law.smoothness == 2
        return ok, ev, math.inf if ok else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
