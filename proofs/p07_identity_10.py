"""Claim (Section 3.1): identity (10), ½ d/dt ‖ε‖² = −α ε₁² for every u."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "identity_10"
STATEMENT = "½ d/dt ‖ε‖² = ε'Aε − ε'KCε = −α ε₁² along ε̇ = (A + uB − KC)ε, for every u."
METHOD = "sympy: ε'(A + uB − KC)ε + α ε₁² expands to the zero polynomial in (ε, u, α)"
SECTION = "Section 3.1, (10)"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.lyapunov_identity()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
