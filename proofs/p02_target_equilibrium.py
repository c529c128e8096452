"""Claim (Section 2.2): the target equilibrium of (5) is z* = (r², 0, −r), not the printed (r², −r, 0)."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "target_equilibrium"
STATEMENT = (
    "At u = u_max the only equilibrium of (5) on 𝒵 is z* = (r², 0, −r) (x̃ = 0, ỹ = −r); the paper's "
    "printed z* = (r², −r, 0) is not an equilibrium."
)
METHOD = (
    "sympy: solve A z + u_max B z + b = 0 with z₁ = z₂² + z₃², u_max a positive symbol; evaluate (5) "
    "at the printed point"
)
SECTION = "Section 2.2"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.target_equilibrium()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
