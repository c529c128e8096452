"""Reference integrator in numpy: DOP853 / DOPRI5 with per-trajectory step control, vectorized over
the batch.

This is the path for laws without a compiled kernel (``law.kernel_source is None``): the law is
evaluated through its numpy view.  It implements exactly the algorithm of the compiled kernel
(:mod:`designkit.simulation.kernel`) — same tableau, error norm, step-size controller, events and
noise sequence — so that the two paths check each other; the independent accuracy checks are
against scipy's DOP853 (tests).

Step-size control (Hairer–Nørsett–Wanner II.4, the PI controller of dopri5.f / dop853.f; the
constants of each pair, the safety factor 0.9 and the floor 1e-4 of err_prev included, are in
:class:`~designkit.simulation.tableau.RungeKuttaPair`; the noise in :mod:`~designkit.simulation.noise`).
DOPRI5: with
err = ‖(y₅ − y₄)/(atol + rtol·max(|y₀|, |y₁|))‖_RMS over z and ẑ,

    fac = clip(err^{11/64} / err_prev^{5/128} / 0.9, 1/10, 5),   h_new = h / fac,

accept when err ≤ 1 (after a rejection the step may not grow).  The exponents 11/64 ≈ 0.17 and
5/128 ≈ 0.04 are DOPRI5's 0.2 − 0.75β and β = 0.04 rounded to dyadic fractions, so that the
compiled kernel evaluates them with square roots only (vectorizable).  Stiffness is detected as
in DOPRI5: h·|λ| is estimated by h‖k₇ − k₆‖/‖y₇ − y₆‖ on each accepted step and the step is
counted as stiff when it exceeds 3.25 (the boundary of the stability region of DOPRI5 on the
negative real axis is at ≈ −3.3).  The PI controller keeps the step at that boundary stable
(no divergence, no step-size oscillation blow-up); the count is reported as ``n_stiff``.

DOP853: err = h‖e₅‖²/√(nc(‖e₅‖² + 0.01‖e₃‖²)) from its 5th- and 3rd-order estimates (dop853.f),
fac = clip(err^{15/128} / err_prev^{5/128} / 0.9, 1/6, 3) (β = 0.04 as for DOPRI5, 1/8 − 0.2β
≈ 15/128), the stiffness test on its last two stages (c = 1) against 6.1, and the 7th-order dense
output with three extra stages on the steps that need it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from designkit.observers.kalman import sym_to_vec, vec_to_sym
from designkit.simulation import tableau as tb
from designkit.simulation.noise import gauss_noise
from designkit.simulation.spec import LoopSpec, Options

# gauss_noise lives in simulation/noise.py (shared with the compiled kernel); re-exported here for
# callers of the numpy path
__all__ = ["integrate_numpy", "initial_steps", "dense_coefficients", "dense_states", "gauss_noise"]


def _rhs(spec: LoopSpec, Y: np.ndarray, alpha: np.ndarray, nz: np.ndarray) -> np.ndarray:
    n = spec.n
    i0, i1 = spec.law_indices
    u = np.asarray(spec.law(Y[:, i0], Y[:, i1]), dtype=float)
    z = Y[:, :n]
    dz = z @ spec.A.T + u[:, None] * (z @ spec.B.T + spec.b_u) + spec.b
    if spec.mode == "feedback":
        return np.concatenate([dz, u[:, None]], axis=1)
    zh = Y[:, n : 2 * n]
    innov = (zh - z) @ spec.C.T - nz  # C ẑ − s with s = C z + β + w
    if spec.kalman:  # (K1)–(K2): S from its upper triangle, w = S⁻¹C'(Cẑ − s) (NaN if not PD)
        m = spec.n_extra
        S = vec_to_sym(Y[:, 2 * n : 2 * n + m], n)
        Au = spec.A[None, :, :] + u[:, None, None] * spec.B[None, :, :]
        with np.errstate(invalid="ignore"):
            ok = np.all(np.linalg.eigvalsh(S) > 0.0, axis=1)
        w = np.full((Y.shape[0], n), np.nan)
        if ok.any():
            w[ok] = np.linalg.solve(S[ok], (innov[ok] @ spec.C)[:, :, None])[:, :, 0]
        dzh = zh @ spec.A.T + u[:, None] * (zh @ spec.B.T + spec.b_u) + spec.b - w
        dS = (-spec.observer.theta * S - np.swapaxes(Au, 1, 2) @ S - S @ Au + (spec.C.T @ spec.C)[None])
        return np.concatenate([dz, dzh, sym_to_vec(dS), u[:, None]], axis=1)
    Kx = spec.K0[None, :, :] + alpha[:, None, None] * spec.K1[None, :, :]
    dzh = (zh @ spec.A.T + u[:, None] * (zh @ spec.B.T + spec.b_u) + spec.b
           - np.einsum("nij,nj->ni", Kx, innov))
    return np.concatenate([dz, dzh, u[:, None]], axis=1)


def _metrics(spec: LoopSpec, Y: np.ndarray, monitor: Callable | None, mparams: np.ndarray):
    n = spec.n
    i0, i1 = spec.law_indices
    if spec.mode == "coupled":
        eps = np.sqrt(np.sum((Y[:, n : 2 * n] - Y[:, :n]) ** 2, axis=1))
        amax = np.max(np.abs(Y[:, : spec.n_controlled]), axis=1)  # z, ẑ (and S), as the kernel
    else:
        eps = np.zeros(Y.shape[0])
        amax = np.max(np.abs(Y[:, :n]), axis=1)
    dist = np.hypot(Y[:, i0] - spec.target[0], Y[:, i1] - spec.target[1])
    mon = None
    if monitor is not None:
        pts = zip(Y[:, i0], Y[:, i1], strict=True)
        mon = np.array([monitor(float(a), float(b), mparams) for a, b in pts])
    return eps, dist, amax, mon


def dense_coefficients(
    spec: LoopSpec,
    method: tb.RungeKuttaPair,
    y: np.ndarray,
    ynew: np.ndarray,
    ks: list[np.ndarray],
    h: np.ndarray,
    alpha: np.ndarray,
    nz: np.ndarray,
) -> np.ndarray:
    """Coefficients F (R, m, ns) of the continuous extension of accepted steps (rows: steps).

    DOPRI5: Shampine's 4th-order extension, F_r = h Σ_j P_{j,r} k_j, y(θ) = y₀ + Σ_r F_r θ^{r+1}.
    DOP853: the 7th-order extension of dop853.f; three more stages k₁₄..k₁₆ are evaluated here
    (only for steps that need it), F₀ = Δy, F₁ = h k₁ − Δy, F₂ = 2Δy − h(k₁₃ + k₁), F₃..₆ = h D k.

    Parameters
    ----------
    spec : LoopSpec
        The loop (its vector field gives DOP853's extra stages).
    method : RungeKuttaPair
        The pair of the steps.
    y : (R, ns) ndarray
        States at the start of the steps.
    ynew : (R, ns) ndarray
        States at the end of the steps.
    ks : list of (R, ns) ndarray
        The stages k₁..k_{s+1} of the steps.
    h : (R,) ndarray
        Step sizes.
    alpha : (R,) ndarray
        α of each row's trajectory.
    nz : (R, p) ndarray
        Bias plus noise of the measurement held over each step.

    Returns
    -------
    ndarray
        F, shape (4, R, ns) for DOPRI5 or (7, R, ns) for DOP853.
    """
    if method.name == "dopri5":
        return np.stack([h[:, None] * sum(tb.P[j, r] * ks[j] for j in range(7)) for r in range(4)])
    K = list(ks)
    for s in range(13, 16):
        acc = sum(tb.DOP853_A[s, j] * K[j] for j in range(s) if tb.DOP853_A[s, j] != 0.0)
        K.append(_rhs(spec, y + h[:, None] * acc, alpha, nz))
    dy = ynew - y
    F = [dy, h[:, None] * K[0] - dy, 2.0 * dy - h[:, None] * (K[12] + K[0])]
    for r in range(4):
        F.append(h[:, None] * sum(tb.DOP853_D[r, j] * K[j] for j in range(16) if tb.DOP853_D[r, j] != 0.0))
    return np.stack(F)


def dense_states(method: tb.RungeKuttaPair, y: np.ndarray, F: np.ndarray, th: np.ndarray) -> np.ndarray:
    """The continuous extension at t₀ + θh (θ per row) from :func:`dense_coefficients`.

    Parameters
    ----------
    method : RungeKuttaPair
        The pair of the steps.
    y : (R, ns) ndarray
        States at the start of the steps.
    F : ndarray
        Coefficients from :func:`dense_coefficients`.
    th : (R,) ndarray
        θ ∈ [0, 1] per row.

    Returns
    -------
    ndarray
        y(t₀ + θh), shape (R, ns).
    """
    x = th[:, None]
    if method.name == "dopri5":
        acc = F[3]
        for r in (2, 1, 0):
            acc = F[r] + x * acc
        return y + x * acc
    acc = np.zeros_like(y)
    for i, f in enumerate(F[::-1]):
        acc = (acc + f) * (x if i % 2 == 0 else 1.0 - x)
    return y + acc


def _event_g(spec: LoopSpec, opts: Options, Y: np.ndarray) -> np.ndarray:
    """Event function max(‖(ẑ_i, ẑ_j) − target‖ − target_tol, ‖ε‖ − eps_tol): inside where ≤ 0."""
    eps, dist, _, _ = _metrics(spec, Y, None, np.zeros(1))
    return np.maximum(dist - opts.target_tol, eps - opts.eps_tol)


def locate_entry(
    spec: LoopSpec, opts: Options, method: tb.RungeKuttaPair, y: np.ndarray, F: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Entry into the target neighbourhood inside accepted steps that start outside and end inside.

    For each row (one step: start state y, dense coefficients F) returns θ* ∈ (0, 1] and the state
    at t₀ + θ*h on the continuous extension.  The event function g of :func:`_event_g` is
    sampled at θ = i/8 to bracket its first sign change, then Illinois regula falsi refines the
    bracket to |Δθ| ≤ 1e-13; θ* is the inside end (g ≤ 0).  The same algorithm as the compiled
    kernel's ``_locate``; the crossing time is accurate to the dense output (order 4 for DOPRI5,
    7 for DOP853, so to the integration tolerance).

    Parameters
    ----------
    spec : LoopSpec
        The loop.
    opts : Options
        The run's options (target_tol, eps_tol).
    method : RungeKuttaPair
        The pair of the steps.
    y : (R, ns) ndarray
        States at the start of the steps.
    F : ndarray
        Their dense coefficients.

    Returns
    -------
    theta : (R,) ndarray
        θ* per row.
    state : (R, ns) ndarray
        The state at t₀ + θ*h.
    """
    m = y.shape[0]
    a = np.zeros(m)
    b = np.ones(m)
    found = np.zeros(m, dtype=bool)
    ga = _event_g(spec, opts, y)
    gb = -np.ones(m)
    for i in range(1, 9):
        th = np.full(m, i / 8.0)
        gi = _event_g(spec, opts, dense_states(method, y, F, th))
        hit = ~found & (gi <= 0.0)
        b[hit], gb[hit] = th[hit], gi[hit]
        miss = ~found & ~hit
        a[miss], ga[miss] = th[miss], gi[miss]
        found |= hit
        if found.all():
            break
    ga = np.maximum(ga, 1e-300)
    side = np.zeros(m, dtype=np.int64)
    live = (b - a) > 1e-13
    for _ in range(60):
        if not live.any():
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            c = b - gb * (b - a) / (gb - ga)
        c = np.where((a < c) & (c < b), c, 0.5 * (a + b))
        gc = _event_g(spec, opts, dense_states(method, y, F, c))
        ins = live & (gc <= 0.0)
        out = live & ~ins
        b = np.where(ins, c, b)
        gb = np.where(ins, gc, gb)
        ga = np.where(ins & (side == -1), 0.5 * ga, ga)
        a = np.where(out, c, a)
        ga = np.where(out, gc, ga)
        gb = np.where(out & (side == 1), 0.5 * gb, gb)
        side = np.where(ins, -1, np.where(out, 1, side))
        live = live & ((b - a) > 1e-13) & ~(ins & (gc == 0.0))
    return b, dense_states(method, y, F, b)


def initial_steps(
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    nz: np.ndarray,
    f0: np.ndarray | None = None,
) -> np.ndarray:
    """The starting step of every trajectory by Hairer's algorithm (HNW I, II.4; ``hinit`` of
    dopri5.f / dop853.f, scipy's ``select_initial_step``), on the nc controlled states.

    With sk = atol + rtol|y₀|, d₀ = ‖y₀/sk‖, d₁ = ‖f₀/sk‖ (RMS norms): h₀ = 0.01 d₀/d₁ (1e-6 if
    either is < 1e-5); one explicit Euler step gives d₂ = ‖(f(y₀ + h₀f₀) − f₀)/sk‖/h₀, and
    h = min(100 h₀, (0.01/max(d₁, d₂))^{1/q}, t_final) with q the order of the pair (5 or 8), so
    that the first step's error is about the tolerance instead of far below it.  ``nz`` (N, p):
    the measurement's bias and noise at t = 0; ``f0``: the field at Y0 if the caller has it.

    Parameters
    ----------
    spec : LoopSpec
        The loop.
    opts : Options
        The run's options (rtol, atol, t_final, method).
    Y0 : (N, ns) ndarray
        Initial states.
    alpha : (N,) ndarray
        α per trajectory.
    nz : (N, p) ndarray
        Bias plus noise at t = 0.
    f0 : (N, ns) ndarray or None
        The field at Y0, if known.

    Returns
    -------
    ndarray
        The starting step per trajectory, shape (N,).
    """
    M = tb.METHODS[opts.method]
    nc = spec.n_controlled
    with np.errstate(all="ignore"):
        if f0 is None:
            f0 = _rhs(spec, Y0, alpha, nz)
        sk = opts.atol + opts.rtol * np.abs(Y0[:, :nc])
        d0 = np.sqrt(np.mean((Y0[:, :nc] / sk) ** 2, axis=1))
        d1 = np.sqrt(np.mean((f0[:, :nc] / sk) ** 2, axis=1))
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
        f1 = _rhs(spec, Y0 + h0[:, None] * f0, alpha, nz)
        d2 = np.sqrt(np.mean(((f1[:, :nc] - f0[:, :nc]) / sk) ** 2, axis=1)) / h0
        m = np.maximum(d1, d2)
        h1 = np.where(m <= 1e-15, np.maximum(1e-6, 1e-3 * h0), (0.01 / m) ** (1.0 / M.order))
        h = np.minimum(np.minimum(100.0 * h0, h1), opts.t_final)
    # a non-finite field at t = 0 is reported by the integrator itself (status non_finite)
    return np.where(np.isfinite(h) & (h > 0.0), h, min(1e-3, opts.t_final))


def _error_norm(
    M: tb.RungeKuttaPair, ks: list[np.ndarray], h: np.ndarray, sk: np.ndarray, nc: int
) -> np.ndarray:
    """Scaled local error of the step (rows: trajectories), over the nc controlled states.

    DOPRI5: err = ‖h Σ E_j k_j / sk‖_RMS.  DOP853 (dop853.f): with e₅ = Σ E5_j k_j / sk and
    e₃ = Σ E3_j k_j / sk, err = h‖e₅‖² / √(nc (‖e₅‖² + 0.01‖e₃‖²)), the 5th-order estimate
    corrected by the 3rd-order one so that it behaves like an O(h⁸) error.
    """
    if M.E is not None:
        e = sum(M.E[j] * ks[j][:, :nc] for j in range(M.s + 1) if M.E[j] != 0.0)
        return np.sqrt(np.mean((h[:, None] * e / sk) ** 2, axis=1))
    e5 = sum(M.E5[j] * ks[j][:, :nc] for j in range(M.s + 1) if M.E5[j] != 0.0) / sk
    e3 = sum(M.E3[j] * ks[j][:, :nc] for j in range(M.s + 1) if M.E3[j] != 0.0) / sk
    a5 = np.sum(e5 * e5, axis=1)
    a3 = np.sum(e3 * e3, axis=1)
    den = a5 + 0.01 * a3
    return h * a5 / np.sqrt(nc * np.where(den > 0.0, den, 1.0))


def integrate_numpy(
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    monitor: Callable[[float, float, np.ndarray], float] | None = None,
    mparams: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Integrate the batch Y0 (N, ns); returns the raw result arrays (see ``engine.BatchResult``).

    Parameters
    ----------
    spec : LoopSpec
        The loop; the gain K(α) = K₀ + α K₁ is read from ``spec.K0``, ``spec.K1`` (the observer's).
    opts : Options
        Integration and event options.
    Y0 : (N, ns) ndarray
        Initial states (z, ẑ, θ) or (z, θ).
    alpha : (N,) ndarray
        α per trajectory.
    monitor : callable (xt, yt, p) -> float, or None
        Evaluated at (ẑ_i, ẑ_j) at t = 0 and after every accepted step.
    mparams : ndarray or None
        The monitor's ``p``.

    Returns
    -------
    dict
        Raw arrays ``Y``, ``t``, ``status``, ``time_to_target``, ``max_eps``, ``max_monitor``,
        ``n_accepted``, ``n_rejected``, ``n_stiff``, ``n_sign_changes``, ``samples``.
    """
    N, ns = Y0.shape
    M = tb.METHODS[opts.method]
    S = M.s
    p = spec.p
    nc = spec.n_controlled
    tf = opts.t_final
    mparams = np.zeros(1) if mparams is None else mparams
    i0, i1 = spec.law_indices
    Y = Y0.astype(float).copy()
    t = np.zeros(N)
    status = np.zeros(N, dtype=np.int64)
    nidx = np.zeros(N, dtype=np.int64)
    ar = np.arange(N)
    if opts.noisy:
        nz = opts.bias[None, :] + opts.noise_sigma * np.stack(
            [gauss_noise(opts.seed, ar, 0, c) for c in range(p)], axis=1
        )
        tbd = np.full(N, min(tf, opts.noise_dt))
    else:
        nz = np.broadcast_to(opts.bias, (N, p)).copy()
        tbd = np.full(N, tf)
    k1 = _rhs(spec, Y, alpha, nz)
    h0 = initial_steps(spec, opts, Y, alpha, nz, k1) if opts.h0 is None else np.full(N, float(opts.h0))
    h = np.minimum(h0, tf)
    facold_b = np.full(N, M.facold_min**M.beta)
    lastrej = np.zeros(N, dtype=bool)
    nacc = np.zeros(N, dtype=np.int64)
    nrej = np.zeros(N, dtype=np.int64)
    nstiff = np.zeros(N, dtype=np.int64)
    nsign = np.zeros(N, dtype=np.int64)
    u0 = k1[:, -1]
    slast = np.sign(u0)
    eps0, dist0, amax0, mon0 = _metrics(spec, Y, monitor, mparams)
    maxeps = eps0.copy()
    maxmon = mon0.copy() if mon0 is not None else np.full(N, np.nan)
    reached = (dist0 <= opts.target_tol) & (eps0 <= opts.eps_tol)
    ttt = np.where(reached, 0.0, np.nan)
    t_eval = opts.t_eval
    samples = None
    nextj = np.zeros(N, dtype=np.int64)
    if t_eval is not None:
        samples = np.full((N, t_eval.size, ns), np.nan)
        while True:
            m = (nextj < t_eval.size) & (t_eval[np.minimum(nextj, t_eval.size - 1)] <= 0.0)
            if not m.any():
                break
            samples[m, nextj[m]] = Y[m]
            nextj[m] += 1
    if opts.stop_on_target:
        status[reached] = 2
    status[amax0 > opts.box] = 3  # already outside the box at t = 0 (as the compiled kernel)
    hmin = opts.h_min
    while True:
        idx = np.nonzero(status == 0)[0]
        if idx.size == 0:
            break
        y = Y[idx]
        hh = h[idx]
        al = alpha[idx]
        nzi = nz[idx]
        ks = [k1[idx]]
        ys = y
        ystf = y
        for s in range(1, S + 1):
            acc = np.zeros_like(y)
            for j in range(s):
                if M.A[s, j] != 0.0:
                    acc += M.A[s, j] * ks[j]
            ys = y + hh[:, None] * acc
            if s == S - 1:
                ystf = ys  # the stage with c = 1 (stiffness estimate)
            ks.append(_rhs(spec, ys, al, nzi))
        ynew = ys
        sk = opts.atol + opts.rtol * np.maximum(np.abs(y[:, :nc]), np.abs(ynew[:, :nc]))
        with np.errstate(invalid="ignore", over="ignore"):
            err = _error_norm(M, ks, hh, sk, nc)
        bad = ~np.isfinite(err)
        ok = (err <= 1.0) & ~bad
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            fac11 = err**M.expo
            fac = np.clip(fac11 / facold_b[idx] / M.safe, 1.0 / M.grow, M.shrink)
            hacc = hh / fac
            hacc = np.where(lastrej[idx], np.minimum(hacc, hh), hacc)
            hrej = hh / np.minimum(M.shrink, fac11 / M.safe)
        t_old = t[idx]
        tn = t_old + hh
        tbi = tbd[idx]
        snap = tn >= tbi - 1e-12 * np.maximum(1.0, np.abs(tbi))
        tn = np.where(snap, tbi, tn)
        # dense output before the state is overwritten
        Fd = None
        qd = np.zeros(0, dtype=np.int64)
        if t_eval is not None:
            qd = np.nonzero(ok & (nextj[idx] < t_eval.size))[0]
            qd = qd[t_eval[np.minimum(nextj[idx[qd]], t_eval.size - 1)] <= tn[qd]]
            if qd.size:
                ksd = [kk[qd] for kk in ks]
                Fd = dense_coefficients(spec, M, y[qd], ynew[qd], ksd, hh[qd], al[qd], nzi[qd])
                for r, q in enumerate(qd):
                    g = idx[q]
                    while nextj[g] < t_eval.size and t_eval[nextj[g]] <= tn[q]:
                        th = np.array([(t_eval[nextj[g]] - t[g]) / hh[q]])
                        samples[g, nextj[g]] = dense_states(M, y[q : q + 1], Fd[:, r : r + 1], th)[0]
                        nextj[g] += 1
        # stiffness estimate h|λ| ≈ h‖k_{s+1} − k_s‖/‖y_new − y_s‖ (the last two stages have c = 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            stnum = np.sum((ks[S][:, :nc] - ks[S - 1][:, :nc]) ** 2, axis=1)
            stden = np.sum((ynew[:, :nc] - ystf[:, :nc]) ** 2, axis=1)
            hlam = hh * np.sqrt(stnum / np.where(stden > 0, stden, 1.0))
            stiff = ok & (stden > 0) & (hlam > M.stiff_boundary)
        nstiff[idx] += stiff
        # accept
        a_idx = idx[ok]
        Y[a_idx] = ynew[ok]
        k1[a_idx] = ks[S][ok]
        t[a_idx] = tn[ok]
        nacc[a_idx] += 1
        nrej[idx[~ok & ~bad]] += 1
        facold_b[a_idx] = np.maximum(err[ok] ** M.beta, M.facold_min**M.beta)
        lastrej[idx] = ~ok
        hn = np.where(ok, hacc, hrej)
        h[idx] = hn
        # metrics on accepted
        if a_idx.size:
            eps, dist, amax, mon = _metrics(spec, Y[a_idx], monitor, mparams)
            maxeps[a_idx] = np.maximum(maxeps[a_idx], eps)
            if mon is not None:
                maxmon[a_idx] = np.maximum(maxmon[a_idx], mon)
            u7 = k1[a_idx, -1]
            sn = np.sign(u7)
            change = (sn != 0) & (slast[a_idx] != 0) & (sn != slast[a_idx])
            nsign[a_idx] += change
            slast[a_idx] = np.where(sn != 0, sn, slast[a_idx])
            inside = (dist <= opts.target_tol) & (eps <= opts.eps_tol)
            newly = inside & np.isnan(ttt[a_idx])
            if newly.any():
                # the step started outside: locate the entry on the dense output
                q = np.nonzero(ok)[0][newly]
                g = a_idx[newly]
                Fq = dense_coefficients(spec, M, y[q], ynew[q], [kk[q] for kk in ks], hh[q], al[q], nzi[q])
                th, ystar = locate_entry(spec, opts, M, y[q], Fq)
                tstar = t_old[q] + th * hh[q]
                ttt[g] = tstar
                if opts.stop_on_target:
                    sel = amax[newly] <= opts.box
                    gs = g[sel]
                    Y[gs] = ystar[sel]
                    t[gs] = tstar[sel]
                    if samples is not None:
                        for r, tq in zip(gs, tstar[sel], strict=True):
                            samples[r, t_eval > tq] = np.nan
            st = np.zeros(a_idx.size, dtype=np.int64)
            at_end = t[a_idx] >= tf
            st = np.where(at_end, np.where(np.isnan(ttt[a_idx]), 1, 2), st)
            st = np.where(nacc[a_idx] >= opts.max_steps, np.where(at_end, st, 5), st)
            if opts.stop_on_target:
                st = np.where(inside, 2, st)
            st = np.where(amax > opts.box, 3, st)
            status[a_idx] = st
            # noise boundary
            if opts.noisy:
                live = a_idx[(st == 0) & (t[a_idx] >= tbd[a_idx])]
                if live.size:
                    nidx[live] += 1
                    nz[live] = opts.bias[None, :] + opts.noise_sigma * np.stack(
                        [gauss_noise(opts.seed, live, nidx[live], c) for c in range(p)], axis=1
                    )
                    tbd[live] = np.minimum(tf, (nidx[live] + 1) * opts.noise_dt)
                    k1[live] = _rhs(spec, Y[live], alpha[live], nz[live])
        # clip next steps to the next boundary (t_final or noise sample)
        h[idx] = np.minimum(h[idx], np.maximum(tbd[idx] - t[idx], 0.0))
        status[idx[bad]] = 4
        small = (status[idx] == 0) & (h[idx] < hmin) & (tbd[idx] - t[idx] > hmin)
        status[idx[small]] = 6
    out = {
        "Y": Y,
        "t": t,
        "status": status,
        "time_to_target": ttt,
        "max_eps": maxeps,
        "max_monitor": maxmon,
        "n_accepted": nacc,
        "n_rejected": nrej,
        "n_stiff": nstiff,
        "n_sign_changes": nsign,
        "samples": samples,
    }
    return out
