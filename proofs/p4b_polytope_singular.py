"""Claim (Sections 2.1, 3.2): no common quadratic error decay on u ∈ {−u_max, u_max}."""

from __future__ import annotations

from designkit.certificates.observer import POLYTOPE_STATEMENT, claim_polytope_singular
from designkit.claims import ClaimResult
from designkit.problems import drone

CLAIM_ID = "observer_polytope_singular"
STATEMENT = POLYTOPE_STATEMENT
METHOD = ("dual SDP (cvxpy + Clarabel) of the strict common-P LMI at ±u_max, rounded to rationals; "
          "exact LDLᵀ of Zᵢ and of Σ(MᵢZᵢ + ZᵢMᵢ') and exact trace over ℚ, for α ∈ {0.5, 1, 3, 30}")
SECTION = "2.1 (u = 0 unobservable), 3.2"


def check() -> ClaimResult:
    """The singular input u = 0 made visible as an LMI fact, for several α."""
    return claim_polytope_singular(drone(1.0).system)
