"""The certified region of a feedback law for (9): local exponential stability and a sublevel set.

For the feedback system (9) on its closed planar coordinates, ż_F = f(z_F) = A z_F +
λ(z_F)(B z_F + b_u) + b, under a law λ with λ(z_F*) = u*, :func:`certify_law_region` proves:

1. **Local exponential stability** from the Jacobian J = A + u*B + (B z_F* + b_u)∇λ(z_F*)' at
   the target, decided exactly (:func:`designkit.feedback.linearization.local_stability`:
   tr J < 0 and det J > 0 in rational arithmetic).  A law whose J has an eigenvalue with
   Re λ > 0 destabilizes the target and is refused (status ``failed``); a centre or a zero
   eigenvalue decides nothing (``not applicable`` for this certificate; the centre case — u* at
   an input bound — is :mod:`designkit.certificates.centre_region`'s, which
   :func:`designkit.certificates.general.with_region_certificate` runs then).
2. **A region of attraction** {V ≤ c}, V(δz) = δz' P δz (δz = z_F − z_F*), with P the solution of
   the Lyapunov equation J'P + PJ = −I (solved exactly in ℚ, then rounded to floats; the rigorous
   checks below use the float P as stored) and the largest level c found for which

       V̇(δz) = 2 δz' P f(z_F* + δz) < 0   on   {0 < V ≤ c}

   is proved RIGOROUSLY by interval arithmetic over cells: a dyadic grid (cell sides powers of
   two, corners exact floats) of a square containing {V ≤ C}, C = λ_min(P)(Rℓ)², refined
   best-first where the tests fail.  On a cell X (in δz) either

   (a) the centered form: V̇(X) ⊂ V̇(m) + ∇V̇(X)·(X − m), m the centre, with
       ∇V̇ = 2P f + 2J(z)'P δz and f, J(z) = A + λB + (Bz + b_u)∇λ' enclosed with the law's
       ``interval``/``jacobian_interval``; the cell passes if sup V̇(X) < 0 — or
   (b) the mean-value form about the target: f(z_F*) = 0 (checked exactly), so
       f(z_F* + δz) = J̄ δz with J̄ = ∫₀¹ J(z_F* + tδz) dt in the interval matrix Ĵ = J(hull(X ∪ {0}))
       (the hull is convex), and V̇ = δz'(PJ̄ + J̄'P)δz; the cell passes if every symmetric
       matrix with entries in the enclosure M of PĴ + Ĵ'P is negative definite, which holds
       when sup M₁₁ < 0, sup M₂₂ < 0 and sup M₁₁ · sup M₂₂ > sup M₁₂² (Sylvester's criterion for
       −M, monotone in each entry on that box), all rounded outward.

   Cells with inf V > c lie outside {V ≤ c}.  c is just below the smallest inf V over the cells
   that failed both tests at the finest level, so every point with 0 < V ≤ c lies in a passed
   cell.  Since V̇ < 0 on {0 < V ≤ c}, that compact set is forward invariant and every solution
   in it converges to z_F* (Lyapunov).  Where the drone's global half-plane argument applies
   (:func:`designkit.feedback.gas.half_plane_gas_certificate`), it is the certificate.

``RegionCertificate.verify()`` recomputes everything from the public fields (P, c, the grid and
the leaves, the problem and the law): the exact positivity of P, f(z_F*) = 0 and the Jacobian
test, that the leaves tile the grid (integer indices), that the grid's square contains
{V ≤ c} (exact rational arithmetic), and per leaf the outside test or one of (a), (b).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from scipy.linalg import solve_continuous_lyapunov

from designkit.certificates.base import Verdict
from designkit.certificates.cells import _check_tiling, _leaf_boxes
from designkit.certificates.intervals import Interval
from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.linearization import closed_loop_jacobian, local_stability
from designkit.feedback.subsystem import FeedbackSubsystem, feedback_subsystem
from designkit.feedback.synthesis import has_half_plane_structure
from designkit.limits import LIMITS
from designkit.systems import Problem

__all__ = ["RegionCertificate", "certify_law_region", "region_certificate_from_dict"]

METHOD_NONE, METHOD_CENTERED, METHOD_ORIGIN, METHOD_OUTSIDE = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class RegionCertificate:
    """What :func:`certify_law_region` proved about a law for (9) (module docstring).

    Attributes
    ----------
    status : str
        ``"certified"``, ``"failed"`` (refused: an unstable Jacobian, a level that does not
        check) or ``"not applicable"`` (the mathematics does not apply; ``message`` says why).
    message : str
        What is proved, or why not.
    kind : str
        ``"global"`` (the half-plane GAS argument), ``"sublevel set"`` or ``"none"``.
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    local : dict
        The exact Jacobian test (``local_stability``).
    P : (2, 2) ndarray or None
        The quadratic form of V.
    level : float or None
        The certified level c.
    grid : dict
        The level-0 grid in δz: origin ``x0``, ``y0``, side ``h0`` (a power of two), ``nx``, ``ny``.
    leaves : (N, 3) int ndarray
        The cells (level, i, j).
    methods : (N,) int8 ndarray
        Per cell: 3 outside {V ≤ c}, 1 passed the centered form (a), 2 the mean-value form (b).
    witness : dict or None
        For a refused level: a sampled point with V ≤ level where V̇ ≥ 0, when one was found.
    global_certificate : dict or None
        The half-plane GAS certificate, for kind ``"global"``.
    solve_time_s : float
        Wall time.
    details : dict
        Numbers of the construction (cells evaluated, depth, the searched level C, radius).
    """

    status: str
    message: str
    kind: str
    problem: Problem
    law: FeedbackLaw
    local: dict[str, Any] = field(default_factory=dict)
    P: np.ndarray | None = None
    level: float | None = None
    grid: dict[str, Any] = field(default_factory=dict)
    leaves: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    methods: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    witness: dict[str, Any] | None = None
    global_certificate: dict[str, Any] | None = None
    solve_time_s: float = 0.0
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether a region (global or a sublevel set) is certified."""
        return self.status == "certified"

    def contains(self, z: Any) -> np.ndarray:
        """Whether the points ``z`` (rows (z_F1, z_F2)) lie in the certified region.

        Parameters
        ----------
        z : array_like
            Points in the feedback coordinates, shape (..., 2).

        Returns
        -------
        ndarray of bool
            True inside {V ≤ c} (everywhere for a global certificate, nowhere without one).
        """
        pts = np.asarray(z, dtype=float)
        if self.kind == "global" and self.ok:
            return np.ones(pts.shape[:-1], dtype=bool)
        if not self.ok or self.P is None or self.level is None:
            return np.zeros(pts.shape[:-1], dtype=bool)
        d = pts - np.asarray(self.law.target)
        V = np.einsum("...i,ij,...j->...", d, self.P, d)
        return V <= self.level

    def certified_region(self) -> dict[str, Any]:
        """The certified region described as data (JSON-ready).

        Returns
        -------
        dict
            ``kind`` and, for a sublevel set, ``V`` (the formula), ``P``, ``level``, ``center``
            (z_F*), ``coordinates`` (the problem's feedback indices), ``statement``; for a global
            certificate its ``statement``; ``local`` (exponential, decay rate) always.
        """
        loc = {k: self.local.get(k) for k in ("exponential", "centre", "max_real_part", "trace", "det")}
        out: dict[str, Any] = {"kind": self.kind, "status": self.status, "local": loc}
        if self.kind == "sublevel set" and self.P is not None:
            out |= {"V": "δz' P δz, δz = z_F − z_F*", "P": self.P.tolist(), "level": self.level,
                    "center": list(self.law.target), "coordinates": list(self.problem.feedback_indices),
                    "statement": (f"V̇ < 0 on {{0 < V ≤ {self.level:.6g}}} (interval cells, "
                                  f"{len(self.leaves)} leaves): the set is forward invariant and attracted "
                                  "to z_F*")}
        elif self.kind == "global":
            out["statement"] = "global asymptotic stability by the half-plane Lyapunov/LaSalle argument"
        return out

    def verify(self) -> Verdict:
        """Re-check the certificate from its public fields (module docstring).

        Returns
        -------
        Verdict
            ``verified`` and the margin (for a sublevel set: the smallest certified slack of a
            passed cell's test).
        """
        if self.status != "certified":
            return Verdict(False, None, "none", f"nothing to verify: status {self.status!r}")
        if self.kind == "global":
            cert = half_plane_gas_certificate(self.problem, self.law)
            return Verdict(bool(cert.get("ok")), None, "half-plane GAS argument, exact (sympy)",
                           "" if cert.get("ok") else str(cert.get("message")))
        return _verify_sublevel(self)

    def to_dict(self, cells: bool = False) -> dict[str, Any]:
        """JSON-ready form; ``ok`` mirrors ``status == "certified"``; the cells only with ``cells=True``.

        Parameters
        ----------
        cells : bool
            Include ``leaves`` and ``methods`` (what :func:`region_certificate_from_dict` reads back).

        Returns
        -------
        dict
        """
        v = self.verify()
        out: dict[str, Any] = {
            "kind": self.kind, "status": self.status, "ok": self.ok and v.verified, "message": self.message,
            "certified_region": self.certified_region(), "local": self.local,
            "P": None if self.P is None else self.P.tolist(), "level": self.level, "grid": dict(self.grid),
            "n_cells": int(len(self.leaves)), "witness": self.witness, "solve_time_s": self.solve_time_s,
            "details": self.details, "verified": v.verified, "verification": v.to_dict(),
        }
        if self.global_certificate is not None:
            out["global_certificate"] = self.global_certificate
        if cells:
            out["leaves"] = self.leaves.tolist()
            out["methods"] = self.methods.tolist()
        return out


