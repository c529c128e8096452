"""Claim (Section 2.2, the paper's reference [18]): the paper's smooth law makes (0, −r) GAS for (9)."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import half_plane_gas_certificate, maillot_law
from designkit.problems import drone

CLAIM_ID = "feedback_paper_law_gas"
STATEMENT = (
    "The paper's C∞ law u = u_max on x̄ ≥ 0, u = a + (u_max − a)/(1 + exp(1/(x̄+ε) + 1/x̄)) on −ε < x̄ < 0, "
    "u = a on x̄ ≤ −ε (a < u_max, ε > 0) is a smooth stabilizing feedback at the target for (9): with "
    "V = x̄² + ȳ², V̇ = 2x̄(1 − r u) ≤ 0, = 0 exactly on {x̄ ≥ 0}, where the flow is the rotation about "
    "(0, −r), which leaves the half-plane unless at the target; GAS by LaSalle."
)
METHOD = (
    "exact sympy on (9) derived from the embedding: V̇ ≡ 2r x̄ (u_max − u) for a free input u; the law's "
    "sympy branch equals u_max on {x̄ ≥ 0}; u_max − u is positive on every branch of {x̄ < 0} "
    "(e^g replaced by a positive symbol); M = A + u_max B is skew, invertible, (e₁', M) observable; "
    "for u_max ∈ {1, 2} and (a, ε) ∈ {(0.1, 2), (−1, 0.5)}"
)
SECTION = "Section 2.2, smooth stabilizing feedback; ref. [18]"


def check() -> ClaimResult:
    """Run the structural certificate for the paper's law at several (u_max, a, ε)."""

    def body() -> tuple[bool, dict, float | None]:
        ev = {}
        ok = True
        for um in (1.0, 2.0):
            p = drone(um)
            for a, eps in ((0.1, 2.0), (-um, 0.5)):
                cert = half_plane_gas_certificate(p, maillot_law(p, a=a, eps=eps))
                ev[f"u_max={um:g}, a={a:g}, eps={eps:g}"] = {k: s["detail"] for k, s in cert["steps"].items()}
                ok = ok and cert["ok"]
        ev["note"] = ("the law is infinitely flat at x̄ = 0 (u_max − u vanishes to all orders), so V̇ is tiny "
                      "near the target: simulations converge very slowly (none of 200 states reaches 0.05 r "
                      "within t = 3000 in benchmarks/feedback.py)")
        return ok, ev, math.inf if ok else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
