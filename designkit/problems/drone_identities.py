"""The paper's catalogue of identities for the drone, each derived by sympy and checked exactly.

These are the claims of the paper about its kinematic drone (1) → (4) → (5): the moving frame
(4), the matrices of (5) and the manifold 𝒵, the target z*, the error dynamics (8),
KC = A' + α e₁₁, identity (10), observability of the error pair at ±u_max, the rotation and the
reflection symmetries, and the bound of Section 3.3 with Lemma 1.  Each function calls the
general machinery of :mod:`designkit.symbolic.identities` (which takes any system or model)
with the drone — :func:`~designkit.problems.drone.drone_derivation`,
:func:`~designkit.problems.drone.drone_original_model` — and compares with the value the paper
prints: that value is the statement being checked, never the source of the matrices, which are
derived from (1) in exact rational arithmetic.

The functions that exist in :mod:`designkit.symbolic.identities` too (``manifold_invariance``,
``lyapunov_identity``, ``observability_identity``, ``embedding_equivalence``,
``rotational_symmetry``, ``reflection_symmetry``) take the same arguments here, with the drone as
the default.  ``proofs/`` and the report read the catalogue from this module.

Notation of the paper: z = (z₁, z₂, z₃) = (x̃² + ỹ², x̃, ỹ); observer ẑ; error ε = ẑ − z;
gain K' = (α, 2, 0) = K₀ + αK₁ with K₀ = A'C', K₁ = C'; e₁₁ the 3 × 3 matrix with a single 1
in position (1, 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import sympy as sp

from designkit.problems.drone import drone_derivation, drone_original_model
from designkit.symbolic import identities as general
from designkit.symbolic.embedding import embed
from designkit.symbolic.identities import (
    ALPHA,
    U_MAX,
    ExactSystem,
    Identity,
    SystemSource,
    U,
    error_symbols,
    exact_system,
    is_zero,
    observer_gain,
)
from designkit.symbolic.moving_frame import moving_frame_reduction, rotation_matrix
from designkit.systems import SymbolicModel

__all__ = [
    "drone_exact_system",
    "paper_matrices",
    "paper_printed_gain",
    "moving_frame_identity",
    "embedding_identity",
    "embedding_equivalence",
    "manifold_invariance",
    "target_equilibrium",
    "error_dynamics_identity",
    "kc_identity",
    "lyapunov_identity",
    "observability_identity",
    "rotational_symmetry",
    "reflection_symmetry",
    "lemma1_bound",
    "lemma1_alpha_tau",
    "all_identities",
]


def drone_exact_system() -> ExactSystem:
    """A, B, b, C of (5) for the drone, as derived from (1) → (4) → embedding (cached).

    Returns
    -------
    ExactSystem
        The exact matrices of the drone's embedding (5), in the coordinates z = (x̃² + ỹ², x̃, ỹ).
    """
    _, _, emb = drone_derivation()
    return exact_system(emb)


def _source(system: SystemSource | None) -> SystemSource:
    """``system``, or the drone's exact system when it is None."""
    return drone_exact_system() if system is None else system


def paper_matrices() -> dict[str, sp.ImmutableMatrix]:
    """The matrices of (5) exactly as printed in Section 2.1 (the values being checked).

    Returns
    -------
    dict of str to sympy.ImmutableMatrix
        Keys ``"A"``, ``"B"``, ``"b"``, ``"C"``.
    """
    return {
        "A": sp.ImmutableMatrix([[0, 2, 0], [0, 0, 0], [0, 0, 0]]),
        "B": sp.ImmutableMatrix([[0, 0, 0], [0, 0, 1], [0, -1, 0]]),
        "b": sp.ImmutableMatrix([0, 1, 0]),
        "C": sp.ImmutableMatrix([[1, 0, 0]]),
    }



def paper_printed_gain() -> sp.ImmutableMatrix:
    """The paper's gain K' = (α, 2, 0) exactly as printed in Section 2.2 (the value being checked).

    Returns
    -------
    sympy.ImmutableMatrix
        The (3, 1) column (α, 2, 0)', α the positive symbol.
    """
    return sp.ImmutableMatrix([ALPHA, 2, 0])


