"""The paper's identities, each derived by sympy and checked exactly.

Every function returns an :class:`Identity`: the two sides of the claimed equality, their
canonically simplified difference (``residual``), the intermediate results that the derivation
went through (``steps``) and ``holds`` — True exactly when every residual simplifies to zero
(and, for the claims that are inequalities or non-vanishing statements, when sympy decides the
sign from the assumptions α > 0, u_max > 0).

Notation of the paper: z = (z₁, z₂, z₃) = (x̃² + ỹ², x̃, ỹ); observer ẑ; error ε = ẑ − z;
gain K' = (α, 2, 0); e₁₁ the 3 × 3 matrix with a single 1 in position (1, 1).

The matrices A, B, b, C are never typed in: they come from :func:`designkit.symbolic.embed`
applied to the moving-frame model (4) (itself computed from (1)), in exact rational arithmetic.
Where a function compares with "the paper's value", that value is the statement being checked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp

from designkit.symbolic.embedding import Embedding, embed, linear_equivalence
from designkit.symbolic.moving_frame import moving_frame_reduction, rotation_matrix
from designkit.systems import Problem, StateAffineSystem, SymbolicModel

__all__ = [
    "Identity",
    "ExactSystem",
    "exact_system",
    "drone_exact_system",
    "paper_matrices",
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

ALPHA = sp.Symbol("alpha", positive=True)
U = sp.Symbol("u", real=True)
U_MAX = sp.Symbol("u_max", positive=True)
T = sp.Symbol("t", nonnegative=True)


@dataclass(frozen=True, eq=False)
class Identity:
    """One checked identity of the paper.

    Attributes
    ----------
    name : str
        Stable identifier (``"identity_10"``, ``"kc_identity"``, …).
    equation : str
        Where it stands in the paper (``"(10)"``, ``"Section 3.1"``).
    statement : str
        The identity in words, in the paper's notation.
    lhs, rhs : sympy objects
        The two sides as derived (lhs) and as claimed (rhs).
    residual : sympy object
        Canonical simplification of lhs − rhs (zero matrix / 0 when the identity holds).
    holds : bool
    steps : tuple of (label, sympy object)
        Intermediate results of the derivation, for the report and the proofs' evidence.
    """

    name: str
    equation: str
    statement: str
    lhs: Any
    rhs: Any
    residual: Any
    holds: bool
    steps: tuple[tuple[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (sympy objects as strings)."""
        return {
            "name": self.name,
            "equation": self.equation,
            "statement": self.statement,
            "holds": bool(self.holds),
            "lhs": _str(self.lhs),
            "rhs": _str(self.rhs),
            "residual": _str(self.residual),
            "steps": {label: _str(v) for label, v in self.steps},
        }


def _str(v: Any) -> Any:
    if isinstance(v, sp.MatrixBase):
        return [[str(e) for e in row] for row in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_str(e) for e in v]
    if isinstance(v, dict):
        return {str(k): _str(e) for k, e in v.items()}
    if isinstance(v, bool):
        return v
    return str(v)


def _is_zero(v: Any) -> bool:
    if isinstance(v, sp.MatrixBase):
        return all(sp.simplify(e) == 0 for e in v)
    return sp.simplify(v) == 0


@dataclass(frozen=True, eq=False)
class ExactSystem:
    """The matrices of (5) in exact arithmetic, with the coordinate symbols and relations."""

    A: sp.ImmutableMatrix
    B: sp.ImmutableMatrix
    b: sp.ImmutableMatrix
    C: sp.ImmutableMatrix
    symbols: tuple[sp.Symbol, ...]
    relations: tuple[sp.Expr, ...]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def p(self) -> int:
        return self.C.shape[0]


SystemSource = Embedding | Problem | StateAffineSystem | ExactSystem | None
"""Where the exact matrices of (5) come from; ``None`` is the drone."""


def drone_exact_system() -> ExactSystem:
    """A, B, b, C of (5) for the drone, as derived from (1) → (4) → embedding (cached)."""
    from designkit.problems.drone import drone_derivation

    _, _, emb = drone_derivation()
    return exact_system(emb)


