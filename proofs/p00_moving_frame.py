"""Claim (Section 2.1): the moving frame (3) turns model (1) into (4)."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "moving_frame_4"
STATEMENT = (
    "In the moving frame (3), model (1) becomes (4): d/dt x̃ = u ỹ + 1, d/dt ỹ = −u x̃, with x² + y² "
    "= x̃² + ỹ²."
)
METHOD = (
    "sympy: Jacobian of (3) times (1) with (x, y) = R(θ)'(x̃, ỹ) substituted, and independently the "
    "chain rule along a trajectory of (1); both compared exactly with the paper's (4)"
)
SECTION = "Section 2.1, (3)-(4)"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.moving_frame_identity()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
