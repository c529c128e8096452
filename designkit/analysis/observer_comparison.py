"""Constant gain against Kalman-like observers, by Monte Carlo on the same initial states.

Two comparisons, one per problem:

* :func:`drone_comparison` — the paper's open question: the drone's law λ with the constant gain
  (6) K' = (α, 2, 0) at several α (the best one reported) and with the Kalman-like observer
  (K1)–(K2) at several θ, on the same draws.  The draws: Π(ẑ(0)) = (ẑ₂, ẑ₃)(0) uniform in the
  disc x̄² + ȳ² ≤ 25 r² around the target (the disc the validation's set D_k of
  :mod:`designkit.analysis.validate` contains by construction, ``DEFAULT_LEVEL_R2``), ε(0) uniform
  in the ball ‖ε‖ ≤ ψ = 2, z(0) on 𝒵 — the validation's set B with the disc in place of D_k (the
  report's cell certificate of D_k is not recomputed here).  Convergence is the simulator's
  target event with the validation's neighbourhood (0.25 r, ‖ε‖ ≤ 0.1).  For the Kalman-like runs
  λ_min(S(t)) is sampled along the loop and its minimum reported overall and where |u| ≤ 0.1 u_max
  (the drone is unobservable at u = 0, where S loses rank).
* :func:`rotor_comparison` — the rotor with λ(x̂) = −x̂₁ (saturated or not): the switched
  Kalman-like design (:mod:`designkit.observers.switched`), the Kalman-like observer without
  switching, and the constant gain designed by LMI (issue 13, ``design_observer``), on the same
  draws z(0) ∈ [−10, 10]², ẑ(0) − z(0) ∈ [−5, 5]².

Everything here is observed (simulation), not certified; the exact statements are the identity
(K3) and, for the constant gain, identity (10)/the LMI certificate.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.observers.design import design_observer
from designkit.observers.kalman import KalmanLikeObserver
from designkit.observers.switched import rotor_switched_design
from designkit.simulation import simulate_batch, z_from_reduced
from designkit.simulation.basin import wilson_interval
from designkit.simulation.switched import simulate_switched
from designkit.systems import Problem

__all__ = ["drone_initial_states", "drone_comparison", "rotor_initial_states", "rotor_comparison",
           "comparison_table", "DRONE_PSI", "DRONE_LEVEL_R2"]

#: ψ and the disc x̄² + ȳ² ≤ 25 r² of the report's validation set (``report/sections/semiglobal``).
DRONE_PSI = 2.0
DRONE_LEVEL_R2 = 25.0


def drone_initial_states(problem: Problem, n: int, seed: int = 0, psi: float = DRONE_PSI,
                         level_r2: float = DRONE_LEVEL_R2) -> tuple[np.ndarray, np.ndarray]:
    """(z0, ẑ0): Π(ẑ(0)) uniform in the disc of radius √level_r2 · r about the target, ε(0) uniform
    in the ball ‖ε‖ ≤ ψ, z(0) on the manifold (module docstring).

    Parameters
    ----------
    problem : Problem
        The drone (feedback coordinates (ẑ₂, ẑ₃), target (0, −r)), or a problem whose feedback
        coordinates are the states of its reduced model (z(0) is built by ``z_from_reduced``).
    n : int
        Number of draws.
    seed : int
        Seed of ``numpy.random.default_rng``.
    psi : float
        ψ > 0.
    level_r2 : float
        The disc's squared radius in units of r².

    Returns
    -------
    (ndarray, ndarray)
        z(0), ẑ(0), each (n, dim z).

    Raises
    ------
    ValueError
        If n is not a positive integer, ψ, level_r2 are not positive, or the problem's feedback
        coordinates are not the states of its reduced model (the draws place Π(ẑ(0)) there).
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer; got {n!r}")
    if not (psi > 0 and math.isfinite(psi)) or not (level_r2 > 0 and math.isfinite(level_r2)):
        raise ValueError(f"psi and level_r2 must be positive; got psi={psi!r}, level_r2={level_r2!r}")
    rng = np.random.default_rng(seed)
    n = int(n)
    R = math.sqrt(level_r2) * problem.r
    rad = R * np.sqrt(rng.uniform(0, 1, n))
    ang = rng.uniform(0, 2 * np.pi, n)
    tgt = np.asarray(problem.feedback_target, float)
    pi_hat = np.stack([tgt[0] + rad * np.cos(ang), tgt[1] + rad * np.sin(ang)], axis=1)
    nz = problem.system.n
    d = rng.normal(size=(n, nz))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    eps = d * (psi * rng.uniform(0, 1, n) ** (1 / nz))[:, None]
    fi = list(problem.feedback_indices)
    w = pi_hat - eps[:, fi]
    z0 = z_from_reduced(problem, w)
    if np.max(np.abs(z0[:, fi] - w)) > 1e-9:
        raise ValueError(f"problem {problem.name!r}: its feedback coordinates are not the reduced model's "
                         "states, so the draws cannot be placed")
    zh0 = z0 + eps
    return z0, zh0


