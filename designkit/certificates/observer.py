"""Observer-error certificates for the error dynamics ε̇ = (A + uB − KC) ε of (8).

* :func:`paper_observer_certificate` — the paper's certificate: with K = (αI + A')C'
  (K' = (α, 2, 0) for the drone), the symmetric part of M(u) = A + uB − KC is exactly −α C'C
  (= −α e₁₁) for every u, so V = ‖ε‖² satisfies ½ d/dt ‖ε‖² = −α ε₁², identity (10).  Checked
  exactly with sympy for a symbolic α > 0 and a symbolic u.
* :func:`decay_rate_lmi` — the largest λ such that one P ≻ 0 satisfies
  M(u)'P + P M(u) ⪯ −2λP for every u of a finite input set, by bisection on the bounded,
  always-feasible program

      minimize t   s.t.   I ⪯ P ⪯ cI,   M(uᵢ)'P + P M(uᵢ) + 2λP ⪯ tI,

  deciding λ by the sign of t; a returned P is accepted only for the rate it certifies,
  −½ λ_max(P^{−½}(M'P + PM)P^{−½}).
* :func:`polytope_dual_certificate` — the strict common-P program on the vertices
  {−u_max, u_max} is infeasible; the theorem of alternatives gives Zᵢ ⪰ 0 with Σ tr Zᵢ = 1 and
  S = Σᵢ (M(uᵢ)Zᵢ + ZᵢM(uᵢ)') ⪰ 0.  Indeed, if P ≻ 0 had M'ᵢP + PMᵢ ≺ 0 for all i, then
  0 ≤ ⟨P, S⟩ = Σᵢ ⟨M'ᵢP + PMᵢ, Zᵢ⟩ < 0.  The dual is rounded to rationals and checked exactly.
* :func:`synthesize_gain` — K by the change of variables Y = PK maximizing the decay rate at
  u = u_max under a gain bound ‖K‖₂ ≤ κ (enforced by ‖Y‖₂ ≤ κ and P ⪰ I).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from sympy import QQ

from designkit.certificates.base import Verdict, exact_gain
from designkit.certificates.sos import exact_psd, qq_matrix, qq_to_float
from designkit.claims import timed_check
from designkit.limits import check_limit
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.observers.gains import observer_error_matrix
from designkit.systems import StateAffineSystem

__all__ = [
    "ObserverIdentityCertificate",
    "DecayRateCertificate",
    "PolytopeDualCertificate",
    "GainSynthesisResult",
    "paper_observer_certificate",
    "decay_rate_lmi",
    "certified_rate",
    "spectral_rate",
    "polytope_dual_certificate",
    "synthesize_gain",
    "decay_rate_curve",
    "best_alpha",
    "ObserverCertificates",
    "observer_certificates",
]


def _sym_matrix(a: np.ndarray) -> sp.Matrix:
    """Exact rational sympy matrix of a float array (the system matrices are derived exactly)."""
    return sp.Matrix([[sp.nsimplify(float(v), rational=True) for v in row] for row in np.atleast_2d(a)])


# ---------------------------------------------------------------------------------------------
# The paper's certificate, identity (10)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ObserverIdentityCertificate:
    """Sym(A + uB − KC) = −α C'C for all u, with K = (αI + A')C'  (Sections 2.2 and 3.1, (10)).

    ``symmetric_part`` is the exact sympy matrix ½(M + M') in the symbols ``alpha`` and ``u``.

    Attributes
    ----------
    system_name : str
        Name of the system.
    symmetric_part : sympy.Matrix
        ½(M + M'), exact.
    expected : sympy.Matrix
        −α C'C.
    alpha : sympy expression
        α (a symbol or a number).
    u : sympy.Symbol
        The input symbol.
    A : sympy.Matrix
        A, exact.
    B : sympy.Matrix
        B, exact.
    C : sympy.Matrix
        C, exact.
    """

    system_name: str
    symmetric_part: sp.Matrix
    expected: sp.Matrix
    alpha: sp.Expr
    u: sp.Symbol
    A: sp.Matrix
    B: sp.Matrix
    C: sp.Matrix

    def verify(self) -> Verdict:
        """Recompute ½(M + M') − (−α C'C) from A, B, C with sympy and require it to be 0."""
        K = (self.alpha * sp.eye(self.A.shape[0]) + self.A.T) * self.C.T
        M = self.A + self.u * self.B - K * self.C
        diff = sp.simplify((M + M.T) / 2 - self.expected)
        ok = diff == sp.zeros(*diff.shape)
        return Verdict(
            verified=bool(ok),
            margin=math.inf if ok else -1.0,
            method="exact sympy: ½(M + M') − (−α C'C) simplifies to the zero matrix, α, u symbolic",
            message="" if ok else f"residual {diff}",
            details={"symmetric_part": str(self.symmetric_part), "expected": str(self.expected)},
        )

    def to_dict(self) -> dict[str, Any]:
        v = self.verify()
        return {
            "system": self.system_name,
            "alpha": str(self.alpha),
            "symmetric_part": str(self.symmetric_part.tolist()),
            "expected": str(self.expected.tolist()),
            "identity_10": "½ d/dt ‖ε‖² = ε' Sym(M) ε = −α (Cε)²",
            "verified": v.verified,
            "verification": v.to_dict(),
        }


def paper_observer_certificate(system: StateAffineSystem,
                               alpha: float | sp.Expr | None = None) -> ObserverIdentityCertificate:
    """The paper's observer certificate (10) for its gain family K(α) = (αI + A')C'.

    The gain is :meth:`ConstantGainObserver.paper` of ``system`` (K₀ = A'C', K₁ = C'), made
    exact by :func:`designkit.certificates.base.exact_gain`; ``verify()`` re-derives K from A
    and C independently.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    alpha : float or sympy expression, optional
        α; with ``None`` α is a positive symbol.  u is always a real symbol, so the identity is
        proved for every input, including the unobservable u = 0.

    Returns
    -------
    ObserverIdentityCertificate
        ½(M + M') and the expected −α C'C, exact.
    """
    a = sp.Symbol("alpha", positive=True) if alpha is None else sp.nsimplify(alpha, rational=True)
    u = sp.Symbol("u", real=True)
    A, B, C = _sym_matrix(system.A), _sym_matrix(system.B), _sym_matrix(system.C)
    K = exact_gain(ConstantGainObserver.paper(system), a)
    M = A + u * B - K * C
    S = sp.simplify((M + M.T) / 2)
    return ObserverIdentityCertificate(
        system_name=system.name, symmetric_part=S, expected=-a * C.T * C, alpha=a, u=u,
        A=A, B=B, C=C,
    )


# ---------------------------------------------------------------------------------------------
# Decay rate by LMI
# ---------------------------------------------------------------------------------------------


def spectral_rate(M: np.ndarray) -> float:
    """−(spectral abscissa) = −max Re λ(M): the exact decay rate of ε̇ = Mε (numpy eigenvalues).

    Parameters
    ----------
    M : (n, n) array_like
        The matrix.

    Returns
    -------
    float
        −max Re λ(M).
    """
    return float(-np.max(np.linalg.eigvals(np.asarray(M, float)).real))


def certified_rate(P: np.ndarray, Ms: list[np.ndarray]) -> float:
    """The decay rate a given P certifies: min over i of −½ λ_max(P^{−½}(Mᵢ'P + PMᵢ)P^{−½}).

    Uses a Cholesky factor P = LL' (congruent to the symmetric square root); −inf if P is not
    positive definite.

    Parameters
    ----------
    P : (n, n) array_like
        The candidate P (symmetrized).
    Ms : list of (n, n) ndarray
        The matrices Mᵢ = A + uᵢB − KC.

    Returns
    -------
    float
        The certified rate λ (−inf when P is not positive definite).
    """
    P = np.asarray(P, float)
    P = 0.5 * (P + P.T)
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return -math.inf
    Li = np.linalg.inv(L)
    rates = []
    for M in Ms:
        W = M.T @ P + P @ M
        W = Li @ W @ Li.T
        rates.append(-0.5 * float(np.max(np.linalg.eigvalsh(0.5 * (W + W.T)))))
    return min(rates)


@dataclass(frozen=True, eq=False)
class DecayRateCertificate:
    """A common P ≻ 0 with M(uᵢ)'P + PM(uᵢ) ⪯ −2λP for all inputs uᵢ: ‖ε‖_P decays at rate λ.

    ``decay_rate`` is the rate P certifies (computed from P, not taken from the solver);
    ``upper_bound`` = minᵢ −max Re λ(M(uᵢ)) bounds every common-P rate from above.

    Attributes
    ----------
    inputs : tuple of float
        The inputs uᵢ.
    K : ndarray
        The gain.
    P : ndarray or None
        The common P.
    decay_rate : float
        The rate P certifies.
    upper_bound : float
        minᵢ −max Re λ(M(uᵢ)).
    spectral_rates : tuple of float
        Per-input spectral rates.
    status : str
        Solver outcome.
    message : str
        Summary.
    solve_time_s : float
        Wall time.
    n_solves : int
        Number of SDP solves.
    cond_bound : float
        The bound c on cond(P).
    solver_log : dict
        Solver outcome counts.
    Ms : tuple of ndarray
        The matrices M(uᵢ) the solver saw (not trusted by :meth:`verify`).
    system : StateAffineSystem or None
        The system (5): :meth:`verify` recomputes M(uᵢ) = A + uᵢB − KC from it and the public
        fields K, inputs (None only for certificates built by hand without it).
    """

    inputs: tuple[float, ...]
    K: np.ndarray
    P: np.ndarray | None
    decay_rate: float
    upper_bound: float
    spectral_rates: tuple[float, ...]
    status: str
    message: str
    solve_time_s: float
    n_solves: int
    cond_bound: float
    solver_log: dict[str, int] = field(default_factory=dict)
    Ms: tuple[np.ndarray, ...] = ()
    system: StateAffineSystem | None = None

    def verify(self) -> Verdict:
        """Re-derive the rate from P and the public fields, independent of the SDP.

        M(uᵢ) = A + uᵢB − KC is recomputed from the system and the public K, uᵢ (the stored Ms must
        equal it), the rate P certifies is recomputed (Cholesky, numpy eigenvalues) and must reach
        ``decay_rate``, the spectral rates and ``upper_bound`` are recomputed, and a run whose every
        SDP solve failed (status ``solver_error``) is not verified.

        Returns
        -------
        Verdict
            The certified rate as margin.
        """
        method = "Cholesky of P and eigenvalues of L⁻¹(M'P + PM)L⁻ᵀ (numpy), per input"
        if self.P is None:
            return Verdict(False, None, "no P", self.message)
        if self.status in ("solver_error", "failed"):
            return Verdict(False, None, method, f"status {self.status}: {self.message}")
        if self.system is not None:
            s = self.system
            try:
                K = np.asarray(self.K, float).reshape(s.n, s.p)
                Ms = [observer_error_matrix(s, K, float(u)) for u in self.inputs]
            except (TypeError, ValueError) as exc:
                return Verdict(False, None, method, f"K or the inputs do not fit the system: {exc}")
        else:
            Ms = list(self.Ms)
        if not Ms:
            return Verdict(False, None, method, "no inputs")
        if self.Ms and (len(self.Ms) != len(Ms) or any(
                np.shape(a) != np.shape(b) or not np.allclose(a, b, rtol=1e-12, atol=1e-12)
                for a, b in zip(self.Ms, Ms, strict=False))):
            return Verdict(False, None, method, "the stored M(uᵢ) are not A + uᵢB − KC")
        P = np.asarray(self.P, float)
        if P.shape != Ms[0].shape:
            return Verdict(False, None, method, f"P has shape {P.shape}, not {Ms[0].shape}")
        rate = certified_rate(P, Ms)
        spec = [spectral_rate(M) for M in Ms]
        tol = 1e-9 * max(1.0, abs(self.decay_rate))
        ok = math.isfinite(rate) and rate >= self.decay_rate - tol
        msg = "" if ok else f"P certifies only {rate:.6g} < claimed {self.decay_rate:.6g}"
        if ok and (len(self.spectral_rates) != len(spec)
                   or not np.allclose(self.spectral_rates, spec, rtol=1e-9, atol=1e-12)
                   or not math.isclose(self.upper_bound, min(spec), rel_tol=1e-9, abs_tol=1e-12)):
            ok, msg = False, (f"reported spectral rates {list(self.spectral_rates)} / bound "
                              f"{self.upper_bound} are not those of M(uᵢ): {spec}")
        gap = min(spec) - rate
        return Verdict(
            verified=bool(ok),
            margin=rate,
            method=method,
            message=msg,
            details={"certified_rate": rate, "gap_to_spectral_bound": gap,
                     "cond_P": float(np.linalg.cond(P)) if math.isfinite(rate) else math.inf},
        )

    def to_dict(self) -> dict[str, Any]:
        v = self.verify()
        return {
            "inputs": list(self.inputs),
            "K": self.K.ravel().tolist(),
            "decay_rate": self.decay_rate,
            "upper_bound": self.upper_bound,
            "spectral_rates": list(self.spectral_rates),
            "P": None if self.P is None else self.P.tolist(),
            "status": self.status,
            "message": self.message,
            "solve_time_s": self.solve_time_s,
            "n_solves": self.n_solves,
            "cond_bound": self.cond_bound,
            "solver_log": dict(self.solver_log),
            "verified": v.verified,
            "verification": v.to_dict(),
        }


class _BoundedRateProgram:
    """minimize t s.t. I ⪯ P ⪯ cI, Mᵢ'P + PMᵢ + 2λP ⪯ tI, with λ a cvxpy parameter (DPP)."""

    def __init__(self, Ms: list[np.ndarray], cond_bound: float) -> None:
        import cvxpy as cp

        n = Ms[0].shape[0]
        self.P = cp.Variable((n, n), symmetric=True)
        self.t = cp.Variable()
        self.lam = cp.Parameter()
        eye = np.eye(n)
        cons = [self.P >> eye, self.P << cond_bound * eye]
        for M in Ms:
            cons.append(M.T @ self.P + self.P @ M + 2 * self.lam * self.P << self.t * eye)
        self.problem = cp.Problem(cp.Minimize(self.t), cons)

    def solve(self, lam: float, log: dict[str, int]) -> tuple[float | None, np.ndarray | None]:
        """(t, P) at λ = ``lam``: Clarabel, SCS if Clarabel errors or returns no point.

        An "optimal_inaccurate" answer is kept: its t decides the bisection step and its P is
        judged only by the rate it certifies (:func:`certified_rate`).

        Parameters
        ----------
        lam : float
            The rate λ tested.
        log : dict of str to int
            Solver outcome counts, updated in place.

        Returns
        -------
        (float or None, ndarray or None)
            t and P, or (None, None) when no solver returned a point.
        """
        import warnings

        self.lam.value = float(lam)
        for solver in ("CLARABEL", "SCS"):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.problem.solve(solver=solver)
            except Exception:  # noqa: BLE001 - a solver error is recorded, then the fallback runs
                log[f"{solver}:error"] = log.get(f"{solver}:error", 0) + 1
                continue
            st = self.problem.status
            log[f"{solver}:{st}"] = log.get(f"{solver}:{st}", 0) + 1
            if st in ("optimal", "optimal_inaccurate") and self.P.value is not None:
                return float(self.t.value), np.array(self.P.value)
        return None, None


def decay_rate_lmi(system: StateAffineSystem, K: np.ndarray, inputs: list[float] | tuple[float, ...],
                   *, cond_bound: float = 1e4, rel_tol: float = 1e-9,
                   max_iter: int = 60) -> DecayRateCertificate:
    """Largest common-P decay rate λ of ε̇ = M(u)ε over the finite input set ``inputs``.

    λ* = sup { λ : ∃ P ≻ 0, M(uᵢ)'P + P M(uᵢ) ⪯ −2λP ∀i } (the rate of ‖ε‖_P, a Lyapunov rate of
    the error dynamics of (8) under any switching among the uᵢ).  Bisection between the rate of
    P = I and the spectral bound minᵢ −max Re λ(M(uᵢ)); each step solves the bounded program of
    the module docstring (cond(P) ≤ ``cond_bound``), and the certified rate of every returned P
    is computed; the best one is returned.  Never raises on solver trouble: the status says.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    K : (n, p) array_like
        The gain (e.g. ``ConstantGainObserver.paper(system).at(alpha)``).
    inputs : sequence of float
        The frozen inputs uᵢ (each checked against the input bounds).
    cond_bound : float, optional
        c: the bound I ⪯ P ⪯ cI.
    rel_tol : float, optional
        Relative tolerance of the bisection on λ.
    max_iter : int, optional
        Maximum number of bisection steps.

    Returns
    -------
    DecayRateCertificate
        The best P found, the rate it certifies and the spectral upper bound.
    """
    t0 = time.perf_counter()
    if isinstance(cond_bound, bool) or not isinstance(cond_bound, int | float) or not (
            math.isfinite(cond_bound) and cond_bound > 1):
        raise ValueError(f"cond_bound must be a finite number > 1 (I ⪯ P ⪯ cI); got {cond_bound!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 0:
        raise ValueError(f"max_iter must be an integer ≥ 0; got {max_iter!r}")
    if isinstance(rel_tol, bool) or not isinstance(rel_tol, int | float) or not (
            math.isfinite(rel_tol) and rel_tol > 0):
        raise ValueError(f"rel_tol must be a finite number > 0; got {rel_tol!r}")
    us = tuple(float(system.check_input(u)) for u in inputs)
    if not us:
        raise ValueError("inputs must name at least one input u")
    K = np.asarray(K, float).reshape(system.n, system.p)
    check_limit("max_dimension", system.n, "the state dimension n of the decay-rate LMI")
    check_limit("max_sdp_size", system.n * (len(us) + 2),
                "the PSD block size n·(inputs + 2) of the decay-rate LMI")
    Ms = [observer_error_matrix(system, K, u) for u in us]
    spec = tuple(spectral_rate(M) for M in Ms)
    hi = min(spec)
    P_best = np.eye(system.n)
    lo = certified_rate(P_best, Ms)
    log: dict[str, int] = {}
    n_solves = 0
    status, message = "optimal", ""
    if hi - lo > rel_tol * max(1.0, abs(hi)):
        try:
            prog = _BoundedRateProgram(Ms, cond_bound)
        except Exception as exc:  # noqa: BLE001
            return DecayRateCertificate(us, K, P_best, lo, hi, spec, "solver_error",
                                        f"could not build the LMI: {exc}", time.perf_counter() - t0,
                                        0, cond_bound, log, tuple(Ms), system)
        b_lo, b_hi = lo, hi
        failures = 0
        for _ in range(max_iter):
            if b_hi - b_lo <= rel_tol * max(1.0, abs(b_hi)):
                break
            mid = 0.5 * (b_lo + b_hi)
            t, P = prog.solve(mid, log)
            n_solves += 1
            if P is None:
                failures += 1
                b_hi = mid  # undecided: shrink conservatively; only P's own rate is claimed
                continue
            rate = certified_rate(P, Ms)
            if rate > lo:
                lo, P_best = rate, P
            if t is not None and t < 0:
                b_lo = max(mid, min(rate, b_hi)) if rate > mid else mid
            else:
                b_hi = mid
        if failures and failures == n_solves:
            status = "solver_error"
            message = (f"every one of the {n_solves} SDP solves failed (Clarabel and SCS): no LMI result; "
                       f"P = I certifies only {lo:.6g}")
        elif failures:
            status = "optimal_inaccurate"
            message = f"{failures} undecided bisection steps (both Clarabel and SCS failed)"
    gap = hi - lo
    if not message:
        message = (f"certified rate {lo:.9g}; spectral upper bound {hi:.9g}; gap {gap:.2e}")
    return DecayRateCertificate(
        inputs=us, K=K, P=P_best, decay_rate=lo, upper_bound=hi, spectral_rates=spec,
        status=status, message=message, solve_time_s=time.perf_counter() - t0, n_solves=n_solves,
        cond_bound=cond_bound, solver_log=log, Ms=tuple(Ms), system=system,
    )


# ---------------------------------------------------------------------------------------------
# Polytope infeasibility: the singular input as an LMI fact
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PolytopeDualCertificate:
    """Theorem-of-alternatives certificate that no P ≻ 0 has Mᵢ'P + PMᵢ ≺ 0 for all i.

    Zᵢ ⪰ 0 (exact rationals), Σᵢ tr Zᵢ = 1, S = Σᵢ (MᵢZᵢ + ZᵢMᵢ') ⪰ 0.  For any P ≻ 0 with
    Mᵢ'P + PMᵢ ⪯ −2λP this gives 0 ≤ ⟨P, S⟩ ≤ −2λ Σ ⟨P, Zᵢ⟩, so λ ≤ 0: no common quadratic
    decay on the polytope.

    Attributes
    ----------
    inputs : tuple of float
        The vertices uᵢ.
    K : ndarray
        The gain.
    Z : tuple of rational matrices or None
        The dual Zᵢ (exact).
    status : str
        ``infeasible``, ``feasible``, ``not_strict`` or ``solver_error``.
    message : str
        Summary.
    solve_time_s : float
        Wall time.
    Ms : tuple of ndarray
        The matrices M(uᵢ).
    primal_feasible : bool
        Whether a common P with strict decrease was found instead.
    """

    inputs: tuple[float, ...]
    K: np.ndarray
    Z: tuple[list[list[Any]], ...] | None
    status: str
    message: str
    solve_time_s: float
    Ms: tuple[np.ndarray, ...] = ()
    primal_feasible: bool = False

    def verify(self) -> Verdict:
        """Exact check over ℚ: each Zᵢ ⪰ 0 (LDLᵀ), Σ tr Zᵢ = 1, S ⪰ 0; plus numpy eigenvalues."""
        if self.Z is None:
            return Verdict(False, None, "no dual certificate", self.message)
        Mq = [qq_matrix(M) for M in self.Ms]
        n = len(Mq[0])
        trace = sum(sum(Z[i][i] for i in range(n)) for Z in self.Z)
        S = [[sum(((sum(Mi[a][k] * Zi[k][b] for k in range(n)) + sum(Zi[a][k] * Mi[b][k] for k in range(n)))
                   for Mi, Zi in zip(Mq, self.Z, strict=True)), start=QQ(0)) for b in range(n)]
             for a in range(n)]
        z_checks = [exact_psd(Z) for Z in self.Z]
        s_check = exact_psd(S)
        Sf = np.array([[qq_to_float(v) for v in row] for row in S])
        eig_S = np.linalg.eigvalsh(Sf)
        eig_Z = [np.linalg.eigvalsh(np.array([[qq_to_float(v) for v in row] for row in Z])).tolist()
                 for Z in self.Z]
        ok = all(c.psd for c in z_checks) and s_check.psd and trace == 1
        reason = ""
        if not ok:
            bad = [c.reason for c in z_checks if not c.psd]
            reason = "; ".join(bad + ([f"S: {s_check.reason}"] if not s_check.psd else [])
                               + ([f"Σ tr Zᵢ = {trace}"] if trace != 1 else []))
        return Verdict(
            verified=bool(ok),
            margin=float(min(eig_S)) if ok else -1.0,
            method="exact rational LDLᵀ of Zᵢ and S = Σ(MᵢZᵢ + ZᵢMᵢ'), exact trace; numpy eigenvalues",
            message=reason,
            details={"eig_S": eig_S.tolist(), "eig_Z": eig_Z, "trace_sum": str(trace),
                     "S": [[str(v) for v in row] for row in S]},
        )

    def to_dict(self) -> dict[str, Any]:
        v = self.verify()
        return {
            "inputs": list(self.inputs),
            "feasible": self.primal_feasible,
            "status": self.status,
            "message": self.message,
            "Z": None if self.Z is None else [[[str(x) for x in row] for row in Z] for Z in self.Z],
            "dual_verified": v.verified,
            "verification": v.to_dict(),
            "solve_time_s": self.solve_time_s,
        }


def polytope_dual_certificate(system: StateAffineSystem, K: np.ndarray,
                              inputs: list[float] | tuple[float, ...] | None = None
                              ) -> PolytopeDualCertificate:
    """Prove that no common P ≻ 0 gives strict decrease at all ``inputs`` (default ±u_max).

    Solves max s s.t. Zᵢ ⪰ 0, Σ tr Zᵢ = 1, Σ(MᵢZᵢ + ZᵢMᵢ') ⪰ sI with Clarabel (SCS fallback);
    s ≥ 0 means the strict primal is infeasible.  The numerical Zᵢ are rounded to rationals of
    growing denominator until the exact check of :meth:`PolytopeDualCertificate.verify` passes.
    If s < 0 the primal is (numerically) feasible and no dual certificate exists.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    K : (n, p) array_like
        The gain.
    inputs : sequence of float, optional
        The polytope's vertices (default (u_min, u_max)).

    Returns
    -------
    PolytopeDualCertificate
        Status ``"infeasible"`` with an exactly verified rational dual, ``"feasible"`` when a common
        P exists, or ``"not_strict"`` / ``"solver_error"`` with the reason.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    us = tuple(float(system.check_input(u)) for u in
               (inputs if inputs is not None else (system.u_min, system.u_max)))
    K = np.asarray(K, float).reshape(system.n, system.p)
    check_limit("max_dimension", system.n, "the state dimension n of the polytope dual SDP")
    check_limit("max_sdp_size", system.n * (len(us) + 1),
                "the PSD block size n·(inputs + 1) of the polytope dual")
    Ms = tuple(observer_error_matrix(system, K, u) for u in us)
    n = system.n
    Z = [cp.Variable((n, n), symmetric=True) for _ in Ms]
    s = cp.Variable()
    S = sum(M @ Zi + Zi @ M.T for M, Zi in zip(Ms, Z, strict=True))
    cons = [Zi >> 0 for Zi in Z] + [S >> s * np.eye(n), sum(cp.trace(Zi) for Zi in Z) == 1, s <= 1]
    prob = cp.Problem(cp.Maximize(s), cons)
    status, msg = "solver_error", ""
    for solver in ("CLARABEL", "SCS"):
        try:
            prob.solve(solver=solver)
        except Exception as exc:  # noqa: BLE001
            msg += f"{solver} failed: {exc}; "
            continue
        status = str(prob.status)
        if status in ("optimal", "optimal_inaccurate"):
            break
    if status not in ("optimal", "optimal_inaccurate") or s.value is None:
        return PolytopeDualCertificate(us, K, None, "solver_error", msg or status,
                                       time.perf_counter() - t0, Ms)
    if s.value < -1e-6:
        return PolytopeDualCertificate(
            us, K, None, "primal_feasible",
            f"max s = {float(s.value):.3e} < 0: a common P with strict decrease exists",
            time.perf_counter() - t0, Ms, primal_feasible=True)
    Zn = [np.array(Zi.value) for Zi in Z]
    last_reason = ""
    for den in (10, 100, 1000, 10**4, 10**6, 10**8):
        Zq = [qq_matrix(Zi, max_den=den, symmetrize=True) for Zi in Zn]
        tr = sum(sum(Zk[i][i] for i in range(n)) for Zk in Zq)
        if tr == 0:
            continue
        Zq = [[[v / tr for v in row] for row in Zk] for Zk in Zq]
        cert = PolytopeDualCertificate(us, K, tuple(Zq), "infeasible",
                                       f"strict common-P program infeasible (max s = {float(s.value):.2e}); "
                                       f"dual rounded with denominators ≤ {den}",
                                       time.perf_counter() - t0, Ms)
        v = cert.verify()
        if v.verified:
            return cert
        last_reason = v.message
    return PolytopeDualCertificate(us, K, tuple(qq_matrix(Zi) for Zi in Zn), "not_strict",
                                   f"dual found numerically (max s = {float(s.value):.2e}) but no rational "
                                   f"rounding verified exactly: {last_reason}",
                                   time.perf_counter() - t0, Ms)


# ---------------------------------------------------------------------------------------------
# Gain synthesis with Y = PK
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GainSynthesisResult:
    """K = P⁻¹Y maximizing the common-P decay rate at ``u`` under ‖K‖₂ ≤ ``gain_bound``.

    Attributes
    ----------
    u : float
        The input of the design.
    gain_bound : float
        κ.
    K : ndarray or None
        The gain.
    certificate : DecayRateCertificate or None
        Its independent rate certificate.
    status : str
        Outcome.
    message : str
        Summary.
    solve_time_s : float
        Wall time.
    paper : dict
        The paper's best gain for comparison.
    """

    u: float
    gain_bound: float
    K: np.ndarray | None
    certificate: DecayRateCertificate | None
    status: str
    message: str
    solve_time_s: float
    paper: dict[str, Any] = field(default_factory=dict)

    def verify(self) -> Verdict:
        """Re-certify the synthesized K alone: its decay rate by LMI+eigenvalues, and ‖K‖₂ ≤ κ."""
        if self.K is None or self.certificate is None:
            return Verdict(False, None, "no gain", self.message)
        v = self.certificate.verify()
        norm_ok = float(np.linalg.norm(self.K, 2)) <= self.gain_bound * (1 + 1e-6)
        return Verdict(v.verified and norm_ok, v.margin, v.method + "; spectral norm of K",
                       v.message if v.verified else v.message or "", v.details)

    def to_dict(self) -> dict[str, Any]:
        v = self.verify()
        return {"u": self.u, "gain_bound": self.gain_bound,
                "K": None if self.K is None else self.K.ravel().tolist(),
                "decay_rate": None if self.certificate is None else self.certificate.decay_rate,
                "spectral_rate": None if self.certificate is None else self.certificate.spectral_rates[0],
                "status": self.status, "message": self.message, "solve_time_s": self.solve_time_s,
                "paper": self.paper, "verified": v.verified, "verification": v.to_dict()}


def synthesize_gain(system: StateAffineSystem, u: float | None = None, *,
                    gain_bound: float | None = None, cond_bound: float = 1e4,
                    rel_tol: float = 1e-6, max_iter: int = 40) -> GainSynthesisResult:
    """Gain K maximizing the decay rate at the input u (default u_max), by LMI with Y = PK.

    The error LMI (A + uB − KC)'P + P(A + uB − KC) ⪯ −2λP becomes, with Y = PK,

        (A + uB)'P + P(A + uB) − C'Y' − YC + 2λP ⪯ tI,   I ⪯ P ⪯ cI,   ‖Y‖₂ ≤ κ,

    [[P, Y], [Y', κ²I]] ⪰ 0,

    linear in (P, Y, t) for fixed λ; bisection on λ by the sign of t.  The last LMI is
    K'PK ⪯ κ²I, and with P ⪰ I it gives ‖K‖₂ ≤ κ (a sufficient, conservative bound).
    Without a bound the rate is unbounded (the pair (C, A + uB) is observable at u ≠ 0), so
    κ defaults to the norm of the paper's best gain, K' = (α*, 2, 0) with α* of
    :func:`best_alpha`, for a comparison at equal gain size.  The synthesized K is then
    re-certified on its own by :func:`decay_rate_lmi`.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u : float, optional
        The frozen input (default u_max).
    gain_bound : float, optional
        κ (default the norm of the paper's best gain).
    cond_bound : float, optional
        c: the bound I ⪯ P ⪯ cI.
    rel_tol : float, optional
        Relative tolerance of the bisection on λ.
    max_iter : int, optional
        Maximum number of bisection steps.

    Returns
    -------
    GainSynthesisResult
        K, its re-certified rate and the paper's gain for comparison; a failure is a status.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    check_limit("max_dimension", system.n, "the state dimension n of the gain-synthesis LMI")
    check_limit("max_sdp_size", 2 * system.n + system.p,
                "the PSD block size 2n + p of the gain-synthesis LMI")
    uu = float(system.check_input(system.u_max if u is None else u))
    family = ConstantGainObserver.paper(system)
    a_star, rate_star = best_alpha(system, uu, observer=family)
    K_paper = family.at(a_star)
    kappa = float(np.linalg.norm(K_paper, 2)) if gain_bound is None else float(gain_bound)
    paper = {"alpha_star": a_star, "K": K_paper.ravel().tolist(), "spectral_rate": rate_star,
             "norm_K": float(np.linalg.norm(K_paper, 2))}
    if not (math.isfinite(kappa) and kappa > 0):
        return GainSynthesisResult(uu, kappa, None, None, "failed", "gain bound must be positive",
                                   time.perf_counter() - t0, paper)
    n, p = system.n, system.p
    M0 = system.frozen(uu)
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, p))
    t = cp.Variable()
    lam = cp.Parameter()
    eye = np.eye(n)
    C = system.C
    cons = [P >> eye, P << cond_bound * eye, cp.bmat([[P, Y], [Y.T, kappa**2 * np.eye(p)]]) >> 0,
            M0.T @ P + P @ M0 - C.T @ Y.T - Y @ C + 2 * lam * P << t * eye]
    prob = cp.Problem(cp.Minimize(t), cons)
    lo, hi = 0.0, float(np.linalg.norm(M0, 2) + kappa * np.linalg.norm(C, 2))
    best: tuple[float, np.ndarray] | None = None
    log: dict[str, int] = {}
    for _ in range(max_iter):
        if hi - lo <= rel_tol * max(1.0, hi):
            break
        mid = 0.5 * (lo + hi)
        lam.value = mid
        tv = None
        for solver in ("CLARABEL", "SCS"):
            try:
                prob.solve(solver=solver)
            except Exception:  # noqa: BLE001
                log[f"{solver}:error"] = log.get(f"{solver}:error", 0) + 1
                continue
            log[f"{solver}:{prob.status}"] = log.get(f"{solver}:{prob.status}", 0) + 1
            if prob.status == "optimal":
                tv = float(t.value)
                break
        if tv is not None and tv < 0:
            lo = mid
            best = (mid, np.linalg.solve(P.value, Y.value))
        else:
            hi = mid
    if best is None:
        return GainSynthesisResult(uu, kappa, None, None, "infeasible",
                                   f"no gain with positive rate found ({log})", time.perf_counter() - t0,
                                   paper)
    K = best[1]
    cert = decay_rate_lmi(system, K, [uu], cond_bound=cond_bound)
    paper["lmi_rate"] = decay_rate_lmi(system, K_paper, [uu], cond_bound=cond_bound).decay_rate
    msg = (f"synthesized rate {cert.decay_rate:.6g} (spectral {cert.spectral_rates[0]:.6g}) with "
           f"‖K‖₂ = {np.linalg.norm(K, 2):.4g} ≤ {kappa:.4g}; paper's best α* = {a_star:.6g} gives "
           f"{rate_star:.6g}")
    return GainSynthesisResult(uu, kappa, K, cert, "optimal", msg, time.perf_counter() - t0, paper)


# ---------------------------------------------------------------------------------------------
# λ(α) for the paper's family
# ---------------------------------------------------------------------------------------------


def best_alpha(system: StateAffineSystem, u: float | None = None,
               bounds: tuple[float, float] = (1e-3, 100.0), *,
               observer: ConstantGainObserver | None = None) -> tuple[float, float]:
    """α* maximizing the exact decay rate −max Re λ(A + uB − K(α)C) of a gain family.

    Golden-section search (scipy ``minimize_scalar``, bounded) on the spectral rate, which is
    unimodal in α for the drone, after a coarse log grid of 200 points.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u : float, optional
        The frozen input (default u_max).
    bounds : (float, float), optional
        The α interval searched.
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁ (default the paper's, K' = (α, 2, 0) for the drone).

    Returns
    -------
    (float, float)
        (α*, rate).
    """
    from scipy.optimize import minimize_scalar

    uu = system.u_max if u is None else float(u)
    family = ConstantGainObserver.paper(system) if observer is None else observer

    def _neg(a: float) -> float:
        return -spectral_rate(family.error_matrix(uu, a))

    # coarse log grid first (the rate is a max of branches, non-smooth at its peak)
    grid = np.geomspace(bounds[0], bounds[1], 200)
    vals = np.array([_neg(a) for a in grid])
    i = int(np.argmin(vals))
    lo_b, hi_b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(_neg, bounds=(lo_b, hi_b), method="bounded", options={"xatol": 1e-10})
    return float(res.x), float(-res.fun)


def decay_rate_curve(system: StateAffineSystem, alphas: np.ndarray | list[float], u: float | None = None,
                     *, cond_bound: float = 1e4, rel_tol: float = 1e-7,
                     observer: ConstantGainObserver | None = None) -> dict[str, Any]:
    """λ(α) at input u (default u_max): LMI-certified rate and spectral rate for each α.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    alphas : array_like
        The α values.
    u : float, optional
        The frozen input (default u_max).
    cond_bound : float, optional
        Bound on cond(P) in :func:`decay_rate_lmi`.
    rel_tol : float, optional
        Relative tolerance of the bisection in :func:`decay_rate_lmi`.
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁ (default the paper's).

    Returns
    -------
    dict
        Lists ``alpha``, ``lmi_rate``, ``spectral_rate``, ``status``.
    """
    uu = system.u_max if u is None else float(u)
    family = ConstantGainObserver.paper(system) if observer is None else observer
    out: dict[str, list[Any]] = {"alpha": [], "lmi_rate": [], "spectral_rate": [], "status": []}
    for a in alphas:
        c = decay_rate_lmi(system, family.at(float(a)), [uu], cond_bound=cond_bound,
                           rel_tol=rel_tol)
        out["alpha"].append(float(a))
        out["lmi_rate"].append(c.decay_rate)
        out["spectral_rate"].append(c.spectral_rates[0])
        out["status"].append(c.status)
    return out


# ---------------------------------------------------------------------------------------------
# Claims and the report section
# ---------------------------------------------------------------------------------------------

IDENTITY_STATEMENT = ("With K' = (α, 2, 0), the symmetric part of A + uB − KC is exactly −α e₁₁ for every "
                      "α > 0 and every input u, so ½ d/dt ‖ε‖² = −α ε₁² (identity (10)).")
POLYTOPE_STATEMENT = ("No P ≻ 0 gives (A + uB − KC)'P + P(A + uB − KC) ≺ 0 at both u = ±u_max: the "
                      "theorem-of-alternatives dual Zᵢ ⪰ 0, Σ tr Zᵢ = 1, Σ(MᵢZᵢ + ZᵢMᵢ') ⪰ 0 exists "
                      "(the unobservable input u = 0 lies in the polytope).")


def claim_observer_identity(system: StateAffineSystem) -> Any:
    """ClaimResult: identity (10), exact, α and u symbolic; compared with an independent −α e₁₁.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).

    Returns
    -------
    ClaimResult
        The claim ``observer_identity_10``.
    """

    def body() -> tuple[bool, dict[str, Any], float | None]:
        cert = paper_observer_certificate(system)
        v = cert.verify()
        a = cert.alpha
        e11 = sp.zeros(system.n, system.n)
        e11[0, 0] = 1
        matches_paper = sp.simplify(cert.symmetric_part + a * e11) == sp.zeros(system.n, system.n)
        K = exact_gain(ConstantGainObserver.paper(system), a)
        return (v.verified and bool(matches_paper),
                {"symmetric_part": str(cert.symmetric_part.tolist()), "K'": str(K.T.tolist()),
                 "equals_minus_alpha_e11": bool(matches_paper), "verdict": v.to_dict()},
                math.inf if v.verified and matches_paper else -1.0)

    return timed_check("observer_identity_10", IDENTITY_STATEMENT,
                       "exact sympy: ½(M + M') with α > 0 and u symbolic, compared with −α e₁₁",
                       "3.1, eq. (10)", body)


def claim_polytope_singular(system: StateAffineSystem,
                            alphas: tuple[float, ...] = (0.5, 1.0, 3.0, 30.0)) -> Any:
    """ClaimResult: the ±u_max common-P program is infeasible for each α, by an exact dual.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    alphas : tuple of float, optional
        The α of the paper's family K' = (α, 2, 0) to check.

    Returns
    -------
    ClaimResult
        The claim ``observer_polytope_singular``.
    """
    family = ConstantGainObserver.paper(system)

    def body() -> tuple[bool, dict[str, Any], float | None]:
        ev: dict[str, Any] = {}
        ok = True
        for a in alphas:
            c = polytope_dual_certificate(system, family.at(a))
            v = c.verify()
            ev[f"alpha={a:g}"] = {"status": c.status, "dual_verified": v.verified,
                                  "Z": c.to_dict()["Z"], "eig_S": v.details.get("eig_S")}
            ok = ok and v.verified and not c.primal_feasible
        return ok, ev, 0.0 if ok else -1.0

    return timed_check("observer_polytope_singular", POLYTOPE_STATEMENT,
                       "cvxpy+Clarabel dual SDP, rounded to rationals, exact LDLᵀ and trace over ℚ",
                       "2.1 (u = 0 unobservable), 3.2", body)


@dataclass(frozen=True, eq=False)
class ObserverCertificates:
    """The three observer-error certificates of Sections 2.2 and 3.1 for one gain K, with one verdict.

    Parameters
    ----------
    identity : ObserverIdentityCertificate
        Identity (10) for the paper's family K(α) = (αI + A')C': Sym(A + uB − KC) = −α C'C for
        every u and every α > 0 (exact).
    decay_rate : DecayRateCertificate
        The LMI decay rate of ε̇ = (A + uB − KC)ε at the chosen inputs (common P).
    polytope : PolytopeDualCertificate
        The exact dual certificate that no common quadratic decay exists on u ∈ [−u_max, u_max]
        (the unobservable input u = 0 lies inside).
    """

    identity: ObserverIdentityCertificate
    decay_rate: DecayRateCertificate
    polytope: PolytopeDualCertificate

    def verify(self) -> Verdict:
        """The library's verdict on the observer: all three certificates re-verify.

        Returns
        -------
        Verdict
            ``verified`` when identity (10), the decay-rate LMI and the polytope dual each
            re-verify independently of the solver; ``details`` holds the three verdicts.
        """
        vi, vr, vp = self.identity.verify(), self.decay_rate.verify(), self.polytope.verify()
        failed = [name for name, v in (("identity (10)", vi), ("decay rate", vr),
                                       ("polytope dual", vp)) if not v.verified]
        return Verdict(not failed, vr.margin, "identity (10) exact; decay-rate LMI re-checked; "
                       "polytope dual exact over ℚ",
                       "" if not failed else "not re-verified: " + ", ".join(failed),
                       {"identity_10": vi.to_dict(), "decay_rate": vr.to_dict(),
                        "polytope": vp.to_dict()})


def observer_certificates(system: StateAffineSystem, alpha: float,
                          inputs: list[float] | tuple[float, ...]) -> ObserverCertificates:
    """The certificates of the paper's observer K(α) = (αI + A')C' (Section 2.2) at one α.

    Identity (10) for the whole family, and for K(α) the LMI decay rate at ``inputs`` and the
    ±u_max polytope dual.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    alpha : float
        α > 0.
    inputs : list or tuple of float
        The frozen inputs u at which the common-P decay rate is certified.

    Returns
    -------
    ObserverCertificates
        The three certificates; ``.verify()`` is the library's verdict on the observer.

    Raises
    ------
    ValueError
        If α is not positive and finite.
    """
    K = ConstantGainObserver.paper(system).at(alpha)
    return ObserverCertificates(paper_observer_certificate(system), decay_rate_lmi(system, K, list(inputs)),
                                polytope_dual_certificate(system, K))
