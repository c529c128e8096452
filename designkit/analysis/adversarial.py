"""Adversarial search for the worst initial state of B, and the empirical thresholds it gives.

B = {(ẑ(0), z(0)) : z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k, ‖ẑ(0) − z(0)‖ ≤ ψ}, D_k = {W ≤ c_in} of a cell
certificate.  Two properties are separated (Section 3.3 vs Section 3.2):

* **bounded** — Π(ẑ(t)) stays in D_{k+1} = {W ≤ c_out} for all t ≥ 0 (and ‖ε‖ is non-increasing,
  which (10) gives for every solution).  On [0, T] it is read from the simulator's ``max_monitor``
  (W after every accepted step); beyond T it is *decided by the dissipation bound*: with
  Φ_rem(c) = ∫_c^{c_out} dc'/κ̄ of a :class:`~designkit.certificates.dissipation.DissipationCertificate`,
  no exit after T is possible once ‖ε(T)‖² < 2α Φ_rem(max(W(T), c_in)) (step (iii) of that module
  applied from time T: ∫_T^∞ ε₁² ≤ ‖ε(T)‖²/(2α)).  Trajectories for which this tail condition
  fails are re-simulated on a doubled horizon, up to ``t_max``; what is still open then is
  reported as *undecided* (bounded on the horizon only).  The horizon therefore follows the
  decay of ε at that α instead of being fixed.
* **converged** — the simulator's target event (‖Π(ẑ) − (0, −r)‖ < ``target_tol`` and
  ‖ε‖ < ``eps_tol``) within T_c(α) = 200 r + 3 ln(ψ/eps_tol)/λ(α), λ(α) the decay rate of the
  error at the target (:func:`designkit.analysis.validate.default_horizon`), computed at each α.

**Search.**  Initial states are parametrized by x ∈ ℝ⁵: the direction φ of Π(ẑ(0)) from the target,
its fraction s ∈ [0, 1] of the ray's radius inside D_k, the fraction t ∈ [0, 1] of ψ for ‖ε(0)‖ and
two angles for the direction of ε(0) (s, t folded into [0, 1] by a triangle wave, so every x is a
point of B).  A seeded random phase (half uniform on B, half on its boundary s = t = 1) is
followed by a batched (1 + λ) evolution strategy from the ``starts`` worst states: each generation
every start draws λ children, each a Gaussian step (σ per start, ×1.5 on success, ×0.6 on
failure) in a random subset of the coordinates (so that children stay on the faces s = 1 or
t = 1 of the box where the worst states tend to lie); all
children of a generation are one call of the batch simulator.  The objective is the peak of
W/c_out along the trajectory (bounded) or the time to the target over T_c (converged; 1 + the
final distance when the target is not reached).  The worst value found is a lower estimate of the
true worst case: an exit found is a real counter-example (up to integration error), none found is
evidence, not proof.

**Thresholds.**  α descends geometrically from ``alpha_hi`` (÷4) until the property fails or
α < ``alpha_min``; the first failure is bracketed by geometric bisection to ``rel_tol`` (each α
searched afresh, warm-started from the worst states seen).  Monotonicity in α is assumed, not
proved.  A threshold 0 means "the property held at every α tried", down to ``alpha_min``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from designkit.analysis.validate import V_numpy, default_horizon, monitor_for
from designkit.certificates.cells import CellLyapunovCertificate
from designkit.certificates.dissipation import DissipationCertificate
from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ConstantGainObserver, validate_alpha
from designkit.simulation import simulate_batch
from designkit.systems import Problem

__all__ = [
    "states_from_params",
    "random_params",
    "error_decay_rate",
    "tail_horizon",
    "bounded_check",
    "search_worst",
    "threshold",
    "thresholds",
]

N_PARAMS = 5


def _fold(v: np.ndarray) -> np.ndarray:
    """Triangle wave ℝ → [0, 1] (period 2): the identity on [0, 1], mirrored outside."""
    m = np.mod(v, 2.0)
    return np.where(m > 1.0, 2.0 - m, m)


def _ray_radius(cert: CellLyapunovCertificate, phi: np.ndarray, level: float) -> np.ndarray:
    """First ρ along the ray target + ρ(sin φ, cos φ) with W = level (bisection, 60 steps).

    The search interval ends at the corner of the certificate's box, outside D_{c_out}."""
    Vf = V_numpy(cert)
    t1, t2 = (float(v) for v in cert.problem.feedback_target)
    g = cert.grid
    L = math.hypot(g["nx"] * g["h0"], g["ny"] * g["h0"])
    sx, sy = np.sin(phi), np.cos(phi)
    lo = np.zeros_like(phi)
    hi = np.full_like(phi, L)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = Vf(t1 + mid * sx, t2 + mid * sy) <= level
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return lo


