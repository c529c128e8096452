"""Benchmark of ``designkit sweep`` on Dask distributed (issue 16): throughput for 1 and 2 workers
against the single-process engine on the same study, and the per-task overhead.

The study: the drone, the recommended law, an α × ψ grid (``--alphas`` values of α in
[0.5, 20] × ψ ∈ {0.5, 1, 2, 4}) × ``--samples`` initial states (the disk set of radius 5),
T = 60, DOP853 fixed (so that every run integrates the same trajectories with the same method),
one α per block (4 ψ × samples trajectories a task).

What is compared, like with like (one kernel thread everywhere, ``DESIGNKIT_SIM_THREADS=1``):

* **engine, 1 thread**: one ``simulate_batch`` call over all the study's trajectories at once
  (α per trajectory), in this process — the single-process engine with no sweep machinery;
* **sweep, 1 worker / 2 workers**: ``designkit.analysis.sweep`` on a ``LocalCluster`` with 1 or 2
  single-threaded worker processes (started once, passed as ``scheduler=``), results written to a
  fresh Zarr store; the time is the sweep's run time (first submission → last block written),
  excluding the cluster's start and the workers' kernel load, which are printed separately;
* for context, the engine with 2 kernel threads in one process.

Derived: speed-up = throughput(sweep, 2 workers) / throughput(engine, 1 thread) (target ≥ 1.7 on
2 cores); overhead at 1 worker = time(sweep, 1 worker) / time(engine, 1 thread) − 1 (target
≤ 5 %); per-task overhead = (sweep run time − Σ worker integration time) / blocks at 1 worker,
and the round trip of a no-op task.  Every sweep's values are checked equal to the engine's
(same seeds, same trajectories).  Each timing is the best of ``--repeat`` repeats taken
interleaved (engine, 1 worker, 2 workers, engine with 2 threads, again), so that load from other
jobs on a shared machine does not favour one variant.

    python benchmarks/sweep.py [--alphas 24] [--samples 512] [--repeat 2]

On a shared machine the load (``os.getloadavg``) is printed before and after: absolute numbers
move with it, ratios much less.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ["DESIGNKIT_SIM_THREADS"] = "1"  # before any kernel runs: the 1-thread engine

import numpy as np  # noqa: E402
from distributed import LocalCluster  # noqa: E402

from designkit.analysis.sweep import sweep  # noqa: E402
from designkit.analysis.sweep_study import (  # noqa: E402
    _loop_parts,
    initial_states,
    study_from_dict,
    warm_up,
)
from designkit.simulation import simulate_batch  # noqa: E402


def make_study(n_alpha: int, samples: int):
    alphas = [float(a) for a in np.round(np.geomspace(0.5, 20.0, n_alpha), 6)]
    return study_from_dict({
        "study": {"name": "bench", "t_final": 60.0, "method": "dop853"},
        "axes": {"alpha": alphas, "psi": [0.5, 1.0, 2.0, 4.0]},
        "initial_states": [{"name": "disk", "samples": samples, "radius": 5.0, "seed": 16}],
        "record": {"variables": ["status", "time_to_target", "max_eps", "t_end", "final_z", "final_zhat"]},
        "run": {"chunks": {"alpha": 1}},
    })


def engine_inputs(study):
    v = study.value_at((0, 0))
    prob, law = _loop_parts(study, v)
    Z, ZH, A = [], [], []
    for a in study.axes["alpha"]:
        for psi in study.axes["psi"]:
            z0, zh0 = initial_states(study, prob, dict(v, alpha=a, psi=psi))
            Z.append(z0)
            ZH.append(zh0)
            A.append(np.full(len(z0), a))
    return prob, law, np.concatenate(Z), np.concatenate(ZH), np.concatenate(A)


def run_engine(study, inputs, threads: int):
    prob, law, z0, zh0, a = inputs
    os.environ["DESIGNKIT_SIM_THREADS"] = str(threads)
    try:
        t0 = time.perf_counter()
        res = simulate_batch(prob, law, a, z0, zh0, study.base["t_final"], method="dop853")
        return time.perf_counter() - t0, res
    finally:
        os.environ["DESIGNKIT_SIM_THREADS"] = "1"


def noop_round_trip(n_workers: int, n: int = 200) -> float:
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=40) as cl, Client(cl) as c:
        c.submit(int, 0).result()
        t0 = time.perf_counter()
        futs = c.map(int, range(n), pure=False)
        c.gather(futs)
        return (time.perf_counter() - t0) / n


def check_equal(store: Path, study, res) -> None:
    import xarray as xr

    ds = xr.open_zarr(store)
    S = study.samples
    n_psi = len(study.axes["psi"])
    fz = res.final_z.reshape(len(study.axes["alpha"]), n_psi, S, -1)
    ttt = res.time_to_target.reshape(len(study.axes["alpha"]), n_psi, S)
    if not (np.array_equal(ds.final_z.values, fz) and np.array_equal(ds.time_to_target.values, ttt,
                                                                     equal_nan=True)):
        raise SystemExit(f"values of {store} differ from the engine's: the comparison is void")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alphas", type=int, default=24)
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    study = make_study(args.alphas, args.samples)
    N = study.n_trajectories
    print(f"study: {len(study.axes['alpha'])} α × {len(study.axes['psi'])} ψ × {study.samples} samples = "
          f"{N:,} trajectories, T = 60, DOP853; {study.n_blocks} blocks of "
          f"{N // study.n_blocks:,} trajectories")
    print(f"load average before: {os.getloadavg()}  cores: {len(os.sched_getaffinity(0))}")
    print(f"kernel warm-up in this process: {warm_up(study):.2f} s")
    inputs = engine_inputs(study)
    run_engine(study, (inputs[0], inputs[1], inputs[2][:64], inputs[3][:64], inputs[4][:64]), 1)
    best: dict[str, Any] = {}

    def keep(name: str, t: float, extra: Any = None) -> None:
        if name not in best or t < best[name][0]:
            best[name] = (t, extra)

    # the clusters live across the repeats (their start is not the sweep's cost; it is printed)
    t0 = time.perf_counter()
    clusters = {nw: LocalCluster(n_workers=nw, threads_per_worker=1, processes=True, host="127.0.0.1",
                                 dashboard_address=None, silence_logs=40,
                                 env={"DESIGNKIT_SIM_THREADS": "1"}) for nw in (1, 2)}
    t_start = time.perf_counter() - t0
    res = None
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for nw, cl in clusters.items():  # first sweep on each: workers load the kernels
                r = sweep(study, Path(tmp) / f"warm{nw}.zarr", scheduler=cl.scheduler_address)
                print(f"first sweep on {nw} worker(s), kernel load on the workers: {r.warmup_seconds:.2f} s")
            # interleaved repeats: a burst of load from other jobs hits every variant alike
            for k in range(args.repeat):
                t, res = run_engine(study, inputs, 1)
                keep("engine1", t)
                for nw, cl in clusters.items():
                    store = Path(tmp) / f"w{nw}_{k}.zarr"
                    r = sweep(study, store, scheduler=cl.scheduler_address)
                    if r.status != "complete":
                        raise SystemExit(f"sweep with {nw} workers: {r.status} {r.message}")
                    check_equal(store, study, res)
                    keep(f"sweep{nw}", r.seconds, r)
                keep("engine2", run_engine(study, inputs, 2)[0])
        finally:
            for cl in clusters.values():
                cl.close()
    t_eng1, t_eng2 = best["engine1"][0], best["engine2"][0]
    r1, r2 = best["sweep1"][1], best["sweep2"][1]
    rows = [("engine, 1 thread (one simulate_batch)", t_eng1, None),
            ("engine, 2 threads (context)", t_eng2, None),
            ("sweep, 1 worker (LocalCluster)", r1.seconds, r1.compute_seconds),
            ("sweep, 2 workers (LocalCluster)", r2.seconds, r2.compute_seconds)]
    overhead_per_task = (r1.seconds - r1.compute_seconds) / r1.blocks_run
    print(f"LocalCluster start (1 and 2 workers): {t_start:.1f} s")
    head = f"run (best of {args.repeat})"
    print(f"\n{head:44s} {'time s':>8s} {'traj/s':>10s} {'vs engine':>9s}  notes")
    for name, t, comp in rows:
        note = "" if comp is None else f"Σ task compute {comp:.2f} s"
        print(f"{name:44s} {t:8.3f} {N / t:10,.0f} {t_eng1 / t:9.3f}  {note}")
    t1 = rows[2][1]
    t2 = rows[3][1]
    print(f"\nspeed-up, 2 workers vs the 1-thread engine: {t_eng1 / t2:.2f}x (target >= 1.7)")
    print(f"overhead, 1 worker vs the 1-thread engine: {100 * (t1 / t_eng1 - 1):+.1f} % (target <= 5 %)")
    print("per-task overhead at 1 worker (run time - task compute) / blocks: "
          f"{1e3 * overhead_per_task:.2f} ms "
          f"per task of {1e3 * rows[2][2] / study.n_blocks:.0f} ms")
    busy1 = r1.compute_seconds / r1.seconds
    busy2 = r2.compute_seconds / (2 * r2.seconds)
    print(f"workers busy (Σ task compute / (run time × workers)): 1 worker {busy1:.0%}, "
          f"2 workers {busy2:.0%}; "
          f"task compute, 2 workers / 1 worker: {r2.compute_seconds / r1.compute_seconds:.2f} "
          "(1.00 on idle cores; above it the cores are shared)")
    print(f"no-op task round trip (200 tasks, 1 worker): {1e3 * noop_round_trip(1):.2f} ms")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
