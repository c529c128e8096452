"""Design studies as data: a grid of closed loops (7) × initial-state sets, split into blocks.

A *study* is a TOML file (parsed by a whitelist, never evaluated) naming

* the loop: problem, feedback law λ, observer (the paper's family K(α) = K₀ + α K₁ of
  Section 2.2, :class:`~designkit.observers.constant_gain.ConstantGainObserver`), horizon T,
  event tolerances and the Runge–Kutta pair;
* the **grid axes** (``[axes]``): any of ``alpha`` (α > 0 of (6)), ``psi`` (the initial-error
  radius ψ of Section 3.3: ‖ε(0)‖ ≤ ψ), ``radius`` (the radius R of the disk of initial plant
  states), ``u_max``, ``law``, ``problem``, ``noise_sigma``; several ``[[initial_states]]`` sets
  add an axis ``set``;
* the **initial-state sets** with their seeds: ``kind = "disk"`` — the plant's reduced state
  (x̃(0), ỹ(0)) uniform in the disk of radius R about the feedback target, z(0) on the manifold 𝒵
  by the embedding, and ε(0) = ẑ(0) − z(0) uniform in the ball ‖ε‖ ≤ ψ; ``kind = "points"`` —
  given rows z(0), ẑ(0);
* what to **record**: status, time_to_target, max_eps, max_W (the maximum along the trajectory
  of W = x̄² + ȳ² + μ(ρȳ − βx̄ȳ), the strict Lyapunov function of Section 3.3, x̄ = ẑ_i − x*,
  ȳ = ẑ_j − y*), t_end, final states, initial states, and optional samples on a time grid.

Reproducibility.  The initial states of grid point g depend only on (set, ψ, R) and the set's
seed — every α, law and u_max sees the *same* states (common random numbers) — and the noise
seed of grid point g only on (``noise_seed``, flat index of g), so every value of the study is a
function of the study file alone, independent of how it is split into blocks or where a block
runs.

Blocks.  The grid is tiled into rectangular blocks (the Zarr chunks of the result store); one
block is one task of the distributed run (:func:`run_block`): a few thousand trajectories, so the
scheduler's per-task overhead (≈ 1 ms) stays below a few per cent.  Inside a block one
:func:`~designkit.simulation.simulate_loop` call integrates all initial states of one loop
(α, law, u_max, problem): ψ, R and the set only change the initial states.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from designkit import feedback
from designkit.analysis.validate import _W_MONITOR
from designkit.feedback.law import law_from_dict
from designkit.observers.constant_gain import ClosedLoop, validate_alpha
from designkit.problems import load_problem
from designkit.simulation import STATUS_NAMES, simulate_loop, z_from_reduced
from designkit.systems import Problem

__all__ = [
    "Study",
    "InitialSet",
    "load_study",
    "study_from_dict",
    "run_block",
    "warm_up",
    "RECORDABLE",
    "AXES",
    "STATUS_CODES",
]

#: grid axes a study may sweep; ``set`` is made from several ``[[initial_states]]`` tables
AXES = ("alpha", "psi", "radius", "u_max", "law", "problem", "noise_sigma", "set")
#: axes that change only the initial states (one simulator call covers all of their values)
_STATE_AXES = ("psi", "radius", "set")
#: per-trajectory quantities a study may record
RECORDABLE = ("status", "time_to_target", "max_eps", "max_W", "t_end", "final_z", "final_zhat",
              "initial_z", "initial_zhat", "n_accepted", "samples")
#: status name → int8 code stored in the dataset (−1 is the fill value: never written)
STATUS_CODES = {name: i for i, name in enumerate(STATUS_NAMES)}

_LAW_ALIASES = {"paper": "maillot", "baseline": "smooth_step"}  # as ``--law`` accepts them
_STUDY_KEYS = {"name", "problem", "u_max", "law", "observer", "t_final", "method", "target_tol",
               "eps_tol", "box", "max_steps", "noise_sigma", "noise_seed", "alpha", "psi"}
_SET_KEYS = {"name", "kind", "samples", "radius", "center", "seed", "z0", "zhat0"}
_RECORD_KEYS = {"variables", "W", "t_eval"}
_RUN_KEYS = {"block_trajectories", "chunks"}
_DEFAULT_RECORD = ("status", "time_to_target", "max_eps", "t_end", "final_z", "final_zhat")


# ---------------------------------------------------------------------------------------------
# the study object
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InitialSet:
    """One set of initial states (z(0), ẑ(0)) of a study.

    Parameters
    ----------
    name : str
        The set's label (the coordinate of the ``set`` axis when there are several).
    kind : str
        ``"disk"`` (random, seeded; module docstring) or ``"points"`` (given rows).
    samples : int
        Number of initial states (the length of the ``sample`` dimension).
    radius : float
        R of the disk of plant states (``disk``), overridden by a ``radius`` axis.
    center : tuple of float or None
        Centre of that disk in the reduced coordinates; None: the feedback target (x*, y*).
    seed : int
        Seed of the set's random numbers.
    z0, zhat0 : tuple of tuples or None
        The given rows (``points``).
    """

    name: str
    kind: str
    samples: int
    radius: float = 5.0
    center: tuple[float, ...] | None = None
    seed: int = 0
    z0: tuple[tuple[float, ...], ...] | None = None
    zhat0: tuple[tuple[float, ...], ...] | None = None


@dataclass(frozen=True)
class Study:
    """A parsed, validated design study (see the module docstring).

    Parameters
    ----------
    name : str
        The study's name.
    base : dict
        Loop settings shared by every grid point (``problem``, ``u_max``, ``law``, ``observer``,
        ``t_final``, ``method``, ``target_tol``, ``eps_tol``, ``box``, ``max_steps``,
        ``noise_sigma``, ``noise_seed``, and ``alpha``, ``psi`` where they are not axes; ψ
        defaults to 1).
    axes : dict
        Axis name → tuple of values, in the file's order (``set`` last when present).
    sets : tuple of InitialSet
        The initial-state sets.
    record : tuple of str
        Recorded quantities (subset of :data:`RECORDABLE`).
    W : dict or None
        ``{"mu": μ, "beta": β, "level": c or None}`` of the recorded max W (and the level that
        defines *bounded*: max W ≤ c).
    t_eval : tuple of float or None
        Sample times of ``samples``.
    chunks : dict
        Axis name → block length along that axis.
    source : str
        The study file's text (stored in the dataset's attributes).
    root : str
        Directory that relative problem and law paths are resolved against (not part of the
        study's identity).
    """

    name: str
    base: dict[str, Any]
    axes: dict[str, tuple[Any, ...]]
    sets: tuple[InitialSet, ...]
    record: tuple[str, ...]
    W: dict[str, Any] | None
    t_eval: tuple[float, ...] | None
    chunks: dict[str, int]
    source: str = ""
    root: str = field(default=".", compare=False)

    # -- grid --------------------------------------------------------------------------------
    @property
    def dims(self) -> tuple[str, ...]:
        """The grid dimensions, in order."""
        return tuple(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid shape (one entry per axis)."""
        return tuple(len(v) for v in self.axes.values())

    @property
    def samples(self) -> int:
        """Initial states per grid point (all sets have the same number)."""
        return self.sets[0].samples

    @property
    def n_trajectories(self) -> int:
        """Trajectories of the whole study: ∏ shape × samples."""
        return math.prod(self.shape) * self.samples

    @property
    def block_grid(self) -> tuple[int, ...]:
        """Number of blocks along each axis."""
        return tuple(math.ceil(n / self.chunks[d]) for d, n in zip(self.dims, self.shape, strict=True))

    @property
    def n_blocks(self) -> int:
        """Number of blocks (tasks)."""
        return math.prod(self.block_grid)

    def blocks(self) -> list[tuple[int, ...]]:
        """All block indices, in C order."""
        return list(itertools.product(*(range(b) for b in self.block_grid)))

    def block_slices(self, block: tuple[int, ...]) -> dict[str, slice]:
        """The grid region ``{dim: slice}`` of a block.

        Parameters
        ----------
        block : tuple of int
            The block index, one entry per axis.

        Returns
        -------
        dict
            Axis name → slice of grid indices.
        """
        out = {}
        for d, b, n in zip(self.dims, block, self.shape, strict=True):
            c = self.chunks[d]
            out[d] = slice(b * c, min((b + 1) * c, n))
        return out

    @property
    def n_state(self) -> int:
        """Dimension n of the state z (all problems of a study must agree)."""
        return _loop_parts(self, self.value_at(tuple(0 for _ in self.dims)))[0].system.n

    def value_at(self, index: tuple[int, ...]) -> dict[str, Any]:
        """The settings of a grid point: ``base`` overridden by the axes' values there.

        Parameters
        ----------
        index : tuple of int
            The grid point, one index per axis.

        Returns
        -------
        dict
            Setting name → value (``set`` is the first set's name when it is not an axis).
        """
        v = dict(self.base)
        for d, i in zip(self.dims, index, strict=True):
            v[d] = self.axes[d][i]
        if "set" not in v:
            v["set"] = self.sets[0].name
        return v

    # -- identity ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of everything that determines the study's values."""
        return {
            "name": self.name,
            "base": self.base,
            "axes": {k: list(v) for k, v in self.axes.items()},
            "sets": [s.__dict__ for s in self.sets],
            "record": list(self.record),
            "W": self.W,
            "t_eval": None if self.t_eval is None else list(self.t_eval),
            "chunks": self.chunks,
        }

    @property
    def digest(self) -> str:
        """SHA-256 of :meth:`to_dict` (a store holds the study with this digest, or another one)."""
        blob = json.dumps(self.to_dict(), sort_keys=True, default=list).encode()
        return hashlib.sha256(blob).hexdigest()


# ---------------------------------------------------------------------------------------------
# parsing (whitelist)
# ---------------------------------------------------------------------------------------------


def _num(v: Any, name: str, *, positive: bool = True, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{name} must be a number; got {v!r}")
    f = float(v)
    if not math.isfinite(f) or (positive and (f < 0 if allow_zero else f <= 0)):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {kind} finite number; got {v!r}")
    return f


def _int(v: Any, name: str, lo: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"{name} must be an integer ≥ {lo}; got {v!r}")
    return int(v)


def _table(d: Any, name: str, keys: set[str]) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise ValueError(f"[{name}] must be a table; got {type(d).__name__}")
    extra = sorted(set(d) - keys)
    if extra:
        raise ValueError(f"[{name}] has unknown keys {extra}; allowed: {sorted(keys)}")
    return d


def _axis_values(name: str, vals: Any) -> tuple[Any, ...]:
    if not isinstance(vals, list) or not vals:
        raise ValueError(f"axes.{name} must be a non-empty list; got {vals!r}")
    if name in ("law", "problem"):
        if not all(isinstance(v, str) and v.strip() for v in vals):
            raise ValueError(f"axes.{name} must be a list of names; got {vals!r}")
        out: tuple[Any, ...] = tuple(v.strip() for v in vals)
    elif name == "alpha":
        out = tuple(validate_alpha(v) if not isinstance(v, str) else _num(v, "axes.alpha") for v in vals)
    else:
        zero = name in ("psi", "noise_sigma")
        out = tuple(_num(v, f"axes.{name}", allow_zero=zero) for v in vals)
    if len(set(out)) != len(out):
        raise ValueError(f"axes.{name} has repeated values: {list(vals)}")
    return out


def _parse_set(d: Any, k: int) -> InitialSet:
    where = f"initial_states[{k}]"
    d = _table(d, where, _SET_KEYS)
    kind = d.get("kind", "disk")
    if kind not in ("disk", "points"):
        raise ValueError(f"{where}.kind must be 'disk' or 'points'; got {kind!r}")
    name = d.get("name", f"set{k}")
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{where}.name must be a non-empty string; got {name!r}")
    seed = _int(d.get("seed", 0), f"{where}.seed")
    if kind == "points":
        rows = {}
        for key in ("z0", "zhat0"):
            v = d.get(key)
            try:
                a = np.array(v, dtype=float)
            except (TypeError, ValueError):
                a = np.zeros((0, 0))
            if v is None or a.ndim != 2 or a.shape[0] == 0 or not np.all(np.isfinite(a)):
                raise ValueError(f"{where}.{key} must be a non-empty list of finite state rows; got {v!r}")
            rows[key] = tuple(tuple(float(x) for x in r) for r in a)
        if len(rows["z0"]) != len(rows["zhat0"]):
            raise ValueError(f"{where}: z0 and zhat0 must have the same number of rows")
        n = _int(d.get("samples", len(rows["z0"])), f"{where}.samples", 1)
        if n != len(rows["z0"]):
            raise ValueError(f"{where}.samples = {n} but {len(rows['z0'])} rows are given")
        return InitialSet(name.strip(), kind, n, seed=seed, z0=rows["z0"], zhat0=rows["zhat0"])
    for key in ("z0", "zhat0"):
        if key in d:
            raise ValueError(f"{where}.{key} is only for kind = 'points'")
    n = _int(d.get("samples", 0), f"{where}.samples", 1)
    R = _num(d.get("radius", 5.0), f"{where}.radius")
    c = d.get("center")
    if c is not None:
        if not isinstance(c, list) or not c:
            raise ValueError(f"{where}.center must be a list of numbers; got {c!r}")
        c = tuple(_num(x, f"{where}.center", positive=False) for x in c)
    return InitialSet(name.strip(), kind, n, radius=R, center=c, seed=seed)


def study_from_dict(data: dict[str, Any], source: str = "", root: str | Path = ".") -> Study:
    """Validate a study given as the dictionary of a parsed TOML file.

    Parameters
    ----------
    data : dict
        Tables ``study``, ``axes``, ``initial_states`` (array of tables), ``record``, ``run``.
    source : str, optional
        The file's text (kept for the dataset's attributes).
    root : str or Path, optional
        Directory that relative problem and law file paths are resolved against.

    Returns
    -------
    Study

    Raises
    ------
    ValueError
        On an unknown table or key, a value of the wrong type or range, sets of different sizes,
        or a ``psi``/``radius`` axis with a ``points`` set.
    """
    if not isinstance(data, dict):
        raise ValueError("a study must be a TOML table")
    extra = sorted(set(data) - {"study", "axes", "initial_states", "record", "run"})
    if extra:
        raise ValueError(f"unknown tables {extra}; a study has [study], [axes], [[initial_states]], "
                         "[record], [run]")
    st = _table(data.get("study", {}), "study", _STUDY_KEYS)
    name = st.get("name", "study")
    if not isinstance(name, str):
        raise ValueError(f"study.name must be a string; got {name!r}")
    method = st.get("method", "auto")
    if method not in ("auto", "dop853", "dopri5"):
        raise ValueError(f"study.method must be 'auto', 'dop853' or 'dopri5'; got {method!r}")
    observer = st.get("observer", "paper")
    if observer != "paper":
        raise ValueError(f"study.observer must be 'paper' (K(α) = (αI + A')C'); got {observer!r}")
    for key in ("problem", "law"):
        if key in st and (not isinstance(st[key], str) or not st[key].strip()):
            raise ValueError(f"study.{key} must be a name; got {st[key]!r}")
    base: dict[str, Any] = {
        "problem": st.get("problem", "drone").strip(),
        "u_max": _num(st.get("u_max", 1.0), "study.u_max"),
        "law": st.get("law", "recommended").strip(),
        "observer": observer,
        "t_final": _num(st.get("t_final", 60.0), "study.t_final"),
        "method": method,
        "target_tol": _num(st.get("target_tol", 0.05), "study.target_tol"),
        "eps_tol": _num(st.get("eps_tol", 0.05), "study.eps_tol"),
        "box": _num(st.get("box", 1e4), "study.box"),
        "max_steps": _int(st.get("max_steps", 1_000_000), "study.max_steps", 1),
        "noise_sigma": _num(st.get("noise_sigma", 0.0), "study.noise_sigma", allow_zero=True),
        "noise_seed": _int(st.get("noise_seed", 0), "study.noise_seed"),
        "alpha": validate_alpha(st["alpha"]) if "alpha" in st else None,
        "psi": _num(st.get("psi", 1.0), "study.psi", allow_zero=True),
    }
    ax = data.get("axes", {})
    if not isinstance(ax, dict) or not ax:
        raise ValueError("[axes] must name at least one grid axis, e.g. alpha = [0.5, 3, 30]")
    axes: dict[str, tuple[Any, ...]] = {}
    for k, v in ax.items():
        if k not in AXES or k == "set":
            raise ValueError(f"unknown axis {k!r}; allowed: {[a for a in AXES if a != 'set']}")
        axes[k] = _axis_values(k, v)
    if "alpha" not in axes and base["alpha"] is None:
        raise ValueError("the study needs an alpha axis or study.alpha (the observer's α of (6))")
    raw_sets = data.get("initial_states")
    if not isinstance(raw_sets, list) or not raw_sets:
        raise ValueError("the study needs at least one [[initial_states]] table")
    sets = tuple(_parse_set(d, k) for k, d in enumerate(raw_sets))
    if len({s.name for s in sets}) != len(sets):
        raise ValueError("initial_states names must be distinct")
    if len({s.samples for s in sets}) != 1:
        raise ValueError(f"all initial_states must have the same samples; got {[s.samples for s in sets]}")
    if any(s.kind == "points" for s in sets) and ({"psi", "radius"} & set(axes)):
        raise ValueError("psi and radius axes need kind = 'disk' initial states")
    if len(sets) > 1:
        axes["set"] = tuple(s.name for s in sets)
    rec = _table(data.get("record", {}), "record", _RECORD_KEYS)
    record = rec.get("variables", list(_DEFAULT_RECORD))
    if not isinstance(record, list) or not record or not all(isinstance(r, str) for r in record):
        raise ValueError(f"record.variables must be a non-empty list of names; got {record!r}")
    bad = sorted(set(record) - set(RECORDABLE))
    if bad:
        raise ValueError(f"record.variables has unknown names {bad}; allowed: {list(RECORDABLE)}")
    if "status" not in record:
        record = ["status", *record]
    W = None
    if "W" in rec:
        w = _table(rec["W"], "record.W", {"mu", "beta", "level"})
        if "mu" not in w or "beta" not in w:
            raise ValueError("record.W needs mu and beta (W = x̄² + ȳ² + μ(ρȳ − βx̄ȳ))")
        W = {"mu": _num(w["mu"], "record.W.mu", allow_zero=True),
             "beta": _num(w["beta"], "record.W.beta", positive=False),
             "level": None if "level" not in w else _num(w["level"], "record.W.level")}
        if "max_W" not in record:
            record.append("max_W")
    elif "max_W" in record:
        raise ValueError("record.variables has max_W but no [record.W] table (mu, beta)")
    t_eval = None
    if "t_eval" in rec:
        te = rec["t_eval"]
        if not isinstance(te, list) or not te:
            raise ValueError(f"record.t_eval must be a non-empty list of times; got {te!r}")
        t_eval = tuple(_num(t, "record.t_eval", allow_zero=True) for t in te)
        if list(t_eval) != sorted(t_eval) or t_eval[-1] > base["t_final"]:
            raise ValueError(f"record.t_eval must be sorted within [0, t_final = {base['t_final']:g}]")
        if "samples" not in record:
            record.append("samples")
    elif "samples" in record:
        raise ValueError("record.variables has samples but no record.t_eval")
    run = _table(data.get("run", {}), "run", _RUN_KEYS)
    target = _int(run.get("block_trajectories", 4096), "run.block_trajectories", 1)
    given = run.get("chunks", {})
    if not isinstance(given, dict):
        raise ValueError(f"run.chunks must be a table axis = length; got {given!r}")
    for k in given:
        if k not in axes:
            raise ValueError(f"run.chunks names {k!r}, which is not an axis of the study")
    chunks = _choose_chunks(axes, sets[0].samples, target,
                            {k: _int(v, f"run.chunks.{k}", 1) for k, v in given.items()})
    return Study(name=name, base=base, axes=axes, sets=sets, record=tuple(record), W=W,
                 t_eval=t_eval, chunks=chunks, source=source, root=str(root))


def _choose_chunks(axes: dict[str, tuple[Any, ...]], samples: int, target: int,
                   given: dict[str, int]) -> dict[str, int]:
    """Block lengths: the state axes (ψ, R, set) first, then the others, each as long as the block
    stays within ``target`` trajectories (at least one grid point per block)."""
    order = [a for a in axes if a in _STATE_AXES] + [a for a in axes if a not in _STATE_AXES]
    chunks: dict[str, int] = {}
    cur = samples
    for a in order:
        if a in given:
            c = min(given[a], len(axes[a]))
        else:
            c = int(min(len(axes[a]), max(1, target // cur)))
        chunks[a] = c
        cur *= c
    return {a: chunks[a] for a in axes}


def load_study(path: str | Path) -> Study:
    """Read and validate a study TOML file (data only: nothing in it is executed).

    Parameters
    ----------
    path : str or Path
        The study file (``*_sweep.toml`` by convention).

    Returns
    -------
    Study

    Raises
    ------
    ValueError
        If the file is missing, is not valid TOML, or does not describe a study
        (:func:`study_from_dict`).
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"study file not found: {p}")
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read study file {p}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"study file {p} is not valid TOML: {exc}") from None
    try:
        return study_from_dict(data, source=text, root=p.resolve().parent)
    except ValueError as exc:
        raise ValueError(f"study file {p}: {exc}") from None


# ---------------------------------------------------------------------------------------------
# the loop of one grid point
# ---------------------------------------------------------------------------------------------


def _resolve(root: str, spec: str) -> str:
    if spec.endswith((".toml", ".json")) and not Path(spec).is_absolute():
        return str(Path(root) / spec)
    return spec


@functools.lru_cache(maxsize=64)
def _problem_and_law(root: str, problem: str, u_max: float, law: str) -> tuple[Problem, Any]:
    """(Problem, FeedbackLaw) of one grid point, memoized per process (a worker builds each once)."""
    prob_spec = _resolve(root, problem)
    if prob_spec != "drone" and not prob_spec.endswith(".toml"):
        raise ValueError(f"unknown problem {problem!r}: use 'drone' or the path of a .toml problem file")
    if prob_spec.endswith(".toml") and not Path(prob_spec).is_file():
        raise ValueError(f"problem file not found: {prob_spec}")
    prob = load_problem(prob_spec, u_max)
    if prob_spec.endswith(".toml") and not math.isclose(prob.u_max, u_max, rel_tol=1e-12):
        raise ValueError(f"problem {problem!r} has u_max = {prob.u_max:g}; the study asks for {u_max:g}")
    law_spec = _resolve(root, law)
    if law_spec == "recommended":
        lw = feedback.recommended_law(prob)
    elif law_spec.endswith(".json"):
        if not Path(law_spec).is_file():
            raise ValueError(f"law file not found: {law_spec}")
        lw = feedback.load_law(law_spec)
    else:
        lw = law_from_dict({"kind": _LAW_ALIASES.get(law_spec, law_spec), "u_max": prob.u_max,
                            "params": {}})
    return prob, lw


def _loop_parts(study: Study, v: dict[str, Any]) -> tuple[Problem, Any]:
    return _problem_and_law(study.root, v["problem"], float(v["u_max"]), v["law"])


def _unit_ball(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    """n points uniform in the closed unit ball of ℝᵈ (direction × radius U^{1/d})."""
    g = rng.standard_normal((n, d))
    g /= np.linalg.norm(g, axis=1)[:, None]
    return g * rng.random(n)[:, None] ** (1.0 / d)


def initial_states(study: Study, problem: Problem, v: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(z(0), ẑ(0)), each (samples, n), of the set ``v["set"]`` at (ψ, R) = (v["psi"], v["radius"]).

    ``disk``: w(0) = c + R ω with ω uniform in the unit disk (c the set's centre, default the
    feedback target), z(0) the embedding of w(0) (on 𝒵), ε(0) = ψ η with η uniform in the unit
    ball of ℝⁿ, ẑ(0) = z(0) + ε(0).  The random numbers (ω, η) come from the set's seed only.

    Parameters
    ----------
    study : Study
        The study.
    problem : Problem
        The grid point's problem (its embedding maps the reduced state to z).
    v : dict
        The grid point's settings (:meth:`Study.value_at`).

    Returns
    -------
    tuple of ndarray
        z(0) and ẑ(0).

    Raises
    ------
    ValueError
        If the problem has no reduced model to embed from, or the centre has the wrong length.
    """
    s = next(x for x in study.sets if x.name == v["set"])
    if s.kind == "points":
        return np.array(s.z0, dtype=float), np.array(s.zhat0, dtype=float)
    R = float(v.get("radius", s.radius) if "radius" in study.axes else s.radius)
    return _disk_states(problem, s, R, float(v["psi"]))


def _disk_states(problem: Problem, s: InitialSet, R: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``disk`` states of :func:`initial_states`, memoized per process by (problem, set, R, ψ):
    every α, law and u_max of a study sees the same states (common random numbers), so a worker
    draws and embeds them once per (set, R, ψ), not once per block.  The arrays are read-only."""
    key = (id(problem), s, R, psi)
    hit = _DISK_MEMO.get(key)
    if hit is not None and hit[0] is problem:
        return hit[1], hit[2]
    z0, zh0 = _draw_disk_states(problem, s, R, psi)
    z0.flags.writeable = False
    zh0.flags.writeable = False
    if len(_DISK_MEMO) >= 256:
        _DISK_MEMO.pop(next(iter(_DISK_MEMO)))
    _DISK_MEMO[key] = (problem, z0, zh0)
    return z0, zh0


#: (id(problem), set, R, ψ) → (problem, z(0), ẑ(0)); the problem is kept so its id stays its own
_DISK_MEMO: dict[tuple[Any, ...], tuple[Problem, np.ndarray, np.ndarray]] = {}


def _draw_disk_states(problem: Problem, s: InitialSet, R: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    if problem.reduced is None or problem.coordinates is None:
        raise ValueError(f"problem {problem.name!r} has no reduced model: use kind = 'points' states")
    m = len(problem.reduced.states)
    c = np.array(s.center if s.center is not None else problem.feedback_target, dtype=float)
    if c.shape != (m,):
        raise ValueError(f"initial_states {s.name!r}: center needs {m} numbers (the reduced state); "
                         f"got {c.tolist()}")
    rng = np.random.default_rng(s.seed)
    omega = _unit_ball(rng, s.samples, m)
    eta = _unit_ball(rng, s.samples, problem.system.n)
    z0 = z_from_reduced(problem, c + R * omega)
    return z0, z0 + psi * eta


def _noise_seed(study: Study, index: tuple[int, ...]) -> int:
    flat = int(np.ravel_multi_index(index, study.shape)) if index else 0
    return int(np.random.SeedSequence([study.base["noise_seed"], flat]).generate_state(1, np.uint64)[0]
               & 0x7FFFFFFFFFFFFFFF)


def _monitor(study: Study, problem: Problem) -> tuple[str, list[float]] | None:
    if study.W is None:
        return None
    t1, t2 = (float(x) for x in problem.feedback_target)
    return _W_MONITOR, [t1, t2, study.W["mu"], study.W["beta"]]


# ---------------------------------------------------------------------------------------------
# one block
# ---------------------------------------------------------------------------------------------


def block_arrays_shape(study: Study, block: tuple[int, ...]) -> tuple[int, ...]:
    """Grid shape of a block (the last block along an axis may be shorter).

    Parameters
    ----------
    study : Study
        The study.
    block : tuple of int
        The block index.

    Returns
    -------
    tuple of int
        Its extent along each axis.
    """
    return tuple(s.stop - s.start for s in study.block_slices(block).values())


def _empty(study: Study, gshape: tuple[int, ...], n: int) -> dict[str, np.ndarray]:
    S = study.samples
    out: dict[str, np.ndarray] = {}
    for r in study.record:
        if r == "status":
            out[r] = np.full((*gshape, S), -1, dtype=np.int8)
        elif r == "n_accepted":
            out[r] = np.full((*gshape, S), -1, dtype=np.int64)
        elif r in ("final_z", "final_zhat", "initial_z", "initial_zhat"):
            out[r] = np.full((*gshape, S, n), np.nan)
        elif r == "samples":
            out[r] = np.full((*gshape, S, len(study.t_eval or ()), n), np.nan)
        else:
            out[r] = np.full((*gshape, S), np.nan)
    return out


def run_block(study: Study, block: tuple[int, ...]) -> dict[str, Any]:
    """Integrate every trajectory of block ``block`` of the study.

    One :func:`~designkit.simulation.simulate_loop` call per loop (α, law, u_max, problem,
    noise σ) of the block covers all its initial states (the values of ψ, R and the set in the
    block); with measurement noise each grid point is its own call, seeded from its flat index.

    Parameters
    ----------
    study : Study
        The study.
    block : tuple of int
        The block index (one entry per axis).

    Returns
    -------
    dict
        ``"block"``, ``"arrays"`` (recorded name → array of shape block grid × sample [× …]),
        ``"seconds"`` (integration wall time in this process), ``"trajectories"`` and ``"counts"``
        (status name → number).

    Raises
    ------
    ValueError
        If a grid point's problem, law or initial states are invalid.
    """
    t0 = time.perf_counter()
    sl = study.block_slices(block)
    gshape = tuple(s.stop - s.start for s in sl.values())
    dims = study.dims
    loop_dims = [i for i, d in enumerate(dims) if d not in _STATE_AXES]
    state_dims = [i for i, d in enumerate(dims) if d in _STATE_AXES]
    noisy = study.base["noise_sigma"] > 0 or max(study.axes.get("noise_sigma", (0.0,))) > 0
    out: dict[str, np.ndarray] | None = None
    S = study.samples
    starts = [s.start for s in sl.values()]
    for loop_local in itertools.product(*(range(gshape[i]) for i in loop_dims)):
        groups: list[list[tuple[int, ...]]]
        state_locals = list(itertools.product(*(range(gshape[i]) for i in state_dims)))
        locs = []
        for st_local in state_locals:
            loc = [0] * len(dims)
            for i, j in zip(loop_dims, loop_local, strict=True):
                loc[i] = j
            for i, j in zip(state_dims, st_local, strict=True):
                loc[i] = j
            locs.append(tuple(loc))
        groups = [[loc] for loc in locs] if noisy else [locs]
        for group in groups:
            gidx = [tuple(s + j for s, j in zip(starts, loc, strict=True)) for loc in group]
            vals = [study.value_at(g) for g in gidx]
            v0 = vals[0]
            prob, law = _loop_parts(study, v0)
            loop = ClosedLoop.paper(prob, law, v0["alpha"])  # validates (problem, law, observer, α)
            if out is None:
                out = _empty(study, gshape, prob.system.n)
            Z0, ZH0 = zip(*(initial_states(study, prob, v) for v in vals), strict=True)
            z0 = np.concatenate(Z0)
            zh0 = np.concatenate(ZH0)
            res = simulate_loop(
                loop, z0, zh0, study.base["t_final"],
                target_tol=study.base["target_tol"], eps_tol=study.base["eps_tol"],
                box=study.base["box"], max_steps=study.base["max_steps"],
                noise_sigma=float(v0["noise_sigma"]),
                seed=_noise_seed(study, gidx[0]) if noisy else 0,
                monitor=_monitor(study, prob), method=study.base["method"],
                t_eval=None if study.t_eval is None else np.array(study.t_eval),
            )
            names, inv = np.unique(res.status, return_inverse=True)
            codes = np.array([STATUS_CODES[str(x)] for x in names], dtype=np.int8)[inv.ravel()]
            src = {"status": codes, "time_to_target": res.time_to_target, "max_eps": res.max_eps,
                   "max_W": res.max_monitor, "t_end": res.t_end, "final_z": res.final_z,
                   "final_zhat": res.final_zhat, "initial_z": z0, "initial_zhat": zh0,
                   "n_accepted": res.n_accepted, "samples": res.samples_z}
            for k, loc in enumerate(group):
                rows = slice(k * S, (k + 1) * S)
                for r in study.record:
                    out[r][loc] = src[r][rows]
    assert out is not None
    st = out["status"]
    counts = {name: int(np.sum(st == code)) for name, code in STATUS_CODES.items() if np.any(st == code)}
    return {"block": tuple(block), "arrays": out, "seconds": time.perf_counter() - t0,
            "trajectories": int(st.size), "counts": counts}


def warm_up(study: Study) -> float:
    """Compile (or load from numba's on-disk cache) every kernel the study needs, in this process.

    One tiny :func:`~designkit.simulation.simulate_loop` per distinct loop structure (problem,
    law, u_max, monitor, method resolved at the largest α of that loop): the simulator compiles
    under a file lock, so calling this in the client before any worker starts means the workers
    only load finished cache files (numba's cache is not safe under concurrent first compiles).

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    float
        Seconds it took.
    """
    t0 = time.perf_counter()
    alphas = study.axes.get("alpha", (study.base["alpha"],))
    seen = set()
    others = [d for d in study.dims if d not in ("alpha", *_STATE_AXES)]
    for combo in itertools.product(*(range(len(study.axes[d])) for d in others)):
        idx = [0] * len(study.dims)
        for d, j in zip(others, combo, strict=True):
            idx[study.dims.index(d)] = j
        v = study.value_at(tuple(idx))
        key = (v["problem"], v["u_max"], v["law"])
        if key in seen:
            continue
        seen.add(key)
        prob, law = _loop_parts(study, v)
        # with method "auto" the pair depends on α (its stiffness radius): every α, else one
        for a in sorted(set(alphas)) if study.base["method"] == "auto" else [max(alphas)]:
            z0, zh0 = initial_states(study, prob, v)
            simulate_loop(ClosedLoop.paper(prob, law, a), z0[:1], zh0[:1], 1e-3,
                          monitor=_monitor(study, prob), method=study.base["method"],
                          t_eval=None if study.t_eval is None else [0.0])
    return time.perf_counter() - t0
