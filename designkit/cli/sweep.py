"""``designkit sweep``: run a design study on Dask distributed into a Zarr store; plot a store.

``designkit sweep STUDY.toml --out STORE.zarr [--scheduler tcp://HOST:PORT | --workers N] [--json]``
runs (or resumes) the study; ``designkit sweep plot STORE [--x alpha --y psi] [--out FIG.png]``
draws the heat maps of converged / bounded fraction and median time.

Exit status: 0 complete, 2 bad input (a one-line message; also when the ``[distributed]`` extra
is missing), 1 failed, 130 interrupted (rerun the same command to resume).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import typer
from rich.table import Table

from designkit.cli.common import console, err_console, print_json, user_errors

_HELP = ("Run a design study (STUDY.toml: grid axes, initial-state sets, what to record) on Dask "
         "distributed into an xarray/Zarr store, resumably; or 'plot STORE' for its heat maps "
         "(its --json prints the plotted arrays: x, y, x_values, y_values, converged_fraction, "
         "bounded_fraction, median_time, figure).\n\n"
         "JSON keys: store, status (complete, interrupted or failed), blocks_done, blocks_total, "
         "blocks_run, blocks_skipped, trajectories_run, seconds, compute_seconds, warmup_seconds, "
         "trajectories_per_second, variables, workers, dashboard, message, tasks (Dask tasks "
         "submitted), writes (workers, client or in-process), client_cpu_seconds (this process's CPU "
         "time during the run: the client and a LocalCluster's scheduler).")


_SELECT = typer.Option(None, "--select", help="plot: AXIS=VALUE fixing another axis (repeatable; "
                       "unselected axes are pooled).")


def _library() -> Any:
    """The library functions this command runs, imported when it runs."""
    # lazy: the sweep imports the simulator (numba), xarray and dask, off `designkit --help`
    from designkit.analysis import sweep, sweep_plot

    return SimpleNamespace(sweep=sweep.sweep, plot_heatmaps=sweep_plot.plot_heatmaps)


def _select(items: list[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for it in items or []:
        if "=" not in it:
            raise ValueError(f"--select takes AXIS=VALUE; got {it!r}")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def sweep_cmd(
    target: str = typer.Argument(..., help="The study file (STUDY.toml), or 'plot'."),
    store: str = typer.Argument(None, help="With 'plot': the store to draw."),
    out: str = typer.Option(None, "--out", help="The Zarr store to write (run; required), or the figure "
                            "file (plot; default STORE_heatmap.png next to the store)."),
    scheduler: str = typer.Option(None, "--scheduler", help="Address tcp://HOST:PORT of a running Dask "
                                  "scheduler (default: a LocalCluster, one worker per core)."),
    workers: int = typer.Option(None, "--workers", help="Worker processes of the LocalCluster; 0 runs "
                                "the blocks in this process (no cluster)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Delete an existing store first."),
    client_writes: bool = typer.Option(False, "--client-writes", help="The client writes every block "
                                       "(for workers that do not see --out on a shared filesystem; "
                                       "default: each worker writes its own blocks)."),
    x: str = typer.Option("alpha", "--x", help="plot: the axis of the columns."),
    y: str = typer.Option("psi", "--y", help="plot: the axis of the rows."),
    select: list[str] = _SELECT,
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Run a design study on Dask distributed (results in xarray/Zarr, resumable), or plot a store.

    Parameters
    ----------
    target : str
        The study file, or ``plot``.
    store : str
        With ``plot``: the store to draw.
    out : str
        The Zarr store to write (run), or the figure file (plot).
    scheduler : str
        Address of a running Dask scheduler (run).
    workers : int
        Worker processes of a LocalCluster; 0: in-process (run).
    overwrite : bool
        Delete an existing store first (run).
    client_writes : bool
        The client writes the blocks instead of the workers (run).
    x, y : str
        Axes of the columns and rows (plot).
    select : list of str
        ``AXIS=VALUE`` fixing other axes (plot).
    json_out : bool
        Machine-readable output.
    """
    if target == "plot":
        _plot(store, out, x, y, select, json_out)
        return
    sweep = _library().sweep

    with user_errors():
        if store is not None:
            raise ValueError(f"unexpected argument {store!r}: the store is given with --out")
        if out is None:
            raise ValueError("--out STORE.zarr is required (the Zarr store to write)")
        if client_writes and workers == 0:
            raise ValueError("--client-writes is for a cluster; --workers 0 runs in this process")
        res = sweep(target, out, scheduler=scheduler, workers=workers, overwrite=overwrite,
                    progress=not json_out, client_writes=client_writes)
    if json_out:
        print_json(res.to_dict())
    else:
        t = Table(title=f"sweep → {res.store}")
        t.add_column("quantity")
        t.add_column("value")
        t.add_row("status", res.status)
        t.add_row("blocks done / total", f"{res.blocks_done} / {res.blocks_total}")
        t.add_row("blocks run now / already on disk", f"{res.blocks_run} / {res.blocks_skipped}")
        t.add_row("trajectories run", f"{res.trajectories_run:,}")
        if res.trajectories_run:
            where = f"{res.workers} worker threads" if res.workers else "in-process"
            t.add_row("throughput", f"{res.trajectories_per_second:,.0f} trajectories/s ({where})")
            if res.tasks:
                t.add_row("tasks / blocks written by", f"{res.tasks} / {res.writes}")
        t.add_row("variables", ", ".join(res.variables))
        if res.dashboard:
            t.add_row("dashboard", res.dashboard)
        console.print(t)
        if res.message:
            err_console.print(res.message)
    if res.status == "interrupted":
        err_console.print("interrupted: rerun the same command to complete the missing blocks")
        raise typer.Exit(code=130)
    if res.status != "complete":
        raise typer.Exit(code=1)


def _plot(store: str | None, out: str | None, x: str, y: str, select: list[str] | None,
          json_out: bool) -> None:
    plot_heatmaps = _library().plot_heatmaps

    with user_errors():
        if store is None:
            raise ValueError("usage: designkit sweep plot STORE [--x AXIS --y AXIS] [--out FIG.png]")
        fig = out if out is not None else str(Path(store).with_suffix("")) + "_heatmap.png"
        res = plot_heatmaps(store, fig, x=x, y=y, select=_select(select))
    if json_out:
        print_json(res)
        return
    err_console.print(f"heat maps ({res['x']} × {res['y']}, {res['blocks_done']}/{res['blocks_total']} "
                      f"blocks) written to {res['figure']}")


def register(app: typer.Typer) -> None:
    """Add ``designkit sweep`` to the CLI.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("sweep", help=_HELP)(sweep_cmd)
