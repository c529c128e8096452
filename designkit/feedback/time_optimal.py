"""Minimum-time benchmark for (4): reach the target (0, −r) from (x̃₀, ỹ₀) with |u| ≤ u_max.

Two independent solvers:

* :func:`time_optimal` — a CasADi direct multiple-shooting OCP with free final time T:
  piecewise-constant u on N intervals, RK4 inside each interval, minimize T subject to
  x(0) = x₀, x(T) = (0, −r), |u| ≤ u_max.  Solved by IPOPT; failures come back as a status.
* :func:`brute_force_min_time` — an exhaustive search over control sequences made of bang arcs
  u = ±u_max and singular arcs u = 0 with at most three switchings, using the exact arc flows:
  for u = c ≠ 0 the flow of (4) is the rotation about (0, −1/c) at rate −c, for u = 0 the
  translation (x̃ + t, ỹ).  The last arc cannot be u = +u_max (the target is the fixed point of
  that rotation), so the state before it lies on the straight ray {ỹ = −r, x̃ ≤ 0} (last arc
  u = 0) or on the circle ‖(x̃, ỹ) − (0, r)‖ = 2r (last arc u = −u_max); the search enumerates
  the other durations on grids, locates the crossings of that curve, and polishes the best
  candidates with SLSQP on the exact flows.

Pontryagin: H = λ₁(u ỹ + 1) − λ₂ u x̃ is affine in u, so optimal controls are bang–bang with
possible singular arcs (u = 0, straight segments), which :func:`control_structure` reads off.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from designkit.feedback.subsystem import feedback_subsystem
from designkit.systems import Problem

__all__ = ["TimeOptimalResult", "time_optimal", "brute_force_min_time", "control_structure",
           "arc_flow", "sequence_endpoint"]


@dataclass(frozen=True)
class TimeOptimalResult:
    """A minimum-time solution: ``T`` (NaN on failure), controls and states, ``status``."""

    T: float
    status: str
    message: str
    x0: tuple[float, float]
    t_grid: np.ndarray = field(default_factory=lambda: np.zeros(0))
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    sequence: tuple[float, ...] = ()
    durations: tuple[float, ...] = ()
    solve_time_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    def to_dict(self) -> dict[str, Any]:
        return {"T": None if not math.isfinite(self.T) else self.T, "status": self.status,
                "message": self.message, "x0": list(self.x0), "sequence": list(self.sequence),
                "durations": list(self.durations), "solve_time_s": self.solve_time_s}


def _drone_like(problem: Problem) -> tuple[float, float]:
    """(u_max, r) after checking (9) is ẋ̃ = u ỹ + 1, ẏ̃ = −u x̃ (arc flows in closed form)."""
    fs = feedback_subsystem(problem)
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    if not (np.allclose(fs.A, 0) and np.allclose(fs.B, J) and np.allclose(fs.b, [1.0, 0.0])
            and np.allclose(fs.target, [0.0, -fs.r]) and np.isclose(fs.u_min, -fs.u_max)):
        raise ValueError("brute_force_min_time needs the planar Dubins structure of (4) "
                         "(x̃' = u ỹ + 1, ỹ' = −u x̃, target (0, −r), u ∈ [−u_max, u_max])")
    return fs.u_max, fs.r


def arc_flow(x: np.ndarray, y: np.ndarray, c: float, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact flow of (4) for constant u = c over time τ (vectorized, broadcasting).

    Parameters
    ----------
    x, y : ndarray
        Initial (x̃, ỹ).
    c : float
        The constant input.
    tau : ndarray
        Durations τ ≥ 0.

    Returns
    -------
    (ndarray, ndarray)
        (x̃(τ), ỹ(τ)).
    """
    if c == 0.0:
        return x + tau, y + 0.0 * tau
    yc = -1.0 / c  # centre (0, −1/c)
    w1, w2 = x, y - yc
    ct, st = np.cos(c * tau), np.sin(c * tau)
    return ct * w1 + st * w2, -st * w1 + ct * w2 + yc


def sequence_endpoint(x0: tuple[float, float], seq: tuple[float, ...], durs: Any) -> np.ndarray:
    """State after applying the arcs ``seq`` (values of u) for durations ``durs`` from x₀.

    Parameters
    ----------
    x0 : (float, float)
        Initial (x̃, ỹ).
    seq : tuple of float
        Input values of the arcs.
    durs : array_like
        Arc durations, one per arc (rows broadcast).

    Returns
    -------
    ndarray
        The end state(s).
    """
    x, y = np.float64(x0[0]), np.float64(x0[1])
    for c, d in zip(seq, durs, strict=True):
        x, y = arc_flow(x, y, c, d)
    return np.array([x, y])


