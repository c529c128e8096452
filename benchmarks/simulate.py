"""Benchmark of the shared simulator (issue 4): throughput, accuracy, ratios to scipy and CasADi.

For the drone, the paper's C∞ law and α ∈ {0.5, 3, 30}, horizon T = 100:

* designkit: ``simulate_batch`` on N = 10⁴ initial states (z from (x̃, ỹ) uniform in [−10, 10]²,
  ẑ = z + N(0, 3²), seeded), default tolerances, trajectory-seconds of simulated time per wall
  second = N·T / wall time;
* accuracy: max abs final-state error (z, ẑ) on a reference subset against scipy DOP853 at
  rtol = atol = 1e-12 (pure-Python right-hand side of (7));
* scipy: a loop of ``solve_ivp(method="RK45")`` with the same pure-Python right-hand side, its
  tolerance tuned on the reference subset to the same ≤ 1e-6 accuracy (loosest of a ladder that
  passes), per-trajectory rate measured on that subset and extrapolated;
* CasADi: ``integrator('cvodes')`` of the same loop (SX, the law's CasADi view) mapped over a
  subset with ``map``, tolerance tuned the same way, measured in the same run;
* the single paper trajectory ((3, 5, π/4), ẑ₀ = (−7, 5, 4)) after warm-up, and the kernel compile
  (or cache load) time, reported separately.

Targets (issue 4): ≥ 1,000× the scipy loop and ≥ 30× CasADi for every α, at ≤ 1e-6 accuracy;
single trajectory < 2 ms.  Ratios are side by side in one run; on a shared machine absolute
figures move with the load (printed), ratios much less.

    python benchmarks/simulate.py [--n 10000] [--ref 12] [--casadi-n 200] [--alphas 0.5,3,30] [--repeat 3]

Every timing (designkit's batch, the tuned scipy loop, the tuned CasADi map) is the best of
``--repeat`` runs, the same number for all three, taken interleaved after the tolerances are
tuned, so that a burst of load from other jobs on a shared machine does not decide a ratio.

Accuracy study (how the default tolerance is chosen; no timing): the paper's state and M random
states per α (the issue's distribution, its own seed) against DOP853 at 1e-12, for a ladder of
designkit tolerances, with the worst and second-worst error and the steps per trajectory:

    python benchmarks/simulate.py --study 60 [--study-tols 3e-8,2e-8,1.5e-8,1e-8,5e-9]
        [--study-ref-cache /tmp/dkref]

Method sweep (how ``method="auto"`` chooses between DOP853 and DOPRI5): throughput of both on N
states over a ladder of α, with the frozen observer-error radius and auto's pick:

    python benchmarks/simulate.py --method-sweep 0.5,1,2,3,6,10,15,20,25,30,50
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from designkit.feedback import maillot_law
from designkit.observers import ClosedLoop
from designkit.problems import drone
from designkit.simulation import DEFAULT_ATOL, DEFAULT_RTOL, sample_initial_states, simulate, simulate_batch
from designkit.simulation.engine import AUTO_STIFF_RADIUS, choose_method, error_radius
from designkit.simulation.kernel import cache_dir, compile_kernel, n_threads
from designkit.simulation.spec import loop_spec

T = 100.0
LADDER = (1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11)


def python_law(law):
    ns: dict = {"math": math}
    exec(law.kernel_source, ns)  # noqa: S102 - the law's own scalar source, run as plain Python
    fn, p = ns["law_u"], np.array(law.kernel_params)
    return lambda x, y: fn(x, y, p)


def make_rhs(law):
    lu = python_law(law)

    def f(t, Y, al):
        z1, z2, z3, w1, w2, w3, _ = Y
        u = lu(w2, w3)
        q = w1 - z1
        return [2 * z2, 1 + u * z3, -u * z2, 2 * w2 - al * q, 1 + u * w3 - 2 * q, -u * w2, u]

    return f


def scipy_loop(f, z0, zh0, alpha, method, tol):
    out = np.empty((len(z0), 6))
    t0 = time.perf_counter()
    for k in range(len(z0)):
        s = solve_ivp(f, (0, T), np.concatenate([z0[k], zh0[k], [0.0]]), method=method, rtol=tol, atol=tol,
                      args=(alpha,))
        out[k] = s.y[:6, -1]
    return out, time.perf_counter() - t0


def casadi_map(law, z0, zh0, alpha, tol):
    import casadi as ca

    x = ca.SX.sym("x", 7)
    al = ca.SX.sym("al")
    u = law.casadi(x[4], x[5])
    q = x[3] - x[0]
    ode = ca.vertcat(2 * x[1], 1 + u * x[2], -u * x[1], 2 * x[4] - al * q, 1 + u * x[5] - 2 * q, -u * x[4], u)
    F = ca.integrator("F", "cvodes", {"x": x, "p": al, "ode": ode}, 0.0, T,
                      {"abstol": tol, "reltol": tol, "max_num_steps": 200000})
    M = len(z0)
    Fm = F.map(M)
    X0 = np.vstack([z0.T, zh0.T, np.zeros((1, M))])
    t0 = time.perf_counter()
    r = Fm(x0=X0, p=np.full((1, M), alpha))
    dt = time.perf_counter() - t0
    return np.array(r["xf"])[:6].T, dt


def tune(run, ref, label):
    """Loosest tolerance of the ladder whose max error on the reference subset is ≤ 1e-6."""
    last = None
    for tol in LADDER:
        out, dt = run(tol)
        err = float(np.max(np.abs(out - ref)))
        last = (tol, err, dt)
        if err <= 1e-6:
            return last
    print(f"  {label}: no tolerance of the ladder reached 1e-6 (best {last[1]:.2e})")
    return last


STUDY_TOLS = (3e-8, 2e-8, 1.5e-8, 1e-8, 5e-9)  # atol ladder at the default rtol


def paper_state() -> tuple[np.ndarray, np.ndarray]:
    """The paper's initial state (3, 5, π/4) in the moving frame, ẑ(0) = (−7, 5, 4)."""
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    xt, yt = c * 3 + s * 5, -s * 3 + c * 5
    return np.array([[xt * xt + yt * yt, xt, yt]]), np.array([[-7.0, 5.0, 4.0]])


