"""Claim (Section 3): the error dynamics (8) follow from (7) on ℝ³ × 𝒵."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "error_dynamics_8"
STATEMENT = "In the coordinates (ε, ẑ₂, ẑ₃) of ℝ³ × 𝒵, the coupled system (7) is (8)."
METHOD = (
    "sympy: push-forward of (7) by Ψ(ẑ, z₂, z₃) = (ẑ − z, ẑ₂, ẑ₃) (det DΨ = 1, explicit inverse) "
    "compared exactly with the right-hand side of (8), pointwise in u"
)
SECTION = "Section 3, (7)-(8)"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.error_dynamics_identity()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