def exact_system(source: SystemSource = None) -> ExactSystem:
    """Exact matrices of (5) for ``source``; ``None`` means the drone.

    An :class:`~designkit.symbolic.Embedding` provides them exactly; a numeric
    :class:`~designkit.systems.StateAffineSystem` (or a :class:`~designkit.systems.Problem`)
    is converted entry by entry to the nearest simple rational (``sympy.nsimplify``).
    """
    if source is None:
        return drone_exact_system()
    if isinstance(source, ExactSystem):
        return source
    if isinstance(source, Embedding):
        if source.A_exact is None:
            return exact_system(source.system)
        return ExactSystem(source.A_exact, source.B_exact, source.b_exact, source.C_exact,
                           tuple(source.system.symbols), tuple(source.system.relations))
    if isinstance(source, Problem):
        return exact_system(source.system)
    if isinstance(source, StateAffineSystem):
        def q(a: Any) -> sp.ImmutableMatrix:
            return sp.ImmutableMatrix(sp.Matrix(a.tolist()).applyfunc(
                lambda v: sp.nsimplify(v, rational=True)))
        return ExactSystem(q(source.A), q(source.B), q(source.b.reshape(-1, 1)), q(source.C),
                           tuple(source.symbols), tuple(source.relations))
    raise ValueError(
        "source must be an Embedding, Problem, StateAffineSystem, ExactSystem or None (the drone); "
        f"got {type(source).__name__}"
    )


def paper_matrices() -> dict[str, sp.ImmutableMatrix]:
    """The matrices of (5) exactly as printed in Section 2.1 (the values being checked)."""
    return {
        "A": sp.ImmutableMatrix([[0, 2, 0], [0, 0, 0], [0, 0, 0]]),
        "B": sp.ImmutableMatrix([[0, 0, 0], [0, 0, 1], [0, -1, 0]]),
        "b": sp.ImmutableMatrix([0, 1, 0]),
        "C": sp.ImmutableMatrix([[1, 0, 0]]),
    }


def _paper_gain(es: ExactSystem, alpha: sp.Expr = ALPHA) -> sp.Matrix:
    """K = (α I + A') C' (designkit's general form of the paper's K' = (α, 2, 0))."""
    return (alpha * sp.eye(es.n) + es.A.T) * es.C.T


def _eps(n: int) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"epsilon1:{n + 1}", real=True))


# ---------------------------------------------------------------------------------------------
# (3) → (4): the moving frame
# ---------------------------------------------------------------------------------------------
def moving_frame_identity(model: SymbolicModel | None = None) -> Identity:
    """(4) from (1) by the rotation (3): d/dt x̃ = u ỹ + 1, d/dt ỹ = −u x̃, ρ² = x̃² + ỹ².

    Derived twice: by :func:`moving_frame_reduction` (Jacobian of (3) times (1), then
    substitution of (x, y) = R(θ)'(x̃, ỹ)), and along a trajectory t ↦ (x(t), y(t), θ(t)) of (1)
    by differentiating x̃(t) = x cos θ + y sin θ, ỹ(t) = −x sin θ + y cos θ with the chain rule.
    Both are compared with the paper's (4).
    """
    from designkit.problems.drone import drone_original_model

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
    holds = _is_zero(res1) and res_out == 0 and _is_zero(res2)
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
def manifold_invariance(system: SystemSource = None) -> Identity:
    """Each relation g(z) = 0 (for the drone 𝒵 = {z₁ = z₂² + z₃²}) is invariant under (5).

    For every input value u: ∇g · (A z + u B z + b) reduces to 0 modulo the ideal generated by
    the relations (a Gröbner-basis normal form), so the vector field is tangent to their zero set.
    """
    es = exact_system(system)
    z = sp.Matrix(es.symbols)
    field = es.A * z + U * es.B * z + es.b
    rels = [sp.expand(g) for g in es.relations]
    if not rels:
        return Identity("manifold_invariance", "Section 2.2", "The system has no relations to check.",
                        [], [], [], True)
    G = sp.groebner(rels, *es.symbols, order="grevlex")
    derivs, remainders = [], []
    for g in rels:
        dg = sp.expand((sp.Matrix([g]).jacobian(z) * field)[0])
        derivs.append(dg)
        # reduce the u⁰ and u¹ parts separately (the relations do not involve u)
        parts = sp.Poly(dg, U).all_coeffs() if dg != 0 else []
        rem = sum((G.reduce(sp.expand(c))[1] * U**k for k, c in enumerate(reversed(parts))
                   if sp.expand(c) != 0), sp.Integer(0))
        remainders.append(sp.expand(rem))
    holds = all(sp.expand(r) == 0 for r in remainders)
    return Identity(
        name="manifold_invariance",
        equation="Section 2.2",
        statement="The manifold of the relations (𝒵 = {z₁ = z₂² + z₃²} for the drone) is "
                  "invariant under (5) for every input u.",
        lhs=derivs,
        rhs=[0] * len(derivs),
        residual=remainders,
        holds=bool(holds),
        steps=(("relations", rels), ("d/dt g along (5)", derivs)),
    )