# ---------------------------------------------------------------------------------------------
# the cell tests
# ---------------------------------------------------------------------------------------------


def _iv(lo: np.ndarray, hi: np.ndarray) -> Interval:
    return Interval(np.asarray(lo, float), np.asarray(hi, float))


def _jacobian_box(fs: FeedbackSubsystem, law: FeedbackLaw, zx: Interval, zy: Interval
                  ) -> tuple[Interval, list[list[Interval]]]:
    """(U, J): enclosures of λ and of J(z) = A + λB + (Bz + b_u)∇λ' over the box zx × zy."""
    U = _iv(*law.interval(zx.lo, zx.hi, zy.lo, zy.hi))
    (gxl, gxh), (gyl, gyh) = law.jacobian_interval(zx.lo, zx.hi, zy.lo, zy.hi)
    G = (_iv(gxl, gxh), _iv(gyl, gyh))
    A, B, bu = fs.A, fs.B, fs.b_u
    g = [B[i, 0] * zx + B[i, 1] * zy + float(bu[i]) for i in range(2)]
    J = [[float(A[i, j]) + U * float(B[i, j]) + g[i] * G[j] for j in range(2)] for i in range(2)]
    return U, J


def _field_box(fs: FeedbackSubsystem, U: Interval, zx: Interval, zy: Interval) -> list[Interval]:
    A, B, b, bu = fs.A, fs.B, fs.b, fs.b_u
    return [float(A[i, 0]) * zx + float(A[i, 1]) * zy + U * (float(B[i, 0]) * zx + float(B[i, 1]) * zy
                                                            + float(bu[i])) + float(b[i]) for i in range(2)]


