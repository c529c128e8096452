"""Every parameter of every public function of designkit is named in its numpydoc docstring.

In the style of python-control's ``control/tests/docstrings_test.py``: import every module of the
``designkit`` package, take its public names (``__all__`` when the module defines it, else the
names not starting with ``_``) that are *defined* in that module (re-exports are checked where they
are defined), and for each public function, each public method of a public class (defined in the
class itself, not inherited) and each public class (its constructor's signature, e.g. a
dataclass's fields) parse the docstring with :mod:`numpydoc.docscrape` and check that every
parameter of the signature — except ``self``/``cls`` and ``*args``/``**kwargs`` — appears in its
``Parameters`` (or ``Other Parameters``) section; for a class the ``Attributes`` section counts
too.  A unit without parameters is not counted.

Two assertions:

* over the whole package, at least 90 % of the counted units document every parameter (this
  fails until every part of issue 12 has landed — expected; the misses are printed);
* in the files of the symbolic / problems / observability layers, ``systems.py``,
  ``__init__.py`` and ``proofs/``, 100 %.

Why the count differs from ``python3 /work/shared/tools/layering.py . designkit``
(``params_documented`` / ``params_total``), which reads the source with ``ast``:

* layering.py counts every ``def`` whose name does not start with ``_`` anywhere in a file —
  also functions nested inside functions (e.g. a local ``rhs(t, w)``), methods of private
  classes (``_Where.error``) and methods of a ``Protocol``; this test sees only what a user can
  reach: module-level public names and the methods of public classes;
* layering.py accepts a parameter name anywhere in the docstring (a word match, so "u" in any
  formula counts); this test requires an entry in the ``Parameters`` section;
* layering.py counts ``*args``/``**kwargs`` and does not count classes; this test skips the
  former and counts each public class's constructor;
* a name re-exported by several modules is counted once here (where it is defined).

Both numbers are printed by :func:`test_package_docstring_coverage` for comparison.
"""

from __future__ import annotations

import importlib
import inspect
import json
import pkgutil
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from numpydoc.docscrape import NumpyDocString

import designkit

ROOT = Path(__file__).resolve().parents[1]
THRESHOLD = 0.90
LAYERING_TOOL = Path("/work/shared/tools/layering.py")

# the files whose public API must be documented completely (the arch-doc part of issue 12)
OWNED_PREFIXES = ("designkit/symbolic/", "designkit/problems/", "designkit/observability/")
OWNED_FILES = ("designkit/systems.py", "designkit/__init__.py")
NOT_OWNED = ("designkit/symbolic/report.py", "designkit/observability/report.py",
             "designkit/observability/loop.py")


@dataclass(frozen=True)
class Unit:
    """One documented callable: where it is defined, its parameters and the undocumented ones."""

    qualname: str
    file: str
    params: tuple[str, ...]
    missing: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.missing


def _modules(package: ModuleType) -> list[ModuleType]:
    mods = [package]
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        mods.append(importlib.import_module(info.name))  # an import error is a test failure
    return mods


def _public_names(mod: ModuleType) -> list[str]:
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n in vars(mod) if not n.startswith("_")]
    return list(names)


def _documented(obj: Any, sections: tuple[str, ...]) -> set[str]:
    doc = inspect.getdoc(obj) or ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parsed = NumpyDocString(doc)
    names: set[str] = set()
    for section in sections:
        for p in parsed[section]:
            for name in p.name.split(","):
                names.add(name.strip().lstrip("*"))
    return names


def _parameters(obj: Any) -> tuple[str, ...] | None:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    return tuple(p.name for p in sig.parameters.values()
                 if p.name not in ("self", "cls")
                 and p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD))


def _file_of(obj: Any) -> str:
    try:
        return str(Path(inspect.getfile(obj)).resolve().relative_to(ROOT))
    except (TypeError, ValueError):
        return "?"


