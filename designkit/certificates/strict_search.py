"""The α₀-driven search for a strict W, and its certification by cells (Section 3.3).

Given the disc {x̄² + ȳ² ≤ level} that the set B of Theorem 2 must contain and ψ ≥ ‖ε(0)‖, the
parameters of a strict candidate (:mod:`designkit.certificates.strict`) are chosen to minimize a
*sampled proxy* of α₀ — Lemma 1's threshold (:func:`designkit.certificates.lemma1.alpha_threshold`)
with m, G, R and dist estimated on a polar grid over the annulus — and the chosen W is then
certified rigorously by interval cells (:func:`designkit.certificates.cells.certify_lyapunov_cells`).
The proxy only chooses; every number the bound rests on comes from the cells.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import sympy as sp
from scipy.optimize import linprog, minimize

from designkit.certificates.cells import CellLyapunovCertificate, certify_lyapunov_cells
from designkit.certificates.feedback_field import XT, YT, feedback_field
from designkit.certificates.lemma1 import alpha_threshold
from designkit.certificates.strict import (
    HARMONIC_ORDER,
    h_range,
    harmonic_h,
    harmonic_h_range,
    harmonic_lyapunov_candidate,
)
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["choose_strict_parameters", "choose_harmonic", "certify_strict_lyapunov"]


def _w_numpy(xb: np.ndarray, yb: np.ndarray, mu: float, beta: float) -> np.ndarray:
    rho = np.hypot(xb, yb)
    return xb * xb + yb * yb + mu * (rho * yb - beta * xb * yb)


def _w_derivatives_numpy(xb: np.ndarray, yb: np.ndarray, u: np.ndarray, mu: float, beta: float,
                         r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ẇ, ∂W/∂x̃, |∇W|) at points, for the drone field (9) (used only to choose parameters)."""
    rho = np.hypot(xb, yb)
    wx = 2 * xb + mu * (xb * yb / rho - beta * yb)
    wy = 2 * yb + mu * (rho + yb * yb / rho - beta * xb)
    yt = yb - r
    xt = xb
    lf = wx * (u * yt + 1) - wy * u * xt
    return lf, wx, np.hypot(wx, wy)


def choose_strict_parameters(problem: Problem, law: FeedbackLaw, level: float, psi: float, *,
                             outer_ratio: float | None = None, n_rho: int = 48, n_phi: int = 192
                             ) -> dict[str, float]:
    """Choose μ, β (and the outer ratio q = c_out/c_in when not given) for the smallest α₀.

    Proxy objective (sampled, used only to choose; the final numbers are certified by cells):
    α₀ of :func:`designkit.certificates.lemma1.alpha_threshold` with m, G, R and
    dist ≈ (c_out − c_in)/max|∇W| estimated on a polar grid over the annulus,
    c_in = level·(1 + μh⁺) (so that the disc {V₀ ≤ level} lies in D_k) and c_out = q·c_in.
    Search: a coarse grid in (β, μρ, q) followed by Nelder–Mead from the best point.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    level : float
        c: the disc {x̄² + ȳ² ≤ c} must lie in D_k.
    psi : float
        ψ ≥ ‖ε(0)‖.
    outer_ratio : float, optional
        A fixed q = c_out/c_in (default: optimized).
    n_rho, n_phi : int, optional
        Sizes of the polar sampling grid of the proxy.

    Returns
    -------
    dict
        ``mu``, ``beta``, ``q`` and the proxy α₀ (``proxy_alpha0``, ∞ when no strict W was found).
    """
    ff = feedback_field(problem)
    r = problem.r
    t1, t2 = ff.target
    rho0 = math.sqrt(level)
    phi = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    k1 = abs(ff.inj[0])

    def _proxy(mu: float, beta: float, q: float) -> float:
        if not (0.02 < beta < 0.98 and mu > 0 and mu * (1 + beta / 2) < 0.95 and q > 1.01):
            return 1e12
        hm, hp = h_range(beta, 2001)
        c_in = level * (1 + mu * hp)
        c_out = q * c_in
        rlo = math.sqrt(c_in / (1 + mu * hp))
        rhi = math.sqrt(c_out / (1 + mu * hm))
        rr = np.linspace(rlo, rhi, n_rho)
        R_, P_ = np.meshgrid(rr, phi)
        xb, yb = R_ * np.sin(P_), R_ * np.cos(P_)
        w = _w_numpy(xb, yb, mu, beta)
        keep = (w >= c_in) & (w <= c_out)
        if not np.any(keep):
            return 1e12
        xb, yb = xb[keep], yb[keep]
        u = law(xb + t1, yb + t2)
        lf, wx, gn = _w_derivatives_numpy(xb, yb, u, mu, beta, -t2 if t2 != 0 else r)
        m = -float(lf.max())
        if m <= 0:
            return 1e9 * (1 + float(lf.max()))
        G = float(np.abs(wx).max())
        dist = (c_out - c_in) / float(gn.max())
        Rm = float(np.max(np.hypot(np.abs(u * (yb + t2) + 1) + k1 * psi, np.abs(u * (xb + t1)))))
        a0 = alpha_threshold(m=m, G=G, psi=psi, tau=dist / (Rm + 1), k1=k1)
        return a0

    best = (math.inf, 0.0, 0.0, 0.0)
    qs = [outer_ratio] if outer_ratio is not None else [1.3, 1.7, 2.5, 4.0]
    for beta in (0.2, 0.4, 0.6, 0.8):
        for mr in (0.05, 0.2, 0.5, 1.0):
            mu = mr / (rho0 * math.sqrt(2)) if rho0 > 0 else 0.1
            mu = min(mu, 0.9 / (1 + beta / 2))
            for q in qs:
                v = _proxy(mu, beta, q)
                if v < best[0]:
                    best = (v, mu, beta, q)
    if not math.isfinite(best[0]) or best[0] >= 1e9:
        return {"mu": best[1] or 0.01, "beta": best[2] or 0.5, "q": best[3] or (outer_ratio or 2.0),
                "proxy_alpha0": math.inf}
    x0 = np.array([math.log(best[1]), best[2], math.log(best[3] - 1.0)])
    if outer_ratio is not None:
        def _obj(x: np.ndarray) -> float:
            return _proxy(math.exp(x[0]), x[1], outer_ratio)
        res = minimize(_obj, x0[:2], method="Nelder-Mead",
                       options={"maxfev": 80, "xatol": 1e-3, "fatol": 1e-3})
        mu, beta, q = math.exp(res.x[0]), float(res.x[1]), float(outer_ratio)
    else:
        def _obj3(x: np.ndarray) -> float:
            return _proxy(math.exp(x[0]), x[1], 1.0 + math.exp(x[2]))
        res = minimize(_obj3, x0, method="Nelder-Mead", options={"maxfev": 120, "xatol": 1e-3, "fatol": 1e-3})
        mu, beta, q = math.exp(res.x[0]), float(res.x[1]), 1.0 + math.exp(res.x[2])
    val = float(res.fun)
    if val > best[0]:
        val, mu, beta, q = best
    # round to short binary numbers (exact in V) and back off slightly into the feasible set
    mu = float(np.float32(mu))
    beta = float(np.float32(beta))
    return {"mu": mu, "beta": beta, "q": float(q), "proxy_alpha0": val}


