"""Sweeps on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes on
127.0.0.1, the ``designkit sweep`` CLI as a separate client process.

* one worker is killed (SIGKILL) in the middle of a sweep: the sweep completes, every block is
  on disk and every value equals the single-process run of the same study (same seeds);
* SIGINT to the client stops it with status 130 and some blocks on disk; the rerun computes
  exactly the missing blocks, and the values again equal the single-process run;
* the cell certificate with its refinement levels handed to the same cluster in batches is the
  single-process certificate, cell by cell; ``designkit certify semiglobal --scheduler`` prints
  the single-process JSON (plus the number of cell batches the cluster evaluated);
* the workers write their blocks (tasks of several blocks) and the client-writes mode gives the
  same values.

The subprocesses get their own ``DESIGNKIT_CACHE_DIR``: a copy of this process's warmed kernel
cache, so no worker compiles (and none races another on numba's cache).  Every wait is bounded.
The client starts with SIGINT at its default disposition (a background runner would hand it SIGINT
ignored: a fresh-clone run started with `&` saw exit 0 instead of 130), and the study has 640
samples a block so that the sweep outlasts the signal's delivery.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")
zarr = pytest.importorskip("zarr")
pytest.importorskip("distributed")

from designkit.analysis.sweep import sweep  # noqa: E402 - after the extra's importorskip
from designkit.analysis.sweep_study import load_study, warm_up  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")

STUDY = """
[study]
name = "cluster"
t_final = 30.0

[axes]
alpha = [0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 18.0, 20.0]
psi = [0.5, 1.0, 2.0, 4.0]

[[initial_states]]
name = "disk"
samples = 640
radius = 5.0
seed = 3

[record]
variables = ["status", "time_to_target", "max_eps", "t_end", "final_z", "final_zhat"]

