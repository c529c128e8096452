"""A user's own state-affine problem, loaded from a TOML file.

The file describes the system (5), ż = A z + u B z + b, s = C z, u ∈ [u_min, u_max], its target
equilibrium (z*, u*) and the coordinates of ẑ that a feedback reads; optionally the invariant
relations and the nonlinear model ẋ = f₀(x) + u f₁(x), y = h(x) that (5) embeds.  Format
(README, "Problem files (TOML)"; example ``examples/custom_system.toml``)::

    name = "my system"                  # optional
    description = "…"                   # optional

    [system]
    A = [[…], …]                        # n × n            (optional when [model] is given)
    B = [[…], …]                        # n × n            (optional when [model] is given)
    b = […]                             # n                (optional when [model] is given)
    C = [[…]]                           # p × n, or one row (optional when [model] is given)
    u_min = -1.0
    u_max = 1.0
    coordinates = ["z1", …]             # optional names of z₁ … zₙ
    relations = ["z1 - z2**2 - z3**2"]  # optional, sympy syntax in the coordinate names

    [target]
    z = […]                             # z*, an equilibrium of (5) at u*
    u = 1.0                             # u*
    feedback_indices = [1, 2]           # 0-based indices of ẑ read by the feedback

    [model]                             # optional: the nonlinear model that (5) embeds
    states = ["xt", "yt"]
    drift = ["1", "0"]                  # f₀(x)
    control_field = ["yt", "-xt"]       # f₁(x)
    output = "xt**2 + yt**2"            # h(x) (or a list of outputs)
    coordinates = ["xt**2 + yt**2", "xt", "yt"]   # optional z(x)

    [parameters]                        # optional named numbers, kept with the problem
    r = 1.0

With ``[model]`` but without ``model.coordinates`` the embedding is derived by
:func:`designkit.symbolic.embed`, and matrices given in ``[system]`` must agree with it; with
``model.coordinates`` the embedding identity ∂z/∂x (f₀ + u f₁) = A z + u B z + b, h = C z is
checked exactly.  Relations must be invariant under (5) and hold at z*.  Every violation is a
``ValueError`` that names the file, the table and the key.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from designkit.symbolic.embedding import Embedding, embed
from designkit.symbolic.identities import exact_system, manifold_invariance
from designkit.systems import Problem, StateAffineSystem, SymbolicModel, as_matrix

__all__ = ["load_toml_problem", "problem_from_dict"]

_TOP_KEYS = {"name", "description", "system", "target", "model", "parameters"}
_SYSTEM_KEYS = {"A", "B", "b", "C", "u_min", "u_max", "coordinates", "relations"}
_TARGET_KEYS = {"z", "u", "feedback_indices"}
_MODEL_KEYS = {"states", "drift", "control_field", "output", "coordinates", "input"}


class _Where:
    """Prefix for error messages: the file and the table."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, table: str, message: str) -> ValueError:
        """The ValueError ``"<file>: [<table>]: <message>"`` (the caller raises it)."""
        where = f"[{table}]" if table else "top level"
        return ValueError(f"{self.source}: {where}: {message}")


