"""Monte Carlo validation of Theorem 2's α₀ with the shared batch simulator.

B = {(ẑ(0), z(0)) : z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k, ‖ẑ(0) − z(0)‖ ≤ ψ}, sampled uniformly (seeded) in
the coordinates (Π(ẑ(0)), ε(0)): Π(ẑ(0)) uniform in D_k = {V ≤ c_in} (rejection from the
certificate's box), ε(0) uniform in the ball ‖ε‖ ≤ ψ; then z₂,₃(0) = ẑ₂,₃(0) − ε₂,₃(0),
z₁(0) = z₂(0)² + z₃(0)² (on 𝒵) and ẑ₁(0) = z₁(0) + ε₁(0).

For each trajectory of (7) at a given α the checks are what Section 3.3 claims:

* **bounded**: max_t V(Π(ẑ(t))) ≤ c_out (the simulator's ``max_monitor`` with V as monitor,
  evaluated after every accepted step), i.e. Π(ẑ) never leaves D_{k+1};
* **ε non-increasing**: max_t ‖ε(t)‖ ≤ ‖ε(0)‖(1 + 1e−6) + 1e−9 (identity (10));
* **converged**: the simulator's target event — ‖Π(ẑ) − (0, −r)‖ < ``target_tol`` and
  ‖ε‖ < ``eps_tol`` — within the horizon ``t_final``.

The empirical threshold is found by bisection on α (the smallest α at which all samples pass
all three checks; monotonicity in α is assumed, not proved, and the sample count is reported).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.cells import CellLyapunovCertificate
from designkit.certificates.feedback_field import XT, YT
from designkit.expressions import as_expression
from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ConstantGainObserver, validate_alpha
from designkit.simulation import simulate_batch
from designkit.systems import Problem

__all__ = ["monitor_for", "sample_B", "run_checks", "validate", "find_threshold", "default_horizon",
           "basin_slice", "V_numpy"]

_W_MONITOR = '''
def monitor(xt, yt, p):
    # W = xb^2 + yb^2 + mu (rho yb - beta xb yb), p = (x*, y*, mu, beta)
    xb = xt - p[0]
    yb = yt - p[1]
    rho = math.sqrt(xb * xb + yb * yb)
    return xb * xb + yb * yb + p[2] * (rho * yb - p[3] * xb * yb)
'''


_H_MONITOR = '''
def monitor(xt, yt, p):
    # W = rho^2 (1 + sum_{j<=4} a_j cos(j phi) + b_j sin(j phi)), x̄ = rho sin phi, ȳ = rho cos phi
    # p = (x*, y*, a1, b1, a2, b2, a3, b3, a4, b4)
    xb = xt - p[0]
    yb = yt - p[1]
    r2 = xb * xb + yb * yb
    if r2 == 0.0:
        return 0.0
    rho = math.sqrt(r2)
    c1 = yb / rho
    s1 = xb / rho
    c2 = c1 * c1 - s1 * s1
    s2 = 2.0 * s1 * c1
    c3 = c2 * c1 - s2 * s1
    s3 = s2 * c1 + c2 * s1
    c4 = c3 * c1 - s3 * s1
    s4 = s3 * c1 + c3 * s1
    h = p[2] * c1 + p[3] * s1 + p[4] * c2 + p[5] * s2 + p[6] * c3 + p[7] * s3 + p[8] * c4 + p[9] * s4
    return r2 * (1.0 + h)
'''


def monitor_for(cert: CellLyapunovCertificate) -> tuple[str, list[float]]:
    """(source, params) of ``def monitor(xt, yt, p)`` evaluating the certificate's V.

    For the constructed W the source is fixed and (x*, y*, μ, β) are parameters (the compiled
    kernel is reused across certificates); any other V is printed by ``sympy.pycode``.

    Parameters
    ----------
    cert : CellLyapunovCertificate
        The certificate whose V is monitored.

    Returns
    -------
    (str, list of float)
        The monitor's source and its parameter vector p.
    """
    d = cert.data
    if "harmonics" in d and len(d["harmonics"]) <= 8 and cert.problem is not None:
        t1, t2 = (float(v) for v in cert.problem.feedback_target)
        c = list(d["harmonics"]) + [0.0] * (8 - len(d["harmonics"]))
        return _H_MONITOR, [t1, t2, *[float(v) for v in c]]
    if "mu" in d and "beta" in d and cert.problem is not None:
        t1, t2 = (float(v) for v in cert.problem.feedback_target)
        return _W_MONITOR, [t1, t2, float(d["mu"]), float(d["beta"])]
    V = as_expression(cert.V, (XT, YT), where="V")
    body = sp.pycode(V.subs({XT: sp.Symbol("xt"), YT: sp.Symbol("yt")}), fully_qualified_modules=True)
    return f"def monitor(xt, yt, p):\n    return {body}\n", []


def V_numpy(cert: CellLyapunovCertificate) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """V as a numpy function; V(target) = 0 where the formula is 0/0 (harmonic W)."""
    f = sp.lambdify([XT, YT], cert.V, "numpy")
    t1, t2 = (float(v) for v in cert.problem.feedback_target)

    def V(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        with np.errstate(all="ignore"):
            v = np.broadcast_to(np.asarray(f(x, y), float), np.broadcast(x, y).shape)
        return np.where(np.isnan(v) & (x == t1) & (y == t2), 0.0, v)

    return V


def sample_B(problem: Problem, cert: CellLyapunovCertificate, psi: float, n: int, seed: int = 0
             ) -> tuple[np.ndarray, np.ndarray]:
    """(z0, zhat0), each (n, 3), uniform on B in the coordinates (Π(ẑ(0)), ε(0)) (module doc).

    Parameters
    ----------
    problem : Problem
        The problem.
    cert : CellLyapunovCertificate
        The cell certificate of V on the annulus (its V, levels and grid).
    psi : float
        ψ > 0, the radius of the initial errors.
    n : int
        Number of samples.
    seed : int, optional
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    (ndarray, ndarray)
        z(0) and ẑ(0), each (n, 3).

    Raises
    ------
    ValueError
        If ``n`` is not a positive integer, ψ is not positive, or the embedding is not drone-shaped.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"samples must be a positive integer; got {n!r}")
    if not (psi > 0 and math.isfinite(psi)):
        raise ValueError(f"psi must be a positive number; got {psi!r}")
    n = int(n)
    rng = np.random.default_rng(seed)
    Vf = V_numpy(cert)
    c_in = cert.levels[0]
    g = cert.grid
    x0, y0 = g["x0"], g["y0"]
    x1, y1 = x0 + g["nx"] * g["h0"], y0 + g["ny"] * g["h0"]
    pts: list[np.ndarray] = []
    got = 0
    while got < n:
        cand = np.column_stack([rng.uniform(x0, x1, 4 * n), rng.uniform(y0, y1, 4 * n)])
        keep = cand[Vf(cand[:, 0], cand[:, 1]) <= c_in]
        pts.append(keep)
        got += len(keep)
    w = np.concatenate(pts)[:n]
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rad = psi * rng.uniform(0, 1, n) ** (1 / 3)
    eps = d * rad[:, None]
    idx = list(problem.feedback_indices)
    other = [j for j in range(problem.system.n) if j not in idx]
    if other != [0] or problem.system.n != 3:
        raise ValueError("sample_B is written for the drone-shaped embedding z = (x̃² + ỹ², x̃, ỹ)")
    z = np.empty((n, 3))
    z[:, 1:] = w - eps[:, 1:]
    z[:, 0] = z[:, 1] ** 2 + z[:, 2] ** 2
    zh = np.empty((n, 3))
    zh[:, 1:] = w
    zh[:, 0] = z[:, 0] + eps[:, 0]
    return z, zh