def _summary(conv: np.ndarray, ttt: np.ndarray, label: str, param: str, elapsed: float, **extra: Any
             ) -> dict[str, Any]:
    n = int(conv.size)
    k = int(conv.sum())
    lo, hi = wilson_interval(k, n)
    t = ttt[conv]
    return {"observer": label, "parameter": param, "n": n, "converged": k, "fraction": k / n,
            "wilson_95": [lo, hi], "median_time": float(np.median(t)) if t.size else None,
            "max_time": float(np.max(t)) if t.size else None, "elapsed_s": elapsed, **extra}


def drone_comparison(problem: Problem, law: FeedbackLaw, *, n: int = 200, seed: int = 0,
                     alphas: tuple[float, ...] = (0.5, 3.0, 10.0, 30.0),
                     thetas: tuple[float, ...] = (0.5, 2.0), t_final: float = 200.0,
                     n_samples: int = 401, engine: str = "auto") -> dict[str, Any]:
    """The drone comparison (module docstring): one row per observer and parameter.

    Parameters
    ----------
    problem : Problem
        The drone, or a problem whose feedback coordinates are its reduced model's states.
    law : FeedbackLaw
        The feedback law λ.
    n : int
        Number of draws.
    seed : int
        Seed of the draws.
    alphas : tuple of float
        α of the drone's constant gain K' = (α, 2, 0).
    thetas : tuple of float
        θ of the Kalman-like observer (S(0) = I).
    t_final : float
        Horizon.
    n_samples : int
        Samples of λ_min(S) along each Kalman-like trajectory.
    engine : str
        The simulator's engine.

    Returns
    -------
    dict
        ``rows`` (constant rows first), ``trace`` (λ_min(S) and u along the first draw's Kalman-like
        trajectory at the first θ), ``best_constant`` (the row of the best α: the largest
        fraction, then the smallest median time; None without a constant gain), ``constant_note``
        (why there is no constant row), ``set`` (the draws' description), ``t_final``.

    Notes
    -----
    For a problem other than the drone the constant-gain row is the gain designed by LMI
    (:func:`~designkit.observers.design_observer`), when it is certified; otherwise
    ``constant_note`` says why there is none (e.g. ``examples/custom_system.toml``: an unobservable
    Jordan block at u = 0 leaves no dissipative constant gain).
    """
    z0, zh0 = drone_initial_states(problem, n, seed)
    r = problem.r
    tol = dict(target_tol=0.25 * r, eps_tol=0.1, method="dopri5", engine=engine)
    rows = []
    constant_note = ""
    if problem.name == "drone":
        for a in alphas:
            t0 = time.perf_counter()
            res = simulate_batch(problem, law, float(a), z0, zh0, t_final,
                                 observer=ConstantGainObserver.paper(problem.system), **tol)
            rows.append(_summary(res.converged, res.time_to_target, "constant K' = (α, 2, 0)", f"α = {a:g}",
                                 time.perf_counter() - t0, alpha=float(a)))
    else:  # another problem: the gain designed by LMI, when there is one
        d = design_observer(problem)
        if d.status == "certified" and d.K is None:
            constant_note = (f"no constant gain: the design is a gain K(u) ({d.gain_kind}), not "
                             f"simulated in this comparison: {d.message}")
        elif d.status == "certified":
            t0 = time.perf_counter()
            res = simulate_batch(problem, law, None, z0, zh0, t_final, K=np.asarray(d.K, float), **tol)
            rows.append(_summary(res.converged, res.time_to_target, "constant gain (LMI design)",
                                 "K = " + str(np.round(np.asarray(d.K).ravel(), 3).tolist()),
                                 time.perf_counter() - t0, alpha=math.nan))
        else:
            constant_note = f"no constant gain: design_observer says {d.status}: {d.message}"
    te = np.linspace(0.0, t_final, n_samples)
    i0, i1 = problem.feedback_indices
    trace: dict[str, Any] = {}
    for th in thetas:
        t0 = time.perf_counter()
        obs = KalmanLikeObserver(problem.system, theta=th, S0=1.0)
        res = simulate_batch(problem, law, None, z0, zh0, t_final, observer=obs, t_eval=te,
                             stop_on_target=True, **tol)
        lam, lmax = _eig_range(res.samples_S)
        u = law(res.samples_zhat[..., i0], res.samples_zhat[..., i1])
        near0 = (np.abs(u) <= 0.1 * problem.system.u_max) & np.isfinite(lam)
        lam_near = np.where(near0, lam, np.nan)
        cond = lmax / np.where(lam > 0, lam, np.nan)
        if not trace:  # one trajectory (the first draw) for the figure: λ_min(S) and u along the loop
            keep = np.isfinite(lam[0])
            trace = {"theta": float(th), "t": te[keep].tolist(), "lambda_min_S": lam[0][keep].tolist(),
                     "u": np.asarray(u[0])[keep].tolist()}
        extra = {
            "kalman": True,
            "theta": float(th),
            "min_lambda_S": float(np.nanmin(lam)),
            "median_min_lambda_S": float(np.nanmedian(np.nanmin(lam, axis=1))),
            "min_lambda_S_near_u0": float(np.nanmin(lam_near)) if np.any(near0) else None,
            "fraction_near_u0": float(np.sum(near0) / max(1, np.sum(np.isfinite(lam)))),
            "max_cond_S": float(np.nanmax(cond)),
            "statuses": res.counts(),
        }
        rows.append(_summary(res.converged, res.time_to_target, "Kalman-like (K1)–(K2), S(0) = I",
                             f"θ = {th:g}", time.perf_counter() - t0, **extra))
    const = [rw for rw in rows if "alpha" in rw]
    best = max(const, key=lambda rw: (rw["fraction"], -(rw["median_time"] or math.inf))) if const else None
    return {"rows": rows, "best_constant": best, "constant_note": constant_note, "t_final": t_final,
            "target_tol": 0.25 * r, "eps_tol": 0.1,
            "set": (f"Π(ẑ(0)) uniform in the disc x̄² + ȳ² ≤ {DRONE_LEVEL_R2:g} r² about the target, ε(0) "
                    f"uniform in ‖ε‖ ≤ ψ = {DRONE_PSI:g}, z(0) on 𝒵; n = {n}, seed = {seed}"),
            "trace": trace}


