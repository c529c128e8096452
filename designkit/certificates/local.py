"""Local analysis of the coupled system (8) at its target P* (Section 3.1).

System (8), for a state-affine problem with gain K and a law u reading the coordinates ẑ_F
(F = ``problem.feedback_indices``; for the drone F = (2, 3) and P* = (ε = 0, ẑ₂ = 0, ẑ₃ = −r)):

    ε̇   = (A + u(ẑ_F) B − KC) ε,
    ẑ̇_F = [(A + u(ẑ_F) B) ẑ + b − KCε]_F .

Its Jacobian at P* is block lower triangular::

    J = [[ M(u*),            0     ],
         [ −(KC)_F,      J_ẑẑ      ]],    M(u*) = A + u* B − KC,
    J_ẑẑ = (A + u* B)_{FF} + (B ẑ*)_F ∇u(ẑ*_F)',

because the ε-equation is linear in ε (its ẑ-derivative carries a factor ε = 0).  For the drone
with K = (αI + A')C', M(u_max) has the characteristic polynomial s³ + αs² + (u² + 4)s + αu², Hurwitz
for every α > 0 (Routh–Hurwitz: α(u² + 4) > αu²).  The ẑ-block: u ≤ u_max everywhere and
u(ẑ*_F) = u_max (the equilibrium condition of (9)), so a differentiable law has an interior
maximum at the target and ∇u(ẑ*_F) = 0 (Fermat); then J_ẑẑ = [[0, u_max], [−u_max, 0]] with
eigenvalues ±i u_max.  The linearization is inconclusive, convergence near P* is never
exponential, and the paper's center-manifold argument is needed: the center subspace is
{ε = 0} (eigenvectors (0, v) of the triangular J), the invariant plane {ε = 0} carries exactly
(9), so it is the center manifold, and the reduction principle gives asymptotic stability of
(8) at P* from that of (9).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import Verdict, exact_gain
from designkit.claims import timed_check
from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.systems import Problem

__all__ = ["LocalStabilityResult", "CoupledLocalResult", "coupled_local_stability", "local_stability",
           "law_gradient_at_target", "generic_zhat_block", "routh_hurwitz"]


def _q(v: float) -> sp.Expr:
    return sp.nsimplify(float(v), rational=True)


def _qmat(a: np.ndarray) -> sp.Matrix:
    return sp.Matrix([[_q(v) for v in row] for row in np.atleast_2d(a)])


def routh_hurwitz(poly: sp.Poly) -> tuple[bool | None, list[sp.Expr]]:
    """Hurwitz determinants Δ₁ … Δₙ of a monic real polynomial; all > 0 ⇔ all roots in Re < 0.

    Returns (decided, determinants); ``decided`` is None when a sign cannot be decided
    (symbolic coefficients without sign information).

    Parameters
    ----------
    poly : sympy.Poly
        The polynomial (its leading coefficient must be nonzero).

    Returns
    -------
    (bool or None, list of sympy expressions)
        Whether every Δᵢ > 0 (None when undecidable), and Δ₁ … Δₙ.
    """
    c = [sp.nsimplify(x) for x in poly.all_coeffs()]
    if c[0] == 0:
        return False, []
    c = [sp.simplify(x / c[0]) for x in c]
    n = len(c) - 1

    def _a(k: int) -> sp.Expr:
        return c[k] if 0 <= k <= n else sp.Integer(0)

    H = sp.Matrix(n, n, lambda i, j: _a(2 * j - i + 1))
    dets = [sp.factor(H[:k, :k].det()) for k in range(1, n + 1)]
    signs = [d.is_positive for d in dets]
    if all(s is True for s in signs):
        return True, dets
    if any(s is False for s in signs):
        return False, dets
    return None, dets


def law_gradient_at_target(law: FeedbackLaw, point: tuple[float, float]) -> dict[str, Any]:
    """∇u at ``point`` with its method, from the sympy view branch by branch, else CasADi AD.

    For a Piecewise law every branch whose region touches the point (found by evaluating the
    branch conditions at 16 points on a circle of radius 10⁻⁶) contributes its one-sided
    gradient limit (substitution, or sympy ``limit`` when substitution is singular, e.g. the
    flat exp branch of the paper's law); the gradient exists when they agree exactly.

    Parameters
    ----------
    law : FeedbackLaw
        The law.
    point : (float, float)
        The target ẑ*_F.

    Returns
    -------
    dict
        ``gradient``, ``u_at_target``, ``differentiable``, ``method``, ``branches``, ``message``.
    """
    xt, yt = sp.Symbol("xt", real=True), sp.Symbol("yt", real=True)
    x0, y0 = _q(point[0]), _q(point[1])
    expr = law.sympy(xt, yt)
    if expr is None:
        return _casadi_gradient(law, point)
    branches: list[tuple[sp.Expr, Any]]
    if isinstance(expr, sp.Piecewise):
        branches = [(e, c) for e, c in expr.args]
    else:
        branches = [(expr, sp.true)]

    def _branch_at(px: float, py: float) -> int:
        for i, (_, c) in enumerate(branches):
            val = c.subs({xt: _q(px), yt: _q(py)}) if c is not sp.true else sp.true
            if bool(val):
                return i
        return -1

    d = 1e-6
    touching = {_branch_at(float(point[0]), float(point[1]))}
    sides: dict[int, set[str]] = {}
    for k in range(16):
        th = 2 * math.pi * (k + 0.5) / 16
        px, py = float(point[0]) + d * math.cos(th), float(point[1]) + d * math.sin(th)
        i = _branch_at(px, py)
        touching.add(i)
        sides.setdefault(i, set()).add("+" if px > float(point[0]) else "-")
    touching.discard(-1)
    grads: list[tuple[sp.Expr, sp.Expr]] = []
    values: list[sp.Expr] = []
    per_branch = []
    for i in sorted(touching):
        e = branches[i][0]
        g = []
        for comp in (sp.diff(e, xt), sp.diff(e, yt), e):
            g.append(_value_at(comp, xt, yt, x0, y0, sorted(sides.get(i, {"+", "-"}))))
        grads.append((g[0], g[1]))
        values.append(g[2])
        per_branch.append({"branch": i, "grad": [str(g[0]), str(g[1])], "u": str(g[2])})
    agree = all(sp.simplify(g[0] - grads[0][0]) == 0 and sp.simplify(g[1] - grads[0][1]) == 0
                for g in grads)
    cont = all(sp.simplify(v - values[0]) == 0 for v in values)
    ok = agree and cont and all(x.is_finite for g in grads for x in g)
    return {
        "gradient": (grads[0] if ok else None),
        "u_at_target": values[0] if cont else None,
        "differentiable": bool(ok),
        "method": "sympy: one-sided gradient limits of every Piecewise branch touching the target"
                  if len(branches) > 1 else "sympy: exact gradient of the closed form",
        "branches": per_branch,
        "message": "" if ok else ("branches disagree at the target: the law is not differentiable there"
                                  if not agree else "law is discontinuous at the target"),
    }


def _value_at(expr: sp.Expr, xt: sp.Symbol, yt: sp.Symbol, x0: sp.Expr, y0: sp.Expr,
              sides: list[str]) -> sp.Expr:
    """Value of ``expr`` at (x0, y0), or its one-sided limit in x̃ from ``sides`` when singular.

    A rational expression with non-zero denominator is substituted; otherwise the limit is taken
    as x̃ = x0 ∓ 1/w, w → +∞ (sympy's direct one-sided ``limit`` mis-evaluates the flat
    exp(1/(x̃ + ε) + 1/x̃) branch of the paper's law), and checked against a float evaluation
    at distance 10⁻⁶; disagreement gives nan.
    """
    if expr.is_rational_function(xt, yt):
        num, den = sp.fraction(sp.together(expr))
        if sp.simplify(den.subs({xt: x0, yt: y0})) != 0:
            return sp.simplify(expr.subs({xt: x0, yt: y0}))
    w = sp.Symbol("w", positive=True)
    vals = []
    for side in sides:
        shift = 1 / w if side == "+" else -1 / w
        lim = sp.limit(expr.subs({yt: y0}).subs(xt, x0 + shift), w, sp.oo)
        near = complex(sp.N(expr.subs({yt: y0, xt: x0 + (1 if side == "+" else -1) * sp.Rational(1, 10**6)})))
        if not lim.is_finite or abs(complex(sp.N(lim)) - near) > 1e-3 * (1 + abs(near)):
            return sp.nan
        vals.append(lim)
    if not vals or any(sp.simplify(v - vals[0]) != 0 for v in vals):
        return sp.nan
    return vals[0]


def _casadi_gradient(law: FeedbackLaw, point: tuple[float, float]) -> dict[str, Any]:
    import casadi as ca

    x = ca.SX.sym("x")
    y = ca.SX.sym("y")
    try:
        u = law.casadi(x, y)
    except NotImplementedError as exc:
        return {"gradient": None, "u_at_target": None, "differentiable": False, "method": "none",
                "branches": [], "message": str(exc)}
    f = ca.Function("g", [x, y], [u, ca.jacobian(u, ca.vertcat(x, y))])
    uv, gv = f(float(point[0]), float(point[1]))
    g = np.array(gv).ravel()
    return {"gradient": (_q(g[0]), _q(g[1])), "u_at_target": _q(float(uv)), "differentiable": True,
            "method": "CasADi algorithmic differentiation of law.casadi at the target (one branch)",
            "branches": [], "message": "law has no sympy view; CasADi AD"}


def generic_zhat_block(problem: Problem) -> dict[str, Any]:
    """The ẑ-block for ANY differentiable law bounded by u_max, symbolically.

    With u(ẑ*_F) = u₀ and ∇u(ẑ*_F) = (u_x, u_y) symbols: the equilibrium condition of (9) at ẑ*_F
    is solved for u₀ (drone: u₀ = 1/r = u_max); u ≤ u_max with equality at an interior point
    forces ∇u = 0, and the block's eigenvalues follow exactly.

    Parameters
    ----------
    problem : Problem
        The problem (system (5), target z*, feedback coordinates F).

    Returns
    -------
    dict
        ``block`` (the ẑ-block with ∇u = 0), ``eigenvalues``, the solved u₀ and the method.
    """
    s = problem.system
    F = list(problem.feedback_indices)
    u0, ux, uy = sp.symbols("u0 u_x u_y", real=True)
    zs = _qmat(problem.z_target.reshape(1, -1)).T
    A, B, b = _qmat(s.A), _qmat(s.B), _qmat(s.b.reshape(1, -1)).T
    bu = _qmat(s.b_u.reshape(1, -1)).T
    eq = ((A + u0 * B) * zs + u0 * bu + b).extract(F, [0])
    sols = sp.solve(list(eq), u0, dict=True)
    Bz = (B * zs + bu).extract(F, [0])  # ∂/∂u of the field at z*: B z* + b_u
    J = (A + u0 * B).extract(F, F) + Bz * sp.Matrix([[ux, uy]])
    out: dict[str, Any] = {"block_general": J, "u0_solutions": sols}
    if len(sols) == 1:
        u_star = sols[0][u0]
        Jstar = sp.simplify(J.subs({u0: u_star, ux: 0, uy: 0}))
        out.update(u_star=u_star, block=Jstar, eigenvalues=list(Jstar.eigenvals().keys()),
                   equals_u_max=sp.simplify(u_star - _q(s.u_max)) == 0)
    return out


@dataclass(frozen=True, eq=False)
class LocalStabilityResult:
    """Section 3.1 at P*: the Jacobian of (8), its blocks, their eigenvalues and the conclusion.

    Attributes
    ----------
    law_name : str
        Name of the law.
    alpha : float
        The α of the gain.
    jacobian : sympy.Matrix or None
        The exact Jacobian J of (8) at P*.
    eps_block : sympy.Matrix or None
        M(u*) = A + u*B − KC.
    zhat_block : sympy.Matrix or None
        J_ẑẑ.
    coupling_block_zero : bool
        Whether the upper-right block ∂ε̇/∂ẑ is 0.
    eps_charpoly : str
        Characteristic polynomial of M(u*).
    eps_hurwitz : bool or None
        Routh–Hurwitz verdict (None: undecided).
    hurwitz_determinants : list of str
        Δ₁ … Δₙ.
    eps_eigenvalues : list of complex
        Eigenvalues of M(u*).
    zhat_eigenvalues : list
        Exact eigenvalues of J_ẑẑ.
    gradient : dict
        ∇u at the target and how it was obtained.
    observable_at_target : bool
        Whether (C, M(u*)) is observable.
    conclusion : str
        The Section 3.1 conclusion.
    status : str
        ``ok`` or ``failed``.
    message : str
        Why it failed.
    duration_s : float
        Wall time.
    data : dict
        Extra JSON-ready facts.
    _numeric : dict
        The numeric field of (8) and P*, for ``verify()``.
    """

    law_name: str
    alpha: float
    jacobian: sp.Matrix | None
    eps_block: sp.Matrix | None
    zhat_block: sp.Matrix | None
    coupling_block_zero: bool
    eps_charpoly: str
    eps_hurwitz: bool | None
    hurwitz_determinants: list[str]
    eps_eigenvalues: list[complex]
    zhat_eigenvalues: list[sp.Expr]
    gradient: dict[str, Any]
    observable_at_target: bool
    conclusion: str
    status: str
    message: str
    duration_s: float
    data: dict[str, Any] = field(default_factory=dict)
    _numeric: dict[str, Any] = field(default_factory=dict)

    @property
    def zhat_eigenvalues_numeric(self) -> list[complex]:
        return [complex(sp.N(e)) for e in self.zhat_eigenvalues]

    def verify(self) -> Verdict:
        """Independent re-check: central finite differences of the numpy closed-loop field (8).

        Uses only ``law(xt, yt)`` (the numpy view) and the matrices; compares the eigenvalues of
        the finite-difference Jacobian with the symbolic ones.  Margin: the ε-block decay rate
        −max Re λ(M(u*)) (positive) when the ẑ-eigenvalues lie on the imaginary axis.
        """
        if self.jacobian is None:
            return Verdict(False, None, "no Jacobian", self.message)
        fn = self._numeric.get("field")
        x0 = self._numeric.get("point")
        if fn is None:
            return Verdict(False, None, "no numeric field", "")
        n = x0.size
        h = 1e-6
        Jfd = np.zeros((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            Jfd[:, j] = (fn(x0 + e) - fn(x0 - e)) / (2 * h)
        Jsym = np.array(self.jacobian.evalf(), dtype=float)
        err = float(np.max(np.abs(Jfd - Jsym)))
        eig_fd = np.linalg.eigvals(Jfd)
        k = len(self.eps_eigenvalues)
        eps_fd = np.linalg.eigvals(Jfd[:k, :k])
        z_fd = np.linalg.eigvals(Jfd[k:, k:])
        rate = float(-np.max(eps_fd.real))
        z_real = float(np.max(np.abs(z_fd.real)))
        ok = err < 1e-5 * max(1.0, float(np.max(np.abs(Jsym)))) and rate > 0
        return Verdict(
            verified=bool(ok),
            margin=rate,
            method="central finite differences (h = 1e-6) of the numpy field of (8) at P*",
            message="" if ok else f"finite-difference Jacobian differs by {err:.2e} or ε-block not stable",
            details={"max_abs_diff": err, "eps_rate_fd": rate, "zhat_max_abs_real_fd": z_real,
                     "eigenvalues_fd": [[float(v.real), float(v.imag)] for v in eig_fd]},
        )

    def to_dict(self) -> dict[str, Any]:
        v = self.verify()
        return {
            "law": self.law_name,
            "alpha": self.alpha,
            "status": self.status,
            "message": self.message,
            "jacobian": None if self.jacobian is None else [[str(x) for x in row]
                                                             for row in self.jacobian.tolist()],
            "coupling_block_zero": self.coupling_block_zero,
            "eps_block": None if self.eps_block is None else str(self.eps_block.tolist()),
            "eps_charpoly": self.eps_charpoly,
            "eps_hurwitz": self.eps_hurwitz,
            "hurwitz_determinants": self.hurwitz_determinants,
            "eps_eigenvalues": [[float(z.real), float(z.imag)] for z in self.eps_eigenvalues],
            "zhat_block": None if self.zhat_block is None else str(self.zhat_block.tolist()),
            "zhat_eigenvalues": [str(e) for e in self.zhat_eigenvalues],
            "zhat_eigenvalues_numeric": [[z.real, z.imag] for z in self.zhat_eigenvalues_numeric],
            "gradient_at_target": None if self.gradient.get("gradient") is None
            else [str(g) for g in self.gradient["gradient"]],
            "gradient_method": self.gradient.get("method", ""),
            "gradient_branches": self.gradient.get("branches", []),
            "observable_at_target": self.observable_at_target,
            "conclusion": self.conclusion,
            "duration_s": self.duration_s,
            "verified": v.verified,
            "verification": v.to_dict(),
            **self.data,
        }


def local_stability(problem: Problem, law: FeedbackLaw, *, alpha: float = 1.0,
                    K: np.ndarray | None = None, observer: ConstantGainObserver | None = None
                    ) -> LocalStabilityResult:
    """Jacobian of (8) at P* for ``law`` and the gain K (default the paper's, K = (αI + A')C').

    Parameters
    ----------
    problem : Problem
        The problem (system (5), target, feedback coordinates F).
    law : FeedbackLaw
        The feedback law u(ẑ_F).
    alpha : float, optional
        The observer's α > 0.
    K : (n, p) array_like, optional
        A fixed gain; overrides ``observer``.
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁ (default the paper's, :meth:`ConstantGainObserver.paper`);
        the gain used is K(``alpha``).

    Returns
    -------
    LocalStabilityResult
        The blocks, exact ε-block characteristic polynomial and Routh–Hurwitz determinants, the
        exact ẑ-block eigenvalues (±i u_max when ∇u(target) = 0), the observability rank of
        (C, M(u*)) and the conclusion of Section 3.1.  Never raises: failures (a bad α included)
        are a status.
    """
    t0 = time.perf_counter()
    try:
        return _local_stability(problem, law, alpha, K, observer, t0)
    except Exception as exc:  # noqa: BLE001 - reported, not raised
        return LocalStabilityResult(
            law_name=law.name, alpha=float(alpha), jacobian=None, eps_block=None, zhat_block=None,
            coupling_block_zero=False, eps_charpoly="", eps_hurwitz=None, hurwitz_determinants=[],
            eps_eigenvalues=[], zhat_eigenvalues=[], gradient={}, observable_at_target=False,
            conclusion="", status="failed", message=f"{type(exc).__name__}: {exc}",
            duration_s=time.perf_counter() - t0)


def _local_stability(problem: Problem, law: FeedbackLaw, alpha: float, K: np.ndarray | None,
                     observer: ConstantGainObserver | None, t0: float) -> LocalStabilityResult:
    s = problem.system
    n = s.n
    F = list(problem.feedback_indices)
    if len(F) != 2:
        raise ValueError(f"the law reads 2 coordinates; the problem feeds back {F}")
    if K is None:
        Kn = np.array((ConstantGainObserver.paper(s) if observer is None else observer).at(alpha))
    else:
        Kn = np.asarray(K, float).reshape(n, s.p)
    A, B, C, Kq = _qmat(s.A), _qmat(s.B), _qmat(s.C), _qmat(Kn)
    others = [j for j in range(n) if j not in F]
    if any(A[i, j] != 0 or B[i, j] != 0 for i in F for j in others):
        raise ValueError("the feedback coordinates ẑ_F do not form a closed subsystem of (7); "
                         "the reduced coupled system (8) is not defined")
    zs = _qmat(problem.z_target.reshape(1, -1)).T
    zF = [zs[i] for i in F]
    grad = law_gradient_at_target(law, (float(zF[0]), float(zF[1])))
    u_star = _q(problem.u_target)
    M_star = A + u_star * B - Kq * C
    gx, gy = grad["gradient"] if grad["differentiable"] else (sp.nan, sp.nan)
    # The Jacobian, block by block (the law enters only through u(ẑ*_F) and ∇u(ẑ*_F)).
    Bz = (B * zs + _qmat(s.b_u.reshape(1, -1)).T).extract(F, [0])  # B z* + b_u
    J_zz = (A + u_star * B).extract(F, F) + Bz * sp.Matrix([[gx, gy]])
    J_ze = -(Kq * C).extract(F, list(range(n)))
    J_ez = sp.zeros(n, 2)  # ∂/∂ẑ of M(u(ẑ))ε is (∂u/∂ẑ) Bε = 0 at ε = 0
    J = sp.BlockMatrix([[M_star, J_ez], [J_ze, J_zz]]).as_explicit()
    lam = sp.Symbol("s")
    cp_eps = sp.Poly((lam * sp.eye(n) - M_star).det(), lam)
    hurwitz, dets = routh_hurwitz(cp_eps)
    eps_eigs = [complex(v) for v in np.linalg.eigvals(np.array(M_star.evalf(), dtype=float))]
    z_eigs = list(J_zz.eigenvals().keys()) if grad["differentiable"] else []
    O = sp.Matrix.vstack(*[C * M_star**k for k in range(n)])
    observable = O.rank() == n
    # equilibrium consistency: u(target) from the law equals u*
    u_law = grad.get("u_at_target")
    eq_ok = u_law is not None and sp.simplify(u_law - u_star) == 0
    z_on_axis = bool(z_eigs) and all(sp.simplify(sp.re(e)) == 0 for e in z_eigs)
    expected = {sp.I * u_star, -sp.I * u_star}
    z_pm_i = set(sp.simplify(e) for e in z_eigs) == expected
    generic = generic_zhat_block(problem)
    parts = []
    status = "ok"
    if hurwitz:
        parts.append("ε-block M(u*) = A + u*B − KC is Hurwitz (Routh–Hurwitz, exact): eigenvalues "
                     + ", ".join(f"{z.real:.4g}{z.imag:+.4g}i" for z in eps_eigs))
    else:
        status = "failed"
        parts.append("ε-block is NOT shown Hurwitz")
    if grad["differentiable"] and z_pm_i:
        parts.append(f"∇u(target) = 0 since u attains its maximum u_max at the target, so the ẑ-block "
                     f"is [[0, u_max], [−u_max, 0]] with eigenvalues ±i·{u_star}: the linearization is "
                     "inconclusive and convergence is not exponential")
        parts.append("center subspace = {ε = 0}; the invariant plane {ε = 0} carries (9), hence is the "
                     "center manifold; (9) is asymptotically stable at the target by assumption on the "
                     "law, so (8) is asymptotically stable at P* (reduction principle, Section 3.1)")
    elif grad["differentiable"]:
        parts.append(f"ẑ-block eigenvalues {z_eigs}: ∇u(target) ≠ 0 — the law does not attain a "
                     "differentiable maximum at the target")
    else:
        status = "failed"
        parts.append(f"law not differentiable at the target: {grad['message']}")
    if not eq_ok:
        status = "failed"
        parts.append(f"u(target) = {u_law} differs from u* = {u_star}")
    conclusion = "; ".join(parts)

    # numeric field of (8) for the independent verification
    An, Bn, bn, Cn = s.A, s.B, s.b, s.C

    def _field_fn(x: np.ndarray) -> np.ndarray:
        e = x[:n]
        zF_ = x[n:]
        zfull = np.array(problem.z_target, float).copy()
        zfull[F] = zF_
        u = float(law(zF_[0], zF_[1]))
        de = (An + u * Bn - Kn @ Cn) @ e
        dz = ((An + u * Bn) @ zfull + bn - Kn @ (Cn @ e))[F]
        return np.concatenate([de, dz])

    point = np.concatenate([np.zeros(n), np.array([float(v) for v in zF])])
    return LocalStabilityResult(
        law_name=law.name, alpha=float(alpha), jacobian=J, eps_block=M_star, zhat_block=J_zz,
        coupling_block_zero=bool(J_ez == sp.zeros(n, 2)), eps_charpoly=str(cp_eps.as_expr()),
        eps_hurwitz=hurwitz, hurwitz_determinants=[str(d) for d in dets], eps_eigenvalues=eps_eigs,
        zhat_eigenvalues=z_eigs, gradient=grad, observable_at_target=bool(observable),
        conclusion=conclusion, status=status, message="" if status == "ok" else conclusion,
        duration_s=time.perf_counter() - t0,
        data={"u_star": str(u_star), "zhat_on_imaginary_axis": z_on_axis,
              "generic_block": str(generic.get("block")),
              "generic_eigenvalues": [str(e) for e in generic.get("eigenvalues", [])],
              "target_P_star": [0.0] * n + [float(v) for v in zF]},
        _numeric={"field": _field_fn, "point": point},
    )


LOCAL_STATEMENT = (
    "At P* = (ε = 0, ẑ₂ = 0, ẑ₃ = −r) the Jacobian of (8) is block lower triangular; the ε-block "
    "A + u_max B − KC has all eigenvalues with negative real part (every α > 0), and for any "
    "differentiable law bounded by u_max the ẑ-block has eigenvalues ±i u_max (∇u = 0 at the "
    "maximum), so local asymptotic stability follows by the center manifold {ε = 0} (Section 3.1).")


def claim_local_stability(problem: Problem, law: FeedbackLaw, alpha: float = 1.0) -> Any:
    """ClaimResult of Section 3.1 for ``law``: exact blocks, generic ẑ-block, symbolic α Hurwitz test.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    alpha : float, optional
        The α of the numeric Jacobian (the Hurwitz test is also done for a symbolic α > 0).

    Returns
    -------
    ClaimResult
        The claim ``local_stability_3_1`` with its evidence.
    """
    def body() -> tuple[bool, dict[str, Any], float | None]:
        res = local_stability(problem, law, alpha=alpha)
        v = res.verify()
        gen = generic_zhat_block(problem)
        # Hurwitz for every α > 0: Routh–Hurwitz with α a positive symbol
        a = sp.Symbol("alpha", positive=True)
        s = problem.system
        A, B, C = _qmat(s.A), _qmat(s.B), _qmat(s.C)
        K = exact_gain(ConstantGainObserver.paper(s), a)
        M = A + _q(problem.u_target) * B - K * C
        lam = sp.Symbol("s")
        hz, dets = routh_hurwitz(sp.Poly((lam * sp.eye(s.n) - M).det(), lam))
        um = _q(problem.u_target)
        generic_ok = set(gen.get("eigenvalues", [])) == {sp.I * um, -sp.I * um}
        ok = (res.status == "ok" and v.verified and res.coupling_block_zero and bool(res.eps_hurwitz)
              and generic_ok and hz is True and set(res.zhat_eigenvalues) == {sp.I * um, -sp.I * um})
        return ok, {"law": law.name, "alpha": alpha, "eps_charpoly": res.eps_charpoly,
                    "eps_eigenvalues": [[z.real, z.imag] for z in res.eps_eigenvalues],
                    "zhat_eigenvalues": [str(e) for e in res.zhat_eigenvalues],
                    "generic_zhat_block": str(gen.get("block")),
                    "hurwitz_all_alpha": {"decided": hz, "determinants": [str(d) for d in dets]},
                    "gradient": res.to_dict()["gradient_at_target"],
                    "finite_difference_check": v.to_dict()}, v.margin

    return timed_check("local_stability_3_1", LOCAL_STATEMENT,
                       "sympy Jacobian (one-sided Piecewise limits), exact Routh–Hurwitz with α symbolic, "
                       "generic ∇u = 0 block; finite differences of the numpy field", "3.1", body)


# ---------------------------------------------------------------------------------------------
# any problem: the coupled loop (7) at (z*, ẑ = z*) in n dimensions
# ---------------------------------------------------------------------------------------------


def _manifold_pins_others(problem: Problem, others: list[int]) -> bool:
    """Whether the relations g(z) = 0 determine z_O as a function of z_F near z* (rank of ∂g/∂z_O)."""
    s = problem.system
    if not others:
        return True
    if not s.relations:
        return False
    zs = {sym: _q(v) for sym, v in zip(s.symbols, problem.z_target, strict=True)}
    Jg = sp.Matrix([[sp.diff(g, s.symbols[j]).subs(zs) for j in others] for g in s.relations])
    return Jg.rank() == len(others)


def _hurwitz_of(M: sp.Matrix) -> tuple[bool | None, list[str]]:
    """Routh–Hurwitz (exact) of det(sI − M) for a rational matrix; (True, []) for a 0 × 0 block."""
    if M.shape[0] == 0:
        return True, []
    lam = sp.Symbol("s")
    ok, dets = routh_hurwitz(sp.Poly((lam * sp.eye(M.shape[0]) - M).det(), lam))
    return ok, [str(d) for d in dets]


@dataclass(frozen=True, eq=False)
class CoupledLocalResult:
    """Local stability of the coupled loop (7) at (z*, ẑ = z*) for any problem and a fixed gain K.

    In the coordinates (ε, z_F, z_O) — ε = ẑ − z, F the feedback coordinates (a closed subsystem
    of (5)), O the others — the Jacobian of (7) at (0, z*) is block lower triangular::

        J = [[ M*,                 0,     0    ],
             [ (Bz* + b_u)_F ∇λ' E_F,  J_FF,  0    ],
             [ *,                  *,     J_OO ]],

    M* = A + u*B − KC, J_FF = (A + u*B)_FF + (Bz* + b_u)_F ∇λ(z*_F)', J_OO = (A + u*B)_OO, so its
    spectrum is the union of the three blocks' (ε̇ = M(λ)ε is linear in ε, and λ reads z_F + ε_F).
    J_OO is dropped when the invariant relations determine z_O from z_F near z* (the state lives
    on that manifold, e.g. the drone's 𝒵).  Every eigenvalue in Re < 0: locally exponentially
    stable, rate −max Re λ.  The centre case (u* at an input bound, ∇λ = 0, J_FF with eigenvalues
    on the imaginary axis, M* Hurwitz): asymptotically stable — not exponentially — when (9) is
    (the center manifold {ε = 0} carries (9), Section 3.1), so it rests on the law's certificate.

    Attributes
    ----------
    status : str
        ``"ok"`` (stable, see ``kind``), ``"failed"`` (an eigenvalue with Re > 0, or undecided),
        ``"not applicable"`` (F is not a closed subsystem).
    kind : str
        ``"exponential"``, ``"centre"`` or ``""``.
    rate : float or None
        −max Re λ(J) for the exponential case.
    blocks : dict
        Each block: matrix (strings), eigenvalues (numpy), exact Routh–Hurwitz verdict.
    gradient : dict
        ∇λ at z*_F and how it was obtained.
    message : str
        The conclusion in words.
    field_fn : callable or None
        The numpy field of (7) in (ε, z_F[, z_O]) for :meth:`verify`.
    point : ndarray or None
        The equilibrium (0, z*_F[, z*_O]).
    jacobian : sympy.Matrix or None
        The exact Jacobian (entries rationals of the double-precision data).
    """

    status: str
    kind: str
    rate: float | None
    blocks: dict[str, Any]
    gradient: dict[str, Any]
    message: str
    field_fn: Any = None
    point: np.ndarray | None = None
    jacobian: sp.Matrix | None = None

    def verify(self) -> Verdict:
        """Independent re-check: central finite differences of the numpy field of (7).

        The eigenvalues of the finite-difference Jacobian (numpy) must agree with the blocks'
        (max |Re| difference ≤ 1e−4 relative) and, for the exponential case, all have Re < 0.

        Returns
        -------
        Verdict
            Margin: the rate −max Re λ of the finite-difference Jacobian.
        """
        if self.field_fn is None or self.point is None or self.jacobian is None:
            return Verdict(False, None, "no Jacobian", self.message)
        x0 = self.point
        n = x0.size
        h = 1e-6 * max(1.0, float(np.max(np.abs(x0))))
        Jfd = np.zeros((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            Jfd[:, j] = (self.field_fn(x0 + e) - self.field_fn(x0 - e)) / (2 * h)
        Jsym = np.array(self.jacobian.evalf(), dtype=float)
        scale = max(1.0, float(np.max(np.abs(Jsym))))
        err = float(np.max(np.abs(Jfd - Jsym)))
        rate_fd = float(-np.max(np.linalg.eigvals(Jfd).real))
        ok = err <= 1e-5 * scale
        if self.kind == "exponential":
            ok = ok and rate_fd > 0
        return Verdict(bool(ok), rate_fd,
                       "central finite differences of the numpy field of (7) at (ε = 0, z*)",
                       "" if ok else f"finite-difference Jacobian differs by {err:.2e} or has "
                                     f"an eigenvalue with Re ≥ 0 (rate {rate_fd:.3g})",
                       details={"max_abs_diff": err, "rate_fd": rate_fd})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (with the verification)."""
        v = self.verify()
        return {"status": self.status, "kind": self.kind, "rate": self.rate, "blocks": self.blocks,
                "gradient_at_target": None if self.gradient.get("gradient") is None
                else [str(g) for g in self.gradient["gradient"]],
                "gradient_method": self.gradient.get("method", ""), "message": self.message,
                "jacobian": None if self.jacobian is None
                else [[str(x) for x in row] for row in self.jacobian.tolist()],
                "verified": v.verified, "verification": v.to_dict()}


def coupled_local_stability(problem: Problem, law: FeedbackLaw, K: Any) -> CoupledLocalResult:
    """Local stability of (7) at (z*, ẑ = z*) for any problem, from its Jacobian (class docstring).

    Parameters
    ----------
    problem : Problem
        The problem (system (5), target (z*, u*), feedback coordinates F).
    law : FeedbackLaw
        The feedback λ(ẑ_F).
    K : (n, p) array_like
        The observer gain used at u* (a fixed gain; K(α) of a family at the report's α).

    Returns
    -------
    CoupledLocalResult
        Never raises: a computation that fails is ``status="failed"`` with the message.
    """
    try:
        return _coupled_local(problem, law, K)
    except Exception as exc:  # noqa: BLE001 - reported, not raised
        return CoupledLocalResult(status="failed", kind="", rate=None, blocks={}, gradient={},
                                  message=f"{type(exc).__name__}: {exc}")


def _coupled_local(problem: Problem, law: FeedbackLaw, K: Any) -> CoupledLocalResult:
    s = problem.system
    n, p = s.n, s.p
    Kn = np.asarray(K, float).reshape(n, p)
    F = list(problem.feedback_indices)
    others = [j for j in range(n) if j not in F]
    A, B, C, Kq = _qmat(s.A), _qmat(s.B), _qmat(s.C), _qmat(Kn)
    if any(A[i, j] != 0 or B[i, j] != 0 for i in F for j in others):
        return CoupledLocalResult(
            status="not applicable", kind="", rate=None, blocks={}, gradient={},
            message=("not applicable: the feedback coordinates ẑ_F do not form a closed subsystem "
                     "of (5), so the law's plane is not invariant and (7) has no reduced form"))
    zs = _qmat(problem.z_target.reshape(1, -1)).T
    zF = [float(zs[i]) for i in F]
    grad = law_gradient_at_target(law, (zF[0], zF[1]))
    if not grad.get("differentiable"):
        return CoupledLocalResult(status="failed", kind="", rate=None, blocks={}, gradient=grad,
                                  message=f"the law is not differentiable at z*_F: {grad.get('message')}")
    u_law = float(sp.N(grad["u_at_target"]))
    u_star = _q(problem.u_target)
    if abs(u_law - problem.u_target) > 1e-9 * max(1.0, abs(problem.u_target)):
        return CoupledLocalResult(status="failed", kind="", rate=None, blocks={}, gradient=grad,
                                  message=(f"λ(z*_F) = {u_law:.12g} differs from u* = "
                                           f"{problem.u_target:g}: z* is not an equilibrium of (7)"))
    g = sp.Matrix([[_q(float(sp.N(gi, 30))) for gi in grad["gradient"]]])  # ∇λ at double precision
    bz = B * zs + _qmat(s.b_u.reshape(1, -1)).T
    M_star = A + u_star * B - Kq * C
    J_FF = (A + u_star * B).extract(F, F) + bz.extract(F, [0]) * g
    pinned = _manifold_pins_others(problem, others)
    keep = [] if pinned else others
    J_OO = (A + u_star * B).extract(keep, keep) if keep else sp.zeros(0, 0)
    # the whole Jacobian in (ε, z_F, z_O), for the record and the independent check
    m = n + len(F) + len(keep)
    J = sp.zeros(m, m)
    J[:n, :n] = M_star
    E_F = sp.zeros(len(F), n)
    for r, i in enumerate(F):
        E_F[r, i] = 1
    J[n:n + len(F), :n] = bz.extract(F, [0]) * g * E_F
    J[n:n + len(F), n:n + len(F)] = J_FF
    if keep:
        J[n + len(F):, :n] = bz.extract(keep, [0]) * g * E_F
        J[n + len(F):, n:n + len(F)] = (A + u_star * B).extract(keep, F) + bz.extract(keep, [0]) * g
        J[n + len(F):, n + len(F):] = J_OO
    blocks: dict[str, Any] = {}
    all_eigs: list[complex] = []
    hurwitz_all = True
    for name, M in (("eps: M* = A + u*B − KC", M_star), ("feedback: J_FF", J_FF),
                    ("others: J_OO", J_OO)):
        if M.shape[0] == 0:
            continue
        eig = np.linalg.eigvals(np.array(M.evalf(), dtype=float))
        hz, dets = _hurwitz_of(M)
        all_eigs.extend(complex(v) for v in eig)
        hurwitz_all = hurwitz_all and hz is True
        blocks[name] = {"matrix": [[str(x) for x in row] for row in M.tolist()],
                        "eigenvalues": [[float(v.real), float(v.imag)] for v in eig],
                        "hurwitz_exact": hz, "hurwitz_determinants": dets,
                        "max_real_part": float(np.max(eig.real))}
    blocks["others_pinned_by_relations"] = bool(pinned and bool(others))
    max_re = max(v.real for v in all_eigs)
    eps_ok = blocks["eps: M* = A + u*B − KC"]["hurwitz_exact"] is True

    def _field(x: np.ndarray) -> np.ndarray:
        e = x[:n]
        z = np.array(problem.z_target, float).copy()
        z[F] = x[n:n + len(F)]
        if keep:
            z[keep] = x[n + len(F):]
        zh = z + e
        u = float(law(zh[F[0]], zh[F[1]]))
        de = (s.A + u * s.B - Kn @ s.C) @ e
        dz = s.A @ z + u * (s.B @ z + s.b_u) + s.b
        return np.concatenate([de, dz[F], dz[keep]])

    point = np.concatenate([np.zeros(n), problem.z_target[F], problem.z_target[keep]])
    common = {"blocks": blocks, "gradient": grad, "field_fn": _field, "point": point, "jacobian": J}
    if hurwitz_all and max_re < 0:
        rate = -max_re
        return CoupledLocalResult(
            status="ok", kind="exponential", rate=rate,
            message=(f"every eigenvalue of the Jacobian of (7) at (z*, ẑ = z*) has Re < 0 (exact "
                     f"Routh–Hurwitz on each block, numpy eigenvalues): locally exponentially stable, "
                     f"rate {rate:.4g}" + (" (z_O is determined by the relations on the invariant "
                                            "manifold)" if blocks["others_pinned_by_relations"] else "")),
            **common)
    at_bound = problem.u_target in (s.u_min, s.u_max)
    fb = blocks["feedback: J_FF"]
    grad_zero = all(gi == 0 for gi in g)
    on_axis = all(abs(re) <= 1e-12 for re, _ in fb["eigenvalues"])
    oo_ok = "others: J_OO" not in blocks or blocks["others: J_OO"]["hurwitz_exact"] is True
    if at_bound and grad_zero and on_axis and eps_ok and oo_ok:
        return CoupledLocalResult(
            status="ok", kind="centre", rate=None,
            message=("centre case: u* is an input bound and ∇λ(z*_F) = 0 (the law attains its bound "
                     "there), so J_FF has its eigenvalues on the imaginary axis and convergence is not "
                     "exponential; M* is Hurwitz, the center manifold is {ε = 0}, which carries (9): "
                     "(7) is asymptotically stable at (z*, z*) exactly when (9) is at z*_F (the law's "
                     "certificate, Section 3.1)"),
            **common)
    bad = [k for k, b in blocks.items() if isinstance(b, dict) and b["hurwitz_exact"] is not True]
    return CoupledLocalResult(
        status="failed", kind="", rate=None,
        message=(f"not shown stable: block(s) {', '.join(bad)} not Hurwitz (max Re λ = {max_re:.4g})"
                 + (": (7) is unstable at (z*, z*)" if max_re > 1e-12 else "")),
        **common)