def _lambda_min_lo(P: np.ndarray) -> float:
    """A rigorous lower bound of λ_min(P) = (a + c)/2 − √(((a − c)/2)² + b²) (interval arithmetic)."""
    a, b, c = (Interval.point(np.array(float(v))) for v in (P[0, 0], P[0, 1], P[1, 1]))
    half = Interval.point(np.array(0.5))
    lam = half * (a + c) - (((half * (a - c)).sqr() + b.sqr()).sqrt())
    return float(lam.lo)


def _V_interval(P: np.ndarray, X: Interval, Y: Interval) -> Interval:
    """V(X × Y) ⊂ naive enclosure, with the lower end raised to λ_min(P) · dist(0, box)² (rigorous)."""
    V = float(P[0, 0]) * X.sqr() + float(2.0 * P[0, 1]) * (X * Y) + float(P[1, 1]) * Y.sqr()
    lam = _lambda_min_lo(P)
    if lam > 0:
        d2 = X.abs().lo * X.abs().lo + Y.abs().lo * Y.abs().lo  # |δ|² ≥ d2 (round down below)
        d2 = np.nextafter(np.nextafter(d2, -np.inf), -np.inf)
        lower = np.nextafter(lam * np.maximum(d2, 0.0), -np.inf)
        V = Interval(np.maximum(V.lo, lower), V.hi)
    return V


def _cell_tests(fs: FeedbackSubsystem, law: FeedbackLaw, P: np.ndarray, xlo: np.ndarray, xhi: np.ndarray,
                ylo: np.ndarray, yhi: np.ndarray) -> dict[str, np.ndarray]:
    """Per cell (δz boxes): inf V, the verdicts and slacks of tests (a) and (b)."""
    tx, ty = (float(v) for v in fs.target)
    X, Y = _iv(xlo, xhi), _iv(ylo, yhi)
    V = _V_interval(P, X, Y)
    p11, p12, p22 = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
    with np.errstate(all="ignore"):
        # (a) centered form about the cell centre m (dyadic: exact)
        mx, my = 0.5 * (xlo + xhi), 0.5 * (ylo + yhi)
        zmx, zmy = Interval.point(mx) + tx, Interval.point(my) + ty
        Um = _iv(*law.interval(zmx.lo, zmx.hi, zmy.lo, zmy.hi))
        fm = _field_box(fs, Um, zmx, zmy)
        Mx, My = Interval.point(mx), Interval.point(my)
        vdot_m = 2.0 * ((p11 * Mx + p12 * My) * fm[0] + (p12 * Mx + p22 * My) * fm[1])
        zx, zy = X + tx, Y + ty
        U, J = _jacobian_box(fs, law, zx, zy)
        f = _field_box(fs, U, zx, zy)
        PX = [p11 * X + p12 * Y, p12 * X + p22 * Y]
        grad = [2.0 * (float(P[k, 0]) * f[0] + float(P[k, 1]) * f[1])
                + 2.0 * (J[0][k] * PX[0] + J[1][k] * PX[1])
                for k in range(2)]
        vdot = vdot_m + grad[0] * (X - Mx) + grad[1] * (Y - My)
        naive = 2.0 * (PX[0] * f[0] + PX[1] * f[1])
        vdot_hi = np.minimum(vdot.hi, naive.hi)
        pass_a = vdot_hi < 0
        # (b) mean-value form about the target over hull(X ∪ {0})
        Hx = _iv(np.minimum(xlo, 0.0), np.maximum(xhi, 0.0))
        Hy = _iv(np.minimum(ylo, 0.0), np.maximum(yhi, 0.0))
        _, Jh = _jacobian_box(fs, law, Hx + tx, Hy + ty)
        # M = PĴ + Ĵ'P: M11 = 2(PĴ)11, M22 = 2(PĴ)22, M12 = (PĴ)12 + (PĴ)21 (each Ĵ entry once)
        m11 = 2.0 * (p11 * Jh[0][0] + p12 * Jh[1][0])
        m22 = 2.0 * (p12 * Jh[0][1] + p22 * Jh[1][1])
        m12 = p11 * Jh[0][1] + p12 * Jh[1][1] + p12 * Jh[0][0] + p22 * Jh[1][0]
        a, d = m11.hi, m22.hi
        prod = Interval.point(a) * Interval.point(d)  # both negative when the test can pass
        det_lo = (prod - m12.sqr()).lo
        pass_b = (a < 0) & (d < 0) & (det_lo > 0)
        slack_b = np.where(pass_b, np.minimum(-a, det_lo / np.maximum(-a, 1e-300)), 0.0)
    return {"v_lo": np.where(np.isnan(V.lo), -np.inf, V.lo), "pass_a": pass_a, "pass_b": pass_b,
            "slack_a": np.where(pass_a, -vdot_hi, 0.0), "slack_b": slack_b}


