"""State-affine embedding by closure of the observation space (the method of the paper's [25]).

For a single-input system ẋ = f₀(x) + u f₁(x) with output h(x), the observation space is the
span of h and of its iterated Lie derivatives along f₀ and f₁.  When that span, together with the
constants, is finite-dimensional with basis φ₁ = h, φ₂, …, φₙ, the coordinates z = φ(x) satisfy

    ż = A z + u (B z + b_u) + b,   s = C z,                                           (5)

with L_{f₀} φ = A φ + b and L_{f₁} φ = B φ + b_u (the constant part b_u of L_{f₁} φ is the
input vector; it is 0 for the paper's drone, and (0, 1) for the double integrator ẍ = u).
Given coordinates φ instead of searching for them, :func:`embed_coordinates` finds the matrices
they satisfy (or says which Lie derivative leaves their span).  Functions are compared in a
canonical form: polynomials in the states and in sin/cos of the states, reduced modulo
sin² + cos² − 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from designkit.expressions import as_expression, as_expressions
from designkit.systems import StateAffineSystem

__all__ = [
    "Embedding",
    "EmbeddingError",
    "embed",
    "embed_coordinates",
    "lie_derivative",
    "linear_equivalence",
    "canonical_zero",
]


class EmbeddingError(ValueError):
    """The observation space did not close within ``max_dim`` or is not of the handled class.

    Parameters
    ----------
    message : str
        What went wrong, for the user.
    span : sequence of sympy expressions, optional
        The functions φ₁, φ₂, … of the observation space reached so far (kept as ``span``).
    """

    def __init__(self, message: str, span: Sequence[sp.Expr] = ()) -> None:
        super().__init__(message)
        self.span = list(span)


@dataclass(frozen=True, eq=False)
class Embedding:
    """Result of :func:`embed`: the coordinates z(x) and the system (5) they satisfy.

    Parameters
    ----------
    coordinates : sympy Matrix
        z(x) = (φ₁(x), …, φₙ(x)).
    system : StateAffineSystem
        The embedded system (5); its ``relations`` vanish on the image z(ℝᵈ).
    relations : list of sympy expressions in ``system.symbols``
        Polynomial relations among the coordinates (the invariant manifold, e.g. z₁ − z₂² − z₃²).
    states : tuple of sympy symbols
        The original states x.
    A_exact, B_exact, b_exact, C_exact : sympy ImmutableMatrix, optional
        The matrices of (5) in exact (rational) arithmetic; ``system`` holds their float values.
    b_u_exact : sympy ImmutableMatrix, optional
        The input vector b_u of (5) in exact arithmetic, (n, 1); None means 0.
    drift, control_field : sympy ImmutableMatrix, optional
        The fields f₀, f₁ that were embedded.
    outputs : tuple of sympy expressions, optional
        The outputs h(x) (one per row of C).
    """

    coordinates: sp.Matrix
    system: StateAffineSystem
    relations: list[sp.Expr]
    states: tuple[sp.Symbol, ...]
    A_exact: sp.ImmutableMatrix | None = None
    B_exact: sp.ImmutableMatrix | None = None
    b_exact: sp.ImmutableMatrix | None = None
    C_exact: sp.ImmutableMatrix | None = None
    drift: sp.ImmutableMatrix | None = None
    control_field: sp.ImmutableMatrix | None = None
    outputs: tuple[sp.Expr, ...] = ()
    b_u_exact: sp.ImmutableMatrix | None = None

    @property
    def b_u(self) -> sp.ImmutableMatrix:
        """The exact input vector b_u of (5), (n, 1) (zeros when the embedding has none)."""
        if self.b_u_exact is not None:
            return self.b_u_exact
        return sp.ImmutableMatrix(sp.zeros(self.system.n, 1))

    def identity_residuals(self) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
        """Residuals of the embedding identity, canonically simplified (zero when it holds).

        The identity behind (5): ∂z/∂x (f₀ + u f₁) = A z + u (B z + b_u) + b and h(x) = C z(x).

        Returns
        -------
        r_f : sympy.ImmutableMatrix
            ∂z/∂x (f₀ + u f₁) − (A z + u (B z + b_u) + b), stacked as [r_f|_{u=0}; coefficient of u]
            (2n entries).
        r_h : sympy.ImmutableMatrix
            h(x) − C z(x) (p entries).

        Raises
        ------
        ValueError
            If the embedding does not carry its exact matrices and fields.
        """
        if self.A_exact is None or self.drift is None or self.control_field is None:
            raise ValueError("this Embedding does not carry its exact matrices and fields")
        z = sp.Matrix(self.coordinates)
        jac = z.jacobian(sp.Matrix(self.states))
        r0 = jac * sp.Matrix(self.drift) - (sp.Matrix(self.A_exact) * z + sp.Matrix(self.b_exact))
        r1 = jac * sp.Matrix(self.control_field) - (sp.Matrix(self.B_exact) * z + sp.Matrix(self.b_u))
        rh = sp.Matrix(list(self.outputs)) - sp.Matrix(self.C_exact) * z
        canon = _Canon(self.states)

        def _simp(m: sp.Matrix) -> sp.ImmutableMatrix:
            return sp.ImmutableMatrix([canonical_zero(e, canon) for e in m]).reshape(*m.shape)

        return _simp(sp.Matrix.vstack(r0, r1)), _simp(rh)

    def change_coordinates(self, T: sp.MatrixBase | Sequence[Sequence[Any]]) -> Embedding:
        """The same embedding in the coordinates z' = T z (T constant, invertible).

        A' = T A T⁻¹, B' = T B T⁻¹, b' = T b, b_u' = T b_u, C' = C T⁻¹, z'(x) = T z(x), and each relation
        g(z) becomes g(T⁻¹ z').  For example the embedding of (1) maps to the paper's ordering and
        signs of (5) with T = diag(1, 1, −1).

        Parameters
        ----------
        T : (n, n) sympy matrix or nested sequence
            The constant, invertible change of coordinates (entries converted to exact numbers).

        Returns
        -------
        Embedding
            The embedding in the coordinates z' = T z.

        Raises
        ------
        ValueError
            If T is not n × n or is singular, or the embedding has no exact matrices.
        """
        if self.A_exact is None:
            raise ValueError("this Embedding does not carry its exact matrices")
        Tm = sp.Matrix(T).applyfunc(sp.nsimplify)
        n = self.system.n
        if Tm.shape != (n, n):
            raise ValueError(f"T must be {n} × {n}; got shape {Tm.shape}")
        if Tm.det() == 0:
            raise ValueError("T must be invertible")
        Ti = Tm.inv()
        A = Tm * self.A_exact * Ti
        B = Tm * self.B_exact * Ti
        bvec = Tm * self.b_exact
        buvec = Tm * sp.Matrix(self.b_u)
        C = self.C_exact * Ti
        zs = self.system.symbols
        back = dict(zip(zs, list(Ti * sp.Matrix(zs)), strict=True))
        rels = [sp.expand(r.xreplace(back)) if isinstance(r, sp.Basic) else
                sp.expand(as_expression(r, zs, where="relation").xreplace(back)) for r in self.relations]
        system = StateAffineSystem(
            A=np.array(A.tolist(), dtype=float), B=np.array(B.tolist(), dtype=float),
            b=np.array(bvec.tolist(), dtype=float).reshape(-1), C=np.array(C.tolist(), dtype=float),
            u_min=self.system.u_min, u_max=self.system.u_max, relations=tuple(rels), symbols=zs,
            name=self.system.name, b_u=np.array(buvec.tolist(), dtype=float).reshape(-1),
        )
        return Embedding(
            coordinates=sp.ImmutableMatrix((Tm * sp.Matrix(self.coordinates)).applyfunc(sp.expand)),
            system=system, relations=rels, states=self.states, A_exact=sp.ImmutableMatrix(A),
            B_exact=sp.ImmutableMatrix(B), b_exact=sp.ImmutableMatrix(bvec), C_exact=sp.ImmutableMatrix(C),
            drift=self.drift, control_field=self.control_field, outputs=self.outputs,
            b_u_exact=sp.ImmutableMatrix(buvec),
        )


def lie_derivative(phi: sp.Expr, field: sp.Matrix, states: Sequence[sp.Symbol]) -> sp.Expr:
    """The Lie derivative L_f φ = ∇φ · f = Σᵢ ∂φ/∂xᵢ fᵢ.

    Parameters
    ----------
    phi : sympy expression
        The function φ(x).
    field : sympy.Matrix
        The vector field f(x), a column of the length of ``states``.
    states : sequence of sympy.Symbol
        The states x.

    Returns
    -------
    sympy expression
        L_f φ, expanded.
    """
    return sp.expand(sum(sp.diff(phi, s) * field[i] for i, s in enumerate(states)))


class _Canon:
    """Canonical polynomial form: states and sin/cos of states as generators, sin² → 1 − cos²."""

    def __init__(self, states: Sequence[sp.Symbol]) -> None:
        self.states = tuple(states)
        self.sin = {s: sp.Dummy(f"S_{s}") for s in self.states}
        self.cos = {s: sp.Dummy(f"C_{s}") for s in self.states}
        self.gens = (
            self.states
            + tuple(self.sin[s] for s in self.states)
            + tuple(self.cos[s] for s in self.states)
        )
        self.ideal = [self.sin[s] ** 2 + self.cos[s] ** 2 - 1 for s in self.states]
        self.back = {self.sin[s]: sp.sin(s) for s in self.states}
        self.back.update({self.cos[s]: sp.cos(s) for s in self.states})

    def poly(self, expr: sp.Expr) -> sp.Poly:
        """``expr`` as a polynomial in the generators, reduced modulo sin² + cos² − 1."""
        e = sp.expand(sp.expand_trig(expr if isinstance(expr, sp.Basic) else
                                     as_expression(expr, self.states, where="expression")))
        rep = {}
        for s in self.states:
            rep[sp.sin(s)] = self.sin[s]
            rep[sp.cos(s)] = self.cos[s]
        e = sp.expand(e.xreplace(rep))
        try:
            p = sp.Poly(e, *self.gens, domain="EX" if _has_float(e) else None)
        except sp.PolynomialError as exc:
            raise EmbeddingError(
                f"{expr} is not a polynomial in the states and sin/cos of the states; "
                "embed handles polynomial and trigonometric vector fields and outputs"
            ) from exc
        _, rem = sp.reduced(p.as_expr(), self.ideal, *self.gens, order="lex")
        return sp.Poly(rem, *self.gens)

    def to_expr(self, p: sp.Poly) -> sp.Expr:
        """The polynomial p back as an expression in the states and sin/cos of the states."""
        return sp.expand(p.as_expr().xreplace(self.back))


def canonical_zero(expr: sp.Expr, canon: _Canon | Sequence[sp.Symbol]) -> sp.Expr:
    """Canonical form of ``expr`` (polynomial in states and sin/cos, modulo sin² + cos² − 1).

    Parameters
    ----------
    expr : sympy expression
        A polynomial in the states and in sin/cos of the states.
    canon : sequence of sympy.Symbol
        The states (or an internal canonical-form object built from them).

    Returns
    -------
    sympy expression
        The canonical form: 0 exactly when ``expr`` vanishes identically.

    Raises
    ------
    EmbeddingError
        If ``expr`` is not polynomial in the states and sin/cos of the states.
    """
    c = canon if isinstance(canon, _Canon) else _Canon(canon)
    return c.to_expr(c.poly(expr))


def _has_float(e: sp.Expr) -> bool:
    return any(isinstance(a, sp.Float) for a in e.atoms(sp.Number))


def _coeff_vector(p: sp.Poly, monomials: list[tuple[int, ...]]) -> sp.Matrix:
    d = dict(p.terms())
    return sp.Matrix([d.get(m, 0) for m in monomials])


def _solve_in_span(
    target: sp.Poly, basis: list[sp.Poly], canon: _Canon
) -> tuple[list[sp.Expr], sp.Expr] | None:
    """Write target = Σ a_j basis_j + c exactly (rational arithmetic), or return None."""
    zero = (0,) * len(canon.gens)
    monos = sorted({m for q in basis + [target] for m, _ in q.terms()} | {zero})
    cols = [_coeff_vector(q, monos) for q in basis]
    const = sp.Matrix([1 if m == zero else 0 for m in monos])
    M = sp.Matrix.hstack(*cols, const) if cols else const
    t = _coeff_vector(target, monos)
    try:
        sol, params = M.gauss_jordan_solve(t)
    except ValueError:
        return None
    if params.shape[0]:
        sol = sol.subs({p_: 0 for p_ in params})
    return [sp.nsimplify(v) for v in sol[:-1]], sp.nsimplify(sol[-1])


def _validated(
    drift: sp.Matrix | Sequence[sp.Expr],
    control_field: sp.Matrix | Sequence[sp.Expr],
    output: sp.Expr | Sequence[sp.Expr],
    states: Sequence[sp.Symbol],
) -> tuple[tuple[sp.Symbol, ...], sp.Matrix, sp.Matrix, list[sp.Expr]]:
    """The states, f₀, f₁ and outputs checked (shapes, symbols) and converted to sympy."""
    states = tuple(states)
    if not states or not all(isinstance(s, sp.Symbol) for s in states):
        raise ValueError(f"states must be a non-empty sequence of sympy Symbols; got {states!r}")
    if len(set(states)) != len(states):
        raise ValueError(f"states must be distinct; got {states!r}")
    # entries are converted before sp.Matrix sees them (it would sympify a string, i.e. eval it)
    f0 = sp.Matrix(as_expressions(drift, states, where="drift"))
    f1 = sp.Matrix(as_expressions(control_field, states, where="control_field"))
    if f0.shape != (len(states), 1) or f1.shape != (len(states), 1):
        raise ValueError(
            f"drift and control_field must be column vectors of length {len(states)}; "
            f"got {f0.shape} and {f1.shape}"
        )
    outputs = list(output) if isinstance(output, (list, tuple, sp.MatrixBase)) else [output]
    if not outputs:
        raise ValueError("output must contain at least one function h(x)")
    outputs = as_expressions(list(outputs), states, where="output")
    for nm, exprs in (("drift", list(f0)), ("control_field", list(f1)), ("output", outputs)):
        extra = set().union(*(e.free_symbols for e in exprs)) - set(states)
        if extra:
            raise ValueError(
                f"{nm} uses symbols {sorted(map(str, extra))} that are not states; substitute "
                "numeric values for parameters before embedding"
            )
    return states, f0, f1, outputs


def _assemble(
    basis: list[sp.Poly],
    lie0: dict[int, sp.Poly],
    lie1: dict[int, sp.Poly],
    outputs: list[sp.Expr],
    coords: sp.Matrix,
    states: tuple[sp.Symbol, ...],
    f0: sp.Matrix,
    f1: sp.Matrix,
    canon: _Canon,
    u_min: float,
    u_max: float,
    relations: bool,
    name: str,
) -> Embedding:
    """A, B, b, b_u, C from L_{f₀} φ = A φ + b, L_{f₁} φ = B φ + b_u, h = C φ; the Embedding."""
    n = len(basis)
    A = sp.zeros(n, n)
    B = sp.zeros(n, n)
    bvec = sp.zeros(n, 1)
    buvec = sp.zeros(n, 1)
    for i in range(n):
        for store, field_name in ((lie0, "f0 (the drift)"), (lie1, "f1 (the control field)")):
            if _solve_in_span(store[i], basis, canon) is None:
                raise EmbeddingError(
                    f"the Lie derivative along {field_name} of coordinate {i + 1}, "
                    f"{canon.to_expr(store[i])}, is not an affine function of the coordinates "
                    f"{[str(c) for c in coords]}: add it as a coordinate",
                    span=list(coords),
                )
        a, c0 = _solve_in_span(lie0[i], basis, canon)  # type: ignore[misc]
        bb, c1 = _solve_in_span(lie1[i], basis, canon)  # type: ignore[misc]
        A[i, :] = sp.Matrix([a])
        B[i, :] = sp.Matrix([bb])
        bvec[i] = c0
        buvec[i] = c1
    C_rows: list[list[sp.Expr]] = []
    for h in outputs:
        sol = _solve_in_span(canon.poly(h), basis, canon)
        if sol is None or sol[1] != 0:
            raise EmbeddingError(f"output {h} is not a linear function of the coordinates")
        C_rows.append(sol[0])
    C = sp.Matrix(C_rows)

    zsyms = tuple(sp.symbols(f"z1:{n + 1}", real=True))
    rels = _relations(coords, states, zsyms, canon) if relations else []
    system = StateAffineSystem(
        A=np.array(A.tolist(), dtype=float),
        B=np.array(B.tolist(), dtype=float),
        b=np.array(bvec.tolist(), dtype=float).reshape(-1),
        C=np.array(C.tolist(), dtype=float),
        u_min=u_min,
        u_max=u_max,
        relations=tuple(rels),
        symbols=zsyms,
        name=name,
        b_u=np.array(buvec.tolist(), dtype=float).reshape(-1),
    )
    return Embedding(
        coordinates=sp.ImmutableMatrix(coords),
        system=system,
        relations=rels,
        states=states,
        A_exact=sp.ImmutableMatrix(A),
        B_exact=sp.ImmutableMatrix(B),
        b_exact=sp.ImmutableMatrix(bvec),
        C_exact=sp.ImmutableMatrix(C),
        drift=sp.ImmutableMatrix(f0),
        control_field=sp.ImmutableMatrix(f1),
        outputs=tuple(outputs),
        b_u_exact=sp.ImmutableMatrix(buvec),
    )


def embed(
    drift: sp.Matrix | Sequence[sp.Expr],
    control_field: sp.Matrix | Sequence[sp.Expr],
    output: sp.Expr | Sequence[sp.Expr],
    states: Sequence[sp.Symbol],
    max_dim: int = 12,
    u_min: float = -1.0,
    u_max: float = 1.0,
    relations: bool = True,
    name: str = "state-affine embedding",
) -> Embedding:
    """Find a finite-dimensional state-affine embedding (5) of ẋ = f₀(x) + u f₁(x), y = h(x).

    Closes span{1, h, L_{f₀}h, L_{f₁}h, L_{f₀}L_{f₀}h, …} breadth-first (f₀ before f₁), so the
    coordinates come in the paper's order: for (4) with h = x̃² + ỹ² this returns
    z = (x̃² + ỹ², x̃, ỹ) and exactly the A, B, b, C of (5).  Each new coordinate is the
    component of a Lie derivative outside the current span, normalized to a monic polynomial
    without constant term.  A constant part of L_{f₁} φ is the input vector b_u of
    ż = A z + u (B z + b_u) + b (for the double integrator ẍ = u, y = x: z = (x, ẋ), b_u = (0, 1)).

    Parameters
    ----------
    drift, control_field : sympy.Matrix or sequence of sympy expressions
        The column vectors f₀(x), f₁(x).
    output : sympy expression or sequence of sympy expressions
        h(x), or a list of outputs (the rows of C).
    states : sequence of sympy.Symbol
        The state symbols x.
    max_dim : int, optional
        Bound on n; exceeded → :class:`EmbeddingError` showing the span reached.
    u_min, u_max : float, optional
        Input bounds of the returned system.
    relations : bool, optional
        Compute the polynomial relations among the coordinates (Gröbner elimination).
    name : str, optional
        Name of the returned :class:`~designkit.systems.StateAffineSystem`.

    Returns
    -------
    Embedding
        The coordinates z(x), the system (5) with its relations and the exact matrices.

    Raises
    ------
    ValueError
        If the states, fields or outputs are malformed or use symbols that are not states.
    EmbeddingError
        If the observation space does not close within ``max_dim`` or an output has a constant
        term.
    """
    states, f0, f1, outputs = _validated(drift, control_field, output, states)
    if isinstance(max_dim, bool) or int(max_dim) != max_dim or int(max_dim) < 1:
        raise ValueError(f"max_dim must be a positive integer; got {max_dim!r}")
    canon = _Canon(states)

    basis: list[sp.Poly] = []
    queue: list[sp.Poly] = []
    zero = (0,) * len(canon.gens)

    def _add(p: sp.Poly, monic: bool) -> None:
        if monic:
            p = p - sp.Poly(p.coeff_monomial(zero), *canon.gens)
            p = p.monic()
        basis.append(p)
        queue.append(p)
        if len(basis) > max_dim:
            raise EmbeddingError(
                f"the observation space did not close within max_dim={max_dim}; span reached: "
                + ", ".join(str(canon.to_expr(q)) for q in basis),
                span=[canon.to_expr(q) for q in basis],
            )

    for h in outputs:
        ph = canon.poly(h)
        sol = _solve_in_span(ph, basis, canon)
        if sol is None or sol[1] != 0:
            if ph.coeff_monomial(zero) != 0:
                raise EmbeddingError(f"output {h} has a constant term; subtract it first")
            _add(ph, monic=False)

    if not basis:
        raise EmbeddingError(f"the output {outputs} is identically zero: there is nothing to embed")

    lie0: dict[int, sp.Poly] = {}
    lie1: dict[int, sp.Poly] = {}
    done = 0
    while done < len(basis):
        phi = canon.to_expr(basis[done])
        for store, field in ((lie0, f0), (lie1, f1)):
            d = canon.poly(lie_derivative(phi, field, states))
            store[done] = d
            if _solve_in_span(d, basis, canon) is None:
                _add(d, monic=True)
        done += 1

    coords = sp.Matrix([canon.to_expr(q) for q in basis])
    return _assemble(basis, lie0, lie1, outputs, coords, states, f0, f1, canon, u_min, u_max,
                     relations, name)


def embed_coordinates(
    drift: sp.Matrix | Sequence[sp.Expr],
    control_field: sp.Matrix | Sequence[sp.Expr],
    output: sp.Expr | Sequence[sp.Expr],
    states: Sequence[sp.Symbol],
    coordinates: sp.MatrixBase | Sequence[sp.Expr],
    u_min: float = -1.0,
    u_max: float = 1.0,
    relations: bool = True,
    name: str = "state-affine embedding",
) -> Embedding:
    """The system (5) that given coordinates z = φ(x) satisfy, derived exactly.

    Solves L_{f₀} φᵢ = Σⱼ A_ij φⱼ + bᵢ, L_{f₁} φᵢ = Σⱼ B_ij φⱼ + b_u,i and h_k = Σⱼ C_kj φⱼ in
    rational arithmetic (the same canonical forms as :func:`embed`), so that
    ∂z/∂x (f₀ + u f₁) = A z + u (B z + b_u) + b and h = C z hold identically.  For Brivadis's
    oscillator ẋ = J x + (0, 1) u, y = |x|²/2 with z = (x₁, x₂, y) this gives A = J ⊕ 0,
    B = 0 ⊕ (0 1 0), b_u = (0, 1, 0).

    Parameters
    ----------
    drift, control_field : sympy.Matrix or sequence of sympy expressions
        The column vectors f₀(x), f₁(x).
    output : sympy expression or sequence of sympy expressions
        h(x), or a list of outputs (the rows of C).
    states : sequence of sympy.Symbol
        The state symbols x.
    coordinates : sympy matrix or sequence of sympy expressions
        The coordinates φ₁(x), …, φₙ(x); with 1 they must be linearly independent.
    u_min, u_max : float, optional
        Input bounds of the returned system.
    relations : bool, optional
        Compute the polynomial relations among the coordinates (Gröbner elimination).
    name : str, optional
        Name of the returned :class:`~designkit.systems.StateAffineSystem`.

    Returns
    -------
    Embedding
        The given coordinates, the system (5) they satisfy and its exact matrices.

    Raises
    ------
    ValueError
        If the states, fields, outputs or coordinates are malformed.
    EmbeddingError
        If the coordinates (with the constant 1) are linearly dependent, if a Lie derivative of
        a coordinate is not affine in the coordinates (the message names it: add it), or an
        output is not a linear function of them.
    """
    states, f0, f1, outputs = _validated(drift, control_field, output, states)
    # converted before sp.Matrix sees them (it would sympify a string, i.e. eval it)
    coords = sp.Matrix(as_expressions(list(coordinates), states, where="coordinates"))
    if coords.shape[0] == 0:
        raise ValueError("coordinates must contain at least one function φ(x)")
    extra = set().union(*(c.free_symbols for c in coords)) - set(states)
    if extra:
        raise ValueError(f"coordinates use symbols {sorted(map(str, extra))} that are not states")
    canon = _Canon(states)
    basis = [canon.poly(c) for c in coords]
    for i, q in enumerate(basis):
        if _solve_in_span(q, basis[:i], canon) is not None:
            raise EmbeddingError(
                f"coordinate {i + 1}, {coords[i]}, is an affine function of the ones before it: "
                "the coordinates must be linearly independent (modulo constants)",
                span=list(coords),
            )
    lie0 = {i: canon.poly(lie_derivative(c, f0, states)) for i, c in enumerate(coords)}
    lie1 = {i: canon.poly(lie_derivative(c, f1, states)) for i, c in enumerate(coords)}
    return _assemble(basis, lie0, lie1, outputs, coords, states, f0, f1, canon, u_min, u_max,
                     relations, name)


def linear_equivalence(
    first: Embedding, second: Embedding, substitution: dict[sp.Symbol, sp.Expr] | None = None
) -> sp.ImmutableMatrix | None:
    """The constant invertible T with z⁽²⁾ = T z⁽¹⁾, or None when there is none.

    ``substitution`` expresses the states of ``first`` in the states of ``second`` (for the
    drone, the rotation (3): x̃ = x cos θ + y sin θ, ỹ = −x sin θ + y cos θ), so that both
    coordinate maps are functions of the same variables.  When T exists the two embeddings (5)
    are equivalent: A⁽²⁾ = T A⁽¹⁾ T⁻¹, B⁽²⁾ = T B⁽¹⁾ T⁻¹, b⁽²⁾ = T b⁽¹⁾, C⁽²⁾ = C⁽¹⁾ T⁻¹
    (checked by the caller; see ``designkit.symbolic.identities.embedding_equivalence``).

    Parameters
    ----------
    first : Embedding
        The embedding with coordinates z⁽¹⁾.
    second : Embedding
        The embedding with coordinates z⁽²⁾.
    substitution : dict of sympy.Symbol to sympy expression, optional
        The states of ``first`` in terms of the states of ``second``.

    Returns
    -------
    sympy.ImmutableMatrix or None
        T, or None when the dimensions differ, z⁽²⁾ is not a constant linear function of z⁽¹⁾,
        or T is singular.
    """
    sub = substitution or {}
    z1 = [e.subs(sub, simultaneous=True) for e in first.coordinates]  # sympy objects (Embedding)
    z2 = list(second.coordinates)
    if len(z1) != len(z2):
        return None
    canon = _Canon(second.states)
    basis = [canon.poly(e) for e in z1]
    rows = []
    for target in z2:
        sol = _solve_in_span(canon.poly(target), basis, canon)
        if sol is None or sol[1] != 0:
            return None
        rows.append(sol[0])
    T = sp.Matrix(rows)
    if T.det() == 0:
        return None
    return sp.ImmutableMatrix(T)


def _relations(
    coords: sp.Matrix, states: tuple[sp.Symbol, ...], zsyms: tuple[sp.Symbol, ...], canon: _Canon
) -> list[sp.Expr]:
    """Polynomial relations among z = φ(x): eliminate x (and sin, cos) from ⟨z − φ(x)⟩."""
    used = set().union(*(canon.poly(c).as_expr().free_symbols for c in coords))
    gens_x = [g for g in canon.gens if g in used]
    ideal = [z - canon.poly(c).as_expr() for z, c in zip(zsyms, coords, strict=True)]
    ideal += [q for q in canon.ideal if q.free_symbols & used]
    if not gens_x:
        return []
    G = sp.groebner(ideal, *gens_x, *zsyms, order="lex")
    out = []
    for g in G.exprs:
        if not (g.free_symbols & set(gens_x)):
            out.append(sp.expand(g))
    return out
