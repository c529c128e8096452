"""The result store of a sweep: one xarray ``Dataset`` in Zarr, written block by block.

Layout.  Every recorded quantity is a variable with the grid axes as dimensions (named after
them, coordinates = the axis values), then ``sample`` (the initial state's index in its set) and,
where needed, ``state`` (the coordinates z₁ … zₙ) and ``time`` (the sample grid).  The Zarr
chunks are the study's blocks (whole ``sample``/``state``/``time`` extents), so the region write
of one block touches its own chunks only.  ``done`` (dims ``<axis>_block``, one chunk per
block) is the explicit per-block flag: a block is written *before* its flag, so a flag = 1 means
its values are on disk, and chunks never written read back as the fill value (NaN, −1; xarray decodes a
missing status as NaN) — never as numbers that look like results.  Region writes go straight to
the Zarr arrays (:class:`StoreWriter`, ≈ 2 ms a block against ≈ 100 ms through
``Dataset.to_zarr(region=…)``, which matters when the client shares the cores with the workers).
``block_seconds`` is the worker's integration time.

Attributes: the study (its text, its digest), problem(s), law(s), observer, versions.  A store
belongs to one study: reopening it with another study is an error, reopening it with the same
study resumes (only blocks whose flag is 0 run), and a finished store is left as it is.
"""

from __future__ import annotations

import importlib
import json
import platform
from pathlib import Path
from typing import Any

import numba
import numpy as np

import designkit
from designkit.analysis.sweep_study import STATUS_CODES, Study, _loop_parts
from designkit.observers.constant_gain import ConstantGainObserver

__all__ = ["EXTRA_MESSAGE", "require_extra", "open_store", "create_store", "write_block", "StoreWriter",
           "done_mask", "variable_dims", "STORE_FORMAT", "cached_writer"]

EXTRA_MESSAGE = ("sweeps need the optional dependencies dask, distributed, xarray and zarr: "
                 "pip install 'designkit[distributed]'")
STORE_FORMAT = "designkit-sweep/1"


def require_extra(*names: str) -> dict[str, Any]:
    """Import the ``[distributed]`` extra's modules, or raise one ValueError naming the extra.

    Parameters
    ----------
    *names : str
        Module names (default: dask, distributed, xarray, zarr).

    Returns
    -------
    dict
        Module name → module.

    Raises
    ------
    ValueError
        If one of them is not installed (the message names the extra).
    """
    mods = {}
    for nm in names or ("dask", "distributed", "xarray", "zarr"):
        try:
            mods[nm] = importlib.import_module(nm)
        except ImportError as exc:
            raise ValueError(f"{EXTRA_MESSAGE} ({exc.name or nm} is not installed)") from None
    return mods


def variable_dims(study: Study, name: str) -> tuple[str, ...]:
    """Dimensions of a recorded variable: the grid axes, ``sample`` and its own trailing dims.

    Parameters
    ----------
    study : Study
        The study.
    name : str
        A recorded quantity (:data:`~designkit.analysis.sweep_study.RECORDABLE`).

    Returns
    -------
    tuple of str
    """
    tail = {"final_z": ("state",), "final_zhat": ("state",), "initial_z": ("state",),
            "initial_zhat": ("state",), "samples": ("time", "state")}.get(name, ())
    return (*study.dims, "sample", *tail)


def _dtype(name: str) -> tuple[Any, Any]:
    if name == "status":
        return np.int8, -1
    if name == "n_accepted":
        return np.int64, -1
    return np.float64, np.nan


def _versions(mods: dict[str, Any]) -> dict[str, str]:
    v = {"designkit": designkit.__version__, "numpy": np.__version__, "numba": numba.__version__,
         "python": platform.python_version()}
    for nm, m in mods.items():
        v[nm] = getattr(m, "__version__", "?")
    return v


