"""Indistinguishable pairs: symmetries of the output, checked exactly and by simulation (Figure 1).

A map g of the state space is an *output symmetry* of ẋ = f₀(x) + u f₁(x), y = h(x) for the
input value u when

    Dg(x) f_u(x) = f_u(g(x))   and   h(g(x)) = h(x)    for all x,                          (S)

with f_u = f₀ + u f₁: then g maps trajectories to trajectories with the same output, so x₀ and
g(x₀) are indistinguishable under every input signal taking values where (S) holds.  The paper's
two symmetries (Section 2.1, Figure 1):

* the rotation of the plane by φ, (x, y, θ) ↦ (R(−φ)(x, y), θ + φ), a symmetry of (1) for every
  u (so (1) is not even locally weakly observable);
* the reflection ỹ ↦ −ỹ of (4), a symmetry only for u = 0 (straight flight): ρ² determines x̃
  and ỹ up to sign.  In the coordinates of (1) it is the mirror image of the position across the
  line through the origin along the heading, (x, y) ↦ [[cos 2θ, sin 2θ], [sin 2θ, −cos 2θ]](x, y).

:func:`symmetry_inputs` checks (S) exactly and returns the inputs for which it holds;
:func:`simulate_pair` integrates both trajectories at high accuracy (DOP853, rtol = atol =
1e−12) and measures the output difference and the state distance.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.systems import SymbolicModel

__all__ = [
    "SymmetryCheck",
    "PairSimulation",
    "IndistinguishablePair",
    "symmetry_inputs",
    "simulate_pair",
    "rotation_map",
    "heading_reflection_map",
    "frame_reflection_map",
    "figure1_pairs",
]


@dataclass(frozen=True)
class SymmetryCheck:
    """Exact check of (S) for a map g.

    Attributes
    ----------
    output_invariant : bool
        h ∘ g = h identically.
    all_inputs : bool
        Dg f_u = f_u ∘ g identically in x and u.
    inputs : tuple of sympy numbers
        When not ``all_inputs``: the real u for which Dg f_u = f_u ∘ g identically in x.
    residual : tuple of sympy expressions
        Dg f_u − f_u ∘ g (simplified).
    """

    output_invariant: bool
    all_inputs: bool
    inputs: tuple[sp.Expr, ...]
    residual: tuple[sp.Expr, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "output_invariant": self.output_invariant,
            "symmetry_for_all_inputs": self.all_inputs,
            "symmetry_inputs": [str(v) for v in self.inputs],
            "residual": [str(r) for r in self.residual],
        }


def _simplify_zero(e: sp.Expr) -> sp.Expr:
    """Canonical form of a polynomial in symbols and sin/cos of symbols (0 iff e ≡ 0).

    sin(a + b), sin(2a), … are expanded to products of sin/cos of symbols, which are replaced
    by fresh generators S_a, C_a and reduced modulo S_a² + C_a² − 1 (a Gröbner basis, so the
    remainder is unique); the result is mapped back and factored.
    """
    e = sp.expand(sp.expand_trig(sp.expand(e)))
    args = sorted({f.args[0] for f in e.atoms(sp.sin, sp.cos)}, key=str)
    if not args:
        return sp.factor(e)
    if not all(isinstance(a, sp.Symbol) for a in args):
        return sp.simplify(e)
    S = {a: sp.Dummy(f"S_{a}") for a in args}
    Cc = {a: sp.Dummy(f"C_{a}") for a in args}
    rep = {sp.sin(a): S[a] for a in args} | {sp.cos(a): Cc[a] for a in args}
    poly_e = sp.expand(e.xreplace(rep))
    gens = [*S.values(), *Cc.values()]
    ideal = [S[a] ** 2 + Cc[a] ** 2 - 1 for a in args]
    _, rem = sp.reduced(poly_e, ideal, *gens, order="lex")
    back = {S[a]: sp.sin(a) for a in args} | {Cc[a]: sp.cos(a) for a in args}
    return sp.factor(sp.expand(rem).xreplace(back))


def symmetry_inputs(model: SymbolicModel, mapping: Sequence[sp.Expr]) -> SymmetryCheck:
    """Check (S) exactly for g(x) = ``mapping`` (expressions in ``model.states``).

    The residual Dg f_u − f_u ∘ g is affine in u, = r₀(x) + u r₁(x); it vanishes identically
    for all u iff r₀ = r₁ = 0, and for the single input u* iff r₀ + u* r₁ ≡ 0, which is solved
    for u* from the coefficients.

    Parameters
    ----------
    model : SymbolicModel
        ẋ = f_u(x) = f₀(x) + u f₁(x) with output h(x).
    mapping : sequence of sympy expressions
        g(x), one component per state, in ``model.states``.

    Returns
    -------
    SymmetryCheck
        Whether h ∘ g = h, whether (S) holds for every u, and the inputs u* for which it holds.

    Raises
    ------
    ValueError
        If ``model`` is not a SymbolicModel or ``mapping`` has the wrong number of components.
    """
    if not isinstance(model, SymbolicModel):
        raise ValueError(f"model must be a SymbolicModel; got {type(model).__name__}")
    states = model.states
    g = sp.Matrix(list(mapping))
    if g.shape != (len(states), 1):
        raise ValueError(f"mapping must have {len(states)} components; got {g.shape[0]}")
    sub = dict(zip(states, list(g), strict=True))
    u = model.input_symbol
    f = model.vector_field
    resid = g.jacobian(sp.Matrix(states)) * f - f.xreplace(sub)
    resid = [_simplify_zero(e) for e in resid]
    out_ok = _simplify_zero(model.output.xreplace(sub) - model.output) == 0
    r0 = [_simplify_zero(e.subs(u, 0)) for e in resid]
    r1 = [_simplify_zero(sp.diff(e, u)) for e in resid]
    if all(e == 0 for e in r0 + r1):
        return SymmetryCheck(out_ok, True, (), tuple(resid))
    # u* must satisfy r0 + u* r1 = 0 for all x: solve on each nonzero r1 component at a point
    cands: set[sp.Expr] | None = None
    for a, b in zip(r0, r1, strict=True):
        if b == 0:
            if a != 0:
                cands = set()
            continue
        sol = set(sp.solve(sp.Eq(a + u * b, 0), u))
        cands = sol if cands is None else cands & sol
    good = []
    for c in sorted(cands or (), key=lambda e: complex(e).real):
        if c.free_symbols or not c.is_real:
            continue
        if all(_simplify_zero(e.subs(u, c)) == 0 for e in resid):
            good.append(c)
    return SymmetryCheck(out_ok, False, tuple(good), tuple(resid))


@dataclass(frozen=True)
class PairSimulation:
    """Two trajectories of one model from x₀ᵃ and x₀ᵇ under one input signal.

    Attributes
    ----------
    t : (m,) sample times
    states_a, states_b : (m, n) states
    output_a, output_b : (m,) outputs h(x)
    max_output_difference : float, max_t |h(xᵃ(t)) − h(xᵇ(t))|
    relative_output_difference : float, the same divided by max(1, max_t |h(xᵃ(t))|)
    min_state_distance, max_state_distance : float, of ‖xᵃ(t) − xᵇ(t)‖ over the samples
    rtol, atol : float, the integrator tolerances (DOP853)
    """

    t: np.ndarray
    states_a: np.ndarray
    states_b: np.ndarray
    output_a: np.ndarray
    output_b: np.ndarray
    max_output_difference: float
    relative_output_difference: float
    min_state_distance: float
    max_state_distance: float
    rtol: float
    atol: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "max_output_difference": self.max_output_difference,
            "relative_output_difference": self.relative_output_difference,
            "min_state_distance": self.min_state_distance,
            "max_state_distance": self.max_state_distance,
            "t_final": float(self.t[-1]),
            "integrator": f"DOP853 rtol={self.rtol:g} atol={self.atol:g}",
        }


def _input_callable(u: float | Callable[[float], float]) -> Callable[[float], float]:
    if callable(u):
        return u
    try:
        c = float(u)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"u must be a number or a callable u(t); got {u!r}") from exc
    if not np.isfinite(c):
        raise ValueError(f"u must be finite; got {u!r}")
    return lambda t: c


def simulate_pair(
    model: SymbolicModel,
    x0_a: Sequence[float],
    x0_b: Sequence[float],
    u: float | Callable[[float], float],
    t_final: float,
    *,
    n_samples: int = 401,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> PairSimulation:
    """Integrate ẋ = f₀(x) + u(t) f₁(x) from x₀ᵃ and x₀ᵇ (DOP853) and compare outputs and states.

    Parameters
    ----------
    model : SymbolicModel
        The model (1) or (4).
    x0_a, x0_b : sequence of float
        The two initial states.
    u : float or callable
        A constant input or u(t).
    t_final : float
        The horizon, > 0.
    n_samples : int, optional
        Number of output samples on [0, t_final] (≥ 2).
    rtol, atol : float, optional
        Tolerances of scipy's DOP853.

    Returns
    -------
    PairSimulation
        Both trajectories, both outputs and the largest output difference.

    Raises
    ------
    ValueError
        If an initial state has the wrong length or is not finite, ``t_final`` is not a positive
        finite number, ``n_samples`` < 2, or ``u`` is not a finite number or a callable.
    RuntimeError
        If the integration fails.
    """
    if not isinstance(model, SymbolicModel):
        raise ValueError(f"model must be a SymbolicModel; got {type(model).__name__}")
    n = len(model.states)
    xa = np.asarray(x0_a, dtype=float).reshape(-1)
    xb = np.asarray(x0_b, dtype=float).reshape(-1)
    for nm, v in (("x0_a", xa), ("x0_b", xb)):
        if v.shape != (n,):
            raise ValueError(f"{nm} must have {n} entries (states {model.states}); got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{nm} must be finite; got {v.tolist()}")
    tf = float(t_final)
    if not np.isfinite(tf) or tf <= 0:
        raise ValueError(f"t_final must be a positive finite number; got {t_final!r}")
    if int(n_samples) < 2:
        raise ValueError(f"n_samples must be ≥ 2; got {n_samples!r}")
    u_fn = _input_callable(u)
    us = model.input_symbol
    rhs = sp.lambdify((*model.states, us), list(model.vector_field), "math")
    hf = sp.lambdify(model.states, model.output, "numpy")

    def _f(t: float, x: np.ndarray) -> list[float]:
        return rhs(*x, float(u_fn(t)))

    ts = np.linspace(0.0, tf, int(n_samples))
    sols = []
    for x0 in (xa, xb):
        s = solve_ivp(_f, (0.0, tf), x0, method="DOP853", t_eval=ts, rtol=rtol, atol=atol)
        if not s.success:
            raise RuntimeError(f"integration of the pair failed: {s.message}")
        sols.append(s.y.T)
    ya = np.broadcast_to(np.asarray(hf(*sols[0].T), float), ts.shape).copy()
    yb = np.broadcast_to(np.asarray(hf(*sols[1].T), float), ts.shape).copy()
    dy = float(np.max(np.abs(ya - yb)))
    dist = np.linalg.norm(sols[0] - sols[1], axis=1)
    return PairSimulation(
        t=ts, states_a=sols[0], states_b=sols[1], output_a=ya, output_b=yb,
        max_output_difference=dy,
        relative_output_difference=dy / max(1.0, float(np.max(np.abs(ya)))),
        min_state_distance=float(np.min(dist)), max_state_distance=float(np.max(dist)),
        rtol=rtol, atol=atol,
    )


# -- the planar maps ---------------------------------------------------------------------------


def rotation_map(states: Sequence[sp.Symbol], phi: sp.Expr) -> list[sp.Expr]:
    """(x, y, θ) ↦ (x cos φ − y sin φ, x sin φ + y cos φ, θ + φ): rotation of the plane by φ.

    Parameters
    ----------
    states : sequence of three sympy.Symbol
        (x, y, θ) of model (1).
    phi : sympy expression
        The rotation angle φ.

    Returns
    -------
    list of sympy expressions
        The image of (x, y, θ).
    """
    x, y, th = states
    return [x * sp.cos(phi) - y * sp.sin(phi), x * sp.sin(phi) + y * sp.cos(phi), th + phi]


def heading_reflection_map(states: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """(x, y, θ) ↦ (mirror of (x, y) across the line through 0 along the heading θ, θ).

    This is ỹ ↦ −ỹ of (4) written in the coordinates of (1): R(θ)' diag(1, −1) R(θ) (x, y)'.

    Parameters
    ----------
    states : sequence of three sympy.Symbol
        (x, y, θ) of model (1).

    Returns
    -------
    list of sympy expressions
        The image of (x, y, θ).
    """
    x, y, th = states
    return [x * sp.cos(2 * th) + y * sp.sin(2 * th), x * sp.sin(2 * th) - y * sp.cos(2 * th), th]


def frame_reflection_map(states: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """(x̃, ỹ) ↦ (x̃, −ỹ), the reflection of (4).

    Parameters
    ----------
    states : sequence of two sympy.Symbol
        (x̃, ỹ) of model (4).

    Returns
    -------
    list of sympy expressions
        The image (x̃, −ỹ).
    """
    xt, yt = states
    return [xt, -yt]


def _apply(mapping: Sequence[sp.Expr], states: Sequence[sp.Symbol], x0: Sequence[float]) -> np.ndarray:
    f = sp.lambdify(tuple(states), list(mapping), "math")
    return np.array(f(*[float(v) for v in x0]), dtype=float)


@dataclass(frozen=True)
class IndistinguishablePair:
    """A pair of distinct initial states with the same output, with its exact and numerical proof.

    Attributes
    ----------
    name : str
    model : str, the model's name
    x0_a, x0_b : initial states
    input_description : str
    symmetry : SymmetryCheck, the exact check of (S) for the map x₀ᵃ ↦ x₀ᵇ
    simulation : PairSimulation
    """

    name: str
    model: str
    x0_a: np.ndarray
    x0_b: np.ndarray
    input_description: str
    symmetry: SymmetryCheck
    simulation: PairSimulation = field(repr=False)

    @property
    def indistinguishable(self) -> bool:
        """Output equal to round-off (relative 1e−9) while the states stay apart."""
        return (self.simulation.relative_output_difference < 1e-9
                and self.simulation.min_state_distance > 1e-6)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "name": self.name,
            "model": self.model,
            "x0_a": self.x0_a.tolist(),
            "x0_b": self.x0_b.tolist(),
            "input": self.input_description,
            "indistinguishable": self.indistinguishable,
            **self.symmetry.to_dict(),
            **self.simulation.to_dict(),
        }


def figure1_pairs(
    original: SymbolicModel,
    reduced: SymbolicModel | None = None,
    *,
    x0: Sequence[float] = (3.0, 5.0, np.pi / 4),
    phi: float = 2.0 * np.pi / 3.0,
    t_final: float = 10.0,
    turning_input: Callable[[float], float] | None = None,
    n_samples: int = 401,
) -> list[IndistinguishablePair]:
    """The indistinguishable pairs of Section 2.1 / Figure 1 for a planar model (x, y, θ).

    Returns, for x₀ = (x, y, θ):

    1. ``rotation``: x₀ and its rotation by φ under a turning input (default
       u(t) = 0.8 sin t; any input works), in model (1);
    2. ``reflection (1), u ≡ 0``: x₀ and its mirror image across the heading line, straight
       flight, in model (1) (the two straight trajectories of Figure 1);
    3. ``reflection (4), u ≡ 0``: (x̃, ỹ) and (x̃, −ỹ) in the moving frame (4), if ``reduced``
       is given (with (x̃, ỹ) = R(θ)(x, y) by (3)).

    Parameters
    ----------
    original : SymbolicModel
        The planar model (1) in (x, y, θ).
    reduced : SymbolicModel, optional
        Its moving-frame model (4), for the third pair.
    x0 : sequence of three float, optional
        The initial state (x, y, θ) (default Figure 2's (3, 5, π/4)); not the origin.
    phi : float, optional
        The rotation angle φ of the first pair.
    t_final : float, optional
        The horizon of the simulations.
    turning_input : callable, optional
        u(t) for the rotation pair (default 0.8 sin t).
    n_samples : int, optional
        Output samples per simulation.

    Returns
    -------
    list of IndistinguishablePair
        Two or three pairs, each with its exact symmetry check and its simulation.

    Raises
    ------
    ValueError
        If ``original`` is not planar, or ``x0`` is not three finite numbers away from the origin.
    """
    if len(original.states) != 3:
        raise ValueError(f"original must be a planar model in (x, y, θ); got states {original.states}")
    x0v = np.asarray(x0, dtype=float).reshape(-1)
    if x0v.shape != (3,) or not np.all(np.isfinite(x0v)):
        raise ValueError(f"x0 must be three finite numbers (x, y, θ); got {x0!r}")
    if np.hypot(x0v[0], x0v[1]) == 0:
        raise ValueError("x0 must not be at the origin (the symmetries fix it)")
    input_text = "given u(t)"
    if turning_input is None:
        input_text = "u(t) = 0.8 sin t (any input)"

        def _default_turning_input(t: float) -> float:
            return 0.8 * np.sin(t)

        turning_input = _default_turning_input
    st = original.states
    out = []
    phis = sp.nsimplify(phi, [sp.pi])
    rot = rotation_map(st, phis)
    out.append(IndistinguishablePair(
        name="rotation", model=original.name, x0_a=x0v, x0_b=_apply(rot, st, x0v),
        input_description=input_text,
        symmetry=symmetry_inputs(original, rotation_map(st, sp.Symbol("phi", real=True))),
        simulation=simulate_pair(original, x0v, _apply(rot, st, x0v), turning_input, t_final,
                                 n_samples=n_samples),
    ))
    refl = heading_reflection_map(st)
    out.append(IndistinguishablePair(
        name="reflection (1), u ≡ 0", model=original.name, x0_a=x0v, x0_b=_apply(refl, st, x0v),
        input_description="u ≡ 0",
        symmetry=symmetry_inputs(original, refl),
        simulation=simulate_pair(original, x0v, _apply(refl, st, x0v), 0.0, t_final,
                                 n_samples=n_samples),
    ))
    if reduced is not None:
        c, s = np.cos(x0v[2]), np.sin(x0v[2])
        w0 = np.array([c * x0v[0] + s * x0v[1], -s * x0v[0] + c * x0v[1]])
        fr = frame_reflection_map(reduced.states)
        out.append(IndistinguishablePair(
            name="reflection (4), u ≡ 0", model=reduced.name, x0_a=w0,
            x0_b=_apply(fr, reduced.states, w0), input_description="u ≡ 0",
            symmetry=symmetry_inputs(reduced, fr),
            simulation=simulate_pair(reduced, w0, _apply(fr, reduced.states, w0), 0.0, t_final,
                                     n_samples=n_samples),
        ))
    return out
