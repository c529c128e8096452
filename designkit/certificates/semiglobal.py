"""Theorem 2 made constructive: a certified α₀ for a given bounded set B (Section 3.3).

Setting (paper's notation).  Along (8) the estimate w = Π(ẑ) = (ẑ₂, ẑ₃) obeys
ẇ = f(w) − (2ε₁, 0) with f the closed loop (9), and ε obeys ε̇ = (A + uB − KC)ε with
½ d‖ε‖²/dt = −αε₁² (10), so ‖ε(t)‖ ≤ ‖ε(0)‖ and, from ε̇₁ = −αε₁ + 2ε₂ (Lemma 1),

    |ε₁(t)| ≤ e^{−αt}|ε₁(0)| + 2‖ε(0)‖(1 − e^{−αt})/α.

Given a strict Lyapunov certificate of (9) on the annulus D_{k+1} \\ D_k (m = inf −L_f V > 0,
G = sup |∂V/∂x̃|, from :mod:`designkit.certificates.cells`) and ψ ≥ ‖ε(0)‖, this module computes
rigorously

* R ≥ sup ‖(u ỹ + 1 − 2ε₁, −u x̃)‖ over D_{k+1} × {|ε₁| ≤ ψ} (interval cells covering D_{k+1});
* dist(D_k, ∁D_{k+1}) ≥ (c_out − c_in)/sup_{annulus} |∇V| (a segment from D_k to ∂D_{k+1} has a
  sub-segment inside the annulus along which V rises by c_out − c_in);
* τ = dist/(R + 1): Π(ẑ(t)) ∈ D_{k+1} for t ∈ [0, τ] whatever α;
* α₀: the smallest α such that 2G·sup_{t>τ} b_α(t) ≤ m, where b_α is the right side above with
  |ε₁(0)|, ‖ε(0)‖ ≤ ψ.  sup_{t>τ} b_α(t)/ψ = e^{−ατ}(1 − 2/α) + 2/α for α > 2 (decreasing in t),
  and 2/α for α ≤ 2 (increasing, not attained); the map α ↦ sup is strictly decreasing, so the
  condition holds exactly for α > α₀.

What α₀ guarantees (proved here, given the certified numbers): for every α > α₀, every solution
of (7) with z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k and ‖ẑ(0) − z(0)‖ ≤ ψ has Π(ẑ(t)) ∈ D_{k+1} and
‖ε(t)‖ ≤ ψ for all t ≥ 0 — it is bounded (Section 3.3).  Convergence to P* then follows from
Section 3.2 (a bounded solution has ε₁ → 0 and its ω-limit set contains the target orbit; the
pair (C, A + u_max B − KC) is observable — checked here — so ε → 0 there) and Section 3.1 (local
asymptotic stability, :mod:`designkit.certificates.local`), with GAS of (9) for the law as
hypothesis (the law's own structural certificate).  The neighbourhood of the target is never
part of the annulus: it is handled by 3.1–3.2, not by α₀.

**Lemma 1 in the P-norm (a designed family).**  Let K(α) = K₀ + αK₁ with one output, P ≻ 0,
PK₁ = νC' (ν > 0; the paper: P = I, K₁ = C', ν = 1) and, at both input bounds,

    P M₀(u) + M₀(u)'P ⪯ −γ₀ C'C,   M₀(u) = A + uB − K₀C,  γ₀ ≥ 0.

Since P M_α + M_α'P = P M₀ + M₀'P − 2αν C'C and both sides are affine in u,
P M_α(u) + M_α(u)'P ⪯ −(γ₀ + 2αν) C'C on [u_min, u_max]: ‖ε‖_P is non-increasing (the first
half of Lemma 1; identity (10) when P = I).  Applicability also needs (i) (K₁)_F = 0 (the
injection into the feedback coordinates F does not depend on α) and (ii) the rows F of A and B
involve only the columns F, so that ẑ_F obeys ẇ = f(w, u) − (K₀)_F Cε exactly — the feedback
system (9) plus the injection (drone: rows 2–3 and (K₀)_F = (2, 0)).  Then with e = Cε,
W = CP⁻¹C' ≻ 0 and μ = ν λ_min(W):

    ė = C M_α ε = −αν W e + C M₀(u) ε,

and w = |e|_{W⁻¹} = (e'W⁻¹e)^{1/2} satisfies w ≤ ‖ε‖_P (e'W⁻¹e = η'Πη with η = P^{1/2}ε and Π the
orthogonal projection onto range P^{−1/2}C') and, where w > 0,

    ẇ = e'W⁻¹ė / w ≤ −αν|e|²/w + ‖W^{−1/2}CM₀(u)P^{−1/2}‖ ‖ε‖_P ≤ −αμ w + c ψ,

with c = max_{u ∈ {u_min, u_max}} ‖W^{−1/2} C M₀(u) P^{−1/2}‖₂ (the norm of an affine function of u
is convex, so its maximum over the interval is at an end point).  Hence

    w(t) ≤ e^{−αμt} w(0) + (cψ/(αμ))(1 − e^{−αμt}),  so  sup_{t>τ} w(t) ≤ ψ · lemma1_bound(αμ, τ, c):

Lemma 1 with α → αμ and c₁ → c.  The injection: |((K₀)_F)ᵢ e| ≤ |(K₀)_{F,i}| W^{1/2} w, so

* R ≥ sup ‖(|f₁| + |k₁|ψ, |f₂| + |k₂|ψ)‖ over D_{k+1}, kᵢ = |(K₀)_{F,i}| W^{1/2};
* V̇ ≤ −m + (|∂V/∂x̃| k₁ + |∂V/∂ỹ| k₂) w ≤ −m + G k_eff w on the annulus, with G = sup |∂V/∂x̃|
  and k_eff = k₁ + k₂·(sup |∇V|)/G (sup |∂V/∂ỹ| ≤ sup |∇V|, the cell certificate's ``grad_sup``):
  k_eff = k₁ when the injection is along x̃ only (k₂ = 0, as in (8)), and a solver's round-off in
  k₂ costs only its size;
* α₀ = a₀/μ with a₀ the threshold of the rescaled chain, k_eff G ψ·lemma1_bound(a, τ, c) ≤ m
  for a > a₀ (:func:`alpha_threshold` with k₁ → k_eff, c₁ → c).

Drone check: P = I, W = 1, μ = 1, c = 2, (K₀)_F = (2, 0): k_eff = 2 — the chain above
exactly.  The guarantee then holds with ‖ẑ(0) − z(0)‖_P ≤ ψ and ‖ε(t)‖_P ≤ ψ; the convergence step
needs (C, A + u*B) observable (output injection does not change observability, so for every α).

Note on Section 3.2 of the paper: it writes that Ω contains a trajectory with ẑ ≡ (0, r) and
uses observability at u = −u_max; for the counter-clockwise target (0, −r) the input there is
u_max, so the observability needed is at +u_max (both signs are checked here).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import LyapunovCertificate, Verdict, exact_gain
from designkit.certificates.cells import (
    CLASS_ANNULUS,
    CLASS_OUTSIDE,
    CellLyapunovCertificate,
    certify_lyapunov_cells,
)
from designkit.certificates.feedback_field import XT, YT, feedback_field
from designkit.certificates.intervals import Interval, compile_interval
from designkit.certificates.lemma1 import alpha_threshold, lemma1_bound
from designkit.certificates.lemma1 import lemma1_bound_iv as _lemma1_bound_iv  # the name report_data uses
from designkit.certificates.local import local_stability
from designkit.certificates.strict_search import certify_strict_lyapunov
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.recommended import recommended_law
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.systems import Problem

__all__ = [
    "lemma1_bound",
    "alpha_threshold",
    "error_structure",
    "PNormConstants",
    "pnorm_constants",
    "SemiGlobalCertificate",
    "semiglobal_certificate",
    "default_law",
]


# ---------------------------------------------------------------------------------------------
# The parts of Sections 3.1–3.2 the conclusion needs
# ---------------------------------------------------------------------------------------------


def error_structure(problem: Problem, observer: ConstantGainObserver | None = None, P: Any = None,
                    gamma0: float = 0.0) -> dict[str, Any]:
    """Identity (10), the ε₁-equation constants and observability at ±u_max, exactly (sympy).

    With ``P`` given: the generalized structure of Lemma 1 in ‖·‖_P instead
    (:func:`pnorm_constants` — P M_α + M_α'P + (γ₀ + 2αν)C'C ⪯ 0 exactly where the data are rational,
    else numerically with the tolerance stated; (i), (ii) exact — and observability of (C, A + uB)
    at u_min, u_max, u* exactly, :func:`observability_at`).

    * sym(A + uB − KC) = −α C'C for u = ±u_max (affine in u, so on the whole segment): (10).
    * Row 1 of M(u) = A + uB − KC is (−α, c) with c independent of α: ε̇₁ = −αε₁ + c·ε_{2:},
      c₁ = max_{u=±u_max} ‖c‖ (drone: 2).
    * det of the observability matrix of (C, M(u)) as a polynomial in (α, u), and its value at
      u = ±u_max: nonzero for every α > 0 means observable (Sections 3.1, 3.2).

    Parameters
    ----------
    problem : Problem
        The problem (its system (5)).
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁; default the paper's, K = (αI + A')C'.
    P : (n, n) array_like, optional
        The matrix of the error norm (then the P-norm structure is returned).
    gamma0 : float, optional
        γ₀ ≥ 0 of the P-norm structure.

    Returns
    -------
    dict
        ``identity_10``, ``row1_diag_is_minus_alpha``, ``row1_offdiag_alpha_free`` (bools), ``c1``,
        ``observability_det`` and per bound u = ±u_max ``observability`` (the determinant and
        whether it is nonzero for every α > 0), ``method``.  With ``P``: ``pnorm_identity``,
        ``K1_F_zero``, ``rows_F_closed`` (True: a violation raises), ``c``, ``mu``, ``W``, ``nu``,
        ``injection``, ``observability`` (:func:`observability_at`), ``method``, ``tolerance``,
        ``lmi_max_eigenvalue``.

    Raises
    ------
    ValueError
        With ``P``: as :func:`pnorm_constants` ("not applicable: …" naming the hypothesis).
    """
    if P is not None:
        pc = pnorm_constants(problem, observer, P, gamma0=gamma0)
        return {"pnorm_identity": True, "K1_F_zero": True, "rows_F_closed": True, "c": pc.c,
                "mu": pc.mu, "W": pc.W, "nu": pc.nu, "injection": list(pc.injection),
                "observability": observability_at(problem), "method": pc.checks.get("method"),
                "tolerance": pc.checks.get("tolerance"),
                "lmi_max_eigenvalue": pc.checks.get("lmi_max_eigenvalue")}
    s = problem.system
    n = s.n
    al, u = sp.symbols("alpha u", real=True)
    A = sp.Matrix(s.A).applyfunc(sp.nsimplify)
    B = sp.Matrix(s.B).applyfunc(sp.nsimplify)
    C = sp.Matrix(s.C).applyfunc(sp.nsimplify)
    K = exact_gain(ConstantGainObserver.paper(s) if observer is None else observer, al)
    M = A + u * B - K * C
    sym = sp.simplify((M + M.T) / 2 + al * C.T * C)
    identity_10 = all(sp.simplify(sym.subs(u, v)) == sp.zeros(n, n) for v in (s.u_min, s.u_max))
    row = M[0, :]
    diag_ok = sp.simplify(row[0] + al) == 0
    off = row[1:]
    off_alpha_free = all(sp.diff(e, al) == 0 for e in off)
    c1 = max(float(sp.sqrt(sum(sp.nsimplify(e.subs(u, v))**2 for e in off))) for v in (s.u_min, s.u_max))
    O = sp.Matrix.vstack(*[C * M**k for k in range(n)])
    det = sp.factor(sp.expand(O.det()))
    obs = {}
    for v in (s.u_min, s.u_max):
        d = sp.factor(det.subs(u, sp.nsimplify(v)))
        # nonzero for all α > 0: no positive root
        roots = [r_ for r_ in sp.Poly(d, al).all_roots() if r_.is_real and r_ > 0] if d.has(al) else []
        obs[f"{v:g}"] = {"det": str(d), "observable_for_all_alpha_gt_0": bool(d != 0 and not roots)}
    return {"identity_10": bool(identity_10), "row1_diag_is_minus_alpha": bool(diag_ok),
            "row1_offdiag_alpha_free": bool(off_alpha_free), "c1": c1,
            "observability_det": str(det), "observability": obs,
            "method": "exact sympy arithmetic on the matrices of (5) and K = (αI + A')C'"}


# ---------------------------------------------------------------------------------------------
# Lemma 1 in the P-norm: the constants of a designed family (module docstring)
# ---------------------------------------------------------------------------------------------

#: numerical tolerances of the P-norm checks when the data are not simple rationals (an LMI
#: solver's P, K₀): λ_max(P M₀ + M₀'P + γ₀C'C) ≤ LMI_TOL·max(1, ‖P‖) — the tolerance with which
#: every designed observer record is re-checked (:func:`designkit.certificates.general.
#: recheck_observer_record`) — and ‖PK₁ − νC'‖ ≤ PNORM_TOL·max(1, ‖PK₁‖) (K₁ = P⁻¹C' is computed
#: by a linear solve, so its residual is round-off)
LMI_TOL = 1e-7
PNORM_TOL = 1e-9
#: largest denominator for which a float is read as the rational it equals (exact checks)
_MAX_DEN = 10**6


@dataclass(frozen=True, eq=False)
class PNormConstants:
    """The constants of Lemma 1 in ‖·‖_P for a family K(α) = K₀ + αK₁ (module docstring).

    Attributes
    ----------
    P : (n, n) ndarray
        The matrix of the non-increasing error norm ‖ε‖_P = (ε'Pε)^{1/2}.
    nu : float
        ν > 0 with PK₁ = νC'.
    W : float
        W = CP⁻¹C' > 0 (one output).
    mu : float
        μ = ν λ_min(W): Lemma 1's rate is αμ.
    c : float
        c = max over u ∈ {u_min, u_max} of ‖W^{−1/2} C M₀(u) P^{−1/2}‖₂.
    c_at : tuple of two floats
        That norm at u_min and at u_max.
    injection : tuple of two floats
        (K₀)_F, the injection of Cε into ẇ = f(w, u) − (K₀)_F Cε.
    k : tuple of two floats
        kᵢ = |(K₀)_{F,i}| W^{1/2}: the injection per component per unit of w.
    gamma0 : float
        γ₀ ≥ 0 of P M₀(u) + M₀(u)'P ⪯ −γ₀C'C at both bounds.
    checks : dict
        How each hypothesis was checked (exact sympy or numerical with :data:`PNORM_TOL`).
    """

    P: np.ndarray
    nu: float
    W: float
    mu: float
    c: float
    c_at: tuple[float, float]
    injection: tuple[float, float]
    k: tuple[float, float]
    gamma0: float
    checks: dict[str, Any]

    @property
    def along_x(self) -> bool:
        """Whether the injection is along x̃ only ((K₀)_{F,2} = 0, as in (8)): then k_eff = k₁."""
        return self.injection[1] == 0.0

    def k_eff(self, G: float, grad_sup: float) -> float:
        """k_eff = k₁ + k₂·grad_sup/G, moved up 1e−12 relative (k₁ exactly along x̃ only).

        Parameters
        ----------
        G : float
            sup |∂V/∂x̃| on the annulus.
        grad_sup : float
            sup |∇V| on the annulus.

        Returns
        -------
        float
            k_eff, so that k_eff·G ≥ k₁G + k₂·grad_sup.
        """
        if self.along_x:
            return abs(self.k[0])
        return (abs(self.k[0]) + abs(self.k[1]) * grad_sup / G) * (1 + 1e-12)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready constants and checks."""
        return {"P": self.P.tolist(), "nu": self.nu, "W": self.W, "mu": self.mu, "c": self.c,
                "c_at_bounds": list(self.c_at), "injection": list(self.injection), "k": list(self.k),
                "gamma0": self.gamma0, "checks": self.checks}


def _simple_rational(v: float) -> sp.Rational | None:
    """The rational with denominator ≤ 10⁶ equal to the float ``v`` exactly, or None."""
    from fractions import Fraction

    f = Fraction(float(v)).limit_denominator(_MAX_DEN)
    return sp.Rational(f.numerator, f.denominator) if float(f) == float(v) else None


def _rational_matrix(a: np.ndarray) -> sp.Matrix | None:
    rows = []
    for row in np.atleast_2d(np.asarray(a, float)):
        q = [_simple_rational(v) for v in row]
        if any(x is None for x in q):
            return None
        rows.append(q)
    return sp.Matrix(rows)


def _psd_exact(N: sp.Matrix) -> bool:
    """N ⪰ 0 exactly: every principal minor ≥ 0 (rational N)."""
    from itertools import combinations

    n = N.shape[0]
    return all(N.extract(list(s_), list(s_)).det() >= 0
               for k in range(1, n + 1) for s_ in combinations(range(n), k))


def pnorm_constants(problem: Problem, observer: ConstantGainObserver | None = None, P: Any = None,
                    *, gamma0: float = 0.0) -> PNormConstants:
    """Check the hypotheses of Lemma 1 in ‖·‖_P for the family and compute P, ν, W, μ, c, k.

    Hypotheses (module docstring): one output; a family (K₁ ≠ 0); (i) (K₁)_F = 0; (ii) rows F of
    A and B involve only the columns F; two feedback coordinates (the cell engine is planar);
    P ≻ 0 symmetric; PK₁ = νC' with ν > 0; P M₀(u) + M₀(u)'P + γ₀C'C ⪯ 0 at u = u_min, u_max
    (then for every u in between and, adding −2ανC'C, for every α ≥ 0).  Where every entry of
    A, B, C, K₀, K₁, P, γ₀ and the bounds is a float equal to a rational of denominator ≤ 10⁶
    (the drone's and the rescaled drone's data), PK₁ = νC', the cancellation
    P M_α + M_α'P + (γ₀ + 2αν)C'C = P M₀ + M₀'P + γ₀C'C (α a symbol) and the semidefiniteness
    (every principal minor) are checked exactly in sympy; otherwise numerically with
    :data:`LMI_TOL` and :data:`PNORM_TOL` (stated in ``checks``).

    Parameters
    ----------
    problem : Problem
        The problem (system (5), feedback coordinates F).
    observer : ConstantGainObserver, optional
        The family K(α) = K₀ + αK₁; default the paper's, K = (αI + A')C'.
    P : (n, n) array_like, optional
        The matrix of the error norm; default I (the paper's identity (10)).
    gamma0 : float, optional
        γ₀ ≥ 0 (default 0: non-increasing ‖ε‖_P at α = 0 is all Lemma 1 needs).

    Returns
    -------
    PNormConstants
        The constants and how each hypothesis was checked.

    Raises
    ------
    ValueError
        "not applicable: …" naming the hypothesis that fails ((i), (ii), no family, …), or a bad
        argument (P not a symmetric positive definite n × n matrix, γ₀ < 0).
    """
    s = problem.system
    n = s.n
    name = problem.name
    if s.p != 1:
        raise ValueError(f"not applicable to {name!r}: Lemma 1 in ‖·‖_P is implemented for one output "
                         f"(p = {s.p})")
    obs = ConstantGainObserver.paper(s) if observer is None else observer
    if not isinstance(obs, ConstantGainObserver):
        raise ValueError(f"observer must be a ConstantGainObserver; got {type(obs).__name__}")
    if obs.system is not s:
        raise ValueError(f"observer: it observes another system than {name!r}'s")
    if not obs.depends_on_alpha:
        raise ValueError(f"not applicable to {name!r}: the observer is a fixed gain K (K₁ = 0), not a "
                         "family K(α) = K₀ + αK₁; there is no α to raise")
    try:
        g0 = float(gamma0)
    except (TypeError, ValueError):
        raise ValueError(f"gamma0 must be a number ≥ 0; got gamma0={gamma0!r}") from None
    if not (math.isfinite(g0) and g0 >= 0):
        raise ValueError(f"gamma0 must be a number ≥ 0; got gamma0={gamma0!r}")
    F = list(problem.feedback_indices)
    Fc = [j for j in range(n) if j not in F]
    if len(F) != 2:
        raise ValueError(f"not applicable to {name!r}: the annulus certificate is planar; the feedback "
                         f"coordinates are {tuple(F)}")
    if np.any(obs.K1[F, :] != 0.0):
        raise ValueError(
            f"not applicable to {name!r}: (i) fails — (K₁)_F ≠ 0 ((K₁)_F = {obs.K1[F, 0].tolist()}), so "
            "the injection −(K(α)Cε)_F into the feedback coordinates grows with α"
            + (" (the feedback coordinates are all the coordinates)" if not Fc else ""))
    for nm, M in (("A", s.A), ("B", s.B)):
        leak = M[np.ix_(F, Fc)] if Fc else np.zeros((2, 0))
        if np.any(leak != 0.0):
            raise ValueError(f"not applicable to {name!r}: (ii) fails — rows {tuple(F)} of {nm} involve "
                             f"the coordinates {tuple(Fc)}, so ẑ_F is not the feedback system (9) plus "
                             "an injection")
    if P is None:
        Pm = np.eye(n)
    else:
        try:
            Pm = np.array(P, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"P must be a numeric {n} × {n} matrix; got {P!r:.80}") from None
        if Pm.shape != (n, n) or not np.all(np.isfinite(Pm)):
            raise ValueError(f"P must be a finite {n} × {n} matrix; got shape {Pm.shape}")
        if not np.allclose(Pm, Pm.T, rtol=1e-12, atol=1e-14):
            raise ValueError("P must be symmetric")
        Pm = 0.5 * (Pm + Pm.T)
    if not float(np.min(np.linalg.eigvalsh(Pm))) > 0:
        raise ValueError(f"P must be positive definite (λ_min = {float(np.min(np.linalg.eigvalsh(Pm))):.3g})")
    A, B, C = s.A, s.B, s.C
    K0, K1 = obs.K0, obs.K1
    Ct = C.T
    PK1 = Pm @ K1
    nu = float((C @ PK1)[0, 0] / (C @ Ct)[0, 0])
    scaleP = max(1.0, float(np.max(np.abs(Pm))))
    checks: dict[str, Any] = {"i_K1_F_zero": True, "ii_rows_F_closed": True}
    Q = {"P": _rational_matrix(Pm), "A": _rational_matrix(A), "B": _rational_matrix(B),
         "C": _rational_matrix(C), "K0": _rational_matrix(K0), "K1": _rational_matrix(K1)}
    bounds_q = [_simple_rational(s.u_min), _simple_rational(s.u_max), _simple_rational(g0)]
    exact = all(v is not None for v in Q.values()) and all(v is not None for v in bounds_q)
    if exact:
        Pq, Aq, Bq, Cq, K0q, K1q = (Q[k] for k in ("P", "A", "B", "C", "K0", "K1"))
        nuq = (Cq * Pq * K1q)[0, 0] / (Cq * Cq.T)[0, 0]
        if not (Pq * K1q - nuq * Cq.T).is_zero_matrix:
            raise ValueError(f"not applicable to {name!r}: PK₁ ≠ νC' (exactly); the family's K₁ is not "
                             "P⁻¹C'ν in this P-norm")
        if not nuq > 0:
            raise ValueError(f"not applicable to {name!r}: PK₁ = νC' with ν = {nuq} ≤ 0")
        al = sp.Symbol("alpha", positive=True)
        g0q = bounds_q[2]
        worst = []
        for uq in bounds_q[:2]:
            M0 = Aq + uq * Bq - K0q * Cq
            Ma = M0 - al * K1q * Cq
            lhs = Pq * Ma + Ma.T * Pq + (g0q + 2 * al * nuq) * Cq.T * Cq
            rhs = Pq * M0 + M0.T * Pq + g0q * Cq.T * Cq
            if not (lhs - rhs).applyfunc(sp.expand).is_zero_matrix:
                raise ValueError(f"not applicable to {name!r}: the α-terms do not cancel exactly")
            if not _psd_exact(-rhs):
                ev = float(np.max(np.linalg.eigvalsh(np.array(rhs, dtype=float))))
                raise ValueError(
                    f"not applicable to {name!r}: P M₀(u) + M₀(u)'P + γ₀C'C ⪯ 0 fails at u = {float(uq):g} "
                    f"(exactly; λ_max = {ev:.3g}): ‖ε‖_P is not non-increasing")
            worst.append(float(np.max(np.linalg.eigvalsh(np.array(rhs, dtype=float)))))
        nu = float(nuq)
        checks.update(method="exact sympy arithmetic (the data are rationals of denominator ≤ 10⁶): "
                             "PK₁ = νC', P M_α + M_α'P + (γ₀ + 2αν)C'C = P M₀ + M₀'P + γ₀C'C for a "
                             "symbol α, and −(P M₀ + M₀'P + γ₀C'C) ⪰ 0 at u_min, u_max by its principal "
                             "minors", tolerance="none (exact)", lmi_max_eigenvalue=worst, nu=str(nuq))
    else:
        resid = float(np.max(np.abs(PK1 - nu * Ct)))
        tol_k = PNORM_TOL * max(1.0, float(np.max(np.abs(PK1))))
        if not resid <= tol_k:
            raise ValueError(f"not applicable to {name!r}: PK₁ ≠ νC' (residual {resid:.3g} > {tol_k:.1g}); "
                             "the family's K₁ is not P⁻¹C'ν in this P-norm")
        if not nu > 0:
            raise ValueError(f"not applicable to {name!r}: PK₁ = νC' with ν = {nu:.3g} ≤ 0")
        worst = []
        for u in (s.u_min, s.u_max):
            M0 = A + u * B - K0 @ C
            S = Pm @ M0 + M0.T @ Pm + g0 * Ct @ C
            worst.append(float(np.max(np.linalg.eigvalsh(0.5 * (S + S.T)))))
        tol = LMI_TOL * scaleP
        if not max(worst) <= tol:
            raise ValueError(f"not applicable to {name!r}: P M₀(u) + M₀(u)'P + γ₀C'C ⪯ 0 fails at an input "
                             f"bound (λ_max = {max(worst):.3g} > {tol:.1g}): ‖ε‖_P is not non-increasing")
        checks.update(method="numerical (numpy eigenvalues): the data are not simple rationals",
                      tolerance=(f"λ_max(P M₀ + M₀'P + γ₀C'C) ≤ {tol:.1g} at u_min, u_max; "
                                 f"‖PK₁ − νC'‖_max ≤ {tol_k:.1g} (residual {resid:.3g})"),
                      lmi_max_eigenvalue=worst)
    W = float((C @ np.linalg.solve(Pm, Ct))[0, 0])
    c_at = []
    for u in (s.u_min, s.u_max):
        v = C @ (A + u * B - K0 @ C)
        c_at.append(math.sqrt(max(0.0, float((v @ np.linalg.solve(Pm, v.T))[0, 0])) / W))
    inj = (float(K0[F[0], 0]), float(K0[F[1], 0]))
    sw = math.sqrt(W)
    k = (abs(inj[0]) * sw, abs(inj[1]) * sw)
    return PNormConstants(P=Pm, nu=nu, W=W, mu=nu * W, c=max(c_at), c_at=(c_at[0], c_at[1]),
                          injection=inj, k=k, gamma0=g0, checks=checks)


def observability_at(problem: Problem) -> dict[str, Any]:
    """Whether (C, A + uB) is observable at u_min, u_max and u*, exactly (rank over ℚ).

    Output injection does not change observability, so this is (C, M_α(u)) for every α and every
    gain (Section 3.2 needs it at u*).

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    dict
        ``{"u=<value>": bool}`` for each of the three inputs and ``at_target`` (bool).
    """
    s = problem.system
    Cq = sp.Matrix([[sp.Rational(float(v)) for v in row] for row in s.C])
    out: dict[str, Any] = {}
    for u in (s.u_min, s.u_max, problem.u_target):
        Mq = sp.Matrix([[sp.Rational(float(v)) for v in row] for row in (s.A + u * s.B)])
        O = sp.Matrix.vstack(*[Cq * Mq**j for j in range(s.n)])
        out[f"u={u:g}"] = bool(O.rank() == s.n)
    out["at_target"] = out[f"u={problem.u_target:g}"]
    return out


# ---------------------------------------------------------------------------------------------
# The certificate
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SemiGlobalCertificate:
    """The Section 3.3 chain for (problem, law, B): R, dist, τ, m, G → α₀, with ``verify()``.

    B = {(ẑ(0), z(0)) : z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k, ‖ẑ(0) − z(0)‖_P ≤ ψ} with D_k = {V ≤ c_in}
    (it contains the disc x̄² + ȳ² ≤ ``level`` when V is the constructed W); P = I for the
    paper's family.

    Attributes
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    lyapunov : CellLyapunovCertificate
        The annulus certificate (m, G).
    psi : float
        ψ.
    level : float or None
        The disc level c (constructed W).
    levels : (float, float)
        (c_in, c_out).
    R : float
        Bound of the field of (8) on D_{k+1} × {|ε₁| ≤ ψ}.
    dist : float
        Lower bound of dist(D_k, ∁D_{k+1}).
    tau : float
        τ = dist/(R + 1).
    m : float
        inf −L_f V.
    G : float
        sup |∂V/∂x̃|.
    k1 : float
        Injection gain k_eff (the paper's k₁ = 2; module docstring).
    c1 : float
        Lemma 1's c₁ (c of the P-norm chain).
    alpha_0 : float
        The certified threshold α₀.
    status : str
        ``ok`` or ``failed``.
    message : str
        Why it failed.
    ingredients : dict
        Every number with method and tolerance.
    checks : dict
        Exact structure checks and Section 3.1.
    solve_time_s : float
        Wall time.
    R_cell : int
        Index of the cell realizing R.
    observer : ConstantGainObserver or None
        The family K(α) = K₀ + αK₁; None: the paper's, K = (αI + A')C'.
    P : (n, n) ndarray or None
        The matrix of the error norm; None: I (identity (10)).
    mu : float
        μ = νλ_min(CP⁻¹C'): Lemma 1's rate is αμ (1 for the paper's family).
    injection : (float, float)
        (K₀)_F, the injection of Cε into the feedback coordinates ((2, 0) for (8)).
    gamma0 : float
        γ₀ ≥ 0 of P M₀ + M₀'P ⪯ −γ₀C'C at both bounds.
    pnorm : dict or None
        The P-norm constants and their checks (:class:`PNormConstants`), for a family given
        explicitly (None for the paper's default).
    """

    problem: Problem
    law: FeedbackLaw
    lyapunov: CellLyapunovCertificate
    psi: float
    level: float | None
    levels: tuple[float, float]
    R: float
    dist: float
    tau: float
    m: float
    G: float
    k1: float
    c1: float
    alpha_0: float
    status: str
    message: str
    ingredients: dict[str, Any] = field(default_factory=dict)
    checks: dict[str, Any] = field(default_factory=dict)
    solve_time_s: float = 0.0
    R_cell: int = -1
    observer: ConstantGainObserver | None = None
    P: np.ndarray | None = None
    mu: float = 1.0
    injection: tuple[float, float] = (2.0, 0.0)
    gamma0: float = 0.0
    pnorm: dict[str, Any] | None = None

    @property
    def is_paper_default(self) -> bool:
        """Whether this is the paper's family in ‖·‖ (no family and no P given)."""
        return self.observer is None and self.P is None

    @property
    def guarantee(self) -> str:
        c_in, c_out = self.levels
        if not self.is_paper_default:
            return (f"for every α > α₀ = {self.alpha_0:.6g}: every solution of (7) with the family "
                    "K(α) = K₀ + αK₁, z(0) ∈ 𝒵, "
                    f"Π(ẑ(0)) ∈ D_k = {{V ≤ {c_in:.6g}}} and ‖ẑ(0) − z(0)‖_P ≤ ψ = {self.psi:g} keeps "
                    f"Π(ẑ(t)) ∈ D_{{k+1}} = {{V ≤ {c_out:.6g}}} and ‖ε(t)‖_P ≤ ψ for all t ≥ 0 (bounded, "
                    "Section 3.3 with Lemma 1 in ‖·‖_P); it then converges to the target by Sections "
                    "3.2 and 3.1 (GAS of (9) for the law, (C, A + u*B) observable, local asymptotic "
                    "stability)")
        return (f"for every α > α₀ = {self.alpha_0:.6g}: every solution of (7) with z(0) ∈ 𝒵, "
                f"Π(ẑ(0)) ∈ D_k = {{V ≤ {c_in:.6g}}} and ‖ẑ(0) − z(0)‖ ≤ ψ = {self.psi:g} keeps "
                f"Π(ẑ(t)) ∈ D_{{k+1}} = {{V ≤ {c_out:.6g}}} and ‖ε(t)‖ ≤ ψ for all t ≥ 0 (bounded, "
                "Section 3.3); it then converges to P* by Sections 3.2 and 3.1 (GAS of (9) for the "
                "law, observability at u_max, local asymptotic stability)")

    def verify(self, full: bool = False) -> Verdict:
        """Independent re-check of the chain.

        (a) the P-norm constants (k_eff, c, μ, the injection) recomputed from the problem, the
            family and P (:func:`pnorm_constants`; for the paper's default k₁ = 2, c₁ = 2, μ = 1
            come out of the drone's matrices, they are not assumed) and compared;
        (b) the Lyapunov certificate's own ``verify()`` (exact tiling + mpmath.iv on its cells),
            and the chain's m ≤ its certified m, G ≥ its certified G, and k₁G ≥ k₁'G + k₂'·sup |∇V|
            for the recomputed injection (k₁', k₂') (interval arithmetic);
        (c) R on the 32 cells of D_{k+1} with the largest numpy bound and 32 random ones,
            re-evaluated with ``mpmath.iv`` (all cells with ``full=True``), must not exceed R;
        (d) dist, τ and the inequality k₁Gψ·sup_{t>τ} b_{αμ}(t)/ψ ≤ m at α = α₀ re-evaluated in
            ``mpmath.iv`` arithmetic (exp enclosed by mpmath's interval exp, αμ enclosed).

        Margin: (m − k₁Gψ·bound(α₀))/m (≥ 0 when the chain holds; ≈ 1e−9 by construction of α₀).

        Parameters
        ----------
        full : bool, optional
            Re-check every cell (of the Lyapunov certificate and of R) instead of a sample.

        Returns
        -------
        Verdict
            The chain's verdict; an error during the check is a failed verdict.
        """
        method = "Lyapunov cell verify + mpmath.iv re-evaluation of R, dist, τ and the α₀ inequality"
        if self.status != "ok":
            return Verdict(False, None, method, f"certificate status {self.status}: {self.message}")
        try:
            from mpmath import iv, mpf

            iv.prec = 53
            # the chain's own m, G, k₁, c₁, μ are not believed: m, G must be what the Lyapunov
            # certificate proves, k₁, c₁, μ and the injection are recomputed from the problem
            pc = pnorm_constants(self.problem, self.observer, self.P, gamma0=self.gamma0)
            for nm, mine, theirs in (("c₁", self.c1, pc.c),
                                     ("μ", self.mu, pc.mu), ("injection x̃", self.injection[0],
                                                              pc.injection[0]),
                                     ("injection ỹ", self.injection[1], pc.injection[1])):
                if not math.isclose(mine, theirs, rel_tol=1e-12, abs_tol=1e-15):
                    return Verdict(False, -1.0, method,
                                   f"{nm} = {mine}, but the problem and the family give {nm} = {theirs}")
            lm, lg = self.lyapunov.m, self.lyapunov.G
            if pc.along_x:
                if not math.isclose(self.k1, pc.k[0], rel_tol=1e-12, abs_tol=1e-15):
                    return Verdict(False, -1.0, method, f"k₁ = {self.k1}, but the problem and the "
                                                        f"family give k₁ = {pc.k[0]}")
            else:
                need = (iv.mpf(pc.k[0]) * iv.mpf(lg) + iv.mpf(pc.k[1]) * iv.mpf(self.lyapunov.grad_sup))
                if not mpf((iv.mpf(self.k1) * iv.mpf(self.G)).a) >= mpf(need.b):
                    return Verdict(False, -1.0, method, f"k_eff·G = {self.k1 * self.G} is below the "
                                                        "injection's k₁G + k₂ sup|∇V|")
            if not (math.isfinite(self.m) and self.m <= lm * (1 + 1e-12)):
                return Verdict(False, -1.0, method,
                               f"m = {self.m} exceeds the Lyapunov certificate's m = {lm}")
            if not (math.isfinite(self.G) and self.G >= lg * (1 - 1e-12)):
                return Verdict(False, -1.0, method,
                               f"G = {self.G} is below the Lyapunov certificate's G = {lg}")
            if tuple(self.levels) != tuple(self.lyapunov.levels):
                return Verdict(False, -1.0, method, "the chain's levels are not the Lyapunov certificate's")
            vl = self.lyapunov.verify(full=full)
            if not vl.verified:
                return Verdict(False, vl.margin, method, f"Lyapunov certificate: {vl.message}",
                               {"lyapunov": vl.to_dict()})
            Rchk = _R_mp_check(self, full=full, k=pc.k)
            if not Rchk["ok"]:
                return Verdict(False, -1.0, method, Rchk["message"], {"R": Rchk})
            iv.prec = 53
            c_in, c_out = self.levels
            dist_iv = (iv.mpf(c_out) - iv.mpf(c_in)) / iv.mpf(self.lyapunov.grad_sup)
            if not mpf(self.dist) <= mpf(dist_iv.a):
                return Verdict(False, -1.0, method, f"dist {self.dist} exceeds its recomputation {dist_iv}")
            tau_iv = iv.mpf(self.dist) / (iv.mpf(self.R) + 1)
            if not mpf(self.tau) <= mpf(tau_iv.a):
                return Verdict(False, -1.0, method, f"tau {self.tau} exceeds its recomputation {tau_iv}")
            if self.k1 == 0.0:  # no injection: V̇ ≤ −m on the annulus whatever α
                lhs = iv.mpf(0)
            else:
                lhs = iv.mpf(self.k1) * iv.mpf(self.G) * iv.mpf(self.psi) * _lemma1_bound_iv(
                    self.alpha_0, self.tau, self.c1, rate_factor=self.mu)
            hi = mpf(lhs.b)
            margin = float((mpf(self.m) - hi) / mpf(self.m))
            ok = hi <= mpf(self.m)
            det = {"lyapunov": vl.to_dict(), "R": Rchk, "alpha_inequality_lhs_sup": float(hi),
                   "m": self.m}
            return Verdict(bool(ok), margin, method,
                           "chain verified" if ok else "k1 G psi bound(alpha_0) exceeds m", det)
        except Exception as exc:  # noqa: BLE001 - reported
            return Verdict(False, None, method, f"verification error: {type(exc).__name__}: {exc}")

    def to_dict(self, verdict: Verdict | None = None) -> dict[str, Any]:
        """JSON-ready description of the chain and its verification.

        Parameters
        ----------
        verdict : Verdict, optional
            A verdict already computed (default: :meth:`verify` runs now).

        Returns
        -------
        dict
            α₀ and every ingredient, the guarantee, the checks and the verification.
        """
        v = self.verify() if verdict is None else verdict
        out = {
            "alpha_0": self.alpha_0, "R": self.R, "tau": self.tau, "dist": self.dist, "m": self.m,
            "G": self.G, "levels": list(self.levels), "level": self.level, "psi": self.psi,
            "k1": self.k1, "c1": self.c1, "V": str(self.lyapunov.V), "law": self.law.name,
            "status": self.status, "message": self.message, "guarantee": self.guarantee,
            "ingredients": self.ingredients, "checks": self.checks,
            "lyapunov": {k: val for k, val in self.lyapunov.summary().items() if k != "grid"},
            "verified": v.verified, "verification": v.to_dict(), "solve_time_s": self.solve_time_s,
        }
        if not self.is_paper_default:  # the paper's default keeps its keys (certificate.json)
            out["pnorm"] = {**(self.pnorm or {}), "mu": self.mu, "injection": list(self.injection),
                            "gamma0": self.gamma0,
                            "observer": None if self.observer is None else self.observer.to_dict()}
        return out


def _R_cells(cert: CellLyapunovCertificate, psi: float, k: tuple[float, float]) -> tuple[np.ndarray, int]:
    """Upper bounds of ‖f(w, u) − k ε₁‖ per cell of D_{c_out}, |ε₁| ≤ ψ (numpy intervals)."""
    ff = feedback_field(cert.problem)
    mask = cert.classes != CLASS_OUTSIDE
    idx = np.flatnonzero(mask)
    xlo, xhi, ylo, yhi = cert.leaf_boxes(mask)
    X, Y = Interval(xlo, xhi), Interval(ylo, yhi)
    ulo, uhi = cert.law.interval(xlo, xhi, ylo, yhi)
    U = Interval(np.asarray(ulo, float), np.asarray(uhi, float))
    fn = compile_interval(list(ff.f0) + list(ff.f1), [XT, YT])
    f0x, f0y, f1x, f1y = fn(X, Y)
    F1 = f0x + U * f1x
    F2 = f0y + U * f1y
    P = Interval.point(np.full(len(idx), float(psi)))
    a1 = F1.abs() + Interval.point(abs(k[0])) * P
    a2 = F2.abs() + Interval.point(abs(k[1])) * P
    Rb = (a1.sqr() + a2.sqr()).sqrt().hi
    return Rb, idx


def _R_mp_check(sg: SemiGlobalCertificate, full: bool = False, n: int = 32,
                k: tuple[float, float] | None = None) -> dict[str, Any]:
    """R re-evaluated in mpmath.iv on a sample of cells (all with ``full``); k = (k₁, k₂) per unit ψ."""
    from mpmath import iv, mpf

    cert = sg.lyapunov
    kk = (sg.k1, 0.0) if k is None else (float(k[0]), float(k[1]))
    ff = feedback_field(sg.problem)
    Rb, idx = _R_cells(cert, sg.psi, kk)
    if full:
        pick = np.arange(len(idx))
    else:
        rng = np.random.default_rng(1)
        pick = np.unique(np.concatenate([np.argsort(Rb)[::-1][:n],
                                         rng.choice(len(idx), size=min(n, len(idx)), replace=False)]))
    xlo, xhi, ylo, yhi = cert.leaf_boxes(idx[pick])
    ulo, uhi = cert.law.interval(xlo, xhi, ylo, yhi)
    fs = [sp.lambdify([XT, YT], e, modules=[{"sqrt": iv.sqrt}, "mpmath"]) for e in (*ff.f0, *ff.f1)]
    iv.prec = 53
    worst = -math.inf
    for j in range(len(pick)):
        X = iv.mpf([xlo[j], xhi[j]])
        Y = iv.mpf([ylo[j], yhi[j]])
        U = iv.mpf([ulo[j], uhi[j]])
        vals = [iv.mpf(0) + f(X, Y) for f in fs]
        F1 = vals[0] + U * vals[2]
        F2 = vals[1] + U * vals[3]
        m1 = max(abs(mpf(F1.a)), abs(mpf(F1.b))) + abs(kk[0]) * mpf(sg.psi)
        m2 = max(abs(mpf(F2.a)), abs(mpf(F2.b)))
        if kk[1] != 0.0:
            m2 = m2 + abs(kk[1]) * mpf(sg.psi)
        Rj = iv.sqrt(iv.mpf(m1) ** 2 + iv.mpf(m2) ** 2)
        worst = max(worst, float(mpf(Rj.b)))
    ok = worst <= sg.R
    return {"ok": bool(ok), "checked_cells": int(len(pick)), "max_recomputed": worst, "R": sg.R,
            "message": "" if ok else f"mpmath R bound {worst} exceeds stored R {sg.R}"}


def default_law(problem: Problem) -> FeedbackLaw:
    """The law the semi-global certificate uses by default: designkit's recommended law.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    FeedbackLaw
        :func:`designkit.feedback.recommended_law` of ``problem``.

    Raises
    ------
    ValueError
        If the recommended law cannot be built for ``problem`` (no silent switch to another law).
    """
    return recommended_law(problem)


def semiglobal_certificate(
    problem: Problem,
    law: FeedbackLaw,
    *,
    psi: float,
    level: float | None = None,
    certificate: LyapunovCertificate | None = None,
    outer_level: float | None = None,
    outer_ratio: float | None = None,
    quick: bool = False,
    family: str = "auto",
    observer: ConstantGainObserver | None = None,
    P: Any = None,
    gamma0: float = 0.0,
) -> SemiGlobalCertificate:
    """Compute α₀ of Theorem 2 for B = {Π(ẑ(0)) ∈ D_k, ‖ε(0)‖_P ≤ ψ} (module docstring).

    Either ``level`` = c (the constructed strict W is used: D_k ⊇ {x̄² + ȳ² ≤ c}, D_{k+1} from
    ``outer_level`` (W units), ``outer_ratio`` = c_out/c_in, or the ratio optimized for α₀), or a
    ``certificate`` (any LyapunovCertificate: its V and levels are re-certified by cells unless it
    is already a cell certificate).  ``family`` selects the strict construction ("auto", "beta",
    "harmonic"; see :func:`certify_strict_lyapunov`).  ``observer`` and ``P`` select the gain
    family and the error norm: both None is the paper's family in ‖·‖ (the drone's numbers);
    otherwise Lemma 1 in ‖·‖_P (:func:`pnorm_constants`: α₀ = a₀/μ with the rescaled chain's
    threshold a₀).  Bad arguments, and a family or problem to which the P-norm chain does not
    apply, raise ValueError with the reason; numerical failure gives ``status="failed"``.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    psi : float
        ψ > 0: ‖ẑ(0) − z(0)‖_P ≤ ψ in B.
    level : float, optional
        c: the disc {x̄² + ȳ² ≤ c} inside D_k (constructed W).
    certificate : LyapunovCertificate, optional
        A given Lyapunov certificate instead of the constructed W.
    outer_level : float, optional
        c_out in W units.
    outer_ratio : float, optional
        q = c_out/c_in.
    quick : bool, optional
        Coarser construction, and the local-stability check skipped.
    family : {"auto", "beta", "harmonic"}, optional
        The strict construction.
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁ (default the paper's, K = (αI + A')C').
    P : (n, n) array_like, optional
        The matrix of the non-increasing error norm (default I).
    gamma0 : float, optional
        γ₀ ≥ 0 of P M₀(u) + M₀(u)'P ⪯ −γ₀C'C at both bounds (default 0).

    Returns
    -------
    SemiGlobalCertificate
        Status ``"ok"`` with α₀ and every ingredient, or ``"failed"`` with the reason.

    Raises
    ------
    ValueError
        If ``psi``, ``law``, ``level``/``certificate``, ``observer``/``P`` are invalid, or the
        P-norm chain does not apply ("not applicable: …", naming (i), (ii) or the missing family).
    """
    t0 = time.perf_counter()
    try:
        p = float(psi)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"psi must be a positive number; got psi={psi!r}") from exc
    if not (math.isfinite(p) and p > 0):
        raise ValueError(f"psi must be a positive number; got psi={psi!r}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")
    default = observer is None and P is None
    pc = pnorm_constants(problem, observer, P, gamma0=gamma0)  # ValueError: not applicable, why
    ff = feedback_field(problem, observer)
    if default and ff.inj[1] != 0:
        raise ValueError(f"problem {problem.name!r}: the injection (K)_idx = {ff.inj} has a second "
                         "component; the bound is implemented for injection along x̃ as in (8)")
    c1 = float(pc.c)
    mu = float(pc.mu)
    es = error_structure(problem) if default else error_structure(problem, observer, pc.P, pc.gamma0)
    if certificate is None:
        if level is None:
            raise ValueError("give level (the disc x̄² + ȳ² ≤ level inside D_k) or a certificate")
        cert = certify_strict_lyapunov(problem, law, level, p, outer_level=outer_level,
                                       outer_ratio=outer_ratio, quick=quick, family=family)
    elif isinstance(certificate, CellLyapunovCertificate):
        cert = certificate
    elif isinstance(certificate, LyapunovCertificate):
        cert = certify_lyapunov_cells(problem, law, certificate.V, certificate.levels)
    else:
        raise ValueError(f"certificate must be a LyapunovCertificate; got {type(certificate).__name__}")
    checks: dict[str, Any] = {"error_structure": es}
    try:
        if quick:
            raise RuntimeError("skipped in quick mode")
        loc = (local_stability(problem, law, alpha=1.0) if default else
               local_stability(problem, law, alpha=1.0, observer=observer))
        checks["local"] = {"status": loc.status, "conclusion": loc.conclusion,
                           "source": "designkit.certificates.local.local_stability"}
    except Exception as exc:  # noqa: BLE001 - reported
        checks["local"] = {"status": "not available", "message": f"{type(exc).__name__}: {exc}"}
    extra: dict[str, Any] = {} if default else {
        "observer": observer, "P": pc.P if P is not None else None, "mu": mu,
        "injection": pc.injection, "gamma0": pc.gamma0, "pnorm": pc.to_dict()}
    if default:
        extra = {"injection": pc.injection}
    G_eff = cert.G
    k1 = pc.k_eff(cert.G, cert.grad_sup) if (pc.along_x or cert.G > 0) else math.inf

    def _fail(msg: str) -> SemiGlobalCertificate:
        return SemiGlobalCertificate(
            problem=problem, law=law, lyapunov=cert, psi=p, level=level, levels=cert.levels,
            R=math.nan, dist=math.nan, tau=math.nan, m=cert.m, G=G_eff, k1=k1, c1=c1,
            alpha_0=math.inf, status="failed", message=msg, checks=checks,
            solve_time_s=time.perf_counter() - t0, **extra)

    if cert.status != "verified_bound" or not cert.m > 0:
        return _fail(f"no strict Lyapunov bound on the annulus ({cert.status}): {cert.message}")
    if cert.leaves is None:
        return _fail("the Lyapunov certificate has no cells")
    Rb, idx = _R_cells(cert, p, pc.k)
    R = float(np.max(Rb))
    R_cell = int(idx[int(np.argmax(Rb))])
    c_in, c_out = cert.levels
    dist = float(((Interval.point(c_out) - Interval.point(c_in)) / Interval.point(cert.grad_sup)).lo)
    tau = float((Interval.point(dist) / (Interval.point(R) + 1.0)).lo)
    if k1 == 0.0:  # no injection into the feedback coordinates: V̇ ≤ −m whatever α
        a0 = 0.0
    else:
        a_rate = alpha_threshold(m=cert.m, G=G_eff, psi=p, tau=tau, k1=k1, c1=c1)
        a0 = a_rate if mu == 1.0 else a_rate / mu
    ann = cert.classes == CLASS_ANNULUS
    ingredients = {
        "R": {"value": R, "method": "interval cells covering D_{k+1} (numpy outward rounding), "
                                    "|u ỹ + 1| + 2ψ and |u x̃| enclosed per cell, u by law.interval",
              "tolerance": f"upper bound; cells of side ≤ {cert.grid.get('h0', math.nan):.3g}",
              "cells": int(len(idx))},
        "dist": {"value": dist, "method": "(c_out − c_in)/sup_annulus |∇V|, sup |∇V| by interval cells",
                 "tolerance": "lower bound", "grad_sup": cert.grad_sup},
        "tau": {"value": tau, "method": "dist/(R + 1), rounded down", "tolerance": "lower bound"},
        "m": {"value": cert.m, "method": cert.method, "tolerance":
              f"true inf −L_f V ∈ [{cert.m:.6g}, {cert.m_sampled:.6g}] (sampled min at cell centres)",
              "cells": int(ann.sum())},
        "G": {"value": cert.G, "method": cert.method, "tolerance":
              f"true sup |∂V/∂x̃| ∈ [{cert.G_sampled:.6g}, {cert.G:.6g}]"},
        "alpha_0": {"value": a0, "method": "Brent root of k1 G ψ sup_{t>τ} b_α(t)/ψ = m (closed form "
                                           "when m ≥ k1 G ψ), moved up 1e-9 relative",
                    "tolerance": "upper bound of the exact threshold for the certified m, G, τ"},
    }
    if not default:
        ingredients["R"]["method"] = (
            "interval cells covering D_{k+1} (numpy outward rounding), |f₁| + k₁ψ and |f₂| + k₂ψ "
            f"enclosed per cell with k = |(K₀)_F| W^(1/2) = {list(pc.k)}, u by law.interval")
        if not pc.along_x:
            ingredients["k_eff"] = {"value": k1, "method": "k₁ + k₂·sup|∇V|/G, moved up 1e-12 relative (the "
                                    "injection has two components)", "tolerance": "upper bound"}
        ingredients["alpha_0"]["method"] = (
            "α₀ = a₀/μ, a₀ the Brent root of k_eff G ψ sup_{t>τ} b_a(t)/ψ = m with c (closed form "
            "when m ≥ k_eff G ψ), moved up 1e-9 relative")
        ingredients["pnorm"] = {"value": {"mu": mu, "c": c1, "k_eff": k1, "W": pc.W, "nu": pc.nu},
                                "method": pc.checks.get("method"),
                                "tolerance": pc.checks.get("tolerance")}
    status, msg = "ok", ""
    if not math.isfinite(a0):
        status, msg = "failed", "no finite α₀ (m, G or τ degenerate)"
    elif default and not (es["identity_10"] and es["row1_diag_is_minus_alpha"]
                          and es["row1_offdiag_alpha_free"]):
        status, msg = "failed", "the error dynamics do not have the structure of (10)/Lemma 1"
    elif not default and not es["observability"]["at_target"]:
        status, msg = "failed", ("(C, A + u*B) is not observable: a bounded solution need not have "
                                 "ε → 0 (Section 3.2)")
    return SemiGlobalCertificate(
        problem=problem, law=law, lyapunov=cert, psi=p, level=level, levels=cert.levels, R=R,
        dist=dist, tau=tau, m=cert.m, G=G_eff, k1=k1, c1=c1, alpha_0=a0, status=status,
        message=msg, ingredients=ingredients, checks=checks, solve_time_s=time.perf_counter() - t0,
        R_cell=R_cell, **extra)
