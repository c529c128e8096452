"""Benchmark of ``designkit sweep`` on Dask distributed (issue 16): throughput of the same study
through the single-process engine and through Dask with 1 and 2 workers, and the per-task overhead.

The study: the drone, the recommended law, an α × ψ grid (``--alphas`` values of α in
[0.5, 20] × ψ ∈ {0.5, 1, 2, 4}) × ``--samples`` initial states (the disk set of radius 5),
T = ``--horizon``, DOP853 fixed (every variant integrates the same trajectories with the same
method), blocks of one α and two ψ (2 × ``samples`` trajectories, one simulator call; ≈ 0.26 s at
the default size on an idle core: big enough that a block's fixed costs — its simulator call, its
eight chunk files — stay near 1 %, small enough that the last tasks leave little idle time; the
sweep groups blocks into tasks of ≈ 0.5 s).  The default, 48 × 4 × 4096 = 786 432 trajectories at
T = 60, is ≈ 25 s of 1-thread engine time (CPU) on the project's 2-core machine.

What is compared, like with like (one compute thread everywhere):

(a) **engine, 1 thread**: the study's initial states, then one ``simulate_batch`` call over all
    its trajectories (α per trajectory), in this process, ``DESIGNKIT_SIM_THREADS=1``;
(b) **Dask, 1 worker × 1 thread**: ``designkit.analysis.sweep`` on a ``LocalCluster`` with one
    single-threaded worker process (started once, passed as ``scheduler=``), the worker writing
    its blocks into a fresh Zarr store; the time is the sweep's run time (first submission → last
    block on disk), without the cluster's start and the workers' kernel load (printed separately);
(c) **Dask, 2 workers × 1 thread**: the same with two worker processes;
(d) for the ceiling of the machine: **2 engine processes**, each (a) on half of the study at the
    same time (no Dask at all): what two cores give two independent 1-thread computations here.

Derived: speed-up (c)/(a) = throughput(c) / throughput(a) (target ≥ 1.7 on 2 cores); overhead
(a)→(b) = time(b) / time(a) − 1 (target ≤ 5 %); per-task overhead = (time(b) − Σ worker block
time) / tasks of (b), and the round trip of a no-op task; the ceiling (d)/(a).  Every sweep's
values are checked equal to the engine's (same seeds, same trajectories).

Each variant is repeated ``--repeat`` times, interleaved (a, b, c, d, a, b, …) so that load from
other jobs hits every variant alike; the best repeat is kept.  With every figure the script prints
the load average and the *foreign CPU*: CPU seconds used on the machine during the measurement by
processes other than this benchmark and its workers (from ``/proc/stat`` minus the benchmark's own
processes), per wall second — 0.00 on an idle machine, up to 2.00 when other jobs fill both cores.
A figure taken with foreign CPU well above 0 is not a measurement of this code.

    python benchmarks/sweep.py [--alphas 48] [--samples 4096] [--horizon 60] [--repeat 3]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import logging
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

for _v in ("DESIGNKIT_SIM_THREADS", "NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
           "MKL_NUM_THREADS"):
    os.environ[_v] = "1"  # before numpy / numba load: one compute thread in this process

import numpy as np  # noqa: E402
import psutil  # noqa: E402
from distributed import Client  # noqa: E402

from designkit.analysis.sweep import local_cluster, sweep  # noqa: E402
from designkit.analysis.sweep_study import (  # noqa: E402
    _loop_parts,
    initial_states,
    study_from_dict,
    warm_up,
)
from designkit.simulation import simulate_batch  # noqa: E402


def make_study(n_alpha: int, samples: int, horizon: float = 60.0):
    """The benchmark's study (module docstring)."""
    alphas = [float(a) for a in np.round(np.geomspace(0.5, 20.0, n_alpha), 6)]
    return study_from_dict({
        "study": {"name": "bench", "t_final": float(horizon), "method": "dop853"},
        "axes": {"alpha": alphas, "psi": [0.5, 1.0, 2.0, 4.0]},
        "initial_states": [{"name": "disk", "samples": samples, "radius": 5.0, "seed": 16}],
        "record": {"variables": ["status", "time_to_target", "max_eps", "t_end", "final_z", "final_zhat"]},
        "run": {"chunks": {"alpha": 1, "psi": 2}},
    })


