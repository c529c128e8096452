"""Observer design for any problem: a gain by LMI (constant, a family K(α), or K(u)), or why none.

For the error ε = ẑ − z of the observer (6), ε̇ = (A + uB − KC) ε, Theorem 2 needs an error that
is non-increasing in some P-norm for *every* admissible input and that decays at the target's
input u*.  With the change of variables Y = PK the conditions

    P ≻ 0,  γ ≥ 0:   P(A + uB) + (A + uB)'P − YC − C'Y' ⪯ −γ C'C   at u = u_min and u = u_max,

are affine in u, so they hold on the whole interval [u_min, u_max] (the paper's (10) is P = I,
γ = 2α).  :func:`design_observer` (cvxpy + Clarabel, I ⪯ P ⪯ cond·I, ‖Y‖₂ ≤ gain_bound) tries:

1. **the strongest constant gain**: one P with P(A + uB) + (·)'P − YC − C'Y' ⪯ −2βP at both
   bounds, β maximized by bisection (a generalized eigenvalue problem, decided by the sign of t
   in the bounded, always-feasible form of /work/shared/notes/certificate-anchors.md).  Then
   ‖ε(t)‖_P ≤ e^{−βt}‖ε(0)‖_P for every admissible input signal, and γ = 0 (or the largest γ of
   that P, K) satisfies the LMI above.  When an input u₀ in the range is singular with an
   unobservable mode on the imaginary axis this is infeasible for every β > 0: on the
   unobservable subspace N at u₀ (C N = 0, (A + u₀B)N = NR) the LMI's form at x = Nv is
   2v'(N'PN)Rv, independent of K, and ≤ −2β v'(N'PN)v would give R the decay rate β (the
   drone's polytope result; the rotor at u = −1);
2. otherwise **the two-stage search**: the largest γ any bounded gain achieves, then along γ the
   smallest ‖PK‖, scored by the spectral abscissa of A + u*B − KC;
3. where no constant gain exists, **a gain affine in the input**, K(u) = K₀ + uK₁ (Y₀ = PK₀,
   Y₁ = PK₁: P(A + uB) + (·)' − (Y₀ + uY₁)C − C'(·)' ⪯ −γC'C stays affine in u), by the same
   two-stage search.

Every gain is given its own decay certificate at u*: the largest λ* with Q ≻ 0,
Q M* + M*'Q ⪯ −2λ*Q, M* = A + u*B − K(u*)C, a returned Q accepted only for the rate it
certifies, −½ λ_max(Q^{−½}(M*'Q + QM*)Q^{−½}).  Next to a constant gain, **the family**
K(α) = K₀ + αK₁ with K₁ = P⁻¹C' is searched: then exactly
P(A + uB − K(α)C) + (·)'P = P(A + uB − K₀C) + (·)'P − 2αC'C, so γ(α) = γ₀ + 2α grows without bound,
and Theorem 2 also needs (K₁)_F = (P⁻¹C')_F = 0 on the feedback coordinates F; when C_F = 0 a P
block-diagonal between F^c and F gives it exactly (:func:`_family_design`).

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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import sympy as sp

from designkit.observability.singular import singular_inputs, symbolic_observability_matrix
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.observers.input_affine import InputAffineObserver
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


def _decimal_rational(v: float) -> sp.Rational:
    """The rational of the shortest decimal form of ``v`` (as the observability matrix uses)."""
    return sp.Integer(int(v)) if float(v).is_integer() else sp.Rational(repr(float(v)))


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
    # the rationals O(u) is built from (the shortest decimal form of each entry), so that
    # ker O(u₀) is exactly invariant under A + u₀B
    A = sp.Matrix([[_decimal_rational(v) for v in row] for row in system.A])
    B = sp.Matrix([[_decimal_rational(v) for v in row] for row in system.B])
    for u0 in candidates:
        N = sp.Matrix.hstack(*O.subs(u, u0).nullspace())
        if N.shape[1] == 0:
            continue
        M0 = A + u0 * B
        R = (N.T * N).inv() * N.T * (M0 * N)
        if sp.simplify(M0 * N - N * R) != sp.zeros(*N.shape):  # not invariant: no exact claim here
            continue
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
                           + "; ".join(reasons) + (": the error grows there in every norm" if strict
                                                   else ": no gain makes the error decay there")),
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
        Further facts of the search (JSON-ready): ``gain_kind`` (``"constant"`` or
        ``"input_affine"``), ``design`` (``"uniform decay"`` when one P decays strictly at both
        bounds, ``"two-stage"`` otherwise), ``uniform_decay_rate`` β (then
        P(A + uB − KC) + (·)'P ⪯ −2βP at both bounds), ``input_affine_reason``.
    feedback_indices : tuple of int, optional
        The problem's feedback coordinates F (for the family's (K₁)_F = 0).
    family : dict or None, optional
        The gain family K(α) = K₀ + αK₁ of Theorem 2 (:func:`_family_design`): ``K0``, ``K1``
        (K₁ = P⁻¹C', (K₁)_F = 0 exactly), ``P``, ``gamma0`` (γ(α) = γ₀ + 2α), ``alpha_default``,
        ``decay_rate_default``, ``Q_default``, ``structure``; None when no family was found.
    family_reason : str, optional
        Why there is no family ("" when there is one).
    input_affine : dict or None, optional
        The gain affine in the input, K(u) = K₀ + uK₁ (``K0``, ``K1``, ``P``, ``gamma``), designed
        when no constant gain exists; ``K`` is then None.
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
    feedback_indices: tuple[int, ...] = ()
    family: dict[str, Any] | None = None
    family_reason: str = ""
    input_affine: dict[str, Any] | None = None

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

    def family_observer(self, system: StateAffineSystem) -> ConstantGainObserver:
        """The designed family K(α) = K₀ + αK₁ as an observer object (name ``"designed family"``).

        Parameters
        ----------
        system : StateAffineSystem
            The system (5) the design is for (its A, B, C must be the design's).

        Returns
        -------
        ConstantGainObserver
            K₀ = ``family["K0"]``, K₁ = ``family["K1"]``.

        Raises
        ------
        ValueError
            If the design has no family (``family_reason`` says why) or ``system`` is another
            system.
        """
        if self.family is None:
            raise ValueError(f"the observer design of {self.problem_name!r} has no gain family: "
                             f"{self.family_reason or self.status}")
        self._check_system(system)
        return ConstantGainObserver(system, self.family["K0"], self.family["K1"], name="designed family")

    def input_affine_observer(self, system: StateAffineSystem) -> InputAffineObserver:
        """The designed gain K(u) = K₀ + uK₁ as an :class:`InputAffineObserver`.

        Parameters
        ----------
        system : StateAffineSystem
            The system (5) the design is for (its A, B, C must be the design's).

        Returns
        -------
        InputAffineObserver
            K₀ = ``input_affine["K0"]``, K₁ = ``input_affine["K1"]``, name ``"designed K(u)"``.

        Raises
        ------
        ValueError
            If the design has no input-affine gain or ``system`` is another system.
        """
        if self.input_affine is None:
            raise ValueError(f"the observer design of {self.problem_name!r} has no input-affine gain "
                             f"({self.status})")
        self._check_system(system)
        return InputAffineObserver(system, self.input_affine["K0"], self.input_affine["K1"],
                                   name="designed K(u)")

    def _check_system(self, system: Any) -> None:
        if not isinstance(system, StateAffineSystem):
            raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
        if not all(np.array_equal(np.asarray(a, float), b)
                   for a, b in ((system.A, self.A), (system.B, self.B), (system.C, self.C))):
            raise ValueError(f"system is not the system the observer of {self.problem_name!r} was "
                             "designed for (A, B, C differ)")

    @property
    def gain_kind(self) -> str:
        """``"constant"``, ``"input_affine"`` or ``"none"`` (no certified gain)."""
        if self.status != "certified":
            return "none"
        return str(self.details.get("gain_kind", "constant"))

    def verify(self, tol: float = 1e-7) -> dict[str, Any]:
        """Re-check the result from its public fields, outside the solver.

        For ``"certified"``: P ≻ 0 and γ ≥ 0; λ_max(P Mᵢ + Mᵢ'P + γC'C) ≤ tol·‖P‖ at both bounds
        (numpy eigenvalues), with Mᵢ = A + uᵢB − KC (or − K(uᵢ)C for a gain affine in u); for a
        uniform-decay design also λ_max(P Mᵢ + Mᵢ'P + 2βP) ≤ tol·‖P‖; M* Hurwitz by numpy
        eigenvalues *and* exactly (Routh–Hurwitz on the rationalized M*); the rate Q certifies
        ≥ ``decay_rate`` − tol.  The family, when there is one (:meth:`verify_family`), must
        re-check too.  For ``"infeasible"``: the structural reason recomputed exactly
        (:func:`unobservable_growth`), and the dual: Zᵢ ⪰ 0, C(Z₁ + Z₂) = 0, tr(Z₁ + Z₂) = 1,
        S ⪰ −tol (numpy).

        Parameters
        ----------
        tol : float, optional
            Numerical tolerance (relative to ‖P‖ for the LMIs).

        Returns
        -------
        dict
            ``verified`` (bool), ``margins`` and ``message``; for a certified design also
            ``family`` (:meth:`verify_family`, None without a family) and, for a gain K(u),
            ``dual_verified`` (the certificate that no constant gain decreases strictly); for an
            infeasible design ``dual_verified`` and ``structural_verified``.
        """
        if self.status == "certified":
            affine = self.gain_kind == "input_affine"
            if affine:
                assert self.input_affine is not None and self.Q is not None
                K0, K1 = (np.asarray(self.input_affine[k], float) for k in ("K0", "K1"))
                P = _sym(np.asarray(self.input_affine["P"], float))
                gamma = float(self.input_affine["gamma"])

                def gain(u: float) -> np.ndarray:
                    return K0 + float(u) * K1
            else:
                assert self.K is not None and self.P is not None and self.Q is not None
                P, gamma, K = _sym(self.P), float(self.gamma or 0.0), self.K

                def gain(u: float) -> np.ndarray:
                    return K
            beta = self.details.get("uniform_decay_rate") if not affine else None
            res = _check_gain(self.A, self.B, self.C, P, gamma, gain, self.u_bounds, self.u_target,
                              self.Q, self.decay_rate, tol, beta=beta)
            fam = self.verify_family(tol) if self.family is not None else None
            ok = res["verified"] and (fam is None or fam["verified"])
            if affine and self.dual is not None:  # the certificate that no *constant* gain exists
                res.update(self._check_dual(tol))
            res.update(verified=bool(ok), family=fam,
                       message="" if ok else ("the designed gain does not re-check"
                                              if not res["verified"] else
                                              f"the gain family does not re-check: {fam['message']}"))
            return res
        if self.status == "infeasible":
            out: dict[str, Any] = {"verified": False, "dual_verified": False, "structural_verified": False}
            if self.structural is not None:
                again = unobservable_growth(StateAffineSystem(self.A, self.B, np.zeros(self.A.shape[0]),
                                                              self.C, *self.u_bounds))
                out["structural_verified"] = again is not None and again["u"] == self.structural["u"]
            if self.dual is not None:
                out.update(self._check_dual(tol))
            out["verified"] = bool(out["structural_verified"] or out["dual_verified"])
            out["message"] = "" if out["verified"] else "no certificate of infeasibility re-checks"
            return out
        return {"verified": False, "message": f"the design {self.status}: {self.message}"}

    def _check_dual(self, tol: float) -> dict[str, Any]:
        """Zᵢ ⪰ 0, C(Z₁ + Z₂) = 0, tr(Z₁ + Z₂) = 1, S = Σ(MᵢZᵢ + ZᵢMᵢ') ⪰ −tol (numpy)."""
        assert self.dual is not None
        Z = [np.asarray(z, float) for z in self.dual["Z"]]
        Ms = [self.A + u * self.B for u in self.u_bounds]
        S = sum(M @ Zi + Zi @ M.T for M, Zi in zip(Ms, Z, strict=True))
        psd = all(float(np.min(np.linalg.eigvalsh(_sym(Zi)))) >= -tol for Zi in Z)
        cz = float(np.max(np.abs(self.C @ sum(Z))))
        tr = float(np.trace(sum(Z)))
        smin = float(np.min(np.linalg.eigvalsh(_sym(S))))
        return {"dual_verified": bool(psd and cz <= tol and abs(tr - 1) <= tol and smin >= -tol),
                "dual_margins": {"C_Z": cz, "trace": tr, "S_min_eigenvalue": smin}}

    def verify_family(self, tol: float = 1e-7) -> dict[str, Any]:
        """Re-check the family K(α) = K₀ + αK₁ from its numbers alone.

        P ≻ 0; (K₁)_F = 0 exactly (F = ``feedback_indices``); ‖PK₁ − C'‖ ≤ tol·max(1, ‖P‖);
        λ_max(P M₀ᵢ + M₀ᵢ'P + γ₀C'C) ≤ tol·max(1, ‖P‖) at both bounds, M₀ᵢ = A + uᵢB − K₀C — hence
        for every α ≥ 0, since with PK₁ = C' the α-member adds exactly −2αC'C ⪯ 0 (γ(α) = γ₀ + 2α);
        A + u*B − K(α_default)C Hurwitz (numpy and exact Routh–Hurwitz) and the rate
        ``Q_default`` certifies ≥ ``decay_rate_default`` − tol, > 0.

        Parameters
        ----------
        tol : float, optional
            Numerical tolerance.

        Returns
        -------
        dict
            ``verified``, ``K1_F_zero``, ``PK1_minus_Ct``, ``lmi_max_eigenvalue`` (α = 0, both
            bounds), ``spectral_abscissa``, ``hurwitz_exact``, ``certified_rate``, ``message``.

        Raises
        ------
        ValueError
            If the design has no family.
        """
        f = self.family
        if f is None:
            raise ValueError(f"the observer design of {self.problem_name!r} has no gain family")
        K0, K1, P = (np.asarray(f[k], float) for k in ("K0", "K1", "P"))
        P = _sym(P)
        F = list(self.feedback_indices)
        k1f = bool(np.all(K1[F, :] == 0.0))
        scale = max(1.0, float(np.max(np.abs(P))))
        resid = float(np.max(np.abs(P @ K1 - self.C.T)))
        a = float(f["alpha_default"])
        res = _check_gain(self.A, self.B, self.C, P, float(f["gamma0"]), lambda u: K0, self.u_bounds,
                          self.u_target, np.asarray(f["Q_default"], float), float(f["decay_rate_default"]),
                          tol, K_target=K0 + a * K1)
        ok = bool(res["verified"] and k1f and resid <= tol * scale and a >= 0)
        why = [m for m in ("" if k1f else "(K₁)_F ≠ 0",
                           "" if resid <= tol * scale else f"PK₁ ≠ C' (residual {resid:.3g})",
                           "" if res["verified"] else res["message"]) if m]
        res.update(verified=ok, K1_F_zero=k1f, PK1_minus_Ct=resid, message="; ".join(why))
        return res

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (matrices as nested lists, None where absent).

        Returns
        -------
        dict
            Keys ``problem``, ``kind``, ``gain_kind``, ``status``, ``message``, ``K``, ``P``,
            ``gamma``, ``decay_rate``, ``Q``, ``u_bounds``, ``u_target``, ``structural``, ``dual``,
            ``dual_verified``, ``way_out``, ``verification``, ``solve_time_s``, ``solves``,
            ``details``, ``family`` (``K0``, ``K1``, ``P``, ``gamma0``, ``alpha_default``,
            ``decay_rate_default``, ``Q_default``, ``structure``, or None), ``family_reason``,
            ``input_affine`` (``K0``, ``K1``, ``P``, ``gamma``, or None).
        """
        def _l(a: np.ndarray | None) -> Any:
            return None if a is None else np.asarray(a).tolist()

        def _j(d: dict[str, Any] | None) -> Any:
            return None if d is None else {k: (_l(v) if isinstance(v, np.ndarray) else v)
                                           for k, v in d.items()}

        ver = self.verify()
        kind = ("input-affine gain K(u) = K0 + u K1 (LMI)" if self.gain_kind == "input_affine"
                else "constant gain (LMI)")
        return {
            "problem": self.problem_name, "kind": kind, "gain_kind": self.gain_kind,
            "status": self.status,
            "message": self.message, "K": _l(self.K), "P": _l(self.P), "gamma": self.gamma,
            "decay_rate": self.decay_rate, "Q": _l(self.Q), "u_bounds": list(self.u_bounds),
            "u_target": self.u_target, "structural": self.structural, "dual": self.dual,
            "dual_verified": ver.get("dual_verified"), "way_out": self.way_out,
            "verification": ver, "solve_time_s": self.solve_time_s, "solves": self.solves,
            "details": self.details, "family": _j(self.family), "family_reason": self.family_reason,
            "input_affine": _j(self.input_affine),
        }


def _check_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, P: np.ndarray, gamma: float,
                gain: Any, us: tuple[float, float], ustar: float, Q: np.ndarray | None,
                rate_claimed: float | None, tol: float, *, beta: float | None = None,
                K_target: np.ndarray | None = None) -> dict[str, Any]:
    """The numpy/exact re-check shared by the constant gain, the family and the gain K(u)."""
    pmin = float(np.min(np.linalg.eigvalsh(P)))
    ok_p = pmin > 0 and gamma >= 0
    scale = max(1.0, float(np.max(np.abs(P))))
    CC = C.T @ C

    def M(u: float) -> np.ndarray:
        return A + u * B - gain(u) @ C

    lmi = [float(np.max(np.linalg.eigvalsh(_sym(P @ M(u) + M(u).T @ P + gamma * CC)))) for u in us]
    uni = ([float(np.max(np.linalg.eigvalsh(_sym(P @ M(u) + M(u).T @ P + 2 * float(beta) * P))))
            for u in us] if beta is not None else None)
    Ms = A + ustar * B - (gain(ustar) if K_target is None else K_target) @ C
    abscissa = float(np.max(np.linalg.eigvals(Ms).real))
    exact = _hurwitz_exact(sp.Matrix([[_rational(v) for v in row] for row in Ms]))
    rate = certified_decay_rate(Q, Ms) if Q is not None else -math.inf
    ok_lmi = all(v <= tol * scale for v in lmi)
    ok_uni = uni is None or all(v <= tol * scale for v in uni)
    ok = (ok_p and ok_lmi and ok_uni and abscissa < 0 and exact
          and rate >= (rate_claimed or 0.0) - tol and rate > 0)
    why = [m for m in (
        "" if ok_p else f"P ≻ 0, γ ≥ 0 fail (λ_min(P) = {pmin:.3g}, γ = {gamma:.3g})",
        "" if ok_lmi else f"the LMI fails at an input bound (λ_max = {max(lmi):.3g})",
        "" if ok_uni else f"the uniform decay LMI fails at an input bound (λ_max = {max(uni or [0]):.3g})",
        "" if abscissa < 0 and exact else f"M* is not Hurwitz (max Re λ = {abscissa:.3g}, exact {exact})",
        "" if rate >= (rate_claimed or 0.0) - tol and rate > 0 else
        f"Q certifies rate {rate:.3g} < {rate_claimed}") if m]
    out: dict[str, Any] = {"verified": bool(ok), "P_min_eigenvalue": pmin, "lmi_max_eigenvalue": lmi,
                           "spectral_abscissa": abscissa, "hurwitz_exact": bool(exact),
                           "certified_rate": rate, "message": "; ".join(why)}
    if uni is not None:
        out["uniform_lmi_max_eigenvalue"] = uni
    return out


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


def _gamma_search(A: np.ndarray, B: np.ndarray, C: np.ndarray, us: tuple[float, float], ustar: float,
                  gain_bound: float, cond: float, *, affine: bool) -> dict[str, Any]:
    """The two-stage search over the output dissipation γ (constant K, or K(u) = K₀ + uK₁).

    (1) the largest γ any gain of the bounded set achieves at both bounds; (2) for each γ = g the
    smallest gain (‖PK‖, or ‖PK₀‖ + ‖PK₁‖) with the end-point LMIs, scored by the spectral
    abscissa of A + u*B − K(u*)C over a grid of g, then golden section around the best.
    """
    cp = _cvxpy()
    n, p = A.shape[0], C.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, p))
    Y1 = cp.Variable((n, p)) if affine else None
    gamma = cp.Variable(nonneg=True)
    g_fix = cp.Parameter(nonneg=True)
    I = np.eye(n)
    CC = C.T @ C

    def F(u: float) -> Any:
        M = A + u * B
        Yu = Y if Y1 is None else Y + u * Y1
        return P @ M + M.T @ P - Yu @ C - C.T @ Yu.T

    box = [P >> I, P << cond * I, cp.sigma_max(Y) <= gain_bound]
    size = cp.sigma_max(Y)
    if Y1 is not None:
        box.append(cp.sigma_max(Y1) <= gain_bound)
        size = size + cp.sigma_max(Y1)
    widest = cp.Problem(cp.Maximize(gamma), box + [F(u) + gamma * CC << 0 for u in us])
    st = _solve(widest)
    solves = 1
    if st not in ("optimal", "optimal_inaccurate") or gamma.value is None:
        return {"status": "infeasible" if st.startswith("infeasible") else "failed", "solver_status": st,
                "solves": solves, "best": None}
    g_max = float(gamma.value)
    family = cp.Problem(cp.Minimize(size + 1e-6 * cp.trace(P)),
                        box + [F(u) + g_fix * CC << 0 for u in us])
    cache: dict[float, tuple[float, np.ndarray, np.ndarray, np.ndarray]] = {}

    def member(g: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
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
        K0_ = np.linalg.solve(Pv_, Y.value)
        K1_ = np.zeros_like(K0_) if Y1 is None else np.linalg.solve(Pv_, Y1.value)
        ab = float(np.max(np.linalg.eigvals(A + ustar * B - (K0_ + ustar * K1_) @ C).real))
        cache[g] = (ab, Pv_, K0_, K1_)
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
    best = None if best_g is None else (*cache[best_g], float(best_g))
    return {"status": "ok", "solver_status": st, "solves": solves, "best": best, "g_max": g_max}


def _uniform_decay(A: np.ndarray, B: np.ndarray, C: np.ndarray, us: tuple[float, float],
                   gain_bound: float, cond: float, steps: int) -> dict[str, Any]:
    """The largest β with one P ≻ 0, Y = PK and P(A + uB) + (·)'P − YC − C'Y' ⪯ −2βP at both bounds.

    Bisection on β in the bounded, always-feasible form (minimize t with I ⪯ P ⪯ cond·I,
    ‖Y‖₂ ≤ gain_bound and F(uᵢ) + 2βP ⪯ tI; β is feasible when t ≤ 0), from β = 1e−5 to the
    proved bound β ≤ minᵢ ‖A + uᵢB‖₂ + gain_bound·‖C‖₂ (a rate certified in P is at most
    −max Re λ(M) ≤ ‖M‖₂, and ‖K‖₂ ≤ ‖P⁻¹‖‖Y‖₂ ≤ gain_bound).  Each accepted (P, K) is scored by
    the rate it certifies at both bounds, min_i −½ λ_max(P^{−½}(MᵢP + PMᵢ)P^{−½}), not by t.
    """
    cp = _cvxpy()
    n, p = A.shape[0], C.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, p))
    t = cp.Variable()
    beta = cp.Parameter(nonneg=True)
    I = np.eye(n)
    cons = [P >> I, P << cond * I, cp.sigma_max(Y) <= gain_bound]
    cons += [P @ (A + u * B) + (A + u * B).T @ P - Y @ C - C.T @ Y.T + 2 * beta * P << t * I for u in us]
    prob = cp.Problem(cp.Minimize(t), cons)
    hi = min(float(np.linalg.norm(A + u * B, 2)) for u in us) + gain_bound * float(np.linalg.norm(C, 2))
    best: dict[str, Any] = {"beta": 0.0, "P": None, "K": None}
    solves = 0

    def attempt(b: float) -> bool:
        nonlocal solves
        beta.value = b
        st = _solve(prob)
        solves += 1
        if st not in ("optimal", "optimal_inaccurate") or P.value is None or t.value is None:
            return False
        Pv = _sym(P.value)
        if float(np.min(np.linalg.eigvalsh(Pv))) <= 0:
            return False
        Kv = np.linalg.solve(Pv, Y.value)
        r = min(certified_decay_rate(Pv, A + u * B - Kv @ C) for u in us)
        if r > best["beta"]:
            best.update(beta=r, P=Pv, K=Kv)
        return bool(t.value <= 0)

    lo = 1e-5
    if attempt(lo):
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            if attempt(mid):
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-6 * max(1.0, hi):
                break
    return {**best, "solves": solves}


def _gamma_for(A: np.ndarray, B: np.ndarray, C: np.ndarray, P: np.ndarray, K: np.ndarray,
               us: tuple[float, float], tol: float) -> float | None:
    """The largest γ ≥ 0 with λ_max(P Mᵢ + Mᵢ'P + γC'C) ≤ tol at both bounds (numpy bisection)."""
    CC = C.T @ C

    def worst(g: float) -> float:
        return max(float(np.max(np.linalg.eigvalsh(_sym(P @ M + M.T @ P + g * CC))))
                   for M in (A + u * B - K @ C for u in us))

    if worst(0.0) > tol:
        return None
    lo, hi = 0.0, 1e-6
    while worst(hi) <= tol and hi < 1e8:
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid) <= tol else (lo, mid)
    return lo


def _family_design(A: np.ndarray, B: np.ndarray, C: np.ndarray, us: tuple[float, float], ustar: float,
                   F: list[int], gain_bound: float, cond: float) -> tuple[dict[str, Any] | None, str, int]:
    """The family K(α) = K₀ + αK₁, K₁ = P⁻¹C', (K₁)_F = 0, with a P-norm dissipation γ₀ + 2α.

    With PK₁ = C' exactly, P(A + uB − K(α)C) + (·)'P = P(A + uB − K₀C) + (·)'P − 2αC'C, so the
    dissipation LMI at α = 0 with γ₀ gives γ(α) = γ₀ + 2α for every α ≥ 0.  When the output reads
    no feedback coordinate (C_F = 0), P block-diagonal between F^c and F (the linear constraint
    P[F^c, F] = 0) makes (P⁻¹C')_F = 0 exactly — sufficient, not necessary.  (P, K₀) is the
    smallest ‖PK₀‖ (+ 10⁻⁶ tr P) with P(A + uᵢB − K₀C) + (·)'P ⪯ 0 at both bounds; γ₀ is then the
    largest value the numbers allow (numpy); α_default maximizes the certified decay rate of
    A + u*B − K(α)C over α ∈ [0, α_max], α_max = (gain_bound − ‖K₀‖₂)/‖K₁‖₂: the spectral
    abscissa on a grid refined by golden section, then the rate certified by its own Q
    (:func:`_decay_certificate`) at the spectral best and four neighbours (±5 %, ±10 %).
    """
    n = A.shape[0]
    Fc = [i for i in range(n) if i not in F]
    if not Fc:
        return None, ("every coordinate is a feedback coordinate (F = all of z): (K₁)_F = 0 forces "
                      "K₁ = 0, so no gain family K(α) = K₀ + αK₁ with a growing dissipation exists"), 0
    if np.any(C[:, F] != 0):
        return None, (f"the output reads a feedback coordinate (C_F ≠ 0 for F = {tuple(F)}): the "
                      "block-diagonal P that makes (K₁)_F = (P⁻¹C')_F = 0 a linear constraint is "
                      "unavailable (a family would need C' = P[:, F^c]w, a bilinear search not "
                      "made)"), 0
    cp = _cvxpy()
    p = C.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, p))
    I = np.eye(n)
    cons = [P >> I, P << cond * I, cp.sigma_max(Y) <= gain_bound, P[np.ix_(Fc, F)] == 0]
    cons += [P @ (A + u * B) + (A + u * B).T @ P - Y @ C - C.T @ Y.T << 0 for u in us]
    prob = cp.Problem(cp.Minimize(cp.sigma_max(Y) + 1e-6 * cp.trace(P)), cons)
    st = _solve(prob)
    solves = 1
    if st not in ("optimal", "optimal_inaccurate") or P.value is None:
        return None, (f"no P block-diagonal between F^c = {tuple(Fc)} and F = {tuple(F)} (with "
                      f"I ⪯ P ⪯ {cond:g}·I, ‖PK₀‖ ≤ {gain_bound:g}) makes ‖ε‖_P non-increasing on "
                      f"[{us[0]:g}, {us[1]:g}] (LMI {st})"), solves
    Pv = _sym(P.value)
    Pv[np.ix_(Fc, F)] = 0.0  # the structure, exactly
    Pv[np.ix_(F, Fc)] = 0.0
    K0 = np.linalg.solve(Pv, Y.value)
    K1 = np.zeros((n, p))
    K1[Fc, :] = np.linalg.solve(Pv[np.ix_(Fc, Fc)], C[:, Fc].T)
    scale = max(1.0, float(np.max(np.abs(Pv))))
    g0 = _gamma_for(A, B, C, Pv, K0, us, 1e-8 * scale)
    if g0 is None:
        return None, ("the family LMI's solution does not re-check at α = 0 (the solver's P, K₀ "
                      "violate P(A + uB − K₀C) + (·)'P ⪯ 0 at an input bound)"), solves
    nk1 = float(np.linalg.norm(K1, 2))
    a_max = max(gain_bound - float(np.linalg.norm(K0, 2)), 0.0) / nk1

    def ab(a: float) -> float:
        return float(np.max(np.linalg.eigvals(A + ustar * B - (K0 + a * K1) @ C).real))

    grid = [0.0] + (list(a_max * np.logspace(-5, 0, 61)) if a_max > 0 else [])
    vals = [ab(a) for a in grid]
    k = int(np.argmin(vals))
    lo_a, hi_a = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    phi = (math.sqrt(5) - 1) / 2
    for _ in range(40 if hi_a > lo_a else 0):
        a1, a2 = hi_a - phi * (hi_a - lo_a), lo_a + phi * (hi_a - lo_a)
        if ab(a1) <= ab(a2):
            hi_a = a2
        else:
            lo_a = a1
    a_best = 0.5 * (lo_a + hi_a) if hi_a > lo_a else grid[k]
    if ab(a_best) >= 0:
        return None, (f"no member K(α), α ∈ [0, {a_max:.4g}], makes A + u*B − K(α)C Hurwitz at "
                      f"u* = {ustar:g} (best spectral abscissa {ab(a_best):.3g})"), solves
    best: tuple[float, float, np.ndarray | None] = (-math.inf, a_best, None)
    for a in sorted({min(max(a_best * f, 0.0), a_max) for f in (1.0, 0.9, 0.95, 1.05, 1.1)}):
        if ab(a) >= 0:
            continue
        r, Qv, n_dec = _decay_certificate(A + ustar * B - (K0 + a * K1) @ C, cond=cond)
        solves += n_dec
        if Qv is not None and r > best[0]:
            best = (r, a, Qv)
    if best[2] is None or best[0] <= 0:
        return None, "no member of the family got a decay certificate at u*", solves
    structure = (f"P block-diagonal between F^c = {tuple(Fc)} and F = {tuple(F)} (C_F = 0), "
                 "K₁ = P⁻¹C' with (K₁)_F = 0 exactly; γ(α) = γ₀ + 2α")
    return {"K0": K0, "K1": K1, "P": Pv, "gamma0": float(g0), "alpha_default": float(best[1]),
            "decay_rate_default": float(best[0]), "Q_default": best[2], "structure": structure}, "", solves


def design_observer(problem: Problem, *, gain_bound: float = 100.0, cond: float = 1e4,
                    bisection_steps: int = 30) -> ObserverDesign:
    """Design an observer gain for ``problem`` by LMI, or certify that none exists.

    In this order (module docstring):

    1. **uniform decay** — one P ≻ 0 and Y = PK with P(A + uB − KC) + (·)'P ⪯ −2βP at u_min and
       u_max (hence on [u_min, u_max]: ‖ε‖_P decays at rate β for *every* admissible input, and
       γ = 0 satisfies the dissipation LMI), β maximized by bisection (:func:`_uniform_decay`).
       When an input in the range is singular with an unobservable mode on the imaginary axis
       (the rotor at u = −1, the drone at u = 0: the polytope result) this is infeasible for
       every β > 0, and
    2. **the two-stage search** runs: P(A + uB − KC) + (·)'P ⪯ −γC'C at both bounds, the largest
       γ first, then the smallest ‖PK‖ along γ scored by the decay of A + u*B − KC.
    3. Where no constant gain exists, **a gain affine in the input**, K(u) = K₀ + uK₁
       (Y₀ = PK₀, Y₁ = PK₁; the LMI stays affine in u, so the end points suffice), by the same
       two-stage search; returned as ``"certified"`` with ``details["gain_kind"] ==
       "input_affine"``, ``input_affine`` and ``K`` None.

    Every certified gain gets its own decay certificate at u* (Q, :func:`certified_decay_rate`).
    For a constant gain the **family** K(α) = K₀ + αK₁ of Theorem 2 is searched too
    (:func:`_family_design`; ``family`` or ``family_reason``).  A family and a K(u) design that do
    not re-check from their numbers (:meth:`ObserverDesign.verify`) are dropped with the reason.

    Parameters
    ----------
    problem : Problem
        The problem: system (5), input bounds, target input u*, feedback coordinates F.
    gain_bound : float, optional
        Bound κ on ‖Y‖₂ = ‖PK‖₂ (so ‖K‖₂ ≤ κ since P ⪰ I); also bounds ‖K(α)‖₂ on the family's
        α-range.
    cond : float, optional
        Bound on the condition number of P (and of Q).
    bisection_steps : int, optional
        Bisection steps on β.

    Returns
    -------
    ObserverDesign
        ``status`` "certified" with K (or K(u)), P, γ, decay_rate, Q and the family; "infeasible"
        with the structural reason and/or the dual certificate and the way out; or "failed"
        with the solver's message.

    Raises
    ------
    ValueError
        If ``problem`` is not a Problem or a bound is not a positive finite number.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    for nm, v in (("gain_bound", gain_bound), ("cond", cond)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{nm} must be a positive finite number; got {v!r}")
    if cond <= 1:
        raise ValueError(f"cond must be > 1; got {cond!r}")
    if isinstance(bisection_steps, bool) or not isinstance(bisection_steps, int) or bisection_steps < 1:
        raise ValueError(f"bisection_steps must be a positive integer; got {bisection_steps!r}")
    t0 = time.perf_counter()
    s = problem.system
    A, B, C = (np.array(m, float) for m in (s.A, s.B, s.C))
    us = (s.u_min, s.u_max)
    ustar = problem.u_target
    F = [int(i) for i in problem.feedback_indices]
    base = {"problem_name": problem.name, "u_bounds": us, "u_target": ustar, "A": A, "B": B, "C": C,
            "feedback_indices": tuple(F)}
    no_affine = ("at that input u₀ a gain K(u) = K₀ + uK₁ is the constant K(u₀): the same reason "
                 "excludes every gain affine in u")

    structural = unobservable_growth(s)
    if structural is not None:
        dual = _dual(A, B, C, us)
        return ObserverDesign(status="infeasible", message=structural["reason"], structural=structural,
                              dual=dual, way_out=WAY_OUT, solve_time_s=time.perf_counter() - t0,
                              solves=1, details={"gain_kind": "none", "input_affine_reason": no_affine},
                              family_reason="no constant gain exists", **base)

    def finish(d: ObserverDesign) -> ObserverDesign:
        """Attach the family to a certified constant gain (dropped, with the reason, if it fails)."""
        fam, why, n_f = _family_design(A, B, C, us, ustar, F, gain_bound, cond)
        d = replace(d, family=fam, family_reason=why, solves=d.solves + n_f)
        if fam is not None:
            vf = d.verify_family()
            if not vf["verified"]:
                d = replace(d, family=None, family_reason=f"the family does not re-check: {vf['message']}")
        return replace(d, solve_time_s=time.perf_counter() - t0)

    # (1) uniform exponential decay in one P at both bounds
    uni = _uniform_decay(A, B, C, us, gain_bound, cond, bisection_steps)
    solves = uni["solves"]
    uni_note = ("no P decays strictly at both input bounds (β ≤ 1e-6): "
                + ("an input in the range is singular (the polytope result when its unobservable "
                   "mode has Re λ ≥ 0)" if _singular_inside(s) else "the joint LMI is infeasible for β > 0"))
    if uni["beta"] > 1e-6:
        Pv, Kv, beta = uni["P"], uni["K"], float(uni["beta"])
        gv = _gamma_for(A, B, C, Pv, Kv, us, 0.0) or 0.0
        Ms = A + ustar * B - Kv @ C
        rate, Qv, n_dec = _decay_certificate(Ms, cond=cond)
        solves += n_dec
        if Qv is None or certified_decay_rate(Pv, Ms) > rate:  # P itself certifies β at u*
            rate, Qv = certified_decay_rate(Pv, Ms), Pv.copy()
        det = {"gain_kind": "constant", "design": "uniform decay", "uniform_decay_rate": beta,
               "uniform_decay_statement": (
                   f"P(A + uB − KC) + (·)'P ⪯ −2βP at u = {us[0]:g} and u = {us[1]:g}, β = {beta:.6g}: "
                   "‖ε(t)‖_P ≤ e^(−βt)‖ε(0)‖_P for every admissible input signal"),
               "gamma_statement": (f"γ = {gv:.6g} is the largest output dissipation of this P, K "
                                   "(numpy)" if gv > 0 else "γ = 0")}
        d = ObserverDesign(status="certified", K=Kv, P=Pv, gamma=gv, decay_rate=rate, Q=Qv,
                           solves=solves, details=det,
                           message=(f"K = {np.round(Kv.ravel(), 6).tolist()}: ‖ε‖_P decays at rate "
                                    f"β = {beta:.6g} for every admissible input (one P, "
                                    f"P(A + uB − KC) + (·)'P ⪯ −2βP at both bounds of "
                                    f"[{us[0]:g}, {us[1]:g}]; γ = {gv:.3g}); A + u*B − KC decays "
                                    f"at rate {rate:.6g} at u* = {ustar:g}"), **base)
        ver = d.verify()
        if ver["verified"]:
            return finish(d)
        solves = d.solves  # fall through to the two-stage search: the uniform design did not re-check
        uni_note = f"the uniform-decay design (β = {beta:.3g}) did not re-check: {ver['message']}"
    # (2) the two-stage search over γ
    gs = _gamma_search(A, B, C, us, ustar, gain_bound, cond, affine=False)
    solves += gs["solves"]
    det2 = {"gain_kind": "constant", "design": "two-stage", "uniform_decay": uni_note}
    if gs["status"] != "ok":
        st = gs["solver_status"]
        if gs["status"] == "infeasible":
            affine = _affine_fallback(s, us, ustar, gain_bound, cond, base, t0, solves)
            dual = _dual(A, B, C, us)
            msg = (f"no constant gain with ‖PK‖ ≤ {gain_bound:g}, cond(P) ≤ {cond:g} makes ‖ε‖_P "
                   f"non-increasing on [{us[0]:g}, {us[1]:g}] (LMI {st})")
            if affine[0] is not None:
                return replace(affine[0], dual=dual, family_reason="no constant gain exists",
                               message=affine[0].message + "; " + msg)
            det2.update(gain_kind="none", input_affine_reason=affine[1])
            msg += "; " + affine[1]
            res = ObserverDesign(status="infeasible", message=msg, dual=dual, way_out=WAY_OUT,
                                 solve_time_s=time.perf_counter() - t0, solves=solves + 1, details=det2,
                                 family_reason="no constant gain exists", **base)
            if res.verify()["verified"]:
                return res
            # the bounds, not the system, may be the obstacle: no certificate, so no "infeasible"
            smin = None if dual is None else dual["S_min_eigenvalue"]
            return replace(res, status="failed", solve_time_s=time.perf_counter() - t0,
                           message=(msg + f"; the dual of the strict LMI does not certify that no gain "
                                    f"exists (λ_min(S) = {smin if smin is None else f'{smin:.3g}'} < 0): "
                                    "raise gain_bound or cond"))
        return ObserverDesign(status="failed", message=f"the LMI solver did not decide: {st}",
                              solve_time_s=time.perf_counter() - t0, solves=solves, details=det2,
                              family_reason="no constant gain was found", **base)
    best = gs["best"]
    if best is None or best[0] >= 0:
        at_target = unobservable_growth(s, inputs=[ustar], strict=False)
        if at_target is not None:
            det2.update(gain_kind="none", input_affine_reason=no_affine)
            return ObserverDesign(status="infeasible", message=at_target["reason"] + " at u*",
                                  structural=at_target, way_out=WAY_OUT, details=det2,
                                  solve_time_s=time.perf_counter() - t0, solves=solves,
                                  family_reason="no constant gain exists", **base)
        affine = _affine_fallback(s, us, ustar, gain_bound, cond, base, t0, solves)
        if affine[0] is not None:
            return replace(affine[0], family_reason="no constant gain decays at u*")
        det2.update(input_affine_reason=affine[1])
        return ObserverDesign(
            status="failed", solve_time_s=time.perf_counter() - t0, solves=solves, details=det2,
            family_reason="no constant gain was found",
            message=(f"the gains with a non-increasing error norm on [{us[0]:g}, {us[1]:g}] that were "
                     f"tried leave A + u*B − KC without decay at u* = {ustar:g} (best spectral "
                     f"abscissa {best[0]:.3g})" if best is not None else
                     "no member of the gain family could be computed") + f"; {affine[1]}", **base)
    ab, Pv, Kv, _, gv = best
    rate, Qv, n_dec = _decay_certificate(A + ustar * B - Kv @ C, cond=cond)
    solves += n_dec
    design = ObserverDesign(status="certified", message="", K=Kv, P=Pv, gamma=max(gv, 0.0),
                            decay_rate=rate, Q=Qv, solve_time_s=time.perf_counter() - t0,
                            solves=solves, details=det2, **base)
    ver = design.verify()
    if not ver["verified"]:
        return replace(design, status="failed", gamma=gv, family_reason="no constant gain was found",
                       message=("the solver's gain does not re-check outside the solver: "
                                f"LMI λ_max {ver['lmi_max_eigenvalue']}, spectral abscissa "
                                f"{ver['spectral_abscissa']:.3g}, rate {ver['certified_rate']:.3g}"))
    return finish(replace(design, message=(
        f"K = {np.round(Kv.ravel(), 6).tolist()}: ‖ε‖_P non-increasing on "
        f"[{us[0]:g}, {us[1]:g}] (γ = {gv:.3g}), A + u*B − KC decays at "
        f"rate {rate:.6g} at u* = {ustar:g}")))


def _singular_inside(s: StateAffineSystem) -> bool:
    sing = singular_inputs(s)
    return bool(sing.never_observable or any(s.u_min <= v <= s.u_max for v in sing.values))


def _affine_fallback(system: StateAffineSystem, us: tuple[float, float], ustar: float,
                     gain_bound: float, cond: float, base: dict[str, Any], t0: float,
                     solves: int) -> tuple[ObserverDesign | None, str]:
    """The gain K(u) = K₀ + uK₁ where no constant gain exists (certified and re-checked), or why not."""
    A, B, C = base["A"], base["B"], base["C"]
    gs = _gamma_search(A, B, C, us, ustar, gain_bound, cond, affine=True)
    solves += gs["solves"]
    if gs["status"] != "ok":
        return None, (f"no gain K(u) = K₀ + uK₁ with ‖PK₀‖, ‖PK₁‖ ≤ {gain_bound:g} makes ‖ε‖_P "
                      f"non-increasing on [{us[0]:g}, {us[1]:g}] either (LMI {gs['solver_status']})")
    best = gs["best"]
    if best is None or best[0] >= 0:
        at_target = unobservable_growth(system, inputs=[ustar], strict=False)
        if at_target is not None:  # exact: K(u*) is one constant gain at u*
            return None, ("a gain K(u) = K₀ + uK₁ with a non-increasing error norm exists, but none "
                          f"decays at u* = {ustar:g}: " + at_target["reason"])
        return None, ("the gains K(u) = K₀ + uK₁ with a non-increasing error norm that were tried leave "
                      f"A + u*B − K(u*)C without decay at u* = {ustar:g}")
    _, Pv, K0, K1, gv = best
    Ks = K0 + ustar * K1
    rate, Qv, n_dec = _decay_certificate(A + ustar * B - Ks @ C, cond=cond)
    solves += n_dec
    if Qv is None:
        return None, "the gain K(u) got no decay certificate at u*"
    ia = {"K0": K0, "K1": K1, "P": Pv, "gamma": max(gv, 0.0)}
    d = ObserverDesign(
        status="certified", P=Pv, gamma=max(gv, 0.0), decay_rate=rate, Q=Qv, input_affine=ia,
        solve_time_s=time.perf_counter() - t0, solves=solves,
        details={"gain_kind": "input_affine", "design": "two-stage, K(u) = K0 + u K1",
                 "K_at_target": Ks.tolist()},
        message=(f"K(u) = K₀ + uK₁, K₀ = {np.round(K0.ravel(), 6).tolist()}, K₁ = "
                 f"{np.round(K1.ravel(), 6).tolist()}: ‖ε‖_P non-increasing on [{us[0]:g}, {us[1]:g}] "
                 f"(γ = {gv:.3g}) and A + u*B − K(u*)C decays at rate {rate:.6g} at u* = {ustar:g}"),
        **base)
    ver = d.verify()
    if not ver["verified"]:
        return None, f"the gain K(u) does not re-check outside the solver: {ver['message']}"
    return d, ""