# ---------------------------------------------------------------------------------------------
# (3) → (4): the moving frame
# ---------------------------------------------------------------------------------------------
def moving_frame_identity(model: SymbolicModel | None = None) -> Identity:
    """(4) from (1) by the rotation (3): d/dt x̃ = u ỹ + 1, d/dt ỹ = −u x̃, ρ² = x̃² + ỹ².

    Derived twice: by :func:`moving_frame_reduction` (Jacobian of (3) times (1), then
    substitution of (x, y) = R(θ)'(x̃, ỹ)), and along a trajectory t ↦ (x(t), y(t), θ(t)) of (1)
    by differentiating x̃(t) = x cos θ + y sin θ, ỹ(t) = −x sin θ + y cos θ with the chain rule.
    Both are compared with the paper's (4).

    Parameters
    ----------
    model : SymbolicModel, optional
        The planar model to reduce; default the drone's model (1).

    Returns
    -------
    Identity
        lhs the derived (4) and output, rhs the paper's; the chain-rule residual is a step.

    Raises
    ------
    ValueError
        If the model is not invariant under rotations (see :func:`moving_frame_reduction`).
    """
    model = model or drone_original_model()
    red = moving_frame_reduction(model)
    xt, yt = red.states
    u = red.input_symbol
    paper_rhs = sp.Matrix([u * yt + 1, -u * xt])
    derived = red.vector_field
    res1 = sp.Matrix([sp.expand(e) for e in derived - paper_rhs])
    res_out = sp.expand(red.output - (xt**2 + yt**2))

    # second route: along trajectories, with functions of time
    t = sp.Symbol("t", real=True)
    xs, ys, ths = (sp.Function(str(s))(t) for s in model.states)
    uf = sp.Function("u")(t)
    field = model.vector_field.subs({u: uf}).subs(dict(zip(model.states, (xs, ys, ths), strict=True)),
                                                   simultaneous=True)
    moving = rotation_matrix(ths) * sp.Matrix([xs, ys])
    dmoving = moving.diff(t).subs({xs.diff(t): field[0], ys.diff(t): field[1], ths.diff(t): field[2]})
    rhs_t = paper_rhs.subs({u: uf, xt: moving[0], yt: moving[1]}, simultaneous=True)
    res2 = sp.Matrix([sp.simplify(sp.expand_trig(e)) for e in dmoving - rhs_t])
    holds = is_zero(res1) and res_out == 0 and is_zero(res2)
    return Identity(
        name="moving_frame_4",
        equation="(3) → (4)",
        statement="In the frame (3), model (1) becomes d/dt x̃ = u ỹ + 1, d/dt ỹ = −u x̃, and "
                  "x² + y² = x̃² + ỹ²; θ disappears.",
        lhs=sp.ImmutableMatrix(list(derived) + [red.output]),
        rhs=sp.ImmutableMatrix(list(paper_rhs) + [xt**2 + yt**2]),
        residual=sp.ImmutableMatrix(list(res1) + [res_out]),
        holds=bool(holds),
        steps=(("chain-rule residual along trajectories of (1)", sp.ImmutableMatrix(res2)),
               ("drift f0", sp.ImmutableMatrix(red.drift)),
               ("control field f1", sp.ImmutableMatrix(red.control_field))),
    )



