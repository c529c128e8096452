"""Exact identities of state-affine systems (5), derived by sympy: the machinery, for any system.

Every function returns an :class:`Identity`: the two sides of the claimed equality, their
canonically simplified difference (``residual``), the intermediate results that the derivation
went through (``steps``) and ``holds`` — True exactly when every residual simplifies to zero
(and, for the claims that are inequalities or non-vanishing statements, when sympy decides the
sign from the assumptions α > 0, u_max > 0).

Notation of the paper: ż = A z + u B z + b, s = C z (5); observer ẑ (6); error ε = ẑ − z; the
gain family K(α) = K₀ + α K₁ with K₀ = A'C', K₁ = C' (:func:`gain_family`, the exact twin of
:meth:`designkit.observers.ConstantGainObserver.paper`; for the drone K' = (α, 2, 0)).

This module takes a system or a model and never assumes which one: the exact matrices come from
an :class:`~designkit.symbolic.Embedding`, a :class:`~designkit.systems.StateAffineSystem`, a
:class:`~designkit.systems.Problem` or an :class:`ExactSystem` (:func:`exact_system`).  The
paper's specific claims about the drone — (4), the matrices of (5), (8), KC = A' + α e₁₁, the
target, Lemma 1 — are the catalogue :mod:`designkit.problems.drone_identities`, which calls
these functions with the drone and compares with the paper's printed values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp
from sympy.polys.constructor import construct_domain

from designkit.symbolic.embedding import Embedding, embed, linear_equivalence
from designkit.symbolic.moving_frame import moving_frame_reduction, rotation_matrix
from designkit.systems import Problem, StateAffineSystem, SymbolicModel

__all__ = [
    "ALPHA",
    "U",
    "U_MAX",
    "T",
    "Identity",
    "ExactSystem",
    "SystemSource",
    "exact_system",
    "gain_family",
    "observer_gain",
    "target_equilibrium",
    "error_symbols",
    "is_zero",
    "manifold_invariance",
    "embedding_equivalence",
    "lyapunov_identity",
    "observability_identity",
    "rotational_symmetry",
    "reflection_symmetry",
]

ALPHA = sp.Symbol("alpha", positive=True)
"""The observer's tuning parameter α > 0 of Section 2.2, as a sympy symbol."""
U = sp.Symbol("u", real=True)
"""The input value u (frozen or pointwise), as a sympy symbol."""
U_MAX = sp.Symbol("u_max", positive=True)
"""The input bound u_max > 0, as a sympy symbol (r = 1/u_max)."""
T = sp.Symbol("t", nonnegative=True)
"""Time t ≥ 0, as a sympy symbol."""


