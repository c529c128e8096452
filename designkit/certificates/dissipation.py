"""A sharper certified α₀ for Theorem 2 from the dissipation identity (10) (an L²-gain argument).

Setting (paper's notation, Section 3.3).  Along (8) the estimate w = Π(ẑ) = (ẑ₂, ẑ₃) obeys
ẇ = f(w) − (k₁ε₁, 0) with f the closed loop (9) and k₁ = 2 (the only injection into the feedback
coordinates, independent of α), and ε obeys ε̇ = (A + uB − KC)ε.  Let W be a Lyapunov function of
(9) with levels c_in < c_out, D_k = {W ≤ c_in}, D_{k+1} = {W ≤ c_out}, and on the annulus
𝒜 = D_{k+1} \\ int D_k write ℓ = −L_f W and g = ∂W/∂x̃ (the paper's ∂V/∂x̃₁).

The argument, step by step, with what each step rests on:


**(i)** **Dissipation.**  (10): ½ d‖ε‖²/dt = −α ε₁² for every input u (sym(A + uB − KC) = −αC'C is
affine in u and checked exactly on the segment [u_min, u_max] by
:func:`designkit.certificates.semiglobal.error_structure`).  Hence ‖ε(t)‖ ≤ ‖ε(0)‖ ≤ ψ and,
for every t₀ ≥ 0,  ∫_{t₀}^∞ ε₁² dt ≤ ‖ε(t₀)‖²/(2α) ≤ ψ²/(2α)  (exact identity on [t₀, T],
‖ε(T)‖² ≥ 0 dropped).  ψ bounds the Euclidean norm ‖ε(0)‖ (Lemma 1's hypothesis); the
paper's K ⊂ [−ψ, ψ]³ × D_k only gives ‖ε(0)‖ ≤ √3 ψ, so for that set use √3 ψ here.

**(ii)** **Pointwise growth.**  dW(w)/dt = −ℓ − k₁ε₁g ≤ −ℓ + k₁|g||ε₁|.  For ℓ > 0 and |ε₁| ≤ ψ
(from (i)), the best constant κ with −ℓ + k₁|g||e| ≤ κe² for all 0 < |e| ≤ ψ is::

    κ_ψ(g, ℓ) = (k₁g)²/(4ℓ)            if k₁|g|ψ ≥ 2ℓ   (AM–GM, equality at |e| = 2ℓ/(k₁|g|)),
                (k₁|g|ψ − ℓ)/ψ²         otherwise        (the maximum at |e| = ψ; ≤ 0 when
                                                         ℓ ≥ k₁|g|ψ: W cannot grow at all).

κ_ψ ≤ (k₁g)²/(4ℓ) = g²/ℓ for the drone (the hint's κ), it increases with |g| and decreases with
ℓ, so an upper bound of |g| and a lower bound of ℓ over a cell give an upper bound of κ_ψ.
Where ℓ ≤ 0 no finite κ exists (κ = +∞, the band then contributes nothing below).

**(iii)** **Bands.**  Split [c_in, c_out] into bands c_in = c₀ < c₁ < … < c_N = c_out (δ_j = c_{j+1} −
c_j) and let κ_j ≥ sup κ_ψ over 𝒜 ∩ {c_j ≤ W ≤ c_{j+1}} (interval cells: every cell whose
enclosure of W meets the band counts).  Suppose a solution with w(0) ∈ D_k has W(w(t₁)) >
c_out.  Let s'_j be the first time in [0, t₁] with W = c_{j+1} and s_j the last time before
s'_j with W = c_j (both exist by continuity since W(w(0)) ≤ c_in = c₀; this is where the
inner boundary enters: the crossing of band j starts on its lower edge, whatever happened
inside D_k before).  On [s_j, s'_j] the estimate stays in band j, so δ_j ≤ κ_j ∫_{s_j}^{s'_j}
ε₁² dt.  The intervals [s_j, s'_j] are disjoint (s_{j+1} ≥ s'_j), so summing over the bands
with finite κ_j > 0::

    Φ := Σ_j δ_j/κ_j ≤ ∫_0^∞ ε₁² dt ≤ ψ²/(2α).

A band with κ_j ≤ 0 cannot be crossed upwards at all (W is non-increasing there): then no
solution from B ever leaves D_{k+1}, for every α > 0.

**(iv)** **Threshold.**  Therefore for every α > α₀ := ψ²/(2Φ) (and for every α > 0 when some
κ_j ≤ 0) every solution of (7) with z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k and ‖ẑ(0) − z(0)‖ ≤ ψ keeps
Π(ẑ(t)) ∈ D_{k+1} and ‖ε(t)‖ ≤ ψ for all t ≥ 0 — it is bounded; convergence to P* then follows
from Sections 3.2 and 3.1 exactly as for the paper's bound.  With one band this is the hint's
α₀ = κψ²/(2δ); more bands give the harmonic mean of κ over the levels instead of its maximum
(a larger Φ, never a smaller one: splitting a band cannot raise either part's κ).  No τ, no
bound R on the velocity and no pointwise Lemma 1 are needed.

**(v)** **Choice of levels.**  Φ only grows when c_out grows (bands are added), so a larger D_{k+1}
certifies a smaller α₀ for the same D_k — at the price of a weaker "bounded" statement.  The
levels are therefore an input (``outer_ratio`` = c_out/c_in, default 2 as the paper's chain).

Tolerances.  Each per-cell number is an outward-rounded interval bound (numpy, ½ ulp per
operation widened by one ulp) on the cells of :mod:`designkit.certificates.cells`, refined where a
cell's κ exceeds the sampled maximum of its band by more than 1/θ; the true κ_j lies in
[κ̂_j, κ_j] with κ̂_j the maximum of κ_ψ at the sampled cell centres of the band (reported).  Φ and
α₀ are evaluated in outward-rounded arithmetic and α₀ is moved up by 1e−9 relative so that the
strict inequality α > ψ²/(2Φ) holds at the returned value.  :meth:`DissipationCertificate.verify`
re-checks the cover exactly (integer cell indices), re-evaluates the cells that define every κ_j
(and random ones, or all with ``full=True``) with ``mpmath.iv`` and recomputes α₀ from the κ_j in
``mpmath.iv`` arithmetic.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from mpmath import iv, mpf

from designkit.certificates.base import Verdict
from designkit.certificates.cells import (
    CLASS_ANNULUS,
    CLASS_INNER,
    CLASS_OUTSIDE,
    CellLyapunovCertificate,
    _Engine,
    _leaf_boxes,
    certify_lyapunov_cells,
    derived_expressions,
)
from designkit.certificates.feedback_field import XT, YT, feedback_field
from designkit.certificates.intervals import Interval, compile_mpmath_iv
from designkit.certificates.semiglobal import error_structure
from designkit.certificates.strict import harmonic_h_range, harmonic_lyapunov_candidate
from designkit.certificates.strict_search import certify_strict_lyapunov
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = [
    "ARGUMENT",
    "kappa_psi",
    "kappa_upper",
    "band_alpha0",
    "DissipationCertificate",
    "choose_kappa_harmonic",
    "certify_kappa_lyapunov",
    "dissipation_certificate",
]


#: The argument of the module docstring as (step, inequality, what it rests on, tolerance) — the
#: page prints it as a table.
ARGUMENT: tuple[tuple[str, str, str, str], ...] = (
    ("(i) dissipation", "d‖ε‖²/dt = −2αε₁²  ⇒  ‖ε(t)‖ ≤ ψ and ∫_{t₀}^∞ ε₁² dt ≤ ψ²/(2α)",
     "identity (10): sym(A + uB − KC) = −αC'C for every u ∈ [u_min, u_max]",
     "exact (sympy, affine in u, checked at both ends)"),
    ("(ii) pointwise growth", "dW/dt = −ℓ − k₁ε₁g ≤ κ_ψ(g, ℓ) ε₁² for |ε₁| ≤ ψ, ℓ > 0",
     "AM–GM k₁|g||e| ≤ ℓ + (k₁g)²e²/(4ℓ); the edge |e| = ψ when k₁|g|ψ < 2ℓ",
     "exact inequality; κ_ψ is the sharp constant (brute-force test)"),
    ("(ii') cell bound", "κ_ψ ≤ κ_ψ(sup|g|, inf ℓ) on a cell",
     "κ_ψ increases with |g|, decreases with ℓ",
     "outward-rounded numpy intervals, re-evaluated in mpmath.iv; true κ_j ∈ [κ̂_j, κ_j]"),
    ("(iii) band crossing", "δ_j ≤ κ_j ∫_{s_j}^{s'_j} ε₁² dt,  Σ_j δ_j/κ_j ≤ ∫_0^∞ ε₁² dt",
     "continuity of W(ẑ(t)); the crossings of the bands are disjoint; W(Π(ẑ(0))) ≤ c_in",
     "exact"),
    ("(iv) threshold", "α > α₀ = ψ²/(2Φ), Φ = Σ δ_j/κ_j  ⇒  Π(ẑ(t)) ∈ D_{k+1} for all t ≥ 0",
     "(i) + (iii); convergence then by Sections 3.2 and 3.1",
     "Φ rounded down, α₀ rounded up and moved up by 1e−9 relative (α = α₀ is covered)"),
)


# ---------------------------------------------------------------------------------------------
# Step (ii): the growth constant
# ---------------------------------------------------------------------------------------------


def kappa_psi(g: Any, ell: Any, psi: float, k1: float = 2.0) -> np.ndarray:
    """κ_ψ(g, ℓ) of step (ii): the smallest κ with −ℓ + k₁|g||e| ≤ κe² for all 0 < |e| ≤ ψ.

    Parameters
    ----------
    g : array_like
        ∂W/∂x̃ (only |g| matters).
    ell : array_like
        ℓ = −L_f W; must be > 0 (where ℓ ≤ 0 the result is +∞).
    psi : float
        ψ ≥ ‖ε(0)‖ ≥ |ε₁(t)| (by (10)).
    k1 : float
        Injection gain of (8) into ẑ₂ (2 for the drone).

    Returns
    -------
    numpy.ndarray
        (k₁g)²/(4ℓ) where k₁|g|ψ ≥ 2ℓ, else (k₁|g|ψ − ℓ)/ψ² (float arithmetic, not rounded).

    Raises
    ------
    ValueError
        If ``psi`` or ``k1`` is not a positive finite number.
    """
    _check_pos(psi, "psi")
    _check_pos(k1, "k1")
    a = k1 * np.abs(np.asarray(g, float))
    ell = np.asarray(ell, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(a * psi >= 2 * ell, a * a / (4 * ell), (a * psi - ell) / psi**2)
    return np.where(ell > 0, out, np.inf)


def kappa_upper(g_sup: np.ndarray, ell_inf: np.ndarray, psi: float, k1: float = 2.0) -> np.ndarray:
    """A rigorous upper bound of κ_ψ over a cell from sup |g| and inf ℓ on it (outward rounding).

    κ_ψ increases with |g| and decreases with ℓ (step (ii)), so κ_ψ(g_sup, ell_inf) bounds it
    over the cell.  The branch is taken only when the interval comparison k₁g_supψ vs 2ℓ_inf is
    decided; otherwise the AM–GM branch, which dominates both, is used.  +∞ where ℓ_inf ≤ 0.

    Parameters
    ----------
    g_sup : numpy.ndarray
        Upper bounds of |∂W/∂x̃| per cell.
    ell_inf : numpy.ndarray
        Lower bounds of −L_f W per cell.
    psi : float
        ψ of step (ii).
    k1 : float
        Injection gain (2 for the drone).

    Returns
    -------
    numpy.ndarray
        Upper bounds of sup κ_ψ per cell.

    Raises
    ------
    ValueError
        If ``psi`` or ``k1`` is not a positive finite number.
    """
    _check_pos(psi, "psi")
    _check_pos(k1, "k1")
    G = Interval.point(np.asarray(g_sup, float))
    L = Interval.point(np.asarray(ell_inf, float))
    P = Interval.point(np.full(G.lo.shape, float(psi)))
    a = Interval.point(float(k1)) * G
    with np.errstate(all="ignore"):
        amgm = (a.sqr() / (Interval.point(4.0) * L)).hi
        edge = ((a * P - L) / P.sqr()).hi
        ap = a * P
        two_l = Interval.point(2.0) * L
    use_edge = ap.hi < two_l.lo
    out = np.where(use_edge, edge, amgm)
    return np.where(np.asarray(ell_inf, float) > 0, out, np.inf)


def band_alpha0(edges: Any, kappas: Any, psi: float) -> tuple[float, float]:
    """(α₀, Φ) of steps (iii)–(iv): Φ = Σ_j δ_j/κ_j over finite κ_j > 0, α₀ = ψ²/(2Φ)(1 + 1e−9).

    Parameters
    ----------
    edges : array_like
        Band levels c_in = c₀ < c₁ < … < c_N = c_out.
    kappas : array_like
        κ_j ≥ sup κ_ψ on band j (N values; +∞ allowed).
    psi : float
        ψ ≥ ‖ε(0)‖.

    Returns
    -------
    tuple of float
        α₀ (0 when some κ_j ≤ 0: no band can be crossed upwards; +∞ when Φ = 0) and Φ
        (+∞ in the first case), both rounded outward (Φ down, α₀ up).

    Raises
    ------
    ValueError
        If ``edges`` is not increasing, the lengths do not match or ``psi`` is not positive.
    """
    _check_pos(psi, "psi")
    e = np.asarray(edges, float)
    k = np.asarray(kappas, float)
    if e.ndim != 1 or len(e) < 2 or not np.all(np.diff(e) > 0) or not np.all(np.isfinite(e)):
        raise ValueError(f"edges must be an increasing sequence of finite levels; got {edges!r}")
    if k.shape != (len(e) - 1,) or np.any(np.isnan(k)):
        raise ValueError(f"kappas must hold one number per band ({len(e) - 1}); got shape {k.shape}")
    if np.any(k <= 0):
        return 0.0, math.inf
    fin = np.isfinite(k)
    if not np.any(fin):
        return math.inf, 0.0
    d = Interval.point(e[1:][fin]) - Interval.point(e[:-1][fin])
    terms = Interval(d.lo, d.lo) / Interval.point(k[fin])  # δ rounded down, then ÷ κ rounded down
    phi = float(np.sum(terms.lo))
    # the float sum of non-negative lower bounds: each addition is within ½ ulp; step down by the
    # accumulated bound N·eps·Φ to stay below the exact sum
    phi = float(np.nextafter(phi * (1 - len(terms.lo) * np.finfo(float).eps), 0.0))
    if not phi > 0:
        return math.inf, 0.0
    a0 = float((Interval.point(float(psi)).sqr() / (Interval.point(2.0) * Interval.point(phi))).hi)
    return a0 * (1 + 1e-9), phi


def _check_pos(v: Any, name: str) -> None:
    try:
        x = float(v)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a positive number; got {name}={v!r}") from exc
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a positive number; got {name}={v!r}")


# ---------------------------------------------------------------------------------------------
# The certificate
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DissipationCertificate:
    """Steps (i)–(iv) for (problem, law, B): per-cell κ, band constants κ_j, Φ and α₀.

    B = {(ẑ(0), z(0)) : z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k, ‖ẑ(0) − z(0)‖ ≤ ψ}, D_k = {W ≤ c_in} ⊇ the
    disc x̄² + ȳ² ≤ ``level`` (the strict W of :mod:`designkit.certificates.cells`).

    Attributes
    ----------
    problem : Problem
        The problem (its feedback system (9) and error dynamics (8)).
    law : FeedbackLaw
        The feedback law u(ẑ₂, ẑ₃).
    lyapunov : CellLyapunovCertificate
        W, its levels and the parent cover (its own ``verify()`` checks the tiling of the box).
    psi : float
        ψ ≥ ‖ε(0)‖ (Euclidean norm).
    level : float or None
        The disc x̄² + ȳ² ≤ ``level`` inside D_k (None when W was given without one).
    levels : tuple of float
        (c_in, c_out): D_k = {W ≤ c_in}, D_{k+1} = {W ≤ c_out}.
    k1 : float
        Injection gain of (8) into ẑ₂ (2 for the drone).
    leaves : numpy.ndarray
        (M, 3) integer (level, i, j) cells of the parent grid refining the parent's annulus cells.
    classes, w_lo, w_hi, g_sup, ell_inf, kappa_cell : numpy.ndarray
        Per leaf: class (as in cells), enclosure of W, sup |∂W/∂x̃|, inf −L_f W and the upper bound
        of κ_ψ (annulus leaves; NaN elsewhere).
    edges, kappas, kappas_sampled : numpy.ndarray
        Band levels and per band κ_j (certified) and κ̂_j (at sampled centres, ≤ true sup ≤ κ_j).
    phi, alpha_0 : float
        Φ = Σ δ_j/κ_j and α₀ = ψ²/(2Φ) (0: bounded for every α > 0).
    status, message : str
        "ok" or "failed", and what happened.
    checks : dict
        The exact error structure (identity (10), observability) it rests on.
    data : dict
        Construction settings (bands, refinement, the single-band α₀ for comparison).
    solve_time_s : float
        Construction wall time.
    """

    problem: Problem
    law: FeedbackLaw
    lyapunov: CellLyapunovCertificate
    psi: float
    level: float | None
    levels: tuple[float, float]
    k1: float
    leaves: np.ndarray
    classes: np.ndarray
    w_lo: np.ndarray
    w_hi: np.ndarray
    g_sup: np.ndarray
    ell_inf: np.ndarray
    kappa_cell: np.ndarray
    edges: np.ndarray
    kappas: np.ndarray
    kappas_sampled: np.ndarray
    phi: float
    alpha_0: float
    status: str
    message: str
    checks: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    solve_time_s: float = 0.0

    @property
    def guarantee(self) -> str:
        """The statement proved by steps (i)–(iv) for these numbers."""
        c_in, c_out = self.levels
        which = ("every α > 0" if self.alpha_0 == 0 else f"every α > α₀ = {self.alpha_0:.6g}")
        return (f"for {which}: every solution of (7) with z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k = {{W ≤ "
                f"{c_in:.6g}}} and ‖ẑ(0) − z(0)‖ ≤ ψ = {self.psi:g} keeps Π(ẑ(t)) ∈ D_{{k+1}} = "
                f"{{W ≤ {c_out:.6g}}} and ‖ε(t)‖ ≤ ψ for all t ≥ 0 (dissipation (10) + band "
                "crossing, no τ, no R); it then converges to P* by Sections 3.2 and 3.1")

    def remaining_budget(self, c: Any) -> np.ndarray:
        """Φ_rem(c) = ∫_c^{c_out} dc'/κ̄(c'): the ∫ε₁² any exit from D_{k+1} starting at level c needs.

        Parameters
        ----------
        c : array_like
            Levels of W (below c_in the whole Φ is needed: the crossing starts at c_in).

        Returns
        -------
        numpy.ndarray
            Φ_rem, +∞ where a band above c has κ_j ≤ 0, 0 at and above c_out.
        """
        c = np.asarray(c, float)
        e, k = self.edges, self.kappas
        out = np.zeros(c.shape)
        blocked = np.zeros(c.shape, bool)
        for j in range(len(k)):
            lo = np.clip(c, e[j], e[j + 1])
            width = e[j + 1] - lo
            if k[j] <= 0:
                blocked |= width > 0
            elif math.isfinite(k[j]):
                out += width / k[j]
        return np.where(blocked, np.inf, out)

    def alpha_0_for(self, psi: float) -> float:
        """α₀ for another ψ on the same W, levels and cells (κ_ψ recomputed per cell; step (iii)).

        Parameters
        ----------
        psi : float
            ψ > 0.

        Returns
        -------
        float
            α₀(ψ) (0 when bounded for every α > 0).

        Raises
        ------
        ValueError
            If ``psi`` is not a positive number.
        """
        _check_pos(psi, "psi")
        kap = kappa_upper(self.g_sup, self.ell_inf, float(psi), self.k1)
        kb = _band_max(self.edges, self.w_lo, self.w_hi, kap, self.classes == CLASS_ANNULUS)
        return band_alpha0(self.edges, kb, float(psi))[0]

    def verify(self, full: bool = False, n_random: int = 64, seed: int = 0) -> Verdict:
        """Independent re-check of steps (i)–(iv).

        1. Error structure (exact sympy): identity (10) on [u_min, u_max] and the injection only
           along x̃ with gain k₁ (:func:`feedback_field`).
        2. The parent Lyapunov certificate's own ``verify()`` (tiling of the box, classes).
        3. Exact cover: every leaf descends from a parent annulus cell, no leaf contains another,
           and the areas add up to the parent annulus cells (integer arithmetic).
        4. Float consistency on all leaves: κ_cell ≥ kappa_upper(g_sup, ell_inf) and κ_j ≥ κ_cell
           for every annulus leaf whose W enclosure meets band j; every leaf's class, W enclosure,
           sup |∂W/∂x̃| and inf −L_f W recomputed with the numpy interval engine must not be
           sharper than the stored ones.
        5. ``mpmath.iv`` (53-bit) on the leaf that defines each κ_j, the leaves with the largest
           κ_cell, ``n_random`` seeded random leaves (all leaves with ``full=True``): the class,
           sup |∂W/∂x̃| ≤ g_sup, inf −L_f W ≥ ell_inf, and κ_j ≥ κ_ψ(mp) for every band the mp
           enclosure of W meets.
        6. α₀ ≥ ψ²/(2 Σ δ_j/κ_j) recomputed in ``mpmath.iv``.

        Parameters
        ----------
        full : bool
            Re-evaluate every leaf (and the parent certificate on all its leaves).
        n_random : int
            Random leaves re-evaluated in step 5 besides the critical ones.
        seed : int
            Seed of the random choice.

        Returns
        -------
        Verdict
            ``margin``: the smallest relative slack of step 5/6 (≥ 0 when verified).
        """
        method = ("exact error structure + parent cell verify + exact cover + mpmath.iv "
                  "re-evaluation of the critical cells + mpmath α₀")
        if self.status != "ok":
            return Verdict(False, None, method, f"certificate status {self.status}: {self.message}")
        try:
            es = error_structure(self.problem)
            if not (es["identity_10"] and es["row1_diag_is_minus_alpha"]):
                return Verdict(False, -1.0, method, "identity (10) does not hold for this problem")
            ff = feedback_field(self.problem)
            if ff.inj[1] != 0 or abs(ff.inj[0]) > self.k1:
                return Verdict(False, -1.0, method, f"injection {ff.inj} is not (±k1, 0) with "
                               f"k1 = {self.k1}")
            vl = self.lyapunov.verify(full=full) if full else self.lyapunov.verify(
                n_critical=16, n_random=16)
            if not vl.verified:
                return Verdict(False, vl.margin, method, f"parent certificate: {vl.message}")
            ok, msg = self._check_cover()
            if not ok:
                return Verdict(False, -1.0, method, f"cover check failed: {msg}")
            ann = self.classes == CLASS_ANNULUS
            kc = kappa_upper(self.g_sup[ann], self.ell_inf[ann], self.psi, self.k1)
            if np.any(self.kappa_cell[ann] < kc):
                return Verdict(False, -1.0, method, "a stored cell κ is below κ_ψ(g_sup, ell_inf)")
            kb = _band_max(self.edges, self.w_lo, self.w_hi, self.kappa_cell, ann)
            if np.any(self.kappas < kb):
                j = int(np.argmax(kb - self.kappas))
                return Verdict(False, -1.0, method, f"κ_{j} = {self.kappas[j]:.6g} is below the "
                               f"largest cell κ of band {j} ({kb[j]:.6g})")
            ok, msg = self._numpy_check()
            if not ok:
                return Verdict(False, -1.0, method, f"cell recomputation: {msg}")
            pick = self._pick(full, n_random, seed)
            res = self._mp_check(pick)
            if not res["ok"]:
                return Verdict(False, res["margin"], method, res["message"], res)
            a_chk = self._mp_alpha()
            if not a_chk["ok"]:
                return Verdict(False, a_chk["margin"], method, a_chk["message"], a_chk)
            margin = min(res["margin"], a_chk["margin"])
            return Verdict(True, margin, method,
                           f"cover exact over {len(self.leaves)} leaves; {len(pick)} re-checked with "
                           "mpmath.iv; α₀ inequality holds", {"cells": res, "alpha": a_chk,
                                                              "parent": vl.to_dict()})
        except Exception as exc:  # noqa: BLE001 - a verification that cannot run has failed
            return Verdict(False, None, method, f"verification error: {type(exc).__name__}: {exc}")

    # -- verification helpers -------------------------------------------------------------------
    def _check_cover(self) -> tuple[bool, str]:
        par = self.lyapunov
        pann = par.leaves[par.classes == CLASS_ANNULUS]
        pkeys = {tuple(int(v) for v in row) for row in pann}
        lv = self.leaves
        if lv.ndim != 2 or lv.shape[1] != 3:
            return False, "leaves must be (M, 3)"
        seen = set()
        area: dict[tuple[int, int, int], int] = {}
        lmax = int(lv[:, 0].max())
        for row in lv:
            L, a, b = (int(v) for v in row)
            key = (L, a, b)
            if key in seen:
                return False, f"duplicate leaf {key}"
            seen.add(key)
            anc = key
            while anc not in pkeys:
                if anc[0] == 0:
                    return False, f"leaf {key} does not lie in a parent annulus cell"
                anc = (anc[0] - 1, anc[1] // 2, anc[2] // 2)
            area[anc] = area.get(anc, 0) + 4 ** (lmax - L)
        for key in seen:
            L, a, b = key
            while L > 0:
                L, a, b = L - 1, a // 2, b // 2
                if (L, a, b) in seen:
                    return False, f"leaf {(L, a, b)} contains another leaf"
        for pk in pkeys:
            if area.get(pk, 0) != 4 ** (lmax - pk[0]):
                return False, f"parent annulus cell {pk} is not covered exactly"
        return True, "ok"

    def _numpy_check(self) -> tuple[bool, str]:
        """Recompute every leaf's class, W enclosure, sup |∂W/∂x̃| and inf ℓ (numpy intervals).

        The same outward-rounded engine as the construction, on all leaves: it catches any
        stored per-cell number that is not what the cells give (the mp check then re-evaluates
        the critical ones in an independent arithmetic)."""
        ff = feedback_field(self.problem)
        eng = _Engine(self.lyapunov.V, ff, self.lyapunov.data.get("sandwich"))
        c_in, c_out = self.levels
        xlo, xhi, ylo, yhi = _leaf_boxes(self.lyapunov.grid, self.leaves)
        with np.errstate(all="ignore"):
            Vi = eng.enclose_V(xlo, xhi, ylo, yhi)
        cls = np.full(len(self.leaves), CLASS_ANNULUS, np.int8)
        cls[Vi.lo > c_out] = CLASS_OUTSIDE
        cls[Vi.hi < c_in] = CLASS_INNER
        if np.any((cls == CLASS_ANNULUS) & (self.classes != CLASS_ANNULUS)):
            return False, "a leaf stored outside the annulus meets it"
        ann = self.classes == CLASS_ANNULUS
        if np.any(self.w_lo[ann] > Vi.lo[ann]) or np.any(self.w_hi[ann] < Vi.hi[ann]):
            return False, "a stored W enclosure is narrower than the cells give"
        a_x = (xlo[ann], xhi[ann], ylo[ann], yhi[ann])
        with np.errstate(all="ignore"):
            ulo, uhi = self.law.interval(*a_x)
            enc = eng.enclose_all(*a_x, ulo, uhi)
        if np.any(self.g_sup[ann] < enc["Vx"].scale_abs_max()):
            return False, "a stored sup |∂W/∂x̃| is below the cells' bound"
        if np.any(self.ell_inf[ann] > -enc["lfv"].hi):
            return False, "a stored inf −L_f W is above the cells' bound"
        return True, "ok"

    def _pick(self, full: bool, n_random: int, seed: int) -> np.ndarray:
        n = len(self.leaves)
        if full:
            return np.arange(n)
        ann = np.flatnonzero(self.classes == CLASS_ANNULUS)
        pick: set[int] = set()
        for j in range(len(self.kappas)):
            meet = ann[(self.w_hi[ann] >= self.edges[j]) & (self.w_lo[ann] <= self.edges[j + 1])]
            if meet.size:
                pick.add(int(meet[np.argmax(self.kappa_cell[meet])]))
        if ann.size:
            pick |= set(ann[np.argsort(self.kappa_cell[ann])[::-1][:32]].tolist())
        rng = np.random.default_rng(seed)
        pick |= set(rng.choice(n, size=min(int(n_random), n), replace=False).tolist())
        return np.array(sorted(pick), dtype=int)

    def _mp_check(self, idx: np.ndarray) -> dict[str, Any]:

        ff = feedback_field(self.problem)
        d = derived_expressions(self.lyapunov.V, ff)
        names = ("V", "Vx", "Vy", "a", "g", "Vxx", "Vxy", "Vyy", "ax", "ay", "gx", "gy")
        f = compile_mpmath_iv([d[k] for k in names], [XT, YT])
        sw = self.lyapunov.data.get("sandwich")
        t1, t2 = ff.target
        c_in, c_out = self.levels
        xlo, xhi, ylo, yhi = _leaf_boxes(self.lyapunov.grid, self.leaves[idx])
        ulo, uhi = self.law.interval(xlo, xhi, ylo, yhi)
        old = iv.prec
        iv.prec = 53
        worst = math.inf
        msg = ""

        def _meet(p: Any, q: Any) -> Any:
            lo, hi = max(mpf(p.a), mpf(q.a)), min(mpf(p.b), mpf(q.b))
            return iv.mpf([lo, hi]) if lo <= hi else p

        def _sq(a: Any) -> Any:
            lo, hi = mpf(a.a), mpf(a.b)
            mn = 0 if lo <= 0 <= hi else min(abs(lo), abs(hi))
            mx = max(abs(lo), abs(hi))
            return iv.mpf([mn, mx]) * iv.mpf([mn, mx])

        try:
            for k, li in enumerate(idx):
                X = iv.mpf([mpf(float(xlo[k])), mpf(float(xhi[k]))])
                Y = iv.mpf([mpf(float(ylo[k])), mpf(float(yhi[k]))])
                cx = iv.mpf(mpf(float(xlo[k])) / 2 + mpf(float(xhi[k])) / 2)
                cy = iv.mpf(mpf(float(ylo[k])) / 2 + mpf(float(yhi[k])) / 2)
                dx, dy = X - cx, Y - cy
                e = f(X, Y)
                c = f(cx, cy)
                Vi = _meet(e[0], c[0] + e[1] * dx + e[2] * dy)
                if sw is not None:
                    r2 = _sq(X - iv.mpf(t1)) + _sq(Y - iv.mpf(t2))
                    Vi = _meet(Vi, iv.mpf([mpf((r2 * sw[0]).a), mpf((r2 * sw[1]).b)]))
                vlo, vhi = mpf(Vi.a), mpf(Vi.b)
                cls = self.classes[li]
                if cls == CLASS_OUTSIDE:
                    worst = min(worst, float((vlo - c_out) / c_out))
                    if not vlo > c_out:
                        msg = f"leaf {self.leaves[li].tolist()} marked outside meets D_k+1"
                        break
                    continue
                if cls == CLASS_INNER:
                    worst = min(worst, float((c_in - vhi) / c_in))
                    if not vhi < c_in:
                        msg = f"leaf {self.leaves[li].tolist()} marked inner meets the annulus"
                        break
                    continue
                Vx = _meet(e[1], c[1] + e[5] * dx + e[6] * dy)
                gi = _meet(e[4], c[4] + e[10] * dx + e[11] * dy)
                uc = iv.mpf((mpf(float(ulo[k])) + mpf(float(uhi[k]))) / 2)
                U = iv.mpf([mpf(float(ulo[k])), mpf(float(uhi[k]))])
                E = _meet(e[3] + uc * gi, (c[3] + uc * c[4]) + (e[8] + uc * e[10]) * dx
                         + (e[9] + uc * e[11]) * dy)
                lfv = E + (U - uc) * gi
                gabs = max(abs(mpf(Vx.a)), abs(mpf(Vx.b)))
                ell = -mpf(lfv.b)
                if gabs > mpf(float(self.g_sup[li])):
                    msg = (f"leaf {self.leaves[li].tolist()}: sup |∂W/∂x̃| = {float(gabs):.9g} "
                           f"exceeds the stored {self.g_sup[li]:.9g}")
                    worst = min(worst, float((mpf(float(self.g_sup[li])) - gabs) / gabs))
                    break
                if ell < mpf(float(self.ell_inf[li])):
                    msg = (f"leaf {self.leaves[li].tolist()}: inf −L_f W = {float(ell):.9g} is "
                           f"below the stored {self.ell_inf[li]:.9g}")
                    worst = min(worst, -1.0)
                    break
                kap = _kappa_mp(gabs, ell, self.psi, self.k1)
                bands = [j for j in range(len(self.kappas))
                         if vhi >= self.edges[j] and vlo <= self.edges[j + 1]]
                for j in bands:
                    kj = mpf(float(self.kappas[j]))
                    if kap > kj:
                        msg = (f"leaf {self.leaves[li].tolist()}: κ = {float(kap):.9g} exceeds "
                               f"κ_{j} = {float(kj):.9g}")
                        worst = min(worst, float((kj - kap) / kap))
                        break
                    if math.isfinite(self.kappas[j]) and kj > 0:
                        worst = min(worst, float((kj - kap) / kj))
                if msg:
                    break
        finally:
            iv.prec = old
        ok = not msg
        return {"ok": ok, "margin": worst if math.isfinite(worst) else 0.0, "message": msg,
                "checked_leaves": int(len(idx))}

    def _mp_alpha(self) -> dict[str, Any]:

        k = self.kappas
        if np.any(k <= 0):
            ok = self.alpha_0 >= 0
            return {"ok": bool(ok), "margin": 1.0, "message": "" if ok else "α₀ < 0",
                    "reason": "a band with κ_j ≤ 0 cannot be crossed upwards"}
        old = iv.prec
        iv.prec = 53
        try:
            phi = iv.mpf(0)
            for j in range(len(k)):
                if math.isfinite(k[j]):
                    phi += (iv.mpf(float(self.edges[j + 1])) - iv.mpf(float(self.edges[j]))) / \
                        iv.mpf(float(k[j]))
            if not mpf(phi.a) > 0:
                return {"ok": False, "margin": -1.0, "message": "Φ is not positive"}
            need = iv.mpf(self.psi) ** 2 / (2 * phi)
            hi = mpf(need.b)
        finally:
            iv.prec = old
        ok = mpf(self.alpha_0) >= hi
        margin = float((mpf(self.alpha_0) - hi) / hi)
        return {"ok": bool(ok), "margin": margin, "required_alpha_sup": float(hi),
                "phi_inf": float(mpf(phi.a)),
                "message": "" if ok else f"α₀ = {self.alpha_0} is below ψ²/(2Φ) = {float(hi)}"}

    # -- output ---------------------------------------------------------------------------------
    def to_dict(self, verdict: Verdict | None = None) -> dict[str, Any]:
        """JSON-ready numbers, the bands and the verification (run now unless given).

        Parameters
        ----------
        verdict : Verdict or None
            A verification already run (``verify()`` is called when None).

        Returns
        -------
        dict
            ``alpha_0``, ``phi``, ``psi``, ``levels``, ``bands`` (edges, κ_j, κ̂_j), ``k1``,
            ``status``, ``message``, ``guarantee``, ``verified``, ``verification`` and the
            cell counts.
        """
        v = self.verify() if verdict is None else verdict
        ann = self.classes == CLASS_ANNULUS
        return {
            "alpha_0": self.alpha_0, "phi": self.phi, "psi": self.psi, "level": self.level,
            "levels": list(self.levels), "k1": self.k1,
            "bands": {"edges": self.edges.tolist(), "kappa": _jsonable(self.kappas),
                      "kappa_sampled": _jsonable(self.kappas_sampled)},
            "kappa_max": float(np.max(self.kappas)) if len(self.kappas) else math.nan,
            "n_leaves": int(len(self.leaves)), "n_annulus_leaves": int(ann.sum()),
            "status": self.status, "message": self.message, "guarantee": self.guarantee,
            "method": ("dissipation (10) ∫ε₁² ≤ ψ²/(2α) + band crossing with κ_ψ = sup of the "
                       "growth constant of step (ii) on interval cells"),
            "checks": self.checks, "data": self.data, "solve_time_s": self.solve_time_s,
            "verified": v.verified, "verification": v.to_dict(),
        }


def _jsonable(a: np.ndarray) -> list[float | None]:
    return [float(x) if math.isfinite(x) else None for x in np.asarray(a, float)]


def _kappa_mp(gabs: Any, ell: Any, psi: float, k1: float) -> Any:
    """Upper bound of κ_ψ(g, ℓ) in mpmath.iv (step (ii))."""

    if not ell > 0:
        return mpf("inf")
    a = iv.mpf(k1) * iv.mpf(gabs)
    L = iv.mpf(ell)
    P = iv.mpf(psi)
    amgm = mpf((a * a / (4 * L)).b)
    if mpf((a * P).b) < mpf((2 * L).a):
        return mpf(((a * P - L) / (P * P)).b)
    return amgm


def _band_max(edges: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray, kap: np.ndarray,
              ann: np.ndarray) -> np.ndarray:
    """max of ``kap`` over the annulus leaves whose [w_lo, w_hi] meets each band (−∞ if none)."""
    out = np.full(len(edges) - 1, -np.inf)
    idx = np.flatnonzero(ann)
    if not idx.size:
        return out
    jlo = np.searchsorted(edges, w_lo[idx], side="right") - 1
    jhi = np.searchsorted(edges, w_hi[idx], side="left")
    jlo = np.clip(jlo, 0, len(out) - 1)
    jhi = np.clip(jhi - 1, 0, len(out) - 1)
    # a leaf meets bands jlo..jhi (edges shared by neighbours count for both)
    jhi = np.maximum(jhi, jlo)
    for j in range(len(out)):
        sel = (jlo <= j) & (jhi >= j) & (w_hi[idx] >= edges[j]) & (w_lo[idx] <= edges[j + 1])
        if np.any(sel):
            out[j] = float(np.max(kap[idx][sel]))
    return out


# ---------------------------------------------------------------------------------------------
# Construction
# ---------------------------------------------------------------------------------------------


def choose_kappa_harmonic(problem: Problem, law: FeedbackLaw, level: float, outer_ratio: float, *,
                          order: int = 4, h_bound: float = 0.6, n_rho: int = 12, n_phi: int = 256
                          ) -> dict[str, Any]:
    """Choose W = ρ²(1 + h(φ)) (h of order J) for the smallest κ by a second-order cone program.

    On samples of the ρ-annulus [√level, √(q·level(1 + h_b)/(1 − h_b))] (it contains the
    W-annulus for every |h| ≤ h_b), ℓ_i = −L_f W and g_i = ∂W/∂x̃ are affine in the coefficients
    of h, so max_i g_i²/ℓ_i (the hint's κ, step (ii) without the ψ cap) is a convex function of
    them (quadratic over linear).  The program minimizes s subject to g_i² ≤ s ℓ_i (rotated cones),
    ℓ_i ≥ 10⁻³ and |h| ≤ h_b on a φ grid (cvxpy + Clarabel).  Used only to choose: the numbers the
    bound rests on are certified afterwards by cells.

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The feedback system (9).
    level : float
        The disc x̄² + ȳ² ≤ level inside D_k.
    outer_ratio : float
        q = c_out/c_in.
    order : int
        J, the order of the trigonometric polynomial h (≤ 4: the simulator's monitor of W).
    h_bound : float
        h_b < 1 (W > 0 off the target).
    n_rho, n_phi : int
        Sample grid of the ρ-annulus.

    Returns
    -------
    dict
        ``status`` (the solver's), ``coeffs`` (a₁, b₁, …, rounded to float32, exact in W),
        ``kappa_sampled`` (s at the optimum), ``solve_time_s``.

    Raises
    ------
    ValueError
        If ``order`` is not in 1..4 or ``h_bound`` not in (0, 1).
    """
    import cvxpy as cp  # heavy: only when a W is chosen here

    if int(order) != order or not 1 <= order <= 4:
        raise ValueError(f"order must be an integer in 1..4; got {order!r}")
    if not 0 < h_bound < 1:
        raise ValueError(f"h_bound must lie in (0, 1); got {h_bound!r}")
    t0 = time.perf_counter()
    ff = feedback_field(problem)
    t1, t2 = ff.target
    f0 = sp.lambdify([XT, YT], list(ff.f0), "numpy")
    f1 = sp.lambdify([XT, YT], list(ff.f1), "numpy")
    phi = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    rr = np.linspace(math.sqrt(level), math.sqrt(outer_ratio * level * (1 + h_bound) / (1 - h_bound)),
                     n_rho)
    R_, P_ = np.meshgrid(rr, phi)
    xb, yb, ph = (R_ * np.sin(P_)).ravel(), (R_ * np.cos(P_)).ravel(), P_.ravel()
    xt, yt = xb + t1, yb + t2
    u = law(xt, yt)
    a0, a1 = f0(xt, yt), f1(xt, yt)
    fx = np.broadcast_to(a0[0], xt.shape) + u * np.broadcast_to(a1[0], xt.shape)
    fy = np.broadcast_to(a0[1], xt.shape) + u * np.broadcast_to(a1[1], xt.shape)
    rrd = xb * fx + yb * fy      # ρρ̇
    r2p = yb * fx - xb * fy      # ρ²φ̇
    J = int(order)
    Hc = np.column_stack([f(j * ph) for j in range(1, J + 1) for f in (np.cos, np.sin)])
    Hp = np.column_stack([d for j in range(1, J + 1)
                          for d in (-j * np.sin(j * ph), j * np.cos(j * ph))])
    c = cp.Variable(2 * J)
    s = cp.Variable()
    h = Hc @ c
    hp = Hp @ c
    ell = -(cp.multiply(2 * rrd, 1 + h) + cp.multiply(hp, r2p))
    g = cp.multiply(2 * xb, 1 + h) + cp.multiply(hp, yb)   # ∂W/∂x̄ = 2x̄(1 + h) + h'ȳ
    phg = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    Hg = np.column_stack([f(j * phg) for j in range(1, J + 1) for f in (np.cos, np.sin)])
    cons = [cp.SOC(s + ell, cp.vstack([2 * g, s - ell])), Hg @ c <= h_bound, Hg @ c >= -h_bound,
            ell >= 1e-3]
    prob = cp.Problem(cp.Minimize(s), cons)
    try:
        prob.solve(solver="CLARABEL")
        status = str(prob.status)
    except cp.error.SolverError as exc:
        status = f"solver_error: {exc}"
    if c.value is None or status not in ("optimal", "optimal_inaccurate"):
        return {"status": status, "coeffs": None, "kappa_sampled": math.inf,
                "solve_time_s": time.perf_counter() - t0}
    coeffs = [float(np.float32(v)) for v in c.value]
    return {"status": status, "coeffs": coeffs, "kappa_sampled": float(s.value),
            "solve_time_s": time.perf_counter() - t0, "order": J, "h_bound": h_bound,
            "samples": int(len(xb)), "method": "SOCP min max g²/ℓ (cvxpy + Clarabel)"}


def certify_kappa_lyapunov(problem: Problem, law: FeedbackLaw, level: float, outer_ratio: float, *,
                           quick: bool = False) -> CellLyapunovCertificate:
    """W chosen by :func:`choose_kappa_harmonic`, certified on its annulus by interval cells.

    D_k = {W ≤ c_in}, c_in = level·(1 + h⁺) ⊇ the disc x̄² + ȳ² ≤ level (h⁺ a rigorous upper
    bound of h), D_{k+1} = {W ≤ q c_in}.  When the program fails, the linear-program family of
    :func:`certify_strict_lyapunov` is used and the certificate's data say so
    (``data["w_choice"]``).

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The feedback system (9).
    level : float
        The disc level.
    outer_ratio : float
        q = c_out/c_in.
    quick : bool
        Coarser cells.

    Returns
    -------
    CellLyapunovCertificate
        Its ``data`` holds ``harmonics``, ``family`` ("kappa-harmonic" or the fallback's) and
        ``w_choice`` (the program's record).
    """
    choice = choose_kappa_harmonic(problem, law, level, outer_ratio)
    if choice["coeffs"] is None:
        cert = certify_strict_lyapunov(problem, law, level, 1.0, outer_ratio=outer_ratio,
                                       quick=quick, family="harmonic")
        cert.data["w_choice"] = {**choice, "fallback": "the LP harmonic family (the SOCP failed)"}
        return cert
    coeffs = np.array(choice["coeffs"])
    hm, hp = harmonic_h_range(coeffs)
    W = harmonic_lyapunov_candidate(problem, coeffs)
    c_in = level * (1 + hp)
    c_out = outer_ratio * c_in
    kw: dict[str, Any] = {"box_half_width": math.sqrt(c_out / (1 + hm)) * 1.02 + 1e-9}
    if quick:
        kw.update(n_initial=32, max_cells=40_000, max_depth=6)
    cert = certify_lyapunov_cells(problem, law, W, (c_in, c_out), sandwich=(1 + hm, 1 + hp), **kw)
    cert.data.update({"construction": "W = rho^2 (1 + sum_j a_j cos(j phi) + b_j sin(j phi))",
                      "harmonics": coeffs.tolist(), "h_range": [hm, hp], "family": "kappa-harmonic",
                      "disc_level": level, "w_choice": choice,
                      "inner_level_rule": "c_in = level·(1 + h⁺): W ≤ ρ²(1 + h⁺) ≤ c_in on the disc"})
    return cert


def dissipation_certificate(
    problem: Problem,
    law: FeedbackLaw,
    *,
    psi: float,
    level: float | None = None,
    lyapunov: CellLyapunovCertificate | None = None,
    outer_ratio: float | None = 2.0,
    n_bands: int = 32,
    refine_depth: int = 3,
    max_cells: int = 60_000,
    theta: float = 0.9,
    quick: bool = False,
    family: str = "kappa",
) -> DissipationCertificate:
    """Certify α₀ by steps (i)–(iv) of the module docstring for B = {Π(ẑ(0)) ∈ D_k, ‖ε(0)‖ ≤ ψ}.

    Parameters
    ----------
    problem : Problem
        A problem whose feedback coordinates close up as (9) with injection along x̃ only.
    law : FeedbackLaw
        The feedback law u(ẑ₂, ẑ₃) (needs ``law.interval``).
    psi : float
        ψ ≥ ‖ε(0)‖ (Euclidean norm; step (i)).
    level : float or None
        c: D_k ⊇ the disc x̄² + ȳ² ≤ c (the strict W is constructed by
        :func:`designkit.certificates.cells.certify_strict_lyapunov`).  Not needed when
        ``lyapunov`` is given.
    lyapunov : CellLyapunovCertificate or None
        An existing cell certificate to reuse (its W, levels and cells); its m need not be > 0:
        bands with a cell where L_f W ≥ 0 only get κ_j = +∞.
    outer_ratio : float or None
        c_out/c_in when W is constructed here (step (v)); None: the ratio the paper's bound
        prefers (:func:`certify_strict_lyapunov` optimizes it for the Lemma 1 chain).
    n_bands : int
        Number N of equal bands in [c_in, c_out] (step (iii)).
    refine_depth, max_cells, theta : int, int, float
        Extra bisection levels below the parent cells, cell budget, and the refinement rule:
        a cell is split while its κ exceeds the sampled κ̂ of its bands by more than 1/θ.
    quick : bool
        Coarser parent cells and one refinement level (a few seconds).
    family : str
        How W is chosen when it is constructed here: "kappa" (default,
        :func:`certify_kappa_lyapunov`: the harmonic W minimizing the sampled κ) or a family of
        :func:`certify_strict_lyapunov` ("harmonic", "beta", "auto": chosen for the paper's bound).

    Returns
    -------
    DissipationCertificate
        ``status`` "ok" with a finite α₀ (0 allowed), or "failed" with the reason.

    Raises
    ------
    ValueError
        Bad arguments (named), or a problem outside the structure of (8).
    """
    t0 = time.perf_counter()
    _check_pos(psi, "psi")
    p = float(psi)
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")
    if int(n_bands) != n_bands or n_bands < 1:
        raise ValueError(f"n_bands must be a positive integer; got {n_bands!r}")
    if not (0 < theta < 1):
        raise ValueError(f"theta must lie in (0, 1); got {theta!r}")
    if family not in ("kappa", "harmonic", "beta", "auto"):
        raise ValueError(f"family must be 'kappa', 'harmonic', 'beta' or 'auto'; got {family!r}")
    if outer_ratio is not None and not (math.isfinite(float(outer_ratio)) and outer_ratio > 1):
        raise ValueError(f"outer_ratio must be a number > 1; got {outer_ratio!r}")
    ff = feedback_field(problem)
    if ff.inj[1] != 0:
        raise ValueError(f"problem {problem.name!r}: the injection {ff.inj} has a second component; "
                         "the bound is implemented for injection along x̃ as in (8)")
    k1 = abs(ff.inj[0])
    es = error_structure(problem)
    if lyapunov is None:
        if level is None:
            raise ValueError("give level (the disc x̄² + ȳ² ≤ level inside D_k) or lyapunov")
        if family == "kappa":
            lyapunov = certify_kappa_lyapunov(problem, law, float(level),
                                              2.0 if outer_ratio is None else float(outer_ratio),
                                              quick=quick)
        else:
            lyapunov = certify_strict_lyapunov(problem, law, float(level), p,
                                               outer_ratio=outer_ratio, quick=quick, family=family)
    elif not isinstance(lyapunov, CellLyapunovCertificate):
        raise ValueError(f"lyapunov must be a CellLyapunovCertificate; got {type(lyapunov).__name__}")
    cert = lyapunov
    checks: dict[str, Any] = {"error_structure": es}
    empty = np.zeros((0, 3), np.int64)
    nan0 = np.zeros(0)

    def _fail(msg: str) -> DissipationCertificate:
        return DissipationCertificate(
            problem=problem, law=law, lyapunov=cert, psi=p, level=level, levels=cert.levels,
            k1=k1, leaves=empty, classes=np.zeros(0, np.int8), w_lo=nan0, w_hi=nan0, g_sup=nan0,
            ell_inf=nan0, kappa_cell=nan0, edges=np.array(cert.levels, float), kappas=np.array(
                [math.inf]), kappas_sampled=np.array([math.nan]), phi=0.0, alpha_0=math.inf,
            status="failed", message=msg, checks=checks, solve_time_s=time.perf_counter() - t0)

    if not (es["identity_10"] and es["row1_diag_is_minus_alpha"]):
        return _fail("the error dynamics do not satisfy identity (10)")
    if cert.leaves is None:
        return _fail(f"the Lyapunov certificate has no cells ({cert.status}): {cert.message}")
    c_in, c_out = cert.levels
    edges = np.linspace(c_in, c_out, int(n_bands) + 1)
    edges[0], edges[-1] = c_in, c_out
    eng = _Engine(cert.V, ff, cert.data.get("sandwich"))
    grid = cert.grid
    active = cert.leaves[cert.classes == CLASS_ANNULUS]
    depth_budget = 1 if quick else int(refine_depth)
    out_leaves, out_cls, out_wlo, out_whi, out_g, out_l, out_k = [], [], [], [], [], [], []
    samp_k = np.full(len(edges) - 1, -np.inf)
    base_level = int(cert.leaves[:, 0].max()) if len(cert.leaves) else 0
    n_total = len(cert.leaves)
    depth = 0
    while len(active):
        xlo, xhi, ylo, yhi = _leaf_boxes(grid, active)
        with np.errstate(all="ignore"):
            Vi = eng.enclose_V(xlo, xhi, ylo, yhi)
        cls = np.full(len(active), CLASS_ANNULUS, np.int8)
        cls[Vi.lo > c_out] = CLASS_OUTSIDE
        cls[Vi.hi < c_in] = CLASS_INNER
        ann = cls == CLASS_ANNULUS
        g = np.full(len(active), np.nan)
        ell = np.full(len(active), np.nan)
        kap = np.full(len(active), np.nan)
        if np.any(ann):
            a_x = (xlo[ann], xhi[ann], ylo[ann], yhi[ann])
            with np.errstate(all="ignore"):
                ulo, uhi = law.interval(*a_x)
                enc = eng.enclose_all(*a_x, ulo, uhi)
                uc = law(0.5 * (a_x[0] + a_x[1]), 0.5 * (a_x[2] + a_x[3]))
            g[ann] = enc["Vx"].scale_abs_max()
            ell[ann] = -enc["lfv"].hi
            kap[ann] = kappa_upper(g[ann], ell[ann], p, k1)
            pv = enc["centre"]
            lc = -(pv["a"] + uc * pv["g"])
            kc = kappa_psi(pv["Vx"], lc, p, k1)
            inside = (pv["V"] >= c_in) & (pv["V"] <= c_out) & np.isfinite(kc)
            if np.any(inside):
                jj = np.clip(np.searchsorted(edges, pv["V"][inside], side="right") - 1, 0,
                             len(samp_k) - 1)
                np.maximum.at(samp_k, jj, kc[inside])
        Vlo = np.asarray(Vi.lo, float)
        Vhi = np.asarray(Vi.hi, float)
        # split: κ of the cell well above the sampled κ̂ of the bands it meets
        split = np.zeros(len(active), bool)
        if np.any(ann) and depth < depth_budget:
            ia = np.flatnonzero(ann)
            ref = np.full(len(ia), -np.inf)
            for j in range(len(samp_k)):
                sel = (Vhi[ia] >= edges[j]) & (Vlo[ia] <= edges[j + 1])
                ref[sel] = np.maximum(ref[sel], samp_k[j])
            bad = ~(kap[ia] <= np.where(ref > 0, ref / theta, 0.0))
            split[ia[bad]] = True
            if n_total + 3 * int(split.sum()) > max_cells:
                # keep the budget: split the worst cells first
                nmax = max((max_cells - n_total) // 3, 0)
                cand = np.flatnonzero(split)
                order = np.argsort(-(kap[cand] / np.where(ref[np.searchsorted(ia, cand)] > 0,
                                                          ref[np.searchsorted(ia, cand)], 1e-300)))
                split[:] = False
                split[cand[order[:nmax]]] = True
        keep = ~split
        out_leaves.append(active[keep])
        out_cls.append(cls[keep])
        out_wlo.append(Vlo[keep])
        out_whi.append(Vhi[keep])
        out_g.append(g[keep])
        out_l.append(ell[keep])
        out_k.append(kap[keep])
        par = active[split]
        if not len(par):
            break
        kids = [np.stack([par[:, 0] + 1, 2 * par[:, 1] + di, 2 * par[:, 2] + dj], axis=1)
                for di in (0, 1) for dj in (0, 1)]
        active = np.concatenate(kids)
        n_total += 3 * len(par)
        depth += 1
    leaves = np.concatenate(out_leaves)
    classes = np.concatenate(out_cls)
    w_lo, w_hi = np.concatenate(out_wlo), np.concatenate(out_whi)
    g_sup, ell_inf = np.concatenate(out_g), np.concatenate(out_l)
    kappa_cell = np.concatenate(out_k)
    annm = classes == CLASS_ANNULUS
    kappas = _band_max(edges, w_lo, w_hi, kappa_cell, annm)
    kappas = np.where(np.isneginf(kappas), 0.0, kappas)  # a band no cell meets: nothing to cross
    a0, phi = band_alpha0(edges, kappas, p)
    status, msg = "ok", ""
    if not math.isfinite(a0):
        status, msg = "failed", "every band has a cell where L_f W ≥ 0 is not excluded (Φ = 0)"
    else:
        n_inf = int(np.sum(~np.isfinite(kappas)))
        msg = (f"Φ = {phi:.6g} over {len(kappas)} bands ({n_inf} with κ = ∞), "
               f"{int(annm.sum())} annulus cells after {depth} refinement levels")
    data = {"n_bands": int(n_bands), "refine_depth": depth, "theta": theta,
            "base_level": base_level, "outer_ratio": c_out / c_in,
            "kappa_single_band": float(np.max(kappas)) if np.all(np.isfinite(kappas)) else None,
            "alpha_0_single_band": (band_alpha0(np.array([c_in, c_out]), np.array(
                [np.max(kappas)]), p)[0] if np.all(np.isfinite(kappas)) else None),
            "family": cert.data.get("family")}
    return DissipationCertificate(
        problem=problem, law=law, lyapunov=cert, psi=p, level=level, levels=cert.levels, k1=k1,
        leaves=leaves, classes=classes, w_lo=w_lo, w_hi=w_hi, g_sup=g_sup, ell_inf=ell_inf,
        kappa_cell=kappa_cell, edges=edges, kappas=kappas,
        kappas_sampled=np.where(np.isneginf(samp_k), np.nan, samp_k), phi=phi, alpha_0=a0,
        status=status, message=msg, checks=checks, data=data,
        solve_time_s=time.perf_counter() - t0)