def engine_inputs(study, part: int = 0, parts: int = 1):
    """(problem, law, z0, ẑ0, α) of the study's trajectories in grid order (α-major), or of the
    ``part``-th of ``parts`` contiguous slices of the α axis."""
    v = study.value_at((0, 0))
    prob, law = _loop_parts(study, v)
    alphas = study.axes["alpha"]
    lo, hi = (part * len(alphas)) // parts, ((part + 1) * len(alphas)) // parts
    Z, ZH, A = [], [], []
    for a in alphas[lo:hi]:
        for psi in study.axes["psi"]:
            z0, zh0 = initial_states(study, prob, dict(v, alpha=a, psi=psi))
            Z.append(z0)
            ZH.append(zh0)
            A.append(np.full(len(z0), a))
    return prob, law, np.concatenate(Z), np.concatenate(ZH), np.concatenate(A)


def run_engine(study, part: int = 0, parts: int = 1):
    """(a): the initial states and one simulate_batch call, timed together; (seconds, result)."""
    t0 = time.perf_counter()
    prob, law, z0, zh0, a = engine_inputs(study, part, parts)
    res = simulate_batch(prob, law, a, z0, zh0, study.base["t_final"], method="dop853")
    return time.perf_counter() - t0, res


# -- (d): two engine processes ---------------------------------------------------------------
_D_STUDY: list[Any] = []


def _d_init(n_alpha: int, samples: int, horizon: float) -> None:
    st = make_study(n_alpha, samples, horizon)
    warm_up(st)
    _D_STUDY.append(st)


def _d_run(part: int, t_go: float) -> float:
    while time.time() < t_go:  # both processes start together
        time.sleep(0.001)
    return run_engine(_D_STUDY[0], part, 2)[0]