def states_from_params(problem: Problem, cert: CellLyapunovCertificate, psi: float, x: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(z0, ẑ0), each (N, 3), for parameters x (N, 5) = (φ, s, t, θ₁, θ₂) (module docstring).

    Π(ẑ(0)) = target + s ρ_k(φ)(sin φ, cos φ) with ρ_k(φ) the ray's radius inside D_k (shrunk
    by bisection where D_k is not star-shaped, so that W(Π(ẑ(0))) ≤ c_in always);
    ε(0) = t ψ (cos θ₁ cos θ₂, sin θ₁ cos θ₂, sin θ₂); z₂,₃ = ẑ₂,₃ − ε₂,₃, z₁ = z₂² + z₃² (on 𝒵),
    ẑ₁ = z₁ + ε₁.

    Parameters
    ----------
    problem : Problem
        The drone-shaped problem (z = (x̃² + ỹ², x̃, ỹ)).
    cert : CellLyapunovCertificate
        Provides W and c_in.
    psi : float
        ψ ≥ ‖ε(0)‖.
    x : numpy.ndarray
        (N, 5) parameters.

    Returns
    -------
    tuple of numpy.ndarray
        z0 and zhat0.

    Raises
    ------
    ValueError
        If x is not (N, 5) or the embedding is not drone-shaped.
    """
    x = np.atleast_2d(np.asarray(x, float))
    if x.shape[1] != N_PARAMS or not np.all(np.isfinite(x)):
        raise ValueError(f"x must be a finite (N, {N_PARAMS}) array; got shape {x.shape}")
    idx = list(problem.feedback_indices)
    if problem.system.n != 3 or [j for j in range(3) if j not in idx] != [0]:
        raise ValueError("states_from_params is written for the embedding z = (x̃² + ỹ², x̃, ỹ)")
    phi, s, t = x[:, 0], _fold(x[:, 1]), _fold(x[:, 2])
    c_in = cert.levels[0]
    rk = _ray_radius(cert, phi, c_in)
    t1, t2 = (float(v) for v in problem.feedback_target)
    Vf = V_numpy(cert)
    rad = s * rk
    for _ in range(40):  # not star-shaped: shrink until inside
        w = np.column_stack([t1 + rad * np.sin(phi), t2 + rad * np.cos(phi)])
        out = Vf(w[:, 0], w[:, 1]) > c_in
        if not np.any(out):
            break
        rad = np.where(out, 0.5 * rad, rad)
    w = np.column_stack([t1 + rad * np.sin(phi), t2 + rad * np.cos(phi)])
    d = np.column_stack([np.cos(x[:, 3]) * np.cos(x[:, 4]), np.sin(x[:, 3]) * np.cos(x[:, 4]),
                         np.sin(x[:, 4])])
    eps = d * (float(psi) * t)[:, None]
    z = np.empty((len(x), 3))
    z[:, 1:] = w - eps[:, 1:]
    z[:, 0] = z[:, 1] ** 2 + z[:, 2] ** 2
    zh = np.empty((len(x), 3))
    zh[:, 1:] = w
    zh[:, 0] = z[:, 0] + eps[:, 0]
    return z, zh


def random_params(n: int, seed: int = 0, boundary_fraction: float = 0.5) -> np.ndarray:
    """Seeded random parameters: a fraction on ∂B (s = t = 1), the rest uniform on B.

    Parameters
    ----------
    n : int
        Number of parameter rows.
    seed : int
        Seed of the generator.
    boundary_fraction : float
        Fraction of rows with s = t = 1 (Π(ẑ(0)) on ∂D_k, ‖ε(0)‖ = ψ).

    Returns
    -------
    numpy.ndarray
        (n, 5) parameters; uniform rows have s = √U (area in the plane), t = U^{1/3} (volume of the
        ε-ball) and a uniform direction of ε(0).

    Raises
    ------
    ValueError
        If n is not a positive integer or the fraction is outside [0, 1].
    """
    if int(n) != n or n < 1:
        raise ValueError(f"samples must be a positive integer; got {n!r}")
    if not 0 <= boundary_fraction <= 1:
        raise ValueError(f"boundary_fraction must lie in [0, 1]; got {boundary_fraction!r}")
    rng = np.random.default_rng(seed)
    n = int(n)
    phi = rng.uniform(0, 2 * np.pi, n)
    s = np.sqrt(rng.uniform(0, 1, n))
    t = rng.uniform(0, 1, n) ** (1 / 3)
    nb = int(round(boundary_fraction * n))
    s[:nb] = 1.0
    t[:nb] = 1.0
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    th1 = np.arctan2(v[:, 1], v[:, 0])
    th2 = np.arcsin(np.clip(v[:, 2], -1, 1))
    return np.column_stack([phi, s, t, th1, th2])


# ---------------------------------------------------------------------------------------------
# The two properties on given initial states
# ---------------------------------------------------------------------------------------------


def error_decay_rate(problem: Problem, alpha: float) -> float:
    """λ(α) = −max Re eig M(u_max, α): the decay rate of ε at the target (M of (8)).

    Parameters
    ----------
    problem : Problem
        The problem (its u at the target, ``problem.u_target``).
    alpha : float
        α > 0.

    Returns
    -------
    float
        λ(α) (≈ α/5 for small α and ≈ 4/α for large α on the drone).
    """
    obs = ConstantGainObserver.paper(problem.system)
    M = obs.error_matrix(problem.u_target, validate_alpha(alpha))
    return -float(np.max(np.linalg.eigvals(M).real))


def tail_horizon(problem: Problem, dc: DissipationCertificate, alpha: float,
                 cap_r: float = 4000.0) -> float:
    """Horizon after which the dissipation tail condition should hold: 60 r + ln(ψ²/(2αΦ))/λ(α).

    ‖ε‖² decays at about 2λ(α) near the target, so ln(ψ²/(2αΦ))/λ is twice the time it needs to
    fall below 2αΦ; capped at ``cap_r`` r (beyond that a trajectory stays *undecided*).

    Parameters
    ----------
    problem : Problem
        The problem.
    dc : DissipationCertificate
        Gives ψ and Φ.
    alpha : float
        α > 0.
    cap_r : float
        Cap in units of r.

    Returns
    -------
    float
        The horizon.
    """
    a = validate_alpha(alpha)
    lam = error_decay_rate(problem, a)
    ratio = dc.psi**2 / (2 * a * dc.phi) if dc.phi > 0 and math.isfinite(dc.phi) else 1.0
    base = 60.0 * problem.r
    if not lam > 0:
        return cap_r * problem.r
    return float(min(base + max(math.log(max(ratio, 1.0)), 1.0) / lam, cap_r * problem.r))


def bounded_check(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, alpha: float,
                  z0: np.ndarray, zh0: np.ndarray, *, t_final: float | None = None,
                  t_max: float | None = None, engine: str = "auto") -> dict[str, Any]:
    """Decide boundedness for each initial state: simulated peak on [0, T], dissipation tail after.

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The closed loop (7).
    dc : DissipationCertificate
        W, the levels and Φ_rem for the tail condition ‖ε(T)‖² < 2α Φ_rem(max(W(T), c_in)).
    alpha : float
        α > 0.
    z0, zh0 : numpy.ndarray
        (N, 3) initial states.
    t_final : float or None
        First horizon (default 60 r: a transit of D_{k+1}); doubled for the open cases.
    t_max : float or None
        Longest horizon (default :func:`tail_horizon`).
    engine : str
        Simulator engine.

    Returns
    -------
    dict
        ``code`` (N,) int: 1 bounded (peak ≤ c_out and tail condition met), 0 left D_{k+1},
        −1 undecided (peak ≤ c_out up to ``t_max``, tail not met); ``peak`` (max W / c_out),
        ``horizon`` per state, ``eps_nonincreasing`` (max ‖ε‖ ≤ ‖ε(0)‖(1 + 1e−6) + 1e−9).
    """
    a = float(alpha)
    r = problem.r
    c_in, c_out = dc.levels
    T = 60.0 * r if t_final is None else float(t_final)
    if t_max is None:
        t_max = tail_horizon(problem, dc, a)
    n = len(z0)
    code = np.full(n, -1, int)
    peak = np.zeros(n)
    horizon = np.full(n, T)
    eps_ok = np.ones(n, bool)
    e0 = np.linalg.norm(zh0 - z0, axis=1)
    Vf = V_numpy(dc.lyapunov)
    mon = monitor_for(dc.lyapunov)
    open_ = np.arange(n)
    while open_.size:
        res = simulate_batch(problem, law, a, z0[open_], zh0[open_], T, monitor=mon,
                             stop_on_target=False, engine=engine)
        pk = res.max_monitor / c_out
        peak[open_] = np.maximum(peak[open_], pk)
        horizon[open_] = T
        eps_ok[open_] &= res.max_eps <= e0[open_] * (1 + 1e-6) + 1e-9
        ok_run = np.isin(res.status, ["converged", "horizon"])
        left = (pk > 1) | ~ok_run
        code[open_[left]] = 0
        eT = np.linalg.norm(res.final_zhat - res.final_z, axis=1)
        wT = Vf(res.final_zhat[:, 1], res.final_zhat[:, 2])
        budget = dc.remaining_budget(np.maximum(wT, c_in))
        tail = eT**2 < 2 * a * budget
        done = ~left & tail
        code[open_[done]] = 1
        open_ = open_[~left & ~tail]
        if T >= t_max:
            break
        T = min(2 * T, t_max)
    return {"code": code, "peak": peak, "horizon": horizon, "eps_nonincreasing": eps_ok,
            "t_max": float(t_max)}


def _converge_values(problem: Problem, law: FeedbackLaw, alpha: float, z0: np.ndarray,
                     zh0: np.ndarray, T: float, target_tol: float, eps_tol: float, engine: str
                     ) -> np.ndarray:
    res = simulate_batch(problem, law, float(alpha), z0, zh0, T, target_tol=target_tol,
                         eps_tol=eps_tol, engine=engine)
    conv = res.status == "converged"
    tgt = np.array(problem.feedback_target, float)
    idx = list(problem.feedback_indices)
    dist = np.linalg.norm(res.final_zhat[:, idx] - tgt, axis=1)
    eps = np.linalg.norm(res.final_zhat - res.final_z, axis=1)
    return np.where(conv, res.time_to_target / T, 1.0 + dist + eps)


# ---------------------------------------------------------------------------------------------
# The search
# ---------------------------------------------------------------------------------------------


def search_worst(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, alpha: float, *,
                 objective: str = "peak", samples: int = 256, starts: int = 6, generations: int = 8,
                 population: int = 8, seed: int = 0, extra: np.ndarray | None = None,
                 t_final: float | None = None, target_tol: float | None = None,
                 eps_tol: float = 0.1, engine: str = "auto") -> dict[str, Any]:
    """Maximize the objective over B at α: random phase, then a batched (1 + λ) ES (module doc).

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The closed loop (7).
    dc : DissipationCertificate
        Provides W, the levels, ψ and (for "peak") the tail condition.
    alpha : float
        α > 0.
    objective : str
        "peak" (max_t W/c_out on [0, T]; > 1 leaves D_{k+1}) or "slow" (time to the target / T_c;
        > 1 when not converged within T_c).
    samples, starts, generations, population : int
        Random-phase size, number of ES starts, generations and children per start.
    seed : int
        Seed of the random phase and of the ES.
    extra : numpy.ndarray or None
        (M, 5) parameters added to the random phase (warm start from earlier worst states).
    t_final : float or None
        Horizon: default 60 r for "peak", T_c(α) = ``default_horizon`` for "slow".
    target_tol, eps_tol : float or None, float
        The target event (default 0.25 r and 0.1) for "slow".
    engine : str
        Simulator engine.

    Returns
    -------
    dict
        ``worst_value``, ``worst_params`` (5), ``worst_z0``, ``worst_zhat0``, ``random_worst_value``,
        ``top_params`` (the final ES states), ``evaluations``, ``t_final``, ``method`` and the
        settings.

    Raises
    ------
    ValueError
        If ``objective`` or ``alpha`` is invalid.
    """
    a = float(alpha)
    if not (math.isfinite(a) and a > 0):
        raise ValueError(f"alpha must be a positive number; got alpha={alpha!r}")
    if objective not in ("peak", "slow"):
        raise ValueError(f"objective must be 'peak' or 'slow'; got {objective!r}")
    r = problem.r
    psi = dc.psi
    tt = 0.25 * r if target_tol is None else float(target_tol)
    if objective == "peak":
        T = 60.0 * r if t_final is None else float(t_final)
        mon = monitor_for(dc.lyapunov)
        c_out = dc.levels[1]

        def _evaluate(x: np.ndarray) -> np.ndarray:
            z0, zh0 = states_from_params(problem, dc.lyapunov, psi, x)
            res = simulate_batch(problem, law, a, z0, zh0, T, monitor=mon, stop_on_target=False,
                                 engine=engine)
            bad = ~np.isin(res.status, ["converged", "horizon"])
            return np.where(bad, np.inf, res.max_monitor / c_out)
    else:
        T = default_horizon(problem, a, psi, eps_tol) if t_final is None else float(t_final)

        def _evaluate(x: np.ndarray) -> np.ndarray:
            z0, zh0 = states_from_params(problem, dc.lyapunov, psi, x)
            return _converge_values(problem, law, a, z0, zh0, T, tt, eps_tol, engine)

    rng = np.random.default_rng(seed + 7919)
    X = random_params(samples, seed)
    if extra is not None and len(extra):
        X = np.vstack([X, np.atleast_2d(np.asarray(extra, float))])
    vals = _evaluate(X)
    n_eval = len(X)
    random_worst = float(np.max(vals))
    k = min(int(starts), len(X))
    order = np.argsort(-vals)[:k]
    P = X[order].copy()
    pv = vals[order].copy()
    sigma = np.full(k, 0.25)
    lam = int(population)
    for _ in range(int(generations)):
        if k == 0 or lam < 1:
            break
        step = np.repeat(sigma, lam)[:, None] * rng.normal(size=(k * lam, N_PARAMS))
        mask = rng.random((k * lam, N_PARAMS)) < 0.5  # mutate a random subset of coordinates
        mask[np.arange(k * lam), rng.integers(0, N_PARAMS, k * lam)] = True
        kids = np.repeat(P, lam, axis=0) + np.where(mask, step, 0.0)
        kv = _evaluate(kids).reshape(k, lam)
        n_eval += k * lam
        best = np.argmax(kv, axis=1)
        bv = kv[np.arange(k), best]
        win = bv > pv
        P[win] = kids.reshape(k, lam, N_PARAMS)[np.arange(k), best][win]
        pv[win] = bv[win]
        sigma = np.where(win, sigma * 1.5, sigma * 0.6)
    j = int(np.argmax(pv)) if k else 0
    wz, wzh = states_from_params(problem, dc.lyapunov, psi, P[j:j + 1])
    return {"alpha": a, "objective": objective, "worst_value": float(pv[j]),
            "worst_params": P[j].tolist(), "worst_z0": wz[0].tolist(), "worst_zhat0": wzh[0].tolist(),
            "random_worst_value": random_worst, "top_params": P.tolist(), "top_values": pv.tolist(),
            "evaluations": int(n_eval), "t_final": float(T), "samples": int(samples),
            "starts": int(k), "generations": int(generations), "population": lam, "seed": int(seed),
            "method": (f"{samples} seeded random states of B (half on ∂B) + (1+{lam}) evolution "
                       f"strategy from the {k} worst, {generations} generations, batch simulator")}


def _holds(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, alpha: float,
           prop: str, search_kw: dict[str, Any], extra: np.ndarray | None, engine: str
           ) -> tuple[bool, dict[str, Any]]:
    """Search the worst case of ``prop`` at α; for "bounded" decide the worst states' tails."""
    obj = "peak" if prop == "bounded" else "slow"
    sw = search_worst(problem, law, dc, alpha, objective=obj, extra=extra, engine=engine, **search_kw)
    if prop == "converged":
        return sw["worst_value"] <= 1.0, sw
    if sw["worst_value"] > 1.0:
        return False, sw
    tops = np.asarray(sw["top_params"], float)
    z0, zh0 = states_from_params(problem, dc.lyapunov, dc.psi, tops)
    bc = bounded_check(problem, law, dc, alpha, z0, zh0, engine=engine)
    sw["tail"] = {"bounded": int(np.sum(bc["code"] == 1)), "left": int(np.sum(bc["code"] == 0)),
                  "undecided": int(np.sum(bc["code"] == -1)), "t_max": bc["t_max"],
                  "longest_horizon": float(np.max(bc["horizon"])),
                  "eps_nonincreasing": bool(np.all(bc["eps_nonincreasing"]))}
    sw["worst_value"] = max(sw["worst_value"], float(np.max(bc["peak"])))
    return bool(np.all(bc["code"] != 0) and sw["worst_value"] <= 1.0), sw


