"""Symbolic derivations of the paper's forms: moving frame (4), embedding (5), identities."""

from designkit.symbolic.embedding import Embedding, EmbeddingError, embed, lie_derivative
from designkit.symbolic.moving_frame import moving_frame_reduction, rotation_matrix

__all__ = [
    "Embedding",
    "EmbeddingError",
    "embed",
    "lie_derivative",
    "moving_frame_reduction",
    "rotation_matrix",
]
