"""A user's own state-affine problem, loaded from a TOML file.

The file describes the system (5), ż = A z + u (B z + b_u) + b, s = C z, u ∈ [u_min, u_max], its target
equilibrium (z*, u*) and the coordinates of ẑ that a feedback reads; optionally the invariant
relations and the nonlinear model ẋ = f₀(x) + u f₁(x), y = h(x) that (5) embeds.  Format
(README, "Problem files (TOML)"; example ``examples/custom_system.toml``)::

    name = "my system"                  # optional
    description = "…"                   # optional

    [system]
    A = [[…], …]                        # n × n            (optional when [model] is given)
    B = [[…], …]                        # n × n            (optional when [model] is given)
    b = […]                             # n                (optional when [model] is given)
    b_u = […]                           # n, the input vector (optional, default 0)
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
    coordinates = ["xt**2 + yt**2", "xt", "yt"]   # optional z(x); the matrices follow from it

    [parameters]                        # optional named numbers, kept with the problem
    r = 1.0

With ``[model]`` but without ``model.coordinates`` the embedding is derived by
:func:`designkit.symbolic.embed`; with ``model.coordinates`` the matrices those coordinates
satisfy, ∂z/∂x (f₀ + u f₁) = A z + u (B z + b_u) + b, h = C z, are derived exactly by
:func:`designkit.symbolic.embed_coordinates`.  Either way matrices given in ``[system]`` must
agree with the derived ones, and missing ones are taken from the derivation.  Relations must
be invariant under (5) and hold at z*.  Every violation is a ``ValueError`` that names the
file, the table and the key.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

import designkit.limits as _limits
from designkit.expressions import is_identifier, parse_expression
from designkit.limits import check_limit, json_depth, read_user_text
from designkit.symbolic.embedding import embed, embed_coordinates
from designkit.symbolic.identities import manifold_invariance
from designkit.systems import Problem, StateAffineSystem, SymbolicModel, as_matrix

__all__ = ["load_toml_problem", "problem_from_dict"]

_TOP_KEYS = {"name", "description", "system", "target", "model", "parameters"}
_SYSTEM_KEYS = {"A", "B", "b", "b_u", "C", "u_min", "u_max", "coordinates", "relations"}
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
    text = read_user_text(p, "problem file")
    label = str(p) if len(str(p)) <= 1024 else str(p)[:1000] + "…"  # never echo a huge path whole
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{label}: not valid TOML: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise ValueError(f"{label}: not valid TOML: nested too deeply") from None
    return problem_from_dict(raw, source=label)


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
    if not _is_number(v):
        raise w.error(table, f"'{key}' must be a finite number of magnitude below 1e{_max_exp()}; "
                             f"got {_short_repr(v)}")
    return float(v)


def _max_exp() -> int:
    return _limits.LIMITS.max_integer_digits


def _is_number(v: Any) -> bool:
    """An int or float (not a bool), finite, |v| < 10**max_integer_digits (no OverflowError later)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    if isinstance(v, int):
        return v == 0 or math.log10(abs(v)) < _max_exp()
    return math.isfinite(v) and abs(v) < 10.0 ** _max_exp()


def _array(value: Any, key: str, ndim: int, table: str, w: _Where) -> np.ndarray:
    """A numeric array of the file: nested lists of finite numbers (checked before numpy sees them)."""
    rows = value if ndim == 2 else [value]
    if ndim == 2 and isinstance(value, list) and value and all(_is_number(e) for e in value):
        rows = [value]  # one row given flat (C = [1, 0, 0])
    if not isinstance(rows, list) or not rows or not all(isinstance(r, list) and r for r in rows):
        shape = "list of lists" if ndim == 2 else "list"
        raise w.error(table, f"{key} must be a numeric array (a non-empty {shape} of numbers); got "
                             f"{_short_repr(value)}")
    n_max = max(_limits.LIMITS.max_dimension, _limits.LIMITS.max_outputs)
    if len(rows) > n_max or any(len(r) > n_max for r in rows):
        check_limit("max_dimension", max(len(rows), *(len(r) for r in rows)),
                    f"{w.source}: [{table}]: the size of '{key}'")
    for r in rows:
        for e in r:
            if not _is_number(e):
                raise w.error(table, f"{key} must be a numeric array of finite numbers of magnitude "
                                     f"below 1e{_max_exp()}; got the entry {_short_repr(e)}")
    try:
        return as_matrix(value, key, ndim)
    except ValueError as exc:
        raise w.error(table, str(exc)[:300]) from None


def _string_list(tab: dict[str, Any], key: str, table: str, w: _Where) -> list[str]:
    v = tab[key]
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(e, str) for e in v):
        raise w.error(table, f"'{key}' must be a list of strings; got {_short_repr(v)}")
    return v