def threshold(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, prop: str, *,
              alpha_hi: float, alpha_min: float = 1e-3, factor: float = 4.0, rel_tol: float = 0.1,
              search: dict[str, Any] | None = None, engine: str = "auto",
              progress: Callable[[str, float], None] | None = None) -> dict[str, Any]:
    """Empirical threshold of ``prop`` ("bounded" or "converged") by adversarial search (module doc).

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The closed loop (7).
    dc : DissipationCertificate
        B (W, c_in, c_out, ψ) and the tail condition.
    prop : str
        "bounded" or "converged".
    alpha_hi : float
        Start of the descent (should hold there; doubled up to 4 times if not).
    alpha_min : float
        Smallest α tried by the descent.
    factor : float
        Ratio of the descent.
    rel_tol : float
        Relative width of the final bracket.
    search : dict or None
        Keyword arguments of :func:`search_worst` (samples, starts, generations, population, seed).
    engine : str
        Simulator engine.
    progress : callable or None
        ``progress(message, fraction)``.

    Returns
    -------
    dict
        ``alpha`` (smallest α at which the property held, 0.0 when it held at every α tried down
        to ``alpha_min``; None when it failed even at the largest α tried), ``alpha_failing``
        (largest failing α or None), ``tried`` [(α, worst value, holds)], the worst state at the
        failing α, the search settings and the wall time.

    Raises
    ------
    ValueError
        If ``prop`` is unknown or the α arguments are not positive.
    """
    if prop not in ("bounded", "converged"):
        raise ValueError(f"prop must be 'bounded' or 'converged'; got {prop!r}")
    for nm, v in (("alpha_hi", alpha_hi), ("alpha_min", alpha_min)):
        if not (math.isfinite(float(v)) and v > 0):
            raise ValueError(f"{nm} must be a positive number; got {v!r}")
    t0 = time.perf_counter()
    skw = dict(search or {})
    tried: list[tuple[float, float, bool]] = []
    extra: list[list[float]] = []
    details: dict[float, dict[str, Any]] = {}

    def _run(a: float) -> bool:
        ex = np.array(extra[-12:]) if extra else None
        ok, sw = _holds(problem, law, dc, a, prop, skw, ex, engine)
        tried.append((a, sw["worst_value"], ok))
        extra.append(sw["worst_params"])
        details[a] = sw
        if progress:
            progress(f"{prop}: α = {a:.4g} worst {sw['worst_value']:.4g}", len(tried) / 12)
        return ok

    hi = float(alpha_hi)
    good = _run(hi)
    n_up = 0
    while not good and n_up < 4:
        hi *= 2
        good = _run(hi)
        n_up += 1
    def _horizons() -> list[dict[str, float]]:
        out = []
        for a, d in details.items():
            h = {"alpha": a, "t_final": d["t_final"]}
            if "tail" in d:
                h["longest_tail_horizon"] = d["tail"]["longest_horizon"]
            out.append(h)
        return out

    base = {"property": prop, "tried": tried, "search": details[hi]["method"],
            "samples": skw.get("samples", 256), "alpha_min": float(alpha_min),
            "horizon_rule": ("60 r simulated, then decided by the dissipation tail ‖ε(T)‖² < "
                             "2αΦ_rem(W(T)) on doubled horizons up to tail_horizon(α)"
                             if prop == "bounded" else
                             "T_c(α) = 200 r + 3 ln(ψ/eps_tol)/λ(α) (default_horizon)")}
    if not good:
        return {**base, "horizons": _horizons(), "alpha": None, "alpha_failing": hi,
                "worst_failing": details[hi],
                "duration_s": time.perf_counter() - t0,
                "message": f"{prop} fails even at α = {hi:g}"}
    lo = hi / factor
    failing = None
    while lo >= alpha_min:
        if not _run(lo):
            failing = lo
            break
        hi = lo
        lo /= factor
    if failing is None:
        return {**base, "horizons": _horizons(), "alpha": 0.0, "alpha_failing": None,
                "alpha_smallest_tried": hi,
                "duration_s": time.perf_counter() - t0,
                "worst_at_smallest": details[hi],
                "message": f"{prop} held at every α tried (down to {hi:.3g})"}
    lo = failing
    while hi / lo > 1 + rel_tol:
        mid = math.sqrt(hi * lo)
        if _run(mid):
            hi = mid
        else:
            lo = mid
    return {**base, "horizons": _horizons(), "alpha": hi, "alpha_failing": lo,
            "worst_failing": details[lo],
            "duration_s": time.perf_counter() - t0,
            "message": f"{prop} fails at α = {lo:.4g} and holds at α = {hi:.4g}"}