def _attrs(study: Study, mods: dict[str, Any]) -> dict[str, Any]:
    """JSON-encoded descriptions of the problems, laws and observer of the grid, and versions."""
    laws: dict[str, Any] = {}
    probs: dict[str, Any] = {}
    obs: dict[str, Any] = {}
    for pv in study.axes.get("problem", (study.base["problem"],)):
        for uv in study.axes.get("u_max", (study.base["u_max"],)):
            for lv in study.axes.get("law", (study.base["law"],)):
                prob, law = _loop_parts(study, {"problem": pv, "u_max": uv, "law": lv})
                key = f"{pv}|u_max={uv:g}|{lv}"
                laws[key] = law.to_dict()
                probs[f"{pv}|u_max={uv:g}"] = prob.to_dict()
                obs[f"{pv}|u_max={uv:g}"] = ConstantGainObserver.paper(prob.system).to_dict()
    status_flags = sorted(STATUS_CODES.items(), key=lambda kv: kv[1])
    return {
        "format": STORE_FORMAT,
        "study_name": study.name,
        "study_digest": study.digest,
        "study_file": study.source,
        "study": json.dumps(study.to_dict(), default=list),
        "problem": json.dumps(probs, default=str),
        "law": json.dumps(laws, default=str),
        "observer": json.dumps(obs, default=str),
        "versions": json.dumps(_versions(mods)),
        "status_codes": json.dumps(dict(status_flags)),
        "n_blocks": study.n_blocks,
        "block_dims": json.dumps([f"{d}_block" for d in study.dims]),
    }


def create_store(study: Study, path: str | Path) -> None:
    """Write the template of the study's dataset (metadata, coordinates, no data) to ``path``.

    Parameters
    ----------
    study : Study
        The study.
    path : str or Path
        The Zarr store (a directory).

    Raises
    ------
    ValueError
        If the extra is missing.
    """
    mods = require_extra("dask", "xarray", "zarr")
    da, xr = importlib.import_module("dask.array"), mods["xarray"]
    n = study.n_state
    S = study.samples
    sizes = dict(zip(study.dims, study.shape, strict=True))
    sizes.update({"sample": S, "state": n, "time": len(study.t_eval or ())})
    chunks_of = dict(study.chunks)
    chunks_of.update({"sample": S, "state": n, "time": max(1, sizes["time"])})
    data_vars: dict[str, Any] = {}
    encoding: dict[str, Any] = {}
    for r in study.record:
        dims = variable_dims(study, r)
        dt, fill = _dtype(r)
        shape = tuple(sizes[d] for d in dims)
        ch = tuple(chunks_of[d] for d in dims)
        data_vars[r] = (dims, da.full(shape, fill, dtype=dt, chunks=ch))
        encoding[r] = {"chunks": ch, "_FillValue": fill}
    bdims = tuple(f"{d}_block" for d in study.dims)
    bshape = study.block_grid
    data_vars["done"] = (bdims, da.zeros(bshape, dtype=np.int8, chunks=(1,) * len(bshape)))
    encoding["done"] = {"chunks": (1,) * len(bshape), "_FillValue": 0}
    data_vars["block_seconds"] = (bdims, da.full(bshape, np.nan, chunks=(1,) * len(bshape)))
    encoding["block_seconds"] = {"chunks": (1,) * len(bshape), "_FillValue": np.nan}
    coords: dict[str, Any] = {}
    for d, vals in study.axes.items():
        coords[d] = (d, np.array(vals, dtype=str if d in ("law", "problem", "set") else float))
    coords["sample"] = ("sample", np.arange(S))
    coords["state"] = ("state", np.array([f"z{i + 1}" for i in range(n)]))
    if study.t_eval is not None:
        coords["time"] = ("time", np.array(study.t_eval, dtype=float))
    ds = xr.Dataset(data_vars, coords=coords, attrs=_attrs(study, mods))
    ds["status"].attrs.update({"flag_values": list(STATUS_CODES.values()),
                               "flag_meanings": " ".join(STATUS_CODES), "missing_value": -1})
    # Zarr format 2: string coordinates and consolidated metadata are part of its specification
    ds.to_zarr(str(path), mode="w-", compute=False, encoding=encoding, consolidated=True, zarr_format=2)


def open_store(path: str | Path) -> Any:
    """Open a sweep store as an xarray Dataset (lazy, dask-backed).

    Parameters
    ----------
    path : str or Path
        The Zarr store.

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    ValueError
        If the extra is missing, or ``path`` is not a designkit sweep store.
    """
    xr = require_extra("xarray", "zarr")["xarray"]
    p = Path(path)
    if not p.exists():
        raise ValueError(f"store not found: {p}")
    try:
        ds = xr.open_zarr(str(p), consolidated=None)
    except Exception as exc:  # noqa: BLE001 - any zarr/xarray failure means: not a readable store
        raise ValueError(f"{p} is not a readable Zarr store: {type(exc).__name__}: {exc}") from None
    if ds.attrs.get("format") != STORE_FORMAT:
        raise ValueError(f"{p} is not a designkit sweep store (format {ds.attrs.get('format')!r})")
    return ds


