"""Moving-frame reduction (3) → (4) of a planar kinematic model."""

from __future__ import annotations

import sympy as sp

from designkit.systems import SymbolicModel

__all__ = ["moving_frame_reduction", "rotation_matrix"]


def rotation_matrix(theta: sp.Expr) -> sp.Matrix:
    """The rotation of (3): (x̃, ỹ)' = R(θ)(x, y)' with R(θ) = [[cos θ, sin θ], [−sin θ, cos θ]].

    Parameters
    ----------
    theta : sympy expression
        The heading θ.

    Returns
    -------
    sympy.Matrix
        The 2 × 2 matrix R(θ).
    """
    return sp.Matrix([[sp.cos(theta), sp.sin(theta)], [-sp.sin(theta), sp.cos(theta)]])


def moving_frame_reduction(
    model: SymbolicModel,
    position: tuple[int, int] = (0, 1),
    heading: int = 2,
    names: tuple[str, str] = ("xt", "yt"),
) -> SymbolicModel:
    """Rewrite a planar model in the vehicle frame (3) and drop the heading.

    With (x̃, ỹ)' = R(θ)(x, y)' as in (3), differentiates along ẋ = f₀ + u f₁, substitutes
    (x, y)' = R(θ)'(x̃, ỹ)' and simplifies.  For model (1) this yields (4):
    d/dt x̃ = u ỹ + 1, d/dt ỹ = −u x̃, and the output x² + y² becomes x̃² + ỹ².

    Parameters
    ----------
    model : SymbolicModel
        A planar model ẋ = f₀ + u f₁ such as (1).
    position : tuple of two int, optional
        Indices of the position (x, y) among the states.
    heading : int, optional
        Index of the heading θ among the states.
    names : tuple of two str, optional
        Names of the frame coordinates (x̃, ỹ).

    Returns
    -------
    SymbolicModel
        The moving-frame model (for (1): (4)) in the states (x̃, ỹ), with the same input.

    Raises
    ------
    ValueError
        If the indices are not three distinct states, the result still depends on θ (the model
        is not invariant under rotations, so the heading cannot be quotiented out), or the result
        is not affine in the input.
    """
    d = len(model.states)
    idx = (*position, heading)
    if len(position) != 2 or any(not isinstance(i, int) or not 0 <= i < d for i in idx) or len(set(idx)) != 3:
        raise ValueError(
            f"position {position!r} and heading {heading!r} must be three distinct state indices "
            f"in 0..{d - 1} (the model has states {[str(s) for s in model.states]})"
        )
    x, y = (model.states[i] for i in position)
    th = model.states[heading]
    xt, yt = sp.symbols(names, real=True)
    u = model.input_symbol
    R = rotation_matrix(th)
    new = R * sp.Matrix([x, y])
    f = model.vector_field
    jac = new.jacobian(sp.Matrix(model.states))
    d_new = jac * f
    back = R.T * sp.Matrix([xt, yt])
    subs = {x: back[0], y: back[1]}
    d_new = sp.Matrix([sp.simplify(sp.trigsimp(sp.expand(e.subs(subs)))) for e in d_new])
    out = sp.simplify(sp.trigsimp(sp.expand(model.output.subs(subs))))
    leftover = set().union(*(e.free_symbols for e in d_new), out.free_symbols) - {xt, yt, u}
    if leftover:
        raise ValueError(
            f"the moving-frame form still depends on {sorted(map(str, leftover))}: the model "
            "is not invariant under rotation of the plane"
        )
    drift = d_new.subs(u, 0)
    control = sp.Matrix([sp.expand(sp.diff(e, u)) for e in d_new])
    if sp.simplify(drift + u * control - d_new) != sp.zeros(2, 1):
        raise ValueError("the moving-frame form is not affine in the input")
    return SymbolicModel(
        states=(xt, yt),
        drift=sp.Matrix([sp.expand(e) for e in drift]),
        control_field=control,
        output=sp.expand(out),
        input_symbol=u,
        name=f"moving frame of {model.name}".strip(),
    )
