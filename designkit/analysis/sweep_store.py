"""The result store of a sweep: one xarray ``Dataset`` in Zarr, written block by block.

Layout.  Every recorded quantity is a variable with the grid axes as dimensions (named after
them, coordinates = the axis values), then ``sample`` (the initial state's index in its set) and,
where needed, ``state`` (the coordinates z₁ … zₙ) and ``time`` (the sample grid).  The Zarr
chunks are the study's blocks (whole ``sample``/``state``/``time`` extents), so the region write
of one block touches its own chunks only.  ``done`` (dims ``<axis>_block``, one chunk per
block) is the explicit per-block flag: a block is written *before* its flag, so a flag = 1 means
its values are on disk, and chunks never written read back as the fill value (NaN, −1; xarray decodes a
missing status as NaN) — never as numbers that look like results.  A block is written by the process
that computed it (a Dask worker, or the client with ``client_writes``) through
:class:`StoreWriter`: each of its Zarr chunks is one file written whole, by the Zarr format 2
specification (the chunk's C-order bytes through the array's compressor, a temporary file renamed
over the old one), ≈ 1 ms of CPU a block of 4096 trajectories against ≈ 10 ms through zarr's own
region writes and ≈ 100 ms through ``Dataset.to_zarr(region=…)`` — which matters when the
workers share the cores.  ``block_seconds`` is the worker's integration time.

Attributes: the study (its text, its digest), problem(s), law(s), observer, versions.  A store
belongs to one study: reopening it with another study is an error, reopening it with the same
study resumes (only blocks whose flag is 0 run), and a finished store is left as it is.
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import threading
from pathlib import Path
from typing import Any

import numba
import numpy as np

import designkit
from designkit.analysis.sweep_study import STATUS_CODES, Study, _loop_parts
from designkit.observers.constant_gain import ConstantGainObserver

__all__ = ["EXTRA_MESSAGE", "require_extra", "open_store", "create_store", "write_block", "StoreWriter",
           "done_mask", "variable_dims", "STORE_FORMAT", "cached_writer", "StoreAccessError"]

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


class StoreAccessError(ValueError):
    """This process cannot write the store (missing, unreadable, or holding another study)."""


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
            raise StoreAccessError(f"cannot open the sweep store {path} for writing on host "
                                   f"{platform.node()}: {type(exc).__name__}: {exc}") from None
        if digest != study.digest:
            raise StoreAccessError(f"the store {path} seen from host {platform.node()} holds another "
                                   f"study (digest {str(digest)[:12]}…, expected {study.digest[:12]}…)")
        self.arrays = {r: self.group[r] for r in study.record}
        self.done = self.group["done"]
        self.seconds = self.group["block_seconds"]
        names = [*study.record, "block_seconds", "done"]
        files = {nm: _ChunkFiles.of(Path(path) / nm) for nm in names}
        # every array of the store a plain Zarr v2 directory array: write its chunk files directly
        self.files: dict[str, _ChunkFiles] | None = \
            files if all(f is not None for f in files.values()) else None  # type: ignore[misc]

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
        if self.files is not None:
            v = self.files["done"].read(block)
            return v is not None and bool(v.ravel()[0] == 1)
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
        one_shape = (1,) * len(block)
        secs = np.full(one_shape, float(result["seconds"]))
        flag = np.ones(one_shape, dtype=np.int8)
        if self.files is not None:  # ≈ 0.3 ms an array against ≈ 1.2 ms through zarr's event loop
            for r, a in result["arrays"].items():
                self.files[r].write(block, a)
            self.files["block_seconds"].write(block, secs)
            self.files["done"].write(block, flag)  # last: a flag = 1 means the values are there
            return
        region = tuple(self.study.block_slices(block).values())
        for r, a in result["arrays"].items():
            self.arrays[r][region] = a
        one = tuple(slice(i, i + 1) for i in block)
        self.seconds[one] = secs
        self.done[one] = flag


class _ChunkFiles:
    """Whole-chunk writes and reads of one Zarr format 2 array in a directory store, by the format's
    specification: the chunk (i, j, …) is the file ``i.j.…`` holding the compressor's encoding of
    the chunk's C-order bytes; an edge chunk is stored full size, padded with the fill value.  A
    chunk is written to a temporary file and renamed over the old one (atomic on POSIX), so a reader
    or a killed writer never sees half a chunk."""

    def __init__(self, directory: Path, meta: dict[str, Any]) -> None:
        import numcodecs  # zarr's own codec library (a dependency of zarr)

        self.dir = directory
        self.chunks = tuple(int(c) for c in meta["chunks"])
        self.dtype = np.dtype(meta["dtype"])
        fill = meta["fill_value"]
        self.fill = float("nan") if fill == "NaN" else fill
        self.codec = None if meta["compressor"] is None else numcodecs.get_codec(meta["compressor"])

    @classmethod
    def of(cls, directory: Path) -> _ChunkFiles | None:
        """The writer of the array in ``directory``, or None when it is not a plain v2 array
        (another format, filters, Fortran order, '/' keys, a non-directory store)."""
        try:
            meta = json.loads((directory / ".zarray").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        plain = (meta.get("zarr_format") == 2 and not meta.get("filters") and meta.get("order") == "C"
                 and meta.get("dimension_separator", ".") == ".")
        return cls(directory, meta) if plain else None

    def _key(self, block: tuple[int, ...]) -> Path:
        idx = (*block, *(0,) * (len(self.chunks) - len(block)))  # sample/state/time: one chunk each
        return self.dir / (".".join(map(str, idx)) or "0")

    def write(self, block: tuple[int, ...], data: np.ndarray) -> None:
        """Write the chunk of ``block`` (``data`` of the block's shape, at most the chunk's)."""
        a = np.asarray(data, dtype=self.dtype)
        if a.shape != self.chunks:
            full = np.full(self.chunks, self.fill, dtype=self.dtype)
            full[tuple(slice(0, n) for n in a.shape)] = a
            a = full
        buf = np.ascontiguousarray(a)
        enc = self.codec.encode(buf) if self.codec is not None else buf.tobytes()
        path = self._key(block)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_bytes(bytes(enc))
        os.replace(tmp, path)

    def read(self, block: tuple[int, ...]) -> np.ndarray | None:
        """The chunk of ``block``, or None when it was never written."""
        try:
            raw = self._key(block).read_bytes()
        except FileNotFoundError:
            return None
        dec = self.codec.decode(raw) if self.codec is not None else raw
        return np.frombuffer(dec, dtype=self.dtype).reshape(self.chunks)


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