def embedding_identity(reduced: SymbolicModel | None = None) -> Identity:
    """The embedding (5) of (4) with h = x̃² + ỹ²: z = (x̃² + ỹ², x̃, ỹ) and the paper's A, B, b, C.

    Derived by :func:`embed` (closure of Lie derivatives); checked: (i) the matrices equal the
    paper's, exactly; (ii) the embedding identity ∂z/∂x (f₀ + u f₁) = A z + u B z + b and
    h = C z as polynomials; (iii) the relations are {z₁ − z₂² − z₃²}; (iv) invariance of 𝒵.
    """
    from designkit.problems.drone import drone_derivation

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
    coords_ok = emb.coordinates.shape == coords_expected.shape and _is_zero(emb.coordinates - coords_expected)
    inv = manifold_invariance(emb)
    holds = (shapes_ok and all(_is_zero(v) for v in mat_res.values()) and _is_zero(r_f)
             and _is_zero(r_h) and rel_ok and coords_ok and inv.holds)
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

    Finds the constant invertible T with z⁽¹⁾(x, y, θ) = T z⁽⁴⁾(R(θ)(x, y)) and checks
    A⁽¹⁾ = T A T⁻¹, B⁽¹⁾ = T B T⁻¹, b⁽¹⁾ = T b, C⁽¹⁾ = C T⁻¹ — so (1) and (4) have the same
    state-affine embedding up to a linear change of coordinates.
    """
    from designkit.problems.drone import drone_original_model

    original = original or drone_original_model()
    red = moving_frame_reduction(original)
    emb4 = embed(red.drift, red.control_field, red.output, red.states)
    emb1 = embed(original.drift, original.control_field, original.output, original.states)
    x, y, th = original.states
    xt, yt = red.states
    frame = rotation_matrix(th) * sp.Matrix([x, y])
    Tm = linear_equivalence(emb4, emb1, {xt: frame[0], yt: frame[1]})
    if Tm is None:
        return Identity("embedding_from_1", "(1) → (5)",
                        "No linear change of coordinates relates the two embeddings.",
                        emb1.coordinates, emb4.coordinates, "no T", False)
    Ti = Tm.inv()
    res = {
        "A": sp.ImmutableMatrix(emb1.A_exact - Tm * emb4.A_exact * Ti),
        "B": sp.ImmutableMatrix(emb1.B_exact - Tm * emb4.B_exact * Ti),
        "b": sp.ImmutableMatrix(emb1.b_exact - Tm * emb4.b_exact),
        "C": sp.ImmutableMatrix(emb1.C_exact - emb4.C_exact * Ti),
    }
    r_f, r_h = emb1.identity_residuals()
    inv = manifold_invariance(emb1)
    holds = all(_is_zero(v) for v in res.values()) and _is_zero(r_f) and _is_zero(r_h) and inv.holds
    return Identity(
        name="embedding_from_1",
        equation="(1) → (5)",
        statement="Embedding (1) with h = x² + y² gives z⁽¹⁾ = T z with T constant and invertible; "
                  "its matrices are T A T⁻¹, T B T⁻¹, T b, C T⁻¹ and its manifold is invariant.",
        lhs=emb1.coordinates,
        rhs=sp.ImmutableMatrix(Tm * emb4.coordinates.subs({xt: frame[0], yt: frame[1]}, simultaneous=True)),
        residual=res,
        holds=bool(holds),
        steps=(("T", Tm), ("coordinates from (1)", emb1.coordinates),
               ("A from (1)", emb1.A_exact), ("B from (1)", emb1.B_exact),
               ("relations from (1)", list(emb1.relations))),
    )


def target_equilibrium(system: SystemSource = None) -> Identity:
    """The equilibria of (5) on 𝒵 at u = u_max: the unique one is z* = (r², 0, −r), r = 1/u_max.

    Solves A z + u_max B z + b = 0 together with the relations (u_max a positive symbol) and
    evaluates the paper's printed z* = (r², −r, 0), which is *not* an equilibrium:
    A z + u_max B z + b = (−2r, 1, 1) there.
    """
    es = exact_system(system)
    z = sp.Matrix(es.symbols)
    r = 1 / U_MAX
    eqs = list(es.A * z + U_MAX * es.B * z + es.b) + list(es.relations)
    sols = sp.solve(eqs, list(es.symbols), dict=True)
    sols = [s for s in sols if all(sp.sympify(v).is_real is not False for v in s.values())]
    designkit_target = sp.Matrix([r**2, 0, -r])
    paper_target = sp.Matrix([r**2, -r, 0])
    at_paper = sp.simplify((es.A + U_MAX * es.B) * paper_target + es.b)
    at_designkit = sp.simplify((es.A + U_MAX * es.B) * designkit_target + es.b)
    unique = len(sols) == 1 and all(
        sp.simplify(sols[0].get(s, s) - designkit_target[i]) == 0 for i, s in enumerate(es.symbols)
    )
    paper_fails = not _is_zero(at_paper)
    holds = unique and _is_zero(at_designkit) and paper_fails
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
    """
    es = drone_exact_system()
    K = sp.Matrix([ALPHA, 2, 0])  # the paper's K' = (α, 2, 0), Section 2.2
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
    e = _eps(3)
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
    holds = _is_zero(residual) and jac_det != 0 and manifold_consistency == 0 and _is_zero(roundtrip)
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


