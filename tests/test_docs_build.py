"""The documentation site builds with warnings as errors, and it documents what it must.

* the build (``sphinx-build -W --keep-going``) succeeds, offline, and its time is printed; it is
  built once per session (:func:`built_site`, shared with ``test_docs_browser.py``; under xdist
  the workers share it behind a lock, as ``test_report.py`` does for the quick reports);
* every public name of every public module of ``designkit`` — found here by walking the package
  independently of the generator — is an entry of the built site's inventory ``objects.inv``
  (so autodoc really documented it), as python-control's ``doc/test_sphinxdocs.py`` checks;
* every command of the typer app has a section in the CLI reference, with every option;
* every script of ``examples/`` has a gallery page that shows as many figures as the script
  saves, and the PNG files exist;
* the built pages reference no file outside the site and no network resource.
"""

from __future__ import annotations

import fcntl
import importlib
import inspect
import json
import os
import pkgutil
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def built_site(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The built HTML directory and the build's record (return code, output tail, seconds)."""
    pytest.importorskip("sphinx", reason="the docs extra is not installed (pip install -e '.[docs]')")
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "designkit-docs"
    root.mkdir(exist_ok=True)
    html = root / "html"
    with open(root / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = root / "done.json"
        if not done.exists():
            env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
            env.setdefault("DESIGNKIT_CACHE_DIR", str(ROOT / ".numba_cache"))
            cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                   "-d", str(root / "doctrees"), str(DOCS), str(html)]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=1500)
            rec = {"rc": proc.returncode, "seconds": time.perf_counter() - t0,
                   "stdout": proc.stdout[-6000:], "stderr": proc.stderr[-12000:], "cmd": " ".join(cmd)}
            done.write_text(json.dumps(rec))
        rec = json.loads(done.read_text())
    return html, rec


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    html, rec = built_site(tmp_path_factory)
    assert rec["rc"] == 0, f"sphinx-build -W failed:\n{rec['stderr']}\n{rec['stdout']}"
    print(f"docs build: {rec['seconds']:.1f} s ({rec['cmd']})")
    return html


def test_build_has_no_warnings(site: Path) -> None:
    assert (site / "index.html").is_file()
    for page in ("install", "tutorial", "own_system", "report", "theory", "benchmarks",
                 "generated/cli", "api/index", "gallery/index"):
        assert (site / f"{page}.html").is_file(), page


def _inventory(site: Path) -> dict[str, set[str]]:
    from sphinx.util.inventory import InventoryFile

    with open(site / "objects.inv", "rb") as f:
        inv = InventoryFile.load(f, "", lambda base, uri: uri)
    out: dict[str, set[str]] = {}
    data = inv.data if hasattr(inv, "data") else inv  # Sphinx >= 8.2 returns an _Inventory
    for role, entries in data.items():
        out[role] = set(entries)
    return out


def _public_objects() -> list[tuple[str, str, object]]:
    """(module, name, object) for every public name: ``__all__``, or public defs of the module."""
    import designkit

    names = ["designkit"] + [m.name for m in pkgutil.walk_packages(designkit.__path__, "designkit.")]
    out = []
    for mname in names:
        if any(part.startswith("_") for part in mname.split(".")):
            continue
        mod = importlib.import_module(mname)
        public = getattr(mod, "__all__", None)
        if public is None:
            public = [n for n, o in vars(mod).items() if not n.startswith("_")
                      and (inspect.isfunction(o) or inspect.isclass(o)) and o.__module__ == mname]
        out += [(mname, n, getattr(mod, n)) for n in public if not n.startswith("__")]
    return out


def test_every_public_name_is_in_the_api_reference(site: Path) -> None:
    inv = _inventory(site)
    documented = set().union(*(inv.get(r, set()) for r in ("py:function", "py:class", "py:data",
                                                             "py:method", "py:attribute")))
    modules = inv.get("py:module", set())
    objects = _public_objects()
    assert len(objects) > 100
    by_id: dict[int, set[str]] = {}
    for mname, n, obj in objects:
        by_id.setdefault(id(obj), set()).add(f"{mname}.{n}")
    missing = []
    for mname, n, obj in objects:
        assert mname in modules, f"module {mname} has no page"
        # documented under this path or under another public path of the same object
        if not (by_id[id(obj)] & documented):
            missing.append(f"{mname}.{n}")
    assert missing == [], f"public names missing from the API reference: {missing}"


def test_public_functions_have_their_own_entry_with_a_signature(site: Path) -> None:
    """A function's entry is a real autodoc entry: its page shows the signature's parameters."""
    from designkit.simulation import simulate_batch

    page = (site / "api" / f"{simulate_batch.__module__}.html").read_text(encoding="utf-8")
    anchor = f'id="{simulate_batch.__module__}.simulate_batch"'
    assert anchor in page
    sig = page[page.index(anchor):page.index(anchor) + 20000]
    for p in inspect.signature(simulate_batch).parameters:
        assert f">{p}<" in sig, p


def test_cli_reference_lists_every_command_and_option(site: Path) -> None:
    import typer.main

    from designkit.cli.main import app

    page = (site / "generated" / "cli.html").read_text(encoding="utf-8")
    root = typer.main.get_command(app)

    def walk(cmd, path: str) -> None:  # noqa: ANN001
        anchor = "cli-" + path.replace(" ", "-")
        assert f'id="{anchor}"' in page, path
        section = page[page.index(f'id="{anchor}"'):]
        for p in cmd.params:
            for opt in getattr(p, "opts", []):
                if opt.startswith("-"):
                    assert opt in section[:60000], f"{path}: option {opt}"
        for name, sub in (getattr(cmd, "commands", None) or {}).items():
            walk(sub, f"{path} {name}")

    walk(root, "designkit")


def test_gallery_shows_every_example_and_its_figures(site: Path) -> None:
    scripts = sorted((ROOT / "examples").glob("*.py"))
    assert scripts
    for script in scripts:
        page = site / "gallery" / f"{script.stem}.html"
        assert page.is_file(), f"no gallery page for {script.name}"
        html = page.read_text(encoding="utf-8")
        n_saved = len(re.findall(r"\.savefig\(", script.read_text(encoding="utf-8")))
        imgs = re.findall(r'<img[^>]+src="([^"]*sphx_glr_[^"]+\.png)"', html)
        imgs = [i for i in imgs if "thumb" not in i]
        assert len(imgs) >= n_saved, f"{script.name} saves {n_saved} figure(s), page shows {len(imgs)}"
        for src in imgs:
            f = (page.parent / src).resolve()
            assert f.is_file() and f.stat().st_size > 5_000, f
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "sphx-glr-script-out" in html or n_saved == 0 or imgs, script.name


def test_pages_reference_only_the_site(site: Path) -> None:
    """No page loads anything from the network or from outside the site (offline by construction)."""
    bad = []
    pages = [p for p in site.rglob("*.html") if not {"_static", "_sources"} & set(p.relative_to(site).parts)]
    assert len(pages) > 50
    for page in pages:
        html = page.read_text(encoding="utf-8")
        for m in re.finditer(r'<(?:script|link|img)[^>]+(?:src|href)="([^"]+)"', html):
            url = m.group(1)
            if re.match(r"^[a-z]+:", url) and not url.startswith("data:"):
                bad.append((page.name, url))
            elif not url.startswith(("data:", "#")):
                target = (page.parent / url.split("#")[0].split("?")[0]).resolve()
                if not str(target).startswith(str(site.resolve())) or not target.exists():
                    bad.append((page.name, url))
    assert bad == [], bad[:20]
