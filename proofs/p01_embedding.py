"""Claim: the state-affine embedding (5) and its invariant manifold 𝒵, from (4) and from (1)."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone_identities as identities

CLAIM_ID = "embedding_5"
STATEMENT = (
    "Closing the Lie derivatives of h = x̃² + ỹ² along (4) gives z = (x̃² + ỹ², x̃, ỹ) and exactly the "
    "paper's A, B, b, C of (5); 𝒵 = {z₁ = z₂² + z₃²} is invariant; embedding (1) with h = x² + y² gives "
    "an equivalent system (z⁽¹⁾ = T z, T constant invertible)."
)
METHOD = (
    "sympy: designkit.symbolic.embed (Lie-derivative closure, trig canonical form), exact comparison "
    "with the printed matrices, embedding identity as polynomials, Gröbner normal form of d/dt of the "
    "relation, and the similarity T A T⁻¹, T B T⁻¹, T b, C T⁻¹ for the embedding of (1)"
)
SECTION = "Section 2.1, (5)"


def check() -> ClaimResult:
    """Three derivations: embedding of (4), invariance of 𝒵, equivalence with the embedding of (1)."""

    def body() -> tuple[bool, dict, float | None]:
        parts = [identities.embedding_identity(), identities.manifold_invariance(),
                 identities.embedding_equivalence()]
        ok = all(p.holds for p in parts)
        evidence = {p.name: p.to_dict() for p in parts}
        return ok, evidence, math.inf if ok else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