def choose_harmonic(problem: Problem, law: FeedbackLaw, level: float, psi: float, *,
                    order: int = HARMONIC_ORDER, outer_ratio: float | None = None, h_bound: float = 0.6,
                    n_rho: int = 12, n_phi: int = 256) -> dict[str, Any]:
    """Choose h (order J) by a linear program, then the ratio q = c_out/c_in by a proxy α₀.

    For a ratio q the W-annulus lies in the ρ-annulus [√(c_in/(1+h_b)), √(c_out/(1−h_b))] when
    |h| ≤ h_b.  On samples of that ρ-annulus Ẇ = 2ρρ̇(1 + h) + h'·ρ²φ̇ is linear in the
    coefficients; the LP maximizes t subject to Ẇ ≤ −t at every sample and |h(φ_k)| ≤ h_b on a
    φ grid (HiGHS via scipy.optimize.linprog).  The proxy α₀ (sampled m, G, R, dist) picks q.
    Used only to choose; the final numbers are certified by cells.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    level : float
        c: the disc {x̄² + ȳ² ≤ c} must lie in D_k.
    psi : float
        ψ ≥ ‖ε(0)‖.
    order : int, optional
        J, the order of the trigonometric polynomial h.
    outer_ratio : float, optional
        A fixed q = c_out/c_in (default: the best of 1.2, 1.5, 2, 3).
    h_bound : float, optional
        h_b: the LP keeps |h| ≤ h_b.
    n_rho, n_phi : int, optional
        Sizes of the polar sampling grid.

    Returns
    -------
    dict
        ``coeffs``, ``q``, ``proxy_alpha0`` (∞ when no LP gave a strict W) and the LP's sampled m, G.
    """
    ff = feedback_field(problem)
    t1, t2 = ff.target
    k1 = abs(ff.inj[0])
    f0 = sp.lambdify([XT, YT], list(ff.f0), "numpy")
    f1 = sp.lambdify([XT, YT], list(ff.f1), "numpy")
    phi = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    J = int(order)
    qs = [outer_ratio] if outer_ratio is not None else [1.2, 1.5, 2.0, 3.0]
    best: dict[str, Any] = {"proxy_alpha0": math.inf}
    for q in qs:
        c_in_max = level * (1 + h_bound)
        rlo = math.sqrt(level)  # c_in ≥ level·(1 + h⁺) ≥ level·(1 + min h) ... ρ² ≥ c_in/(1 + h⁺) ≥ level
        rhi = math.sqrt(q * c_in_max / (1 - h_bound))
        rr = np.linspace(rlo, rhi, n_rho)
        R_, P_ = np.meshgrid(rr, phi)
        xb, yb = (R_ * np.sin(P_)).ravel(), (R_ * np.cos(P_)).ravel()
        ph = P_.ravel()
        xt, yt = xb + t1, yb + t2
        u = law(xt, yt)
        a0, a1 = f0(xt, yt), f1(xt, yt)
        fx = np.broadcast_to(a0[0], xt.shape) + u * np.broadcast_to(a1[0], xt.shape)
        fy = np.broadcast_to(a0[1], xt.shape) + u * np.broadcast_to(a1[1], xt.shape)
        rr_dot = xb * fx + yb * fy            # ρρ̇
        r2phi = yb * fx - xb * fy             # ρ²φ̇
        cols = []
        for j in range(1, J + 1):
            for kind in ("cos", "sin"):
                if kind == "cos":
                    hk, hpk = np.cos(j * ph), -j * np.sin(j * ph)
                else:
                    hk, hpk = np.sin(j * ph), j * np.cos(j * ph)
                cols.append(2 * rr_dot * hk + hpk * r2phi)
        Amat = np.column_stack(cols)
        nc = 2 * J
        # variables (c, t); minimize −t; Ẇ_i = 2ρρ̇ + A c ≤ −t  →  A c + t ≤ −2ρρ̇
        A_ub = [np.column_stack([Amat, np.ones(len(xb))])]
        b_ub = [-2 * rr_dot]
        phg = np.linspace(0, 2 * np.pi, 512, endpoint=False)
        H = np.column_stack([f(j * phg) for j in range(1, J + 1) for f in (np.cos, np.sin)])
        A_ub += [np.column_stack([H, np.zeros(len(phg))]), np.column_stack([-H, np.zeros(len(phg))])]
        b_ub += [np.full(len(phg), h_bound), np.full(len(phg), h_bound)]
        res = linprog(np.r_[np.zeros(nc), -1.0], A_ub=np.vstack(A_ub), b_ub=np.concatenate(b_ub),
                      bounds=[(-h_bound, h_bound)] * nc + [(None, None)], method="highs")
        if res.status != 0:
            continue
        coeffs = np.array([float(np.float32(v)) for v in res.x[:nc]])
        try:
            hm, hp = harmonic_h_range(coeffs, 4001)
        except ValueError:
            continue
        if not (hm > -1 and hp < 1):
            continue
        c_in = level * (1 + hp)
        c_out = q * c_in
        h, hpr = harmonic_h(coeffs, ph)
        W = (xb**2 + yb**2) * (1 + h)
        keep = (W >= c_in) & (W <= c_out)
        if not np.any(keep):
            continue
        wd = 2 * rr_dot * (1 + h) + hpr * r2phi
        m = -float(wd[keep].max())
        if m <= 0:
            continue
        # ∂W/∂x̄ = 2x̄(1 + h) + h'·∂φ/∂x̄·ρ² = 2x̄(1 + h) + h'ȳ ;  ∂W/∂ȳ = 2ȳ(1 + h) − h'x̄
        wx = 2 * xb * (1 + h) + hpr * yb
        wy = 2 * yb * (1 + h) - hpr * xb
        G = float(np.abs(wx[keep]).max())
        dist = (c_out - c_in) / float(np.hypot(wx, wy)[keep].max())
        Rm = float(np.max(np.hypot(np.abs(fx) + k1 * psi, np.abs(fy))[W <= c_out]))
        a_0 = alpha_threshold(m=m, G=G, psi=psi, tau=dist / (Rm + 1), k1=k1)
        if a_0 < best["proxy_alpha0"]:
            best = {"coeffs": coeffs.tolist(), "q": q, "proxy_alpha0": a_0, "lp_t": float(res.x[-1]),
                    "proxy_m": m, "proxy_G": G}
    return best