def run_checks(problem: Problem, law: FeedbackLaw, cert: CellLyapunovCertificate, alpha: float,
               z0: np.ndarray, zh0: np.ndarray, *, t_final: float, target_tol: float, eps_tol: float,
               t_eval: np.ndarray | None = None, engine: str = "auto") -> dict[str, Any]:
    """Simulate (7) at α from (z0, zh0) and apply the three checks (module docstring).

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    cert : CellLyapunovCertificate
        The cell certificate (its V is the monitor, its c_out the bound of D_{k+1}).
    alpha : float
        The observer's α > 0.
    z0, zh0 : (N, n) ndarray
        Initial plant and observer states.
    t_final : float
        The horizon.
    target_tol : float
        Radius of the target neighbourhood ‖Π(ẑ) − target‖.
    eps_tol : float
        Bound on ‖ε‖ at convergence.
    t_eval : ndarray, optional
        Sample times passed to the simulator.
    engine : str, optional
        Passed to ``simulate_batch`` ("auto": the compiled kernel).

    Returns
    -------
    dict
        ``result`` (the batch result) and boolean arrays ``bounded``, ``eps_ok``, ``converged``,
        ``ok``.
    """
    res = simulate_batch(problem, law, float(alpha), z0, zh0, t_final, target_tol=target_tol,
                         eps_tol=eps_tol, monitor=monitor_for(cert), t_eval=t_eval, engine=engine)
    c_out = cert.levels[1]
    e0 = np.linalg.norm(zh0 - z0, axis=1)
    bounded = (res.max_monitor <= c_out) & np.isin(res.status, ["converged", "horizon"])
    eps_ok = res.max_eps <= e0 * (1 + 1e-6) + 1e-9
    conv = res.status == "converged"
    return {"result": res, "bounded": bounded, "eps_ok": eps_ok, "converged": conv,
            "ok": bounded & eps_ok & conv}


