"""The paper's kinematic drone: model (1), moving frame (4), state-affine embedding (5)."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import sympy as sp

from designkit.symbolic.embedding import Embedding, embed
from designkit.symbolic.moving_frame import moving_frame_reduction
from designkit.systems import Problem, StateAffineSystem, SymbolicModel

__all__ = ["drone", "drone_original_model", "drone_derivation"]


def drone_original_model() -> SymbolicModel:
    """Model (1): ẋ = cos θ, ẏ = sin θ, θ̇ = u, output ρ² = x² + y².

    Returns
    -------
    SymbolicModel
        The kinematic drone (1) in the states (x, y, θ).
    """
    x, y, th = sp.symbols("x y theta", real=True)
    return SymbolicModel(
        states=(x, y, th),
        drift=sp.Matrix([sp.cos(th), sp.sin(th), 0]),
        control_field=sp.Matrix([0, 0, 1]),
        output=x**2 + y**2,
        name="kinematic drone (1)",
    )


@functools.lru_cache(maxsize=1)
def _cached_drone_derivation() -> tuple[SymbolicModel, SymbolicModel, Embedding]:
    original = drone_original_model()
    reduced = moving_frame_reduction(original)
    emb = embed(reduced.drift, reduced.control_field, reduced.output, reduced.states,
                u_min=-1.0, u_max=1.0, name="drone embedding (5)")
    return original, reduced, emb


def drone_derivation() -> tuple[SymbolicModel, SymbolicModel, Embedding]:
    """The u_max-independent symbolic derivation (1) → (4) → (5), computed once and cached.

    Returns (original model (1), moving-frame model (4), :class:`~designkit.symbolic.Embedding`
    of (4) with h = x̃² + ỹ²).  The embedding's ``system`` carries the placeholder bounds
    u ∈ [−1, 1]; :func:`drone` rebuilds the system with the requested u_max.  Treat the returned
    objects as read-only: they are shared between calls.

    Returns
    -------
    original : SymbolicModel
        Model (1).
    reduced : SymbolicModel
        The moving-frame model (4).
    embedding : Embedding
        The embedding (5) of (4) with z = (x̃² + ỹ², x̃, ỹ).
    """
    return _cached_drone_derivation()


def drone(u_max: float = 1.0) -> Problem:
    """The drone problem of the paper for a turning-rate bound u_max > 0.

    The moving-frame form (4) is obtained from (1) by the rotation (3) and the state-affine
    embedding (5) by closing the Lie derivatives of h = x̃² + ỹ² (both computed by sympy in
    :mod:`designkit.symbolic`).  Target: the circle of radius r = 1/u_max travelled
    counter-clockwise, at u* = u_max.

    Note on the target: Section 2.2 of the paper writes z* = (r², −r, 0), but the equilibrium of
    (4) at u = u_max is (x̃, ỹ) = (0, −r) (Section 2.1 and the point P* of Section 3), so in the
    coordinates z = (x̃² + ỹ², x̃, ỹ) the target is z* = (r², 0, −r).  The constructor of
    :class:`~designkit.systems.Problem` checks that z* is an equilibrium of (5).

    Parameters
    ----------
    u_max : float, optional
        The turning-rate bound u_max > 0 (input u ∈ [−u_max, u_max]).

    Returns
    -------
    Problem
        The drone problem: system (5), z* = (r², 0, −r), u* = u_max, feedback on (ẑ₂, ẑ₃).

    Raises
    ------
    ValueError
        If ``u_max`` is not a positive finite number.
    """
    if isinstance(u_max, bool) or not isinstance(u_max, int | float | np.integer | np.floating):
        raise ValueError(f"u_max must be a positive real number; got {type(u_max).__name__} "
                         f"{str(u_max)[:40]!r}")
    try:
        um = float(u_max)
    except OverflowError:
        raise ValueError(f"u_max must be a positive finite number; got {str(u_max)[:40]}…") from None
    if not math.isfinite(um) or um <= 0:
        raise ValueError(f"u_max must be a positive finite number; got u_max={u_max!r}")
    original, reduced, emb = drone_derivation()
    # fresh SymbolicModel objects (their matrices are mutable sympy Matrices) so that a caller
    # cannot alter the cached derivation
    original = dataclasses.replace(original)
    reduced = dataclasses.replace(reduced)
    r = 1.0 / um
    system = StateAffineSystem(
        A=emb.system.A,
        B=emb.system.B,
        b=emb.system.b,
        C=emb.system.C,
        u_min=-um,
        u_max=um,
        relations=emb.system.relations,
        symbols=emb.system.symbols,
        name=f"drone embedding (5), u_max={um:g}",
    )
    return Problem(
        name="drone",
        system=system,
        z_target=np.array([r * r, 0.0, -r]),
        u_target=um,
        feedback_indices=(1, 2),
        original=original,
        reduced=reduced,
        coordinates=emb.coordinates,
        parameters={"u_max": um, "r": r},
    )
