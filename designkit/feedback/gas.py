"""The structural GAS certificate shared by the paper's law, the smooth-step family and the
synthesized structured family.

With x̄ = x̃ − x̃*, ȳ = ỹ − ỹ* and V = x̄² + ȳ², along (9)

    V̇ = κ x̄ (u_max − u),   κ = 2r > 0 for the drone  (V̇ = 2x̄(1 − r u)).

If u = u_max on {x̄ ≥ 0} and u < u_max on {x̄ < 0}, then V̇ ≤ 0 with V̇ = 0 exactly on {x̄ ≥ 0};
V is proper, so every solution is bounded and, by LaSalle's invariance principle, tends to the
largest invariant set in {x̄ ≥ 0}.  There u = u_max and the flow is w' = M w (w = z_F − z_F*,
M = A + u_max B), with M skew-symmetric and invertible (the rotation about (0, −r) with
eigenvalues ±i u_max): x̄(t) = e₁' e^{Mt} w₀ is a zero-mean almost-periodic function, so it stays
≥ 0 only if it vanishes identically, and then w₀ = 0 because (e₁', M) is observable.  Hence the
invariant set is the target alone and the target is globally asymptotically stable.

:func:`half_plane_gas_certificate` checks every input of that argument exactly (sympy, rational
arithmetic) for a given problem and law and returns the evidence as a JSON-ready dict.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from designkit.feedback.law import FeedbackLaw
from designkit.feedback.structured import structured_parts
from designkit.feedback.subsystem import feedback_subsystem
from designkit.systems import Problem

__all__ = ["half_plane_gas_certificate", "lyapunov_identity", "rotation_invariant_set_check",
           "left_half_plane_witness"]

XT, YT, U = sp.symbols("xt yt u", real=True)
P_POS = sp.Symbol("p", positive=True)  # p = −x̄ > 0 on the open left half-plane
YB = sp.Symbol("ybar", real=True)


def lyapunov_identity(problem: Problem) -> dict[str, Any]:
    """V̇ for V = x̄² + ȳ² along (9) with a free input u, and the check V̇ ≡ κ x̄ (u_max − u).

    Returns {"ok", "Vdot", "kappa", "detail"}; exact rational arithmetic.

    Parameters
    ----------
    problem : Problem
        The problem; :func:`~designkit.feedback.subsystem.feedback_subsystem` reads its system (9).

    Returns
    -------
    dict
        ``ok``, ``Vdot``, ``kappa``, ``detail``.
    """
    fs = feedback_subsystem(problem)
    t1, t2 = (sp.nsimplify(v) for v in fs.target)
    um = sp.nsimplify(fs.u_max)
    f = fs.sympy_field(XT, YT, U)
    xb, yb = XT - t1, YT - t2
    vdot = sp.expand(2 * xb * f[0] + 2 * yb * f[1])
    p1 = sp.expand(sp.diff(vdot, U))
    kappa = sp.cancel(-p1 / xb)
    ok = bool(kappa.is_number and kappa > 0)
    residual = sp.expand(vdot - kappa * xb * (um - U)) if ok else None
    ok = ok and residual == 0
    return {
        "ok": ok,
        "Vdot": str(sp.factor(vdot)),
        "kappa": str(kappa),
        "detail": (f"V̇ = {sp.factor(vdot)} ≡ {kappa}·x̄·(u_max − u) exactly" if ok else
                   f"V̇ = {sp.factor(vdot)} is not of the form κ x̄ (u_max − u) with constant κ > 0"),
    }


def rotation_invariant_set_check(problem: Problem) -> dict[str, Any]:
    """The LaSalle step: on {x̄ ≥ 0} the flow w' = M w, M = A + u_max B, leaves unless w = 0.

    Checks exactly: z_F* is an equilibrium at u_max (M z* + b = 0), M + M' = 0 (V conserved),
    det M ≠ 0 (no zero eigenvalue, so x̄(t) has zero mean), rank [e₁'; e₁' M] = 2 (observable).

    Parameters
    ----------
    problem : Problem
        The problem; :func:`~designkit.feedback.subsystem.feedback_subsystem` reads its system (9).

    Returns
    -------
    dict
        ``ok`` and ``detail`` (the exact results of the four checks).
    """
    fs = feedback_subsystem(problem)
    A = sp.Matrix(fs.A.tolist()).applyfunc(sp.nsimplify)
    B = sp.Matrix(fs.B.tolist()).applyfunc(sp.nsimplify)
    b = sp.Matrix(fs.b.tolist()).applyfunc(sp.nsimplify)
    bu = sp.Matrix(fs.b_u.tolist()).applyfunc(sp.nsimplify)
    zs = sp.Matrix([sp.nsimplify(v) for v in fs.target])
    um = sp.nsimplify(fs.u_max)
    M = A + um * B
    eq = (M * zs + um * bu + b).applyfunc(sp.simplify)
    skew = (M + M.T).applyfunc(sp.simplify)
    det = sp.simplify(M.det())
    e1 = sp.Matrix([[1, 0]])
    obs = sp.Matrix.vstack(e1, e1 * M).rank()
    eig = [str(e) for e in M.eigenvals()]
    checks = {
        "target_is_equilibrium_at_u_max": eq == sp.zeros(2, 1),
        "M_skew_symmetric": skew == sp.zeros(2, 2),
        "M_invertible": det != 0,
        "e1_M_observable": obs == 2,
    }
    ok = all(checks.values())
    return {
        "ok": ok,
        "M": str(M.tolist()),
        "eigenvalues": eig,
        "checks": checks,
        "detail": (f"on {{x̄ ≥ 0}} the flow is w' = M w, M = {M.tolist()}, eigenvalues {eig}: "
                   "x̄(t) = e₁'e^{Mt}w₀ has zero mean, so x̄ ≥ 0 for all t forces x̄ ≡ 0 and then "
                   "w₀ = 0 by observability of (e₁', M)" if ok else f"failed: {checks}"),
    }


def left_half_plane_witness(law: FeedbackLaw) -> tuple[sp.Expr, sp.Expr] | None:
    """(u_max − u on the branch x̄ < 0 written in x̄ = −p, p > 0; a factored positive form of it).

    The second expression is the family's structural form whose positivity sympy decides from
    the assumptions p > 0, ȳ real; the first is the law's own sympy branch.  For a family
    without a known form the second is the factored branch itself.  None if the sympy view is
    not a two-branch Piecewise (u_max on {x̄ ≥ 0}, one formula elsewhere).

    Parameters
    ----------
    law : FeedbackLaw
        The law (its sympy view is read).

    Returns
    -------
    (sympy.Expr, sympy.Expr) or None
    """
    piece = _left_branch(law)
    if piece is None:
        return None
    r = sp.Rational(law.r)
    tx, ty = (sp.Rational(v) for v in law.target)
    subs = {XT: tx - P_POS, YT: YB + ty}
    own = sp.Rational(law.u_max) - piece.subs(subs)
    prm = law.params
    U = sp.Rational(law.u_max)
    if law.kind == "smooth_step":
        t = P_POS / (sp.nsimplify(prm["w"]) * r)
        k = int(prm["k"])
        return own, 2 * U * t**k / (1 + t**k)
    if law.kind == "structured":
        c = {k: sp.Rational(v) for k, v in structured_parts(law.u_max, prm["theta"]).items()}
        m = P_POS / c["r"]
        Y = YB / c["r"]
        N = c["eA0"] + (c["a1"] + c["a2"] * Y + c["a3"] * m) ** 2
        D = (c["eB0"] + c["eB1"] * (m**2 + Y**2)
             + m**3 * (c["eB2"] + (c["b3"] + c["b4"] * Y + c["b5"] * m) ** 2))
        q = m**3 * N
        return own, 2 * U * q / (D + q)
    # any other family: ask sympy to decide the sign of the law's own branch (may be undecided)
    return own, sp.factor(sp.cancel(own)) if own.is_rational_function() else own


def _left_branch(law: FeedbackLaw) -> sp.Expr | None:
    expr = law.sympy(XT, YT)
    if not isinstance(expr, sp.Piecewise) or len(expr.args) != 2:
        return None
    (v0, c0), (v1, c1) = expr.args
    if c1 != sp.true:
        return None
    return v1


def _right_branch_ok(law: FeedbackLaw) -> tuple[bool, str]:
    expr = law.sympy(XT, YT)
    if not isinstance(expr, sp.Piecewise):
        return False, "the sympy view is not a Piecewise with a branch on {x̄ ≥ 0}"
    v0, c0 = expr.args[0]
    t1 = sp.Rational(law.target[0])
    ok = sp.simplify(v0 - sp.Rational(law.u_max)) == 0 and c0 == (XT >= t1)
    return bool(ok), f"first branch: u = {v0} on {c0}"


def _maillot_left_ok(law: FeedbackLaw) -> tuple[bool, str]:
    """Paper's law: u = a + (u_max − a)σ on x̄ < 0 with σ = 0 or 1/(1 + e^g), so u_max − u =
    (u_max − a)(1 − σ) > 0 iff a < u_max (exact) and σ < 1 (e^g > 0)."""
    a = sp.nsimplify(law.params["a"])
    um = sp.Rational(law.u_max)
    expr = law.sympy(XT, YT)
    E = sp.Symbol("E", positive=True)  # stands for e^g > 0 in the band
    ok = bool(um - a > 0)
    pieces = expr.args[1:]
    details = []
    for val, _cond in pieces:
        v = val.replace(sp.exp, lambda *_: E)
        gap = sp.cancel(um - v)
        pos = gap.is_positive
        details.append(f"u_max − u = {gap} (> 0: {pos})")
        ok = ok and bool(pos)
    return ok, "; ".join(details)


def half_plane_gas_certificate(problem: Problem, law: FeedbackLaw) -> dict[str, Any]:
    """Check the structural GAS argument (module docstring) for ``law`` on ``problem``.

    Returns a JSON-ready dict: ``ok`` (every step checked), ``steps`` (each with ``ok`` and a
    ``detail`` stating the exact result), ``method`` and ``region`` ("global").

    Parameters
    ----------
    problem : Problem
        The problem; :func:`~designkit.feedback.subsystem.feedback_subsystem` reads its system (9).
    law : FeedbackLaw
        The law whose global asymptotic stability on (9) is certified.

    Returns
    -------
    dict
    """
    steps: dict[str, dict[str, Any]] = {}
    try:
        steps["lyapunov_identity"] = lyapunov_identity(problem)
        ok0, d0 = _right_branch_ok(law)
        steps["u_is_u_max_on_right_half_plane"] = {"ok": ok0, "detail": d0}
        if law.kind == "maillot":
            ok1, d1 = _maillot_left_ok(law)
        else:
            w = left_half_plane_witness(law)
            if w is None:
                ok1, d1 = False, (f"law kind {law.kind!r}: the sympy view is not a Piecewise "
                                  "(u_max on x̄ ≥ 0, one formula on x̄ < 0)")
            else:
                own, form = w
                same = sp.cancel(sp.together(own - form)) == 0
                pos = form.is_positive
                ok1 = bool(same and pos)
                d1 = (f"u_max − u = {sp.factor(form) if law.kind == 'smooth_step' else form} on "
                      f"x̄ = −p < 0; identical to the law's branch: {same}; positive for p > 0, "
                      f"ȳ real: {pos}")
        steps["u_below_u_max_on_left_half_plane"] = {"ok": ok1, "detail": d1}
        steps["invariant_set_is_target"] = rotation_invariant_set_check(problem)
        smooth_ok = law.smoothness >= 0
        steps["solutions_unique"] = {
            "ok": bool(smooth_ok),
            "detail": f"u is C^{law.smoothness} (locally Lipschitz for the built-in families)"}
        ok = all(s["ok"] for s in steps.values())
        msg = ("V = x̄² + ȳ², V̇ = κ x̄ (u_max − u) ≤ 0 with equality exactly on {x̄ ≥ 0}; the only "
               "invariant set there is the target; GAS by LaSalle" if ok else
               "structural argument incomplete: " + ", ".join(k for k, s in steps.items() if not s["ok"]))
    except Exception as exc:  # evidence, never a traceback for the caller
        ok, msg = False, f"check could not run: {type(exc).__name__}: {exc}"
    return {"ok": bool(ok), "method": "structural Lyapunov/LaSalle, exact sympy arithmetic",
            "region": "global", "V": "xbar**2 + ybar**2", "steps": steps, "message": msg}