def _exact_equilibrium(fs: FeedbackSubsystem, law: FeedbackLaw, u_exact: sp.Expr | None = None
                       ) -> tuple[bool, str]:
    """f(z_F*) = 0 exactly at u = λ(z_F*) = u* (rationals); the closed form's value ``u_exact`` and
    the law's float value at z_F* equal u*."""
    q = [[Fraction(float(v)) for v in row] for row in fs.A]
    Bq = [[Fraction(float(v)) for v in row] for row in fs.B]
    t = [Fraction(float(v)) for v in fs.target]
    us = Fraction(float(law.u_target))
    res = [sum(q[i][j] * t[j] for j in range(2)) + us * (sum(Bq[i][j] * t[j] for j in range(2))
           + Fraction(float(fs.b_u[i]))) + Fraction(float(fs.b[i])) for i in range(2)]
    u_num = float(law(*fs.target))
    if any(r != 0 for r in res):
        return False, (f"z_F* is not an exact equilibrium of the float data at u* (residual "
                       f"{[float(r) for r in res]}): the mean-value form needs f(z_F*) = 0")
    if u_num != float(law.u_target):
        return False, f"the law's value at the target is {u_num!r}, not u* = {law.u_target!r}"
    if u_exact is not None and sp.simplify(u_exact - sp.Rational(float(law.u_target))) != 0:
        return False, f"the law's closed form is {u_exact} at the target, not u* = {law.u_target!r}"
    return True, "f(z_F*) = 0 exactly and λ(z_F*) = u*"


def _lyapunov_P(J: sp.Matrix, Q: np.ndarray | None = None) -> np.ndarray:
    """The solution of J'P + PJ = −Q (default Q = I), exact in ℚ, rounded to floats (symmetric)."""
    p1, p2, p3 = sp.symbols("p1 p2 p3")
    Ps = sp.Matrix([[p1, p2], [p2, p3]])
    Qs = sp.eye(2) if Q is None else sp.Matrix([[sp.Rational(float(v)) for v in row] for row in Q])
    eqs = J.T * Ps + Ps * J + Qs
    sol = sp.solve([eqs[0, 0], eqs[0, 1], eqs[1, 1]], [p1, p2, p3], dict=True)
    if not sol:
        raise ValueError("the Lyapunov equation J'P + PJ = −Q has no solution")
    s = sol[0]
    return np.array([[float(s[p1]), float(s[p2])], [float(s[p2]), float(s[p3])]])


