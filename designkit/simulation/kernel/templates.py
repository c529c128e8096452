"""The fixed parts of the generated numba module: the work-array layout and the source templates.

The generated module (:func:`designkit.simulation.kernel.codegen.kernel_source_for`) is these templates
plus the parts that depend on the loop: the vector field of (7) with A, B, b, C as literals, the law
and the monitor, the stage sums of the pair, and its step-size controller.  The templates read the
layout constants (``R_*`` rows of the per-lane state table, ``O_*`` columns of the output table,
``LANES``, ``NS``, ``OY``, …) that the generator writes at the top of the module.

* :data:`HELPERS` — ``_poly16``, ``_vexp``, ``_vtanh`` (vectorizable exp and tanh; accuracy in
  the package docstring) and the noise ``_mix``/``_gauss`` of :mod:`designkit.simulation.noise`;
* :data:`HINIT` — Hairer's starting step for one lane;
* :data:`DENSE` — each pair's continuous extension (DOPRI5: Shampine's 4th order; DOP853: 7th order
  with three extra stages), emitted only into that pair's module;
* :data:`RUN_TEMPLATE` — refill, events, dense samples, the root of the target event and the
  chunk driver ``run_chunk``, formatted with the generated stage, controller and copy loops.
"""

from __future__ import annotations

from designkit.simulation.noise import NUMBA_SOURCE as _NOISE_SOURCE

__all__ = ["LANES", "FASTMATH", "ROWS", "OUT", "HELPERS", "HINIT", "DENSE", "RUN_TEMPLATE"]

#: trajectories per lane block (the innermost loops run over lanes; 16 and 64 measured no gain).
LANES = 32
#: numba fastmath flags: only contraction (FMA); no reassociation, so results are reproducible.
FASTMATH = "{'contract'}"

# rows of the per-lane state table st (NV, L)
ROWS = [
    "T",
    "H",
    "TB",
    "AL",
    "ACT",
    "FOB",
    "LREJ",
    "NACC",
    "NREJ",
    "NSTIFF",
    "NSIGN",
    "SLAST",
    "MAXEPS",
    "MAXMON",
    "TTT",
    "TRAJ",
    "NIDX",
    "NEXTJ",
    "TNEXT",
    "OK",
    "FLAG",
    "TOLD",
    "HOLD",
    "REFRESH",
    "ACC",
    "STN",
    "STD",
    "ACC3",
]
# columns of the per-trajectory float output table
OUT = ["T_END", "STATUS", "TTT", "MAXEPS", "MAXMON", "NACC", "NREJ", "NSTIFF", "NSIGN"]

_MATH_HELPERS = """
@njit(inline="always", cache=True, fastmath=FM)
def _poly16(y):
    return 1.0 + y * (1.0 + y * (C2 + y * (C3 + y * (C4 + y * (C5 + y * (C6 + y * (C7 + y * (C8
        + y * (C9 + y * (C10 + y * (C11 + y * (C12 + y * (C13 + y * (C14 + y * (C15 + y * C16)))))))))))))))


@njit(inline="always", cache=True, fastmath=FM)
def _vexp(x):
    x = min(max(x, -708.0), 709.0)
    r = _poly16(x * 0.0009765625)
    for _ in range(10):
        r = r * r
    return r


@njit(inline="always", cache=True, fastmath=FM)
def _vtanh(x):
    x = min(max(x, -20.0), 20.0)
    e = _poly16(x * 0.03125)
    for _ in range(6):
        e = e * e
    return (e - 1.0) / (e + 1.0)

"""

#: numba source of the math helpers and the noise generator, inlined into every kernel module.
HELPERS = _MATH_HELPERS + _NOISE_SOURCE


# Hairer's starting step (HNW I, II.4; numpy_path.initial_steps is the same algorithm), for lane l
# once its state, α and noise are loaded: two scalar evaluations of the field
HINIT = """
@njit(cache=True, error_model='numpy')
def _hinit(W, l, lp, kp, rtol, atol, tf):
    y0 = np.empty(NS)
    f0 = np.empty(NS)
    f1 = np.empty(NS)
    for i in range(NS):
        y0[i] = W[OY + i * LANES + l]
    _rhs1(W, l, y0, f0, lp, kp)
    d0 = 0.0
    d1 = 0.0
    for i in range(NC_):
        sk = atol + rtol * abs(y0[i])
        d0 += (y0[i] / sk) * (y0[i] / sk)
        d1 += (f0[i] / sk) * (f0[i] / sk)
    d0 = math.sqrt(d0 / NC_)
    d1 = math.sqrt(d1 / NC_)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for i in range(NS):
        f1[i] = y0[i] + h0 * f0[i]
    y1 = f1.copy()
    _rhs1(W, l, y1, f1, lp, kp)
    d2 = 0.0
    for i in range(NC_):
        sk = atol + rtol * abs(y0[i])
        d2 += ((f1[i] - f0[i]) / sk) * ((f1[i] - f0[i]) / sk)
    d2 = math.sqrt(d2 / NC_) / h0
    m = max(d1, d2)
    h1 = max(1e-6, 1e-3 * h0) if m <= 1e-15 else (0.01 / m) ** (1.0 / ORD_)
    h = min(min(100.0 * h0, h1), tf)
    if not (h > 0.0 and h < math.inf):
        h = min(1e-3, tf)
    return h
"""