def _parse(text: str, names: dict[str, sp.Symbol], label: str, table: str, w: _Where,
           polynomial: bool = False) -> sp.Expr:
    """One expression string of the file, by the whitelist grammar of :mod:`designkit.expressions`.

    Parameters
    ----------
    text : str
        The string (never evaluated: parsed to a syntax tree and rebuilt node by node).
    names : dict of str to sympy.Symbol
        The declared names it may use.
    label : str
        The key and index (``"relations[0]"``), for messages.
    table : str
        The TOML table of the key, for messages.
    w : _Where
        The file, for messages.
    polynomial : bool
        Require a polynomial in ``names`` (relations are polynomials, Section 2.2).

    Returns
    -------
    sympy.Expr
        The expression; decimals become exact rationals so that invariance checks are exact.

    Raises
    ------
    ExpressionError
        A ``ValueError`` naming the file, the table, the key and the offending token.
    """
    where = f"{w.source}: [{table}]: {label}"
    return parse_expression(text, names, where=where, polynomial=polynomial)


def _names(values: list[str], key: str, table: str, w: _Where) -> list[str]:
    """Declared names (coordinates, states): distinct identifiers outside the grammar's own words."""
    bad = [v for v in values if not is_identifier(v)]
    if bad:
        raise w.error(table, f"'{key}' must be identifiers (letters, digits, _; not a function or "
                             f"constant name such as sin, pi, E, I); got {_short_repr(bad[0])}")
    if len(set(values)) != len(values):
        raise w.error(table, f"'{key}' must be distinct; got {_short_repr(values)}")
    return values


_SYMBOLIC_ERRORS = (ValueError, TypeError, ArithmeticError, NotImplementedError, RecursionError,
                    sp.polys.polyerrors.BasePolynomialError)
"""What sympy raises on an input it cannot handle; each becomes a one-line error of the file."""


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    msg = text[0] if text else type(exc).__name__
    return msg if len(msg) <= 200 else msg[:185] + "…"


