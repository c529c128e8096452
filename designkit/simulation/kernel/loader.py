"""Loading and running the generated kernels: the on-disk module cache, compilation under a file
lock, and the worker threads that pull chunks of the batch.

The gain of the observer reaches the kernel as data: ``kp`` = (K₀, K₁) flattened row-major, and
α per trajectory, so the kernel evaluates K(α) = K₀ + α K₁ of (6) in its right-hand side.  The
kernel is generated once per loop *structure* (:func:`_module_for` keys on A, B, b, C, the law and
the monitor, not on the gain), so a new gain costs no compile.  The Kalman-like
observer (K1)–(K2) uses the same door: ``kp`` = (θ,), the n(n+1)/2 entries of S are states of Y
after ẑ, and the generated right-hand side solves S w = C'(Cẑ − s) by an unrolled Cholesky
factorization (:mod:`designkit.simulation.kernel.codegen`), without touching the step control,
events or noise.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from designkit.observers.kalman import sym_to_vec
from designkit.simulation.kernel.codegen import kernel_source_for
from designkit.simulation.kernel.templates import LANES
from designkit.simulation.kernel.templates import OUT as _OUT
from designkit.simulation.spec import LoopSpec, Options

__all__ = ["integrate_compiled", "compile_kernel", "cache_dir", "n_threads"]

_LOADED: dict[str, Any] = {}  # in-process memo of imported kernel modules (by source hash)
_BY_STRUCTURE: dict[tuple, Any] = {}


def cache_dir() -> Path:
    """Directory of the generated kernel modules (numba caches their machine code next to them).

    ``$DESIGNKIT_CACHE_DIR/simkernels``, else ``$XDG_CACHE_HOME/designkit/simkernels`` or
    ``~/.cache/designkit/simkernels``; the system's temporary directory when that is not writable.
    """
    env = os.environ.get("DESIGNKIT_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "designkit"
    d = base / "simkernels"
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / ".probe"
        probe.touch()
        return d
    except OSError:
        d = Path(tempfile.gettempdir()) / "designkit-simkernels"
        d.mkdir(parents=True, exist_ok=True)
        return d


def _load_module(source: str) -> Any:
    key = hashlib.sha256(source.encode()).hexdigest()[:20]
    if key in _LOADED:
        return _LOADED[key]
    d = cache_dir()
    name = f"dk_sim_{key}"
    path = d / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = d / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(source)
        os.replace(tmp, path)
    modname = f"designkit_simkernels.{name}"
    spec = importlib.util.spec_from_file_location(modname, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    spec.loader.exec_module(mod)
    _LOADED[key] = mod
    return mod


def _module_for(spec: LoopSpec, monitor: tuple[str, np.ndarray] | None, method: str = "dopri5") -> Any:
    msrc = None if monitor is None else monitor[0]
    key = (
        method,
        spec.mode,
        spec.fi,
        spec.n,
        spec.p,
        spec.A.tobytes(),
        spec.B.tobytes(),
        spec.b.tobytes(),
        spec.b_u.tobytes(),
        spec.C.tobytes(),
        spec.law.kernel_source,
        spec.law.kernel_params,
        msrc,
        spec.kalman,
    )
    mod = _BY_STRUCTURE.get(key)
    if mod is None:  # generating the source costs ~ms: remember it per loop structure
        mod = _load_module(kernel_source_for(spec, msrc, method))
        _BY_STRUCTURE[key] = mod
    return mod


def n_threads() -> int:
    """Worker threads of the compiled path: ``$DESIGNKIT_SIM_THREADS`` or the usable CPU count."""
    env = os.environ.get("DESIGNKIT_SIM_THREADS")
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def _run_chunks(run_chunk: Any, N: int, args: tuple) -> None:
    """Split [0, N) into chunks of whole lane blocks and let worker threads pull them (the kernel
    releases the GIL), so a chunk of hard trajectories does not leave the other core idle."""
    nth = n_threads()
    if N <= 2 * LANES or nth == 1:
        run_chunk(0, N, *args)
        return
    n_chunks = int(min(max(2 * nth, math.ceil(N / (8 * LANES))), 16 * nth))
    bounds = [(c * N) // n_chunks for c in range(n_chunks + 1)]
    lock = threading.Lock()
    nxt = [0]
    errors: list[BaseException] = []

    def worker() -> None:
        while True:
            with lock:
                c = nxt[0]
                nxt[0] += 1
            if c >= n_chunks or errors:
                return
            try:
                run_chunk(bounds[c], bounds[c + 1], *args)
            except BaseException as exc:  # pragma: no cover - re-raised below
                errors.append(exc)
                return

    threads = [threading.Thread(target=worker) for _ in range(min(nth, n_chunks))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]


def integrate_compiled(
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    monitor: tuple[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Integrate the batch with the generated numba kernel; same outputs as ``integrate_numpy``.

    Parameters
    ----------
    spec : LoopSpec
        The loop; K₀, K₁ (the observer's) reach the kernel as the data array ``kp``.
    opts : Options
        Integration and event options.
    Y0 : (N, ns) ndarray
        Initial states.
    alpha : (N,) ndarray
        α per trajectory.
    monitor : (source, params) or None
        A parsed monitor (compiled into the module).

    Returns
    -------
    dict
        The raw arrays of :func:`designkit.simulation.numpy_path.integrate_numpy`.

    Raises
    ------
    ImportError
        If the generated module cannot import numba.
    """
    mod = _module_for(spec, monitor, opts.method)
    if not getattr(mod, "_dk_ready", False):
        _warm_up(mod, spec, monitor, opts.method)
    return _run(mod, spec, opts, Y0, alpha, monitor)


