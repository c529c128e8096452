"""Design-study sweeps on Dask distributed, with results in an xarray/Zarr store, resumable.

:func:`sweep` runs a study (:mod:`designkit.analysis.sweep_study`: a grid of closed loops (7) ×
initial-state sets) as tasks on a Dask cluster — an existing one (``scheduler="tcp://HOST:PORT"``)
or a ``LocalCluster`` with one single-threaded worker process per core — and writes each block
into the store (:mod:`designkit.analysis.sweep_store`) as its future completes.  The client
keeps a bounded window of tasks in flight (≤ 4 per worker thread), so a study of 10⁶ blocks does
not flood the scheduler; a task whose worker dies is re-run by the scheduler on another worker.

Numba kernels: for a ``LocalCluster`` :func:`~designkit.analysis.sweep_study.warm_up` compiles
every kernel of the study in the client process *before* the workers start (the simulator
compiles under a file lock into ``$DESIGNKIT_CACHE_DIR``), then every worker loads them once
(``client.run``); on an existing cluster one worker compiles (or loads) them first and then the
others load them.  Either way no two processes compile the same kernel at the same time
(numba#4807), and the client of a remote cluster compiles nothing.  Workers integrate with
one kernel thread (``DESIGNKIT_SIM_THREADS=1`` unless set): the worker's own threads are the
parallelism.

Resuming: the store's ``done`` flags say which blocks are on disk; :func:`sweep` runs only the
others, and on a finished store it runs nothing.  SIGINT (Ctrl-C) stops the sweep after the
blocks already received are written, with status ``"interrupted"``.

``workers=0`` runs the blocks one after the other in this process (no cluster): the reference
single-process run of the same study, with the same values.

The ``[distributed]`` extra (dask, distributed, xarray, zarr) is imported only here, when a sweep
runs: ``import designkit`` does not import dask.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from designkit.analysis.sweep_store import (
    StoreWriter,
    create_store,
    done_mask,
    open_store,
    require_extra,
)
from designkit.analysis.sweep_study import Study, load_study, run_block, warm_up

__all__ = ["sweep", "SweepResult", "summarize_store"]


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    store : str
        The Zarr store.
    status : str
        ``"complete"`` (every block on disk), ``"interrupted"`` (SIGINT; rerun to resume) or
        ``"failed"`` (``message`` says why).
    blocks_total, blocks_done : int
        Blocks of the study, and blocks on disk now.
    blocks_run, blocks_skipped : int
        Blocks computed by this call, and blocks already on disk when it started.
    trajectories_run : int
        Trajectories integrated by this call.
    seconds : float
        Wall time of the run (after the warm-up).
    compute_seconds : float
        Sum over the blocks run of the workers' integration time.
    warmup_seconds : float
        Kernel compilation / cache loading before the first task (in the client, or on the
        workers of an existing cluster).
    variables : list of str
        The variables of the store.
    workers : int
        Worker threads of the cluster (0: in-process).
    dashboard : str or None
        The Dask dashboard link, when there is one.
    message : str
        Details (the failure, or an empty string).
    """

    store: str
    status: str
    blocks_total: int
    blocks_done: int
    blocks_run: int
    blocks_skipped: int
    trajectories_run: int = 0
    seconds: float = 0.0
    compute_seconds: float = 0.0
    warmup_seconds: float = 0.0
    variables: list[str] = field(default_factory=list)
    workers: int = 0
    dashboard: str | None = None
    message: str = ""

    @property
    def trajectories_per_second(self) -> float:
        """Throughput of this call (trajectories / wall second), NaN when nothing ran."""
        if self.seconds > 0 and self.trajectories_run:
            return self.trajectories_run / self.seconds
        return math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``--json`` output of ``designkit sweep``)."""
        return {
            "store": self.store, "status": self.status, "blocks_done": self.blocks_done,
            "blocks_total": self.blocks_total, "blocks_run": self.blocks_run,
            "blocks_skipped": self.blocks_skipped, "trajectories_run": self.trajectories_run,
            "seconds": self.seconds, "compute_seconds": self.compute_seconds,
            "warmup_seconds": self.warmup_seconds,
            "trajectories_per_second": self.trajectories_per_second, "variables": self.variables,
            "workers": self.workers, "dashboard": self.dashboard, "message": self.message,
        }


def _worker_setup(study: Study) -> float:
    """Run on every worker before the tasks: one kernel thread per task unless the worker's
    environment says otherwise, then load (or compile, under the simulator's file lock) the
    study's kernels."""
    os.environ.setdefault("DESIGNKIT_SIM_THREADS", "1")
    return warm_up(study)


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Hold SIGINT while the body runs and deliver it (as KeyboardInterrupt) afterwards; a no-op
    outside the main thread, where Python delivers no signals anyway."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if got:
        raise KeyboardInterrupt


def _progress(enabled: bool, total: int, done0: int) -> tuple[Any, Callable[[int, int, float], None]]:
    """A rich progress bar (blocks done / total, trajectories per second, ETA) and its updater."""
    if not enabled:
        return None, lambda blocks, traj, secs: None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    prog = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("blocks"),
                    TextColumn("{task.fields[rate]}"), TextColumn("ETA"), TimeRemainingColumn(),
                    console=Console(stderr=True), transient=False)
    task = prog.add_task("sweep", total=total, completed=done0, rate="")

    def _update(blocks: int, traj: int, secs: float) -> None:
        rate = f"{traj / secs:,.0f} traj/s" if secs > 0 else ""
        prog.update(task, advance=blocks, rate=rate)

    return prog, _update


