"""Claim (Section 3.1–3.2): (C, A − A' + uB − α e₁₁) is observable at u = ±u_max for every α > 0."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "observability_pm_umax"
STATEMENT = (
    "The pair (C, A − A' + uB − α e₁₁) is observable at u = ±u_max for every α > 0; it is not at u = "
    "0."
)
METHOD = (
    "sympy: determinant of the observability matrix, exact polynomial in (u, α) (= 4u); sign decided "
    "from u_max > 0, α > 0; value 0 at u = 0"
)
SECTION = "Section 3.1-3.2"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.observability_identity()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