def validate(problem: Problem, law: FeedbackLaw, *, alpha: float, psi: float,
             cert: CellLyapunovCertificate, samples: int = 1000, seed: int = 0,
             t_final: float | None = None, target_tol: float | None = None, eps_tol: float = 0.1,
             find_threshold_flag: bool = False, progress: Callable[[str, float], None] | None = None,
             threshold_samples: int | None = None, engine: str = "auto") -> dict[str, Any]:
    """Validate α (normally α₀) on ``samples`` draws of B; optionally bisect the empirical threshold.

    Defaults: horizon ``t_final`` from :func:`default_horizon`, neighbourhood ``target_tol`` =
    0.25 r, ``eps_tol`` = 0.1 (the paper's law is infinitely flat at x̄ = 0 and approaches the
    target very slowly, so the neighbourhood is not small).  Returns JSON-ready numbers and the
    failing initial states.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    alpha : float
        The α validated (normally α₀), > 0.
    psi : float
        ψ, the radius of the initial errors in B.
    cert : CellLyapunovCertificate
        The cell certificate of V on the annulus (its V, levels and grid).
    samples : int, optional
        Number of draws of B.
    seed : int, optional
        Seed of the draws.
    t_final : float, optional
        The horizon (default :func:`default_horizon`).
    target_tol : float, optional
        Radius of the target neighbourhood (default 0.25 r).
    eps_tol : float, optional
        Bound on ‖ε‖ at convergence.
    find_threshold_flag : bool, optional
        Also bisect the empirical threshold (:func:`find_threshold`).
    progress : callable, optional
        ``progress(message, fraction)`` callback.
    threshold_samples : int, optional
        Number of the samples used for the bisection (default all).
    engine : str, optional
        Passed to the simulator.

    Returns
    -------
    dict
        The counts of each check, the failures (at most 5), the criteria, and with
        ``find_threshold_flag`` the keys of :func:`find_threshold`.

    Raises
    ------
    ValueError
        If α is not a positive finite number (or the samples cannot be drawn).
    """
    a = validate_alpha(alpha)
    r = problem.r
    T = default_horizon(problem, a, psi, eps_tol) if t_final is None else float(t_final)
    tt = 0.25 * r if target_tol is None else float(target_tol)
    t0 = time.perf_counter()
    z0, zh0 = sample_B(problem, cert, psi, samples, seed)
    if progress:
        progress(f"simulating {samples} samples at α = {a:.4g}", 0.0)
    chk = run_checks(problem, law, cert, a, z0, zh0, t_final=T, target_tol=tt, eps_tol=eps_tol,
                     engine=engine)
    fails = np.flatnonzero(~chk["ok"])
    out: dict[str, Any] = {
        "alpha": a, "samples": int(samples), "seed": int(seed), "psi": float(psi),
        "levels": list(cert.levels), "t_final": T, "target_tol": tt, "eps_tol": eps_tol,
        "stayed_bounded": int(chk["bounded"].sum()), "eps_nonincreasing": int(chk["eps_ok"].sum()),
        "converged": int(chk["converged"].sum()), "all_ok": bool(chk["ok"].all()),
        "max_V_over_c_out": float(np.max(chk["result"].max_monitor) / cert.levels[1]),
        "median_time_to_target": _nanmed(chk["result"].time_to_target),
        "failures": [_state(z0[k], zh0[k], chk, k) for k in fails[:5]],
        "n_failures": int(len(fails)), "engine": chk["result"].engine,
        "t_final_rule": "200 r + 3 ln(ψ/eps_tol)/λ(α), λ = −spectral abscissa of A + u_max B − KC"
        if t_final is None else "given",
        "criteria": {"bounded": "max_t V(Π(ẑ(t))) ≤ c_out", "eps": "max‖ε‖ ≤ ‖ε(0)‖(1+1e-6)+1e-9",
                     "converged": f"‖Π(ẑ) − target‖ < {tt:g} and ‖ε‖ < {eps_tol:g} before t = {T:g}"},
    }
    if find_threshold_flag:
        ns = samples if threshold_samples is None else min(samples, threshold_samples)
        thr = find_threshold(problem, law, cert, z0[:ns], zh0[:ns], hi=a, t_final=T, target_tol=tt,
                             eps_tol=eps_tol, progress=progress, engine=engine)
        out.update(thr)
    out["duration_s"] = time.perf_counter() - t0
    return out