def _dashboard(client: Any) -> str | None:
    try:
        import bokeh  # noqa: F401 - the dashboard exists only with bokeh installed
    except ImportError:
        return None
    link = getattr(client, "dashboard_link", None)
    return str(link) if link else None


def sweep(
    study: Study | str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    overwrite: bool = False,
    max_in_flight: int | None = None,
    no_worker_timeout: float = 120.0,
    on_block: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    """Run a design study on Dask distributed and write it into the Zarr store ``out``.

    Parameters
    ----------
    study : Study or path
        The study, or the path of its TOML file (:func:`~designkit.analysis.sweep_study.load_study`).
    out : str or Path
        The Zarr store (a directory).  Created if absent; if it holds this study, only the blocks
        not yet done run (resume); if it holds another study, ValueError.
    scheduler : str, optional
        Address ``tcp://HOST:PORT`` of a running Dask scheduler.  None: a ``LocalCluster``.
    workers : int, optional
        Worker processes of the ``LocalCluster`` (default: one per usable core), each with one
        thread; 0: no cluster, the blocks run one after the other in this process.
    progress : bool, optional
        Show a progress bar on stderr (blocks done / total, trajectories per second, ETA).
    overwrite : bool, optional
        Delete an existing store first (only a designkit sweep store: any other path is an
        error, never deleted).
    max_in_flight : int, optional
        Tasks submitted ahead of the results (default 4 per worker thread, at least 8).
    no_worker_timeout : float, optional
        Give up (status ``"failed"``) when the cluster has had no worker for this many seconds.
    on_block : callable, optional
        Called with each block's result after it is written (tests, custom monitoring).

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        If the extra is missing, the study is invalid, the store holds another study, the
        scheduler cannot be reached, or ``workers`` is negative.
    """
    mods = require_extra("dask", "distributed", "xarray", "zarr")
    st = study if isinstance(study, Study) else load_study(study)
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 0):
        raise ValueError(f"workers must be an integer ≥ 0; got {workers!r}")
    if scheduler is not None and workers is not None:
        raise ValueError("give either scheduler (an existing cluster) or workers (a local one), not both")
    out = Path(out)
    if out.exists() and overwrite:
        open_store(out)  # raises unless it is a sweep store: --overwrite never deletes anything else
        shutil.rmtree(out)
    if out.exists():
        ds = open_store(out)
        if ds.attrs.get("study_digest") != st.digest:
            raise ValueError(f"store {out} holds another study ({ds.attrs.get('study_name')!r}, "
                             "different settings): choose another --out or pass --overwrite")
    else:
        create_store(st, out)
    done = done_mask(out)
    blocks = st.blocks()
    pending = [b for b in blocks if not done[b]]
    variables = list(open_store(out).data_vars)
    res = SweepResult(str(out), "complete", len(blocks), len(blocks) - len(pending), 0,
                      len(blocks) - len(pending), variables=variables)
    if not pending:
        return res
    try:
        if scheduler is None:  # in-process, or a LocalCluster: compile before any worker starts
            res.warmup_seconds = warm_up(st)
    except KeyboardInterrupt:
        res.status = "interrupted"
        return res
    prog, update = _progress(progress, len(blocks), res.blocks_done)
    writer = StoreWriter(st, out)

    def _record(r: dict[str, Any], t_start: float) -> None:
        # a block, its flag and its count are written whole, or not at all: Ctrl-C waits for them
        with _sigint_deferred():
            writer.write(r)
            res.blocks_run += 1
            res.blocks_done += 1
            res.trajectories_run += int(r["trajectories"])
            res.compute_seconds += float(r["seconds"])
        update(1, res.trajectories_run, time.perf_counter() - t_start)
        if on_block is not None:
            on_block(r)

    if prog is not None:
        prog.start()
    try:
        if workers == 0:
            res.workers = 0
            t0 = time.perf_counter()
            try:
                for b in pending:
                    _record(run_block(st, b), t0)
            except KeyboardInterrupt:
                res.status = "interrupted"
            res.seconds = time.perf_counter() - t0
        else:
            _run_dask(mods["distributed"], st, pending, res, _record, scheduler, workers,
                      max_in_flight, no_worker_timeout, progress)
    finally:
        if prog is not None:
            prog.stop()
    if res.status == "complete" and res.blocks_done != res.blocks_total:  # pragma: no cover - guard
        res.status, res.message = "failed", f"{res.blocks_total - res.blocks_done} blocks missing"
    return res