def rotor_initial_states(n: int, seed: int = 0, box: float = 10.0, err: float = 5.0
                         ) -> tuple[np.ndarray, np.ndarray]:
    """z(0) uniform in [−box, box]², ẑ(0) − z(0) uniform in [−err, err]².

    Parameters
    ----------
    n : int
        Number of draws.
    seed : int
        Seed.
    box : float
        Half-width of the box of z(0).
    err : float
        Half-width of the box of ẑ(0) − z(0).

    Returns
    -------
    (ndarray, ndarray)
        z(0), ẑ(0), each (n, 2).
    """
    rng = np.random.default_rng(seed)
    z0 = rng.uniform(-box, box, (int(n), 2))
    return z0, z0 + rng.uniform(-err, err, (int(n), 2))


def rotor_comparison(problem: Problem, *, n: int = 1000, seed: int = 0, bounded: bool = True,
                     t_final: float = 50.0, steps_per_window: int = 200, K: Any = None) -> dict[str, Any]:
    """The rotor comparison (module docstring) on one set of draws.

    Parameters
    ----------
    problem : Problem
        The rotor (for ``bounded=False`` a variant with a bound the runs never reach, e.g.
        ``rotor(u_max=1e6)``: the constant-gain and unswitched runs need a FeedbackLaw).
    n : int
        Number of draws.
    seed : int
        Seed.
    bounded : bool
        Saturate λ to the problem's bounds in the switched design.
    t_final : float
        Horizon (the authors': 50).
    steps_per_window : int
        RK4 steps per ΔT in the switched integrator.
    K : (n, p) array_like or None
        The constant gain; None: :func:`~designkit.observers.design_observer` of ``problem``.

    Returns
    -------
    dict
        ``rows`` (switched, Kalman-like unswitched, constant gain), ``K`` the designed gain, ``set``.
    """
    z0, zh0 = rotor_initial_states(n, seed)
    design = rotor_switched_design(problem, bounded=bounded)
    rows = []
    t0 = time.perf_counter()
    sw = simulate_switched(design, z0, zh0, t_final, steps_per_window=steps_per_window)
    rows.append(_summary(sw.converged, sw.time_to_target, "switched Kalman-like", "θ = 1, ΔT = 1, γ = 10",
                         time.perf_counter() - t0, min_lambda_S=float(np.min(sw.min_lambda_S)),
                         median_switches=float(np.median(sw.n_switches)), statuses=_counts(sw.status)))
    law = design.stabilizing_law()
    tol = dict(target_tol=0.05, eps_tol=0.05, method="dopri5", stop_on_target=False)
    t0 = time.perf_counter()
    kl = simulate_batch(problem, law, None, z0, zh0, t_final,
                        observer=KalmanLikeObserver(problem.system, 1.0), **tol)
    # "converged" for a run to t_final: inside the neighbourhood at the end
    # (and the simulator's target event on (ẑ, ε) was met: time_to_target is its first entry)
    ok_k = (np.linalg.norm(kl.final_z, axis=1) <= 0.05) & (np.linalg.norm(kl.final_eps, axis=1) <= 0.05)
    ok_k &= np.isfinite(kl.time_to_target)
    rows.append(_summary(ok_k, kl.time_to_target, "Kalman-like, no switching", "θ = 1",
                         time.perf_counter() - t0, statuses=kl.counts(),
                         min_lambda_S_final=float(np.nanmin(_eig_range(kl.final_S)[0]))))
    note = ""
    if K is None:
        d = design_observer(problem)
        if d.status == "certified" and d.K is None:
            note = f"no constant gain: the design is a gain K(u) ({d.gain_kind}): {d.message}"
        elif d.status == "certified":
            K = np.asarray(d.K, float)
        else:
            note = f"no constant gain: {d.status}: {d.message}"
    if K is not None:
        K = np.asarray(K, float)
        t0 = time.perf_counter()
        cg = simulate_batch(problem, law, None, z0, zh0, t_final, K=K, **tol)
        ok_c = (np.linalg.norm(cg.final_z, axis=1) <= 0.05) & (np.linalg.norm(cg.final_eps, axis=1) <= 0.05)
        ok_c &= np.isfinite(cg.time_to_target)
        rows.append(_summary(ok_c, cg.time_to_target, "constant gain (LMI design)",
                             "K = " + str(np.round(K.ravel(), 4).tolist()), time.perf_counter() - t0,
                             statuses=cg.counts()))
    return {"rows": rows, "K": None if K is None else K.tolist(), "bounded": bounded,
            "constant_note": note,
            "set": f"z(0) uniform in [−10, 10]², ẑ(0) − z(0) uniform in [−5, 5]²; n = {n}, seed = {seed}",
            "t_final": t_final, "h": sw.h, "switched": sw}


