"""Symbolic derivations of the paper's forms: moving frame (4), embedding (5), identities."""

from designkit.symbolic.embedding import (
    Embedding,
    EmbeddingError,
    canonical_zero,
    embed,
    lie_derivative,
    linear_equivalence,
)
from designkit.symbolic.identities import Identity, all_identities
from designkit.symbolic.moving_frame import moving_frame_reduction, rotation_matrix

__all__ = [
    "Embedding",
    "EmbeddingError",
    "Identity",
    "all_identities",
    "canonical_zero",
    "embed",
    "lie_derivative",
    "linear_equivalence",
    "moving_frame_reduction",
    "rotation_matrix",
]
