"""The report page rendered in headless Chromium (Debian's ``chromium``, driven by playwright).

Asserts: no console errors and no request leaves the page's own files (self-contained, offline),
every inline SVG figure has a non-zero rendered size, every MathML element lays out with a
non-zero box, and the summary table lists exactly the claims of ``certificate.json``.  A
screenshot of the first screen is saved under ``artifacts/`` (git-ignored) and its path printed.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

try:  # tests/ is a plain directory (rootdir-relative imports) ...
    from test_report import quick_reports
except ImportError:  # pragma: no cover - ... or a package
    from tests.test_report import quick_reports

pytestmark = pytest.mark.browser

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"


def _chromium() -> str | None:
    for cand in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if cand and Path(cand).is_file():
            return cand
    return None


@pytest.fixture(scope="module")
def browser_page():  # noqa: ANN201
    exe = _chromium()
    if exe is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it with apt-get)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="the playwright package (test extra) is not installed")
    import tempfile

    profile = tempfile.mkdtemp(prefix="designkit-chromium-")
    with sync_api.sync_playwright() as pw:
        # a fresh profile: playwright passes it to chromium as --user-data-dir
        context = pw.chromium.launch_persistent_context(
            profile,
            executable_path=exe,
            headless=True,
            viewport={"width": 1280, "height": 900},
            args=["--no-sandbox", "--headless", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"],
        )
        try:
            yield context
        finally:
            context.close()
            shutil.rmtree(profile, ignore_errors=True)


def test_report_renders_in_chromium(browser_page, tmp_path_factory: pytest.TempPathFactory) -> None:  # noqa: ANN001
    a, _, info = quick_reports(tmp_path_factory)
    html = a / "report.html"
    assert html.is_file(), info["A"]
    cert = json.loads((a / "certificate.json").read_text())

    page = browser_page.new_page()
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(html.as_uri(), wait_until="load")

    assert errors == []
    outside = [u for u in requests if not u.startswith(("file:", "data:", "about:"))]
    assert outside == [], "the page must be self-contained"

    n_figs = sum(len(cert[k]["figures"]) for k in
                 ("problem", "embedding", "observability", "feedback", "observer", "local_stability",
                  "lyapunov", "semiglobal", "simulations", "kalman_comparison"))
    fig_boxes = page.eval_on_selector_all(
        "svg.figure", "els => els.map(e => { const r = e.getBoundingClientRect();"
                      " return [r.width, r.height]; })")
    assert len(fig_boxes) == n_figs
    assert all(w > 0 and h > 0 for w, h in fig_boxes), fig_boxes

    # formulas folded in <details> (very long ones) are measured unfolded
    page.evaluate("() => document.querySelectorAll('details').forEach(d => { d.open = true; })")
    math_boxes = page.eval_on_selector_all(
        "math", "els => els.map(e => { const r = e.getBoundingClientRect();"
                " return [r.width, r.height, e.namespaceURI]; })")
    assert math_boxes, "the page shows formulas"
    assert all(ns == "http://www.w3.org/1998/Math/MathML" for _, _, ns in math_boxes)
    assert all(w > 0 and h > 0 for w, h, _ in math_boxes), [b for b in math_boxes if not (b[0] and b[1])]
    # MathML really lays out as mathematics: a matrix (mtable) is taller than one line of text
    tall = page.eval_on_selector_all(
        "math mtable", "els => els.map(e => e.getBoundingClientRect().height)")
    line = page.evaluate("() => parseFloat(getComputedStyle(document.body).lineHeight)")
    assert tall and max(tall) > 1.5 * line

    rows = page.eval_on_selector_all("#claims-table tbody tr", "els => els.map(e => e.dataset.claimId)")
    assert sorted(rows) == sorted(c["id"] for c in cert["claims"])
    assert len(rows) == len(cert["claims"])

    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report_first_screen.png"
    page.screenshot(path=str(shot))
    page.screenshot(path=str(ARTIFACTS / "report_full_page.png"), full_page=True)
    print(f"screenshot of the first screen: {shot}")
    assert shot.stat().st_size > 10_000
    page.close()