def default_horizon(problem: Problem, alpha: float, psi: float, eps_tol: float) -> float:
    """T = 200 r + 3 ln(max(ψ, ε_tol)/ε_tol)/λ(α), λ(α) = −max Re eig(A + u_max B − KC).

    Near the target u = u_max and ε decays like e^{−λ(α)t}; λ(α) ≈ 4/α for large α (the slow
    mode ε₂ ≈ −(4/α)ε₂), so a large certified α₀ needs a long horizon to reach ‖ε‖ < ε_tol.

    Parameters
    ----------
    problem : Problem
        The problem.
    alpha : float
        The observer's α > 0.
    psi : float
        ψ ≥ ‖ε(0)‖.
    eps_tol : float
        The error bound that counts as converged.

    Returns
    -------
    float
        The horizon T.
    """
    M = ConstantGainObserver.paper(problem.system).error_matrix(problem.u_target, alpha)
    lam = -float(np.max(np.linalg.eigvals(M).real))
    base = 200.0 * problem.r
    if not lam > 0:
        return base
    return base + 3.0 * math.log(max(psi, eps_tol) / eps_tol) / lam


def _nanmed(v: np.ndarray) -> float | None:
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else None


def _state(z: np.ndarray, zh: np.ndarray, chk: dict[str, Any], k: int) -> dict[str, Any]:
    return {"z0": z.tolist(), "zhat0": zh.tolist(), "bounded": bool(chk["bounded"][k]),
            "eps_nonincreasing": bool(chk["eps_ok"][k]), "converged": bool(chk["converged"][k]),
            "status": str(chk["result"].status[k]),
            "max_V": float(chk["result"].max_monitor[k])}


def find_threshold(problem: Problem, law: FeedbackLaw, cert: CellLyapunovCertificate,
                   z0: np.ndarray, zh0: np.ndarray, *, hi: float, t_final: float, target_tol: float,
                   eps_tol: float, rel_tol: float = 0.05, lo: float | None = None,
                   progress: Callable[[str, float], None] | None = None, engine: str = "auto"
                   ) -> dict[str, Any]:
    """Bisection (geometric) on α for the smallest α at which every sample passes every check.

    This joint threshold (bounded *and* converged on one horizon ``t_final``) mixes the two
    properties; below it the failures are typically "not converged within the horizon" while
    every sample stays in D_{k+1}.  The separated, adversarial thresholds ``alpha_bounded`` and
    ``alpha_converged`` are :func:`designkit.analysis.adversarial.thresholds` (what the CLI and
    the report show).

    Starts from ``hi`` (must pass; else it is doubled up to 8 times) and ``lo`` (default hi/256;
    halved while it passes).  Stops when hi/lo < 1 + rel_tol.  Returns ``alpha_empirical`` (the
    smallest passing α found), the largest failing α, the sample count and the failures there.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    cert : CellLyapunovCertificate
        The cell certificate of V on the annulus (its V, levels and grid).
    z0, zh0 : (N, n) ndarray
        The initial plant and observer states.
    hi : float
        An α at which every sample should pass.
    t_final : float
        The horizon.
    target_tol : float
        Radius of the target neighbourhood.
    eps_tol : float
        Bound on ‖ε‖ at convergence.
    rel_tol : float, optional
        Stop when hi/lo < 1 + rel_tol.
    lo : float, optional
        Starting failing α (default hi/256).
    progress : callable, optional
        ``progress(message, fraction)`` callback.
    engine : str, optional
        Passed to the simulator.

    Returns
    -------
    dict
        ``alpha_empirical`` (None when the samples still fail at the largest α tried), ``alpha_failing``,
        the sample count, the iterations and the failures below the threshold.
    """
    def _ok_at(a: float) -> tuple[bool, dict[str, Any]]:
        c = run_checks(problem, law, cert, a, z0, zh0, t_final=t_final, target_tol=target_tol,
                       eps_tol=eps_tol, engine=engine)
        return bool(c["ok"].all()), c

    steps = 0
    good, _ = _ok_at(hi)
    while not good and steps < 8:
        hi *= 2
        good, _ = _ok_at(hi)
        steps += 1
    if not good:
        return {"alpha_empirical": None, "threshold_samples": int(len(z0)),
                "threshold_message": f"samples still fail at α = {hi:g}"}
    lo = hi / 256 if lo is None else lo
    bad, cbad = _ok_at(lo)
    while bad and lo > 1e-3:
        hi = lo
        lo /= 4
        bad, cbad = _ok_at(lo)
    n_iter = 0
    while hi / lo > 1 + rel_tol and n_iter < 30:
        mid = math.sqrt(hi * lo)
        g, c = _ok_at(mid)
        if g:
            hi = mid
        else:
            lo, cbad = mid, c
        n_iter += 1
        if progress:
            progress(f"bisection α ∈ [{lo:.4g}, {hi:.4g}]", n_iter / 12)
    fails = np.flatnonzero(~cbad["ok"])
    return {"alpha_empirical": hi, "alpha_failing": lo, "threshold_samples": int(len(z0)),
            "threshold_rel_tol": rel_tol, "threshold_iterations": n_iter,
            "failures_below_threshold": [_state(z0[k], zh0[k], cbad, k) for k in fails[:5]],
            "n_failures_below_threshold": int(len(fails)),
            "failure_kinds_below_threshold": {
                "left_D_k+1": int((~cbad["bounded"]).sum()),
                "not_converged": int((~cbad["converged"]).sum()),
                "eps_increased": int((~cbad["eps_ok"]).sum())}}