def _tiny_options(spec: LoopSpec, method: str) -> Options:
    return Options(
        t_final=1e-3,
        rtol=1e-6,
        atol=1e-6,
        h0=1e-3,
        h_min=1e-15,
        max_steps=10,
        box=1e9,
        target_tol=1e-30,
        eps_tol=1e-30,
        stop_on_target=False,
        noise_sigma=0.0,
        bias=np.zeros(spec.p),
        seed=0,
        noise_dt=1.0,
        t_eval=None,
        method=method,
    )


def _warm_up(mod: Any, spec: LoopSpec, monitor: tuple[str, np.ndarray] | None, method: str) -> None:
    """Compile the kernel (or load numba's cache) under an exclusive file lock, so that concurrent
    processes (pytest-xdist workers, parallel scripts) compile each kernel once and share it."""
    n = spec.n
    Y0 = np.zeros((1, spec.ns))
    Y0[0, :n] = spec.problem.z_target
    if spec.mode == "coupled":
        Y0[0, n : 2 * n] = spec.problem.z_target
    if spec.n_extra:  # the Kalman-like S(0) (a zero S has no Cholesky factor)
        Y0[0, 2 * n : 2 * n + spec.n_extra] = sym_to_vec(spec.observer.S0)
    lock_path = Path(mod.__file__).with_suffix(".lock")
    try:
        import fcntl

        with open(lock_path, "a+") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                _run(mod, spec, _tiny_options(spec, method), Y0, np.ones(1), monitor)
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
    except (ImportError, OSError):  # pragma: no cover - no flock: compile without the lock
        _run(mod, spec, _tiny_options(spec, method), Y0, np.ones(1), monitor)
    mod._dk_ready = True


def _run(
    mod: Any,
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    monitor: tuple[str, np.ndarray] | None,
) -> dict[str, np.ndarray]:
    N, ns = Y0.shape
    cf = np.array(
        [
            opts.t_final,
            opts.rtol,
            opts.atol,
            0.0 if opts.h0 is None else float(opts.h0),  # 0: Hairer's starting step (_hinit)
            opts.h_min,
            float(opts.max_steps),
            opts.box,
            float(spec.target[0]),
            float(spec.target[1]),
            opts.target_tol,
            opts.eps_tol,
            1.0 if opts.stop_on_target else 0.0,
            opts.noise_sigma,
            opts.noise_dt,
        ]
    )
    lp = np.array(spec.law.kernel_params, dtype=float) if spec.law.kernel_params else np.zeros(1)
    mp = monitor[1] if monitor is not None else np.zeros(1)
    te = opts.t_eval
    do_s = te is not None
    t_eval = te.astype(float) if do_s else np.zeros(1)
    o_f = np.full((N, len(_OUT)), np.nan)
    o_y = np.full((N, ns), np.nan)
    o_s = np.full((N, t_eval.size, ns), np.nan) if do_s else np.zeros((1, 1, ns))
    args = (
        np.ascontiguousarray(Y0, dtype=float),
        np.ascontiguousarray(alpha, dtype=float),
        cf,
        np.ascontiguousarray(opts.bias, dtype=float),
        int(opts.seed) & 0x7FFFFFFFFFFFFFFF,
        lp,
        spec.kernel_data,
        mp,
        t_eval,
        do_s,
        o_f,
        o_y,
        o_s,
    )
    _run_chunks(mod.run_chunk, N, args)
    ix = {nm: i for i, nm in enumerate(_OUT)}
    return {
        "Y": o_y,
        "t": o_f[:, ix["T_END"]],
        "status": o_f[:, ix["STATUS"]].astype(np.int64),
        "time_to_target": o_f[:, ix["TTT"]],
        "max_eps": o_f[:, ix["MAXEPS"]],
        "max_monitor": o_f[:, ix["MAXMON"]],
        "n_accepted": o_f[:, ix["NACC"]].astype(np.int64),
        "n_rejected": o_f[:, ix["NREJ"]].astype(np.int64),
        "n_stiff": o_f[:, ix["NSTIFF"]].astype(np.int64),
        "n_sign_changes": o_f[:, ix["NSIGN"]].astype(np.int64),
        "samples": o_s if do_s else None,
    }


def compile_kernel(
    spec: LoopSpec, monitor: tuple[str, np.ndarray] | None = None, method: str = "dopri5"
) -> float:
    """Compile (or load from the on-disk cache) the kernel of ``spec``; returns the seconds it took.

    After the first call in a process the kernel is in memory and this returns ≈ 0.

    Parameters
    ----------
    spec : LoopSpec
        The loop whose kernel to build.
    monitor : (source, params) or None
        A monitor compiled into the module.
    method : str
        ``"dopri5"`` or ``"dop853"`` (one module per pair).

    Returns
    -------
    float
        Wall seconds spent.
    """
    t0 = time.perf_counter()
    mod = _module_for(spec, monitor, method)
    if not getattr(mod, "_dk_ready", False):
        _warm_up(mod, spec, monitor, method)
    return time.perf_counter() - t0