def _eig_range(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(λ_min, λ_max) of symmetric matrices (..., n, n); NaN where an entry is not finite."""
    ok = np.all(np.isfinite(S), axis=(-1, -2))
    n = S.shape[-1]
    ev = np.linalg.eigvalsh(np.where(ok[..., None, None], S, np.eye(n)))
    return np.where(ok, ev[..., 0], np.nan), np.where(ok, ev[..., -1], np.nan)


def _counts(status: np.ndarray) -> dict[str, int]:
    v, c = np.unique(status, return_counts=True)
    return {str(a): int(b) for a, b in zip(v, c, strict=True)}


def comparison_table(result: dict[str, Any]) -> str:
    """A plain-text table of a comparison's rows.

    Parameters
    ----------
    result : dict
        The output of :func:`drone_comparison` or :func:`rotor_comparison`.

    Returns
    -------
    str
    """
    lines = [f"{'observer':38s} {'parameter':26s} {'converged':>14s} {'median t':>9s} {'max t':>8s}  extra"]
    for rw in result["rows"]:
        mt = "—" if rw["median_time"] is None else f"{rw['median_time']:.3g}"
        xt = "—" if rw["max_time"] is None else f"{rw['max_time']:.3g}"
        extra = ""
        if rw.get("min_lambda_S") is not None:
            extra += f"min λ(S) {rw['min_lambda_S']:.3g}"
        if rw.get("min_lambda_S_near_u0") is not None:
            extra += f", near u=0 {rw['min_lambda_S_near_u0']:.3g}"
        lines.append(f"{rw['observer'][:38]:38s} {rw['parameter'][:26]:26s} "
                     f"{rw['converged']:>6d}/{rw['n']:<6d} {mt:>9s} {xt:>8s}  {extra}")
    return "\n".join(lines)
