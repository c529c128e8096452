"""Claim (Section 2.1): rotations make (1) not locally weakly observable."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "rotational_symmetry"
STATEMENT = (
    "Rotating a trajectory of (1) by any θ₀ gives a trajectory with the same input and the same "
    "output x² + y²: (1) is not locally weakly observable."
)
METHOD = (
    "sympy: d/dt of the rotated curve minus (1) at the rotated state, after substituting (1), "
    "simplifies to 0 for an arbitrary input u(t); output difference 0; orbit tangent (−y, x, 1) ≠ 0"
)
SECTION = "Section 2.1"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.rotational_symmetry()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
