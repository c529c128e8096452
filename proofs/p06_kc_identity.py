"""Claim (Section 3.1): KC = A' + α e₁₁."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "kc_identity"
STATEMENT = "With K' = (α, 2, 0): KC = A' + α e₁₁."
METHOD = (
    "sympy: exact matrix identity in the symbol α > 0, with A, C derived by the embedding; also (αI +"
    " A')C' = (α, 2, 0)'"
)
SECTION = "Section 3.1"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.kc_identity()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