def basin_slice(problem: Problem, law: FeedbackLaw, cert: CellLyapunovCertificate, alphas: list[float],
                *, psi: float, n_grid: int = 25, t_final: float | None = None,
                target_tol: float | None = None, eps_tol: float = 0.1) -> dict[str, Any]:
    """Outcome over the slice ε(0) = (−ψ, 0, 0) of B (Π(ẑ(0)) on a grid over D_k) at several α.

    Outcome codes: 0 bounded and converged, 1 left D_{k+1} (converged or not), 2 stayed in
    D_{k+1} but did not converge within the horizon; NaN outside D_k.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    cert : CellLyapunovCertificate
        The cell certificate of V on the annulus (its V, levels and grid).
    alphas : list of float
        The α values.
    psi : float
        ψ: the slice has ε(0) = (−ψ, 0, 0).
    n_grid : int, optional
        Grid points per axis over the certificate's box.
    t_final : float, optional
        The horizon (default :func:`default_horizon` at the largest α).
    target_tol : float, optional
        Radius of the target neighbourhood (default 0.25 r).
    eps_tol : float, optional
        Bound on ‖ε‖ at convergence.

    Returns
    -------
    dict
        The horizon, the grid, the α values and per α an outcome array (codes above).
    """
    r = problem.r
    T = default_horizon(problem, max(alphas), psi, eps_tol) if t_final is None else float(t_final)
    tt = 0.25 * r if target_tol is None else float(target_tol)
    Vf = V_numpy(cert)
    g = cert.grid
    xs = np.linspace(g["x0"], g["x0"] + g["nx"] * g["h0"], n_grid)
    ys = np.linspace(g["y0"], g["y0"] + g["ny"] * g["h0"], n_grid)
    X, Y = np.meshgrid(xs, ys)
    inside = Vf(X, Y) <= cert.levels[0]
    w = np.column_stack([X[inside], Y[inside]])
    eps = np.array([-psi, 0.0, 0.0])
    z0 = np.column_stack([w[:, 0] ** 2 + w[:, 1] ** 2, w])
    zh0 = z0 + eps
    out = {"t_final": T, "x": xs.tolist(), "y": ys.tolist(), "alphas": list(alphas), "outcomes": [],
           "eps0": eps.tolist()}
    for a in alphas:
        c = run_checks(problem, law, cert, a, z0, zh0, t_final=T, target_tol=tt, eps_tol=eps_tol)
        code = np.where(~c["bounded"], 1, np.where(~c["converged"], 2, 0)).astype(float)
        grid = np.full(X.shape, np.nan)
        grid[inside] = code
        out["outcomes"].append(grid)
    return out