def _unit(obj: Any, qualname: str, sections: tuple[str, ...], params: tuple[str, ...]) -> Unit:
    doc = _documented(obj, sections)
    return Unit(qualname, _file_of(obj), params, tuple(p for p in params if p not in doc))


def _function_units(func: Any, qualname: str) -> list[Unit]:
    params = _parameters(func)
    if not params:
        return []
    return [_unit(func, qualname, ("Parameters", "Other Parameters"), params)]


def _class_units(cls: type, qualname: str) -> list[Unit]:
    out = []
    if not getattr(cls, "_is_protocol", False):
        params = _parameters(cls)
        if params:
            out.append(_unit(cls, qualname, ("Parameters", "Other Parameters", "Attributes"), params))
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        func = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
        if inspect.isfunction(func):
            out.extend(_function_units(func, f"{qualname}.{name}"))
    return out


def collect(modules: list[ModuleType]) -> list[Unit]:
    """Every counted unit of the given modules (each object once, where it is defined)."""
    units: list[Unit] = []
    seen: set[int] = set()
    for mod in modules:
        for name in _public_names(mod):
            obj = getattr(mod, name, None)
            if obj is None or id(obj) in seen or getattr(obj, "__module__", None) != mod.__name__:
                continue
            seen.add(id(obj))
            qual = f"{mod.__name__}.{name}"
            if inspect.isclass(obj):
                units.extend(_class_units(obj, qual))
            elif inspect.isfunction(obj):
                units.extend(_function_units(obj, qual))
    return units


def _owned(file: str) -> bool:
    if file in NOT_OWNED:
        return False
    return file.startswith(OWNED_PREFIXES) or file in OWNED_FILES or file.startswith("proofs/")


@pytest.fixture(scope="module")
def units() -> list[Unit]:
    import proofs

    return collect(_modules(designkit)) + collect(_modules(proofs))


def _layering_counts() -> dict[str, Any] | None:
    if not LAYERING_TOOL.is_file():
        return None
    out = subprocess.run([sys.executable, str(LAYERING_TOOL), str(ROOT), "designkit"],
                         capture_output=True, text=True, timeout=120)
    try:
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return None


def test_collector_sees_a_missing_parameter():
    """The checker itself: an undocumented parameter is found, a documented one is not."""

    def documented(a: int, b: int = 0) -> int:
        """Add.

        Parameters
        ----------
        a, b : int
            The summands.
        """
        return a + b

    def half(a: int, b: int) -> int:
        """Add a and b (named in the text, but not in a Parameters section).

        Parameters
        ----------
        a : int
            One summand.
        """
        return a + b

    assert _function_units(documented, "documented")[0].missing == ()
    assert _function_units(half, "half")[0].missing == ("b",)
    assert _function_units(lambda: 0, "nothing") == []  # no parameters: not counted


def test_package_docstring_coverage(units):
    """≥ 90 % of the public functions, methods and classes of designkit name every parameter."""
    pkg = [u for u in units if u.file.startswith("designkit/")]
    ok = sum(u.ok for u in pkg)
    frac = ok / len(pkg)
    misses = [f"{u.file}: {u.qualname} — missing {', '.join(u.missing)}" for u in pkg if not u.ok]
    print(f"\ndocstring coverage (numpydoc Parameters): {ok}/{len(pkg)} = {frac:.1%}")
    lay = _layering_counts()
    if lay is not None:
        print(f"layering.py (word match, ast): {lay['params_documented']}/{lay['params_total']}")
    print("\n".join(misses))
    assert len(pkg) > 100  # the walk found the package, not an empty list
    assert frac >= THRESHOLD, f"{len(misses)} undocumented units (listed above)"


def test_owned_files_are_fully_documented(units):
    """symbolic/, problems/, observability/ (but its report.py, loop.py), systems.py, proofs/: 100 %."""
    mine = [u for u in units if _owned(u.file)]
    assert len(mine) > 50
    misses = [f"{u.file}: {u.qualname} — missing {', '.join(u.missing)}" for u in mine if not u.ok]
    assert misses == [], "\n".join(misses)