def _last_arc(x: np.ndarray, y: np.ndarray, c: float, um: float, r: float):
    """(crossing function g, feasibility mask, last duration) for the final arc type c."""
    if c == 0.0:
        return y + r, x <= 0, -x
    # c = −u_max: rotation about (0, r); the target (0, −r) is at angle −π/2 from the centre
    w1, w2 = x, y - r
    g = w1 * w1 + w2 * w2 - 4 * r * r
    tau = np.mod(-0.5 * np.pi - np.arctan2(w2, w1), 2 * np.pi) / um
    return g, np.ones_like(g, dtype=bool), tau


def brute_force_min_time(problem: Problem, x0: Any, max_switches: int = 3, n_grid: int = 40,
                         n_fine: int = 400, straight_max: float | None = None,
                         n_polish: int = 6) -> TimeOptimalResult:
    """Exhaustive search over bang/singular sequences with ≤ ``max_switches`` switchings.

    Grids: ``n_grid`` values per free arc (turning arcs in [0, 2πr), straight arcs in
    [0, straight_max], default ‖x₀ − target‖ + 6r), ``n_fine`` values for the arc that must
    cross the last-arc curve; the best ``n_polish`` candidates are refined by SLSQP.

    Parameters
    ----------
    problem : Problem
        A drone-structured problem.
    x0 : (float, float)
        Initial (x̃, ỹ).
    max_switches : int
        Maximum number of switchings.
    n_grid : int
        Grid values per free arc.
    n_fine : int
        Grid values of the crossing arc.
    straight_max : float or None
        Longest straight arc.
    n_polish : int
        Candidates refined by SLSQP.

    Returns
    -------
    TimeOptimalResult
    """
    from scipy.optimize import minimize

    um, r = _drone_like(problem)
    x0 = _check_x0(x0)
    t0 = time.perf_counter()
    if max_switches < 0 or int(max_switches) != max_switches:
        raise ValueError(f"max_switches must be a non-negative integer; got {max_switches!r}")
    if math.hypot(x0[0], x0[1] + r) == 0.0:
        return TimeOptimalResult(0.0, "optimal", "already at the target", x0, solve_time_s=0.0)
    smax = (math.hypot(x0[0], x0[1] + r) + 6 * r) if straight_max is None else float(straight_max)
    values = (um, -um, 0.0)

    def span(c: float, n: int) -> np.ndarray:
        """``n`` grid values of a free arc with input ``c``."""
        return np.linspace(0.0, 2 * np.pi * r if c != 0 else smax, n)

    cands: list[tuple[float, tuple[float, ...], tuple[float, ...]]] = []
    for L in range(1, max_switches + 2):
        for seq in itertools.product(values, repeat=L):
            if any(a == b for a, b in itertools.pairwise(seq)) or seq[-1] == um:
                continue
            last = seq[-1]
            if L == 1:
                g, feas, tl = _last_arc(np.array(x0[0]), np.array(x0[1]), last, um, r)
                if abs(float(g)) < 1e-9 * r and bool(feas):
                    cands.append((float(tl), seq, (float(tl),)))
                continue
            grids = [span(c, n_grid) for c in seq[:-2]]
            fine = span(seq[-2], n_fine)
            mesh = np.meshgrid(*grids, fine, indexing="ij") if grids else [fine]
            x = np.full(mesh[0].shape, x0[0])
            y = np.full(mesh[0].shape, x0[1])
            for c, d in zip(seq[:-1], mesh, strict=True):
                x, y = arc_flow(x, y, c, d)
            g, feas, _ = _last_arc(x, y, last, um, r)
            s = np.sign(g)
            cross = (s[..., :-1] * s[..., 1:] <= 0) & feas[..., :-1]
            idx = np.argwhere(cross)
            if idx.size == 0:
                continue
            # linear interpolation of the crossing in the fine duration, then the last duration
            pre = [m[tuple(idx.T)] for m in mesh[:-1]]
            i_last = idx[:, -1]
            g0 = g[tuple(idx.T)]
            i1 = idx.copy()
            i1[:, -1] += 1
            g1 = g[tuple(i1.T)]
            den = g0 - g1
            frac = np.divide(g0, den, out=np.zeros_like(g0), where=den != 0)
            d_fine = fine[i_last] + frac * (fine[1] - fine[0])
            x, y = np.full(d_fine.shape, x0[0]), np.full(d_fine.shape, x0[1])
            for c, d in zip(seq[:-2], pre, strict=True):
                x, y = arc_flow(x, y, c, d)
            x, y = arc_flow(x, y, seq[-2], d_fine)
            _, feas2, tl = _last_arc(x, y, last, um, r)
            tot = sum(pre) + d_fine + tl if pre else d_fine + tl
            tot = np.where(feas2, tot, np.inf)
            order = np.argsort(tot)[:n_polish]
            for j in order:
                if np.isfinite(tot[j]):
                    durs = tuple(float(p[j]) for p in pre) + (float(d_fine[j]), float(tl[j]))
                    cands.append((float(tot[j]), seq, durs))
    if not cands:
        return TimeOptimalResult(math.nan, "failed", "no bang/singular sequence with "
                                 f"≤ {max_switches} switchings reaches the target", x0,
                                 solve_time_s=time.perf_counter() - t0)
    cands.sort(key=lambda c: c[0])
    best: tuple[float, tuple[float, ...], tuple[float, ...]] | None = None
    target = np.array([0.0, -r])
    for _tot, seq, durs in cands[: 2 * n_polish]:
        res = minimize(lambda d: float(np.sum(d)), np.array(durs), method="SLSQP",
                       bounds=[(0.0, None)] * len(durs),
                       constraints=[{"type": "eq",
                                     "fun": lambda d, s=seq: sequence_endpoint(x0, s, d) - target}],
                       options={"ftol": 1e-12, "maxiter": 200})
        d = np.maximum(res.x, 0.0)
        err = float(np.max(np.abs(sequence_endpoint(x0, seq, d) - target)))
        if err < 1e-8 * max(1.0, r) and (best is None or float(np.sum(d)) < best[0]):
            best = (float(np.sum(d)), seq, tuple(float(v) for v in d))
    if best is None:
        best = cands[0]
    T, seq, durs = best
    # drop zero-length arcs from the reported sequence
    keep = [i for i, d in enumerate(durs) if d > 1e-9 * r]
    return TimeOptimalResult(T, "optimal", f"best of {len(cands)} candidate sequences", x0,
                             sequence=tuple(seq[i] for i in keep), durations=tuple(durs[i] for i in keep),
                             solve_time_s=time.perf_counter() - t0)