def kc_identity(system: SystemSource = None) -> Identity:
    """KC = A' + α e₁₁ (Section 3.1), with the paper's K' = (α, 2, 0).

    Also checks that designkit's general gain K = (α I + A')C' reproduces the paper's K.
    """
    es = exact_system(system)
    n = es.n
    e11 = sp.zeros(n, n)
    e11[0, 0] = 1
    K_formula = _paper_gain(es)
    steps: list[tuple[str, Any]] = [("(α I + A')C'", sp.ImmutableMatrix(K_formula))]
    if n == 3 and es.p == 1:
        K_paper = sp.Matrix([ALPHA, 2, 0])
        gain_res = sp.ImmutableMatrix((K_formula - K_paper).applyfunc(sp.expand))
        steps.append(("(α I + A')C' − (α, 2, 0)'", gain_res))
        gain_ok = _is_zero(gain_res)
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
        holds=bool(_is_zero(residual) and gain_ok),
        steps=tuple(steps),
    )


def lyapunov_identity(system: SystemSource = None) -> Identity:
    """Identity (10): ½ d/dt ‖ε‖² = ε'Aε − ε'KCε = −α ε₁² along ε̇ = (A + uB − KC)ε, for every u.

    With K = (α I + A')C' (= (α, 2, 0)' for the drone).  For a general output matrix the claim
    reads −α ‖Cε‖²; it holds iff the symmetric part of A + uB − KC is −α C'C for all u.
    The steps record ε'uBε (zero because B is skew-symmetric) and the middle expression of (10).
    """
    es = exact_system(system)
    e = _eps(es.n)
    K = _paper_gain(es)
    M = es.A + U * es.B - K * es.C
    half_ddt = sp.expand((e.T * M * e)[0])
    middle = sp.expand((e.T * es.A * e)[0] - (e.T * K * es.C * e)[0])
    u_part = sp.expand((e.T * U * es.B * e)[0])
    Ce = es.C * e
    rhs = sp.expand(-ALPHA * (Ce.T * Ce)[0])
    residual = sp.expand(half_ddt - rhs)
    return Identity(
        name="identity_10",
        equation="(10)",
        statement="½ d/dt ‖ε‖² = ε'Aε − ε'KCε = −α ε₁² along the error dynamics of (8), for every input u.",
        lhs=half_ddt,
        rhs=rhs,
        residual=residual,
        holds=bool(residual == 0 and sp.expand(middle - rhs) == 0),
        steps=(("ε'uBε", u_part), ("ε'Aε − ε'KCε", middle),
               ("symmetric part of A + uB − KC", sp.ImmutableMatrix((M + M.T) / 2))),
    )


