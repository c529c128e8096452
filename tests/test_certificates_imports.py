"""The certificate and analysis layers read from their imports (issue 12): nothing reaches up.

Parsed with ``ast`` from the source (no import): for every module of the listed subpackages, the
designkit modules it imports at module level must lie in its own subpackage or below it in the
pipeline ``analysis → certificates → simulation → observers → feedback → observability``.  The
whole-package test (function-level imports too) is ``tests/test_layering.py``; this one pins the
part the certificates/analysis refactor owns.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "designkit"
ORDER = ["cli", "report", "analysis", "certificates", "simulation", "observers", "feedback",
         "observability", "problems", "symbolic"]


def _module_level_imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("designkit."):
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("designkit.")]
    return out


def _unit(module: str) -> str:
    return module.split(".")[1]


@pytest.mark.parametrize("sub", ["certificates", "analysis"])
def test_module_level_imports_go_down_the_pipeline(sub):
    me = ORDER.index(sub)
    bad = []
    for f in sorted((ROOT / sub).glob("*.py")):
        for line, mod in _module_level_imports(f):
            u = _unit(mod)
            if u in ORDER and ORDER.index(u) < me:
                bad.append(f"{f.name}:{line} imports {mod}")
    assert not bad, bad


def test_lemma1_is_the_bottom_of_the_semiglobal_chain():
    # Lemma 1's threshold needs no certificate, cell or simulator
    assert _module_level_imports(ROOT / "certificates" / "lemma1.py") == []


@pytest.mark.parametrize("path", ["observability/loop.py", "feedback/__init__.py"])
def test_moved_code_left_no_upward_import_behind(path):
    mods = [m for _, m in _module_level_imports(ROOT / path)]
    assert not [m for m in mods if _unit(m) in ("simulation", "analysis")], mods


def test_certificate_modules_import_only_later_modules_of_the_documented_order():
    # the order stated in designkit/certificates/__init__.py's docstring, as data
    order = ["general", "design", "dissipation", "semiglobal", "lyapunov", "strict_search", "centre_region",
             "region", "cells", "strict",
             "feedback_field", "lemma1", "sos_annulus", "piecewise", "observer", "local", "sos",
             "intervals", "base"]
    files = {f.stem for f in (ROOT / "certificates").glob("*.py")} - {"__init__"}
    assert files == set(order), files ^ set(order)
    bad = []
    for i, name in enumerate(order):
        for node in ast.walk(ast.parse((ROOT / "certificates" / f"{name}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("designkit.certificates."):
                dep = node.module.split(".")[2]
                if order.index(dep) <= i:
                    bad.append(f"{name} imports {dep}")
    assert not bad, bad