def done_mask(path: str | Path) -> np.ndarray:
    """The per-block done flags of the store, as a boolean array of the block grid.

    Parameters
    ----------
    path : str or Path
        The Zarr store.

    Returns
    -------
    ndarray of bool
    """
    ds = open_store(path)
    return np.asarray(ds["done"].values) == 1


class StoreWriter:
    """Region writes of finished blocks into a store created by :func:`create_store`.

    The Zarr arrays are opened once; a block's region is assigned array by array (its own
    chunks only), then its ``block_seconds`` and, last, its ``done`` flag.

    Parameters
    ----------
    study : Study
        The study.
    path : str or Path
        The Zarr store.

    Raises
    ------
    ValueError
        If the extra is missing.
    """

    def __init__(self, study: Study, path: str | Path) -> None:
        zarr = require_extra("zarr")["zarr"]
        self.study = study
        try:
            self.group = zarr.open_group(str(path), mode="r+")
            digest = self.group.attrs.get("study_digest")
        except Exception as exc:  # noqa: BLE001 - any zarr failure: this process cannot write it
            raise ValueError(f"cannot open the sweep store {path} for writing on host "
                             f"{platform.node()}: {type(exc).__name__}: {exc}") from None
        if digest != study.digest:
            raise ValueError(f"the store {path} seen from host {platform.node()} holds another study "
                             f"(digest {str(digest)[:12]}…, expected {study.digest[:12]}…)")
        self.arrays = {r: self.group[r] for r in study.record}
        self.done = self.group["done"]
        self.seconds = self.group["block_seconds"]

    def is_done(self, block: tuple[int, ...]) -> bool:
        """Whether the block's done flag is set on disk (its values are there).

        Parameters
        ----------
        block : tuple of int
            The block index.

        Returns
        -------
        bool
        """
        one = tuple(slice(i, i + 1) for i in block)
        return bool(np.asarray(self.done[one]).ravel()[0] == 1)

    def write(self, result: dict[str, Any]) -> None:
        """Write one block (the output of :func:`~designkit.analysis.sweep_study.run_block`).

        Parameters
        ----------
        result : dict
            ``block``, ``arrays`` and ``seconds`` of the block.
        """
        block = tuple(result["block"])
        region = tuple(self.study.block_slices(block).values())
        for r, a in result["arrays"].items():
            self.arrays[r][region] = a
        one = tuple(slice(i, i + 1) for i in block)
        self.seconds[one] = np.full((1,) * len(block), float(result["seconds"]))
        self.done[one] = np.ones((1,) * len(block), dtype=np.int8)


_WRITERS: dict[tuple[str, str], StoreWriter] = {}


def cached_writer(study: Study, path: str | Path) -> StoreWriter:
    """The :class:`StoreWriter` of ``(path, study)`` in this process, opened once (a Dask worker
    writes the blocks of its tasks through it: no reopening of the store per task).

    Parameters
    ----------
    study : Study
        The study.
    path : str or Path
        The Zarr store created by :func:`create_store`.

    Returns
    -------
    StoreWriter

    Raises
    ------
    ValueError
        If this process cannot open the store for writing, or it holds another study.
    """
    key = (str(Path(path).resolve()), study.digest)
    w = _WRITERS.get(key)
    if w is None:
        if len(_WRITERS) >= 16:
            _WRITERS.pop(next(iter(_WRITERS)))
        w = _WRITERS[key] = StoreWriter(study, path)
    return w


def write_block(study: Study, path: str | Path, result: dict[str, Any]) -> None:
    """Write one block into the store (opens it; :class:`StoreWriter` keeps it open).

    Parameters
    ----------
    study : Study
        The study.
    path : str or Path
        The Zarr store created by :func:`create_store`.
    result : dict
        The output of :func:`~designkit.analysis.sweep_study.run_block`.
    """
    StoreWriter(study, path).write(result)