def load_toml_problem(path: str | Path) -> Problem:
    """Load a :class:`~designkit.systems.Problem` from the TOML file at ``path`` (format above).

    The file is data: parsed as TOML, its expressions read by the parser of this module (never
    evaluated as code), and every claim in it — the embedding identity, the invariance of the
    relations under (5), z* an equilibrium on them — re-checked exactly.

    Parameters
    ----------
    path : str or Path
        The problem file.

    Returns
    -------
    Problem
        The problem: system (5), target (z*, u*), feedback coordinates, optional model.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        Naming the file, the table and the key (and shape) for every malformed or inconsistent
        entry, and for a file that is not valid TOML.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"problem file not found: {p}")
    try:
        with p.open("rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML: {exc}") from None
    return problem_from_dict(raw, source=str(p))


def _table(raw: dict[str, Any], key: str, w: _Where, allowed: set[str], required: bool) -> dict[str, Any]:
    tab = raw.get(key)
    if tab is None:
        if required:
            raise w.error("", f"missing table [{key}]")
        return {}
    if not isinstance(tab, dict):
        raise w.error("", f"'{key}' must be a table [{key}]; got {type(tab).__name__}")
    unknown = set(tab) - allowed
    if unknown:
        raise w.error(key, f"unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return tab


def _number(tab: dict[str, Any], key: str, table: str, w: _Where) -> float:
    if key not in tab:
        raise w.error(table, f"missing key '{key}'")
    v = tab[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise w.error(table, f"'{key}' must be a finite number; got {v!r}")
    return float(v)


def _string_list(tab: dict[str, Any], key: str, table: str, w: _Where) -> list[str]:
    v = tab[key]
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(e, str) for e in v):
        raise w.error(table, f"'{key}' must be a list of strings; got {v!r}")
    return v


def _parse(text: str, names: dict[str, sp.Symbol], label: str, table: str, w: _Where) -> sp.Expr:
    try:
        # decimals become exact rationals so that invariance checks are exact
        expr = sp.nsimplify(sp.parse_expr(text, local_dict=dict(names), evaluate=True), rational=True)
    except Exception as exc:  # sympy raises many types on bad syntax
        raise w.error(table, f"{label} = {text!r} is not a valid sympy expression: {exc}") from None
    extra = {str(s) for s in expr.free_symbols} - set(names)
    if extra:
        raise w.error(table, f"{label} = {text!r} uses unknown names {sorted(extra)}; "
                             f"known: {sorted(names)}")
    return expr


def problem_from_dict(raw: dict[str, Any], source: str = "problem") -> Problem:
    """Build a :class:`~designkit.systems.Problem` from the parsed TOML mapping (see module doc).

    Parameters
    ----------
    raw : dict
        The parsed TOML document (tables ``system``, ``target``, optional ``model``,
        ``parameters``).
    source : str, optional
        Where the mapping came from, prefixed to every error message.

    Returns
    -------
    Problem
        The checked problem.

    Raises
    ------
    ValueError
        ``"<source>: [<table>]: <message>"`` for every malformed or inconsistent entry: unknown
        or missing keys, wrong shapes, matrices that disagree with the embedding of ``[model]``,
        relations not invariant under (5), a target that is not an equilibrium on them.
    """
    w = _Where(source)
    if not isinstance(raw, dict):
        raise w.error("", "a problem file must be a TOML table")
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        raise w.error("", f"unknown key(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    name = raw.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise w.error("", f"'name' must be a non-empty string; got {name!r}")
    system_tab = _table(raw, "system", w, _SYSTEM_KEYS, required=True)
    target_tab = _table(raw, "target", w, _TARGET_KEYS, required=True)
    model_tab = _table(raw, "model", w, _MODEL_KEYS, required=False)
    params_tab = raw.get("parameters", {})
    if not isinstance(params_tab, dict):
        raise w.error("", "'parameters' must be a table [parameters]")
    parameters = {k: _number(params_tab, k, "parameters", w) for k in params_tab}

    u_min = _number(system_tab, "u_min", "system", w)
    u_max = _number(system_tab, "u_max", "system", w)

    matrices: dict[str, np.ndarray] = {}
    for key, ndim in (("A", 2), ("B", 2), ("b", 1), ("C", 2)):
        if key in system_tab:
            try:
                matrices[key] = as_matrix(system_tab[key], key, ndim)
            except ValueError as exc:
                raise w.error("system", str(exc)) from None
    missing = [k for k in ("A", "B", "b", "C") if k not in matrices]

    model, coordinates, embedding = None, None, None
    if model_tab:
        model, coordinates, embedding = _model(model_tab, w)
        if embedding is not None:
            derived = {"A": embedding.system.A, "B": embedding.system.B, "b": embedding.system.b,
                       "C": embedding.system.C}
            for key, val in derived.items():
                if key in matrices:
                    given = matrices[key]
                    if given.shape != val.shape or not np.allclose(given, val, rtol=0, atol=1e-12):
                        raise w.error("system", f"{key} = {given.tolist()} disagrees with the embedding "
                                                f"of [model] derived by designkit: {val.tolist()}")
                else:
                    matrices[key] = val
            missing = []
    if missing:
        raise w.error("system", f"missing key(s) {missing} (give the matrices, or a [model] to embed)")

    n = matrices["A"].shape[0] if matrices["A"].ndim == 2 else 0
    if "coordinates" in system_tab:
        names = _string_list(system_tab, "coordinates", "system", w)
        if len(names) != n or len(set(names)) != n:
            raise w.error("system", f"'coordinates' must be {n} distinct names; got {names}")
        try:
            symbols = tuple(sp.Symbol(s, real=True) for s in names)
        except Exception as exc:
            raise w.error("system", f"bad coordinate names {names}: {exc}") from None
    elif embedding is not None:
        symbols = tuple(embedding.system.symbols)
    else:
        symbols = tuple(sp.symbols(f"z1:{n + 1}", real=True)) if n else ()

    if "relations" in system_tab:
        texts = _string_list(system_tab, "relations", "system", w)
        names_map = {str(s): s for s in symbols}
        relations = tuple(_parse(t, names_map, f"relations[{i}]", "system", w) for i, t in enumerate(texts))
    elif embedding is not None:
        rename = dict(zip(embedding.system.symbols, symbols, strict=True))
        relations = tuple(sp.sympify(r).xreplace(rename) for r in embedding.relations)
    else:
        relations = ()

    try:
        system = StateAffineSystem(A=matrices["A"], B=matrices["B"], b=matrices["b"], C=matrices["C"],
                                   u_min=u_min, u_max=u_max, relations=relations, symbols=symbols,
                                   name=name)
    except ValueError as exc:
        raise w.error("system", str(exc)) from None

    if model is not None and coordinates is not None and embedding is None:
        _check_given_embedding(system, model, coordinates, w)
    if relations:
        inv = manifold_invariance(system)
        bad = [(g, r) for g, r in zip(relations, inv.residual, strict=True) if sp.expand(r) != 0]
        if bad:
            g, r = bad[0]
            raise w.error("system", f"relation {g} = 0 is not invariant under (5): its derivative "
                                    f"along A z + u B z + b reduces to {r} on the relations")

    if "z" not in target_tab:
        raise w.error("target", "missing key 'z' (the target equilibrium z*)")
    try:
        z_target = as_matrix(target_tab["z"], "z", 1)
    except ValueError as exc:
        raise w.error("target", str(exc)) from None
    u_target = _number(target_tab, "u", "target", w)
    if "feedback_indices" not in target_tab:
        raise w.error("target", "missing key 'feedback_indices' (0-based indices of ẑ the feedback reads)")
    fi = target_tab["feedback_indices"]
    if (not isinstance(fi, list) or not fi
            or not all(isinstance(i, int) and not isinstance(i, bool) for i in fi)):
        raise w.error("target", f"'feedback_indices' must be a non-empty list of integers; got {fi!r}")
    if relations and z_target.shape == (system.n,):
        res = system.relation_residuals(z_target)
        tol = 1e-9 * max(1.0, float(np.max(np.abs(z_target))))
        worst = int(np.argmax(np.abs(res)))
        if abs(res[worst]) > tol:
            raise w.error("target", f"z = {z_target.tolist()} does not satisfy the relation "
                                    f"{relations[worst]} = 0 (value {res[worst]:.3g})")
    try:
        return Problem(name=name, system=system, z_target=z_target, u_target=u_target,
                       feedback_indices=tuple(fi), original=None, reduced=model,
                       coordinates=coordinates, parameters=parameters)
    except ValueError as exc:
        raise w.error("target", str(exc)) from None


def _model(tab: dict[str, Any], w: _Where) -> tuple[SymbolicModel, sp.ImmutableMatrix | None, Any]:
    """Parse [model]; derive the embedding when no coordinates are given."""
    for key in ("states", "drift", "control_field", "output"):
        if key not in tab:
            raise w.error("model", f"missing key '{key}'")
    state_names = _string_list(tab, "states", "model", w)
    if len(set(state_names)) != len(state_names):
        raise w.error("model", f"'states' must be distinct; got {state_names}")
    input_name = tab.get("input", "u")
    if not isinstance(input_name, str) or input_name in state_names:
        raise w.error("model", f"'input' must be a name different from the states; got {input_name!r}")
    states = tuple(sp.Symbol(s, real=True) for s in state_names)
    names = {str(s): s for s in states}
    d = len(states)
    fields = {}
    for key in ("drift", "control_field"):
        texts = _string_list(tab, key, "model", w)
        if len(texts) != d:
            raise w.error("model", f"'{key}' must have {d} entries (one per state); got {len(texts)}")
        fields[key] = sp.Matrix([_parse(t, names, f"{key}[{i}]", "model", w) for i, t in enumerate(texts)])
    outputs = [_parse(t, names, "output", "model", w) for t in _string_list(tab, "output", "model", w)]
    model = SymbolicModel(states=states, drift=fields["drift"], control_field=fields["control_field"],
                          output=outputs[0] if len(outputs) == 1 else sp.ImmutableMatrix(outputs),
                          input_symbol=sp.Symbol(input_name, real=True), name="model of the problem file")
    if "coordinates" in tab:
        coords = sp.ImmutableMatrix([_parse(t, names, f"coordinates[{i}]", "model", w)
                                     for i, t in enumerate(_string_list(tab, "coordinates", "model", w))])
        return model, coords, None
    try:
        emb = embed(fields["drift"], fields["control_field"], outputs, states)
    except ValueError as exc:
        raise w.error("model", f"cannot embed the model: {exc}") from None
    return model, emb.coordinates, emb


def _check_given_embedding(system: StateAffineSystem, model: SymbolicModel, coords: sp.ImmutableMatrix,
                           w: _Where) -> None:
    """∂z/∂x (f₀ + u f₁) = A z + u B z + b and h = C z, exactly, for the given z(x)."""
    if coords.shape[0] != system.n:
        raise w.error("model", f"'coordinates' must have {system.n} entries (n of [system]); "
                               f"got {coords.shape[0]}")
    es = exact_system(system)
    out = model.output
    outputs = tuple(out) if isinstance(out, sp.MatrixBase) else (out,)
    if len(outputs) != system.p:
        raise w.error("model", f"{len(outputs)} output(s) but C has {system.p} row(s)")
    emb = Embedding(coordinates=coords, system=system, relations=list(system.relations),
                    states=model.states, A_exact=es.A, B_exact=es.B, b_exact=es.b, C_exact=es.C,
                    drift=sp.ImmutableMatrix(model.drift),
                    control_field=sp.ImmutableMatrix(model.control_field), outputs=outputs)
    try:
        r_f, r_h = emb.identity_residuals()
    except ValueError as exc:
        raise w.error("model", f"cannot check the embedding: {exc}") from None
    n = system.n
    for i in range(n):
        for part, label in ((r_f[i], "drift (u⁰) part"), (r_f[n + i], "u¹ part")):
            if part != 0:
                raise w.error("model", f"the coordinates do not satisfy (5): row {i + 1}, {label} of "
                                       f"dz/dt − (A z + u B z + b) is {part}")
    for j in range(system.p):
        if r_h[j] != 0:
            raise w.error("model", f"output {j + 1}: h(x) − C z(x) = {r_h[j]} ≠ 0")