[run]
chunks = { alpha = 1 }
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_port(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise RuntimeError(f"the scheduler exited with {proc.returncode}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise RuntimeError(f"nothing listens on 127.0.0.1:{port} after {timeout:g} s")


def _done(store: Path) -> int:
    try:
        return int(np.sum(zarr.open_group(str(store), mode="r")["done"][...] == 1))
    except Exception:  # noqa: BLE001 - the store may not exist yet
        return 0


def _wait_done(store: Path, proc: subprocess.Popen, k: int, timeout: float = 60.0) -> int:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and proc.poll() is None:
        n = _done(store)
        if n >= k:
            return n
        time.sleep(0.02)
    raise AssertionError(f"the sweep did not reach {k} blocks (done: {_done(store)}, rc {proc.poll()})")


def _values(store: Path) -> dict[str, np.ndarray]:
    ds = xr.open_zarr(store)
    return {v: np.asarray(ds[v].values) for v in ds.data_vars if v != "block_seconds"}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cluster")
    study_path = tmp / "cluster_sweep.toml"
    study_path.write_text(STUDY, encoding="utf-8")
    study = load_study(study_path)
    warm_up(study)  # compile here, once; the subprocesses load a copy of the cache
    from designkit.simulation.kernel import cache_dir

    cache = tmp / "cache"
    shutil.copytree(cache_dir(), cache / "simkernels", ignore=shutil.ignore_patterns("*.lock"))
    env = dict(os.environ, PYTHONPATH=str(ROOT), DESIGNKIT_CACHE_DIR=str(cache), DESIGNKIT_SIM_THREADS="1")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    log = open(tmp / "cluster.log", "w")  # noqa: SIM115 - closed in the finalizer
    procs.append(subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                   "--no-dashboard", "--no-show"], env=env, stdout=log, stderr=log))
    workers = []
    try:
        _wait_port(port, procs[0])
        for i in range(2):
            w = subprocess.Popen([str(DASK), "worker", addr, "--nthreads", "1", "--no-nanny",
                                  "--no-dashboard", "--memory-limit", "0", "--name", f"w{i}",
                                  "--local-directory", str(tmp / f"w{i}")], env=env, stdout=log, stderr=log)
            procs.append(w)
            workers.append(w)
        from distributed import Client

        with Client(addr, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
            c.run(warm_up, study)  # the copied cache is warm: loading it in parallel is safe
        # the reference: the same study, single process, no cluster
        ref = tmp / "ref.zarr"
        assert sweep(study, ref, workers=0).status == "complete"
        yield {"addr": addr, "env": env, "study": study_path, "ref": _values(ref), "workers": workers,
               "tmp": tmp, "n_blocks": study.n_blocks}
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        log.close()


def _client(cluster, store: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "designkit.cli.main", "sweep", str(cluster["study"]), "--out", str(store),
           "--scheduler", cluster["addr"], "--json"]
    # SIGINT back to its default in the client, as in a terminal: a runner that starts the suite in
    # the background (`cmd &`, nohup) hands its children SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler, so the Ctrl-C of the test below would never arrive
    return subprocess.Popen(cmd, env=cluster["env"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _assert_equal_reference(cluster, store: Path) -> None:
    got = _values(store)
    assert set(got) == set(cluster["ref"])
    for v, ref in cluster["ref"].items():
        np.testing.assert_array_equal(got[v], ref, err_msg=v)


def test_killing_a_worker_mid_sweep_loses_nothing(cluster):
    store = cluster["tmp"] / "killed.zarr"
    proc = _client(cluster, store)
    try:
        n_at_kill = _wait_done(store, proc, 3)
        victim = cluster["workers"][0]
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=10)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert n_at_kill < cluster["n_blocks"], "the worker was killed only after the sweep had finished"
    assert victim.returncode == -signal.SIGKILL
    assert proc.returncode == 0, err
    res = json.loads(out)
    assert res["status"] == "complete" and res["writes"] == "workers"
    assert res["blocks_done"] == res["blocks_total"] == cluster["n_blocks"] == res["blocks_run"]
    assert bool(np.all(xr.open_zarr(store).done.values == 1))
    _assert_equal_reference(cluster, store)


def test_sigint_then_rerun_completes_only_missing_blocks(cluster):
    store = cluster["tmp"] / "interrupted.zarr"
    proc = _client(cluster, store)
    try:
        _wait_done(store, proc, 3)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    first = json.loads(out)
    assert first["status"] == "interrupted"
    k = _done(store)
    assert k == first["blocks_done"] and 3 <= k < cluster["n_blocks"]
    proc = _client(cluster, store)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    second = json.loads(out)
    assert (second["blocks_skipped"], second["blocks_run"]) == (k, cluster["n_blocks"] - k)
    assert second["blocks_done"] == cluster["n_blocks"]
    _assert_equal_reference(cluster, store)


def test_cell_certificate_on_the_cluster_is_the_single_process_one(cluster):
    """The cell engine hands its refinement levels to the cluster in batches of 150 cells; the
    certificate is the same, cell by cell: leaves, classes, bounds, m, G, verdict."""
    from distributed import Client

    from designkit.analysis.sweep_cells import DaskCellExecutor
    from designkit.certificates.cells import certify_lyapunov_cells
    from designkit.feedback import recommended_law
    from designkit.problems import drone

    p = drone(1.0)
    law = recommended_law(p)
    kw = {"levels": (25.445116261503404, 27.48203057084519), "mu": 0.015143248252570629,
          "beta": 0.7022185921669006, "n_initial": 32, "max_cells": 40_000, "max_depth": 6}
    a = certify_lyapunov_cells(p, law, **kw)
    with Client(cluster["addr"], timeout=30) as c:
        ex = DaskCellExecutor(c)
        b = certify_lyapunov_cells(p, law, executor=ex, batch_cells=150, **kw)
    assert ex.n_tasks >= 10  # the levels really went out in batches
    assert a.status == b.status == "verified_bound" and a.data["depth"] >= 3
    for f in ("leaves", "classes", "lfv_hi", "vx_abs", "grad_hi"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    da, db = a.to_dict(), b.to_dict()
    assert {k for k in da if da[k] != db[k]} <= {"solve_time_s"}
    assert (a.m, a.G, a.m_sampled, a.witness, a.message) == (b.m, b.G, b.m_sampled, b.witness, b.message)
    assert b.verify().verified


def test_client_writes_and_worker_writes_give_the_same_store(cluster):
    """The same study through the cluster with the client writing every block (a cluster without a
    shared filesystem) and with the workers writing them: both equal the single-process run."""
    study = load_study(cluster["study"])
    for mode in (True, False):
        store = cluster["tmp"] / f"writes_{mode}.zarr"
        res = sweep(study, store, scheduler=cluster["addr"], client_writes=mode, task_seconds=0.05)
        assert res.status == "complete", res.message
        assert res.writes == ("client" if mode else "workers")
        assert res.blocks_run == res.blocks_total == cluster["n_blocks"]
        assert res.trajectories_run == study.n_trajectories
        assert 1 <= res.tasks <= res.blocks_total
        _assert_equal_reference(cluster, store)


def test_certify_semiglobal_on_the_cluster_prints_the_single_process_certificate(cluster):
    """``designkit certify semiglobal --scheduler`` hands every cell certificate's levels to the
    cluster in batches (cell_tasks > 0) and prints the same JSON as without it, key for key."""
    cmd = [sys.executable, "-m", "designkit.cli.main", "certify", "semiglobal", "--psi", "2",
           "--level", "25", "--quick", "--json"]
    local = subprocess.run(cmd, env=cluster["env"], capture_output=True, text=True, timeout=300)
    remote = subprocess.run(cmd + ["--scheduler", cluster["addr"]], env=cluster["env"],
                            capture_output=True, text=True, timeout=300)
    assert local.returncode == 0, local.stderr[-2000:]
    assert remote.returncode == 0, remote.stderr[-2000:]
    a, b = json.loads(local.stdout), json.loads(remote.stdout)
    assert b.pop("cell_tasks") >= 2  # the levels really went out in batches
    assert "cell_tasks" not in a
    assert a == b
    assert a["verified"] is True
    bad = subprocess.run(cmd + ["--scheduler", "127.0.0.1:1"], env=cluster["env"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "--scheduler must be an address like tcp://HOST:PORT" in bad.stderr
    assert "Traceback" not in bad.stderr
