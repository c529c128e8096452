"""Design-study sweeps on Dask distributed, with results in an xarray/Zarr store, resumable.

:func:`sweep` runs a study (:mod:`designkit.analysis.sweep_study`: a grid of closed loops (7) ×
initial-state sets) as tasks on a Dask cluster — an existing one (``scheduler="tcp://HOST:PORT"``)
or a ``LocalCluster`` with one single-threaded worker process per core.

Tasks.  A task is a run of consecutive blocks (Zarr chunks) of the study.  The first wave has one
block per task; from then on the client sizes each new task to about ``task_seconds`` of worker
time (from the measured seconds per block), and never larger than the remaining blocks divided by
four tasks per worker thread, so that the scheduler's per-task cost (≈ 2 ms) stays below about one
per cent and the last tasks are short (no worker idles long at the end).  The client keeps two
tasks per worker thread in flight, so a study of 10⁶ blocks does not flood the scheduler; a task
whose worker dies is re-run by the scheduler on another worker.

Writes.  By default every worker writes the blocks of its own tasks into the store (region writes
to the block's own Zarr chunks: the values, then ``block_seconds``, then, last, the block's
``done`` flag) and returns a few numbers per block, so the client deserializes and writes
nothing: it only submits and counts.  This needs the store on a filesystem every worker sees
(always true for a ``LocalCluster``; on a cluster a shared filesystem); the workers check that
before the first task, and a worker that cannot open the store fails the sweep with a message
saying so.  ``client_writes=True`` returns the blocks' arrays to the client, which writes them (a
cluster without a shared filesystem).  A task skips blocks whose flag is already set (a task re-run
after its worker died does not recompute what that worker wrote).

Numba kernels: for a ``LocalCluster`` :func:`~designkit.analysis.sweep_study.warm_up` compiles
every kernel of the study in the client process *before* the workers start (the simulator
compiles under a file lock into ``$DESIGNKIT_CACHE_DIR``), then every worker loads them once
(``client.run``); on an existing cluster one worker compiles (or loads) them first and then the
others load them.  Either way no two processes compile the same kernel at the same time
(numba#4807), and the client of a remote cluster compiles nothing.  Workers integrate with one
kernel thread (``DESIGNKIT_SIM_THREADS=1``; ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``,
``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` = 1 for a ``LocalCluster``): the worker
processes are the parallelism.

Resuming: the store's ``done`` flags say which blocks are on disk; :func:`sweep` runs only the
others, and on a finished store it runs nothing.  SIGINT (Ctrl-C) stops the sweep: the client
tells the running tasks to stop after their current block (a stop file in the store), waits for
them (bounded), and reports the blocks on disk, with status ``"interrupted"``.  The counts of a
:class:`SweepResult` (blocks run, trajectories, compute seconds) are read back from the store's
flags and ``block_seconds``, not from the messages that arrived.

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
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from designkit.analysis.sweep_store import (
    StoreAccessError,
    StoreWriter,
    cached_writer,
    create_store,
    done_mask,
    open_store,
    require_extra,
)
from designkit.analysis.sweep_study import Study, block_arrays_shape, load_study, run_block, warm_up

__all__ = ["sweep", "SweepResult", "summarize_store", "run_task", "task_size", "local_cluster",
           "WORKER_ENV", "LOCAL_DASK_CONFIG"]

#: environment of LocalCluster workers: one compute thread per worker process
WORKER_ENV = {"DESIGNKIT_SIM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Dask settings of a sweep's LocalCluster (CPU-bound tasks of ≈ 0.5 s on equal workers).  The
#: background work of the processes, which shares the cores with the tasks, measured idle with
#: one worker: scheduler + client from 3.1 % of a core to 0.7 %, worker + nanny from 2.8 % to 0.5 %
#: (most of it the worker's statistical profiler, which samples every thread every 10 ms)
LOCAL_DASK_CONFIG = {
    "distributed.scheduler.work-stealing": False,  # the scheduler queues the tasks: nothing to steal
    "distributed.admin.system-monitor.interval": "2s",  # default 500 ms of psutil polling a process
    "distributed.admin.tick.interval": "200ms",  # default 20 ms: the event loops' latency probe
    "distributed.worker.profile.enabled": False,  # the dashboard's profile page: no dashboard here
    "distributed.worker.memory.monitor-interval": "1s",  # default 100 ms (a block's memory is small)
}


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
        Blocks of the study, and blocks on disk now (their done flags).
    blocks_run, blocks_skipped : int
        Blocks whose flags this call set, and blocks already on disk when it started.
    trajectories_run : int
        Trajectories of the blocks this call ran.
    seconds : float
        Wall time of the run (first submission → last block on disk; after the warm-up).
    compute_seconds : float
        Sum over the blocks this call ran of the workers' integration time (``block_seconds``).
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
    tasks : int
        Dask tasks submitted (each a run of blocks; 0 in-process).
    writes : str
        Who wrote the blocks: ``"workers"``, ``"client"`` or ``"in-process"``.
    client_cpu_seconds : float
        CPU time of this process during the run (the client, its writes when it writes, and the
        scheduler of a ``LocalCluster``, which runs in this process).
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
    tasks: int = 0
    writes: str = "in-process"
    client_cpu_seconds: float = 0.0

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
            "tasks": self.tasks, "writes": self.writes, "client_cpu_seconds": self.client_cpu_seconds,
        }


def _worker_setup(study: Study, store: str | None) -> float:
    """Run on every worker before the tasks: one kernel thread per task unless the worker's
    environment says otherwise, load (or compile, under the simulator's file lock) the study's
    kernels, and, when the workers write, open the store (ValueError if this worker cannot)."""
    os.environ.setdefault("DESIGNKIT_SIM_THREADS", "1")
    secs = warm_up(study)
    if store is not None:
        cached_writer(study, store)
    return secs


def run_task(study: Study, blocks: list[tuple[int, ...]], store: str | None = None,
             stop_file: str | None = None) -> list[dict[str, Any]]:
    """One Dask task: the blocks ``blocks`` of the study, one after the other.

    Parameters
    ----------
    study : Study
        The study.
    blocks : list of tuple of int
        The blocks of this task.
    store : str, optional
        The Zarr store: this process writes each block there (values, ``block_seconds``, then
        the done flag) and returns only its summary; blocks already flagged done are skipped.
        None: the blocks' arrays are returned (the caller writes them).
    stop_file : str, optional
        A path whose existence means *stop*: checked before each block.

    Returns
    -------
    list of dict
        Per block run: ``block``, ``seconds``, ``trajectories``, ``counts`` and, without
        ``store``, ``arrays`` (the output of :func:`~designkit.analysis.sweep_study.run_block`);
        per block skipped: ``block`` and ``skipped = True``.

    Raises
    ------
    ValueError
        If a block's loop is invalid, or the store cannot be written from this process.
    """
    writer = None if store is None else cached_writer(study, store)
    out: list[dict[str, Any]] = []
    for b in blocks:
        if stop_file is not None and os.path.exists(stop_file):
            break
        if writer is not None and writer.is_done(b):
            out.append({"block": tuple(b), "skipped": True})
            continue
        r = run_block(study, tuple(b))
        if writer is None:
            out.append(r)
        else:
            writer.write(r)
            out.append({k: r[k] for k in ("block", "seconds", "trajectories", "counts")})
    return out


@contextlib.contextmanager
def _sigint_deferred(reraise: bool = True) -> Iterator[None]:
    """Hold SIGINT while the body runs and deliver it (as KeyboardInterrupt, or not at all with
    ``reraise=False``) afterwards; a no-op outside the main thread, where Python delivers no
    signals anyway."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if got and reraise:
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


def _account(res: SweepResult, st: Study, out: Path, done0: np.ndarray) -> None:
    """Blocks done / run, trajectories and compute seconds of this call, from the store's flags
    and ``block_seconds`` (what is on disk, whoever wrote it)."""
    zarr = require_extra("zarr")["zarr"]
    g = zarr.open_group(str(out), mode="r")
    done = np.asarray(g["done"][...]) == 1
    secs = np.asarray(g["block_seconds"][...], dtype=float)
    new = done & ~done0
    res.blocks_done = int(done.sum())
    res.blocks_run = int(new.sum())
    res.trajectories_run = sum(math.prod(block_arrays_shape(st, tuple(int(i) for i in b))) * st.samples
                               for b in np.argwhere(new))
    res.compute_seconds = float(np.nansum(secs[new]))


def sweep(
    study: Study | str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    overwrite: bool = False,
    max_in_flight: int | None = None,
    task_seconds: float = 0.5,
    client_writes: bool = False,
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
        Tasks submitted ahead of the results (default 2 per worker thread, at least 4).
    task_seconds : float, optional
        Target worker time of one task (module docstring); > 0.
    client_writes : bool, optional
        Return the blocks' arrays to the client, which writes them (for workers that do not
        share a filesystem with the store); default: the workers write.
    no_worker_timeout : float, optional
        Give up (status ``"failed"``) when the cluster has had no worker for this many seconds.
    on_block : callable, optional
        Called with each block's summary (``block``, ``seconds``, ``trajectories``,
        ``counts``; with ``arrays`` when the client writes or in-process) as it arrives.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        If the extra is missing, the study is invalid, the store holds another study, the
        scheduler cannot be reached, ``workers`` is negative or ``task_seconds`` is not positive.
    """
    mods = require_extra("dask", "distributed", "xarray", "zarr")
    st = study if isinstance(study, Study) else load_study(study)
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 0):
        raise ValueError(f"workers must be an integer ≥ 0; got {workers!r}")
    if scheduler is not None and workers is not None:
        raise ValueError("give either scheduler (an existing cluster) or workers (a local one), not both")
    if isinstance(task_seconds, bool) or not isinstance(task_seconds, int | float) \
            or not math.isfinite(task_seconds) or task_seconds <= 0:
        raise ValueError(f"task_seconds must be a positive number; got {task_seconds!r}")
    if max_in_flight is not None and (isinstance(max_in_flight, bool) or not isinstance(max_in_flight, int)
                                      or max_in_flight < 1):
        raise ValueError(f"max_in_flight must be an integer ≥ 1; got {max_in_flight!r}")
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
    done0 = done_mask(out)
    blocks = st.blocks()
    pending = [b for b in blocks if not done0[b]]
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
    writer: StoreWriter | None = None
    t_start = [time.perf_counter()]
    seen = [0, 0]  # blocks, trajectories reported so far (progress only; the counts come from disk)

    def _record(items: list[dict[str, Any]]) -> None:
        for r in items:
            if r.get("skipped"):
                continue
            if "arrays" in r:  # the client writes: a block, its seconds and flag whole, or not at all
                assert writer is not None
                with _sigint_deferred():
                    writer.write(r)
            seen[0] += 1
            seen[1] += int(r["trajectories"])
            update(1, seen[1], time.perf_counter() - t_start[0])
            if on_block is not None:
                on_block(r)

    if prog is not None:
        prog.start()
    try:
        if workers == 0:
            res.workers, res.writes = 0, "in-process"
            writer = StoreWriter(st, out)
            t_start[0] = time.perf_counter()
            c0 = time.process_time()
            try:
                for b in pending:
                    _record([run_block(st, b)])
            except KeyboardInterrupt:
                res.status = "interrupted"
            res.seconds = time.perf_counter() - t_start[0]
            res.client_cpu_seconds = time.process_time() - c0
        else:
            res.writes = "client" if client_writes else "workers"
            if client_writes:
                writer = StoreWriter(st, out)
            _run_dask(mods["distributed"], st, out, pending, res, _record, t_start, scheduler, workers,
                      max_in_flight, task_seconds, client_writes, no_worker_timeout, progress)
    finally:
        if prog is not None:
            prog.stop()
    _account(res, st, out, done0)
    if res.status == "complete" and res.blocks_done != res.blocks_total:
        res.status, res.message = "failed", f"{res.blocks_total - res.blocks_done} blocks missing"
    return res


def task_size(remaining: int, threads: int, seconds_per_block: float | None,
              task_seconds: float = 0.5) -> int:
    """Blocks in the next task: ≈ ``task_seconds`` of work, at most ⌈remaining / (4 threads)⌉.

    Parameters
    ----------
    remaining : int
        Blocks not yet submitted (≥ 1).
    threads : int
        Worker threads of the cluster.
    seconds_per_block : float or None
        Measured mean worker seconds per block so far (None before the first result: 1 block).
    task_seconds : float, optional
        Target worker time of a task.

    Returns
    -------
    int
        Between 1 and ``remaining``.
    """
    k = 1 if not seconds_per_block else int(task_seconds / max(seconds_per_block, 1e-9))
    cap = math.ceil(remaining / (4 * max(1, threads)))  # the tail: four tasks per thread left
    return max(1, min(k, cap, remaining))


def local_cluster(n_workers: int, dashboard: bool = False) -> Any:
    """The ``LocalCluster`` a sweep starts: ``n_workers`` single-threaded worker processes on
    127.0.0.1 with :data:`WORKER_ENV` and :data:`LOCAL_DASK_CONFIG`.

    Parameters
    ----------
    n_workers : int
        Worker processes (≥ 1).
    dashboard : bool, optional
        Serve the dashboard on a free port (needs bokeh).

    Returns
    -------
    distributed.LocalCluster

    Raises
    ------
    ValueError
        If the ``[distributed]`` extra is missing.
    """
    distributed = require_extra("dask", "distributed")["distributed"]
    import dask  # a module of the extra, present once require_extra returned

    with dask.config.set(LOCAL_DASK_CONFIG):  # read by the scheduler and passed to the workers
        return distributed.LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:0" if dashboard else None, env=dict(WORKER_ENV),
            silence_logs=40)


def _start_client(distributed: Any, scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """(client, cluster or None): a client of the scheduler, or of a new LocalCluster."""
    import dask  # a module of the extra (checked by the caller)

    if scheduler is None:
        n = workers if workers is not None else max(1, len(os.sched_getaffinity(0)))
        try:
            import bokeh  # noqa: F401 - a dashboard only where bokeh is installed
            dash = True
        except ImportError:
            dash = False
        cluster = local_cluster(n, dashboard=dash)
        try:
            with dask.config.set(LOCAL_DASK_CONFIG):
                return distributed.Client(cluster), cluster
        except Exception:
            cluster.close()
            raise
    if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise ValueError(f"scheduler must be an address like tcp://HOST:PORT; got {scheduler!r}")
    try:
        return distributed.Client(scheduler, timeout=20), None
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None


def _run_dask(distributed: Any, st: Study, out: Path, pending: list[tuple[int, ...]], res: SweepResult,
              record: Callable[[list[dict[str, Any]]], None], t_start: list[float],
              scheduler: str | None, workers: int | None, max_in_flight: int | None,
              task_seconds: float, client_writes: bool, no_worker_timeout: float,
              progress: bool) -> None:
    """Submit the pending blocks as tasks (runs of blocks, bounded window); count each as it
    completes (and write it, when the client writes)."""
    client, cluster = _start_client(distributed, scheduler, workers)
    store = None if client_writes else str(out.resolve())
    run_id = uuid.uuid4().hex[:8]  # a resumed run on the same scheduler gets fresh task keys
    stop_file = None if store is None else str(out.resolve() / f".stop-{run_id}")
    futures: dict[Any, list[tuple[int, ...]]] = {}
    started = False
    try:
        res.dashboard = _dashboard(client)
        if progress and res.dashboard:
            from rich.console import Console

            Console(stderr=True).print(f"Dask dashboard: {res.dashboard}")
        try:
            if cluster is None:
                # an existing cluster: wait (bounded) for a first worker.  Its workers started
                # without us: one compiles (or loads) the kernels first, then the others load them
                # — from the same on-disk cache where they share it; never two first compiles of
                # one kernel at the same time
                client.wait_for_workers(1, timeout=no_worker_timeout)
                t_w = time.perf_counter()
                first = sorted(client.scheduler_info()["workers"])[:1]
                client.run(_worker_setup, st, store, workers=first)
                client.run(_worker_setup, st, store)
                res.warmup_seconds = time.perf_counter() - t_w
            else:
                client.run(_worker_setup, st, store)  # loads what the client compiled
        except StoreAccessError as exc:
            res.status = "failed"
            res.message = (f"{exc}; the workers write the blocks into --out, so it must be on a "
                           "filesystem every worker sees (or pass --client-writes)")
            return
        except ValueError as exc:  # the study's loops, checked on the workers
            res.status, res.message = "failed", f"the workers cannot set up the study: {exc}"
            return
        nthreads = sum(client.nthreads().values()) or 1
        res.workers = nthreads
        window = max_in_flight or max(4, 2 * nthreads)
        todo = deque(pending)
        stats = [0.0, 0]  # worker seconds and blocks reported (the per-block estimate of the sizing)
        t_start[0] = time.perf_counter()
        c0 = time.process_time()
        started = True

        def _submit() -> None:
            if not todo:
                return
            spb = stats[0] / stats[1] if stats[1] else None
            k = task_size(len(todo), nthreads, spb, task_seconds)
            bl = [todo.popleft() for _ in range(k)]
            key = f"sweep-{st.digest[:8]}-{run_id}-{res.tasks}"
            f = client.submit(run_task, st, bl, store, stop_file, pure=False, key=key)
            res.tasks += 1
            futures[f] = bl

        while todo and len(futures) < min(window, nthreads):  # the first wave: one block a task
            _submit()
        last_worker = time.monotonic()
        while futures:
            while todo and len(futures) < window:
                _submit()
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
                bl = futures.pop(f)
                if f.status in ("error", "cancelled"):
                    exc = f.exception() if f.status == "error" else "cancelled by the scheduler"
                    res.status = "failed"
                    res.message = f"blocks {bl}: {type(exc).__name__}: {exc}" if f.status == "error" \
                        else f"blocks {bl}: {exc}"
                    break
                if f.status != "finished":  # its result was on a worker that died since: recomputed
                    futures[f] = bl
                    continue
                try:
                    items = f.result(timeout=60)
                except (TimeoutError, OSError):  # lost again between the check and the fetch
                    futures[f] = bl
                    continue
                f.release()
                record(items)
                for r in items:
                    if not r.get("skipped"):
                        stats[0] += float(r["seconds"])
                        stats[1] += 1
            if res.status == "failed":
                break
        res.seconds = time.perf_counter() - t_start[0]
        res.client_cpu_seconds = time.process_time() - c0
    except KeyboardInterrupt:
        res.status = "interrupted"
        if started:
            res.seconds = time.perf_counter() - t_start[0]
            res.client_cpu_seconds = time.process_time() - c0
    except TimeoutError as exc:
        res.status, res.message = "failed", f"no Dask worker joined within {no_worker_timeout:g} s ({exc})"
    finally:
        with _sigint_deferred(reraise=False):  # a second Ctrl-C must not leave the cluster half shut
            _stop_tasks(distributed, client, futures, stop_file)
            client.close()
            if cluster is not None:
                cluster.close()


def _stop_tasks(distributed: Any, client: Any, futures: dict[Any, Any], stop_file: str | None,
                timeout: float = 30.0) -> None:
    """After an interrupt or a failure: tell the running tasks to stop after their current block
    (the stop file), wait for them (bounded) so that what the result reports is what is on disk,
    then cancel what is left."""
    try:
        if futures and stop_file is not None:
            Path(stop_file).touch()
            with contextlib.suppress(TimeoutError):
                distributed.wait(list(futures), timeout=timeout)
        if futures:
            client.cancel(list(futures))
    except Exception:  # noqa: BLE001 - shutting down after an interrupt or a failure: best effort
        pass
    finally:
        if stop_file is not None:
            with contextlib.suppress(OSError):
                os.remove(stop_file)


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