def accuracy_study(P, law, f, alphas, n_states: int, seed: int, tols, ref_cache: str | None,
                   methods=("dop853", "dopri5")) -> None:
    """Max abs final-state error (z, ẑ) at T = 100 vs DOP853 1e-12 on the paper's state and
    ``n_states`` random ones per α (the issue's distribution), for a ladder of designkit absolute
    tolerances at the default rtol; the default must pass with a margin on this set, not only on
    the test's 8 states."""
    zp, zhp = paper_state()
    print(f"\naccuracy study: paper state + {n_states} random states per α (seed {seed}), T = 100, "
          "max abs final-state error of (z, ẑ) vs DOP853 rtol = atol = 1e-12")
    print(f"| α | method | atol (rtol = {DEFAULT_RTOL:g}) | max err | 2nd worst | median | worst row "
          "| steps/traj (acc + rej) |")
    print("|---|---|---|---|---|---|---|---|")
    for a in alphas:
        zr, zhr = sample_initial_states(P, n_states, seed=seed + int(round(10 * a)))
        z0, zh0 = np.vstack([zp, zr]), np.vstack([zhp, zhr])
        cache = None if ref_cache is None else f"{ref_cache}-a{a:g}-n{n_states}-s{seed}.npy"
        if cache is not None and os.path.exists(cache):
            ref = np.load(cache)
        else:
            ref = np.array([solve_ivp(f, (0, T), np.concatenate([z0[k], zh0[k], [0.0]]), method="DOP853",
                                      rtol=1e-12, atol=1e-12, args=(a,)).y[:6, -1] for k in range(len(z0))])
            if cache is not None:
                np.save(cache, ref)
        auto = simulate_batch(P, law, a, z0[:1], zh0[:1], 1.0, stop_on_target=False).options["method"]
        for m in methods:
            for tol in tols:
                r = simulate_batch(P, law, a, z0, zh0, T, stop_on_target=False, atol=tol, method=m)
                err = np.max(np.abs(np.hstack([r.final_z, r.final_zhat]) - ref), axis=1)
                srt = np.sort(err)[::-1]
                mark = " (default)" if tol == DEFAULT_ATOL[m] else ""
                mm = f"{m} (auto)" if m == auto else m
                print(f"| {a:g} | {mm} | {tol:g}{mark} | {srt[0]:.2e} | {srt[1]:.2e} | {np.median(err):.1e} "
                      f"| {int(err.argmax())} | {np.mean(r.n_accepted + r.n_rejected):.0f} |", flush=True)