def _run_dask(distributed: Any, st: Study, pending: list[tuple[int, ...]], res: SweepResult,
              record: Callable[[dict[str, Any], float], None], scheduler: str | None,
              workers: int | None, max_in_flight: int | None, no_worker_timeout: float,
              progress: bool) -> None:
    """Submit the pending blocks as futures (bounded window), write each as it completes."""
    cluster = None
    try:
        if scheduler is None:
            n = workers if workers is not None else max(1, len(os.sched_getaffinity(0)))
            try:
                import bokeh  # noqa: F401 - a dashboard only where bokeh is installed
                dash: str | None = "127.0.0.1:0"
            except ImportError:
                dash = None
            cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=dash, env={"DESIGNKIT_SIM_THREADS": "1"}, silence_logs=40)
            client = distributed.Client(cluster)
        else:
            if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
                raise ValueError(f"scheduler must be an address like tcp://HOST:PORT; got {scheduler!r}")
            try:
                client = distributed.Client(scheduler, timeout=20)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
    except Exception:
        if cluster is not None:
            cluster.close()
        raise
    futures: dict[Any, tuple[int, ...]] = {}
    t0: float | None = None
    try:
        res.dashboard = _dashboard(client)
        if progress and res.dashboard:
            from rich.console import Console

            Console(stderr=True).print(f"Dask dashboard: {res.dashboard}")
        if cluster is None:  # an existing cluster: wait (bounded) for a first worker
            client.wait_for_workers(1, timeout=no_worker_timeout)
        if cluster is None:
            # an existing cluster: its workers started without us.  One worker compiles (or loads)
            # the kernels first, then the others load them — from the same on-disk cache where
            # they share it; never two first compiles of one kernel at the same time
            t_w = time.perf_counter()
            first = sorted(client.scheduler_info()["workers"])[:1]
            client.run(_worker_setup, st, workers=first)
            client.run(_worker_setup, st)
            res.warmup_seconds = time.perf_counter() - t_w
        else:
            client.run(_worker_setup, st)  # loads what the client compiled
        nthreads = sum(client.nthreads().values()) or 1
        res.workers = nthreads
        window = max_in_flight or max(8, 4 * nthreads)
        todo = iter(pending)
        t0 = time.perf_counter()
        run_id = uuid.uuid4().hex[:8]  # a resumed run on the same scheduler gets fresh task keys

        def _submit(b: tuple[int, ...]) -> None:
            f = client.submit(run_block, st, b, pure=False,
                              key=f"sweep-{st.digest[:8]}-{run_id}-{'-'.join(map(str, b))}")
            futures[f] = b

        for b in todo:
            _submit(b)
            if len(futures) >= window:
                break
        last_worker = time.monotonic()
        while futures:
            try:
                fin = distributed.wait(list(futures), timeout=2.0, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                fin = set()
            if not fin:
                if client.scheduler_info().get("workers"):
                    last_worker = time.monotonic()
                elif time.monotonic() - last_worker > no_worker_timeout:
                    res.status = "failed"
                    res.message = f"the cluster has had no worker for {no_worker_timeout:g} s"
                    break
                continue
            for f in fin:
                b = futures.pop(f)
                if f.status in ("error", "cancelled"):
                    exc = f.exception() if f.status == "error" else "cancelled by the scheduler"
                    res.status = "failed"
                    res.message = f"block {b}: {type(exc).__name__}: {exc}" if f.status == "error" \
                        else f"block {b}: {exc}"
                    break
                if f.status != "finished":  # its result was on a worker that died since: recomputed
                    futures[f] = b
                    continue
                try:
                    r = f.result(timeout=60)
                except (TimeoutError, OSError):  # lost again between the check and the fetch
                    futures[f] = b
                    continue
                record(r, t0)
                f.release()
                nxt = next(todo, None)
                if nxt is not None:
                    _submit(nxt)
            if res.status == "failed":
                break
        res.seconds = time.perf_counter() - t0
    except KeyboardInterrupt:
        res.status = "interrupted"
        if t0 is not None:
            res.seconds = time.perf_counter() - t0
    except TimeoutError as exc:
        res.status, res.message = "failed", f"no Dask worker joined within {no_worker_timeout:g} s ({exc})"
    finally:
        with _sigint_deferred():  # a second Ctrl-C must not leave the cluster half shut down
            if futures:
                try:
                    client.cancel(list(futures))
                except Exception:  # noqa: BLE001 - shutting down after an interrupt: best effort
                    pass
            client.close()
            if cluster is not None:
                cluster.close()


def summarize_store(path: str | Path) -> dict[str, Any]:
    """Blocks done / total and the variables of a sweep store (without running anything).

    Parameters
    ----------
    path : str or Path
        The Zarr store.

    Returns
    -------
    dict
        ``store``, ``study_name``, ``blocks_done``, ``blocks_total``, ``variables``, ``dims``.
    """
    ds = open_store(path)
    done = np.asarray(ds["done"].values) == 1
    return {"store": str(path), "study_name": ds.attrs.get("study_name"),
            "blocks_done": int(done.sum()), "blocks_total": int(done.size),
            "variables": [v for v in ds.data_vars], "dims": dict(ds.sizes)}