def _choose_Q(fs: FeedbackSubsystem, law: FeedbackLaw, J: np.ndarray, radius: float,
              n_dir: int = 128, n_rad: int = 120) -> tuple[np.ndarray, dict[str, Any]]:
    """The weight Q = R(φ) diag(1, κ) R(φ)' whose Lyapunov P gives the largest sampled region.

    For each (φ, κ) on a 12 × 5 grid (κ = 10^{−1…1}: a well-conditioned Q keeps the mean-value
    test (b) passable on coarse cells near the target), P solves J'P + PJ = −Q (floats) and the
    sampled level c(P) = min{V(δz) : V̇(δz) ≥ 0} over a polar sample of the disk of ``radius``
    gives the area π c/√det P of {V ≤ c}; the best Q is returned (the certified level comes from
    the cells afterwards, this is only the choice of V).
    """
    th = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    rr = radius * np.geomspace(1e-4, 1.0, n_rad)
    dx = (rr[:, None] * np.cos(th)[None, :]).ravel()
    dy = (rr[:, None] * np.sin(th)[None, :]).ravel()
    zx, zy = fs.target[0] + dx, fs.target[1] + dy
    with np.errstate(all="ignore"):
        fx, fy = fs.field(zx, zy, law(zx, zy))
    best: tuple[float, np.ndarray, float] = (-math.inf, np.eye(2), math.inf)
    for phi in np.linspace(0, np.pi, 12, endpoint=False):
        R = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        for kappa in np.logspace(-1, 1, 5):
            Q = R @ np.diag([1.0, kappa]) @ R.T
            Q = 0.5 * (Q + Q.T)
            P = solve_continuous_lyapunov(J.T, -Q)
            P = 0.5 * (P + P.T)
            if not np.all(np.linalg.eigvalsh(P) > 0):
                continue
            V = P[0, 0] * dx * dx + 2 * P[0, 1] * dx * dy + P[1, 1] * dy * dy
            vd = 2 * ((P[0, 0] * dx + P[0, 1] * dy) * fx + (P[0, 1] * dx + P[1, 1] * dy) * fy)
            bad = ~(vd < 0)
            vmax = float(np.max(V))
            c = float(np.min(V[bad])) if np.any(bad) else vmax
            # the ellipse {V ≤ c} must lie in the sampled disk to be trusted
            c = min(c, float(np.min(np.linalg.eigvalsh(P))) * radius**2)
            score = c / math.sqrt(np.linalg.det(P))
            if score > best[0]:
                best = (score, Q, c)
    return best[1], {"sampled_area_over_pi": best[0], "sampled_level": best[2]}


def _p_positive(P: np.ndarray) -> bool:
    a, b, c, b2 = (Fraction(float(P[0, 0])), Fraction(float(P[0, 1])), Fraction(float(P[1, 1])),
                   Fraction(float(P[1, 0])))
    return b == b2 and a > 0 and a * c - b * b > 0


def _box_contains_ellipse(P: np.ndarray, c: float, half: float) -> bool:
    """Exactly: {δ'Pδ ≤ c} ⊂ [−half, half]² (the ellipse's extent is √(c (P⁻¹)ᵢᵢ))."""
    a, b, d = Fraction(float(P[0, 0])), Fraction(float(P[0, 1])), Fraction(float(P[1, 1]))
    det = a * d - b * b
    h2 = Fraction(float(half)) ** 2
    C = Fraction(float(c))
    return det > 0 and C * d / det <= h2 and C * a / det <= h2


def _children(leaves: np.ndarray) -> np.ndarray:
    lev, i, j = leaves[:, 0] + 1, 2 * leaves[:, 1], 2 * leaves[:, 2]
    out = [np.stack([lev, i + di, j + dj], axis=1) for di in (0, 1) for dj in (0, 1)]
    return np.concatenate(out, axis=0)


def _witness(fs: FeedbackSubsystem, law: FeedbackLaw, P: np.ndarray, boxes: tuple[np.ndarray, ...],
             level: float, n: int = 64, seed: int = 0) -> dict[str, Any] | None:
    """A sampled δz in the given boxes with V ≤ level and V̇ ≥ 0 (float arithmetic), if any."""
    xlo, xhi, ylo, yhi = boxes
    if len(xlo) == 0:
        return None
    rng = np.random.default_rng(seed)
    k = rng.integers(0, len(xlo), size=n * min(len(xlo), 256))
    dx = xlo[k] + rng.random(k.size) * (xhi[k] - xlo[k])
    dy = ylo[k] + rng.random(k.size) * (yhi[k] - ylo[k])
    V = P[0, 0] * dx * dx + 2 * P[0, 1] * dx * dy + P[1, 1] * dy * dy
    zx, zy = fs.target[0] + dx, fs.target[1] + dy
    fx, fy = fs.field(zx, zy, law(zx, zy))
    vdot = 2 * ((P[0, 0] * dx + P[0, 1] * dy) * fx + (P[1, 0] * dx + P[1, 1] * dy) * fy)
    bad = (V <= level) & (V > 0) & (vdot >= 0)
    if not np.any(bad):
        return None
    i = int(np.argmax(np.where(bad, vdot, -np.inf)))
    return {"z_F": [float(zx[i]), float(zy[i])], "V": float(V[i]), "Vdot": float(vdot[i])}


