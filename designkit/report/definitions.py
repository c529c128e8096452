"""The formulas the page states from the report's inputs, derived with sympy and printed as MathML.

These are the definitions each section stands on — models (1) and (4) as the problem holds them
(computed by :mod:`designkit.symbolic`), the embedding (5) with A, B, b, C, the observer (6) with
K = (αI + A′)C′ computed symbolically in α, the coupled loop (7), the error form (8), the law's
formula from its sympy view, and V from the Lyapunov section's data.  Nothing here is typed in
from the paper: each matrix is taken from the objects the pipeline built.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from designkit.expressions import ExpressionError, parse_expression
from designkit.report.mathml import dot, equation, math_block, matrix_equations, system_block, to_mathml
from designkit.systems import Problem

__all__ = ["Formula", "definitions", "z_target_note", "lyapunov_formula"]

Formula = tuple[str, str]  # (label, MathML block)


def _rational_matrix(a: np.ndarray) -> sp.Matrix:
    """A float matrix as sympy rationals where that is exact, floats otherwise."""
    def conv(v: float) -> sp.Expr:
        r = sp.nsimplify(v, rational=True)
        return r if float(r) == float(v) else sp.Float(v, 12)

    arr = np.atleast_2d(np.asarray(a, float))
    return sp.Matrix(arr.shape[0], arr.shape[1], [conv(v) for v in arr.ravel()])


def _model_block(model: Any, tag: str) -> str:
    lhs = [dot(s.name) for s in model.states]
    rhs = list(model.vector_field)
    return system_block(lhs, rhs, tag=tag)


def problem_formulas(problem: Problem) -> list[Formula]:
    """(1) and (4) with their outputs, (5) with A, B, b, C, the invariant manifold and the target.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    list of (str, str)
        (label, MathML block) pairs.
    """
    out: list[Formula] = []
    s = problem.system
    u = sp.Symbol("u")
    if problem.original is not None:
        out.append(("Original model (1) and its output", _model_block(problem.original, "(1)")
                    + equation(sp.Symbol("h"), problem.original.output)))
    if problem.reduced is not None:
        label = ("Moving-frame model (4), obtained from (1) by the rotation (3)"
                 if problem.original is not None else "Reduced model and the output that is embedded")
        out.append((label,
                    _model_block(problem.reduced, "(4)")
                    + equation(sp.Symbol("h"), problem.reduced.output)))
    if problem.coordinates is not None:
        zs = sp.Matrix(list(s.symbols))
        out.append(("Embedding coordinates z(x̃, ỹ)", equation(zs, sp.Matrix(problem.coordinates))))
    z, zdot = sp.MatrixSymbol("z", s.n, 1), dot("z")
    A, B = sp.MatrixSymbol("A", s.n, s.n), sp.MatrixSymbol("B", s.n, s.n)
    b = sp.MatrixSymbol("b", s.n, 1)
    C = sp.MatrixSymbol("C", s.p, s.n)
    rhs5 = (to_mathml(A * z) + "<mo>+</mo>" + to_mathml(u * B * z) + "<mo>+</mo>" + to_mathml(b))
    out.append(("State-affine system (5)",
                math_block(zdot, "<mo>=</mo>", rhs5, "<mo>,</mo><mspace width='1em'/>",
                           to_mathml(sp.Symbol("s")), "<mo>=</mo>", to_mathml(C * z),
                           "<mo>,</mo><mspace width='1em'/>",
                           to_mathml(u), "<mo>&#x2208;</mo>",
                           to_mathml(sp.Interval(_num(s.u_min), _num(s.u_max))),
                           '<mspace width="2em"/><mtext>(5)</mtext>')))
    out.append(("with", matrix_equations([("A", _rational_matrix(s.A)), ("B", _rational_matrix(s.B)),
                                          ("b", _rational_matrix(s.b.reshape(-1, 1))),
                                          ("C", _rational_matrix(s.C))])))
    if s.relations:
        out.append(("Invariant manifold 𝒵", math_block(*(
            to_mathml(sp.Eq(r, 0)) + ("<mo>,</mo>" if i < len(s.relations) - 1 else "")
            for i, r in enumerate(s.relations)))))
    zt = sp.Matrix([_num(v) for v in problem.z_target])
    out.append((f"Target (equilibrium of (5) at u* = {problem.u_target:g})",
                equation(sp.Symbol("z*"), zt)))
    return out


def _num(v: float) -> sp.Expr:
    r = sp.nsimplify(float(v), rational=True)
    return r if float(r) == float(v) else sp.Float(float(v), 12)


def observer_formulas(problem: Problem, alpha: float) -> list[Formula]:
    """(6), the gain K = (αI + A′)C′ symbolically in α and at the α used, (7) and (8).

    Parameters
    ----------
    problem : Problem
        The problem (A and C give the gain).
    alpha : float
        The report's α.

    Returns
    -------
    list of (str, str)
        (label, MathML block) pairs.
    """
    s = problem.system
    a = sp.Symbol("alpha", positive=True)
    At = _rational_matrix(s.A).T
    Cm = _rational_matrix(s.C)
    K = ((a * sp.eye(s.n) + At) * Cm.T).applyfunc(sp.expand)
    zh = sp.MatrixSymbol("zhat", s.n, 1)
    z = sp.MatrixSymbol("z", s.n, 1)
    A, B = sp.MatrixSymbol("A", s.n, s.n), sp.MatrixSymbol("B", s.n, s.n)
    b = sp.MatrixSymbol("b", s.n, 1)
    C = sp.MatrixSymbol("C", s.p, s.n)
    Km = sp.MatrixSymbol("K", s.n, s.p)
    u = sp.Symbol("u")
    zhdot = dot("zhat")
    plus, minus = "<mo>+</mo>", "<mo>&#x2212;</mo>"
    rhs6 = (to_mathml(A * zh) + plus + to_mathml(u * B * zh) + plus + to_mathml(b) + minus
            + to_mathml(Km) + "<mrow><mo>(</mo>" + to_mathml(C * zh) + minus + to_mathml(sp.Symbol("s"))
            + "<mo>)</mo></mrow>")
    out: list[Formula] = [
        ("Observer (6)", math_block(zhdot, "<mo>=</mo>", rhs6,
                                    '<mspace width="2em"/><mtext>(6)</mtext>')),
        ("Gain K = (αI + A′)C′, computed from A and C", equation(sp.Symbol("K"), K)),
        (f"at the α used (α = {alpha:g})", equation(sp.Symbol("K"), K.subs(a, _num(alpha)))),
    ]
    uzh = sp.Function("u")(sp.Symbol("zhat"))
    lhs7 = [zhdot, dot("z")]
    rhs7 = [to_mathml(A * zh) + plus + to_mathml(uzh) + to_mathml(B * zh) + plus + to_mathml(b) + minus
            + to_mathml(Km * C) + "<mrow><mo>(</mo>" + to_mathml(zh) + minus + to_mathml(z)
            + "<mo>)</mo></mrow>",
            to_mathml(A * z) + plus + to_mathml(uzh) + to_mathml(B * z) + plus + to_mathml(b)]
    out.append(("Coupled closed loop (7), z on 𝒵", system_block(lhs7, rhs7, tag="(7)")))
    eps = sp.MatrixSymbol("epsilon", s.n, 1)
    rhs8 = ("<mrow><mo>(</mo>" + to_mathml(A) + plus + to_mathml(uzh) + to_mathml(B) + minus
            + to_mathml(Km * C) + "<mo>)</mo></mrow>" + to_mathml(eps))
    out.append(("Error dynamics, ε = ẑ − z (first line of (8))",
                math_block(dot("eps"), "<mo>=</mo>", rhs8)))
    return out


def law_formulas(law: Any) -> list[Formula]:
    """The law's formula from its sympy view (the law used on the whole page).

    Parameters
    ----------
    law : FeedbackLaw
        The law.

    Returns
    -------
    list of (str, str)
        (label, MathML block) pairs; empty when the law has no sympy view.
    """
    xt, yt = sp.symbols("xt yt", real=True)
    try:
        expr = law.sympy(xt, yt)
    except Exception:  # a law without a usable sympy view
        expr = None
    if expr is None:
        return []
    return [(f"The feedback law: {law.name}" + (" (coefficients to 4 significant digits)"
                                                if _has_long_rationals(expr) else ""),
             equation(sp.Function("u")(xt, yt), _short(expr)))]


def _has_long_rationals(expr: sp.Expr) -> bool:
    return any(not r.is_Integer and (abs(r.p) > 10**4 or r.q > 10**4) for r in expr.atoms(sp.Rational))


def _short(expr: sp.Expr) -> sp.Expr:
    """Rationals with long numerators/denominators (fitted coefficients) as 4-digit floats."""
    if not _has_long_rationals(expr):
        return expr
    reps = {r: sp.Float(float(r), 4) for r in expr.atoms(sp.Rational)
            if not r.is_Integer and (abs(r.p) > 10**4 or r.q > 10**4)}
    return expr.xreplace(reps)


def lyapunov_formula(V: Any) -> list[Formula]:
    """V(x̃, ỹ) as MathML, from a sympy expression or its string (as the Lyapunov section stores it).

    Parameters
    ----------
    V : sympy.Expr, str or None
        V(x̃, ỹ) in the symbols ``xt``, ``yt``.

    Returns
    -------
    list of (str, str)
        One (label, MathML block) pair, or none when ``V`` is None or unparseable.
    """
    if V is None:
        return []
    xt, yt = sp.symbols("xt yt", real=True)
    try:  # a V string (e.g. from the report cache) is data: the whitelist parser, never sympify
        expr = V if isinstance(V, sp.Basic) else parse_expression(str(V), {"xt": xt, "yt": yt},
                                                                   where="Lyapunov function V")
    except ExpressionError:
        return []
    return [("Lyapunov function of (9)", equation(sp.Function("V")(xt, yt), _short(expr)))]


def z_target_note(problem: Problem) -> str:
    """For the drone: the paper's z* = (r², −r, 0) versus the equilibrium (r², 0, −r), checked here.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    str
        The note (empty for another problem than the drone).
    """
    if problem.name != "drone" or problem.system.n != 3:
        return ""
    r = problem.r
    paper = np.array([r * r, -r, 0.0])
    res_paper = problem.system.vector_field(paper, problem.u_target)
    res_used = problem.system.vector_field(problem.z_target, problem.u_target)
    return (
        "Note on the target. Section 2.2 of the paper writes z* = (r², −r, 0). That point is not an "
        f"equilibrium of (5) at u = u_max: A z + u_max B z + b = {_fmt_vec(res_paper)} there, whereas "
        f"at z* = ({_fmt(problem.z_target[0])}, {_fmt(problem.z_target[1])}, "
        f"{_fmt(problem.z_target[2])}) it is {_fmt_vec(res_used)}. The equilibrium of (4) at "
        "u = u_max is (x̃, ỹ) = (0, −r) (Section 2.1 and P* in Section 3), so in z = (x̃² + ỹ², x̃, ỹ) "
        "the target is z* = (r², 0, −r); designkit uses that point."
    )


def _fmt(v: float) -> str:
    return f"{float(v) + 0.0:g}"


def _fmt_vec(v: np.ndarray) -> str:
    return "(" + ", ".join(_fmt(x) for x in np.asarray(v).ravel()) + ")"


def designed_observer_formulas(problem: Problem, K: Any) -> list[Formula]:
    """(6) with the gain designed by LMI (a fixed K, no α) and the error dynamics.

    Parameters
    ----------
    problem : Problem
        The problem.
    K : (n, p) array_like
        The designed gain.

    Returns
    -------
    list of (str, str)
        (label, MathML block) pairs.
    """
    s = problem.system
    Kq = sp.Matrix(np.asarray(K, float).shape[0], s.p,
                   [sp.Float(float(v), 8) for v in np.asarray(K, float).ravel()])
    return [("The designed gain K (LMI: ‖ε‖_P non-increasing at both input bounds)",
             equation(sp.Symbol("K"), Kq))]


def definitions(problem: Problem, law: Any, alpha: float | None,
                K: Any = None) -> dict[str, list[Formula]]:
    """Formulas per section key, computed from the inputs.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw or None
        The law (None: no law formula).
    alpha : float or None
        The report's α (None for a designed observer).
    K : (n, p) array_like or None, optional
        The designed gain, for a problem whose observer is designed by LMI (then α is None).

    Returns
    -------
    dict
        Section key → list of (label, MathML block).
    """
    out = {"problem": problem_formulas(problem)}
    if K is not None:
        out["observer"] = designed_observer_formulas(problem, K)
    elif alpha is not None:
        out["observer"] = observer_formulas(problem, alpha)
    out["feedback"] = law_formulas(law) if law is not None else []
    return out