def observability_identity(system: SystemSource = None,
                           u_values: Sequence[float] | None = None) -> Identity:
    """The pair (C, A − A' + uB − α e₁₁) is observable at u = ±u_max for every α > 0.

    M(u) = A + uB − KC with K = (αI + A')C' is the matrix of the error dynamics of (8); for the
    drone KC = A' + α e₁₁, so M(u) = A − A' + uB − α e₁₁ (recorded as a step).  Symbolic in α and
    u: the observability matrix O = [C; CM; …; CMⁿ⁻¹] has determinant (det(O'O) when C has several
    rows) an exact polynomial; sympy decides it is nonzero at u = ±u_max for α > 0, u_max > 0
    (for the drone det O = 4u), and that it vanishes at u = 0 (the observability singularity).

    ``u_values``: check these input values (exact rationals) instead of the symbolic ±u_max; then
    ``holds`` means "nonzero at each of them" and the value at u = 0 is only recorded.
    """
    es = exact_system(system)
    n = es.n
    e11 = sp.zeros(n, n)
    e11[0, 0] = 1
    M = es.A + U * es.B - _paper_gain(es) * es.C
    rows = [es.C]
    for _ in range(n - 1):
        rows.append(rows[-1] * M)
    O = sp.Matrix.vstack(*rows)
    det = sp.factor(O.det() if O.shape[0] == n else (O.T * O).det())
    at_zero = sp.factor(det.subs(U, 0))
    steps: list[tuple[str, Any]] = [("observability matrix", sp.ImmutableMatrix(O)),
                                    ("det at u = 0", at_zero)]
    if es.p == 1:
        paper_form = es.A - es.A.T + U * es.B - ALPHA * e11
        steps.append(("(A + uB − KC) − (A − A' + uB − α e₁₁)",
                      sp.ImmutableMatrix((M - paper_form).applyfunc(sp.expand))))
    if u_values is None:
        values: list[Any] = [U_MAX, -U_MAX]
        labels = ["u_max", "−u_max"]
    else:
        values = [sp.nsimplify(float(v), rational=True) for v in u_values]
        labels = [str(v) for v in values]
    at_values = [sp.factor(det.subs(U, v)) for v in values]
    for lab, v in zip(labels, at_values, strict=True):
        steps.append((f"det at u = {lab}", v))
    nonzero = all(v.is_zero is False for v in at_values)
    holds = nonzero and (at_zero == 0 if u_values is None else True)
    return Identity(
        name="observability_pm_umax",
        equation="Section 3.1, 3.2",
        statement="det of the observability matrix of (C, A − A' + uB − α e₁₁) is nonzero at "
                  "u = ±u_max for every α > 0 and zero at u = 0." if u_values is None else
                  f"(C, A + uB − KC) is observable at u ∈ {labels} for every α > 0.",
        lhs=det,
        rhs="nonzero at " + ", ".join(f"u = {lab}" for lab in labels),
        residual=at_values,
        holds=bool(holds),
        steps=tuple(steps),
    )


# ---------------------------------------------------------------------------------------------
# Symmetries: unobservability of (1) and of (4) at u = 0
# ---------------------------------------------------------------------------------------------
def _time_functions(names: Sequence[str]) -> tuple[sp.Symbol, list[sp.Expr], sp.Expr]:
    t = sp.Symbol("t", real=True)
    return t, [sp.Function(nm)(t) for nm in names], sp.Function("u")(t)


