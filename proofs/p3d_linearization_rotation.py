"""Claim: for any smooth law with u(0, −r) = u_max the linearization of (9) at the target is a rotation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import sympy as sp

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import maillot_law, recommended_law, smooth_step_law
from designkit.feedback.subsystem import feedback_subsystem
from designkit.problems import drone

CLAIM_ID = "feedback_linearization_rotation"
STATEMENT = (
    "If u is differentiable with u ≤ u_max and u(0, −r) = u_max, then ∇u(0, −r) = 0 (interior maximum) and "
    "the Jacobian of (9) at (0, −r) is [[0, u_max], [−u_max, 0]] with eigenvalues ±i u_max, whatever "
    "the law: convergence to the target is never exponential."
)
METHOD = (
    "exact sympy: Jacobian of (9) with a generic function u(x̃, ỹ), evaluated at the target with "
    "u = u_max, ∂u = 0; and CasADi: the gradient of each built-in law at the target is 0 and the "
    "Jacobian of its closed loop equals the rotation (to 1e-12), u_max ∈ {1, 2}"
)
SECTION = "Section 3.1 (local stability: the centre manifold case)"


def check() -> ClaimResult:
    """Generic symbolic Jacobian and the numbers for the built-in laws."""

    def body() -> tuple[bool, dict, float | None]:
        x, y = sp.symbols("xt yt", real=True)
        um, r = sp.symbols("u_max r", positive=True)
        uf = sp.Function("u")(x, y)
        f = sp.Matrix([uf * y + 1, -uf * x])
        Jg = f.jacobian([x, y])
        ux, uy = sp.symbols("u_x u_y", real=True)
        Jg = Jg.subs({sp.Derivative(uf, x): ux, sp.Derivative(uf, y): uy}).subs(uf, um)
        Jt = Jg.subs({x: 0, y: -r})
        ev: dict = {"jacobian_generic_at_target": str(Jt.tolist())}
        Jrot = Jt.subs({ux: 0, uy: 0})
        ok = Jrot == sp.Matrix([[0, um], [-um, 0]])
        ev["with grad u = 0"] = str(Jrot.tolist())
        ev["eigenvalues"] = [str(e) for e in Jrot.eigenvals()]
        worst = 0.0
        for u_max in (1.0, 2.0):
            prob = drone(u_max)
            fs = feedback_subsystem(prob)
            for law in (maillot_law(prob), smooth_step_law(prob), recommended_law(prob)):
                X = ca.SX.sym("X", 2)
                u = law.casadi(X[0], X[1])
                fx = ca.mtimes(ca.DM(fs.A), X) + u * ca.mtimes(ca.DM(fs.B), X) + ca.DM(fs.b)
                F = ca.Function("F", [X], [ca.gradient(u, X), ca.jacobian(fx, X)])
                g, J = (np.array(v, float) for v in F(ca.DM(fs.target)))
                dev = float(max(np.max(np.abs(g)), np.max(np.abs(J - [[0, u_max], [-u_max, 0]]))))
                worst = max(worst, dev)
                ev[f"{law.name}, u_max={u_max:g}"] = {"grad_u": g.ravel().tolist(), "max_dev": dev}
        ok = ok and worst <= 1e-12
        return ok, ev, (1e-12 - worst) if ok else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
