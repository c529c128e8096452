"""Generate the API reference by walking the ``designkit`` package.

No hand list of module paths: every importable module whose dotted name has no component
starting with ``_`` gets a page, and its public names are its ``__all__`` (or, without
``__all__``, the functions and classes defined in it whose names do not start with ``_``).  An
object re-exported by several modules (a subpackage's ``__init__`` re-exports its modules' names)
is documented once, on the page of the module that defines it, and the other pages link to it;
so the reference follows the package as modules move, split or merge.

:func:`public_api` is also what ``tests/test_docs_api.py`` compares with the built site's
inventory, so a public function that autodoc failed to document is a test failure.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

__all__ = ["ApiModule", "public_api", "write_api_pages"]


@dataclass
class ApiModule:
    """One public module: its documented (home) names and the names it only re-exports."""

    name: str
    module: ModuleType
    home: list[tuple[str, str]] = field(default_factory=list)  # (name, kind)
    reexports: list[tuple[str, str, str]] = field(default_factory=list)  # (name, canonical path, kind)


def _kind(obj: object) -> str:
    if typing.get_origin(obj) is not None or isinstance(obj, types.GenericAlias):
        return "data"  # a type alias such as tuple[str, str]: callable, but not a function
    if inspect.isclass(obj):
        return "class"
    if callable(obj) and not inspect.ismodule(obj):
        return "function"
    return "data"


def _is_public_module(name: str) -> bool:
    return not any(part.startswith("_") for part in name.split("."))


def _public_names(mod: ModuleType) -> list[str]:
    names = getattr(mod, "__all__", None)
    if names is not None:
        return [n for n in names if not (n.startswith("__") and n.endswith("__"))]
    out = []
    for n, obj in vars(mod).items():
        if n.startswith("_"):
            continue
        defined_here = getattr(obj, "__module__", None) == mod.__name__
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and defined_here:
            out.append(n)
    return out


def public_api(package: str = "designkit") -> dict[str, ApiModule]:
    """Walk ``package`` and return its public modules with their public names.

    Parameters
    ----------
    package : str
        Dotted name of the package to walk.

    Returns
    -------
    dict of str to ApiModule
        Module name → the names documented on its page (``home``) and the names it re-exports
        from the module that documents them (``reexports``), both sorted.

    Raises
    ------
    ImportError
        When a public module cannot be imported (the reference would silently lose it).
    """
    root = importlib.import_module(package)
    names = [package] + sorted(m.name for m in pkgutil.walk_packages(root.__path__, package + "."))
    modules = {n: importlib.import_module(n) for n in names if _is_public_module(n)}
    exports: dict[int, list[tuple[str, str]]] = {}  # id(obj) -> [(module, name)]
    objects: dict[int, object] = {}
    for mname, mod in modules.items():
        for n in _public_names(mod):
            if not hasattr(mod, n):
                raise ImportError(f"{mname}.__all__ names {n!r}, which the module does not define")
            obj = getattr(mod, n)
            key = id(obj) if _kind(obj) != "data" else id((mname, n))
            objects[key] = obj
            exports.setdefault(key, []).append((mname, n))
    api = {m: ApiModule(m, mod) for m, mod in modules.items()}
    for key, where in exports.items():
        obj = objects[key]
        kind = _kind(obj)
        home = None
        defining = getattr(obj, "__module__", None) if kind != "data" else None
        for mname, n in where:
            if mname == defining and n == getattr(obj, "__name__", n):
                home = (mname, n)
        if home is None:  # defined in a private module, or only exported: the deepest exporter
            home = max(where, key=lambda w: (w[0].count("."), w[0]))
        api[home[0]].home.append((home[1], kind))
        for mname, n in where:
            if (mname, n) != home:
                api[mname].reexports.append((n, f"{home[0]}.{home[1]}", kind))
    for m in api.values():
        m.home.sort()
        m.reexports.sort()
    return api


_DIRECTIVE = {"class": "autoclass", "function": "autofunction"}

_LAYERS = ("designkit", "designkit.systems", "designkit.claims", "designkit.sections",
           "designkit.expressions", "designkit.symbolic", "designkit.problems", "designkit.observability",
           "designkit.feedback",
           "designkit.observers", "designkit.simulation", "designkit.certificates", "designkit.analysis",
           "designkit.report", "designkit.cli")


def _layer_key(name: str) -> tuple[int, str]:
    """Order modules bottom-up along the pipeline (the layer order of the architecture)."""
    top = ".".join(name.split(".")[:2])
    return (_LAYERS.index(top) if top in _LAYERS else len(_LAYERS), name)


def _page(m: ApiModule) -> str:
    title = f"``{m.name}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {m.name}", "   :no-members:", ""]
    if any(kind != "data" for _, kind in m.home):
        lines += [".. rubric:: Contents", "", ".. autosummary::", "   :nosignatures:", ""]
        # module constants and type aliases are listed below, not summarised (no signature)
        lines += [f"   {n}" for n, kind in m.home if kind != "data"]
        lines.append("")
    if m.reexports:
        # full paths to other modules' pages: autosummary wants no current module for them
        lines += [".. rubric:: Re-exported here (documented where they are defined)", "",
                  ".. py:currentmodule:: None", "", ".. autosummary::", "   :nosignatures:", ""]
        lines += [f"   {path}" for _, path, _ in m.reexports]
        lines += ["", f".. py:currentmodule:: {m.name}", ""]
    for n, kind in m.home:
        if kind == "data":
            # a module constant: its type and (when short and plain) its value, not the docstring
            # of its type (an ndarray's or a Console's); the name is relative to the module
            obj = getattr(m.module, n)
            t = type(obj)
            lines.append(f".. py:data:: {n}")
            lines.append(f"   :type: {t.__name__}" if t.__module__ == "builtins"
                         else f"   :type: {t.__module__}.{t.__qualname__}")
            value = repr(obj)
            plain = isinstance(obj, (int, float, str, tuple, frozenset))
            if plain and len(value) <= 80 and "\n" not in value:
                lines.append(f"   :value: {value}")
        else:
            lines.append(f".. {_DIRECTIVE[kind]}:: {m.name}.{n}")
            if kind == "class":
                lines += ["   :members:", "   :undoc-members:", "   :show-inheritance:"]
        lines.append("")
    return "\n".join(lines)


def _write(path: Path, text: str) -> None:
    """Write only when the content changed (keeps Sphinx's incremental builds incremental)."""
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def write_api_pages(outdir: Path, package: str = "designkit") -> list[str]:
    """Write one page per public module and an index with the package tree into ``outdir``.

    Parameters
    ----------
    outdir : pathlib.Path
        Directory (inside the Sphinx source tree) for the generated ``.rst`` files; stale pages
        of modules that no longer exist are removed.
    package : str
        The package to document.

    Returns
    -------
    list of str
        The documented module names.
    """
    api = public_api(package)
    outdir.mkdir(parents=True, exist_ok=True)
    keep = set()
    for m in api.values():
        fname = f"{m.name}.rst"
        keep.add(fname)
        _write(outdir / fname, _page(m))
    for old in outdir.glob("*.rst"):
        if old.name not in keep and old.name != "index.rst":
            old.unlink()
    lines = ["API reference", "=============", "",
             "Generated from the docstrings by walking the package: one page per public module, in",
             "the order of the pipeline's layers. Each object is documented on the page of the module",
             "that defines it; a subpackage's page lists what it re-exports.", ""]
    top = sorted((m for m in api if m.count(".") <= 1), key=_layer_key)
    for t in top:
        children = [m for m in api if m.startswith(t + ".")]
        summary = (inspect.getdoc(api[t].module) or "").split("\n\n")[0].replace("\n", " ")
        summary = summary.split(". ")[0].rstrip(".:")
        lines += [f"* :mod:`{t}` — {summary}" if summary else f"* :mod:`{t}`"]
        if children:
            lines.append("")
            lines += [f"  * :mod:`{c}`" for c in children]
            lines.append("")
    lines += ["", ".. toctree::", "   :hidden:", "", *[f"   {m}" for m in sorted(api, key=_layer_key)], ""]
    _write(outdir / "index.rst", "\n".join(lines))
    return list(api)
