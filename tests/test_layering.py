"""The import graph of designkit runs down the pipeline (issue 12).

The graph is built here from the source with :mod:`ast` — every ``import`` and ``from … import``
of a designkit module, at module level and inside functions — independently of import-linter,
which checks the same layer order from ``[tool.importlinter]`` in pyproject.toml (run below when
it is installed).  Stated:

(a) no cycle between subpackages (the subpackage graph is a DAG);
(b) every import goes down (or stays inside) the layer order :data:`LAYERS`;
(c) at most :data:`MAX_LOCAL_IMPORTS` function-local imports of designkit modules in the whole
    package, each with its reason in a comment on its line or the line above.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "designkit"

#: The pipeline, top to bottom (the common brief's order, written once).  A module may import
#: only from its own layer or a lower one; the last layer is the base of single modules.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("cli",),
    ("report",),
    ("analysis",),
    ("certificates",),
    ("simulation",),
    ("observers",),
    ("feedback",),
    ("observability",),
    ("problems",),
    ("symbolic",),
    ("systems", "claims", "sections"),
    ("expressions",),   # the whitelist parser of user text (issue 17); systems.py builds on it
    ("limits",),        # the resource limits and bounded readers of user files (issue 17)
)

MAX_LOCAL_IMPORTS = 16  # the CLI commands' lazy imports (one more for `designkit check`, issue 17)

_RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


@dataclass(frozen=True)
class Edge:
    """One import of a designkit module by a designkit module."""

    source: str  # importing module, dotted
    target: str  # imported module, dotted
    path: Path
    line: int
    local: bool  # inside a function


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve_relative(module: str, is_package: bool, level: int, name: str | None) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join(base + ([name] if name else []))


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str, path: Path, is_package: bool) -> None:
        self.module, self.path, self.is_package = module, path, is_package
        self.depth = 0
        self.edges: list[Edge] = []

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function  # noqa: N815

    def _add(self, target: str, node: ast.stmt) -> None:
        if target == "designkit" or target.startswith("designkit."):
            self.edges.append(Edge(self.module, target, self.path, node.lineno, self.depth > 0))

    def visit_Import(self, node: ast.Import) -> None:  # noqa: N802
        for alias in node.names:
            self._add(alias.name, node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:  # noqa: N802
        if node.level:
            target = _resolve_relative(self.module, self.is_package, node.level, node.module)
        else:
            target = node.module or ""
        self._add(target, node)


def import_edges() -> list[Edge]:
    """Every import of a designkit module in the designkit sources."""
    edges: list[Edge] = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        c = _Collector(_module_name(path), path, path.name == "__init__.py")
        c.visit(tree)
        edges.extend(c.edges)
    return edges


def unit(module: str) -> str | None:
    """The layer unit of a module: its subpackage, or the base module's name; None for the root."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


EDGES = import_edges()


def test_the_graph_is_not_empty_and_sees_local_imports() -> None:
    # the collector must see both kinds, or (a)–(c) below would pass vacuously
    assert len(EDGES) > 100
    assert any(e.local for e in EDGES)
    assert {unit(e.source) for e in EDGES} >= {"cli", "report", "certificates", "simulation"}


def test_every_subpackage_and_base_module_has_a_layer() -> None:
    units = {unit(_module_name(p)) for p in PACKAGE.rglob("*.py")} - {None}
    missing = sorted(u for u in units if u not in _RANK)
    assert not missing, f"modules outside the layer order (add them to LAYERS): {missing}"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def test_cycle_finder_finds_a_known_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_cycle_between_subpackages() -> None:
    graph: dict[str, set[str]] = {}
    witness: dict[tuple[str, str], Edge] = {}
    for e in EDGES:
        s, t = unit(e.source), unit(e.target)
        if s is None or t is None or s == t:
            continue
        graph.setdefault(s, set()).add(t)
        witness.setdefault((s, t), e)
    cycles = _cycles(graph)
    lines = []
    for comp in cycles:
        for (s, t), e in sorted(witness.items()):
            if s in comp and t in comp:
                lines.append(f"{s} -> {t}: {e.path.relative_to(ROOT)}:{e.line}")
    assert not cycles, f"import cycles between subpackages {cycles}:\n" + "\n".join(lines)


def test_every_import_goes_down_the_pipeline() -> None:
    up = []
    for e in EDGES:
        s, t = unit(e.source), unit(e.target)
        if s is None or t is None or s == t:
            continue
        if _RANK[t] < _RANK[s]:
            up.append(f"{e.path.relative_to(ROOT)}:{e.line}: {e.source} imports {e.target} "
                      f"({s} is below {t})")
    assert not up, "imports up the pipeline:\n" + "\n".join(up)


def _has_reason(lines: list[str], lineno: int) -> bool:
    """A comment on the import's line, or on the line above its block of consecutive imports."""
    if "#" in lines[lineno - 1]:
        return True
    k = lineno - 2
    while k >= 0 and lines[k].strip().startswith(("from ", "import ")):
        k -= 1
    return k >= 0 and lines[k].strip().startswith("#")


def test_few_function_local_imports_each_with_its_reason() -> None:
    local = [e for e in EDGES if e.local]
    # one import statement may name several modules; count statements
    statements = sorted({(e.path, e.line) for e in local})
    texts = {p: p.read_text(encoding="utf-8").splitlines() for p, _ in statements}
    unexplained = [f"{p.relative_to(ROOT)}:{ln}" for p, ln in statements if not _has_reason(texts[p], ln)]
    where = "\n".join(f"{p.relative_to(ROOT)}:{ln}" for p, ln in statements)
    assert len(statements) <= MAX_LOCAL_IMPORTS, (
        f"{len(statements)} function-local imports of designkit modules (at most "
        f"{MAX_LOCAL_IMPORTS}); keep only those that keep a heavy dependency off an import path:\n"
        + where)
    assert not unexplained, "function-local imports without a reason comment:\n" + "\n".join(unexplained)


def test_pyproject_contract_states_the_same_layers() -> None:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    (contract,) = [c for c in cfg["contracts"] if c["type"] == "layers"]
    got = tuple(tuple(m.strip().strip("()").removeprefix("designkit.") for m in layer.split(":"))
                for layer in contract["layers"])
    assert got == LAYERS


def test_import_linter_layers_contract() -> None:
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(exe).exists():
        pytest.skip("import-linter is not installed (pip install import-linter)")
    res = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=600,
                         env={"PYTHONPATH": str(ROOT), "PATH": str(Path(sys.executable).parent)})
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
