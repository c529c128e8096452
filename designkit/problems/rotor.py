"""Brivadis & Sacchelli's non-uniformly observable rotor: ẋ = (A + uB) x + b_u u, y = x₂.

With A = B = J = [[0, 1], [−1, 0]] and b_u = (1, 0) the frozen pair (C, A + uB) has the
observability matrix [[0, 1], [−(1 + u), 0]], of determinant 1 + u: singular at u = −1, which lies
inside the input range [−2, 2], and observable at the target x = 0, u = 0.  The system is derived
from the model ẋ = J x + u (J x + e₁), y = x₂ by :func:`designkit.symbolic.embed_coordinates`
with the coordinates z = x (the matrices are computed, not typed in; a test compares them with
the values above).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import sympy as sp

from designkit.symbolic.embedding import Embedding, embed_coordinates
from designkit.systems import Problem, StateAffineSystem, SymbolicModel

__all__ = ["rotor", "rotor_model"]


def rotor_model() -> SymbolicModel:
    """The rotor ẋ₁ = x₂ + u (x₂ + 1), ẋ₂ = −x₁ − u x₁, output y = x₂.

    Returns
    -------
    SymbolicModel
        f₀ = J x, f₁ = J x + e₁, h = x₂, J = [[0, 1], [−1, 0]].
    """
    x1, x2 = sp.symbols("x1 x2", real=True)
    return SymbolicModel(states=(x1, x2), drift=sp.Matrix([x2, -x1]),
                         control_field=sp.Matrix([x2 + 1, -x1]), output=x2,
                         name="Brivadis-Sacchelli rotor")


@functools.lru_cache(maxsize=1)
def _embedding() -> tuple[SymbolicModel, Embedding]:
    m = rotor_model()
    emb = embed_coordinates(m.drift, m.control_field, m.output, m.states, list(m.states),
                            name="rotor")
    return m, emb


def rotor(u_max: float = 2.0) -> Problem:
    """The rotor problem: u ∈ [−u_max, u_max] (default 2), target x* = 0 at u* = 0, y = x₂.

    Parameters
    ----------
    u_max : float, optional
        The input bound u_max > 0; u_max > 1 puts the singular input u = −1 inside the range.

    Returns
    -------
    Problem
        System ż = A z + u (B z + b_u), s = C z with z = x, target (0, 0) at u* = 0, feedback on
        (ẑ₁, ẑ₂).

    Raises
    ------
    ValueError
        If ``u_max`` is not a positive finite number.
    """
    try:
        um = float(u_max)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"u_max must be a positive real number; got {u_max!r}") from exc
    if not math.isfinite(um) or um <= 0:
        raise ValueError(f"u_max must be a positive finite number; got u_max={u_max!r}")
    model, emb = _embedding()
    s = emb.system
    system = StateAffineSystem(A=s.A, B=s.B, b=s.b, C=s.C, u_min=-um, u_max=um, relations=(),
                               symbols=s.symbols, name=f"rotor, u ∈ [{-um:g}, {um:g}]", b_u=s.b_u)
    return Problem(name="rotor", system=system, z_target=np.zeros(2), u_target=0.0,
                   feedback_indices=(0, 1), original=None, reduced=model,
                   coordinates=emb.coordinates, parameters={"u_max": um})