def certify_strict_lyapunov(problem: Problem, law: FeedbackLaw, level: float, psi: float, *,
                            outer_level: float | None = None, outer_ratio: float | None = None,
                            quick: bool = False, family: str = "auto", **cell_kw: Any
                            ) -> CellLyapunovCertificate:
    """Construct a strict W for (9) (chosen for the smallest α₀) and certify it on D_{k+1} \\ D_k.

    ``family``: ``"beta"`` (W = V₀ + μ(ρȳ − βx̄ȳ), μ, β by Nelder–Mead on a proxy),
    ``"harmonic"`` (W = ρ²(1 + h(φ)), h a trigonometric polynomial of order 4 from a linear
    program, :func:`choose_harmonic`; it contains the β family) or ``"auto"`` (both; the one with
    the smaller proxy α₀ is certified).

    ``level`` = c: D_k = {W ≤ c_in} with c_in = c(1 + h⁺) ⊇ the disc {x̄² + ȳ² ≤ c} (h⁺ a rigorous
    upper bound of h); D_{k+1} = {W ≤ c_out} with c_out = ``outer_level`` (in W units) if given,
    else q·c_in with q = ``outer_ratio`` or the optimized ratio.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law (with an interval enclosure).
    level : float
        c > 0 (see above).
    psi : float
        ψ > 0, the radius of the initial errors.
    outer_level : float, optional
        c_out in W units (must exceed c_in).
    outer_ratio : float, optional
        q = c_out/c_in.
    quick : bool, optional
        Coarser proxy grids and cells (a few seconds).
    family : {"auto", "beta", "harmonic"}, optional
        The candidate family.
    **cell_kw : Any
        Passed to :func:`designkit.certificates.cells.certify_lyapunov_cells`.

    Returns
    -------
    CellLyapunovCertificate
        The cell certificate, with the parameter choice in ``data``.

    Raises
    ------
    ValueError
        If ``level``, ``psi``, ``family`` or ``outer_level`` is invalid.
    """
    c = float(level)
    if not (math.isfinite(c) and c > 0):
        raise ValueError(f"level must be a positive number; got level={level!r}")
    p = float(psi)
    if not (math.isfinite(p) and p > 0):
        raise ValueError(f"psi must be a positive number; got psi={psi!r}")
    if family not in ("auto", "beta", "harmonic"):
        raise ValueError(f"family must be 'auto', 'beta' or 'harmonic'; got {family!r}")
    t0 = time.perf_counter()
    q_fixed = outer_ratio
    choice: dict[str, Any] = {}
    if family in ("auto", "beta"):
        prm = choose_strict_parameters(problem, law, c, p, outer_ratio=q_fixed,
                                       n_rho=24 if quick else 48, n_phi=96 if quick else 192)
        choice["beta"] = prm
    if family in ("auto", "harmonic"):
        hp_ = choose_harmonic(problem, law, c, p, outer_ratio=q_fixed,
                              n_rho=8 if quick else 12, n_phi=128 if quick else 256)
        if math.isfinite(hp_["proxy_alpha0"]):
            choice["harmonic"] = hp_
    if not choice:
        raise ValueError("no strict candidate found")  # pragma: no cover - beta always returns
    kind = min(choice, key=lambda k: choice[k]["proxy_alpha0"])
    params = choice[kind]
    if kind == "beta":
        mu, beta = params["mu"], params["beta"]
        coeffs = np.array([mu, 0.0, 0.0, -0.5 * mu * beta])
        hm, hp = h_range(beta)
        hm, hp = mu * hm, mu * hp
    else:
        coeffs = np.array(params["coeffs"])
        hm, hp = harmonic_h_range(coeffs)
    c_in = c * (1 + hp)
    if outer_level is not None:
        c_out = float(outer_level)
        if not c_out > c_in:
            raise ValueError(f"outer_level must exceed the inner W-level c_in = {c_in:.6g}; "
                             f"got {outer_level!r}")
    else:
        c_out = params["q"] * c_in
    if quick:
        cell_kw.setdefault("n_initial", 32)
        cell_kw.setdefault("max_cells", 40_000)
        cell_kw.setdefault("max_depth", 6)
    if kind == "beta":
        cert = certify_lyapunov_cells(problem, law, None, (c_in, c_out), mu=mu, beta=beta, **cell_kw)
        cert.data["harmonics"] = coeffs.tolist()  # the same W: a₁ = μ, b₂ = −μβ/2
    else:
        W = harmonic_lyapunov_candidate(problem, coeffs)
        cell_kw.setdefault("box_half_width", math.sqrt(c_out / (1 + hm)) * 1.02 + 1e-9)
        cert = certify_lyapunov_cells(problem, law, W, (c_in, c_out), sandwich=(1 + hm, 1 + hp),
                                      **cell_kw)
        cert.data.update({"construction": "W = rho^2 (1 + sum_j a_j cos(j phi) + b_j sin(j phi))",
                          "harmonics": coeffs.tolist(), "h_range": [hm, hp]})
    cert.data.update({"disc_level": c, "family": kind, "parameter_choice": choice,
                      "inner_level_rule": "c_in = level·(1 + h⁺): W ≤ ρ²(1 + h⁺) ≤ c_in on the disc",
                      "total_time_s": time.perf_counter() - t0})
    return cert
