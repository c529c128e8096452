"""Claim (Section 3.1): local asymptotic stability of (8) at P* through a center manifold."""

from __future__ import annotations

from designkit.certificates.local import LOCAL_STATEMENT, claim_local_stability
from designkit.claims import ClaimResult
from designkit.feedback import maillot_law
from designkit.problems import drone

CLAIM_ID = "local_stability_3_1"
STATEMENT = LOCAL_STATEMENT
METHOD = ("sympy Jacobian of (8) at P* for the paper's C^∞ law (one-sided limits of its Piecewise "
          "branches), exact Routh–Hurwitz of the ε-block with α a positive symbol, the ẑ-block for a "
          "generic law with ∇u = 0; central finite differences of the numpy field as the independent check")
SECTION = "3.1"


def check() -> ClaimResult:
    """Drone, u_max = 1, the paper's law, α = 1 (the Hurwitz test is for every α > 0)."""
    p = drone(1.0)
    return claim_local_stability(p, maillot_law(p), alpha=1.0)