DENSE = {
    # Shampine's 4th-order extension of DOPRI5 in the power basis:
    # y(θ) = y₀ + Σ_r F_r θ^{r+1},  F_r = h Σ_j P_{j,r} k_j
    "dopri5": """
NF = 4


@njit(cache=True, error_model='numpy')
def _dense_prep(W, l, lp, kp, F):
    hold = W[R_HOLD + l]
    for i in range(NS):
        for r in range(4):
            acc = 0.0
            for jj in range(7):
                acc += PT[jj, r] * W[OKS[jj] + i * LANES + l]
            F[r, i] = hold * acc


@njit(cache=True, error_model='numpy')
def _dense_eval(W, l, F, th, yb):
    for i in range(NS):
        yb[i] = W[OY + i * LANES + l] + th * (F[0, i] + th * (F[1, i] + th * (F[2, i] + th * F[3, i])))
""",
    # dop853.f's 7th-order extension: three more stages k14..k16 (scalar, this lane only), then
    # F0 = Δy, F1 = h k1 − Δy, F2 = 2Δy − h(k13 + k1), F3..6 = h D k; y_new is rebuilt from the
    # stages (rows OS may already hold an event state)
    "dop853": """
NF = 7


@njit(cache=True, error_model='numpy')
def _dense_prep(W, l, lp, kp, F):
    hold = W[R_HOLD + l]
    K = np.empty((16, NS))
    for jj in range(13):
        for i in range(NS):
            K[jj, i] = W[OKS[jj] + i * LANES + l]
    yin = np.empty(NS)
    for st in range(13, 16):
        for i in range(NS):
            acc = 0.0
            for jj in range(st):
                acc += AX[st, jj] * K[jj, i]
            yin[i] = W[OY + i * LANES + l] + hold * acc
        _rhs1(W, l, yin, K[st], lp, kp)
    for i in range(NS):
        acc = 0.0
        for jj in range(12):
            acc += AX[12, jj] * K[jj, i]
        dy = hold * acc
        F[0, i] = dy
        F[1, i] = hold * K[0, i] - dy
        F[2, i] = 2.0 * dy - hold * (K[12, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for jj in range(16):
                acc += DX[r, jj] * K[jj, i]
            F[3 + r, i] = hold * acc


@njit(cache=True, error_model='numpy')
def _dense_eval(W, l, F, th, yb):
    for i in range(NS):
        acc = 0.0
        for r in range(6, -1, -1):
            acc = (acc + F[r, i]) * (th if (6 - r) % 2 == 0 else 1.0 - th)
        yb[i] = W[OY + i * LANES + l] + acc
""",
}

