"""Claim: W = V₀ + μ(ρȳ − βx̄ȳ) is a strict Lyapunov function of (9) on an annulus (m > 0)."""

from __future__ import annotations

from typing import Any

from designkit.claims import ClaimResult, timed_check

CLAIM_ID = "sec33_strict_lyapunov"
STATEMENT = (
    "For the paper's law and u_max = 1 there are μ, β with L_f W ≤ −m < 0 and |∂W/∂x̃| ≤ G on "
    "D_{k+1} ∖ D_k, W = ρ²(1 + μ(cos φ − (β/2) sin 2φ)), D_k ⊇ {x̄² + ȳ² ≤ 9}; the polar identity "
    "Ẇ = 2x̄κ(1 + μh) + μh'(ρ²u + ȳκ), κ = 1 − r u, holds exactly."
)
METHOD = (
    "sympy: the polar identity for L_f W (symbolic u); numpy outward-rounded interval cells "
    "(naive ∩ centered form, adaptive bisection) for m and G; verify(): exact dyadic tiling + "
    "mpmath.iv on the critical and sampled cells"
)
SECTION = "Section 3.3"


def _body() -> tuple[bool, dict[str, Any], float | None]:
    import sympy as sp

    from designkit.certificates.feedback_field import XT, YT, feedback_field
    from designkit.certificates.strict_search import certify_strict_lyapunov
    from designkit.feedback import maillot_law
    from designkit.problems import drone

    p = drone(1.0)
    law = maillot_law(p)
    cert = certify_strict_lyapunov(p, law, level=9.0, psi=1.0, quick=True, family="beta")
    mu, beta = sp.Rational(cert.data["mu"]), sp.Rational(cert.data["beta"])
    u = sp.Symbol("u", real=True)
    ff = feedback_field(p)
    W = cert.V
    lf = sp.diff(W, XT) * (ff.f0[0] + u * ff.f1[0]) + sp.diff(W, YT) * (ff.f0[1] + u * ff.f1[1])
    xb, yb = XT, YT + 1
    rho = sp.sqrt(xb**2 + yb**2)
    sin, cos = xb / rho, yb / rho
    h = cos - beta * sin * cos
    hp = -sin - beta * (cos**2 - sin**2)
    kap = 1 - u
    polar = 2 * xb * kap * (1 + mu * h) + mu * hp * (rho**2 * u + yb * kap)
    identity = sp.simplify(sp.expand(lf - polar)) == 0
    v = cert.verify()
    ok = bool(identity and cert.status == "verified_bound" and cert.m > 0 and v.verified)
    return ok, {"V": str(W), "levels": list(cert.levels), "m": cert.m, "m_sampled": cert.m_sampled,
                "G": cert.G, "polar_identity": bool(identity), "verified": v.verified,
                "verification": v.message}, cert.m


def check() -> ClaimResult:
    """Run the check of this claim.

    Returns
    -------
    ClaimResult
        PASS/FAIL with the evidence and the margin (see ``STATEMENT`` and ``METHOD``).
    """
    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, _body)
