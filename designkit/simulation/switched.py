"""The integrator of the switched Kalman-like design (:mod:`designkit.observers.switched`).

State of one trajectory: the plant z, the observer ẑ and S of (K1)–(K2), and over each step the
auxiliary Q = Ψ(t_k, t) and g (the one-step Gramian) of the monitor (G3)
(:mod:`designkit.observers.window_gramian`); the monitor G(t_k) itself is updated exactly at the
step ends by (G3), from ring buffers of the last m = ΔT/h step maps P_j and step Gramians g_j —
no delay equation is integrated.

Steps: classical RK4 with a fixed step h = ΔT/m (default m = 200, h = 0.005), the phase constant
over each step; phases change at grid times only: an observation or mandatory stabilization phase
ends at the first grid time ≥ its start + t_obs (t_stab), and a continued stabilization at the
first grid time where λ_min(G) < g_min.  The accuracy is stated by comparison (tests: against
scipy's DOP853 at rtol 1e-10 on fixed phases; ``benchmarks/observers.py``: h against h/2 on the
authors' run), the authors' own run used dde23 at rtol 1e-5.

The kernel is compiled by numba (``cache=True``) on first use; trajectories run in a plain loop
(each ≈ 10⁴ steps of a 2n + 3n²-dimensional field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from designkit.observers.switched import PHASE_KINDS, SwitchedKalmanDesign

__all__ = ["SwitchedResult", "simulate_switched", "SWITCHED_STATUS"]

#: status codes of the switched integrator.
SWITCHED_STATUS = ("horizon", "converged", "left_box", "non_finite")

_KERNEL: Any = None


def _kernel() -> Any:
    """The numba kernel (compiled on first use; numba is imported here to keep it off the import path)."""
    global _KERNEL
    if _KERNEL is not None:
        return _KERNEL
    from numba import njit  # heavy: only when a switched run is asked for

    @njit(cache=True, inline="always")
    def _u(phase, zh, k, u0, uobs, lo, hi, n):
        if phase == 0:
            return uobs
        v = u0
        for i in range(n):
            v -= k[i] * zh[i]
        return min(max(v, lo), hi)

    @njit(cache=True)
    def _mm(X, Y, out, n):  # out = X Y
        for i in range(n):
            for j in range(n):
                s = 0.0
                for kk in range(n):
                    s += X[i, kk] * Y[kk, j]
                out[i, j] = s

    @njit(cache=True)
    def _mtm(X, Y, out, n):  # out = X' Y
        for i in range(n):
            for j in range(n):
                s = 0.0
                for kk in range(n):
                    s += X[kk, i] * Y[kk, j]
                out[i, j] = s

    @njit(cache=True)
    def _rhs(y, u, A, B, b, bu, C, theta, gamma, n, p, out, Au, w, L):
        # y = (z, ẑ, S (n²), Q (n²), g (n²)); out the same layout
        oz, oh, oS, oQ, og = 0, n, 2 * n, 2 * n + n * n, 2 * n + 2 * n * n
        for i in range(n):
            for j in range(n):
                Au[i, j] = A[i, j] + u * B[i, j]
        for i in range(n):
            acc = b[i] + u * bu[i]
            for j in range(n):
                acc += Au[i, j] * y[oz + j]
            out[oz + i] = acc
        # w = S⁻¹ C'(C ẑ − C z) by Cholesky of S (NaN when S is not positive definite)
        for i in range(n):
            acc = 0.0
            for q in range(p):
                cq = 0.0
                for j in range(n):
                    cq += C[q, j] * (y[oh + j] - y[oz + j])
                acc += C[q, i] * cq
            w[i] = acc
        for j in range(n):
            d = y[oS + j * n + j]
            for kk in range(j):
                d -= L[j, kk] * L[j, kk]
            L[j, j] = math.sqrt(d) if d > 0.0 else math.nan
            for i in range(j + 1, n):
                s = y[oS + i * n + j]
                for kk in range(j):
                    s -= L[i, kk] * L[j, kk]
                L[i, j] = s / L[j, j]
        for i in range(n):
            s = w[i]
            for kk in range(i):
                s -= L[i, kk] * w[kk]
            w[i] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = w[i]
            for kk in range(i + 1, n):
                s -= L[kk, i] * w[kk]
            w[i] = s / L[i, i]
        for i in range(n):
            acc = b[i] + u * bu[i] - w[i]
            for j in range(n):
                acc += Au[i, j] * y[oh + j]
            out[oh + i] = acc
        for i in range(n):
            for j in range(n):
                cc = 0.0
                for q in range(p):
                    cc += C[q, i] * C[q, j]
                aS = 0.0
                sA = 0.0
                qM = 0.0
                gM = 0.0
                Mg = 0.0
                for kk in range(n):
                    aS += Au[kk, i] * y[oS + kk * n + j]
                    sA += y[oS + i * n + kk] * Au[kk, j]
                    qM += y[oQ + i * n + kk] * Au[kk, j]
                    Mg += Au[kk, i] * y[og + kk * n + j]
                    gM += y[og + i * n + kk] * Au[kk, j]
                out[oS + i * n + j] = -theta * y[oS + i * n + j] - aS - sA + cc
                # M = A(u) + γ/2 I:  Q̇ = −Q M,  ġ = −M'g − g M + C'C
                out[oQ + i * n + j] = -qM - 0.5 * gamma * y[oQ + i * n + j]
                out[og + i * n + j] = -Mg - gM - gamma * y[og + i * n + j] + cc

    @njit(cache=True)
    def run(Z0, ZH0, S0, A, B, b, bu, C, k, u0, uobs, lo, hi, theta, gamma, g_min, h, m, n_steps,
            n_obs, n_stab, box, tol_z, tol_e, sample_every, o_final, o_info, o_switch, o_samples):
        N = Z0.shape[0]
        n = A.shape[0]
        p = C.shape[0]
        nY = 2 * n + 3 * n * n
        oS, oQ, og = 2 * n, 2 * n + n * n, 2 * n + 2 * n * n
        y = np.empty(nY)
        yt = np.empty(nY)
        k1 = np.empty(nY)
        k2 = np.empty(nY)
        k3 = np.empty(nY)
        k4 = np.empty(nY)
        Au = np.empty((n, n))
        w = np.empty(n)
        L = np.zeros((n, n))
        G = np.empty((n, n))
        R = np.empty((n, n))
        T1 = np.empty((n, n))
        T2 = np.empty((n, n))
        T3 = np.empty((n, n))
        Pbuf = np.empty((m + 1, n, n))
        gbuf = np.empty((m + 1, n, n))
        max_sw = o_switch.shape[1]
        for tr in range(N):
            for i in range(n):
                y[i] = Z0[tr, i]
                y[n + i] = ZH0[tr, i]
            for i in range(n):
                for j in range(n):
                    y[oS + i * n + j] = S0[i, j]
                    G[i, j] = 0.0
            phase = 0
            in_phase = 0
            o_switch[tr, 0, 0] = 0.0
            o_switch[tr, 0, 1] = 0.0
            n_sw = 1
            status = 0
            t_in = math.nan  # last entry into {|z| ≤ tol_z, |ε| ≤ tol_e}
            min_lamS = math.inf
            min_lamG = math.inf
            have_R = False
            for step in range(n_steps + 1):
                t = step * h
                # --- record (at the grid time t, before the step)
                zn = 0.0
                en = 0.0
                for i in range(n):
                    zn += y[i] * y[i]
                    en += (y[n + i] - y[i]) * (y[n + i] - y[i])
                zn = math.sqrt(zn)
                en = math.sqrt(en)
                if not (zn == zn and en == en):
                    status = 3
                    break
                if zn > box or en > box:
                    status = 2
                    break
                inside = zn <= tol_z and en <= tol_e
                if inside and t_in != t_in:
                    t_in = t
                if not inside:
                    t_in = math.nan
                Sm = np.empty((n, n))
                for i in range(n):
                    for j in range(n):
                        Sm[i, j] = 0.5 * (y[oS + i * n + j] + y[oS + j * n + i])
                lamS = np.linalg.eigvalsh(Sm)[0]
                if lamS < min_lamS:
                    min_lamS = lamS
                lamG = math.nan
                if phase == 2 or (sample_every > 0 and step % sample_every == 0):
                    Gs = np.empty((n, n))
                    for i in range(n):
                        for j in range(n):
                            Gs[i, j] = 0.5 * (G[i, j] + G[j, i])
                    lamG = np.linalg.eigvalsh(Gs)[0]
                # --- phase logic at the grid time
                if phase == 0 and in_phase >= n_obs:
                    phase = 1
                    in_phase = 0
                    if n_sw < max_sw:
                        o_switch[tr, n_sw, 0] = t
                        o_switch[tr, n_sw, 1] = 1.0
                    n_sw += 1
                elif phase == 1 and in_phase >= n_stab:
                    phase = 2
                if phase == 2:
                    if lamG != lamG:
                        Gs = np.empty((n, n))
                        for i in range(n):
                            for j in range(n):
                                Gs[i, j] = 0.5 * (G[i, j] + G[j, i])
                        lamG = np.linalg.eigvalsh(Gs)[0]
                    if lamG < min_lamG:
                        min_lamG = lamG
                    if lamG < g_min:
                        phase = 0
                        in_phase = 0
                        if n_sw < max_sw:
                            o_switch[tr, n_sw, 0] = t
                            o_switch[tr, n_sw, 1] = 0.0
                        n_sw += 1
                u_now = _u(phase, y[n:2 * n], k, u0, uobs, lo, hi, n)
                if sample_every > 0 and step % sample_every == 0:
                    js = step // sample_every
                    if js < o_samples.shape[1]:
                        o_samples[tr, js, 0] = t
                        for i in range(2 * n):
                            o_samples[tr, js, 1 + i] = y[i]
                        for i in range(n * n):
                            o_samples[tr, js, 1 + 2 * n + i] = y[oS + i]
                        o_samples[tr, js, 1 + 2 * n + n * n] = lamG
                        o_samples[tr, js, 2 + 2 * n + n * n] = lamS
                        o_samples[tr, js, 3 + 2 * n + n * n] = u_now
                        o_samples[tr, js, 4 + 2 * n + n * n] = phase
                if step == n_steps:
                    break
                # --- one RK4 step with the phase fixed; Q, g restart at the step
                for i in range(n):
                    for j in range(n):
                        y[oQ + i * n + j] = 1.0 if i == j else 0.0
                        y[og + i * n + j] = 0.0
                u1 = _u(phase, y[n:2 * n], k, u0, uobs, lo, hi, n)
                _rhs(y, u1, A, B, b, bu, C, theta, gamma, n, p, k1, Au, w, L)
                for i in range(nY):
                    yt[i] = y[i] + 0.5 * h * k1[i]
                _rhs(yt, _u(phase, yt[n:2 * n], k, u0, uobs, lo, hi, n), A, B, b, bu, C, theta, gamma,
                     n, p, k2, Au, w, L)
                for i in range(nY):
                    yt[i] = y[i] + 0.5 * h * k2[i]
                _rhs(yt, _u(phase, yt[n:2 * n], k, u0, uobs, lo, hi, n), A, B, b, bu, C, theta, gamma,
                     n, p, k3, Au, w, L)
                for i in range(nY):
                    yt[i] = y[i] + h * k3[i]
                _rhs(yt, _u(phase, yt[n:2 * n], k, u0, uobs, lo, hi, n), A, B, b, bu, C, theta, gamma,
                     n, p, k4, Au, w, L)
                for i in range(nY):
                    y[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                for i in range(n):  # keep S exactly symmetric
                    for j in range(i + 1, n):
                        s = 0.5 * (y[oS + i * n + j] + y[oS + j * n + i])
                        y[oS + i * n + j] = s
                        y[oS + j * n + i] = s
                # --- the monitor (G3) at t + h: P_k = Q, g_k = g into the ring buffers (m + 1 slots,
                # so g_{k−m} is still there), G ← P'GP + g_k − R'g_{k−m}R, R = P_{k−m+1} ⋯ P_k
                # (rebuilt as the product every m steps, else R ← P_{k−m}⁻¹ R P_k)
                slot = step % (m + 1)
                for i in range(n):
                    for j in range(n):
                        Pbuf[slot, i, j] = y[oQ + i * n + j]
                        gbuf[slot, i, j] = 0.5 * (y[og + i * n + j] + y[og + j * n + i])
                _mm(G, Pbuf[slot], T1, n)
                _mtm(Pbuf[slot], T1, T2, n)
                for i in range(n):
                    for j in range(n):
                        T2[i, j] += gbuf[slot, i, j]
                if step >= m:
                    if (not have_R) or (step % m == 0):
                        for i in range(n):
                            for j in range(n):
                                R[i, j] = 1.0 if i == j else 0.0
                        for jj in range(step - m + 1, step + 1):
                            _mm(R, Pbuf[jj % (m + 1)], T1, n)
                            R[:, :] = T1
                        have_R = True
                    else:
                        Pinv = np.linalg.inv(Pbuf[(step - m) % (m + 1)])
                        _mm(Pinv, R, T1, n)
                        _mm(T1, Pbuf[slot], R, n)
                    _mm(gbuf[(step - m) % (m + 1)], R, T1, n)
                    _mtm(R, T1, T3, n)
                    for i in range(n):
                        for j in range(n):
                            T2[i, j] -= T3[i, j]
                for i in range(n):
                    for j in range(n):
                        G[i, j] = 0.5 * (T2[i, j] + T2[j, i])
                in_phase += 1
            for i in range(n):
                o_final[tr, i] = y[i]
                o_final[tr, n + i] = y[n + i]
            o_info[tr, 0] = status
            o_info[tr, 1] = t_in
            o_info[tr, 2] = min_lamS
            o_info[tr, 3] = min_lamG
            o_info[tr, 4] = n_sw

    _KERNEL = run
    return run


@dataclass(frozen=True, eq=False)
class SwitchedResult:
    """N trajectories of the switched design (:func:`simulate_switched`).

    Attributes
    ----------
    final_z, final_zhat : (N, n)
        z and ẑ at the end (t_final, or where a run stopped).
    status : (N,) array of str
        ``"converged"`` (|z| ≤ tol_z and |ε| ≤ tol_e from ``time_to_target`` to t_final),
        ``"horizon"``, ``"left_box"`` or ``"non_finite"``.
    time_to_target : (N,)
        The last entry time into {|z| ≤ tol_z, |ε| ≤ tol_e} after which the run stays there (NaN if
        it is not there at t_final).
    min_lambda_S : (N,)
        min over the grid of λ_min(S(t)).
    min_lambda_G : (N,)
        min of λ_min(G) over the grid times where it was checked (continued stabilization).
    n_switches : (N,) int
        Number of phase starts (the first observation phase included).
    phases : list of list of (float, str)
        Per trajectory, the start times and kinds of its phases.
    h : float
        The RK4 step.
    samples : dict or None
        With ``sample_every``: ``t`` (m,), ``z``, ``zhat`` (N, m, n), ``S`` (N, m, n, n),
        ``lambda_G``, ``lambda_S``, ``u``, ``phase`` (N, m) (λ_min(G) is sampled at every sample).
    """

    final_z: np.ndarray
    final_zhat: np.ndarray
    status: np.ndarray
    time_to_target: np.ndarray
    min_lambda_S: np.ndarray
    min_lambda_G: np.ndarray
    n_switches: np.ndarray
    phases: list
    h: float
    t_final: float
    samples: dict | None = None

    @property
    def converged(self) -> np.ndarray:
        """Boolean mask of the converged trajectories."""
        return self.status == "converged"

    def phases_dict(self, k: int = 0) -> list[dict[str, Any]]:
        """The phases of trajectory k as JSON-ready ``{"t": start, "kind": kind}`` objects.

        Parameters
        ----------
        k : int
            The trajectory.

        Returns
        -------
        list of dict
        """
        return [{"t": float(t), "kind": kd} for t, kd in self.phases[k]]


def simulate_switched(design: SwitchedKalmanDesign, z0: Any, zhat0: Any, t_final: float = 50.0, *,
                      steps_per_window: int = 200, sample_every: int = 0, tol_z: float = 0.05,
                      tol_e: float = 0.05, box: float = 1e6, max_switches: int = 1000) -> SwitchedResult:
    """Integrate N trajectories of the switched Kalman-like design from (z0[k], zhat0[k]).

    Parameters
    ----------
    design : SwitchedKalmanDesign
        The design (problem, observer, λ, monitor, switching parameters).
    z0, zhat0 : (N, n) or (n,) array_like
        Plant and observer initial states (S(0) is the observer's).
    t_final : float
        Horizon T > 0.
    steps_per_window : int
        m: the RK4 step is h = ΔT/m.
    sample_every : int
        Record the samples every this many steps (0: none).
    tol_z, tol_e : float
        The convergence neighbourhood |z| ≤ tol_z, |ẑ − z| ≤ tol_e.
    box : float
        Stop (``left_box``) when |z| or |ε| exceeds it.
    max_switches : int
        Phase starts recorded per trajectory (the count goes on beyond).

    Returns
    -------
    SwitchedResult

    Raises
    ------
    ValueError
        If an argument is out of range or of the wrong shape.
    """
    if not isinstance(design, SwitchedKalmanDesign):
        raise ValueError(f"design must be a SwitchedKalmanDesign; got {type(design).__name__}")
    sysm = design.problem.system
    n = sysm.n

    def _arr(v: Any, name: str) -> np.ndarray:
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be numbers of shape (N, {n})") from exc
        a = a.reshape(1, -1) if a.ndim == 1 else a
        if a.ndim != 2 or a.shape[1] != n or a.shape[0] == 0:
            raise ValueError(f"{name} must have shape (N, {n}); got {np.shape(v)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} has non-finite entries")
        return a

    Z0, ZH0 = _arr(z0, "z0"), _arr(zhat0, "zhat0")
    if ZH0.shape[0] != Z0.shape[0]:
        raise ValueError(f"z0 and zhat0 must have the same number of rows; got {Z0.shape[0]} and "
                         f"{ZH0.shape[0]}")
    for nm, v in (("t_final", t_final), ("tol_z", tol_z), ("tol_e", tol_e), ("box", box)):
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                or not math.isfinite(float(v)) or float(v) <= 0:
            raise ValueError(f"{nm} must be a positive finite number; got {nm}={v!r}")
    for nm, v in (("steps_per_window", steps_per_window), ("max_switches", max_switches)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValueError(f"{nm} must be a positive integer; got {nm}={v!r}")
    if isinstance(sample_every, bool) or not isinstance(sample_every, int | np.integer) or sample_every < 0:
        raise ValueError(f"sample_every must be a non-negative integer; got {sample_every!r}")
    m = int(steps_per_window)
    h = design.monitor.window / m
    n_steps = int(math.ceil(float(t_final) / h - 1e-9))
    n_obs = max(1, int(math.ceil(design.t_obs / h - 1e-9)))
    n_stab = max(1, int(math.ceil(design.t_stab / h - 1e-9)))
    lo, hi = design.u_bounds
    N = Z0.shape[0]
    o_final = np.full((N, 2 * n), np.nan)
    o_info = np.full((N, 5), np.nan)
    o_switch = np.full((N, int(max_switches), 2), np.nan)
    n_samp = (n_steps // sample_every + 1) if sample_every else 1
    o_samples = np.full((N, n_samp, 5 + 2 * n + n * n), np.nan)
    run = _kernel()
    mats = [np.array(v, float) for v in (design.observer.S0, sysm.A, sysm.B, sysm.b, sysm.b_u, sysm.C,
                                         design.gain)]
    run(Z0, ZH0, *mats, design.u_offset, design.u_obs, lo, hi, design.observer.theta, design.monitor.gamma,
        design.g_min, h, m, n_steps, n_obs, n_stab, float(box), float(tol_z), float(tol_e), int(sample_every),
        o_final, o_info, o_switch, o_samples)
    code = o_info[:, 0].astype(int)
    t_in = o_info[:, 1]
    status = np.array(["converged" if (c == 0 and np.isfinite(ti)) else SWITCHED_STATUS[c if c else 0]
                       for c, ti in zip(code, t_in, strict=True)], dtype=object).astype(str)
    status = np.where((code == 2), "left_box", np.where(code == 3, "non_finite", status))
    n_sw = o_info[:, 4].astype(int)
    phases = []
    for k in range(N):
        rows = o_switch[k, : min(n_sw[k], int(max_switches))]
        phases.append([(float(t), PHASE_KINDS[int(kd)]) for t, kd in rows])
    samples = None
    if sample_every:
        S_ = o_samples
        samples = {
            "t": S_[0, :, 0].copy(),
            "z": S_[:, :, 1 : 1 + n].copy(),
            "zhat": S_[:, :, 1 + n : 1 + 2 * n].copy(),
            "S": S_[:, :, 1 + 2 * n : 1 + 2 * n + n * n].reshape(N, n_samp, n, n).copy(),
            "lambda_G": S_[:, :, 1 + 2 * n + n * n].copy(),
            "lambda_S": S_[:, :, 2 + 2 * n + n * n].copy(),
            "u": S_[:, :, 3 + 2 * n + n * n].copy(),
            "phase": S_[:, :, 4 + 2 * n + n * n].copy(),
        }
    return SwitchedResult(
        final_z=o_final[:, :n].copy(), final_zhat=o_final[:, n:].copy(), status=status,
        time_to_target=np.where(status == "converged", t_in, np.nan), min_lambda_S=o_info[:, 2].copy(),
        min_lambda_G=o_info[:, 3].copy(), n_switches=n_sw, phases=phases, h=h, t_final=n_steps * h,
        samples=samples,
    )
