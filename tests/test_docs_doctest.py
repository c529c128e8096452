"""The code on the documentation pages and in the docstrings runs and prints what it says.

Every ``>>>`` example of ``docs/*.rst`` and of every public module's docstrings is executed with
scipy-doctest: numbers are compared with ``np.allclose(want, got, rtol=1e-2, atol=1e-8)``
(scipy-doctest's defaults), everything else as text; ``# doctest: +SKIP`` marks the few steps
that are too slow for the suite (the full report), and the page says so next to them.  Each page
runs in a fresh namespace from the repository root, as a reader pasting it would; the report page
runs next to the suite's quick drone report (``report/certificate.json``).
"""

from __future__ import annotations

import doctest
import importlib
import re
import sys
from contextlib import nullcontext
from pathlib import Path

import pytest

scipy_doctest = pytest.importorskip("scipy_doctest", reason="the docs extra (scipy-doctest) is not installed")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))

PAGES = sorted(p for p in DOCS.glob("*.rst") if ">>>" in p.read_text(encoding="utf-8"))


def _config() -> scipy_doctest.DTConfig:
    config = scipy_doctest.DTConfig()
    config.optionflags |= doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    return config


def test_pages_with_examples_exist() -> None:
    """The tutorial and the own-system guide carry runnable examples (not only prose)."""
    names = {p.name for p in PAGES}
    assert {"tutorial.rst", "own_system.rst"} <= names, names


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_page_examples(page: Path, monkeypatch: pytest.MonkeyPatch,
                       tmp_path_factory: pytest.TempPathFactory) -> None:
    if page.name == "report.rst":
        # the page re-checks report/certificate.json of `designkit report --quick`, from the
        # directory the report was written in: the suite's quick drone report
        try:
            from test_report import quick_reports
        except ImportError:  # pragma: no cover
            from tests.test_report import quick_reports
        a, _, info = quick_reports(tmp_path_factory)
        assert (a / "certificate.json").is_file(), info["A"]
        here = tmp_path_factory.mktemp("report-page")
        (here / "report").symlink_to(a, target_is_directory=True)
        monkeypatch.chdir(here)
    else:
        monkeypatch.chdir(ROOT)  # the pages' paths are relative to the repository root
    # scipy-doctest would run the page in an empty temporary directory; a reader runs it here
    monkeypatch.setattr(scipy_doctest.frontend, "temp_cwd", lambda test, resources=None: nullcontext())
    result, _ = scipy_doctest.testfile(str(page), module_relative=False, config=_config(),
                                       report=True, verbose=0)
    prompts = re.findall(r"^\s*>>> .*$", page.read_text(encoding="utf-8"), flags=re.M)
    expected = sum("doctest: +SKIP" not in line for line in prompts)
    assert result.attempted == expected, "every >>> line that is not skipped must run as an example"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {page.name} failed"


def _modules_with_examples() -> list[str]:
    import apigen

    out = []
    for name, m in apigen.public_api("designkit").items():
        finder = doctest.DocTestFinder(exclude_empty=True)
        if any(t.examples for t in finder.find(m.module, name)):
            out.append(name)
    return out


MODULES = _modules_with_examples()


@pytest.mark.parametrize("modname", MODULES or ["(none)"])
def test_docstring_examples(modname: str) -> None:
    if modname == "(none)":
        pytest.skip("no public docstring of designkit has an Examples section yet")
    mod = importlib.import_module(modname)
    result, _ = scipy_doctest.testmod(mod, config=_config(), report=True, verbose=0)
    assert result.attempted > 0
    assert result.failed == 0, f"{result.failed} of {result.attempted} docstring examples of {modname} failed"