def method_sweep(P, law, alphas, n: int, seed: int, repeat: int) -> None:
    """Throughput of DOP853 and DOPRI5 (each at the default tolerances) over α on N states, and
    the method ``method="auto"`` picks: how ``AUTO_STIFF_RADIUS`` is chosen."""

    z0, zh0 = sample_initial_states(P, n, seed=seed)
    spec = loop_spec(ClosedLoop.paper(P, law, 1.0))  # α is data: one kernel for every α
    print(f"\nmethod sweep: N = {n}, T = 100, best of {repeat}; auto = DOP853 iff the frozen error "
          f"radius ≤ {AUTO_STIFF_RADIUS:g}")
    print("| α | error radius | DOP853 traj-s/s (steps, stiff) | DOPRI5 traj-s/s (steps, stiff) "
          "| DOP853 ÷ DOPRI5 | auto | auto is the faster |")
    print("|---|---|---|---|---|---|---|")
    for a in alphas:
        rho = error_radius(spec, np.array([a]))
        out = {}
        for m in ("dop853", "dopri5"):
            simulate_batch(P, law, a, z0[:64], zh0[:64], T, stop_on_target=False, method=m)
            best = math.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                r = simulate_batch(P, law, a, z0, zh0, T, stop_on_target=False, method=m)
                best = min(best, time.perf_counter() - t0)
            out[m] = (n * T / best, np.mean(r.n_accepted + r.n_rejected), np.mean(r.n_stiff))
        auto = choose_method(spec, np.array([a]))
        q = out["dop853"][0] / out["dopri5"][0]
        faster = "dop853" if q >= 1 else "dopri5"
        cells = " | ".join(f"{v[0]:.3g} ({v[1]:.0f}, {v[2]:.0f})" for v in out.values())
        print(f"| {a:g} | {rho:.1f} | {cells} | {q:.2f} | {auto} | {'yes' if auto == faster else 'NO'} |",
              flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description="designkit simulator benchmark (issue 4)")
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--ref", type=int, default=12, help="reference subset size per α (DOP853 1e-12)")
    ap.add_argument("--casadi-n", type=int, default=200, help="trajectories for the CasADi timing")
    ap.add_argument("--alphas", default="0.5,3,30")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--repeat", type=int, default=3,
                    help="best of R timings for designkit, scipy and CasADi alike (load on a shared machine)")
    ap.add_argument("--study", type=int, default=0, metavar="M",
                    help="run only the accuracy study on the paper's state + M random states per α")
    ap.add_argument("--study-tols", default=",".join(f"{t:g}" for t in STUDY_TOLS))
    ap.add_argument("--study-ref-cache", default=None, help="path prefix to cache the DOP853 references")
    ap.add_argument("--method-sweep", default=None, metavar="ALPHAS",
                    help="only compare DOP853 and DOPRI5 throughput over these α (comma-separated)")
    args = ap.parse_args()
    alphas = [float(a) for a in args.alphas.split(",")]
    P = drone(1.0)
    law = maillot_law(P)
    f = make_rhs(law)
    print(f"machine: {os.cpu_count()} CPUs, designkit threads {n_threads()}, load average "
          f"{os.getloadavg()[0]:.2f} (shared with other jobs: absolute figures are noisy, ratios less)")
    if args.method_sweep:
        method_sweep(P, law, [float(a) for a in args.method_sweep.split(",")], args.n, args.seed, args.repeat)
        return
    if args.study:
        tols = [float(t) for t in args.study_tols.split(",")]
        accuracy_study(P, law, f, alphas, args.study, args.seed + 1, tols, args.study_ref_cache)
        return

    # -- compile / cache
    spec = loop_spec(ClosedLoop.paper(P, law, 1.0))  # α is data: one kernel for every α
    t_c = compile_kernel(spec)
    print(f"kernel ready in {t_c:.2f} s (compile on a cold cache, load on a warm one; cache: {cache_dir()})")

    # -- single paper trajectory
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    xt, yt = c * 3 + s * 5, -s * 3 + c * 5
    zp = np.array([[xt * xt + yt * yt, xt, yt]])
    zhp = np.array([[-7.0, 5.0, 4.0]])
    singles = {}
    for a in (30.0, 0.5):
        simulate_batch(P, law, a, zp, zhp, T, stop_on_target=False)
        def one_batch(a=a):
            return simulate_batch(P, law, a, zp, zhp, T, stop_on_target=False)

        def one_traj(a=a):
            return simulate(P, law, a, x0=(3, 5, math.pi / 4), zhat0=(-7, 5, 4), t_final=T)

        tb = min(_timeit(one_batch) for _ in range(5))
        ts = min(_timeit(one_traj) for _ in range(5))
        singles[a] = (tb, ts)
        print(f"single paper trajectory α = {a:g}, T = 100: simulate_batch {tb * 1e3:.2f} ms, "
              f"simulate (2001 dense samples, both frames) {ts * 1e3:.2f} ms")

    z0, zh0 = sample_initial_states(P, args.n, seed=args.seed)
    rows = []
    for a in alphas:
        print(f"\nα = {a:g}")
        ref_idx = np.arange(args.ref)
        t0 = time.perf_counter()
        ref = np.array([solve_ivp(f, (0, T), np.concatenate([z0[k], zh0[k], [0.0]]), method="DOP853",
                                  rtol=1e-12, atol=1e-12, args=(a,)).y[:6, -1] for k in ref_idx])
        print(f"  reference DOP853 1e-12 on {args.ref} states: {time.perf_counter() - t0:.1f} s")
        # designkit: full batch, then accuracy on the reference subset (same engine and options)
        zr, zhr = z0[ref_idx], zh0[ref_idx]

        def run_d(tol, a=a, zr=zr, zhr=zhr):
            t0 = time.perf_counter()
            r = simulate_batch(P, law, a, zr, zhr, T, stop_on_target=False, rtol=tol, atol=tol)
            return np.hstack([r.final_z, r.final_zhat]), time.perf_counter() - t0

        def run_s(tol, a=a, zr=zr, zhr=zhr):
            return scipy_loop(f, zr, zhr, a, "RK45", tol)

        def run_c(tol, a=a, zr=zr, zhr=zhr):
            return casadi_map(law, zr, zhr, a, tol)

        # tolerances first: designkit tuned like the peers, scipy RK45, CasADi (loosest ladder
        # tolerance passing ≤ 1e-6 on the subset)
        tol_d, err_d, _ = tune(run_d, ref, "designkit")
        tol_s, err_s, dt_s = tune(run_s, ref, "scipy RK45")
        tol_c, err_c, _ = tune(run_c, ref, "CasADi")
        mc = args.casadi_n
        # then the timings, interleaved (designkit as shipped, designkit tuned, scipy, CasADi, and
        # again, R times) so that every engine sees the same spells of load; best of R for each
        t_dk = t_dt = dt_c = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = simulate_batch(P, law, a, z0, zh0, T, stop_on_target=False)
            t_dk = min(t_dk, time.perf_counter() - t0)
            t0 = time.perf_counter()
            simulate_batch(P, law, a, z0, zh0, T, stop_on_target=False, rtol=tol_d, atol=tol_d)
            t_dt = min(t_dt, time.perf_counter() - t0)
            dt_s = min(dt_s, run_s(tol_s)[1])
            dt_c = min(dt_c, casadi_map(law, z0[:mc], zh0[:mc], a, tol_c)[1])
        thr_dk, thr_dt = args.n * T / t_dk, args.n * T / t_dt
        thr_s, thr_c = args.ref * T / dt_s, mc * T / dt_c
        err_dk = float(np.max(np.abs(np.hstack([res.final_z, res.final_zhat])[ref_idx] - ref)))
        steps = float(np.mean(res.n_accepted + res.n_rejected))
        print(f"  designkit ({res.options['method']}, atol {res.options['atol']:g}): {t_dk:.2f} s for "
              f"N = {args.n} → {thr_dk:.3g} traj-s/s; max err {err_dk:.2e}; "
              f"{steps:.0f} steps/traj; statuses {res.counts()}; stiff-flagged steps/traj "
              f"{np.mean(res.n_stiff):.1f}")
        print(f"  designkit tuned like the peers: rtol = atol = {tol_d:g}, max err {err_d:.2e}, "
              f"{thr_dt:.3g} traj-s/s")
        print(f"  scipy RK45 loop: rtol = atol = {tol_s:g}, max err {err_s:.2e}, {thr_s:.3g} traj-s/s "
              f"(measured on {args.ref}, extrapolated)")
        print(f"  CasADi cvodes + map: rtol = atol = {tol_c:g}, max err {err_c:.2e}, {thr_c:.3g} traj-s/s "
              f"(measured on {mc})")
        rows.append((a, thr_dk, err_dk, thr_s, tol_s, thr_c, tol_c, thr_dt, tol_d))

    print("\n| α | designkit traj-s/s (default tol) | max err | scipy RK45 traj-s/s (tol) | × scipy "
          "| CasADi cvodes traj-s/s (tol) | × CasADi | ≥1000× scipy | ≥30× CasADi | ≤1e-6 "
          "| designkit tuned like peers (tol): × scipy, × CasADi |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    ok_all = True
    for a, thr_dk, err_dk, thr_s, tol_s, thr_c, tol_c, thr_dt, tol_d in rows:
        rs, rc = thr_dk / thr_s, thr_dk / thr_c
        p1, p2, p3 = rs >= 1000, rc >= 30, err_dk <= 1e-6
        ok_all &= p1 and p2 and p3
        verdict = " | ".join("PASS" if ok else "FAIL" for ok in (p1, p2, p3))
        print(f"| {a:g} | {thr_dk:.3g} | {err_dk:.1e} | {thr_s:.3g} ({tol_s:g}) | {rs:,.0f} "
              f"| {thr_c:.3g} ({tol_c:g}) | {rc:.1f} | {verdict} "
              f"| ({tol_d:g}) {thr_dt / thr_s:,.0f}×, {thr_dt / thr_c:.1f}× |")
    print("targets are judged on the default-tolerance row (the engine as shipped).")
    single_ok = all(tb < 2e-3 for tb, _ in singles.values())
    print(f"single trajectory < 2 ms: {'PASS' if single_ok else 'FAIL'} "
          f"({', '.join(f'α={a:g}: {tb * 1e3:.2f} ms' for a, (tb, _) in singles.items())})")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    print("all targets:", "PASS" if ok_all and single_ok else "FAIL")


def _timeit(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
