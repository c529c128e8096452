"""Claim: the smooth-step family u = u_max(1 − 2 t^k/(1 + t^k)) is C^{k−1} and GAS like the paper's law."""

from __future__ import annotations

import math

import sympy as sp

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import half_plane_gas_certificate, smooth_step_law
from designkit.problems import drone

CLAIM_ID = "feedback_smooth_step_gas"
STATEMENT = (
    "For every k ≥ 1 and w > 0, u = u_max(1 − 2s), s = t^k/(1 + t^k), t = max(0, −x̄/(w r)) is bounded "
    "(−u_max < u ≤ u_max), equals u_max on {x̄ ≥ 0}, is C^{k−1} and not C^k at x̄ = 0, and makes (0, −r) "
    "GAS for (9) by V = x̄² + ȳ², V̇ = 4x̄ s ≤ 0 and LaSalle (the baseline is k = 3, w = 0.3)."
)
METHOD = (
    "exact sympy: the structural certificate (V̇ identity, u_max − u = 2u_max t^k/(1+t^k) > 0 for "
    "x̄ = −p < 0, rotation step) for k ∈ {1, 2, 3, 4}, w ∈ {0.3, 1}, u_max ∈ {1, 2}; smoothness: the "
    "one-sided derivatives of order j at x̄ = 0 of the left branch vanish for j < k and not for j = k"
)
SECTION = "feedback design; same argument as ref. [18]"


def check() -> ClaimResult:
    """Certificate per member and the exact order of contact at x̄ = 0."""

    def body() -> tuple[bool, dict, float | None]:
        ev: dict = {}
        ok = True
        x = sp.Symbol("xt", real=True)
        for um in (1.0, 2.0):
            p = drone(um)
            for k in (1, 2, 3, 4):
                for w in (0.3, 1.0):
                    law = smooth_step_law(p, k=k, w=w)
                    cert = half_plane_gas_certificate(p, law)
                    left = law.sympy(x, sp.Symbol("yt", real=True)).args[1][0]
                    # the right branch is constant, so C^j at 0 ⇔ the left branch's derivatives of
                    # order 1..j vanish at 0 (order 0: left(0) = u_max)
                    orders = [sp.simplify(sp.diff(left, x, j).subs(x, 0)) for j in range(0, k + 1)]
                    contact_ok = (sp.simplify(orders[0] - sp.Rational(um)) == 0
                                  and all(o == 0 for o in orders[1:k]) and orders[k] != 0)
                    ok = ok and cert["ok"] and contact_ok and law.smoothness == k - 1
                    ev[f"u_max={um:g}, k={k}, w={w:g}"] = {
                        "gas": cert["ok"], "derivatives_at_0": [str(o) for o in orders],
                        "C^(k-1) and not C^k": contact_ok}
        return ok, ev, math.inf if ok else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