# ---------------------------------------------------------------------------------------------
# (5): embedding and its invariant manifold
# ---------------------------------------------------------------------------------------------
def manifold_invariance(system: SystemSource | None = None) -> Identity:
    """The manifold 𝒵 = {z₁ = z₂² + z₃²} is invariant under (5) for every input u.

    The drone's instance of :func:`designkit.symbolic.identities.manifold_invariance`.

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem, optional
        The system (5) to check; default the drone's exact system.

    Returns
    -------
    Identity
        The reduced derivative of each relation along (5) (all 0 when it holds).

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    return general.manifold_invariance(_source(system))


def embedding_identity(reduced: SymbolicModel | None = None) -> Identity:
    """The embedding (5) of (4) with h = x̃² + ỹ²: z = (x̃² + ỹ², x̃, ỹ) and the paper's A, B, b, C.

    Derived by :func:`embed` (closure of Lie derivatives); checked: (i) the matrices equal the
    paper's, exactly; (ii) the embedding identity ∂z/∂x (f₀ + u f₁) = A z + u B z + b and
    h = C z as polynomials; (iii) the relations are {z₁ − z₂² − z₃²}; (iv) invariance of 𝒵.

    Parameters
    ----------
    reduced : SymbolicModel, optional
        The model to embed with its output; default the drone's moving-frame model (4) (then
        the cached embedding of :func:`~designkit.problems.drone.drone_derivation` is used).

    Returns
    -------
    Identity
        lhs [A | B | b] as derived, rhs the paper's; residual per matrix.

    Raises
    ------
    designkit.symbolic.EmbeddingError
        If the observation space of ``reduced`` does not close.
    """
    if reduced is None:
        _, reduced, emb = drone_derivation()
    else:
        emb = embed(reduced.drift, reduced.control_field, reduced.output, reduced.states)
    xt, yt = reduced.states[:2]
    pm = paper_matrices()
    derived = {"A": emb.A_exact, "B": emb.B_exact, "b": emb.b_exact, "C": emb.C_exact}
    shapes_ok = all(derived[k].shape == pm[k].shape for k in pm)
    mat_res = {k: (sp.ImmutableMatrix(derived[k] - pm[k]) if shapes_ok else "shape mismatch") for k in pm}
    r_f, r_h = emb.identity_residuals()
    z1, z2, z3 = emb.system.symbols[:3] if emb.system.n >= 3 else (None, None, None)
    rel_expected = z1 - z2**2 - z3**2 if z1 is not None else None
    rel_ok = rel_expected is not None and [sp.expand(r) for r in emb.relations] == [sp.expand(rel_expected)]
    coords_expected = sp.ImmutableMatrix([xt**2 + yt**2, xt, yt])
    coords_ok = emb.coordinates.shape == coords_expected.shape and is_zero(emb.coordinates - coords_expected)
    inv = manifold_invariance(emb)
    holds = (shapes_ok and all(is_zero(v) for v in mat_res.values()) and is_zero(r_f)
             and is_zero(r_h) and rel_ok and coords_ok and inv.holds)
    return Identity(
        name="embedding_5",
        equation="(5)",
        statement="Closing the Lie derivatives of h = x̃² + ỹ² along (4) gives z = (x̃² + ỹ², x̃, ỹ), "
                  "the paper's A, B, b, C, and the invariant manifold 𝒵 = {z₁ = z₂² + z₃²}.",
        lhs=sp.ImmutableMatrix.hstack(emb.A_exact, emb.B_exact, emb.b_exact),
        rhs=sp.ImmutableMatrix.hstack(pm["A"], pm["B"], pm["b"]),
        residual=mat_res,
        holds=bool(holds),
        steps=(("coordinates z(x)", emb.coordinates), ("C", emb.C_exact),
               ("embedding identity residual (u⁰ and u¹ parts)", r_f), ("output residual", r_h),
               ("relations", list(emb.relations)), ("d/dt relation, reduced", inv.residual)),
    )



def embedding_equivalence(original: SymbolicModel | None = None) -> Identity:
    """Embedding (1) directly with h = x² + y² gives a system equivalent to (5).

    The drone's instance of :func:`designkit.symbolic.identities.embedding_equivalence`:
    z⁽¹⁾(x, y, θ) = T z(R(θ)(x, y)) with T constant and invertible.

    Parameters
    ----------
    original : SymbolicModel, optional
        The planar model; default the drone's model (1).

    Returns
    -------
    Identity
        The residuals of A⁽¹⁾ = T A T⁻¹, B⁽¹⁾ = T B T⁻¹, b⁽¹⁾ = T b, C⁽¹⁾ = C T⁻¹.

    Raises
    ------
    ValueError
        If the model is not invariant under rotation or has no finite embedding.
    """
    return general.embedding_equivalence(original or drone_original_model())


def target_equilibrium(system: SystemSource | None = None) -> Identity:
    """The equilibria of (5) on 𝒵 at u = u_max: the unique one is z* = (r², 0, −r), r = 1/u_max.

    Solves A z + u_max B z + b = 0 together with the relations (u_max a positive symbol) and
    evaluates the paper's printed z* = (r², −r, 0), which is *not* an equilibrium:
    A z + u_max B z + b = (−2r, 1, 1) there.

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem, optional
        The system (5) (its u-independent matrices; u_max is a symbol); default the drone's.

    Returns
    -------
    Identity
        lhs the equilibria found, rhs z* = (r², 0, −r), residual the field at z*.

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types, or is not 3-dimensional with b_u = 0 (this
        is the drone's claim; any problem's target is checked by
        :func:`designkit.symbolic.identities.target_equilibrium`).
    """
    es = exact_system(_source(system))
    if es.n != 3 or any(v != 0 for v in es.b_u):
        raise ValueError(
            f"target_equilibrium of the drone's catalogue checks the drone's z* = (r², 0, −r); this "
            f"system has n = {es.n}{' and b_u ≠ 0' if any(v != 0 for v in es.b_u) else ''}: use "
            "designkit.symbolic.identities.target_equilibrium(problem) for any problem"
        )
    z = sp.Matrix(es.symbols)
    r = 1 / U_MAX
    eqs = list(es.field(z, U_MAX)) + list(es.relations)
    sols = sp.solve(eqs, list(es.symbols), dict=True)
    sols = [s for s in sols if all(sp.S(v).is_real is not False for v in s.values())]
    designkit_target = sp.Matrix([r**2, 0, -r])
    paper_target = sp.Matrix([r**2, -r, 0])
    at_paper = sp.simplify((es.A + U_MAX * es.B) * paper_target + es.b)
    at_designkit = sp.simplify((es.A + U_MAX * es.B) * designkit_target + es.b)
    unique = len(sols) == 1 and all(
        sp.simplify(sols[0].get(s, s) - designkit_target[i]) == 0 for i, s in enumerate(es.symbols)
    )
    paper_fails = not is_zero(at_paper)
    holds = unique and is_zero(at_designkit) and paper_fails
    return Identity(
        name="target_equilibrium",
        equation="Section 2.2",
        statement="At u = u_max, (5) on 𝒵 has the single equilibrium z* = (r², 0, −r) "
                  "(x̃ = 0, ỹ = −r); the paper's printed z* = (r², −r, 0) is not an equilibrium.",
        lhs=[{str(k): v for k, v in s.items()} for s in sols],
        rhs=sp.ImmutableMatrix(designkit_target),
        residual=sp.ImmutableMatrix(at_designkit),
        holds=bool(holds),
        steps=(("A z + u_max B z + b at the paper's (r², −r, 0)", sp.ImmutableMatrix(at_paper)),
               ("equilibria on the manifold", [{str(k): v for k, v in s.items()} for s in sols])),
    )



# ---------------------------------------------------------------------------------------------
# Section 3: error dynamics, KC, identity (10), observability of the error pair
# ---------------------------------------------------------------------------------------------
def error_dynamics_identity() -> Identity:
    """(8) from (7) on ℝ³ × 𝒵.

    ℝ³ × 𝒵 is parametrized by (ẑ₁, ẑ₂, ẑ₃, z₂, z₃) with z₁ = z₂² + z₃².  The map
    Ψ(ẑ, z₂, z₃) = (ε₁, ε₂, ε₃, ẑ₂, ẑ₃), ε = ẑ − z, has Jacobian determinant 1 and the explicit
    inverse z₂ = ẑ₂ − ε₂, z₃ = ẑ₃ − ε₃, ẑ₁ = ε₁ + z₂² + z₃², so (ε, ẑ₂, ẑ₃) ∈ ℝ⁵ are global
    coordinates.  The push-forward DΨ · (7) expressed in them equals the right-hand side of (8):
    ε̇ = (A + uB − KC)ε, d/dt ẑ₂ = ẑ₃u + 1 − 2Cε, d/dt ẑ₃ = −ẑ₂u, for every value u of the
    feedback u(ẑ₂, ẑ₃) (the identity is pointwise in u).  The z-part of (7) is consistent with 𝒵
    (its first row equals d/dt(z₂² + z₃²)).

    The gain is K(α) = K₀ + αK₁ derived from A and C (:func:`~designkit.symbolic.identities.
    observer_gain`), which :func:`kc_identity` checks against the paper's K' = (α, 2, 0).

    Returns
    -------
    Identity
        lhs the push-forward DΨ · (7), rhs the right-hand side of (8).
    """
    es = drone_exact_system()
    K = observer_gain(es)
    zh = sp.Matrix(sp.symbols("zhat1:4", real=True))
    z2, z3 = sp.symbols("z2 z3", real=True)
    z = sp.Matrix([z2**2 + z3**2, z2, z3])
    zhat_dot = es.A * zh + U * es.B * zh + es.b - K * es.C * (zh - z)
    z_dot_full = es.A * z + U * es.B * z + es.b
    manifold_consistency = sp.expand(z_dot_full[0] - (2 * z2 * z_dot_full[1] + 2 * z3 * z_dot_full[2]))
    F = sp.Matrix(list(zhat_dot) + [z_dot_full[1], z_dot_full[2]])
    old = sp.Matrix(list(zh) + [z2, z3])
    Psi = sp.Matrix([zh[0] - z[0], zh[1] - z[1], zh[2] - z[2], zh[1], zh[2]])
    J = Psi.jacobian(old)
    jac_det = sp.simplify(J.det())
    e = error_symbols(3)
    zh2, zh3 = sp.symbols("zhat2 zhat3", real=True)
    inverse = {z2: zh2 - e[1], z3: zh3 - e[2]}
    inverse[zh[0]] = e[0] + (zh2 - e[1]) ** 2 + (zh3 - e[2]) ** 2
    inverse[zh[1]] = zh2
    inverse[zh[2]] = zh3
    pushed = (J * F).subs(inverse, simultaneous=True).applyfunc(sp.expand)
    # round trip Ψ ∘ Ψ⁻¹ = id
    roundtrip = Psi.subs(inverse, simultaneous=True).applyfunc(sp.expand) - sp.Matrix([*e, zh2, zh3])
    M = es.A + U * es.B - K * es.C
    paper_8 = sp.Matrix(list(M * e) + [zh3 * U + 1 - 2 * (es.C * e)[0], -zh2 * U])
    residual = (pushed - paper_8).applyfunc(sp.expand)
    holds = is_zero(residual) and jac_det != 0 and manifold_consistency == 0 and is_zero(roundtrip)
    return Identity(
        name="error_dynamics_8",
        equation="(8)",
        statement="In the coordinates (ε, ẑ₂, ẑ₃) of ℝ³ × 𝒵, system (7) is (8): ε̇ = (A + uB − KC)ε, "
                  "d/dt ẑ₂ = ẑ₃u + 1 − 2Cε, d/dt ẑ₃ = −ẑ₂u.",
        lhs=sp.ImmutableMatrix(pushed),
        rhs=sp.ImmutableMatrix(paper_8),
        residual=sp.ImmutableMatrix(residual),
        holds=bool(holds),
        steps=(("det DΨ", jac_det), ("A + uB − KC", sp.ImmutableMatrix(M)),
               ("first row of ż minus d/dt(z₂² + z₃²)", manifold_consistency)),
    )


def kc_identity(system: SystemSource | None = None) -> Identity:
    """KC = A' + α e₁₁ (Section 3.1), with the paper's K' = (α, 2, 0).

    Also checks that designkit's gain family K = K₀ + αK₁ = (α I + A')C'
    (:func:`~designkit.symbolic.identities.observer_gain`) reproduces the paper's K (for a
    3-state, single-output system; otherwise the derived gain is used).

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem, optional
        The system (5); default the drone's exact system.

    Returns
    -------
    Identity
        lhs KC, rhs A' + α e₁₁.

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    es = exact_system(_source(system))
    n = es.n
    e11 = sp.zeros(n, n)
    e11[0, 0] = 1
    K_formula = observer_gain(es)
    steps: list[tuple[str, Any]] = [("(α I + A')C'", sp.ImmutableMatrix(K_formula))]
    if n == 3 and es.p == 1:
        K_paper = sp.Matrix(paper_printed_gain())
        gain_res = sp.ImmutableMatrix((K_formula - K_paper).applyfunc(sp.expand))
        steps.append(("(α I + A')C' − (α, 2, 0)'", gain_res))
        gain_ok = is_zero(gain_res)
        K = K_paper
    else:
        K, gain_ok = K_formula, True
    lhs = K * es.C
    rhs = es.A.T + ALPHA * e11
    residual = sp.ImmutableMatrix((lhs - rhs).applyfunc(sp.expand))
    return Identity(
        name="kc_identity",
        equation="Section 3.1",
        statement="With K' = (α, 2, 0): KC = A' + α e₁₁.",
        lhs=sp.ImmutableMatrix(lhs),
        rhs=sp.ImmutableMatrix(rhs),
        residual=residual,
        holds=bool(is_zero(residual) and gain_ok),
        steps=tuple(steps),
    )