def _short_repr(v: Any, n: int = 80) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 12] + "…" + r[-11:]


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
    if json_depth(raw, limit=8) > 8:
        raise w.error("", "nested deeper than a problem file can be (tables of arrays of arrays)")
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        raise w.error("", f"unknown key(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    name = raw.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip() or len(name) > 200:
        raise w.error("", f"'name' must be a non-empty string of at most 200 characters; got "
                          f"{_short_repr(name)}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise w.error("", f"'description' must be a string; got {_short_repr(description)}")
    system_tab = _table(raw, "system", w, _SYSTEM_KEYS, required=True)
    target_tab = _table(raw, "target", w, _TARGET_KEYS, required=True)
    model_tab = _table(raw, "model", w, _MODEL_KEYS, required=False)
    params_tab = raw.get("parameters", {})
    if not isinstance(params_tab, dict):
        raise w.error("", "'parameters' must be a table [parameters]")
    check_limit("max_expression_nodes", len(params_tab), f"{source}: the number of [parameters]")
    parameters = {k: _number(params_tab, k, "parameters", w) for k in params_tab}

    u_min = _number(system_tab, "u_min", "system", w)
    u_max = _number(system_tab, "u_max", "system", w)

    matrices: dict[str, np.ndarray] = {}
    for key, ndim in (("A", 2), ("B", 2), ("b", 1), ("b_u", 1), ("C", 2)):
        if key in system_tab:
            matrices[key] = _array(system_tab[key], key, ndim, "system", w)
    missing = [k for k in ("A", "B", "b", "C") if k not in matrices]

    model, coordinates, embedding = None, None, None
    if model_tab:
        model, coordinates, embedding = _model(model_tab, w, derive_relations="relations" not in system_tab)
        if embedding is not None:
            derived = {"A": embedding.system.A, "B": embedding.system.B, "b": embedding.system.b,
                       "C": embedding.system.C, "b_u": embedding.system.b_u}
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
    check_limit("max_dimension", n, f"{source}: the state dimension n (rows of A)")
    check_limit("max_outputs", matrices["C"].shape[0], f"{source}: the output count p (rows of C)")
    if "coordinates" in system_tab:
        names = _names(_string_list(system_tab, "coordinates", "system", w), "coordinates", "system", w)
        if len(names) != n:
            raise w.error("system", f"'coordinates' must be {n} distinct names; got {_short_repr(names)}")
        symbols = tuple(sp.Symbol(s, real=True) for s in names)
    elif embedding is not None:
        symbols = tuple(embedding.system.symbols)
    else:
        symbols = tuple(sp.symbols(f"z1:{n + 1}", real=True)) if n else ()

    if "relations" in system_tab:
        texts = _string_list(system_tab, "relations", "system", w)
        names_map = {str(s): s for s in symbols}
        check_limit("max_expression_nodes", len(texts), f"{source}: the number of relations")
        relations = tuple(_parse(t, names_map, f"relations[{i}]", "system", w, polynomial=True)
                          for i, t in enumerate(texts))
    elif embedding is not None:
        rename = dict(zip(embedding.system.symbols, symbols, strict=True))
        relations = tuple(r.xreplace(rename) for r in embedding.relations)  # sympy objects, not text
    else:
        relations = ()

    try:
        system = StateAffineSystem(A=matrices["A"], B=matrices["B"], b=matrices["b"], C=matrices["C"],
                                   u_min=u_min, u_max=u_max, relations=relations, symbols=symbols,
                                   name=name, b_u=matrices.get("b_u"))
    except ValueError as exc:
        raise w.error("system", _one_line(exc)) from None

    if relations:
        try:
            inv = manifold_invariance(system)
        except _SYMBOLIC_ERRORS as exc:
            raise w.error("system", "cannot check that the relations are invariant: "
                                    f"{_one_line(exc)}") from None
        bad = [(g, r) for g, r in zip(relations, inv.residual, strict=True) if sp.expand(r) != 0]
        if bad:
            g, r = bad[0]
            raise w.error("system", f"relation {g} = 0 is not invariant under (5): its derivative "
                                    f"along A z + u (B z + b_u) + b reduces to {r} on the relations")

    if "z" not in target_tab:
        raise w.error("target", "missing key 'z' (the target equilibrium z*)")
    z_target = _array(target_tab["z"], "z", 1, "target", w)
    u_target = _number(target_tab, "u", "target", w)
    if "feedback_indices" not in target_tab:
        raise w.error("target", "missing key 'feedback_indices' (0-based indices of ẑ the feedback reads)")
    fi = target_tab["feedback_indices"]
    if (not isinstance(fi, list) or not fi
            or not all(isinstance(i, int) and not isinstance(i, bool) for i in fi)):
        raise w.error("target", f"'feedback_indices' must be a non-empty list of integers; got "
                                f"{_short_repr(fi)}")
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
        raise w.error("target", _one_line(exc)) from None


def _model(tab: dict[str, Any], w: _Where, derive_relations: bool = True
           ) -> tuple[SymbolicModel, sp.ImmutableMatrix, Any]:
    """Parse [model] and derive its embedding: from ``coordinates`` when given, else by closure."""
    for key in ("states", "drift", "control_field", "output"):
        if key not in tab:
            raise w.error("model", f"missing key '{key}'")
    state_names = _names(_string_list(tab, "states", "model", w), "states", "model", w)
    check_limit("max_dimension", len(state_names), f"{w.source}: [model]: the number of states")
    input_name = tab.get("input", "u")
    if not is_identifier(input_name) or input_name in state_names:
        raise w.error("model", f"'input' must be an identifier different from the states; got "
                               f"{_short_repr(input_name)}")
    states = tuple(sp.Symbol(s, real=True) for s in state_names)
    names = {str(s): s for s in states}
    d = len(states)
    fields = {}
    for key in ("drift", "control_field"):
        texts = _string_list(tab, key, "model", w)
        if len(texts) != d:
            raise w.error("model", f"'{key}' must have {d} entries (one per state); got {len(texts)}")
        fields[key] = sp.Matrix([_parse(t, names, f"{key}[{i}]", "model", w) for i, t in enumerate(texts)])
    out_texts = _string_list(tab, "output", "model", w)
    check_limit("max_outputs", len(out_texts), f"{w.source}: [model]: the number of outputs")
    outputs = [_parse(t, names, f"output[{i}]" if len(out_texts) > 1 else "output", "model", w)
               for i, t in enumerate(out_texts)]
    model = SymbolicModel(states=states, drift=fields["drift"], control_field=fields["control_field"],
                          output=outputs[0] if len(outputs) == 1 else sp.ImmutableMatrix(outputs),
                          input_symbol=sp.Symbol(input_name, real=True), name="model of the problem file")
    try:
        if "coordinates" in tab:
            texts = _string_list(tab, "coordinates", "model", w)
            check_limit("max_dimension", len(texts), f"{w.source}: [model]: the number of coordinates")
            coords = [_parse(t, names, f"coordinates[{i}]", "model", w) for i, t in enumerate(texts)]
            emb = embed_coordinates(fields["drift"], fields["control_field"], outputs, states, coords,
                                    relations=derive_relations)
        else:
            emb = embed(fields["drift"], fields["control_field"], outputs, states,
                        relations=derive_relations)
    except _SYMBOLIC_ERRORS as exc:  # EmbeddingError is a ValueError
        what = "the coordinates do not give a state-affine system (5)" if "coordinates" in tab \
            else "cannot embed the model"
        raise w.error("model", f"{what}: {_one_line(exc)}") from None
    return model, emb.coordinates, emb