def thresholds(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, *,
               alpha_hi: float | None = None, alpha_min: float = 1e-3,
               alpha_min_converged: float = 1e-2, search: dict[str, Any] | None = None,
               engine: str = "auto", progress: Callable[[str, float], None] | None = None
               ) -> dict[str, Any]:
    """Both empirical thresholds: ``alpha_bounded`` and ``alpha_converged`` with their records.

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The closed loop (7).
    dc : DissipationCertificate
        B and the tail condition.
    alpha_hi : float or None
        Start of both descents (default max(α₀, 1)).
    alpha_min, alpha_min_converged : float
        Smallest α tried for boundedness / convergence (the convergence horizon grows like 1/α).
    search : dict or None
        :func:`search_worst` settings.
    engine : str
        Simulator engine.
    progress : callable or None
        ``progress(message, fraction)``.

    Returns
    -------
    dict
        ``alpha_bounded``, ``alpha_converged``, ``bounded`` and ``converged`` (the
        :func:`threshold` records).
    """
    hi = max(dc.alpha_0, 1.0) if alpha_hi is None else float(alpha_hi)
    b = threshold(problem, law, dc, "bounded", alpha_hi=hi, alpha_min=alpha_min, search=search,
                  engine=engine, progress=progress)
    c = threshold(problem, law, dc, "converged", alpha_hi=hi, alpha_min=alpha_min_converged,
                  search=search, engine=engine, progress=progress)
    return {"alpha_bounded": b["alpha"], "alpha_converged": c["alpha"], "bounded": b,
            "converged": c}