def lyapunov_identity(system: SystemSource | None = None) -> Identity:
    """Identity (10): ½ d/dt ‖ε‖² = ε'Aε − ε'KCε = −α ε₁² along (8), for every u.

    The drone's instance of :func:`designkit.symbolic.identities.lyapunov_identity`.

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem, optional
        The system (5); default the drone's exact system.

    Returns
    -------
    Identity
        lhs ½ d/dt ‖ε‖², rhs −α ε₁².

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    return general.lyapunov_identity(_source(system))


def observability_identity(system: SystemSource | None = None,
                           u_values: Sequence[float] | None = None) -> Identity:
    """(C, A − A' + uB − α e₁₁) is observable at u = ±u_max for every α > 0 (det O = 4u).

    The drone's instance of :func:`designkit.symbolic.identities.observability_identity`.

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem, optional
        The system (5); default the drone's exact system.
    u_values : sequence of float, optional
        Input values to check instead of the symbolic ±u_max.

    Returns
    -------
    Identity
        lhs the factored determinant of the observability matrix.

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    return general.observability_identity(_source(system), u_values)


# ---------------------------------------------------------------------------------------------
# Symmetries: unobservability of (1) and of (4) at u = 0
# ---------------------------------------------------------------------------------------------
def rotational_symmetry(model: SymbolicModel | None = None, position: tuple[int, int] = (0, 1),
                        heading: int = 2) -> Identity:
    """Rotated trajectories of (1) are trajectories with the same input and the same output.

    The drone's instance of :func:`designkit.symbolic.identities.rotational_symmetry`.

    Parameters
    ----------
    model : SymbolicModel, optional
        The planar model; default the drone's model (1).
    position : tuple of two int, optional
        Indices of (x, y) among the states.
    heading : int, optional
        Index of θ among the states.

    Returns
    -------
    Identity
        The residual of the rotated trajectory and of the output.

    Raises
    ------
    ValueError
        If ``position`` and ``heading`` are not three distinct state indices.
    """
    return general.rotational_symmetry(model or drone_original_model(), position, heading)


def reflection_symmetry(reduced: SymbolicModel | None = None, reflected: int = 1) -> Identity:
    """The reflection ỹ → −ỹ makes (4) unobservable at u = 0.

    The drone's instance of :func:`designkit.symbolic.identities.reflection_symmetry`.

    Parameters
    ----------
    reduced : SymbolicModel, optional
        The model with constant drift; default the drone's moving-frame model (4).
    reflected : int, optional
        Index of the negated state (ỹ).

    Returns
    -------
    Identity
        The residual of the reflected trajectory with input −u and of the output.

    Raises
    ------
    ValueError
        If ``reflected`` is not a state index or the drift is not constant.
    """
    if reduced is None:
        _, reduced, _ = drone_derivation()
    return general.reflection_symmetry(reduced, reflected)


# ---------------------------------------------------------------------------------------------
# Lemma 1
# ---------------------------------------------------------------------------------------------
def lemma1_alpha_tau(psi: float, tau: float, eta: float) -> float:
    """An explicit α_τ of Lemma 1: α_τ = max(4ψ/η, ln(2ψ/η)/τ).

    For α > α_τ, ‖ε(0)‖ < ψ and t > τ the bound of Section 3.3 gives
    |ε₁(t)| < ψ e^{−ατ} + 2ψ/α ≤ η/2 + η/2 = η.

    Parameters
    ----------
    psi : float
        The bound ψ > 0 on the initial error, ‖ε(0)‖ < ψ.
    tau : float
        The time τ > 0 after which the bound must hold.
    eta : float
        The target bound η > 0 on |ε₁(t)|.

    Returns
    -------
    float
        α_τ ≥ 0.

    Raises
    ------
    ValueError
        If ``psi``, ``tau`` or ``eta`` is not a positive finite number.
    """
    for nm, v in (("psi", psi), ("tau", tau), ("eta", eta)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{nm} must be a positive finite number; got {nm}={v!r}")
    return max(4.0 * psi / eta, math.log(2.0 * psi / eta) / tau, 0.0)


def lemma1_bound() -> Identity:
    """The bound of Section 3.3 and Lemma 1, proven symbolically.

    (i) The first row of A + uB − KC is (−α, 2, 0) for every u, so ε̇₁ = −αε₁ + 2ε₂.
    (ii) ε₁(t) = e^{−αt}ε₁(0) + 2∫₀ᵗ e^{−α(t−s)}ε₂(s) ds solves it for an arbitrary function ε₂
         (Leibniz rule; residual 0) with the right initial value — the unique solution.
    (iii) ∫₀ᵗ e^{−α(t−s)} ds = (1 − e^{−αt})/α, and |ε₂(s)| ≤ ‖ε(s)‖ ≤ ‖ε(0)‖ by (10), so
          |ε₁(t)| ≤ e^{−αt}|ε₁(0)| + 2‖ε(0)‖(1 − e^{−αt})/α.
    (iv) Lemma 1: with α_τ = max(4ψ/η, ln(2ψ/η)/τ) both ψe^{−ατ} and 2ψ/α equal η/2 at α = α_τ
         (from the respective terms of the max) and decrease strictly in α, so α > α_τ gives
         |ε₁(t)| < η for all t > τ.

    Returns
    -------
    Identity
        lhs the variation-of-constants formula for ε₁, rhs the bound; residuals of each step.
    """
    es = drone_exact_system()
    K = observer_gain(es)
    M = es.A + U * es.B - K * es.C
    row1 = sp.ImmutableMatrix(M[0, :])
    row1_ok = is_zero(row1 - sp.Matrix([[-ALPHA, 2, 0]]))

    t, s = sp.symbols("t s", nonnegative=True)
    e10 = sp.Symbol("epsilon1_0", real=True)
    e2 = sp.Function("epsilon2")
    e1 = sp.exp(-ALPHA * t) * e10 + 2 * sp.Integral(sp.exp(-ALPHA * (t - s)) * e2(s), (s, 0, t))
    ode_res = sp.simplify(sp.diff(e1, t) - (-ALPHA * e1 + 2 * e2(t)))
    init_res = sp.simplify(e1.subs(t, 0).doit() - e10)
    kernel = sp.simplify(sp.integrate(sp.exp(-ALPHA * (t - s)), (s, 0, t)))
    kernel_res = sp.simplify(kernel - (1 - sp.exp(-ALPHA * t)) / ALPHA)

    psi, tau, eta = sp.symbols("psi tau eta", positive=True)
    a1 = 4 * psi / eta
    a2 = sp.log(2 * psi / eta) / tau
    term_exp = psi * sp.exp(-ALPHA * tau)
    term_lin = 2 * psi / ALPHA
    at_a2 = sp.simplify(term_exp.subs(ALPHA, a2) - eta / 2)
    at_a1 = sp.simplify(term_lin.subs(ALPHA, a1) - eta / 2)
    decreasing = (sp.diff(term_exp, ALPHA).is_negative is True
                  and sp.diff(term_lin, ALPHA).is_negative is True
                  and sp.diff(sp.exp(-ALPHA * t), t).is_negative is True)
    bound = sp.exp(-ALPHA * t) * sp.Abs(e10) + 2 * sp.Symbol("norm_eps0", nonnegative=True) * kernel
    holds = (row1_ok and ode_res == 0 and init_res == 0 and kernel_res == 0 and at_a1 == 0
             and at_a2 == 0 and decreasing)
    return Identity(
        name="lemma1_bound",
        equation="Section 3.3, Lemma 1",
        statement="|ε₁(t)| ≤ e^{−αt}|ε₁(0)| + 2‖ε(0)‖(1 − e^{−αt})/α, hence for α > α_τ = "
                  "max(4ψ/η, ln(2ψ/η)/τ) and ‖ε(0)‖ < ψ: |ε₁(t)| < η for t > τ.",
        lhs=e1,
        rhs=bound,
        residual=[ode_res, init_res, kernel_res, at_a1, at_a2],
        holds=bool(holds),
        steps=(("first row of A + uB − KC", row1),
               ("ODE residual of the variation-of-constants formula", ode_res),
               ("∫₀ᵗ e^{−α(t−s)} ds", kernel), ("ψe^{−ατ} − η/2 at α = ln(2ψ/η)/τ", at_a2),
               ("2ψ/α − η/2 at α = 4ψ/η", at_a1), ("terms decreasing in α", decreasing)),
    )


def all_identities() -> list[Identity]:
    """Every identity of this catalogue for the drone, in the order of the paper.

    Returns
    -------
    list of Identity
        The twelve identities, from the moving frame (4) to Lemma 1.
    """
    return [
        moving_frame_identity(),
        embedding_identity(),
        embedding_equivalence(),
        manifold_invariance(),
        target_equilibrium(),
        rotational_symmetry(),
        reflection_symmetry(),
        error_dynamics_identity(),
        kc_identity(),
        lyapunov_identity(),
        observability_identity(),
        lemma1_bound(),
    ]