RUN_TEMPLATE = """
@njit(cache=True, error_model='numpy')
def _finish(l, code, W, o_f, o_y):
    k = int(W[R_TRAJ + l])
    for i in range(NS):
        o_y[k, i] = W[OY + i * LANES + l]
    o_f[k, O_T_END] = W[R_T + l]
    o_f[k, O_STATUS] = code
    o_f[k, O_TTT] = W[R_TTT + l]
    o_f[k, O_MAXEPS] = W[R_MAXEPS + l]
    o_f[k, O_MAXMON] = W[R_MAXMON + l]
    o_f[k, O_NACC] = W[R_NACC + l]
    o_f[k, O_NREJ] = W[R_NREJ + l]
    o_f[k, O_NSTIFF] = W[R_NSTIFF + l]
    o_f[k, O_NSIGN] = W[R_NSIGN + l]
    W[R_ACT + l] = 0.0
    W[R_H + l] = 0.0
    W[R_TNEXT + l] = math.inf


@njit(cache=True, error_model='numpy')
def _load(l, k, W, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples, o_samples, o_f, o_y):
    tf = cf[0]
    sigma = cf[12]
    noise_dt = cf[13]
    for i in range(NS):
        W[OY + i * LANES + l] = Y0[k, i]
    W[R_T + l] = 0.0
    W[R_AL + l] = alpha[k]
    W[R_ACT + l] = 1.0
    W[R_FOB + l] = {fob!r}
    W[R_LREJ + l] = 0.0
    W[R_NACC + l] = 0.0
    W[R_NREJ + l] = 0.0
    W[R_NSTIFF + l] = 0.0
    W[R_NSIGN + l] = 0.0
    W[R_TRAJ + l] = k
    W[R_NIDX + l] = 0.0
    for c in range(NP):
        W[ONZ + c * LANES + l] = bias[c] + (sigma * _gauss(seed, k, 0, c) if sigma > 0.0 else 0.0)
    W[R_TB + l] = min(tf, noise_dt) if sigma > 0.0 else tf
    # the starting step: the user's h0, or Hairer's algorithm (cf[3] = 0; needs α and the noise)
    W[R_H + l] = min(cf[3], tf) if cf[3] > 0.0 else _hinit(W, l, lp, kp, cf[1], cf[2], tf)
    if W[R_TB + l] < W[R_H + l]:
        W[R_H + l] = W[R_TB + l]
    u0 = law_u({yl0}, {yl1}, lp{law_s})
    W[R_SLAST + l] = 1.0 if u0 > 0.0 else (-1.0 if u0 < 0.0 else 0.0)
    tgx = cf[7]
    tgy = cf[8]
{load_metrics}
    W[R_MAXEPS + l] = epsn
    W[R_MAXMON + l] = {mon_call}
    inside = dist <= cf[9] and epsn <= cf[10]
    W[R_TTT + l] = 0.0 if inside else math.nan
    j = 0
    if do_samples:
        while j < t_eval.shape[0] and t_eval[j] <= 0.0:
            for i in range(NS):
                o_samples[k, j, i] = Y0[k, i]
            j += 1
    W[R_NEXTJ + l] = j
    W[R_TNEXT + l] = t_eval[j] if (do_samples and j < t_eval.shape[0]) else math.inf
    W[R_REFRESH + l] = 1.0
    if am > cf[6]:
        _finish(l, 3.0, W, o_f, o_y)
        return False
    if inside and cf[11] > 0.0:
        _finish(l, 2.0, W, o_f, o_y)
        return False
    return True


@njit(cache=True, error_model='numpy')
def _dense(W, l, lp, kp, t_eval, o_samples):
    k = int(W[R_TRAJ + l])
    j = int(W[R_NEXTJ + l])
    told = W[R_TOLD + l]
    hold = W[R_HOLD + l]
    tnew = W[R_T + l]
    M = t_eval.shape[0]
    F = np.empty((NF, NS))
    yb = np.empty(NS)
    _dense_prep(W, l, lp, kp, F)
    while j < M and t_eval[j] <= tnew:
        _dense_eval(W, l, F, (t_eval[j] - told) / hold, yb)
        for i in range(NS):
            o_samples[k, j, i] = yb[i]
        j += 1
    W[R_NEXTJ + l] = j
    W[R_TNEXT + l] = t_eval[j] if j < M else math.inf


@njit(cache=True, error_model='numpy')
def _gevent(W, l, F, th, tgx, tgy, tgt_tol, eps_tol, yb):
    # event function at t_old + th*h on the dense output (state into yb):
    # max(|(zh_i, zh_j) - target| - tol_z, |eps| - tol_eps), inside where <= 0
    _dense_eval(W, l, F, th, yb)
    e2 = 0.0
    if COUPLED:
        for i in range(NN):
            d = yb[NN + i] - yb[i]
            e2 += d * d
    d0 = yb[LI0] - tgx
    d1 = yb[LI1] - tgy
    return max(math.sqrt(d0 * d0 + d1 * d1) - tgt_tol, math.sqrt(e2) - eps_tol)


@njit(cache=True, error_model='numpy')
def _locate(W, l, lp, kp, tgx, tgy, tgt_tol, eps_tol, stop):
    # entry time into the target neighbourhood inside the accepted step [t_old, t_old + h]
    # (rows OY, OK1..OK7 still hold y0 and the stages): g > 0 at th = 0, g <= 0 at th = 1; the
    # first sign change among th = i/8 is bracketed and refined by Illinois regula falsi to
    # |d th| <= 1e-13; the returned th is on the inside (g <= 0).  With stop, the new state and
    # time become the dense-output state at the event.
    yb = np.empty(NS)
    F = np.empty((NF, NS))
    _dense_prep(W, l, lp, kp, F)
    a = 0.0
    ga = 1.0
    b = 1.0
    gb = -1.0
    for i in range(1, 9):
        th = i / 8.0
        gi = _gevent(W, l, F, th, tgx, tgy, tgt_tol, eps_tol, yb)
        if gi <= 0.0:
            b = th
            gb = gi
            break
        a = th
        ga = gi
    if a == 0.0:
        ga = _gevent(W, l, F, 0.0, tgx, tgy, tgt_tol, eps_tol, yb)
    ga = max(ga, 1e-300)
    side = 0
    for _ in range(60):
        if b - a <= 1e-13:
            break
        c = b - gb * (b - a) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        gc = _gevent(W, l, F, c, tgx, tgy, tgt_tol, eps_tol, yb)
        if gc <= 0.0:
            b = c
            gb = gc
            if side == -1:
                ga *= 0.5
            side = -1
            if gc == 0.0:
                break
        else:
            a = c
            ga = gc
            if side == 1:
                gb *= 0.5
            side = 1
    W[R_TTT + l] = W[R_TOLD + l] + b * W[R_HOLD + l]
    if stop:
        _gevent(W, l, F, b, tgx, tgy, tgt_tol, eps_tol, yb)
        for i in range(NS):
            W[OS + i * LANES + l] = yb[i]
        W[R_T + l] = W[R_TTT + l]


@njit(cache=True, error_model='numpy', fastmath=FM)
def _refresh(W, lp, kp, nl):
    for i in range(NS):
        for l in range(nl):
            W[OS + i * LANES + l] = W[OY + i * LANES + l]
    _rhs(W, lp, kp, nl)
    for i in range(NS):
        for l in range(nl):
            r = W[R_REFRESH + l] > 0.0
            W[OK1 + i * LANES + l] = W[OKT + i * LANES + l] if r else W[OK1 + i * LANES + l]
    for l in range(nl):
        W[R_REFRESH + l] = 0.0


@njit(nogil=True, cache=True, error_model='numpy', fastmath=FM)
def run_chunk(start, end, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples,
              o_f, o_y, o_samples):
    tf = cf[0]
    rtol = cf[1]
    atol = cf[2]
    hmin = cf[4]
    max_steps = cf[5]
    box = cf[6]
    tgx = cf[7]
    tgy = cf[8]
    tgt_tol = cf[9]
    eps_tol = cf[10]
    stop = cf[11] > 0.0
    sigma = cf[12]
    noise_dt = cf[13]
    if end <= start:
        return
    nl = min(LANES, end - start)
    W = np.zeros(NW)
    for l in range(LANES):
        W[R_TNEXT + l] = math.inf
    nxt = start
    for l in range(nl):
        while nxt < end:
            kk = nxt
            nxt += 1
            if _load(l, kk, W, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples,
                     o_samples, o_f, o_y):
                break
    nact = 0
    for l in range(nl):
        if W[R_ACT + l] > 0.0:
            nact += 1
    _refresh(W, lp, kp, nl)
    while nact > 0:
{stage_code}
{ctrl_code}
        anyflag = False
        for l in range(nl):
            if W[R_FLAG + l] != 0.0:
                anyflag = True
        if anyflag:
            for l in range(nl):
                if int(W[R_FLAG + l]) & 256:
                    _locate(W, l, lp, kp, tgx, tgy, tgt_tol, eps_tol, stop and not (int(W[R_FLAG + l]) & 4))
        if anyflag and do_samples:
            for l in range(nl):
                if W[R_OK + l] > 0.0 and W[R_TNEXT + l] <= W[R_T + l]:
                    _dense(W, l, lp, kp, t_eval, o_samples)
{copy_code}
        if anyflag:
            anyref = False
            for l in range(nl):
                fl = int(W[R_FLAG + l])
                if (fl & ~(128 | 256)) == 0:
                    continue
                code = 0.0
                if fl & 1:
                    code = 4.0
                elif fl & 2:
                    code = 6.0
                elif fl & 4:
                    code = 3.0
                elif fl & 8:
                    code = 2.0
                elif fl & 16:
                    code = 1.0 if W[R_TTT + l] != W[R_TTT + l] else 2.0
                elif fl & 32:
                    code = 5.0
                elif fl & 64:
                    nid = W[R_NIDX + l] + 1.0
                    W[R_NIDX + l] = nid
                    kk = int(W[R_TRAJ + l])
                    for cc in range(NP):
                        W[ONZ + cc * LANES + l] = bias[cc] + sigma * _gauss(seed, kk, int(nid), cc)
                    W[R_TB + l] = min(tf, (nid + 1.0) * noise_dt)
                    W[R_H + l] = min(W[R_H + l], W[R_TB + l] - W[R_T + l])
                    W[R_REFRESH + l] = 1.0
                    anyref = True
                if code != 0.0:
                    _finish(l, code, W, o_f, o_y)
                    nact -= 1
                    while nxt < end:
                        kk = nxt
                        nxt += 1
                        if _load(l, kk, W, Y0, alpha, cf, bias, seed, lp, kp, mp, t_eval, do_samples,
                                 o_samples, o_f, o_y):
                            nact += 1
                            anyref = True
                            break
            if anyref:
                _refresh(W, lp, kp, nl)
"""