def rotational_symmetry(model: SymbolicModel | None = None, position: tuple[int, int] = (0, 1),
                        heading: int = 2) -> Identity:
    """Rotated trajectories of (1) are trajectories with the same input and the same output.

    For a trajectory (x(t), y(t), θ(t)) of (1) with input u(t) and any θ₀, the rotated curve
    X = x cos θ₀ − y sin θ₀, Y = x sin θ₀ + y cos θ₀, Θ = θ + θ₀ satisfies (1) with the same u
    (residual d/dt(X, Y, Θ) − f(X, Y, Θ, u) simplifies to 0 after substituting (1)), and
    X² + Y² = x² + y².  The orbit of a point has tangent (−y, x, 1) ≠ 0 at θ₀ = 0: a continuum of
    indistinguishable points, so (1) is not locally weakly observable.
    """
    from designkit.problems.drone import drone_original_model

    model = model or drone_original_model()
    d = len(model.states)
    idx = (*position, heading)
    if len(position) != 2 or any(not isinstance(i, int) or not 0 <= i < d for i in idx) or len(set(idx)) != 3:
        raise ValueError(f"position {position!r} and heading {heading!r} must be three distinct state "
                         f"indices in 0..{d - 1}")
    names = [str(s) for s in model.states]
    t, funcs, uf = _time_functions(names)
    th0 = sp.Symbol("theta_0", real=True)
    st = dict(zip(model.states, funcs, strict=True))
    field = model.vector_field.subs(model.input_symbol, uf).subs(st, simultaneous=True)
    px, py = (funcs[i] for i in position)
    th = funcs[heading]
    rotated = list(funcs)
    rotated[position[0]] = px * sp.cos(th0) - py * sp.sin(th0)
    rotated[position[1]] = px * sp.sin(th0) + py * sp.cos(th0)
    rotated[heading] = th + th0
    d_rot = sp.Matrix(rotated).diff(t).subs({f.diff(t): field[i] for i, f in enumerate(funcs)})
    field_at_rot = model.vector_field.subs(model.input_symbol, uf).subs(
        dict(zip(model.states, rotated, strict=True)), simultaneous=True)
    residual = sp.Matrix([sp.simplify(sp.expand_trig(sp.expand(e))) for e in d_rot - field_at_rot])
    out_rot = model.output.subs(dict(zip(model.states, rotated, strict=True)), simultaneous=True)
    out_res = sp.simplify(sp.expand_trig(sp.expand(out_rot - model.output.subs(st, simultaneous=True))))
    # tangent of the orbit through the point (state symbols, real) at θ₀ = 0
    tangent = sp.Matrix(rotated).diff(th0).subs(th0, 0).subs(
        {f: s for f, s in zip(funcs, model.states, strict=True)}, simultaneous=True)
    tangent_norm2 = sp.simplify(sum(e**2 for e in tangent))
    holds = _is_zero(residual) and out_res == 0 and tangent_norm2.is_positive is True
    return Identity(
        name="rotational_symmetry",
        equation="Section 2.1",
        statement="(x cos θ₀ − y sin θ₀, x sin θ₀ + y cos θ₀, θ + θ₀) is a trajectory of (1) with the "
                  "same input and the same output x² + y², for every θ₀ and every input u(·).",
        lhs=sp.ImmutableMatrix(d_rot),
        rhs=sp.ImmutableMatrix(field_at_rot),
        residual=sp.ImmutableMatrix(list(residual) + [out_res]),
        holds=bool(holds),
        steps=(("rotated state", sp.ImmutableMatrix(rotated)), ("output residual", out_res),
               ("orbit tangent at θ₀ = 0", sp.ImmutableMatrix(tangent)),
               ("|tangent|²", tangent_norm2)),
    )


