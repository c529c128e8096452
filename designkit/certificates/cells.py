"""Cell-based interval certificates of strict Lyapunov decrease for the feedback system (9).

Section 3.3 needs, on an annulus D_{k+1} \\ D_k of level sets D_δ = {V ≤ δ},

    m = inf |L_f V| > 0       and       G = sup |∂V/∂x̃|,

where f = (u ỹ + 1) ∂_x̃ − u x̃ ∂_ỹ is the closed loop (9).  This module certifies both numbers
rigorously for any law with an interval enclosure (``FeedbackLaw.interval``) and any V given as a
sympy expression in the symbols ``xt``, ``yt`` built from +, ×, powers and √ (the strict
candidates W are :mod:`designkit.certificates.strict`; the search for the W with the smallest α₀
is :mod:`designkit.certificates.strict_search`).

**The cell method.**  A box containing D_{c_out} is tiled by an aligned dyadic grid (cell sides
powers of two, so every cell corner is an exact float).  On each cell, with X the cell, c its
centre and U ⊇ u(X) from ``law.interval``: V(X) ⊂ V(X)_naive ∩ (V(c) + ∇V(X)·(X − c)); cells with
V > c_out or V < c_in are outside the annulus.  On the others L_f V = a + u g with
a = ∇V·f₀, g = ∇V·f₁ (f = f₀ + u f₁), and

    L_f V(X) ⊂ [a + u_c g](X) + (U − u_c) g(X),

where u_c is the midpoint of U and [a + u_c g](X) is the centered form intersected with the naive
one (this keeps the cancellation between the two terms at u = u_max).  All arithmetic is
outward-rounded (:mod:`designkit.certificates.intervals`).  Cells whose bound is worse than
``theta`` times the best sampled value (cell centres) are bisected, up to ``max_depth`` levels
or ``max_cells`` cells; the certified m is the minimum over the annulus cells of −sup L_f V(X), and
the sampled minimum is an upper bound of the true m, so the true m lies in [m, m_sampled] — that
gap is the stated tolerance.  ``verify()`` re-checks the tiling exactly (integer cell indices) and
re-evaluates the bounds with ``mpmath.iv`` (independent interval implementation).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from mpmath import iv, mpf

from designkit.certificates.base import LyapunovCertificate, Verdict
from designkit.certificates.feedback_field import XT, YT, FeedbackField, feedback_field
from designkit.certificates.intervals import Interval, compile_interval, compile_mpmath_iv
from designkit.certificates.strict import h_range, strict_lyapunov_candidate
from designkit.expressions import as_expression
from designkit.feedback.law import FeedbackLaw
from designkit.limits import check_limit
from designkit.systems import Problem

__all__ = [
    "CellLyapunovCertificate",
    "certify_lyapunov_cells",
    "cells_on",
    "derived_expressions",
    "CLASS_OUTSIDE",
    "CLASS_INNER",
    "CLASS_ANNULUS",
]

#: the executor of :func:`cells_on`'s block (and its batch size), or None
_AMBIENT: contextvars.ContextVar[tuple[Any, int] | None] = contextvars.ContextVar(
    "designkit_cell_executor", default=None)


@contextlib.contextmanager
def cells_on(executor: Any, batch_cells: int = 20_000) -> Iterator[None]:
    """Inside the ``with`` block, every :func:`certify_lyapunov_cells` call given no executor —
    also the calls deep inside the semiglobal and dissipation certificates — evaluates its
    refinement levels on ``executor`` in batches of ``batch_cells`` cells.

    The certificate is the single-process one (see ``executor`` of :func:`certify_lyapunov_cells`);
    this only says where the cells are computed (``designkit certify semiglobal --scheduler``).

    Parameters
    ----------
    executor : object
        Anything with ``map(fn, items)`` returning the results in order (a Dask client's
        :class:`designkit.analysis.sweep_cells.DaskCellExecutor`, a process pool).
    batch_cells : int, optional
        Cells per batch.

    Yields
    ------
    None

    Raises
    ------
    ValueError
        If ``executor`` has no ``map`` or ``batch_cells`` is not a positive integer.
    """
    if not callable(getattr(executor, "map", None)):
        raise ValueError(f"executor must have a map(fn, items) method; got {type(executor).__name__}")
    if isinstance(batch_cells, bool) or not isinstance(batch_cells, int) or batch_cells < 1:
        raise ValueError(f"batch_cells must be a positive integer; got batch_cells={batch_cells!r}")
    token = _AMBIENT.set((executor, batch_cells))
    try:
        yield
    finally:
        _AMBIENT.reset(token)


# ---------------------------------------------------------------------------------------------
# The cell certificate
# ---------------------------------------------------------------------------------------------

CLASS_OUTSIDE, CLASS_INNER, CLASS_ANNULUS = 0, 1, 2


@dataclass(frozen=True, eq=False)
class CellLyapunovCertificate(LyapunovCertificate):
    """A :class:`LyapunovCertificate` whose m and G come from an interval cell cover.

    Extra data: the grid (origin, cell side ``h0`` of level 0, counts), the leaves as integer
    triples (level, i, j), their class (0 outside D_{c_out}, 1 inside D_{c_in}, 2 meeting the
    annulus) and per annulus leaf the certified sup L_f V and sup |∂V/∂x̃|.

    Attributes
    ----------
    V : sympy expression
        V in the symbols ``xt``, ``yt``.
    levels : (float, float)
        (c_in, c_out).
    m : float
        Certified inf −L_f V on the annulus.
    G : float
        Certified sup |∂V/∂x̃| on the annulus.
    status : str
        Outcome (``SolveStatus``).
    message : str
        What the certificate states, or why it failed.
    method : str
        How it was obtained.
    solve_time_s : float
        Wall time of the construction.
    law_name : str
        Name of the law.
    data : dict
        Engine-specific data (exact ingredients, solver records).
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    grid : dict
        Level-0 grid: origin x0, y0, side h0, counts nx, ny.
    leaves : (N, 3) int ndarray
        Leaves as (level, i, j).
    classes : (N,) int8 ndarray
        0 outside D_{c_out}, 1 inside D_{c_in}, 2 meeting the annulus.
    lfv_hi : (N,) ndarray
        Certified sup L_f V per annulus leaf (NaN elsewhere).
    vx_abs : (N,) ndarray
        Certified sup |∂V/∂x̃| per annulus leaf.
    grad_hi : (N,) ndarray
        Certified sup |∇V| per annulus leaf.
    m_sampled : float
        Sampled min −L_f V at cell centres (an upper bound of the true m).
    G_sampled : float
        Sampled max |∂V/∂x̃| (a lower bound of the true G).
    grad_sup : float
        Certified sup |∇V| on the annulus.
    witness : (float, float) or None
        The sampled point realizing m_sampled.
    """

    problem: Problem | None = None
    law: FeedbackLaw | None = None
    grid: dict[str, Any] = field(default_factory=dict)
    leaves: np.ndarray | None = None          # (N, 3) int64: level, i, j
    classes: np.ndarray | None = None         # (N,) int8
    lfv_hi: np.ndarray | None = None          # (N,) sup L_f V (NaN where not evaluated)
    vx_abs: np.ndarray | None = None          # (N,) sup |∂V/∂x̃|
    grad_hi: np.ndarray | None = None         # (N,) sup |∇V|
    m_sampled: float = math.nan
    G_sampled: float = math.nan
    grad_sup: float = math.nan
    witness: tuple[float, float] | None = None

    # -- geometry ----------------------------------------------------------------------------
    def leaf_boxes(self, mask: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """(xlo, xhi, ylo, yhi) of the leaves (exact floats: dyadic cell corners).

        Parameters
        ----------
        mask : ndarray of bool, optional
            Which leaves (default all).

        Returns
        -------
        tuple of four ndarrays
            xlo, xhi, ylo, yhi.
        """
        return _leaf_boxes(self.grid, self.leaves if mask is None else self.leaves[mask])

    def cells_in(self, which: str = "sublevel") -> tuple[np.ndarray, ...]:
        """Boxes of the leaves covering D_{c_out} (``"sublevel"``) or meeting the annulus.

        Parameters
        ----------
        which : {"sublevel", "annulus"}, optional
            The leaves not outside D_{c_out}, or those meeting the annulus.

        Returns
        -------
        tuple of four ndarrays
            xlo, xhi, ylo, yhi of the selected leaves.
        """
        if which == "annulus":
            mask = self.classes == CLASS_ANNULUS
        else:
            mask = self.classes != CLASS_OUTSIDE
        return self.leaf_boxes(mask)

    # -- verification --------------------------------------------------------------------------
    def verify(self, n_critical: int = 64, n_random: int = 64, full: bool = False, seed: int = 0
               ) -> Verdict:
        """Independent re-check of the cover and of m, G.

        1. Tiling (exact, all leaves): every leaf is an aligned dyadic square of the level-0 grid,
           no leaf contains another, and Σ 4^{−level} equals the number of level-0 cells; hence
           the leaves tile the box exactly.  The box contains D_{c_out}: checked by the class of
           the boundary leaves (all outside, V > c_out, re-checked below among the sampled).
        2. Bounds (``mpmath.iv``, 53-bit directed rounding): on the ``n_critical`` annulus leaves
           with the smallest −sup L_f V, the ``n_critical`` with the largest sup|∂V/∂x̃|, the
           boundary leaves of the box and ``n_random`` seeded random leaves of every class
           (``full=True``: on all leaves), re-derive the class and check sup L_f V ≤ −m and
           sup |∂V/∂x̃| ≤ G with the law's enclosure of u.  Margin: the smallest relative slack.

        Parameters
        ----------
        n_critical : int, optional
            Number of critical leaves re-checked for m and for G.
        n_random : int, optional
            Number of random leaves (and of random boundary leaves) re-checked.
        full : bool, optional
            Re-check every leaf.
        seed : int, optional
            Seed of the random choice of leaves.

        Returns
        -------
        Verdict
            ``verified``, the smallest relative slack as margin, and what was checked; an error during
            the check is a failed verdict, not an exception.
        """
        method = ("exact dyadic tiling check + mpmath.iv re-evaluation "
                  + ("on all leaves" if full else
                     f"on the {n_critical} critical leaves for m and for G, {n_random} random leaves "
                     f"of the box boundary and {n_random} random leaves"))
        if self.leaves is None or self.problem is None or self.law is None:
            return Verdict(False, None, method, "certificate has no cell data")
        try:
            ok_tile, msg = _check_tiling(self.grid, self.leaves)
            if not ok_tile:
                return Verdict(False, -1.0, method, f"tiling check failed: {msg}")
            N = len(self.leaves)
            pick: set[int] = set()
            if full:
                pick = set(range(N))
            else:
                # the stored per-leaf bounds are not believed: every leaf is re-enclosed with the
                # numpy outward-rounded engine (seconds), the reported m, G must hold on all of
                # them, and the critical leaves are chosen from these recomputed bounds
                why, re_cls, re_lfv, re_vx = self._recompute_all()
                if why:
                    return Verdict(False, -1.0, method, why)
                ann = np.flatnonzero(re_cls == CLASS_ANNULUS)
                if self.status != "not_strict" and ann.size:
                    order_m = ann[np.argsort(re_lfv[ann])[::-1]][:n_critical]
                    order_g = ann[np.argsort(re_vx[ann])[::-1]][:n_critical]
                    pick |= set(order_m.tolist()) | set(order_g.tolist())
                bidx = np.flatnonzero(_boundary_mask(self.grid, self.leaves))
                rngb = np.random.default_rng(seed + 1)
                pick |= set(rngb.choice(bidx, size=min(n_random, bidx.size), replace=False).tolist())
                rng = np.random.default_rng(seed)
                pick |= set(rng.choice(N, size=min(n_random, N), replace=False).tolist())
            idx = np.array(sorted(pick), dtype=int)
            res = _mp_check(self, idx)
            if not res["ok"]:
                return Verdict(False, res["margin"], method, res["message"], res)
            bmask = _boundary_mask(self.grid, self.leaves)
            if np.any(self.classes[bmask] != CLASS_OUTSIDE):
                return Verdict(False, -1.0, method, "the box boundary meets D_{c_out}", res)
            return Verdict(True, res["margin"], method,
                           f"tiling exact over {N} leaves; {len(idx)} leaves re-checked with mpmath.iv", res)
        except Exception as exc:  # a verification that cannot run is a failed verification
            return Verdict(False, None, method, f"verification error: {type(exc).__name__}: {exc}")

    def _recompute_all(self) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
        """Re-enclose every leaf (numpy intervals): ("" when the reported m, G hold on all of them,
        else the reason; the recomputed classes, sup L_f V and sup |∂V/∂x̃| per leaf)."""
        sw = self.data.get("sandwich")
        eng = _Engine(self.V, feedback_field(self.problem),
                      None if sw is None else (float(sw[0]), float(sw[1])))
        c_in, c_out = (float(v) for v in self.levels)
        xlo, xhi, ylo, yhi = _leaf_boxes(self.grid, self.leaves)
        with np.errstate(all="ignore"):
            Vi = eng.enclose_V(xlo, xhi, ylo, yhi)
        cls = np.full(len(self.leaves), CLASS_ANNULUS, np.int8)
        cls[Vi.lo > c_out] = CLASS_OUTSIDE
        cls[Vi.hi < c_in] = CLASS_INNER
        if np.any((cls == CLASS_ANNULUS) & (self.classes != CLASS_ANNULUS)):
            return "a leaf stored as outside the annulus meets it", cls, cls, cls
        ann = cls == CLASS_ANNULUS
        lfv = np.full(len(cls), -np.inf)
        vx = np.zeros(len(cls))
        if np.any(ann):
            a_x = (xlo[ann], xhi[ann], ylo[ann], yhi[ann])
            with np.errstate(all="ignore"):
                ulo, uhi = self.law.interval(*a_x)
                enc = eng.enclose_all(*a_x, ulo, uhi)
            lfv[ann] = enc["lfv"].hi
            vx[ann] = enc["Vx"].scale_abs_max()
        if self.status == "verified_bound":
            tol = 1e-12
            worst = float(np.max(lfv[ann])) if np.any(ann) else -np.inf
            if not worst <= -self.m * (1 - tol):
                return (f"a leaf has sup L_f V = {worst:.9g} > −m = {-self.m:.9g} (recomputed for every "
                        "leaf)", cls, lfv, vx)
            gmax = float(np.max(vx[ann])) if np.any(ann) else 0.0
            if not gmax <= self.G * (1 + tol):
                return (f"a leaf has sup |∂V/∂x̃| = {gmax:.9g} > G = {self.G:.9g} (recomputed for every "
                        "leaf)", cls, lfv, vx)
        return "", cls, lfv, vx

    def summary(self) -> dict[str, Any]:
        """JSON-ready description without running ``verify()``."""
        return {
            "V": str(self.V), "levels": list(self.levels), "m": self.m, "G": self.G,
            "status": self.status, "message": self.message, "method": self.method,
            "solve_time_s": self.solve_time_s, "law": self.law_name,
            "m_sampled": self.m_sampled, "G_sampled": self.G_sampled, "grad_sup": self.grad_sup,
            "n_leaves": int(len(self.leaves)) if self.leaves is not None else 0,
            "n_annulus_leaves": int(np.sum(self.classes == CLASS_ANNULUS)) if self.classes is not None else 0,
            "grid": dict(self.grid),
            "witness": list(self.witness) if self.witness is not None else None,
            "data": self.data,
        }

    def to_dict(self, verdict: Verdict | None = None) -> dict[str, Any]:
        """:meth:`summary` plus the verification (run now unless ``verdict`` is given).

        Parameters
        ----------
        verdict : Verdict, optional
            A verdict already computed (default: ``verify()`` runs now).

        Returns
        -------
        dict
            :meth:`summary` with ``verified`` and ``verification``.
        """
        v = self.verify() if verdict is None else verdict
        d = self.summary()
        d.update({"verified": v.verified, "verification": v.to_dict()})
        return d


def _leaf_boxes(grid: dict[str, Any], leaves: np.ndarray) -> tuple[np.ndarray, ...]:
    lev, i, j = leaves[:, 0], leaves[:, 1], leaves[:, 2]
    s = grid["h0"] * np.ldexp(1.0, -lev)
    xlo = grid["x0"] + i * s
    ylo = grid["y0"] + j * s
    return xlo, xlo + s, ylo, ylo + s


def _boundary_mask(grid: dict[str, Any], leaves: np.ndarray) -> np.ndarray:
    lev, i, j = leaves[:, 0], leaves[:, 1], leaves[:, 2]
    nx = grid["nx"] * (1 << lev)
    ny = grid["ny"] * (1 << lev)
    return (i == 0) | (j == 0) | (i == nx - 1) | (j == ny - 1)


def _check_tiling(grid: dict[str, Any], leaves: np.ndarray) -> tuple[bool, str]:
    lev = leaves[:, 0].astype(np.int64)
    if np.any(lev < 0) or np.any(lev > 40):
        return False, "levels out of range"
    nx = grid["nx"] * (np.int64(1) << lev)
    ny = grid["ny"] * (np.int64(1) << lev)
    i, j = leaves[:, 1], leaves[:, 2]
    if np.any(i < 0) or np.any(j < 0) or np.any(i >= nx) or np.any(j >= ny):
        return False, "leaf index outside the grid"
    keys = set(zip(lev.tolist(), i.tolist(), j.tolist(), strict=True))
    if len(keys) != len(leaves):
        return False, "duplicate leaves"
    for (L, a, b) in keys:
        while L > 0:
            L, a, b = L - 1, a // 2, b // 2
            if (L, a, b) in keys:
                return False, f"leaf {(L, a, b)} contains another leaf"
    lmax = int(lev.max())
    total = int(np.sum(np.int64(4) ** (lmax - lev)))
    if total != grid["nx"] * grid["ny"] * 4**lmax:
        return False, f"area mismatch: {total} vs {grid['nx'] * grid['ny'] * 4**lmax}"
    # exactness of corners: h0 a power of two and x0, y0 multiples of h0 · 2^-lmax
    h0 = grid["h0"]
    if math.frexp(h0)[0] != 0.5:
        return False, "h0 is not a power of two"
    return True, "ok"


# -- the bound engine ---------------------------------------------------------------------------


def _smaller(e: sp.Expr) -> sp.Expr:
    """``e`` or its expansion, whichever has fewer operations (expansion exposes cancellations
    such as ∇V₀·f₁ = −2r x̄, but blows up the harmonic W)."""
    ex = sp.expand(e)
    return ex if sp.count_ops(ex) <= sp.count_ops(e) else e


def derived_expressions(V: sp.Expr, ff: FeedbackField) -> dict[str, sp.Expr]:
    """V, ∇V, second derivatives, a = ∇V·f₀, g = ∇V·f₁ (so L_f V = a + u g) and ∇a, ∇g (sympy).

    Parameters
    ----------
    V : sympy expression
        V in the symbols ``xt``, ``yt``.
    ff : FeedbackField
        The feedback system (9), f = f₀ + u f₁.

    Returns
    -------
    dict of str to sympy expression
        ``V``, ``Vx``, ``Vy``, ``Vxx``, ``Vxy``, ``Vyy``, ``a``, ``g``, ``ax``, ``ay``, ``gx``, ``gy``.
    """
    Vx, Vy = sp.diff(V, XT), sp.diff(V, YT)
    a = _smaller(Vx * ff.f0[0] + Vy * ff.f0[1])
    g = _smaller(Vx * ff.f1[0] + Vy * ff.f1[1])
    return {
        "V": V, "Vx": Vx, "Vy": Vy,
        "Vxx": sp.diff(Vx, XT), "Vxy": sp.diff(Vx, YT), "Vyy": sp.diff(Vy, YT),
        "a": a, "g": g,
        "ax": sp.diff(a, XT), "ay": sp.diff(a, YT), "gx": sp.diff(g, XT), "gy": sp.diff(g, YT),
    }


class _Engine:
    """Compiled enclosures of V, ∇V, a = ∇V·f₀, g = ∇V·f₁ and their gradients."""

    def __init__(self, V: sp.Expr, ff: FeedbackField,
                 sandwich: tuple[float, float] | None = None) -> None:
        self.exprs = derived_expressions(V, ff)
        self.sandwich = sandwich
        self.center = ff.target
        self.names = list(self.exprs)
        self.fn = compile_interval([self.exprs[k] for k in self.names], [XT, YT])
        self.fn_V = compile_interval([self.exprs[k] for k in ("V", "Vx", "Vy")], [XT, YT])

    def enclose_V(self, xlo, xhi, ylo, yhi) -> Interval:
        """Enclosure of V on the cells [xlo, xhi] × [ylo, yhi] (naive ∩ centered ∩ sandwich).

        Parameters
        ----------
        xlo, xhi, ylo, yhi : ndarray
            The cells' corners (exact dyadic floats).

        Returns
        -------
        Interval
            V(X) per cell.
        """
        X, Y = Interval(xlo, xhi), Interval(ylo, yhi)
        cx, cy = 0.5 * (xlo + xhi), 0.5 * (ylo + yhi)  # exact for dyadic cells
        V, Vx, Vy = self.fn_V(X, Y)
        Vc = self.fn_V(Interval.point(cx), Interval.point(cy))[0]
        dx, dy = X - Interval.point(cx), Y - Interval.point(cy)
        out = V.intersect(Vc + Vx * dx + Vy * dy)
        if self.sandwich is not None:
            # k⁻ ρ² ≤ V ≤ k⁺ ρ² (proved for the family; finite where the formula is 0/0)
            bx = X - Interval.point(self.center[0])
            by = Y - Interval.point(self.center[1])
            r2 = bx.sqr() + by.sqr()
            lo = r2 * Interval.point(self.sandwich[0])
            hi = r2 * Interval.point(self.sandwich[1])
            out = out.intersect(Interval(lo.lo, hi.hi))
        return out

    def enclose_all(self, xlo, xhi, ylo, yhi, ulo, uhi) -> dict[str, Interval]:
        """Enclosures of V, ∇V, L_f V = a + u g and |∇V| on cells, with u ∈ [ulo, uhi].

        Parameters
        ----------
        xlo, xhi, ylo, yhi : ndarray
            The cells' corners (exact dyadic floats).
        ulo, uhi : ndarray
            The law's enclosure of u on each cell.

        Returns
        -------
        dict
            ``V``, ``Vx``, ``Vy``, ``lfv``, ``grad`` (Interval) and the float values at the centres
            (``centre``).
        """
        X, Y = Interval(xlo, xhi), Interval(ylo, yhi)
        cx, cy = 0.5 * (xlo + xhi), 0.5 * (ylo + yhi)
        e = dict(zip(self.names, self.fn(X, Y), strict=True))
        c = dict(zip(self.names, self.fn(Interval.point(cx), Interval.point(cy)), strict=True))
        dx, dy = X - Interval.point(cx), Y - Interval.point(cy)
        V = e["V"].intersect(c["V"] + e["Vx"] * dx + e["Vy"] * dy)
        Vx = e["Vx"].intersect(c["Vx"] + e["Vxx"] * dx + e["Vxy"] * dy)
        Vy = e["Vy"].intersect(c["Vy"] + e["Vxy"] * dx + e["Vyy"] * dy)
        g = e["g"].intersect(c["g"] + e["gx"] * dx + e["gy"] * dy)
        uc = Interval.point(0.5 * (ulo + uhi))
        E_naive = e["a"] + uc * g
        E_cent = (c["a"] + uc * c["g"]) + (e["ax"] + uc * e["gx"]) * dx + (e["ay"] + uc * e["gy"]) * dy
        E = E_naive.intersect(E_cent)
        U = Interval(np.asarray(ulo, float), np.asarray(uhi, float))
        lfv = E + (U - uc) * g
        grad = (Vx.sqr() + Vy.sqr()).sqrt()
        # float values at the centres (midpoints of the point enclosures), for the sampled bounds
        centre = {k: 0.5 * (c[k].lo + c[k].hi) for k in ("V", "Vx", "Vy", "a", "g")}
        return {"V": V, "Vx": Vx, "Vy": Vy, "lfv": lfv, "grad": grad, "centre": centre}


def _make_grid(center: tuple[float, float], half_width: float, n_target: int) -> dict[str, Any]:
    """Aligned dyadic grid covering [c − L, c + L]²: side h0 = 2^e, corners multiples of h0."""
    L = float(half_width)
    h0 = 2.0 ** math.ceil(math.log2(2 * L / n_target))
    x0 = math.floor((center[0] - L) / h0) * h0
    y0 = math.floor((center[1] - L) / h0) * h0
    nx = int(math.ceil((center[0] + L - x0) / h0))
    ny = int(math.ceil((center[1] + L - y0) / h0))
    return {"x0": x0, "y0": y0, "h0": h0, "nx": nx, "ny": ny}


def certify_lyapunov_cells(
    problem: Problem,
    law: FeedbackLaw,
    V: sp.Expr | None = None,
    levels: tuple[float, float] | None = None,
    *,
    box_half_width: float | None = None,
    n_initial: int = 48,
    theta: float = 0.95,
    max_depth: int = 8,
    max_cells: int = 120_000,
    mu: float | None = None,
    beta: float | None = None,
    sandwich: tuple[float, float] | None = None,
    executor: Any = None,
    batch_cells: int = 20_000,
) -> CellLyapunovCertificate:
    """Certify L_f V ≤ −m < 0 and |∂V/∂x̃| ≤ G on the annulus {c_in ≤ V ≤ c_out} by interval cells.

    Parameters
    ----------
    problem : Problem
        The problem; its feedback system (9) is derived from (5) (:func:`feedback_field`).
    law : FeedbackLaw
        The feedback law; it must have an interval enclosure (``law.interval``).
    V : sympy expression, optional
        V in the symbols ``xt``, ``yt``; default the strict candidate W of
        :mod:`designkit.certificates.strict` with ``mu``, ``beta`` (default μ = 0.2/√c_out,
        β = 0.5).  For W with parameters chosen for the smallest α₀, call
        :func:`designkit.certificates.strict_search.certify_strict_lyapunov`.
    levels : (float, float), optional
        (c_in, c_out) with 0 < c_in < c_out; default (25 r², 50 r²).
    box_half_width : float, optional
        Half-width of the square about the target that contains D_{c_out}.  Default: for W,
        √(c_out/(1 + μh⁻)) (W ≥ ρ²(1 + μh⁻)); otherwise found by doubling from √c_out until
        every box-boundary cell has V > c_out (checked by intervals).
    n_initial : int, optional
        Number of level-0 cells per side (about).
    theta : float, optional
        Refinement threshold: a cell whose bound is worse than ``theta`` times the best sampled
        value is bisected.
    max_depth : int, optional
        Maximum number of bisection levels.
    max_cells : int, optional
        Maximum number of cells.
    mu, beta : float, optional
        Parameters μ, β of the default candidate W (only when ``V`` is None).
    sandwich : (float, float), optional
        (k⁻, k⁺) with k⁻ρ² ≤ V ≤ k⁺ρ² everywhere (ρ the distance to the target), proved by the
        caller (the harmonic family: k± = 1 + h±); intersected with the enclosure of V, which
        keeps it finite where the formula of V is 0/0 at the target.
    executor : object, optional
        Anything whose ``map(fn, items)`` returns the results in the order of ``items`` (a
        :class:`concurrent.futures.Executor`, or
        :class:`designkit.analysis.sweep_cells.DaskCellExecutor` for a Dask client): each
        refinement level with more than ``batch_cells`` cells is evaluated there in batches.
        Every cell's enclosures are computed elementwise and the level's reductions (the
        sampled m and G, the refinement decisions) are taken here over all its cells in order,
        so the certificate is identical to the single-process one (same cells, bounds, verdict).
        None inside a :func:`cells_on` block: that block's executor (and its ``batch_cells``).
    batch_cells : int, optional
        Cells per batch when an ``executor`` is given.

    Returns
    -------
    CellLyapunovCertificate
        ``status`` ``"verified_bound"`` (m > 0 certified), ``"not_strict"`` (a cell centre in
        the annulus has L_f V ≥ −1e−9·scale: m = 0, the witness point is stored) or
        ``"failed"`` (refinement budget exhausted before every annulus cell certified
        L_f V < 0; m = 0 and the message says where).  Never raises on numerical trouble.

    Raises
    ------
    ValueError
        If the law is not a FeedbackLaw or has no interval enclosure, the levels are not
        0 < c_in < c_out, V has symbols other than xt, yt, or the problem has no feedback
        system (9).
    LimitError
        If ``max_cells`` exceeds the limit ``max_cells`` of :mod:`designkit.limits`.
    """
    t0 = time.perf_counter()
    ambient = _AMBIENT.get()
    if executor is None and ambient is not None:  # inside cells_on(...): its executor and batches
        executor, batch_cells = ambient
    if executor is not None and not callable(getattr(executor, "map", None)):
        raise ValueError(f"executor must have a map(fn, items) method; got {type(executor).__name__}")
    if isinstance(batch_cells, bool) or not isinstance(batch_cells, int) or batch_cells < 1:
        raise ValueError(f"batch_cells must be a positive integer; got batch_cells={batch_cells!r}")
    if isinstance(max_cells, bool) or not isinstance(max_cells, int) or max_cells < 1:
        raise ValueError(f"max_cells must be a positive integer; got max_cells={max_cells!r}")
    check_limit("max_cells", max_cells, "the cell budget max_cells")
    ff = feedback_field(problem)
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")
    if law.interval_fn is None:
        raise ValueError(f"law {law.name!r} has no interval enclosure (law.interval); cells need one")
    r = problem.r
    if levels is None:
        levels = (25 * r * r, 50 * r * r)
    try:
        c_in, c_out = (float(v) for v in levels)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"levels must be two numbers (c_in, c_out); got {levels!r}") from exc
    if not (math.isfinite(c_in) and math.isfinite(c_out) and 0 < c_in < c_out):
        raise ValueError(f"levels must satisfy 0 < c_in < c_out; got levels={levels!r}")
    data: dict[str, Any] = {}
    if V is None:
        beta = 0.5 if beta is None else float(beta)
        mu = 0.2 / math.sqrt(c_out) if mu is None else float(mu)
        V = strict_lyapunov_candidate(problem, mu, beta)
        hm, hp = h_range(beta)
        data.update({"construction": "W = V0 + mu (rho ybar - beta xbar ybar)", "mu": mu, "beta": beta,
                     "h_range": [mu * hm, mu * hp],
                     "harmonics": [mu, 0.0, 0.0, -0.5 * mu * beta]})
        sandwich = (1 + mu * hm, 1 + mu * hp)
        if box_half_width is None:
            box_half_width = math.sqrt(c_out / (1 + mu * hm)) * 1.02 + 1e-9
    # a string is parsed by the whitelist grammar; the message names the symbols V may use
    V = as_expression(V, (XT, YT), where="V must be an expression in the symbols xt, yt")
    extra = V.free_symbols - {XT, YT}
    if extra:
        raise ValueError("V must be an expression in the symbols xt, yt; "
                         f"it also has {sorted(map(str, extra))}")
    if sandwich is not None:
        sandwich = (float(sandwich[0]), float(sandwich[1]))
        data["sandwich"] = list(sandwich)
    eng = _Engine(V, ff, sandwich)
    center = ff.target
    grid: dict[str, Any]
    if box_half_width is None:
        L = math.sqrt(c_out) * 1.05
        for _ in range(12):
            grid = _make_grid(center, L, n_initial)
            if _boundary_outside(eng, grid, c_out):
                break
            L *= 2
        else:
            return _failed(problem, law, V, (c_in, c_out), t0, "no box found whose boundary lies "
                           "outside D_{c_out} (is V proper?)", data)
    else:
        L = float(box_half_width)
        for _ in range(4):
            grid = _make_grid(center, L, n_initial)
            if _boundary_outside(eng, grid, c_out):
                break
            L += 2 * grid["h0"]
        else:
            return _failed(problem, law, V, (c_in, c_out), t0,
                           f"box of half-width {box_half_width} does not contain D_c_out", data)
    grid["n_initial"] = n_initial
    box_half_width = L

    ii, jj = np.meshgrid(np.arange(grid["nx"]), np.arange(grid["ny"]), indexing="ij")
    active = np.stack([np.zeros(ii.size, np.int64), ii.ravel(), jj.ravel()], axis=1)
    fin_leaves, fin_cls, fin_lfv, fin_vx, fin_grad = [], [], [], [], []
    m_est, G_est = math.inf, 0.0
    witness = None
    scale = 0.0
    status = "verified_bound"
    message = ""
    n_total = len(active)
    depth = 0
    while len(active):
        ev = _evaluate_level(eng, law, grid, active, c_in, c_out, executor, batch_cells)
        cls, lfv_hi, vx_abs, grad_hi = ev["cls"], ev["lfv_hi"], ev["vx_abs"], ev["grad_hi"]
        ann = cls == CLASS_ANNULUS
        split = np.zeros(len(active), bool)
        if np.any(ann):
            # sampled values at the centres of the annulus cells (in the order of the cells)
            cx, cy, lf_c, inside = ev["cx"], ev["cy"], ev["lf_c"], ev["inside"]
            scale = max(scale, float(np.nanmax(ev["scale"])))
            if np.any(inside):
                k = int(np.argmax(np.where(inside, lf_c, -np.inf)))
                if -lf_c[k] < m_est:
                    m_est = float(-lf_c[k])
                    witness = (float(cx[k]), float(cy[k]))
                G_est = max(G_est, float(np.max(ev["vx_c"][inside])))
            if m_est <= 1e-9 * max(scale, 1.0):
                status = "not_strict"
                message = (f"L_f V = {-m_est:.3g} ≥ 0 (up to 1e-9·scale) at the annulus point "
                           f"(x̃, ỹ) = {witness}: V is not a strict Lyapunov function there, m = 0")
            else:
                bad_m = ~(lfv_hi[ann] <= -theta * m_est)
                bad_g = ~(vx_abs[ann] <= G_est / theta)
                sp_ann = bad_m | bad_g
                split[np.flatnonzero(ann)[sp_ann]] = True
        if status == "not_strict":
            split[:] = False
        if depth >= max_depth or n_total + 3 * int(split.sum()) > max_cells:
            split[:] = False
        keep = ~split
        fin_leaves.append(active[keep])
        fin_cls.append(cls[keep])
        fin_lfv.append(lfv_hi[keep])
        fin_vx.append(vx_abs[keep])
        fin_grad.append(grad_hi[keep])
        par = active[split]
        if len(par) == 0:
            break
        kids = []
        for di in (0, 1):
            for dj in (0, 1):
                kids.append(np.stack([par[:, 0] + 1, 2 * par[:, 1] + di, 2 * par[:, 2] + dj], axis=1))
        active = np.concatenate(kids)
        n_total += 3 * len(par)
        depth += 1
    leaves = np.concatenate(fin_leaves)
    classes = np.concatenate(fin_cls)
    lfv = np.concatenate(fin_lfv)
    vxa = np.concatenate(fin_vx)
    grd = np.concatenate(fin_grad)
    annm = classes == CLASS_ANNULUS
    if not np.any(annm):
        return _failed(problem, law, V, (c_in, c_out), t0, "no cell meets the annulus", data)
    G = float(np.max(vxa[annm]))
    grad_sup = float(np.max(grd[annm]))
    if status == "not_strict":
        m = 0.0
    else:
        worst = float(np.max(lfv[annm]))
        if not worst < 0:
            k = int(np.flatnonzero(annm)[np.argmax(lfv[annm])])
            bx = [float(v[0]) for v in _leaf_boxes(grid, leaves[k:k + 1])]
            status = "failed"
            message = (f"refinement budget (depth {max_depth}, {max_cells} cells) exhausted: the cell "
                       f"{bx} still has sup L_f V = {worst:.3g} ≥ 0 (sampled min −L_f V = {m_est:.3g})")
            m = 0.0
        else:
            m = -worst
            message = (f"L_f V ≤ −{m:.6g} on the annulus {{{c_in:g} ≤ V ≤ {c_out:g}}}, "
                       f"certified on {int(annm.sum())} cells (sampled min −L_f V = {m_est:.6g}, "
                       f"so the true m ∈ [{m:.6g}, {m_est:.6g}])")
    data.update({"n_leaves": int(len(leaves)), "depth": depth, "theta": theta,
                 "max_cells": max_cells, "box_half_width": box_half_width})
    return CellLyapunovCertificate(
        V=V, levels=(c_in, c_out), m=m, G=G, status=status, message=message,
        method=("interval cells: aligned dyadic squares, numpy outward-rounded interval arithmetic "
                "(naive ∩ centered form), u enclosed by law.interval, adaptive bisection"),
        solve_time_s=time.perf_counter() - t0, law_name=law.name, data=data,
        problem=problem, law=law, grid=grid, leaves=leaves, classes=classes, lfv_hi=lfv,
        vx_abs=vxa, grad_hi=grd, m_sampled=m_est if math.isfinite(m_est) else math.nan,
        G_sampled=G_est, grad_sup=grad_sup, witness=witness,
    )


def _evaluate_cells(task: tuple[Any, ...]) -> dict[str, np.ndarray]:
    """Enclosures of one batch of cells (elementwise: independent of how the level is batched).

    ``task`` = (engine, law, grid, cells (k, 3) int64, c_in, c_out).  Returns per cell the class,
    sup L_f V, sup |∂V/∂x̃|, sup |∇V| (NaN outside the annulus) and, per annulus cell in order,
    the centre (cx, cy), L_f V at the centre, whether the centre lies in the annulus, |∂V/∂x̃| at
    the centre and |a| + |g| u_max there (the scale of L_f V).
    """
    eng, law, grid, cells, c_in, c_out = task
    n = len(cells)
    xlo, xhi, ylo, yhi = _leaf_boxes(grid, cells)
    Vi = eng.enclose_V(xlo, xhi, ylo, yhi)
    cls = np.full(n, CLASS_ANNULUS, np.int8)
    cls[Vi.lo > c_out] = CLASS_OUTSIDE
    cls[Vi.hi < c_in] = CLASS_INNER
    ann = cls == CLASS_ANNULUS
    out = {"cls": cls, "lfv_hi": np.full(n, np.nan), "vx_abs": np.full(n, np.nan),
           "grad_hi": np.full(n, np.nan)}
    empty = np.zeros(0)
    out.update({"cx": empty, "cy": empty, "lf_c": empty, "inside": np.zeros(0, bool), "vx_c": empty,
                "scale": empty})
    if np.any(ann):
        a_x = (xlo[ann], xhi[ann], ylo[ann], yhi[ann])
        with np.errstate(all="ignore"):
            ulo, uhi = law.interval(*a_x)
            enc = eng.enclose_all(*a_x, ulo, uhi)
        out["lfv_hi"][ann] = enc["lfv"].hi
        out["vx_abs"][ann] = enc["Vx"].scale_abs_max()
        out["grad_hi"][ann] = enc["grad"].hi
        cx, cy = 0.5 * (a_x[0] + a_x[1]), 0.5 * (a_x[2] + a_x[3])
        with np.errstate(all="ignore"):
            pv = enc["centre"]
            uc = law(cx, cy)
        lf_c = pv["a"] + uc * pv["g"]
        out.update({"cx": cx, "cy": cy, "lf_c": lf_c,
                    "inside": (pv["V"] >= c_in) & (pv["V"] <= c_out) & np.isfinite(lf_c),
                    "vx_c": np.abs(pv["Vx"]), "scale": np.abs(pv["a"]) + np.abs(pv["g"]) * law.u_max})
    return out


def _evaluate_level(eng: _Engine, law: FeedbackLaw, grid: dict[str, Any], active: np.ndarray,
                    c_in: float, c_out: float, executor: Any, batch_cells: int) -> dict[str, np.ndarray]:
    """:func:`_evaluate_cells` on the whole level, here or on ``executor`` in batches (concatenated
    in the order of the cells)."""
    if executor is None or len(active) <= batch_cells:
        return _evaluate_cells((eng, law, grid, active, c_in, c_out))
    n_b = -(-len(active) // batch_cells)
    parts = list(executor.map(_evaluate_cells, [(eng, law, grid, a, c_in, c_out)
                                                for a in np.array_split(active, n_b)]))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _boundary_outside(eng: _Engine, grid: dict[str, Any], c_out: float) -> bool:
    nx, ny = grid["nx"], grid["ny"]
    idx = [(0, i, j) for i in range(nx) for j in (0, ny - 1)] + \
          [(0, i, j) for j in range(ny) for i in (0, nx - 1)]
    leaves = np.array(idx, dtype=np.int64)
    with np.errstate(all="ignore"):
        Vi = eng.enclose_V(*_leaf_boxes(grid, leaves))
    return bool(np.all(Vi.lo > c_out))


def _failed(problem: Problem, law: FeedbackLaw, V: sp.Expr, levels: tuple[float, float], t0: float,
            msg: str, data: dict[str, Any]) -> CellLyapunovCertificate:
    return CellLyapunovCertificate(
        V=V, levels=levels, m=0.0, G=math.nan, status="failed", message=msg, method="interval cells",
        solve_time_s=time.perf_counter() - t0, law_name=law.name, data=data, problem=problem, law=law)


def _lo(x: Any) -> Any:
    return mpf(x.a)


def _hi(x: Any) -> Any:
    return mpf(x.b)


def _mp_check(cert: CellLyapunovCertificate, idx: np.ndarray) -> dict[str, Any]:
    """Re-evaluate class, sup L_f V and sup |∂V/∂x̃| on the leaves ``idx`` with mpmath.iv."""
    ff = feedback_field(cert.problem)
    d = derived_expressions(cert.V, ff)
    exprs = [d[k] for k in ("V", "Vx", "Vy", "a", "g", "Vxx", "Vxy", "Vyy", "ax", "ay", "gx", "gy")]
    f = compile_mpmath_iv(exprs, [XT, YT])
    fV = compile_mpmath_iv(exprs[:3], [XT, YT])
    c_in, c_out = cert.levels
    xlo, xhi, ylo, yhi = _leaf_boxes(cert.grid, cert.leaves[idx])
    ann = cert.classes[idx] == CLASS_ANNULUS
    ulo = np.full(len(idx), np.nan)
    uhi = np.full(len(idx), np.nan)
    if np.any(ann):
        ulo[ann], uhi[ann] = cert.law.interval(xlo[ann], xhi[ann], ylo[ann], yhi[ann])
    sw = cert.data.get("sandwich")
    t1, t2 = ff.target

    def _ivsq(a: Any) -> Any:
        lo, hi = _lo(a), _hi(a)
        mn = 0 if lo <= 0 <= hi else min(abs(lo), abs(hi))
        mx = max(abs(lo), abs(hi))
        return iv.mpf([mn, mx]) * iv.mpf([mn, mx])

    old = iv.prec
    iv.prec = 53
    worst_m, worst_g, worst_cls = math.inf, math.inf, math.inf
    msg = ""
    try:
        for k in range(len(idx)):
            X = iv.mpf([mpf(float(xlo[k])), mpf(float(xhi[k]))])
            Y = iv.mpf([mpf(float(ylo[k])), mpf(float(yhi[k]))])
            cx = iv.mpf(mpf(float(xlo[k])) / 2 + mpf(float(xhi[k])) / 2)
            cy = iv.mpf(mpf(float(ylo[k])) / 2 + mpf(float(yhi[k])) / 2)
            dx, dy = X - cx, Y - cy
            cls = cert.classes[idx[k]]
            fk = f if cls == CLASS_ANNULUS else fV
            e = fk(X, Y)
            c = fk(cx, cy)

            def _meet(p: Any, q: Any) -> Any:
                lo = max(_lo(p), _lo(q))
                hi = min(_hi(p), _hi(q))
                return iv.mpf([lo, hi]) if lo <= hi else p

            Vi = _meet(e[0], c[0] + e[1] * dx + e[2] * dy)
            if sw is not None:
                bx, by = X - iv.mpf(t1), Y - iv.mpf(t2)
                r2 = _ivsq(bx) + _ivsq(by)
                Vi = _meet(Vi, iv.mpf([_lo(r2 * sw[0]), _hi(r2 * sw[1])]))
            cls = cert.classes[idx[k]]
            if cls == CLASS_OUTSIDE:
                worst_cls = min(worst_cls, float((_lo(Vi) - c_out) / c_out))
                continue
            if cls == CLASS_INNER:
                worst_cls = min(worst_cls, float((c_in - _hi(Vi)) / c_in))
                continue
            Vxi = _meet(e[1], c[1] + e[5] * dx + e[6] * dy)
            gi = _meet(e[4], c[4] + e[10] * dx + e[11] * dy)
            uc = iv.mpf((mpf(float(ulo[k])) + mpf(float(uhi[k]))) / 2)
            U = iv.mpf([mpf(float(ulo[k])), mpf(float(uhi[k]))])
            E = _meet(e[3] + uc * gi,
                      (c[3] + uc * c[4]) + (e[8] + uc * e[10]) * dx + (e[9] + uc * e[11]) * dy)
            lfv = E + (U - uc) * gi
            if cert.status != "not_strict" and cert.m > 0:
                worst_m = min(worst_m, float((-_hi(lfv) - cert.m) / cert.m))
            gabs = max(abs(_lo(Vxi)), abs(_hi(Vxi)))
            worst_g = min(worst_g, float((cert.G - gabs) / max(cert.G, 1e-300)))
    finally:
        iv.prec = old
    margin = min(worst_m, worst_g, worst_cls)
    ok = margin >= -1e-12
    if not ok:
        msg = (f"mpmath.iv re-evaluation does not confirm the stored bounds: relative slack "
               f"m {worst_m:.3g}, G {worst_g:.3g}, classes {worst_cls:.3g}")
    return {"ok": ok, "margin": margin, "message": msg, "checked_leaves": int(len(idx)),
            "slack_m": worst_m, "slack_G": worst_g, "slack_class": worst_cls}


