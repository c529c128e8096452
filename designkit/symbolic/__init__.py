"""Symbolic derivations for any state-affine system: moving frame (4), embedding (5), identities.

* :func:`moving_frame_reduction` — (1) → (4) by the rotation (3);
* :func:`embed` — the state-affine embedding (5) by closing the Lie derivatives of the output;
  :func:`embed_coordinates` — the matrices of (5) that given coordinates z(x) satisfy;
* :mod:`designkit.symbolic.identities` — exact identities of a system (5): invariance of the
  relations, (10), observability of the error pair, the symmetries, and the exact gain family
  K(α) = K₀ + αK₁ (:func:`gain_family`).

Nothing here knows the drone: the paper's catalogue of claims about it is
:mod:`designkit.problems.drone_identities`.
"""

from designkit.symbolic.embedding import (
    Embedding,
    EmbeddingError,
    canonical_zero,
    embed,
    embed_coordinates,
    lie_derivative,
    linear_equivalence,
)
from designkit.symbolic.identities import (
    ExactSystem,
    Identity,
    exact_system,
    gain_family,
    observer_gain,
    target_equilibrium,
)
from designkit.symbolic.moving_frame import moving_frame_reduction, rotation_matrix

__all__ = [
    "Embedding",
    "EmbeddingError",
    "ExactSystem",
    "Identity",
    "canonical_zero",
    "embed",
    "embed_coordinates",
    "exact_system",
    "gain_family",
    "lie_derivative",
    "linear_equivalence",
    "moving_frame_reduction",
    "observer_gain",
    "rotation_matrix",
    "target_equilibrium",
]