@dataclass(frozen=True, eq=False)
class Identity:
    """One checked identity: both sides, the residual, the derivation's steps and the verdict.

    Parameters
    ----------
    name : str
        Stable identifier (``"identity_10"``, ``"kc_identity"``, …).
    equation : str
        Where it stands in the paper (``"(10)"``, ``"Section 3.1"``).
    statement : str
        The identity in words, in the paper's notation.
    lhs : sympy object
        The side as derived.
    rhs : sympy object
        The side as claimed.
    residual : sympy object
        Canonical simplification of lhs − rhs (zero matrix / 0 when the identity holds).
    holds : bool
        True exactly when every residual simplifies to zero (and the sign conditions are decided).
    steps : tuple of (str, sympy object), optional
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
        """JSON-ready form (sympy objects as strings).

        Returns
        -------
        dict
            Keys ``name``, ``equation``, ``statement``, ``holds``, ``lhs``, ``rhs``,
            ``residual``, ``steps`` (a mapping label → value).
        """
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


def is_zero(v: Any) -> bool:
    """Whether a sympy expression, or every entry of a sympy matrix, simplifies to 0.

    Parameters
    ----------
    v : sympy expression or sympy matrix
        The residual to decide.

    Returns
    -------
    bool
        True when ``sympy.simplify`` reduces ``v`` (each entry of ``v``) to 0.
    """
    if isinstance(v, sp.MatrixBase):
        return all(sp.simplify(e) == 0 for e in v)
    return sp.simplify(v) == 0


@dataclass(frozen=True, eq=False)
class ExactSystem:
    """The matrices of (5) in exact arithmetic, with the coordinate symbols and relations.

    Parameters
    ----------
    A, B : sympy.ImmutableMatrix
        The (n, n) matrices of ż = A z + u (B z + b_u) + b (5).
    b : sympy.ImmutableMatrix
        The (n, 1) constant term b of (5).
    C : sympy.ImmutableMatrix
        The (p, n) output matrix, s = C z.
    symbols : tuple of sympy.Symbol
        The coordinates z₁ … zₙ.
    relations : tuple of sympy expressions
        The invariant relations g(z) = 0 (for the drone z₁ − z₂² − z₃²).
    b_u : sympy.ImmutableMatrix or None, optional
        The (n, 1) input vector b_u of (5); None means 0 (the paper's (5)).
    """

    A: sp.ImmutableMatrix
    B: sp.ImmutableMatrix
    b: sp.ImmutableMatrix
    C: sp.ImmutableMatrix
    symbols: tuple[sp.Symbol, ...]
    relations: tuple[sp.Expr, ...]
    b_u: sp.ImmutableMatrix | None = None

    def __post_init__(self) -> None:
        if self.b_u is None:
            object.__setattr__(self, "b_u", sp.ImmutableMatrix(sp.zeros(self.A.shape[0], 1)))

    def field(self, z: sp.MatrixBase, u: sp.Expr | None = None) -> sp.Matrix:
        """The vector field A z + u (B z + b_u) + b of (5), exactly.

        Parameters
        ----------
        z : sympy column
            The state (symbols or values), n entries.
        u : sympy expression, optional
            The input (default the symbol :data:`U`).

        Returns
        -------
        sympy.Matrix
            The (n, 1) field.
        """
        uu = U if u is None else u
        zz = sp.Matrix(z)
        return self.A * zz + uu * (self.B * zz + self.b_u) + self.b

    @property
    def n(self) -> int:
        """The state dimension n of (5)."""
        return self.A.shape[0]

    @property
    def p(self) -> int:
        """The number p of outputs (rows of C)."""
        return self.C.shape[0]


SystemSource = Embedding | Problem | StateAffineSystem | ExactSystem
"""Where the exact matrices of (5) come from (see :func:`exact_system`)."""


def exact_system(source: SystemSource) -> ExactSystem:
    """Exact matrices A, B, b, C of (5) for ``source``.

    An :class:`~designkit.symbolic.Embedding` provides them exactly; a numeric
    :class:`~designkit.systems.StateAffineSystem` (or a :class:`~designkit.systems.Problem`)
    is converted entry by entry to the nearest simple rational (``sympy.nsimplify``).  The
    drone's exact system is :func:`designkit.problems.drone_identities.drone_exact_system`.

    Parameters
    ----------
    source : Embedding, Problem, StateAffineSystem or ExactSystem
        Where the matrices come from (an ``ExactSystem`` is returned as is).

    Returns
    -------
    ExactSystem
        The exact matrices with the coordinate symbols and relations.

    Raises
    ------
    ValueError
        If ``source`` is none of the accepted types.
    """
    if isinstance(source, ExactSystem):
        return source
    if isinstance(source, Embedding):
        if source.A_exact is None:
            return exact_system(source.system)
        return ExactSystem(source.A_exact, source.B_exact, source.b_exact, source.C_exact,
                           tuple(source.system.symbols), tuple(source.system.relations),
                           source.b_u)
    if isinstance(source, Problem):
        return exact_system(source.system)
    if isinstance(source, StateAffineSystem):
        def _q(a: Any) -> sp.ImmutableMatrix:
            return sp.ImmutableMatrix(sp.Matrix(a.tolist()).applyfunc(
                lambda v: sp.nsimplify(v, rational=True)))
        return ExactSystem(_q(source.A), _q(source.B), _q(source.b.reshape(-1, 1)), _q(source.C),
                           tuple(source.symbols), tuple(source.relations),
                           _q(source.b_u.reshape(-1, 1)))
    raise ValueError(
        "source must be an Embedding, Problem, StateAffineSystem or ExactSystem; "
        f"got {type(source).__name__}"
    )


def gain_family(system: SystemSource) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """The paper's gain family K(α) = K₀ + α K₁ in exact arithmetic: K₀ = A'C', K₁ = C'.

    The exact twin of :meth:`designkit.observers.ConstantGainObserver.paper` (a test checks that
    both give the same matrices): with it K(α)C = A'C'C + α C'C, so for the drone (C = e₁',
    C'C = e₁₁, A'e₁₁ = A') K' = (α, 2, 0) and KC = A' + α e₁₁ (Section 3.1).

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem
        The system (5); converted by :func:`exact_system`.

    Returns
    -------
    K0, K1 : sympy.ImmutableMatrix
        The (n, p) matrices A'C' and C'.

    Raises
    ------
    ValueError
        If ``system`` is not one of the accepted types.
    """
    es = exact_system(system)
    return sp.ImmutableMatrix(es.A.T * es.C.T), sp.ImmutableMatrix(es.C.T)


def observer_gain(system: SystemSource, alpha: sp.Expr = ALPHA) -> sp.Matrix:
    """K(α) = K₀ + α K₁ = (α I + A') C' of the observer (6), exactly (see :func:`gain_family`).

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem
        The system (5).
    alpha : sympy expression, optional
        The value of α (default: the positive symbol :data:`ALPHA`).

    Returns
    -------
    sympy.Matrix
        The (n, p) gain K(α).

    Raises
    ------
    ValueError
        If ``system`` is not one of the accepted types.
    """
    K0, K1 = gain_family(system)
    return sp.Matrix(K0 + alpha * K1)


def error_symbols(n: int) -> sp.Matrix:
    """The error ε = ẑ − z as a column of real symbols ε₁ … εₙ (``epsilon1`` … ``epsilonn``).

    Parameters
    ----------
    n : int
        The dimension n of (5).

    Returns
    -------
    sympy.Matrix
        The (n, 1) column (ε₁, …, εₙ)'.
    """
    return sp.Matrix(sp.symbols(f"epsilon1:{n + 1}", real=True))


# ---------------------------------------------------------------------------------------------
# (5): the invariant manifold; (1) → (5) directly
# ---------------------------------------------------------------------------------------------
def manifold_invariance(system: SystemSource) -> Identity:
    """Each relation g(z) = 0 (for the drone 𝒵 = {z₁ = z₂² + z₃²}) is invariant under (5).

    For every input value u: ∇g · (A z + u B z + b) reduces to 0 modulo the ideal generated by
    the relations (a Gröbner-basis normal form), so the vector field A z + u (B z + b_u) + b is
    tangent to their zero set.

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem
        The system (5) with its relations (see :func:`exact_system`).

    Returns
    -------
    Identity
        ``residual`` lists the reduced derivative of each relation (all 0 when it holds); a
        system without relations holds trivially.

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    es = exact_system(system)
    z = sp.Matrix(es.symbols)
    field = es.field(z)
    rels = [sp.expand(g) for g in es.relations]
    if not rels:
        return Identity("manifold_invariance", "Section 2.2", "The system has no relations to check.",
                        [], [], [], True)
    derivs = [sp.expand((sp.Matrix([g]).jacobian(z) * field)[0]) for g in rels]
    # the u⁰ and u¹ parts of each derivative are reduced separately (the relations do not involve u)
    parts = [[sp.expand(c) for c in (sp.Poly(dg, U).all_coeffs() if dg != 0 else [])] for dg in derivs]
    # one coefficient field for the basis and every polynomial it reduces: integer relations and a
    # derivative with a coefficient 1/4 (e.g. a damping term) must be reduced over ℚ, not ℤ
    coeffs = [c for q in rels + [c for ps in parts for c in ps]
              for c in sp.Poly(q, *es.symbols).coeffs()]
    domain, _ = construct_domain(coeffs, field=True)
    G = sp.groebner(rels, *es.symbols, order="grevlex", domain=domain)
    remainders = []
    for ps in parts:
        rem = sum((G.reduce(c)[1] * U**k for k, c in enumerate(reversed(ps)) if c != 0),
                  sp.Integer(0))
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


def target_equilibrium(problem: Problem) -> Identity:
    """The target z* of ``problem`` is an equilibrium of (5) at u* on the relations, exactly.

    Checks A z* + u* (B z* + b_u) + b = 0 and g(z*) = 0 for every relation g, in rational
    arithmetic (z*, u* and the matrices converted by ``sympy.nsimplify``), and lists the
    equilibria of (5) at u* on the relations (``lhs``; when sympy can enumerate them) so that a
    target that is one of several is visible.  Nothing about a particular system is assumed:
    for the drone this is z* = (r², 0, −r) at u* = u_max; the drone's claim with the paper's
    misprint is :func:`designkit.problems.drone_identities.target_equilibrium`.

    Parameters
    ----------
    problem : Problem
        The problem (system (5), target z*, input u*).

    Returns
    -------
    Identity
        ``rhs`` z*, ``residual`` the field at z* followed by the relations at z* (all 0 when it
        holds), ``lhs`` the equilibria found at u* (a list of dicts; empty when sympy cannot
        enumerate them, e.g. a continuum).

    Raises
    ------
    ValueError
        If ``problem`` is not a Problem.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    es = exact_system(problem)
    zstar = sp.Matrix([sp.nsimplify(float(v), rational=True) for v in problem.z_target])
    ustar = sp.nsimplify(float(problem.u_target), rational=True)
    at_target = sp.simplify(es.field(zstar, ustar))
    rel_at = [sp.simplify(sp.sympify(g).xreplace(dict(zip(es.symbols, zstar, strict=True))))
              for g in es.relations]
    residual = sp.ImmutableMatrix(list(at_target) + rel_at) if rel_at else sp.ImmutableMatrix(at_target)
    z = sp.Matrix(es.symbols)
    sols: list[dict[str, Any]] = []
    try:
        found = sp.solve(list(es.field(z, ustar)) + list(es.relations), list(es.symbols), dict=True)
        sols = [{str(k): v for k, v in s_.items()} for s_ in found
                if all(sp.sympify(v).is_real is not False for v in s_.values())]
    except (NotImplementedError, ValueError):  # sympy cannot enumerate: the check above decides
        sols = []
    holds = is_zero(residual)
    return Identity(
        name="target_equilibrium",
        equation="(5)",
        statement=f"z* = {[str(v) for v in zstar]} is an equilibrium of (5) at u* = {ustar}: "
                  "A z* + u* (B z* + b_u) + b = 0, and it satisfies every relation.",
        lhs=sols,
        rhs=sp.ImmutableMatrix(zstar),
        residual=residual,
        holds=bool(holds),
        steps=(("A z* + u* (B z* + b_u) + b", sp.ImmutableMatrix(at_target)),
               ("relations at z*", rel_at)),
    )


def embedding_equivalence(original: SymbolicModel) -> Identity:
    """Embedding a planar model (1) directly gives a system equivalent to that of its frame (4).

    Reduces ``original`` to its moving frame (3) → (4), embeds both, finds the constant
    invertible T with z⁽¹⁾(x, y, θ) = T z⁽⁴⁾(R(θ)(x, y)) and checks A⁽¹⁾ = T A T⁻¹,
    B⁽¹⁾ = T B T⁻¹, b⁽¹⁾ = T b, C⁽¹⁾ = C T⁻¹ — so (1) and (4) have the same state-affine
    embedding (5) up to a linear change of coordinates.

    Parameters
    ----------
    original : SymbolicModel
        A planar model ẋ = f₀ + u f₁ with states (x, y, θ), invariant under rotations.

    Returns
    -------
    Identity
        ``residual`` maps "A", "B", "b", "C" to the residual matrices; ``holds`` is False with
        residual ``"no T"`` when no linear change of coordinates exists.

    Raises
    ------
    ValueError
        If the model is not invariant under rotation or has no finite embedding.
    """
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
    holds = all(is_zero(v) for v in res.values()) and is_zero(r_f) and is_zero(r_h) and inv.holds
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


# ---------------------------------------------------------------------------------------------
# Section 3: identity (10), observability of the error pair
# ---------------------------------------------------------------------------------------------
def lyapunov_identity(system: SystemSource) -> Identity:
    """Identity (10): ½ d/dt ‖ε‖² = ε'Aε − ε'KCε = −α ε₁² along ε̇ = (A + uB − KC)ε, for every u.

    With K = K₀ + αK₁ = (α I + A')C' (:func:`observer_gain`; (α, 2, 0)' for the drone).  For a
    general output matrix the claim reads −α ‖Cε‖²; it holds iff the symmetric part of
    A + uB − KC is −α C'C for all u.  The steps record ε'uBε (zero because B is skew-symmetric)
    and the middle expression of (10).

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem
        The system (5).

    Returns
    -------
    Identity
        lhs ½ d/dt ‖ε‖², rhs −α ‖Cε‖², both exact polynomials in ε, α (and u).

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    es = exact_system(system)
    e = error_symbols(es.n)
    K = observer_gain(es)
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


def observability_identity(system: SystemSource,
                           u_values: Sequence[float] | None = None) -> Identity:
    """The pair (C, A − A' + uB − α e₁₁) is observable at u = ±u_max for every α > 0.

    M(u) = A + uB − KC with K = (αI + A')C' is the matrix of the error dynamics of (8); for the
    drone KC = A' + α e₁₁, so M(u) = A − A' + uB − α e₁₁ (recorded as a step).  Symbolic in α and
    u: the observability matrix O = [C; CM; …; CMⁿ⁻¹] has determinant (det(O'O) when C has several
    rows) an exact polynomial; sympy decides it is nonzero at u = ±u_max for α > 0, u_max > 0
    (for the drone det O = 4u), and that it vanishes at u = 0 (the observability singularity).

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem
        The system (5).
    u_values : sequence of float, optional
        Check these input values (converted to exact rationals) instead of the symbolic
        ±u_max; then ``holds`` means "nonzero at each of them" and the value at u = 0 is only
        recorded.

    Returns
    -------
    Identity
        lhs the factored determinant (a polynomial in α and u), residual its values at the
        checked inputs.

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    es = exact_system(system)
    n = es.n
    e11 = sp.zeros(n, n)
    e11[0, 0] = 1
    M = es.A + U * es.B - observer_gain(es) * es.C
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


def rotational_symmetry(model: SymbolicModel, position: tuple[int, int] = (0, 1),
                        heading: int = 2) -> Identity:
    """Rotated trajectories of (1) are trajectories with the same input and the same output.

    For a trajectory (x(t), y(t), θ(t)) of (1) with input u(t) and any θ₀, the rotated curve
    X = x cos θ₀ − y sin θ₀, Y = x sin θ₀ + y cos θ₀, Θ = θ + θ₀ satisfies (1) with the same u
    (residual d/dt(X, Y, Θ) − f(X, Y, Θ, u) simplifies to 0 after substituting (1)), and
    X² + Y² = x² + y².  The orbit of a point has tangent (−y, x, 1) ≠ 0 at θ₀ = 0: a continuum of
    indistinguishable points, so (1) is not locally weakly observable.

    Parameters
    ----------
    model : SymbolicModel
        A planar model ẋ = f₀(x) + u f₁(x), y = h(x) such as (1).
    position : tuple of two int, optional
        Indices of the planar position (x, y) among the states.
    heading : int, optional
        Index of the heading θ among the states.

    Returns
    -------
    Identity
        lhs d/dt of the rotated state, rhs the vector field at it; ``holds`` also requires the
        output to be invariant and the orbit tangent to be nonzero.

    Raises
    ------
    ValueError
        If ``position`` and ``heading`` are not three distinct state indices.
    """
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
    holds = is_zero(residual) and out_res == 0 and tangent_norm2.is_positive is True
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


def reflection_symmetry(reduced: SymbolicModel, reflected: int = 1) -> Identity:
    """The reflection ỹ → −ỹ makes (4) unobservable at u = 0.

    For a trajectory (x̃(t), ỹ(t)) of (4) with input u(t), the reflected curve (x̃, −ỹ) is a
    trajectory of (4) with input −u and the same output x̃² + ỹ².  At u ≡ 0 the input is the same,
    so the distinct initial states (x̃₀, ±ỹ₀), ỹ₀ ≠ 0, give the same output (x̃₀ + t)² + ỹ₀² for all
    t: not distinguishable.  With the same input u ≠ 0 the reflected curve is not a trajectory
    (residual (2uỹ, 2ux̃)), so the symmetry is an input-0 phenomenon.

    Parameters
    ----------
    reduced : SymbolicModel
        A model with constant drift f₀, such as the moving-frame model (4).
    reflected : int, optional
        Index of the state that the reflection negates (ỹ = state 1 for (4)).

    Returns
    -------
    Identity
        lhs d/dt of the reflected curve, rhs the vector field there with input −u.

    Raises
    ------
    ValueError
        If ``reflected`` is not a state index or the drift f₀ is not constant.
    """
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

    def _field_at(v: sp.Expr) -> sp.Matrix:
        return reduced.vector_field.subs(reduced.input_symbol, v).subs(
            dict(zip(reduced.states, refl, strict=True)), simultaneous=True)

    res_neg = sp.Matrix([sp.expand(e) for e in d_refl - _field_at(-uf)])
    res_same = sp.Matrix([sp.expand(e) for e in d_refl - _field_at(uf)])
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
        if any(e.free_symbols for e in drift):  # entries of a sympy Matrix
            raise ValueError("reflection_symmetry expects a constant drift f₀ (as in (4))")
        traj = [init[i] + drift[i] * T for i in range(len(init))]
        sol[sign] = sp.expand(reduced.output.subs(dict(zip(reduced.states, traj, strict=True)),
                                                  simultaneous=True))
    out_diff_u0 = sp.expand(sol[1] - sol[-1])
    holds = (is_zero(res_neg) and is_zero(res_same_at_0) and out_res == 0 and out_diff_u0 == 0
             and not is_zero(res_same))
    return Identity(
        name="reflection_u0",
        equation="Section 2.1",
        statement="(x̃, −ỹ) is a trajectory of (4) with input −u and the same output; at u = 0 "
                  "(x̃₀, ỹ₀) and (x̃₀, −ỹ₀) are indistinguishable.",
        lhs=sp.ImmutableMatrix(d_refl),
        rhs=sp.ImmutableMatrix(_field_at(-uf)),
        residual=sp.ImmutableMatrix(list(res_neg) + [out_res]),
        holds=bool(holds),
        steps=(("residual with the same input u", sp.ImmutableMatrix(res_same)),
               ("output at u = 0 from (x̃₀, ỹ₀)", sol[1]), ("output at u = 0 from (x̃₀, −ỹ₀)", sol[-1])),
    )


