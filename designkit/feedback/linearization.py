"""The linearization of the feedback system (9) at its target under a law: the closed-loop Jacobian.

For ż_F = A z_F + λ(z_F)(B z_F + b_u) + b with λ(z_F*) = u* the Jacobian at z_F* is

    J = A + u* B + (B z_F* + b_u) ∇λ(z_F*)',

computed exactly by sympy from the law's closed form (the coefficients are the exact binary values
of the floats, so the data are rational) and its eigenvalues decided exactly: for a 2 × 2 matrix
J is Hurwitz iff tr J < 0 and det J > 0 (Routh–Hurwitz), a statement about two rationals.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from designkit.feedback.law import FeedbackLaw
from designkit.feedback.subsystem import feedback_subsystem
from designkit.systems import Problem

__all__ = ["closed_loop_jacobian", "local_stability"]

_XT, _YT = sp.symbols("xt yt", real=True)


def _rat(M: np.ndarray) -> sp.Matrix:
    return sp.Matrix([[sp.Rational(float(v)) for v in row] for row in np.atleast_2d(M)])


def closed_loop_jacobian(problem: Problem, law: FeedbackLaw) -> dict[str, Any]:
    """The exact Jacobian J of (9) at z_F* under ``law`` (module docstring).

    Parameters
    ----------
    problem : Problem
        The problem; its feedback subsystem (9) must be planar and closed.
    law : FeedbackLaw
        The law; it needs a sympy view (closed form) differentiable at the target.

    Returns
    -------
    dict
        ``J`` (sympy Matrix, exact), ``grad`` (exact ∇λ(z_F*)), ``u_at_target`` (exact λ(z_F*)),
        ``exact`` (True).

    Raises
    ------
    ValueError
        If the law has no closed form, or its value or gradient at the target is not a finite
        number.
    """
    fs = feedback_subsystem(problem)
    expr = law.sympy(_XT, _YT)
    if expr is None:
        raise ValueError(f"law {law.name!r} has no closed form (sympy view): its Jacobian cannot be computed "
                         "exactly")
    zt = [sp.Rational(float(v)) for v in fs.target]
    at = {_XT: zt[0], _YT: zt[1]}
    u0 = sp.simplify(expr.subs(at))
    grad = [sp.simplify(sp.diff(expr, s).subs(at)) for s in (_XT, _YT)]
    if not (u0.is_number and u0.is_finite and all(g.is_number and g.is_finite for g in grad)):
        raise ValueError(f"law {law.name!r}: λ or ∇λ at the target is not a finite number ({u0}, {grad})")
    A, B = _rat(fs.A), _rat(fs.B)
    b_u = _rat(fs.b_u.reshape(2, 1))
    g = B * sp.Matrix(zt) + b_u
    J = A + u0 * B + g * sp.Matrix([grad])
    return {"J": J.applyfunc(sp.simplify), "grad": grad, "u_at_target": u0, "exact": True}


def local_stability(problem: Problem, law: FeedbackLaw) -> dict[str, Any]:
    """Local exponential stability of (9) at z_F* under ``law``, decided exactly from J.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law (with a sympy view).

    Returns
    -------
    dict
        JSON-ready: ``exponential`` (bool: J Hurwitz, by tr J < 0, det J > 0 in rationals),
        ``unstable`` (an eigenvalue with Re λ > 0: tr J > 0 or det J < 0), ``centre``,
        ``trace``, ``det`` (exact, as strings), ``J`` (floats), ``J_exact`` (strings),
        ``eigenvalues`` (numpy, for display), ``max_real_part``, ``u_at_target`` (exact),
        ``message``.
    """
    try:
        jac = closed_loop_jacobian(problem, law)
    except ValueError as exc:
        return {"exponential": False, "message": str(exc), "J": None}
    J = jac["J"]
    tr, det = sp.simplify(J.trace()), sp.simplify(J.det())
    hurwitz = bool(tr < 0 and det > 0)
    unstable = bool(tr > 0 or det < 0)  # an eigenvalue with Re λ > 0 (Routh–Hurwitz, exact)
    Jf = np.array(J.tolist(), dtype=float)
    eig = np.linalg.eigvals(Jf)
    centre = bool(tr == 0 and det > 0)
    if hurwitz:
        msg = (f"J is Hurwitz (exactly: tr J = {float(tr):.6g} < 0, det J = {float(det):.6g} > 0): local "
               f"exponential stability, decay rate {-float(np.max(eig.real)):.6g}")
    elif centre:
        msg = ("J has a pair of imaginary eigenvalues (tr J = 0, det J > 0): the linearization decides "
               "nothing (the centre case, as for the drone)")
    else:
        msg = (f"J is not Hurwitz (tr J = {float(tr):.6g}, det J = {float(det):.6g}): no local exponential "
               "stability")
    return {"exponential": hurwitz, "centre": centre, "unstable": unstable, "trace": str(tr), "det": str(det),
            "J": Jf.tolist(),
            "J_exact": [[str(v) for v in row] for row in J.tolist()],
            "eigenvalues": [[float(v.real), float(v.imag)] for v in eig],
            "max_real_part": float(np.max(eig.real)), "u_at_target": str(jac["u_at_target"]),
            "message": msg}
