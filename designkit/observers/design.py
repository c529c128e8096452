"""Observer design for any problem: a constant gain K by LMI, or a certificate that none exists.

For the error ε = ẑ − z of the observer (6), ε̇ = (A + uB − KC) ε, Theorem 2 needs an error that
is non-increasing in some P-norm for *every* admissible input and that decays at the target's
input u*.  :func:`design_observer` searches (cvxpy + Clarabel, the change of variables Y = PK)

    P ≻ 0,  γ ≥ 0:   P(A + uB) + (A + uB)'P − YC − C'Y' ⪯ −γ C'C   at u = u_min and u = u_max,

which is affine in u, so it holds on the whole interval [u_min, u_max] (the paper's (10) is P = I,
γ = 2α), and maximizes by bisection the rate λ with P(A + u*B − KC) + (·)'P ⪯ −2λP in the same
P (a generalized eigenvalue problem, decided by the sign of t in the bounded, always-feasible
form of /work/shared/notes/certificate-anchors.md).  The gain K = P⁻¹Y is then given its own
decay certificate at u*: the largest λ* with Q ≻ 0, Q M* + M*'Q ⪯ −2λ*Q, M* = A + u*B − KC, a
returned Q accepted only for the rate it certifies, −½ λ_max(Q^{−½}(M*'Q + QM*)Q^{−½}).

When no such gain exists the result says why, with a certificate:

* the structural reason, exact: at an admissible input u₀ where (C, A + u₀B) is unobservable,
  the unobservable subspace N = ker obsv(A + u₀B, C) is invariant under A + u₀B − KC for every
  K and the error on it obeys ε̇ = R ε with R = (A + u₀B)|_N, independent of K.  If R has an
  eigenvalue with Re > 0, or an eigenvalue on the imaginary axis with a Jordan block of size
  ≥ 2, the error grows on N in every norm (for ``examples/custom_system.toml`` at u₀ = 0: the
  unseen pair z₃' = z₄, z₄' = 0);
* the dual of the strict LMI (theorem of alternatives): Z₁, Z₂ ⪰ 0 with C(Z₁ + Z₂) = 0,
  tr(Z₁ + Z₂) = 1 and S = Σᵢ (MᵢZᵢ + ZᵢMᵢ') ⪰ 0, Mᵢ = A + uᵢB: if P, Y had Fᵢ ≺ 0 then
  0 > Σ⟨Fᵢ, Zᵢ⟩ = ⟨P, S⟩ ≥ 0.  Parameterized as Zᵢ = N_C Wᵢ N_C' with an exact basis N_C of
  ker C, so C Zᵢ = 0 holds exactly; S ⪰ 0 is re-checked numerically.

The way out is named: a gain that depends on the input or on time (issue 12's observers).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from designkit.observability.singular import singular_inputs, symbolic_observability_matrix
from designkit.systems import Problem, StateAffineSystem

__all__ = ["ObserverDesign", "design_observer", "certified_decay_rate", "unobservable_growth"]

WAY_OUT = ("no constant-gain observer has a non-increasing error norm on the whole input range; "
           "use an input- or time-varying observer (Kalman-like or switched, issue 12), or shrink "
           "the input range so that it excludes the singular input")

_SOLVER = "CLARABEL"


def _cvxpy() -> Any:
    """The cvxpy module, imported on first use."""
    import cvxpy  # lazy: cvxpy (~1 s to import) only when an LMI is solved, off the simulator's path

    return cvxpy


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def _rational(v: float) -> sp.Rational:
    return sp.nsimplify(float(v), rational=True)


def certified_decay_rate(Q: np.ndarray, M: np.ndarray) -> float:
    """The decay rate that Q certifies for ε̇ = M ε: −½ λ_max(Q^{−½}(M'Q + QM)Q^{−½}).

    Parameters
    ----------
    Q : (n, n) array
        A symmetric positive definite matrix (V = ε'Qε).
    M : (n, n) array
        The error matrix A + u*B − KC.

    Returns
    -------
    float
        λ with V̇ ≤ −2λ V; −inf when Q is not positive definite.
    """
    Qs = _sym(np.asarray(Q, float))
    w, V = np.linalg.eigh(Qs)
    if w[0] <= 0:
        return -math.inf
    Qih = V @ np.diag(w ** -0.5) @ V.T
    L = Qih @ (M.T @ Qs + Qs @ M) @ Qih
    return float(-0.5 * np.max(np.linalg.eigvalsh(_sym(L))))


def _hurwitz_exact(M: sp.Matrix) -> bool:
    """All roots of det(sI − M) in the open left half-plane, decided exactly (Routh–Hurwitz)."""
    s = sp.Symbol("s")
    c = sp.Poly(M.charpoly(s).as_expr(), s).all_coeffs()  # monic, degree n
    n = len(c) - 1
    a = [sp.Rational(0)] * (2 * n + 2)
    for k, ck in enumerate(c):
        a[k] = sp.nsimplify(ck)
    H = sp.Matrix(n, n, lambda i, j: a[2 * j - i + 1] if 0 <= 2 * j - i + 1 <= n else 0)
    return all(H[:k, :k].det() > 0 for k in range(1, n + 1))


def unobservable_growth(system: StateAffineSystem, inputs: list[float] | None = None,
                        strict: bool = True) -> dict[str, Any] | None:
    """An admissible input at which the unobservable error grows for every gain K, or None.

    At each singular input u₀ ∈ [u_min, u_max] (exact, from
    :func:`designkit.observability.singular.singular_inputs`), with N an exact basis of
    ker obsv(A + u₀B, C) (invariant under A + u₀B, and C N = 0), the restriction R with
    (A + u₀B) N = N R is computed exactly; the error on N obeys ε̇ = Rε whatever K is.  Growth in
    every norm: an eigenvalue of R with Re > 0, or one with Re = 0 whose algebraic multiplicity
    exceeds its geometric one (a Jordan block).

    With ``strict=False`` an eigenvalue with Re = 0 counts too (no gain can make the error
    *decay* there: the test for the target's input u*).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    inputs : list of float, optional
        The inputs to examine (default: the singular inputs in [u_min, u_max]).
    strict : bool, optional
        Growth (True) or absence of decay (False) on the unobservable subspace.

    Returns
    -------
    dict or None
        ``u``, ``basis`` (N, columns), ``restriction`` (R), ``eigenvalues`` (exact, with
        algebraic and geometric multiplicities), ``reason`` (text); None when no admissible
        input has such a block.
    """
    sing = singular_inputs(system)
    if inputs is not None:
        candidates = [_rational(v) for v in inputs]
    elif sing.never_observable:
        candidates = [sp.Rational(0)] if system.u_min <= 0 <= system.u_max else [_rational(system.u_min)]
    else:
        candidates = [e for e, v in zip(sing.exact, sing.values, strict=True)
                      if system.u_min <= v <= system.u_max and sp.sympify(e).is_rational]
    u = sp.Symbol("u", real=True)
    O = symbolic_observability_matrix(system, u)
    A = sp.Matrix([[_rational(v) for v in row] for row in system.A])
    B = sp.Matrix([[_rational(v) for v in row] for row in system.B])
    for u0 in candidates:
        N = sp.Matrix.hstack(*O.subs(u, u0).nullspace())
        if N.shape[1] == 0:
            continue
        M0 = A + u0 * B
        R = (N.T * N).inv() * N.T * (M0 * N)
        assert sp.simplify(M0 * N - N * R) == sp.zeros(*N.shape)  # N is invariant (exact)
        reasons = []
        eig_info = []
        for lam, alg in R.eigenvals().items():
            geo = len((R - lam * sp.eye(R.shape[0])).nullspace())
            re = sp.re(lam)
            eig_info.append({"eigenvalue": str(lam), "algebraic": int(alg), "geometric": int(geo)})
            if re.is_positive:
                reasons.append(f"eigenvalue {lam} with Re > 0")
            elif re.is_zero and not strict:
                reasons.append(f"eigenvalue {lam} on the imaginary axis (no decay)")
            elif re.is_zero and alg > geo:
                reasons.append(f"eigenvalue {lam} on the imaginary axis with a Jordan block of size "
                               f"{alg - geo + 1}")
        if reasons:
            names = [str(sym) for sym in system.symbols]
            pairs = [" + ".join(f"{c}·{names[i]}" for i, c in enumerate(col) if c != 0)
                     for col in N.T.tolist()]
            return {
                "u": str(u0),
                "basis": [[str(v) for v in col] for col in N.T.tolist()],
                "restriction": [[str(v) for v in row] for row in R.tolist()],
                "eigenvalues": eig_info,
                "reason": (f"at the admissible input u = {u0} the pair (C, A + uB) is unobservable; "
                           f"on its unobservable subspace spanned by {pairs} the error obeys ε̇ = Rε, "
                           f"R = {R.tolist()}, for every gain K, and R has "
                           + "; ".join(reasons) + ": the error grows there in every norm"),
            }
    return None


@dataclass(frozen=True, eq=False)
class ObserverDesign:
    """The result of :func:`design_observer`: a certified constant gain, or why there is none.

    Parameters
    ----------
    problem_name : str
        The problem's name.
    status : str
        ``"certified"`` (K, P, γ satisfy the LMIs at both bounds and A + u*B − KC decays at
        ``decay_rate`` > 0), ``"infeasible"`` (a certificate says why not) or ``"failed"`` (the
        solver could not decide; ``message`` says what happened).
    message : str
        One line for the user.
    u_bounds : (float, float)
        (u_min, u_max), where the LMIs are imposed.
    u_target : float
        u*, where the decay rate is certified.
    A, B, C : ndarray
        The system's matrices (copies), for :meth:`verify`.
    K : ndarray or None
        The gain (n × p).
    P : ndarray or None
        The matrix of the non-increasing error norm ‖ε‖_P.
    gamma : float or None
        γ ≥ 0 of P(A + uB − KC) + (·)'P ⪯ −γ C'C.
    decay_rate : float or None
        λ* certified at u* by ``Q``.
    Q : ndarray or None
        The decay certificate at u*: Q M* + M*'Q ⪯ −2λ*Q.
    structural : dict or None
        The structural reason for infeasibility (:func:`unobservable_growth`).
    dual : dict or None
        The dual certificate (Z₁, Z₂, S) of the strict end-point LMI.
    way_out : str
        What to do when no gain exists ("" when certified).
    solve_time_s : float
        Wall time of the design.
    solves : int
        Number of conic programs solved.
    details : dict, optional
        Further facts of the search (free-form, JSON-ready).
    """

    problem_name: str
    status: str
    message: str
    u_bounds: tuple[float, float]
    u_target: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray | None = None
    P: np.ndarray | None = None
    gamma: float | None = None
    decay_rate: float | None = None
    Q: np.ndarray | None = None
    structural: dict[str, Any] | None = None
    dual: dict[str, Any] | None = None
    way_out: str = ""
    solve_time_s: float = 0.0
    solves: int = 0
    details: dict[str, Any] = field(default_factory=dict)

    def error_matrix(self, u: float) -> np.ndarray:
        """M(u) = A + uB − KC of the designed gain.

        Parameters
        ----------
        u : float
            The input value.

        Returns
        -------
        ndarray
            The (n, n) error matrix.

        Raises
        ------
        ValueError
            If the design has no gain.
        """
        if self.K is None:
            raise ValueError(f"the observer design of {self.problem_name!r} has no gain ({self.status})")
        return self.A + float(u) * self.B - self.K @ self.C

    def verify(self, tol: float = 1e-7) -> dict[str, Any]:
        """Re-check the result from its public fields, outside the solver.

        For ``"certified"``: P ≻ 0 and γ ≥ 0; λ_max(P Mᵢ + Mᵢ'P + γC'C) ≤ tol·‖P‖ at both bounds
        (numpy eigenvalues); M* Hurwitz by numpy eigenvalues *and* exactly (Routh–Hurwitz on the
        rationalized M*); the rate Q certifies ≥ ``decay_rate`` − tol.  For ``"infeasible"``: the
        structural reason recomputed exactly (:func:`unobservable_growth`), and the dual:
        Zᵢ ⪰ 0, C(Z₁ + Z₂) = 0, tr(Z₁ + Z₂) = 1, S ⪰ −tol (numpy).

        Parameters
        ----------
        tol : float, optional
            Numerical tolerance (relative to ‖P‖ for the LMIs).

        Returns
        -------
        dict
            ``verified`` (bool), ``margins`` and ``message``; for an infeasible design also
            ``dual_verified`` and ``structural_verified``.
        """
        if self.status == "certified":
            assert self.K is not None and self.P is not None and self.Q is not None
            P = _sym(self.P)
            ok_p = float(np.min(np.linalg.eigvalsh(P))) > 0 and (self.gamma or 0.0) >= 0
            scale = max(1.0, float(np.max(np.abs(P))))
            CC = self.C.T @ self.C
            lmi = [float(np.max(np.linalg.eigvalsh(_sym(P @ self.error_matrix(u) + self.error_matrix(u).T @ P
                                                         + (self.gamma or 0.0) * CC))))
                   for u in self.u_bounds]
            Ms = self.error_matrix(self.u_target)
            abscissa = float(np.max(np.linalg.eigvals(Ms).real))
            exact = _hurwitz_exact(sp.Matrix([[_rational(v) for v in row] for row in Ms]))
            rate = certified_decay_rate(self.Q, Ms)
            ok = (ok_p and all(v <= tol * scale for v in lmi) and abscissa < 0 and exact
                  and rate >= (self.decay_rate or 0.0) - tol and rate > 0)
            return {"verified": bool(ok), "lmi_max_eigenvalue": lmi, "spectral_abscissa": abscissa,
                    "hurwitz_exact": bool(exact), "certified_rate": rate,
                    "message": "" if ok else "the designed gain does not re-check"}
        if self.status == "infeasible":
            out: dict[str, Any] = {"verified": False, "dual_verified": False, "structural_verified": False}
            if self.structural is not None:
                again = unobservable_growth(StateAffineSystem(self.A, self.B, np.zeros(self.A.shape[0]),
                                                              self.C, *self.u_bounds))
                out["structural_verified"] = again is not None and again["u"] == self.structural["u"]
            if self.dual is not None:
                Z = [np.asarray(z, float) for z in self.dual["Z"]]
                Ms = [self.A + u * self.B for u in self.u_bounds]
                S = sum(M @ Zi + Zi @ M.T for M, Zi in zip(Ms, Z, strict=True))
                psd = all(float(np.min(np.linalg.eigvalsh(_sym(Zi)))) >= -tol for Zi in Z)
                cz = float(np.max(np.abs(self.C @ sum(Z))))
                tr = float(np.trace(sum(Z)))
                smin = float(np.min(np.linalg.eigvalsh(_sym(S))))
                out["dual_verified"] = bool(psd and cz <= tol and abs(tr - 1) <= tol and smin >= -tol)
                out["dual_margins"] = {"C_Z": cz, "trace": tr, "S_min_eigenvalue": smin}
            out["verified"] = bool(out["structural_verified"] or out["dual_verified"])
            out["message"] = "" if out["verified"] else "no certificate of infeasibility re-checks"
            return out
        return {"verified": False, "message": f"the design {self.status}: {self.message}"}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (matrices as nested lists, None where absent).

        Returns
        -------
        dict
            Keys ``problem``, ``kind``, ``status``, ``message``, ``K``, ``P``, ``gamma``,
            ``decay_rate``, ``Q``, ``u_bounds``, ``u_target``, ``structural``, ``dual``,
            ``dual_verified``, ``way_out``, ``verification``, ``solve_time_s``, ``solves``.
        """
        def _l(a: np.ndarray | None) -> Any:
            return None if a is None else np.asarray(a).tolist()

        ver = self.verify()
        return {
            "problem": self.problem_name, "kind": "constant gain (LMI)", "status": self.status,
            "message": self.message, "K": _l(self.K), "P": _l(self.P), "gamma": self.gamma,
            "decay_rate": self.decay_rate, "Q": _l(self.Q), "u_bounds": list(self.u_bounds),
            "u_target": self.u_target, "structural": self.structural, "dual": self.dual,
            "dual_verified": ver.get("dual_verified"), "way_out": self.way_out,
            "verification": ver, "solve_time_s": self.solve_time_s, "solves": self.solves,
        }


def _solve(prob: Any) -> str:
    cp = _cvxpy()
    try:
        with warnings.catch_warnings():  # "optimal_inaccurate" is a status, re-checked by verify()
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=_SOLVER)
    except cp.error.SolverError as exc:
        return f"solver error: {exc}".splitlines()[0]
    return str(prob.status)


def _decay_certificate(M: np.ndarray, cond: float = 1e4,
                       iters: int = 40) -> tuple[float, np.ndarray | None, int]:
    """Largest λ with Q ≻ 0, QM + M'Q ⪯ −2λQ (bisection, bounded form I ⪯ Q ⪯ cond·I)."""
    cp = _cvxpy()
    n = M.shape[0]
    abscissa = float(np.max(np.linalg.eigvals(M).real))
    if abscissa >= 0:
        return -abscissa, None, 0
    Q = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    lam = cp.Parameter(nonneg=True)
    I = np.eye(n)
    cons = [Q >> I, Q << cond * I, Q @ M + M.T @ Q + 2 * lam * Q << t * I]
    prob = cp.Problem(cp.Minimize(t), cons)
    lo, hi = 0.0, -abscissa
    best: tuple[float, np.ndarray | None] = (0.0, None)
    solves = 0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lam.value = mid
        st = _solve(prob)
        solves += 1
        if st in ("optimal", "optimal_inaccurate") and Q.value is not None:
            Qv = _sym(Q.value)
            r = certified_decay_rate(Qv, M)
            if r > best[0]:
                best = (r, Qv)
            if t.value is not None and t.value <= 0:
                lo = max(mid, r) if r < hi else mid
                continue
        hi = mid
        if hi - lo < 1e-6 * max(1.0, hi):
            break
    return best[0], best[1], solves


def _dual(A: np.ndarray, B: np.ndarray, C: np.ndarray, us: tuple[float, float]) -> dict[str, Any] | None:
    """Z₁, Z₂ ⪰ 0, C(Z₁ + Z₂) = 0 exactly (Zᵢ = N Wᵢ N'), tr = 1, maximizing λ_min(S)."""
    cp = _cvxpy()
    n = A.shape[0]
    Cq = sp.Matrix([[_rational(v) for v in row] for row in C])
    ns = Cq.nullspace()
    if not ns:
        return None
    N = np.array(sp.Matrix.hstack(*ns).tolist(), dtype=float)
    m = N.shape[1]
    W = [cp.Variable((m, m), symmetric=True) for _ in us]
    s = cp.Variable()
    Z = [N @ Wi @ N.T for Wi in W]
    S = sum((A + u * B) @ Zi + Zi @ (A + u * B).T for u, Zi in zip(us, Z, strict=True))
    cons = [Wi >> 0 for Wi in W] + [cp.trace(sum(Z)) == 1, S - s * np.eye(n) >> 0]
    prob = cp.Problem(cp.Maximize(s), cons)
    st = _solve(prob)
    if st not in ("optimal", "optimal_inaccurate") or W[0].value is None:
        return None
    Zv = [N @ _sym(Wi.value) @ N.T for Wi in W]
    Sv = sum((A + u * B) @ Zi + Zi @ (A + u * B).T for u, Zi in zip(us, Zv, strict=True))
    return {"inputs": list(us), "Z": [z.tolist() for z in Zv], "S": _sym(Sv).tolist(),
            "S_min_eigenvalue": float(np.min(np.linalg.eigvalsh(_sym(Sv)))), "status": st,
            "statement": "Zᵢ ⪰ 0, C(Z₁ + Z₂) = 0, tr(Z₁ + Z₂) = 1, S = Σ(MᵢZᵢ + ZᵢMᵢ') ⪰ 0: no P ≻ 0, "
                         "K make the error norm strictly decrease at both bounds"}


def design_observer(problem: Problem, *, gain_bound: float = 100.0, cond: float = 1e4,
                    bisection_steps: int = 30) -> ObserverDesign:
    """Design a constant observer gain K for ``problem`` by LMI, or certify that none exists.

    Searches P, Y = PK, γ (module docstring) with I ⪯ P ⪯ cond·I and ‖Y‖₂ ≤ gain_bound such that
    P(A + uB − KC) + (·)'P ⪯ −γC'C at u_min and u_max (hence on [u_min, u_max]) and maximizes the
    rate λ of P(A + u*B − KC) + (·)'P ⪯ −2λP; then certifies the decay of M* = A + u*B − KC by its
    own LMI (:func:`certified_decay_rate`).  The paper's drone gain is one point of this set
    (P = I, γ = 2α); this function does not reproduce the paper's family K(α).

    Parameters
    ----------
    problem : Problem
        The problem: system (5), input bounds, target input u*.
    gain_bound : float, optional
        Bound κ on ‖Y‖₂ = ‖PK‖₂ (so ‖K‖₂ ≤ κ since P ⪰ I).
    cond : float, optional
        Bound on the condition number of P (and of Q).
    bisection_steps : int, optional
        Bisection steps on λ.

    Returns
    -------
    ObserverDesign
        ``status`` "certified" with K, P, γ, decay_rate, Q; "infeasible" with the structural
        reason and/or the dual certificate and the way out; or "failed" with the solver's message.

    Raises
    ------
    ValueError
        If ``problem`` is not a Problem or a bound is not a positive finite number.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    for nm, v in (("gain_bound", gain_bound), ("cond", cond)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{nm} must be a positive finite number; got {v!r}")
    if cond <= 1:
        raise ValueError(f"cond must be > 1; got {cond!r}")
    t0 = time.perf_counter()
    s = problem.system
    A, B, C = (np.array(m, float) for m in (s.A, s.B, s.C))
    n, p = s.n, s.p
    us = (s.u_min, s.u_max)
    ustar = problem.u_target
    base = {"problem_name": problem.name, "u_bounds": us, "u_target": ustar, "A": A, "B": B, "C": C}

    structural = unobservable_growth(s)
    if structural is not None:
        dual = _dual(A, B, C, us)
        return ObserverDesign(status="infeasible", message=structural["reason"], structural=structural,
                              dual=dual, way_out=WAY_OUT, solve_time_s=time.perf_counter() - t0,
                              solves=1, **base)

    cp = _cvxpy()
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, p))
    gamma = cp.Variable(nonneg=True)
    g_fix = cp.Parameter(nonneg=True)
    I = np.eye(n)
    CC = C.T @ C

    def F(u: float) -> Any:
        M = A + u * B
        return P @ M + M.T @ P - Y @ C - C.T @ Y.T

    box = [P >> I, P << cond * I, cp.sigma_max(Y) <= gain_bound]
    # (1) the largest output dissipation γ any gain of the bounded set achieves at both bounds
    widest = cp.Problem(cp.Maximize(gamma), box + [F(u) + gamma * CC << 0 for u in us])
    st = _solve(widest)
    solves = 1
    if st not in ("optimal", "optimal_inaccurate") or gamma.value is None:
        if st.startswith("infeasible"):
            dual = _dual(A, B, C, us)
            msg = (f"no constant gain with ‖PK‖ ≤ {gain_bound:g}, cond(P) ≤ {cond:g} makes ‖ε‖_P "
                   f"non-increasing on [{us[0]:g}, {us[1]:g}] (LMI {st})")
            res = ObserverDesign(status="infeasible", message=msg, dual=dual, way_out=WAY_OUT,
                                 solve_time_s=time.perf_counter() - t0, solves=solves + 1, **base)
            if res.verify()["verified"]:
                return res
            # the bounds, not the system, may be the obstacle: no certificate, so no "infeasible"
            smin = None if dual is None else dual["S_min_eigenvalue"]
            return ObserverDesign(
                status="failed", dual=dual, solve_time_s=time.perf_counter() - t0, solves=solves + 1,
                message=(msg + f"; the dual of the strict LMI does not certify that no gain exists "
                         f"(λ_min(S) = {smin if smin is None else f'{smin:.3g}'} < 0): raise "
                         "gain_bound or cond"), **base)
        return ObserverDesign(status="failed", message=f"the LMI solver did not decide: {st}",
                              solve_time_s=time.perf_counter() - t0, solves=solves, **base)
    g_max = float(gamma.value)
    # (2) the one-parameter family: for each γ = g the smallest gain ‖PK‖ with the end-point LMIs;
    # the decay of A + u*B − K(g)C is maximized over g (grid, then golden section), and the best
    # K is given its own decay certificate at u*
    family = cp.Problem(cp.Minimize(cp.sigma_max(Y) + 1e-6 * cp.trace(P)),
                        box + [F(u) + g_fix * CC << 0 for u in us])
    cache: dict[float, tuple[float, np.ndarray, np.ndarray]] = {}

    def member(g: float) -> tuple[float, np.ndarray, np.ndarray] | None:
        nonlocal solves
        g = float(g)
        if g in cache:
            return cache[g]
        g_fix.value = g
        st_ = _solve(family)
        solves += 1
        if st_ not in ("optimal", "optimal_inaccurate") or P.value is None:
            return None
        Pv_ = _sym(P.value)
        Kv_ = np.linalg.solve(Pv_, Y.value)
        ab = float(np.max(np.linalg.eigvals(A + ustar * B - Kv_ @ C).real))
        cache[g] = (ab, Pv_, Kv_)
        return cache[g]

    grid = [0.0] + list(g_max * np.logspace(-4, 0, 13) * (1 - 1e-6)) if g_max > 0 else [0.0]
    scored = [(m[0], g) for g in grid if (m := member(g)) is not None]
    if scored:
        _, g_best = min(scored)
        i = grid.index(g_best)
        lo_g, hi_g = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        phi = (math.sqrt(5) - 1) / 2
        for _ in range(12 if hi_g > lo_g else 0):
            g1, g2 = hi_g - phi * (hi_g - lo_g), lo_g + phi * (hi_g - lo_g)
            m1, m2 = member(g1), member(g2)
            if m1 is None or m2 is None:
                break
            if m1[0] <= m2[0]:
                hi_g = g2
            else:
                lo_g = g1
    best_g = min(cache, key=lambda g: cache[g][0]) if cache else None
    if best_g is None or cache[best_g][0] >= 0:
        at_target = unobservable_growth(s, inputs=[ustar], strict=False)
        if at_target is not None:
            return ObserverDesign(status="infeasible", message=at_target["reason"] + " at u*",
                                  structural=at_target, way_out=WAY_OUT,
                                  solve_time_s=time.perf_counter() - t0, solves=solves, **base)
        return ObserverDesign(
            status="failed", solve_time_s=time.perf_counter() - t0, solves=solves,
            message=(f"the gains with a non-increasing error norm on [{us[0]:g}, {us[1]:g}] that were "
                     f"tried leave A + u*B − KC without decay at u* = {ustar:g} (best spectral "
                     f"abscissa {cache[best_g][0]:.3g})" if best_g is not None else
                     "no member of the gain family could be computed"), **base)
    ab, Pv, Kv = cache[best_g]
    gv = float(best_g)
    rate, Qv, n_dec = _decay_certificate(A + ustar * B - Kv @ C, cond=cond)
    solves += n_dec
    design = ObserverDesign(status="certified", message="", K=Kv, P=Pv, gamma=max(gv, 0.0),
                            decay_rate=rate, Q=Qv, solve_time_s=time.perf_counter() - t0,
                            solves=solves, **base)
    ver = design.verify()
    if not ver["verified"]:
        return ObserverDesign(status="failed", K=Kv, P=Pv, gamma=gv, decay_rate=rate, Q=Qv,
                              message=("the solver's gain does not re-check outside the solver: "
                                       f"LMI λ_max {ver['lmi_max_eigenvalue']}, spectral abscissa "
                                       f"{ver['spectral_abscissa']:.3g}, rate {ver['certified_rate']:.3g}"),
                              solve_time_s=time.perf_counter() - t0, solves=solves, **base)
    return ObserverDesign(status="certified",
                          message=(f"K = {np.round(Kv.ravel(), 6).tolist()}: ‖ε‖_P non-increasing on "
                                   f"[{us[0]:g}, {us[1]:g}] (γ = {gv:.3g}), A + u*B − KC decays at "
                                   f"rate {rate:.6g} at u* = {ustar:g}"),
                          K=Kv, P=Pv, gamma=max(gv, 0.0), decay_rate=rate, Q=Qv,
                          solve_time_s=time.perf_counter() - t0, solves=solves, **base)
