"""Cell certificates on the sweep's Dask client: an executor adapter for the cell engine.

The interval-cell engine (:func:`designkit.certificates.cells.certify_lyapunov_cells`) evaluates
each refinement level of its dyadic tiling as independent batches of cells when it is given an
``executor`` — any object whose ``map(fn, items)`` returns the results in the order of ``items``
(a :class:`concurrent.futures.Executor` does).  :class:`DaskCellExecutor` is that object for a
Dask ``Client``: the batches become tasks on the cluster that runs the sweeps.  Every cell's
enclosure is computed elementwise, so the certificate is the same, cell by cell and bit by bit,
as the single-process one.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

from designkit.analysis.sweep_store import require_extra
from designkit.certificates.cells import cells_on

__all__ = ["DaskCellExecutor", "dask_cell_executor", "cells_on_cluster"]


class DaskCellExecutor:
    """``map(fn, items)`` on a Dask client, results in order (the cell engine's executor).

    Parameters
    ----------
    client : distributed.Client
        A connected client.

    Attributes
    ----------
    n_tasks : int
        Tasks submitted so far (one per cell batch).
    """

    def __init__(self, client: Any) -> None:
        self.client = client
        self.n_tasks = 0

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """Run ``fn`` on every item as a Dask task and return the results in order.

        Parameters
        ----------
        fn : callable
            A picklable function of one argument.
        items : iterable
            Its arguments.

        Returns
        -------
        list
            ``[fn(x) for x in items]``, computed on the cluster.
        """
        seq = list(items)
        tag = uuid.uuid4().hex[:8]
        futs = self.client.map(fn, seq, pure=False, key=[f"cells-{tag}-{i}" for i in range(len(seq))])
        self.n_tasks += len(seq)
        return self.client.gather(futs)


@contextmanager
def dask_cell_executor(scheduler: str | None = None, workers: int | None = None
                       ) -> Iterator[DaskCellExecutor]:
    """A :class:`DaskCellExecutor` on an existing scheduler, or on a ``LocalCluster``.

    Parameters
    ----------
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running scheduler; None: a ``LocalCluster`` on 127.0.0.1.
    workers : int, optional
        Worker processes of the ``LocalCluster`` (default one per core).

    Yields
    ------
    DaskCellExecutor

    Raises
    ------
    ValueError
        If the ``[distributed]`` extra is missing or the scheduler cannot be reached.
    """
    distributed = require_extra("distributed")["distributed"]
    cluster = None
    if scheduler is None:
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None, silence_logs=40)
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(scheduler, timeout=20)
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
    try:
        yield DaskCellExecutor(client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextmanager
def cells_on_cluster(scheduler: str, batch_cells: int) -> Iterator[DaskCellExecutor]:
    """Inside the block every cell certificate evaluates its refinement levels on the Dask
    scheduler ``scheduler`` in batches of ``batch_cells`` cells
    (:func:`designkit.certificates.cells.cells_on` with a :class:`DaskCellExecutor`).

    Parameters
    ----------
    scheduler : str
        ``tcp://HOST:PORT`` of a running scheduler.
    batch_cells : int
        Cells per task.

    Yields
    ------
    DaskCellExecutor

    Raises
    ------
    ValueError
        If the address is not an address, the extra is missing or the scheduler cannot be reached.
    """
    if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise ValueError(f"--scheduler must be an address like tcp://HOST:PORT; got {scheduler!r}")
    with dask_cell_executor(scheduler) as ex, cells_on(ex, batch_cells):
        yield ex
