"""Claim: V₀ = x̄² + ȳ² is not a strict Lyapunov function of (9) for the paper's law (m = 0)."""

from __future__ import annotations

from typing import Any

from designkit.claims import ClaimResult, timed_check

CLAIM_ID = "sec33_v0_not_strict"
STATEMENT = (
    "For the paper's law (u = u_max on x̄ ≥ 0), L_f V₀ = 2x̄(1 − r u) vanishes on {x̄ ≥ 0}, so "
    "m = inf_{D_{k+1}∖D_k} |L_f V₀| = 0 on every annulus: Section 3.3 needs another, strict V."
)
METHOD = (
    "interval cell engine (designkit.certificates.cells) on the annulus {9 ≤ V₀ ≤ 16}, u_max = 1: "
    "status 'not_strict' with a witness point in {x̄ ≥ 0}; plus the exact sympy identity "
    "L_f V₀ = 2x̄(1 − r u)"
)
SECTION = "Section 3.3"


def _body() -> tuple[bool, dict[str, Any], float | None]:
    import sympy as sp

    from designkit.certificates.cells import certify_lyapunov_cells
    from designkit.certificates.feedback_field import XT, YT, feedback_field
    from designkit.feedback import maillot_law
    from designkit.problems import drone

    p = drone(1.0)
    law = maillot_law(p)
    u = sp.Symbol("u", real=True)
    ff = feedback_field(p)
    V0 = XT**2 + (YT + 1) ** 2
    lf = sp.expand(sp.diff(V0, XT) * (ff.f0[0] + u * ff.f1[0]) + sp.diff(V0, YT) * (ff.f0[1] + u * ff.f1[1]))
    identity = sp.simplify(lf - 2 * XT * (1 - u)) == 0
    cert = certify_lyapunov_cells(p, law, V0, (9.0, 16.0))
    ok = identity and cert.status == "not_strict" and cert.m == 0.0 and cert.witness[0] >= 0
    return ok, {"L_f V0": str(sp.factor(lf)), "status": cert.status, "witness": cert.witness,
                "message": cert.message}, None


def check() -> ClaimResult:
    """Run the check of this claim.

    Returns
    -------
    ClaimResult
        PASS/FAIL with the evidence and the margin (see ``STATEMENT`` and ``METHOD``).
    """
    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, _body)