def reflection_symmetry(reduced: SymbolicModel | None = None, reflected: int = 1) -> Identity:
    """The reflection ỹ → −ỹ makes (4) unobservable at u = 0.

    For a trajectory (x̃(t), ỹ(t)) of (4) with input u(t), the reflected curve (x̃, −ỹ) is a
    trajectory of (4) with input −u and the same output x̃² + ỹ².  At u ≡ 0 the input is the same,
    so the distinct initial states (x̃₀, ±ỹ₀), ỹ₀ ≠ 0, give the same output (x̃₀ + t)² + ỹ₀² for all
    t: not distinguishable.  With the same input u ≠ 0 the reflected curve is not a trajectory
    (residual (2uỹ, 2ux̃)), so the symmetry is an input-0 phenomenon.
    """
    from designkit.problems.drone import drone_derivation

    if reduced is None:
        _, reduced, _ = drone_derivation()
    if not isinstance(reflected, int) or not 0 <= reflected < len(reduced.states):
        raise ValueError(f"reflected must be a state index in 0..{len(reduced.states) - 1}; "
                         f"got {reflected!r}")
    names = [str(s) for s in reduced.states]
    t, funcs, uf = _time_functions(names)
    st = dict(zip(reduced.states, funcs, strict=True))
    field = reduced.vector_field.subs(reduced.input_symbol, uf).subs(st, simultaneous=True)
    refl = list(funcs)
    refl[reflected] = -funcs[reflected]
    d_refl = sp.Matrix(refl).diff(t).subs({f.diff(t): field[i] for i, f in enumerate(funcs)})

    def field_at(v: sp.Expr) -> sp.Matrix:
        return reduced.vector_field.subs(reduced.input_symbol, v).subs(
            dict(zip(reduced.states, refl, strict=True)), simultaneous=True)

    res_neg = sp.Matrix([sp.expand(e) for e in d_refl - field_at(-uf)])
    res_same = sp.Matrix([sp.expand(e) for e in d_refl - field_at(uf)])
    res_same_at_0 = res_same.subs(uf, 0)
    out_res = sp.expand(reduced.output.subs(dict(zip(reduced.states, refl, strict=True)), simultaneous=True)
                        - reduced.output.subs(st, simultaneous=True))
    # explicit solutions at u ≡ 0 from (x̃₀, ±ỹ₀)
    x0, y0 = sp.symbols("xt_0 yt_0", real=True)
    sol = {}
    for sign in (1, -1):
        init = [x0, y0]
        init[reflected] = sign * init[reflected]
        drift = reduced.drift
        # (4) at u = 0 is ẋ = f₀ with f₀ constant (1, 0): integrate symbolically
        if any(sp.sympify(e).free_symbols for e in drift):
            raise ValueError("reflection_symmetry expects a constant drift f₀ (as in (4))")
        traj = [init[i] + drift[i] * T for i in range(len(init))]
        sol[sign] = sp.expand(reduced.output.subs(dict(zip(reduced.states, traj, strict=True)),
                                                  simultaneous=True))
    out_diff_u0 = sp.expand(sol[1] - sol[-1])
    holds = (_is_zero(res_neg) and _is_zero(res_same_at_0) and out_res == 0 and out_diff_u0 == 0
             and not _is_zero(res_same))
    return Identity(
        name="reflection_u0",
        equation="Section 2.1",
        statement="(x̃, −ỹ) is a trajectory of (4) with input −u and the same output; at u = 0 "
                  "(x̃₀, ỹ₀) and (x̃₀, −ỹ₀) are indistinguishable.",
        lhs=sp.ImmutableMatrix(d_refl),
        rhs=sp.ImmutableMatrix(field_at(-uf)),
        residual=sp.ImmutableMatrix(list(res_neg) + [out_res]),
        holds=bool(holds),
        steps=(("residual with the same input u", sp.ImmutableMatrix(res_same)),
               ("output at u = 0 from (x̃₀, ỹ₀)", sol[1]), ("output at u = 0 from (x̃₀, −ỹ₀)", sol[-1])),
    )


# ---------------------------------------------------------------------------------------------
# Lemma 1
# ---------------------------------------------------------------------------------------------
def lemma1_alpha_tau(psi: float, tau: float, eta: float) -> float:
    """An explicit α_τ of Lemma 1: α_τ = max(4ψ/η, ln(2ψ/η)/τ).

    For α > α_τ, ‖ε(0)‖ < ψ and t > τ the bound of Section 3.3 gives
    |ε₁(t)| < ψ e^{−ατ} + 2ψ/α ≤ η/2 + η/2 = η.
    """
    import math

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
    """
    es = drone_exact_system()
    K = _paper_gain(es)
    M = es.A + U * es.B - K * es.C
    row1 = sp.ImmutableMatrix(M[0, :])
    row1_ok = _is_zero(row1 - sp.Matrix([[-ALPHA, 2, 0]]))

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
    """Every identity of this module for the drone, in the order of the paper."""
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
