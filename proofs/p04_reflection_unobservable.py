"""Claim (Section 2.1): the reflection ỹ → −ỹ makes (4) unobservable at u = 0."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "reflection_u0"
STATEMENT = (
    "The reflection ỹ → −ỹ maps trajectories of (4) with input u to trajectories with input −u and "
    "the same output; at u = 0, (x̃₀, ỹ₀) and (x̃₀, −ỹ₀) are indistinguishable."
)
METHOD = (
    "sympy: residuals of the reflected curve in (4) with inputs −u and u, for an arbitrary u(t); "
    "explicit u = 0 outputs (x̃₀ + t)² + ỹ₀² from both initial states"
)
SECTION = "Section 2.1"


def check() -> ClaimResult:
    """Run the exact derivation and report its residuals and intermediate steps as evidence."""

    def body() -> tuple[bool, dict, float | None]:
        result = identities.reflection_symmetry()
        return result.holds, result.to_dict(), math.inf if result.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