def certify_law_region(
    problem: Problem,
    law: FeedbackLaw,
    *,
    level: float | None = None,
    radius: float = 32.0,
    n0: int = 32,
    max_depth: int = 12,
    max_cells: int = 200000,
    batch: int = 4096,
) -> RegionCertificate:
    """Certify local exponential stability and a region of attraction of ``law`` for (9) (module docstring).

    Parameters
    ----------
    problem : Problem
        The problem; its feedback coordinates must be a closed planar subsystem.
    law : FeedbackLaw
        The law; the sublevel certificate needs its sympy view (for the exact Jacobian), its
        ``interval`` and ``jacobian_interval`` enclosures.
    level : float or None
        A level c to prove (refused, status ``failed``, when it does not check); None: the largest
        level the cells prove up to C = λ_min(P)(radius·ℓ)².
    radius : float
        The searched disk radius in units of the law's length scale ℓ (``law.length_scale``).
    n0 : int
        Cells per side of the level-0 grid (a power of two).
    max_depth : int
        Bisection levels.
    max_cells : int
        Budget of evaluated cells (at most ``LIMITS.max_cells``).
    batch : int
        Failing cells refined per round (those of smallest inf V first).

    Returns
    -------
    RegionCertificate
        Never raises for a problem or law to which the mathematics does not apply: the status
        says so.

    Raises
    ------
    ValueError
        If an option is out of range.
    """
    t0 = time.perf_counter()
    for nm, v, lo, hi in (("n0", n0, 1, 4096), ("max_depth", max_depth, 0, 30),
                          ("max_cells", max_cells, 1, LIMITS.max_cells), ("batch", batch, 1, 10**7)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or not lo <= v <= hi:
            raise ValueError(f"{nm} must be an integer in [{lo}, {hi}]; got {v!r}")
    if n0 & (n0 - 1):
        raise ValueError(f"n0 must be a power of two; got {n0}")
    if isinstance(radius, bool) or not (isinstance(radius, int | float) and math.isfinite(radius)
                                        and radius > 0):
        raise ValueError(f"radius must be a positive finite number; got {radius!r}")
    if level is not None and (isinstance(level, bool) or not isinstance(level, int | float)
                              or not (math.isfinite(level) and level > 0)):
        raise ValueError(f"level must be a positive finite number; got {level!r}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")

    def result(status: str, message: str, kind: str = "none", **kw: Any) -> RegionCertificate:
        return RegionCertificate(status=status, message=message, kind=kind, problem=problem, law=law,
                                 solve_time_s=time.perf_counter() - t0, **kw)

    try:
        fs = feedback_subsystem(problem)
    except ValueError as exc:
        return result("not applicable", f"not applicable: the feedback coordinates are not a closed planar "
                                        f"subsystem ({exc})")
    if level is None and has_half_plane_structure(problem):
        cert = half_plane_gas_certificate(problem, law)
        if cert.get("ok"):
            return result("certified", "global asymptotic stability of z_F* (the half-plane Lyapunov/LaSalle "
                                       "argument, exact)", "global", global_certificate=cert,
                          local=local_stability(problem, law))
    loc = local_stability(problem, law)
    if loc.get("J") is None:
        return result("not applicable", f"not applicable: {loc['message']}", local=loc)
    if not loc["exponential"]:
        if loc["unstable"]:
            return result("failed", f"refused: the law destabilizes z_F*: {loc['message']}", local=loc)
        return result("not applicable", f"not applicable: {loc['message']}; no quadratic V from the "
                                        "linearization" + ("; the centre case has its own certificate, a "
                                                           "quartic weak-focus V "
                                                           "(designkit.certificates.centre_region)"
                                                           if loc.get("centre") else ""), local=loc)
    jac = closed_loop_jacobian(problem, law)
    ok, msg = _exact_equilibrium(fs, law, jac["u_at_target"])
    if not ok:
        return result("not applicable", f"not applicable: {msg}", local=loc)
    if law.interval_fn is None or law.jacobian_interval_fn is None:
        return result("not applicable", "not applicable: the law has no interval enclosure of u and ∇u "
                                        "(interval_fn, jacobian_interval_fn), which the cells need",
                      local=loc)
    J = jac["J"]
    ell = law.length_scale
    Q, q_info = _choose_Q(fs, law, np.array(J.tolist(), dtype=float), radius * ell)
    Q = np.round(Q, 6)
    P = _lyapunov_P(J, Q)
    if not _p_positive(P):
        return result("failed", "the float P of J'P + PJ = −I is not positive definite", local=loc)
    ev = np.linalg.eigvalsh(P)
    # the searched level: the disk of ``radius`` ℓ, or 4× the sampled level (the ellipse twice as
    # wide) when that is smaller — the cells then resolve the region where V̇ < 0 may hold
    C = float(level) if level is not None else min(float(ev[0] * (radius * ell) ** 2),
                                                   4.0 * float(q_info["sampled_level"]) * (1 + 1e-9))
    half_needed = math.sqrt(C * max(P[1, 1], P[0, 0]) / (P[0, 0] * P[1, 1] - P[0, 1] ** 2)) * (1 + 1e-9)
    H = 2.0 ** math.ceil(math.log2(half_needed))
    grid = {"x0": -H, "y0": -H, "h0": 2 * H / n0, "nx": n0, "ny": n0}
    if not _box_contains_ellipse(P, C, H):
        return result("failed", "internal: the grid does not contain the searched ellipse", local=loc)
    ii, jj = np.meshgrid(np.arange(n0), np.arange(n0), indexing="ij")
    active = np.stack([np.zeros(n0 * n0, dtype=np.int64), ii.ravel(), jj.ravel()], axis=1)
    done_leaves: list[np.ndarray] = []
    done_methods: list[np.ndarray] = []
    fail_leaves = np.zeros((0, 3), dtype=np.int64)
    fail_vlo = np.zeros(0)
    n_eval = 0
    budget_hit = False
    while len(active):
        n_eval += len(active)
        r = _cell_tests(fs, law, P, *_leaf_boxes(grid, active))
        outside = r["v_lo"] > C
        passed = ~outside & (r["pass_a"] | r["pass_b"])
        meth = np.where(outside, METHOD_OUTSIDE, np.where(r["pass_a"], METHOD_CENTERED, METHOD_ORIGIN))
        keep = outside | passed
        done_leaves.append(active[keep])
        done_methods.append(meth[keep].astype(np.int8))
        fail_leaves = np.concatenate([fail_leaves, active[~keep]])
        fail_vlo = np.concatenate([fail_vlo, r["v_lo"][~keep]])
        if not len(fail_leaves):
            break
        at_max = fail_leaves[:, 0] >= max_depth
        c_star = float(np.min(fail_vlo[at_max])) if np.any(at_max) else math.inf
        refinable = np.flatnonzero(~at_max & (fail_vlo < c_star))
        if level is not None and c_star <= C:
            break  # a failing cell of the finest level meets {V ≤ level}: refused
        if not len(refinable) or n_eval + 4 * min(batch, len(refinable)) > max_cells:
            budget_hit = bool(len(refinable))
            break
        order = refinable[np.argsort(fail_vlo[refinable], kind="stable")][:batch]
        active = _children(fail_leaves[order])
        mask = np.ones(len(fail_leaves), dtype=bool)
        mask[order] = False
        fail_leaves, fail_vlo = fail_leaves[mask], fail_vlo[mask]
    c_fail = float(np.min(fail_vlo)) if len(fail_vlo) else math.inf
    limiting = None
    if len(fail_vlo):
        k = int(np.argmin(fail_vlo))
        bx = [float(v[0]) for v in _leaf_boxes(grid, fail_leaves[k:k + 1])]
        limiting = {"cell_dz": bx, "level": int(fail_leaves[k, 0]), "inf_V": c_fail}
    details = {"cells_evaluated": int(n_eval), "searched_level": C, "radius_scale": radius, "scale": ell,
               "max_depth": max_depth, "n0": n0, "budget_exhausted": budget_hit,
               "lambda_P": [float(v) for v in ev], "Q": Q.tolist(), "limiting_cell": limiting} | q_info
    leaves = np.concatenate(done_leaves + [fail_leaves]) if done_leaves else fail_leaves
    methods = np.concatenate(done_methods + [np.full(len(fail_leaves), METHOD_NONE, dtype=np.int8)])
    if level is not None:
        if c_fail <= C:
            boxes = _leaf_boxes(grid, fail_leaves[fail_vlo <= C])
            wit = _witness(fs, law, P, boxes, C)
            why = (f"a sampled point has V = {wit['V']:.6g} ≤ level and V̇ = {wit['Vdot']:.3g} ≥ 0"
                   if wit else "no counterexample was sampled (the cells were too coarse to prove it)")
            return result("failed", f"refused: V̇ < 0 on {{0 < V ≤ {C:.6g}}} is not proved: {why}", local=loc,
                          P=P, level=None, grid=grid, leaves=leaves, methods=methods, witness=wit,
                          details=details)
        c = C
    else:
        c = min(C, float(np.nextafter(c_fail, -math.inf)) * (1 - 1e-12)) if math.isfinite(c_fail) else C
        if not c > 0:
            return result("failed", "no positive level is proved (a failing cell touches the target)",
                          local=loc,
                          P=P, grid=grid, leaves=leaves, methods=methods, details=details)
    # the failing cells lie outside {V ≤ c}
    methods = np.where(methods == METHOD_NONE, METHOD_OUTSIDE, methods).astype(np.int8)
    cert = result("certified", (f"local exponential stability ({loc['message']}); region of attraction "
                                f"{{δz' P δz ≤ {c:.6g}}} (V̇ < 0 proved on {len(leaves)} interval cells)"),
                  "sublevel set", local=loc, P=P, level=c, grid=grid, leaves=leaves, methods=methods,
                  details=details | {"level_limited_by": "searched level" if c == C else "failing cells"})
    return cert


def _verify_sublevel(cert: RegionCertificate) -> Verdict:
    """The recomputation of a sublevel certificate (module docstring)."""
    method = ("exact: P > 0, f(z_F*) = 0, tr J < 0 < det J, tiling and ellipse ⊂ grid (ℚ); per cell "
              "interval tests (a)/(b) recomputed (outward-rounded numpy intervals)")
    problem, law, P, c, grid = cert.problem, cert.law, cert.P, cert.level, cert.grid
    try:
        fs = feedback_subsystem(problem)
    except ValueError as exc:
        return Verdict(False, None, method, str(exc))
    if P is None or c is None or not (isinstance(c, float) and math.isfinite(c) and c > 0):
        return Verdict(False, None, method, "P or the level is missing")
    P = np.asarray(P, dtype=float)
    if P.shape != (2, 2) or not _p_positive(P):
        return Verdict(False, None, method, "P is not symmetric positive definite (exact check)")
    try:
        u_exact = closed_loop_jacobian(problem, law)["u_at_target"]
    except ValueError as exc:
        return Verdict(False, None, method, str(exc))
    ok, msg = _exact_equilibrium(fs, law, u_exact)
    if not ok:
        return Verdict(False, None, method, msg)
    loc = local_stability(problem, law)
    if not loc["exponential"]:
        return Verdict(False, None, method, f"the Jacobian test fails: {loc['message']}")
    try:
        keys = {"x0", "y0", "h0", "nx", "ny"}
        if set(grid) != keys:
            raise ValueError(f"grid keys {sorted(grid)}")
        g = {k: (int(grid[k]) if k in ("nx", "ny") else float(grid[k])) for k in keys}
    except (TypeError, ValueError) as exc:
        return Verdict(False, None, method, f"bad grid: {exc}")
    H = g["h0"] * g["nx"] / 2
    if not (g["nx"] == g["ny"] and g["x0"] == -H and g["y0"] == -H and _box_contains_ellipse(P, c, H)):
        return Verdict(False, None, method, "the grid's square does not contain {V ≤ c} (exact check)")
    leaves = np.asarray(cert.leaves, dtype=np.int64)
    methods = np.asarray(cert.methods, dtype=np.int64)
    if leaves.ndim != 2 or leaves.shape[1] != 3 or methods.shape != (len(leaves),) or not len(leaves):
        return Verdict(False, None, method, "leaves/methods malformed")
    ok, why = _check_tiling(g, leaves)
    if not ok:
        return Verdict(False, None, method, f"the cells do not tile the grid: {why}")
    r = _cell_tests(fs, law, P, *_leaf_boxes(g, leaves))
    outside = r["v_lo"] > c
    good = np.where(methods == METHOD_OUTSIDE, outside,
                    np.where(methods == METHOD_CENTERED, r["pass_a"],
                             np.where(methods == METHOD_ORIGIN, r["pass_b"], False)))
    if not np.all(good):
        k = int(np.flatnonzero(~good)[0])
        return Verdict(False, None, method, f"cell {leaves[k].tolist()} (method {int(methods[k])}) does not "
                                            "re-check", details={"failed_cells": int(np.sum(~good))})
    slack = np.where(methods == METHOD_CENTERED, r["slack_a"],
                     np.where(methods == METHOD_ORIGIN, r["slack_b"], np.inf))
    margin = float(np.min(slack)) if np.any(methods != METHOD_OUTSIDE) else math.inf
    return Verdict(True, margin, method, "", details={"cells": int(len(leaves)),
                                                      "inside_cells": int(np.sum(methods != METHOD_OUTSIDE))})


def region_certificate_from_dict(problem: Problem, law: FeedbackLaw, data: dict[str, Any]
                                 ) -> RegionCertificate:
    """Rebuild a sublevel certificate from ``to_dict(cells=True)`` output, to be re-verified.

    Nothing in ``data`` is believed: ``verify()`` recomputes every check from P, the level, the
    grid and the cells against ``problem`` and ``law``.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    data : dict
        The stored certificate (with ``P``, ``level``, ``grid``, ``leaves``, ``methods``).

    Returns
    -------
    RegionCertificate
        With status ``"certified"`` claimed; call ``verify()``.

    Raises
    ------
    ValueError
        If a key is missing or malformed.
    """
    if not isinstance(data, dict):
        raise ValueError(f"a region certificate must be a JSON object; got {type(data).__name__}")
    for key in ("P", "level", "grid", "leaves", "methods"):
        if key not in data:
            raise ValueError(f"region certificate lacks the key {key!r}")
    try:
        P = np.asarray(data["P"], dtype=float)
        leaves = np.asarray(data["leaves"], dtype=np.int64).reshape(-1, 3)
        methods = np.asarray(data["methods"], dtype=np.int8).ravel()
        level = float(data["level"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"region certificate: malformed P, level or cells ({str(exc)[:120]})") from None
    if len(leaves) > LIMITS.max_cells:
        raise ValueError(f"region certificate: {len(leaves)} cells exceed the limit {LIMITS.max_cells}")
    if not isinstance(data["grid"], dict):
        raise ValueError("region certificate: grid must be an object")
    return RegionCertificate(status="certified", message="rebuilt from data; verify() re-checks it",
                             kind="sublevel set", problem=problem, law=law, local={}, P=P, level=level,
                             grid=dict(data["grid"]), leaves=leaves, methods=methods)
