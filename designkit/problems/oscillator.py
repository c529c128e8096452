"""Brivadis & Sacchelli's oscillator with a norm output: ẋ = J x + (0, 1) u, y = ‖x‖²/2.

The plant is the harmonic oscillator ẋ = A x + B u with A = J = [[0, 1], [−1, 0]] and
B = (0, 1)'; it measures half its squared norm, y = ‖x‖²/2, so along the flow ẏ = x'(Ax + Bu) =
u B'x (A is skew).  In the coordinates z = (x₁, x₂, y) this is the state-affine system (5)

    ż = A_z z + u (B_z z + b_u),   s = C z,
    A_z = J ⊕ 0,   B_z = e₃ e₂',   b_u = (B, 0) = (0, 1, 0),   C = e₃',

derived from the model by :func:`designkit.symbolic.embed_coordinates` (the matrices are computed,
not typed in; a test compares them with these values).  The frozen pair (C, A_z + u B_z) has an
observability matrix of determinant u²: the target x = 0, reached with u = 0, is *unobservable*
(at u = 0 the output is constant on every circle ‖x‖ = const), which is the situation of the
paper's conclusion (its reference [10]) and of Brivadis & Sacchelli, "A switching technique for
output feedback stabilization at an unobservable target".

Input range.  The switching design of :mod:`designkit.simulation.switching` uses the inputs
u₁ = (‖x‖ + ‖x̂‖)/√2 ≥ 0 and u₂ = −K x̂, which are unbounded over the state space, but bounded by
the size of the states along a run.  The problem carries a bound u ∈ [−u_max, u_max] (default 10)
because a :class:`~designkit.systems.StateAffineSystem` has finite bounds; the switching laws are
saturated at ±u_max, and the runs designkit reports record the largest ‖u‖ they applied so that a
reader sees whether the saturation was ever active (for the stated sets of initial states it is
not: those runs are the unbounded design).  The observer's dissipativity holds for every real u,
inside the range or not.

:func:`norm_output_problem` builds the same kind of problem for other planar linear plants
ẋ = A x + B u with y = ‖x‖²/2 (a damped oscillator, another frequency, another input direction):
the problems of the switching design that it was not tuned to.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from designkit.symbolic.embedding import embed_coordinates
from designkit.systems import Problem, StateAffineSystem, SymbolicModel, as_matrix

__all__ = ["oscillator", "oscillator_model", "norm_output_problem", "OSCILLATOR_U_MAX"]

#: the default input bound of the built-in ``oscillator`` (see the module docstring).
OSCILLATOR_U_MAX = 10.0


def _u_max(u_max: Any) -> float:
    try:
        um = float(u_max)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"u_max must be a positive real number; got {u_max!r}") from exc
    if not math.isfinite(um) or um <= 0:
        raise ValueError(f"u_max must be a positive finite number; got u_max={u_max!r}")
    return um


def _rational_matrix(value: Any, shape: tuple[int, ...], name: str) -> sp.Matrix:
    """``value`` as an exact sympy matrix (floats become the rationals they are)."""
    arr = as_matrix(value, name, len(shape))
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}; got {arr.shape}")
    return sp.Matrix(arr.reshape(shape[0], -1).tolist()).applyfunc(sp.nsimplify)


def oscillator_model(A: Any = None, B: Any = None,
                     name: str = "Brivadis-Sacchelli oscillator") -> SymbolicModel:
    """The planar model ẋ = A x + B u with the norm output y = ‖x‖²/2 (default A = J, B = (0, 1)).

    Parameters
    ----------
    A : (2, 2) array_like, optional
        The drift matrix (default J = [[0, 1], [−1, 0]]).
    B : (2,) array_like, optional
        The input vector (default (0, 1)).
    name : str, optional
        The model's name.

    Returns
    -------
    SymbolicModel
        f₀ = A x, f₁ = B (constant), h = (x₁² + x₂²)/2.

    Raises
    ------
    ValueError
        If A or B has the wrong shape or a non-finite entry.
    """
    Am = sp.Matrix([[0, 1], [-1, 0]]) if A is None else _rational_matrix(A, (2, 2), "A")
    Bm = sp.Matrix([0, 1]) if B is None else _rational_matrix(B, (2,), "B")
    x1, x2 = sp.symbols("x1 x2", real=True)
    x = sp.Matrix([x1, x2])
    return SymbolicModel(states=(x1, x2), drift=Am * x, control_field=Bm,
                         output=(x1**2 + x2**2) / 2, name=name)


def norm_output_problem(A: Any = None, B: Any = None, u_max: float = OSCILLATOR_U_MAX,
                        name: str = "oscillator") -> Problem:
    """ẋ = A x + B u, y = ‖x‖²/2, embedded as z = (x₁, x₂, y); target x = 0 at u = 0.

    The embedding is derived by :func:`~designkit.symbolic.embed_coordinates` with the
    coordinates (x₁, x₂, (x₁² + x₂²)/2): it exists when x'A x is a multiple of ‖x‖² (A skew, or
    A = skew − d I, a damped oscillator: then ẏ = −2d y + u B'x); otherwise the embedding error
    names the missing coordinate.

    Parameters
    ----------
    A : (2, 2) array_like, optional
        Drift matrix (default J).
    B : (2,) array_like, optional
        Input vector (default (0, 1)).
    u_max : float, optional
        Input bound, u ∈ [−u_max, u_max] (default :data:`OSCILLATOR_U_MAX`).
    name : str, optional
        The problem's name.

    Returns
    -------
    Problem
        System (5) with b_u = (B, 0), C = e₃', the relation z₃ − (z₁² + z₂²)/2 = 0, target z* = 0
        at u* = 0, feedback on (ẑ₁, ẑ₂) = x̂.

    Raises
    ------
    ValueError
        If ``u_max`` is not a positive finite number or A, B are malformed.
    EmbeddingError
        If (x, ‖x‖²/2) does not close under A (x'Ax not a multiple of ‖x‖²).
    """
    um = _u_max(u_max)
    model = oscillator_model(A, B, name=f"{name} model")
    x1, x2 = model.states
    emb = embed_coordinates(model.drift, model.control_field, model.output, model.states,
                            [x1, x2, (x1**2 + x2**2) / 2], name=name)
    s = emb.system
    system = StateAffineSystem(A=s.A, B=s.B, b=s.b, C=s.C, u_min=-um, u_max=um, relations=s.relations,
                               symbols=s.symbols, name=f"{name}, u ∈ [{-um:g}, {um:g}]", b_u=s.b_u)
    Bv = np.array(np.array(model.control_field.tolist(), dtype=float).reshape(-1))
    return Problem(name=name, system=system, z_target=np.zeros(3), u_target=0.0,
                   feedback_indices=(0, 1), original=None, reduced=model,
                   coordinates=emb.coordinates,
                   parameters={"u_max": um, "B_norm": float(np.linalg.norm(Bv))})


def oscillator(u_max: float = OSCILLATOR_U_MAX) -> Problem:
    """The built-in ``oscillator``: ẋ = J x + (0, 1) u, y = ‖x‖²/2, z = (x₁, x₂, y), u ∈ [−u_max, u_max].

    Parameters
    ----------
    u_max : float, optional
        Input bound (default 10; see the module docstring for why the design's unbounded inputs
        are run saturated at this bound and how a run reports whether it was reached).

    Returns
    -------
    Problem
        The problem ``"oscillator"``: target x = 0 (z* = 0) at u* = 0, unobservable there
        (det of the observability matrix u²).

    Raises
    ------
    ValueError
        If ``u_max`` is not a positive finite number.
    """
    return norm_output_problem(None, None, u_max, name="oscillator")
