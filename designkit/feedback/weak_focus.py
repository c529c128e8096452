"""The weak focus of a planar field with a centre linearization: the quartic Lyapunov function, exactly.

For a planar field δ̇ = f(δ) = Jδ + f₂(δ) + f₃(δ) + O(|δ|⁴) (fₖ homogeneous of degree k) whose
linear part J has eigenvalues ±iω (tr J = 0 < det J = ω²), the quadratic form

    V₂(δ) = δ'Pδ,   P = ±[[−J₂₁, J₁₁], [J₁₁, J₁₂]]   (the sign making P₁₁ > 0),

satisfies J'P + PJ = 0 (L_J V₂ = ∇V₂·Jδ = 0), P ≻ 0 (det P = det J > 0) and has rational
entries when J has; in the real coordinates y = T⁻¹δ with T⁻¹JT = ω[[0, −1], [1, 0]] and
T'PT = I it is |y|².  The Lie derivative L_J V = ∇V·Jδ maps homogeneous polynomials of degree
k to themselves; in y it is ω ∂/∂φ (polar angle), so it is invertible in odd degree (no odd
Fourier mode is constant) and, in degree 4, its kernel is spanned by V₂² and its range is the
complement of that resonant direction.  The homological equations

    order 3:  L_J V₃ = −∇V₂·f₂,
    order 4:  L_J V₄ = c₄ V₂² − (∇V₂·f₃ + ∇V₃·f₂)

therefore have a unique V₃ and a unique c₄ (V₄ is fixed up to adding a multiple of V₂²: we take
the one without a δ₁⁴ term), and V = V₂ + V₃ + V₄ has

    V̇ = ∇V·f = c₄ V₂² + O(|δ|⁵).

c₄ is, up to the positive factor 2, the first Lyapunov coefficient l₁ of Guckenheimer & Holmes
(ρ̇ = l₁ρ³ + … in the normal coordinates, so d(ρ²)/dt = 2 l₁ ρ⁴): c₄ < 0 is an asymptotically
stable weak focus, c₄ > 0 an unstable one (a small limit cycle around it when the far field
attracts), c₄ = 0 undecided at this order.

Everything here is exact sympy arithmetic over ℚ (or over a polynomial ring, e.g. in a law's
parameters θ, for :func:`weak_focus_c4`, which the bound-target training uses as a constraint).
"""

from __future__ import annotations

from typing import Any

import sympy as sp

__all__ = [
    "centre_quadratic_form",
    "homogeneous_part",
    "truncate",
    "lie_derivative",
    "solve_homological",
    "weak_focus_c4",
]


def homogeneous_part(expr: sp.Expr, symbols: tuple[sp.Symbol, sp.Symbol], k: int) -> sp.Expr:
    """The homogeneous part of degree ``k`` of the polynomial ``expr`` in ``symbols``.

    Parameters
    ----------
    expr : sympy.Expr
        A polynomial in ``symbols`` (coefficients may contain other symbols).
    symbols : (Symbol, Symbol)
        δ₁, δ₂.
    k : int
        The degree.

    Returns
    -------
    sympy.Expr
    """
    P = sp.Poly(sp.expand(expr), *symbols)
    d1, d2 = symbols
    return sp.Add(*[c * d1 ** m[0] * d2 ** m[1] for m, c in P.terms() if sum(m) == k])


def truncate(expr: sp.Expr, symbols: tuple[sp.Symbol, sp.Symbol], k: int) -> sp.Expr:
    """The terms of total degree ≤ ``k`` of the polynomial ``expr`` in ``symbols``.

    Parameters
    ----------
    expr : sympy.Expr
        A polynomial in ``symbols``.
    symbols : (Symbol, Symbol)
        δ₁, δ₂.
    k : int
        The largest degree kept.

    Returns
    -------
    sympy.Expr
    """
    P = sp.Poly(sp.expand(expr), *symbols)
    d1, d2 = symbols
    return sp.Add(*[c * d1 ** m[0] * d2 ** m[1] for m, c in P.terms() if sum(m) <= k])


def centre_quadratic_form(J: sp.Matrix) -> sp.Matrix:
    """P = ±[[−J₂₁, J₁₁], [J₁₁, J₁₂]] with J'P + PJ = 0 and P ≻ 0 (module docstring).

    Parameters
    ----------
    J : sympy.Matrix
        A 2 × 2 matrix with tr J = 0 < det J (exact).

    Returns
    -------
    sympy.Matrix
        P (det P = det J).

    Raises
    ------
    ValueError
        If J is not a centre (tr J ≠ 0 or det J ≤ 0).
    """
    J = sp.Matrix(J)
    if J.shape != (2, 2) or sp.simplify(J.trace()) != 0 or not sp.simplify(J.det()) > 0:
        raise ValueError(f"J must be a centre (tr J = 0 < det J); got {J.tolist()}")
    P = sp.Matrix([[-J[1, 0], J[0, 0]], [J[0, 0], J[0, 1]]])
    return P if P[0, 0] > 0 else -P