def _check_x0(x0: Any) -> tuple[float, float]:
    try:
        v = tuple(float(a) for a in x0)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"x0 must be two real numbers (x̃, ỹ); got {x0!r}") from exc
    if len(v) != 2 or not all(math.isfinite(a) for a in v):
        raise ValueError(f"x0 must be two finite numbers (x̃, ỹ); got {x0!r}")
    return v  # type: ignore[return-value]


def control_structure(u: np.ndarray, u_max: float, tol: float = 0.05) -> dict[str, Any]:
    """Classify a piecewise-constant control: arcs of +u_max, −u_max, 0 (singular) or other.

    Returns the run-length sequence of labels, the number of switchings and the fraction of
    intervals that are neither bang nor singular (within ``tol``·u_max).

    Parameters
    ----------
    u : ndarray
        The control per interval.
    u_max : float
        The bound.
    tol : float
        Relative tolerance of the labels.

    Returns
    -------
    dict
    """
    u = np.asarray(u, float)
    lab = np.where(u > (1 - tol) * u_max, "+", np.where(u < -(1 - tol) * u_max, "-",
                   np.where(np.abs(u) < tol * u_max, "0", "?")))
    # a short run of "?" (≤ 2 intervals) between two arcs is where the switch falls inside the grid
    groups = [(k, len(list(g))) for k, g in itertools.groupby(lab.tolist())]
    kept = [k for i, (k, n) in enumerate(groups)
            if not (k == "?" and n <= 2 and 0 < i < len(groups) - 1)]
    runs = [k for k, _ in itertools.groupby(kept)]
    return {"sequence": "".join(runs), "switchings": max(0, len(runs) - 1),
            "fraction_other": float(np.mean(lab == "?")) if lab.size else 0.0}


