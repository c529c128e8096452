"""Claim: Section 3.3 made constructive — a certified α₀ for a bounded set B."""

from __future__ import annotations

from typing import Any

from designkit.claims import ClaimResult, timed_check

CLAIM_ID = "sec33_alpha0"
STATEMENT = (
    "For the paper's law, u_max = 1, B = {z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k ⊇ {x̄² + ȳ² ≤ 9}, ‖ε(0)‖ ≤ 1}: with "
    "R, dist(D_k, ∁D_{k+1}), τ = dist/(R + 1), m, G certified, every α > α₀ gives "
    "2|ε₁(t)|G < m for t > τ, so Π(ẑ(t)) stays in D_{k+1}; (10) holds for all |u| ≤ u_max and "
    "(C, A ± u_max B − KC) is observable for all α > 0 (needed by Sections 3.1–3.2)."
)
METHOD = (
    "designkit.certificates.semiglobal: interval cells for R, sup|∇W| (dist) and m, G; Lemma 1 "
    "threshold by Brent's method; verify(): the cell certificate's verify, mpmath.iv re-evaluation "
    "of R on the critical cells and of dist, τ and the α₀ inequality; exact sympy for (10) and the "
    "observability determinant 4u"
)
SECTION = "Section 3.3 (with 3.1–3.2)"


def _body() -> tuple[bool, dict[str, Any], float | None]:
    from designkit.certificates.semiglobal import semiglobal_certificate
    from designkit.feedback import maillot_law
    from designkit.problems import drone

    p = drone(1.0)
    sg = semiglobal_certificate(p, maillot_law(p), psi=1.0, level=9.0, quick=True, family="beta")
    v = sg.verify()
    es = sg.checks["error_structure"]
    ok = bool(sg.status == "ok" and v.verified and es["identity_10"]
              and all(o["observable_for_all_alpha_gt_0"] for o in es["observability"].values()))
    return ok, {"alpha_0": sg.alpha_0, "R": sg.R, "dist": sg.dist, "tau": sg.tau, "m": sg.m,
                "G": sg.G, "levels": list(sg.levels), "observability_det": es["observability_det"],
                "local": sg.checks.get("local"), "verification": v.message,
                "guarantee": sg.guarantee}, v.margin


def check() -> ClaimResult:
    """Run the check of this claim.

    Returns
    -------
    ClaimResult
        PASS/FAIL with the evidence and the margin (see ``STATEMENT`` and ``METHOD``).
    """
    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, _body)