def lie_derivative(V: sp.Expr, field: Any, symbols: tuple[sp.Symbol, sp.Symbol]) -> sp.Expr:
    """∇V·field, expanded.

    Parameters
    ----------
    V : sympy.Expr
        The function.
    field : sequence of two sympy.Expr
        The vector field.
    symbols : (Symbol, Symbol)
        δ₁, δ₂.

    Returns
    -------
    sympy.Expr
    """
    return sp.expand(sp.diff(V, symbols[0]) * field[0] + sp.diff(V, symbols[1]) * field[1])


def _coeffs(expr: sp.Expr, symbols: tuple[sp.Symbol, sp.Symbol], k: int) -> list[sp.Expr]:
    """Coefficients of δ₁^(k−i) δ₂^i, i = 0…k, of a homogeneous polynomial of degree k."""
    P = sp.Poly(sp.expand(expr), *symbols)
    return [P.coeff_monomial(symbols[0] ** (k - i) * symbols[1] ** i) for i in range(k + 1)]


def _lie_matrix(J: sp.Matrix, symbols: tuple[sp.Symbol, sp.Symbol], k: int) -> sp.Matrix:
    """The matrix of V ↦ L_J V on homogeneous polynomials of degree k (monomial basis)."""
    d1, d2 = symbols
    lin = (J[0, 0] * d1 + J[0, 1] * d2, J[1, 0] * d1 + J[1, 1] * d2)
    cols = [_coeffs(lie_derivative(d1 ** (k - i) * d2**i, lin, symbols), symbols, k) for i in range(k + 1)]
    return sp.Matrix(cols).T


def solve_homological(J: sp.Matrix, f2: Any, f3: Any, symbols: tuple[sp.Symbol, sp.Symbol]) -> dict[str, Any]:
    """V₂, V₃, V₄ and c₄ of the weak focus δ̇ = Jδ + f₂ + f₃ + O(4) (module docstring), exactly.

    Parameters
    ----------
    J : sympy.Matrix
        The linear part, a centre (tr J = 0 < det J).
    f2, f3 : sequence of two sympy.Expr
        The homogeneous quadratic and cubic parts of the field (their coefficients may hold
        other symbols, e.g. a law's parameters).
    symbols : (Symbol, Symbol)
        δ₁, δ₂.

    Returns
    -------
    dict
        ``P`` (sympy Matrix), ``V2``, ``V3``, ``V4`` (sympy polynomials), ``c4``, ``R3`` =
        −∇V₂·f₂ and ``R4`` = ∇V₂·f₃ + ∇V₃·f₂ (the right-hand sides).

    Raises
    ------
    ValueError
        If J is not a centre.
    """
    d1, d2 = symbols
    P = centre_quadratic_form(J)
    V2 = sp.expand(P[0, 0] * d1**2 + 2 * P[0, 1] * d1 * d2 + P[1, 1] * d2**2)
    L3 = _lie_matrix(J, symbols, 3)
    rhs3 = sp.Matrix(_coeffs(-lie_derivative(V2, f2, symbols), symbols, 3))
    a3 = L3.LUsolve(rhs3)
    V3 = sp.expand(sum(a3[i] * d1 ** (3 - i) * d2**i for i in range(4)))
    R4 = sp.expand(lie_derivative(V2, f3, symbols) + lie_derivative(V3, f2, symbols))
    L4 = _lie_matrix(J, symbols, 4)
    w = sp.Matrix(_coeffs(V2**2, symbols, 4))
    # unknowns (b0…b4, c4): L4 b − c4 w = −R4, and b0 = 0 (the normalization: no δ₁⁴ term)
    M = sp.zeros(6, 6)
    M[:5, :5] = L4
    M[:5, 5] = -w
    M[5, 0] = 1
    rhs = sp.Matrix(list(_coeffs(-R4, symbols, 4)) + [0])
    sol = M.LUsolve(rhs)
    V4 = sp.expand(sum(sol[i] * d1 ** (4 - i) * d2**i for i in range(5)))
    return {
        "P": P,
        "V2": V2,
        "V3": V3,
        "V4": V4,
        "c4": sp.expand(sol[5]),
        "R3": -lie_derivative(V2, f2, symbols),
        "R4": R4,
    }


def weak_focus_c4(J: sp.Matrix, f2: Any, f3: Any, symbols: tuple[sp.Symbol, sp.Symbol]) -> sp.Expr:
    """c₄ alone (:func:`solve_homological`), e.g. as a polynomial in a law's parameters.

    Parameters
    ----------
    J : sympy.Matrix
        The linear part (a centre).
    f2, f3 : sequence of two sympy.Expr
        The quadratic and cubic parts of the field.
    symbols : (Symbol, Symbol)
        δ₁, δ₂.

    Returns
    -------
    sympy.Expr
        c₄ (V̇ = c₄ V₂² + O(|δ|⁵)).
    """
    return sp.expand(solve_homological(J, f2, f3, symbols)["c4"])