def time_optimal(problem: Problem, x0: Any, n_intervals: int = 60, n_substeps: int = 3,
                 initial_guess: TimeOptimalResult | str = "brute_force", max_iter: int = 500,
                 print_level: int = 0) -> TimeOptimalResult:
    """Solve min T s.t. (4), x(0) = x₀, x(T) = (0, −r), |u| ≤ u_max with CasADi + IPOPT.

    Direct multiple shooting on ``n_intervals`` intervals of length T/N, piecewise-constant u,
    ``n_substeps`` RK4 steps per interval.  ``initial_guess``: ``"brute_force"`` (a coarse
    :func:`brute_force_min_time` solution sampled on the grid), ``"naive"`` (u = 0, straight
    interpolation, T = ‖x₀ − x*‖ + πr) or a :class:`TimeOptimalResult` with a sequence.

    Parameters
    ----------
    problem : Problem
        A drone-structured problem.
    x0 : (float, float)
        Initial (x̃, ỹ).
    n_intervals : int
        N, the shooting intervals.
    n_substeps : int
        RK4 steps per interval.
    initial_guess : TimeOptimalResult or str
        ``"brute_force"``, ``"naive"`` or a result.
    max_iter : int
        IPOPT's iteration limit.
    print_level : int
        IPOPT's print level.

    Returns
    -------
    TimeOptimalResult
    """
    import casadi as ca

    fs = feedback_subsystem(problem)
    x0 = _check_x0(x0)
    if int(n_intervals) != n_intervals or n_intervals < 4:
        raise ValueError(f"n_intervals must be an integer ≥ 4; got {n_intervals!r}")
    t_start = time.perf_counter()
    um, r = fs.u_max, fs.r
    target = fs.target
    dist = math.hypot(x0[0] - target[0], x0[1] - target[1])
    if dist == 0.0:
        return TimeOptimalResult(0.0, "optimal", "already at the target", x0)
    N = int(n_intervals)
    # -- initial guess ---------------------------------------------------------------------------
    guess = initial_guess
    if isinstance(guess, str):
        if guess == "brute_force":
            try:
                guess = brute_force_min_time(problem, x0, n_grid=16, n_fine=200, n_polish=2)
            except ValueError:
                guess = "naive"
        elif guess != "naive":
            raise ValueError(f"initial_guess must be 'brute_force', 'naive' or a result; got {guess!r}")
    if isinstance(guess, TimeOptimalResult) and guess.sequence and math.isfinite(guess.T):
        T0 = guess.T
        tg = np.linspace(0, T0, N + 1)
        bounds = np.cumsum((0.0,) + guess.durations)
        mid = 0.5 * (tg[:-1] + tg[1:])
        k = np.clip(np.searchsorted(bounds, mid) - 1, 0, len(guess.sequence) - 1)
        U0 = np.array(guess.sequence)[k]
        X0 = np.zeros((N + 1, 2))
        X0[0] = x0
        for i in range(N):
            X0[i + 1] = sequence_endpoint(tuple(X0[i]), (float(U0[i]),), (T0 / N,))
    else:
        T0 = dist + math.pi * r
        U0 = np.zeros(N)
        X0 = np.linspace(x0, target, N + 1)
    # -- NLP -------------------------------------------------------------------------------------
    xs, us, hs = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("h")
    A, B, b, bu = (ca.DM(fs.A), ca.DM(fs.B), ca.DM(fs.b), ca.DM(fs.b_u))

    def f(x: Any, u: Any) -> Any:
        """The vector field (4) at state ``x`` and input ``u`` (CasADi)."""
        return ca.mtimes(A, x) + u * (ca.mtimes(B, x) + bu) + b

    xk = xs
    dt = hs / n_substeps
    for _ in range(n_substeps):
        k1 = f(xk, us)
        k2 = f(xk + dt / 2 * k1, us)
        k3 = f(xk + dt / 2 * k2, us)
        k4 = f(xk + dt * k3, us)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("step", [xs, us, hs], [xk]).map(N)
    opti = ca.Opti()
    X = opti.variable(2, N + 1)
    Uv = opti.variable(1, N)
    T = opti.variable()
    opti.minimize(T)
    opti.subject_to(X[:, 1:] == step(X[:, :-1], Uv, ca.repmat(T / N, 1, N)))
    opti.subject_to(X[:, 0] == ca.DM(x0))
    opti.subject_to(X[:, N] == ca.DM(target))
    opti.subject_to(opti.bounded(-um, Uv, um))
    opti.subject_to(opti.bounded(1e-3 * r, T, 10 * (dist + 4 * math.pi * r)))
    opti.set_initial(X, X0.T)
    opti.set_initial(Uv, U0.reshape(1, -1))
    opti.set_initial(T, T0)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": print_level, "max_iter": int(max_iter), "tol": 1e-9, "sb": "yes"})
    try:
        sol = opti.solve()
        stats = sol.stats()
        Tv = float(sol.value(T))
        u = np.atleast_1d(np.asarray(sol.value(Uv), float)).ravel()
        st = np.asarray(sol.value(X), float).T
        status, msg = "optimal", str(stats.get("return_status", ""))
    except RuntimeError as exc:
        stats = opti.stats()
        return TimeOptimalResult(math.nan, "failed", f"IPOPT: {stats.get('return_status', exc)}", x0,
                                 solve_time_s=time.perf_counter() - t_start)
    return TimeOptimalResult(Tv, status, msg, x0, t_grid=np.linspace(0, Tv, N + 1), u=u, states=st,
                             solve_time_s=time.perf_counter() - t_start)