# -- accounting -----------------------------------------------------------------------------
def _busy_jiffies() -> float:
    with open("/proc/stat") as f:
        vals = [float(x) for x in f.readline().split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = (vals + [0.0] * 8)[:8]
    return user + nice + system + irq + softirq + steal


def _own_cpu() -> tuple[float, float]:
    """CPU seconds of this process (the client and, for a LocalCluster, the scheduler) and of its
    child processes (nannies, workers, the pool of (d))."""
    me = psutil.Process()
    t = me.cpu_times()
    mine = t.user + t.system
    kids = 0.0
    for p in me.children(recursive=True):
        try:
            c = p.cpu_times()
            kids += c.user + c.system
        except psutil.Error:
            pass
    return mine, kids


def _cpu_of(pids: list[int]) -> float:
    total = 0.0
    for pid in pids:
        try:
            c = psutil.Process(pid).cpu_times()
            total += c.user + c.system
        except psutil.Error:
            pass
    return total


class Meter:
    """Wall time, load, foreign CPU (other processes' CPU seconds per wall second) of a block, and
    the CPU seconds of this process and of the processes ``pids`` (a cluster's workers and
    nannies, or the pool of (d)) during it."""

    def __init__(self, pids: list[int] | None = None) -> None:
        self.pids = list(pids or [])

    def __enter__(self) -> Meter:
        self.hz = os.sysconf("SC_CLK_TCK")
        self.j0, self.own0, self.p0, self.t0 = (_busy_jiffies(), _own_cpu(), _cpu_of(self.pids),
                                                time.perf_counter())
        return self

    def __exit__(self, *exc: Any) -> None:
        self.wall = time.perf_counter() - self.t0
        busy = (_busy_jiffies() - self.j0) / self.hz
        own = _own_cpu()
        self.cpu_main = own[0] - self.own0[0]
        self.cpu_children = own[1] - self.own0[1]
        self.cpu_pids = _cpu_of(self.pids) - self.p0
        self.foreign = max(0.0, busy - self.cpu_main - self.cpu_children) / self.wall \
            if self.wall > 0 else 0.0
        self.load = os.getloadavg()[0]


def cluster_pids(address: str) -> list[int]:
    """The worker processes of a cluster and their nannies."""
    with Client(address) as c:
        pids = list(c.run(os.getpid).values())
    out = list(pids)
    for pid in pids:
        try:
            parent = psutil.Process(pid).parent()
            if parent is not None and parent.pid != os.getpid():
                out.append(parent.pid)
        except psutil.Error:
            pass
    return out


def noop_round_trip(address: str, n: int = 400) -> float:
    """Seconds per no-op task (submit → result) on the cluster, n tasks in one map."""
    with Client(address) as c:
        c.submit(int, 0).result()
        t0 = time.perf_counter()
        c.gather(c.map(int, range(n), pure=False))
        return (time.perf_counter() - t0) / n


def check_equal(store: Path, study, res) -> None:
    """The store's values are the engine's (same trajectories, same seeds), or exit."""
    import xarray as xr

    ds = xr.open_zarr(store)
    na, npsi, S = len(study.axes["alpha"]), len(study.axes["psi"]), study.samples
    fz = res.final_z.reshape(na, npsi, S, -1)
    ttt = res.time_to_target.reshape(na, npsi, S)
    if not (np.array_equal(ds.final_z.values, fz) and np.array_equal(ds.time_to_target.values, ttt,
                                                                     equal_nan=True)):
        raise SystemExit(f"values of {store} differ from the engine's: the comparison is void")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alphas", type=int, default=48)
    ap.add_argument("--samples", type=int, default=4096)
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-ceiling", action="store_true", help="do not run (d)")
    args = ap.parse_args()
    study = make_study(args.alphas, args.samples, args.horizon)
    N = study.n_trajectories
    T = study.base["t_final"]
    print(f"study: {len(study.axes['alpha'])} α × {len(study.axes['psi'])} ψ × {study.samples} samples = "
          f"{N:,} trajectories, T = {T:g}, DOP853; {study.n_blocks} blocks of {N // study.n_blocks:,} "
          "trajectories (the sweep groups them into tasks of ≈ 0.5 s)")
    print(f"cores: {len(os.sched_getaffinity(0))}; python {sys.version.split()[0]}")
    print(f"load average before: {os.getloadavg()}")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    print(f"kernel warm-up in this process: {warm_up(study):.2f} s")
    best: dict[str, tuple[float, Any, Meter]] = {}

    def keep(name: str, t: float, extra: Any, m: Meter) -> None:
        if name not in best or t < best[name][0]:
            best[name] = (t, extra, m)

    t0 = time.perf_counter()
    clusters = {nw: local_cluster(nw) for nw in (1, 2)}  # the sweep's own LocalCluster settings
    t_start = time.perf_counter() - t0
    pool = None
    pool_pids: list[int] = []
    if not args.skip_ceiling:
        pool = cf.ProcessPoolExecutor(2, mp_context=mp.get_context("spawn"), initializer=_d_init,
                                      initargs=(args.alphas, args.samples, args.horizon))
        list(pool.map(_d_run, [0, 1], [0.0, 0.0]))  # start and warm both processes (not timed)
        pool_pids = [p.pid for p in psutil.Process().children() if p.pid in
                     {q.pid for q in pool._processes.values()}]
    noop: dict[int, float] = {}
    pids: dict[int, list[int]] = {}
    res_engine = None
    with tempfile.TemporaryDirectory() as tmp:
        try:
            small = make_study(4, 64, args.horizon)
            for nw, cl in clusters.items():  # first sweep on each: the workers load the kernels
                sweep(small, Path(tmp) / f"small{nw}.zarr", scheduler=cl.scheduler_address)
                noop[nw] = noop_round_trip(cl.scheduler_address)
                pids[nw] = cluster_pids(cl.scheduler_address)
            for k in range(args.repeat):
                with Meter() as m:
                    t, res_engine = run_engine(study)
                keep("a", t, None, m)
                print(f"  repeat {k + 1}: (a) {t:7.3f} s  foreign CPU {m.foreign:.2f}  load {m.load:.2f}",
                      flush=True)
                for nw, cl in clusters.items():
                    store = Path(tmp) / f"w{nw}_{k}.zarr"
                    with Meter(pids[nw]) as m:
                        r = sweep(study, store, scheduler=cl.scheduler_address)
                    if r.status != "complete":
                        raise SystemExit(f"sweep with {nw} workers: {r.status} {r.message}")
                    check_equal(store, study, res_engine)
                    name = "b" if nw == 1 else "c"
                    keep(name, r.seconds, r, m)
                    print(f"  repeat {k + 1}: ({name}) {r.seconds:7.3f} s  {r.tasks} tasks  "
                          f"foreign CPU {m.foreign:.2f}  load {m.load:.2f}", flush=True)
                if pool is not None:
                    with Meter(pool_pids) as m:
                        go = time.time() + 0.2
                        parts = list(pool.map(_d_run, [0, 1], [go, go]))
                    t_d = m.wall - 0.2
                    keep("d", t_d, parts, m)
                    print(f"  repeat {k + 1}: (d) {t_d:7.3f} s  (processes {parts[0]:.3f}, {parts[1]:.3f} s)"
                          f"  foreign CPU {m.foreign:.2f}  load {m.load:.2f}", flush=True)
        finally:
            for cl in clusters.values():
                cl.close()
            if pool is not None:
                pool.shutdown()
    ta, (tb, rb, mb), (tc, rc, mc) = best["a"][0], best["b"], best["c"]
    ma = best["a"][2]
    print(f"\nLocalCluster start (1 and 2 workers): {t_start:.1f} s (not in the figures)")
    print(f"study: {N:,} trajectories, T = {T:g}, {study.n_blocks} blocks; best of {args.repeat} repeats\n")
    print(f"{'variant':38s} {'time s':>8s} {'traj/s':>10s} {'tasks':>6s} {'Σ block s':>9s} "
          f"{'foreign CPU':>11s} {'load':>5s}")
    rows = [("(a) engine, 1 thread", ta, None, ma), ("(b) Dask, 1 worker x 1 thread", tb, rb, mb),
            ("(c) Dask, 2 workers x 1 thread", tc, rc, mc)]
    if "d" in best:
        rows.append(("(d) 2 engine processes (ceiling)", best["d"][0], None, best["d"][2]))
    for name, t, r, m in rows:
        tasks = f"{r.tasks:6d}" if r is not None else f"{'-':>6s}"
        comp = f"{r.compute_seconds:9.2f}" if r is not None else f"{'-':>9s}"
        print(f"{name:38s} {t:8.3f} {N / t:10,.0f} {tasks} {comp} {m.foreign:11.2f} {m.load:5.2f}")
    print(f"\nspeed-up (c)/(a): {ta / tc:.2f}x (target >= 1.7)   [{N:,} trajectories, T = {T:g}, "
          f"{rc.tasks} tasks]")
    print(f"overhead (a)->(b): {100 * (tb / ta - 1):+.1f} % (target <= 5 %)   [{rb.tasks} tasks]")
    print(f"per-task overhead at 1 worker, (time(b) - Σ block s) / tasks: "
          f"{1e3 * (tb - rb.compute_seconds) / rb.tasks:.2f} ms per task of "
          f"{1e3 * rb.compute_seconds / rb.tasks:.0f} ms; no-op task round trip: "
          f"{1e3 * noop[1]:.2f} ms (1 worker), {1e3 * noop[2]:.2f} ms (2 workers)")
    print(f"block work, (b) Σ block s vs (a) time: {rb.compute_seconds / ta:.3f}; "
          f"(c) Σ block s / (b) Σ block s: {rc.compute_seconds / rb.compute_seconds:.3f} "
          "(above 1: the two workers slow each other down)")
    print(f"workers busy (Σ block s / (time × workers)): (b) {rb.compute_seconds / tb:.0%}, "
          f"(c) {rc.compute_seconds / (2 * tc):.0%}")
    for name, m, r in (("(b)", mb, rb), ("(c)", mc, rc)):
        print(f"CPU {name}: client + scheduler during the run {r.client_cpu_seconds:.2f} s "
              f"({1e3 * r.client_cpu_seconds / r.tasks:.1f} ms a task); during the whole sweep() call "
              f"(wall {m.wall:.2f} s, with the store's creation and the workers' kernel load): this "
              f"process {m.cpu_main:.2f} s, its workers and nannies {m.cpu_pids:.2f} s")
    print(f"CPU of (a): {ma.cpu_main:.2f} s in {ta:.2f} s")
    # the CPU-time view: what the figures would be on two idle cores if CPU time did not change
    # with the load (it does somewhat: caches, frequency); an estimate, not a measurement
    cpu_a = ma.cpu_main
    print("\nCPU-time view (an estimate of the idle-machine figures from CPU seconds, which other "
          "jobs' load changes much less than wall time):")
    print(f"  overhead (a)->(b) in CPU: {100 * (mb.cpu_pids / cpu_a - 1):+.1f} % (the worker's CPU "
          "against the engine's; the client and scheduler run on the other core)")
    est_c = (mc.cpu_pids + rc.client_cpu_seconds) / 2
    print(f"  (c): workers {mc.cpu_pids:.2f} s + client and scheduler {rc.client_cpu_seconds:.2f} s "
          f"on 2 cores >= {est_c:.2f} s: speed-up (c)/(a) <= {cpu_a / est_c:.2f}x")
    if "d" in best:
        md = best["d"][2]
        print(f"  (d): 2 engine processes used {md.cpu_pids:.2f} s CPU for the study ((a): {cpu_a:.2f} s)"
              f": the ceiling (d)/(a) <= {2 * cpu_a / md.cpu_pids:.2f}x")
    if "d" in best:
        print(f"ceiling of the machine, (d)/(a): {ta / best['d'][0]:.2f}x; "
              f"(c) reaches {best['d'][0] / tc:.0%} of it")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
