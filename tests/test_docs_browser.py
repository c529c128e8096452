"""The built documentation site in headless Chromium (Debian's ``chromium``, driven by playwright).

Opens the index and the tutorial page from ``file://`` and asserts: no console error and no page
error, no request that leaves the site's own files (offline by construction: no CDN, no web
font), and every formula typeset by the local MathJax into an SVG with a non-zero box — as many
typeset formulas as the page has math elements.  Screenshots go to ``artifacts/`` (git-ignored).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

try:  # tests/ is a plain directory (rootdir-relative imports) ...
    from test_docs_build import ROOT, built_site
except ImportError:  # pragma: no cover - ... or a package
    from tests.test_docs_build import ROOT, built_site

pytestmark = pytest.mark.browser

ARTIFACTS = ROOT / "artifacts"


def _chromium() -> str | None:
    for cand in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if cand and Path(cand).is_file():
            return cand
    return None


@pytest.fixture(scope="module")
def browser():  # noqa: ANN201
    exe = _chromium()
    if exe is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it with apt-get)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="the playwright package (test extra) is not installed")
    profile = tempfile.mkdtemp(prefix="designkit-docs-chromium-")
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=exe, headless=True, viewport={"width": 1280, "height": 900},
            args=["--no-sandbox", "--headless", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"],
        )
        try:
            yield context
        finally:
            context.close()
            shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    html, rec = built_site(tmp_path_factory)
    assert rec["rc"] == 0, f"sphinx-build -W failed:\n{rec['stderr']}"
    return html


def _open(browser, url: str):  # noqa: ANN001, ANN202
    page = browser.new_page()
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(url, wait_until="load")
    return page, errors, requests


def _math_boxes(page) -> tuple[int, list[list[float]]]:  # noqa: ANN001
    """Wait for MathJax, then (number of math elements, boxes of the typeset SVGs)."""
    page.wait_for_function("() => window.MathJax && MathJax.startup && MathJax.startup.promise",
                           timeout=30_000)
    page.evaluate("() => MathJax.startup.promise")
    n_math = page.evaluate("() => document.querySelectorAll('span.math, div.math').length")
    # each math element holds the SVG MathJax typeset for it (its first, outermost one)
    boxes = page.eval_on_selector_all(
        "span.math, div.math",
        "els => els.map(e => { const s = e.querySelector('mjx-container svg');"
        " if (!s) return [0, 0]; const r = s.getBoundingClientRect(); return [r.width, r.height]; })")
    return n_math, boxes


@pytest.mark.parametrize("name", ["index", "tutorial"])
def test_page_renders_offline_with_math(browser, site: Path, name: str) -> None:  # noqa: ANN001
    page, errors, requests = _open(browser, (site / f"{name}.html").as_uri())
    n_math, boxes = _math_boxes(page)
    assert n_math > 3, "the page has formulas"
    assert len(boxes) == n_math, f"{len(boxes)} typeset formulas for {n_math} math elements"
    assert all(w > 0 and h > 0 for w, h in boxes), [b for b in boxes if not (b[0] and b[1])]
    # display math is laid out as mathematics: a fraction or matrix is taller than a line of text
    if name == "tutorial":
        tall = page.eval_on_selector_all(
            "div.math mjx-container svg", "els => els.map(e => e.getBoundingClientRect().height)")
        line = page.evaluate("() => parseFloat(getComputedStyle(document.body).lineHeight) || 24")
        assert not tall or max(tall) > 0.8 * line
        # the doctest blocks are shown as code
        assert page.eval_on_selector_all("div.highlight-pycon, div.doctest", "els => els.length") > 10
    page.wait_for_timeout(300)  # late console messages (lazy scripts) are still caught
    assert errors == [], errors
    outside = [u for u in requests if not u.startswith(("file:", "data:", "about:", "blob:"))]
    assert outside == [], f"requests outside the site: {outside}"
    site_root = site.resolve().as_uri()
    foreign = [u for u in requests if u.startswith("file:") and not u.startswith(site_root)]
    assert foreign == [], f"files outside the site: {foreign}"
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / f"docs_{name}.png"
    page.screenshot(path=str(shot), full_page=False)
    print(f"screenshot: {shot}")
    assert shot.stat().st_size > 10_000
    page.close()
