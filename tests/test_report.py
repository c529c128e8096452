"""Tests of the certificate report (issue 8).

Unit tests build reports from SectionResults constructed here (fake stages: ``Stage`` objects
whose section functions return them), so the verdict rules, the failure handling, the JSON and
the figures are tested independently of the real stages.  The integration tests run
``designkit report --quick`` twice through the CLI (once per test session, shared by the xdist
workers) and check the files it writes and the byte-identity of ``certificate.json``.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import sympy as sp  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from designkit.claims import ClaimResult  # noqa: E402
from designkit.cli.main import app  # noqa: E402
from designkit.report import build as build_mod  # noqa: E402
from designkit.report.context import ReportContext  # noqa: E402
from designkit.report.figures import render_figure  # noqa: E402
from designkit.report.jsonout import canonical, dumps, is_timing_key  # noqa: E402
from designkit.report.mathml import to_mathml  # noqa: E402
from designkit.report.stages import REQUIRED_SECTIONS, Stage, merge_claims  # noqa: E402
from designkit.sections import SectionResult  # noqa: E402

TOP_KEYS = ("problem", "embedding", "observability", "feedback", "observer", "local_stability",
            "lyapunov", "semiglobal", "simulations", "kalman_comparison", "claims", "verified", "versions",
            "generated_at", "design")


# ---------------------------------------------------------------------------------------------
# fake stages
# ---------------------------------------------------------------------------------------------


def _claim(cid: str, status: str = "PASS", margin: float | None = 1.0) -> ClaimResult:
    return ClaimResult(id=cid, statement=f"statement of {cid}", method="test", status=status,  # type: ignore[arg-type]
                       margin=margin, section="test")


def _figure(seed: int = 0) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(4, 3))
    rng = np.random.default_rng(seed)
    ax.plot(rng.normal(size=20), "o-", label="a")
    ax.set_title(f"figure {seed}")
    ax.legend()
    return fig


def _install_fake(monkeypatch: pytest.MonkeyPatch, behaviours: dict[str, object],
                  paper: list[ClaimResult]) -> dict[str, list[ReportContext]]:
    """Replace the report's stages by one fake stage per key; returns the contexts each received."""
    seen: dict[str, list[ReportContext]] = {}
    stages = []
    for key, behaviour in behaviours.items():
        def fn(ctx: ReportContext, _b: object = behaviour, _k: str = key) -> object:
            seen.setdefault(_k, []).append(ctx)
            if _b == "raise":
                raise RuntimeError(f"boom in {_k}")
            if _b == "not a section":
                return {"key": _k}
            assert isinstance(_b, SectionResult)
            return _b

        stages.append(Stage(key, f"Title {key}", "things", fn))
    monkeypatch.setenv("DESIGNKIT_REPORT_JOBS", "1")  # the fake claims live in this process only
    monkeypatch.setattr(build_mod, "STAGES", tuple(stages))
    monkeypatch.setattr(build_mod, "run_paper_claims", lambda on_start=None: list(paper))
    return seen


def _ok(key: str, claims: list[ClaimResult] | None = None, **kw: object) -> SectionResult:
    kw.setdefault("data", {"value": 1.5, "key": key})
    return SectionResult(key=key, title=f"T {key}", claims=claims or [_claim(f"{key}_claim")],
                         **kw)  # type: ignore[arg-type]


def _all_ok(design_certified: bool = True) -> dict[str, object]:
    d: dict[str, object] = {k: _ok(k) for k in REQUIRED_SECTIONS}
    d["semiglobal"] = _ok("semiglobal", data={"value": 1.5, "design": {
        "certified": design_certified, "message": "fake design verdict"}})
    return d


@pytest.mark.parametrize("case", ["not certified", "no verdict"])
def test_exit_status_needs_a_certified_design(case: str, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    # the paper's claims all pass, but the design is not certified (or has no verdict): the
    # claims keep their own verdict (verified), the report's exit status is 1
    beh = _all_ok(design_certified=False)
    if case == "no verdict":
        beh["semiglobal"] = _ok("semiglobal")
    _install_fake(monkeypatch, beh, [_claim("paper_a")])
    res = build_mod.build_report(alpha=2.0, out=tmp_path / "r", quick=True)
    assert res.verified and not res.design_certified and res.exit_code == 1
    cert = json.loads((tmp_path / "r" / "certificate.json").read_text())
    assert cert["verified"] is True and cert["design"]["certified"] is False
    html = (tmp_path / "r" / "report.html").read_text()
    assert "DESIGN NOT CERTIFIED" in html and ">VERIFIED<" in html


def test_all_required_pass_is_verified(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    beh = _all_ok()
    beh["simulations"] = _ok("simulations", [_claim("sim_converges", "FAIL", -0.5)],
                             figures={"trajectory": _figure()})
    seen = _install_fake(monkeypatch, beh, [_claim("paper_a"), _claim("paper_b", margin=math.inf)])
    (tmp_path / "r" / "figures").mkdir(parents=True)
    (tmp_path / "r" / "figures" / "old__gone.svg").write_text("<svg/>")  # from an earlier report
    res = build_mod.build_report(alpha=2.0, out=tmp_path / "r", quick=True)
    # a FAIL in a section that does not gate the verdict (simulations) leaves it verified
    assert res.verified and res.exit_code == 0
    # every stage got the one context: the resolved problem and law, α and the paper's observer
    ctxs = [c for cs in seen.values() for c in cs]
    assert len(ctxs) == len(beh) and all(c is ctxs[0] for c in ctxs)
    assert ctxs[0].alpha == 2.0 and ctxs[0].quick is True and ctxs[0].problem.name == "drone"
    assert np.asarray(ctxs[0].observer.at(2.0)).ravel().tolist() == [2.0, 2.0, 0.0]
    cert = json.loads((tmp_path / "r" / "certificate.json").read_text())
    assert cert["verified"] is True
    ids = [c["id"] for c in cert["claims"]]
    assert ids[:2] == ["paper_a", "paper_b"]
    assert set(ids) == {"paper_a", "paper_b", "sim_converges"} | {f"{k}_claim" for k in REQUIRED_SECTIONS}
    by_id = {c["id"]: c for c in cert["claims"]}
    assert by_id["sim_converges"]["required"] is False
    assert by_id["paper_a"]["required"] is True and by_id["observer_claim"]["required"] is True
    assert by_id["paper_b"]["margin"] == "exact"
    assert cert["alpha"] == 2.0 and cert["inputs"]["alpha"]["source"] == "--alpha"
    # figure files and the inline figure
    fig_files = sorted(p.name for p in (tmp_path / "r" / "figures").iterdir())
    assert fig_files == ["simulations__trajectory.png", "simulations__trajectory.svg"]
    assert cert["simulations"]["figures"] == ["figures/simulations__trajectory.svg"]
    html = (tmp_path / "r" / "report.html").read_text()
    assert html.count('<svg class="figure"') == 1
    assert ">VERIFIED<" in html


@pytest.mark.parametrize("bad", ["raise", "not a section", "failed-status", "fail-claim", "nv-claim"])
def test_required_problem_is_not_verified(bad: str, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    beh = _all_ok()
    if bad == "failed-status":
        beh["lyapunov"] = SectionResult(key="lyapunov", title="L", status="failed", message="solver error")
    elif bad == "fail-claim":
        beh["lyapunov"] = _ok("lyapunov", [_claim("lyap_decrease", "FAIL", -1e-3)])
    elif bad == "nv-claim":
        beh["lyapunov"] = _ok("lyapunov", [_claim("lyap_decrease", "NOT VERIFIED", None)])
    else:
        beh["lyapunov"] = bad
    _install_fake(monkeypatch, beh, [_claim("paper_a")])
    res = build_mod.build_report(alpha=1.0, out=tmp_path / "r", quick=True)
    assert not res.verified and res.exit_code == 1
    sec = {s.key: s for s in res.sections}["lyapunov"]
    cert = json.loads((tmp_path / "r" / "certificate.json").read_text())
    assert cert["verified"] is False and cert["not_verified_because"]
    expected_status = {"raise": "failed", "not a section": "failed",
                       "failed-status": "failed"}.get(bad, "ok")
    assert sec.status == expected_status == cert["lyapunov"]["status"]
    html = (tmp_path / "r" / "report.html").read_text()
    section_html = html[html.index('<section id="lyapunov">'):]
    section_html = section_html[:section_html.index("</section>")]
    if bad == "raise":
        assert "boom in lyapunov" in sec.message and "boom in lyapunov" in section_html
        assert "RuntimeError" in sec.message
        # the other stages still ran
        assert all(s.status == "ok" for s in res.sections if s.key != "lyapunov")


def test_no_claims_at_all_is_not_verified(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    beh = {k: SectionResult(key=k, title=k) for k in REQUIRED_SECTIONS}
    _install_fake(monkeypatch, beh, [])
    res = build_mod.build_report(alpha=1.0, out=tmp_path / "r", quick=True)
    assert not res.verified
    assert "no required claim was checked" in res.certificate["not_verified_because"]


def test_merge_claims_keeps_worst_and_all_sources() -> None:
    merged = merge_claims([("proofs", [_claim("x"), _claim("y")]),
                           ("observer", [_claim("x", "FAIL", -2.0)]),
                           ("simulations", [_claim("y"), _claim("z", "NOT VERIFIED", None)])])
    by = {m.claim.id: m for m in merged}
    assert [m.claim.id for m in merged] == ["x", "y", "z"]
    assert by["x"].claim.status == "FAIL" and by["x"].sources == ["proofs", "observer"]
    assert "observer reports FAIL" in by["x"].disagreement
    assert by["y"].sources == ["proofs", "simulations"] and not by["y"].disagreement
    assert by["z"].required is False and by["x"].required is True


def test_section_with_wrong_key_and_bad_claims(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    beh = _all_ok()
    wrong = _ok("observer")
    wrong.key = "obs"
    wrong.claims = [_claim("observer_claim"), "not a claim"]  # type: ignore[list-item]
    beh["observer"] = wrong
    _install_fake(monkeypatch, beh, [_claim("paper_a")])
    res = build_mod.build_report(alpha=1.0, out=tmp_path / "r", quick=True)
    sec = {s.key: s for s in res.sections}["observer"]
    assert sec.status == "failed" and "not ClaimResult" in sec.message and "'obs'" in sec.message
    assert not res.verified


def test_math_of_sections_is_mathml(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    beh = _all_ok()
    xt = sp.Symbol("xt", real=True)
    beh["lyapunov"] = _ok("lyapunov", math={"V": xt**2 + (sp.Symbol("yt") + 1) ** 2, "bad": "1 +* 2"},
                          data={"V": "xt**2 + (yt + 1)**2"})
    _install_fake(monkeypatch, beh, [_claim("p")])
    res = build_mod.build_report(alpha=1.0, out=tmp_path / "r", quick=True)
    sec = {s.key: s for s in res.sections}["lyapunov"]
    labels = [lab for lab, _ in sec.math]
    assert labels == ["V"]
    assert sec.math[0][1].startswith('<math xmlns="http://www.w3.org/1998/Math/MathML"')
    assert any("'bad'" in n for n in sec.notes)
    html = (tmp_path / "r" / "report.html").read_text()
    # the report's own V formula from the section data: V(x̃, ỹ) = …
    assert "Lyapunov function of (9)" in html


def test_cache_reuses_ok_sections(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    beh = _all_ok()
    mod_fig = _figure(3)
    beh["observer"] = _ok("observer", figures={"decay": mod_fig})
    _install_fake(monkeypatch, beh, [_claim("p")])
    stages = list(build_mod.STAGES)
    i = next(k for k, st in enumerate(stages) if st.key == "observer")
    orig = stages[i].section

    def counted(ctx: ReportContext) -> SectionResult:
        calls["n"] += 1
        res = orig(ctx)
        res.figures = {"decay": _figure(3)}
        return res

    stages[i] = Stage("observer", stages[i].title, stages[i].shows, counted)
    monkeypatch.setattr(build_mod, "STAGES", tuple(stages))
    a = build_mod.build_report(alpha=1.0, out=tmp_path / "a", quick=True, cache=tmp_path / "c")
    b = build_mod.build_report(alpha=1.0, out=tmp_path / "b", quick=True, cache=tmp_path / "c")
    assert calls["n"] == 1
    assert {s.key: s.cached for s in b.sections}["observer"] is True
    assert not any(s.cached for s in a.sections)
    ta = (tmp_path / "a" / "figures" / "observer__decay.svg").read_text()
    tb = (tmp_path / "b" / "figures" / "observer__decay.svg").read_text()
    assert ta == tb
    # a different α is a different cache entry
    build_mod.build_report(alpha=2.0, out=tmp_path / "c2", quick=True, cache=tmp_path / "c")
    assert calls["n"] == 2
    # without --cache nothing is reused
    build_mod.build_report(alpha=1.0, out=tmp_path / "d", quick=True)
    assert calls["n"] == 3


# ---------------------------------------------------------------------------------------------
# pieces
# ---------------------------------------------------------------------------------------------


def test_canonical_json_rounds_sorts_and_drops_timings() -> None:
    a = {"b": 1 / 3, "a": [np.float64(2.0) + 1e-15, np.int64(3)], "solve_time_s": 0.123,
         "nested": {"duration_s": 5.0, "time_to_target": 4.25, "x": float("nan"), "y": -np.inf}}
    b = {"a": [2.0, 3], "b": 0.33333333333333337, "solve_time_s": 9.9,
         "nested": {"time_to_target": 4.25, "duration_s": 1.0, "x": float("nan"), "y": -np.inf}}
    assert dumps(a) == dumps(b)
    c = canonical(a)
    assert "solve_time_s" not in c and "duration_s" not in c["nested"]
    assert c["nested"]["time_to_target"] == 4.25  # a result, not a wall-clock timing
    assert c["nested"]["x"] == "nan" and c["nested"]["y"] == "-inf"
    text = dumps(a)
    assert text.index('"a"') < text.index('"b"') < text.index('"nested"')
    assert is_timing_key("compile_time_s") and not is_timing_key("t_final")


def test_svg_is_deterministic_and_ids_are_unique_per_page() -> None:
    f1 = render_figure("one", _figure(1), key="sec")
    f1b = render_figure("one", _figure(1), key="sec")
    f2 = render_figure("two", _figure(1), key="sec")
    assert f1.svg == f1b.svg and f1.inline == f1b.inline
    assert f1.png[:8] == b"\x89PNG\r\n\x1a\n"
    page = f1.inline + f2.inline
    ids = re.findall(r'\bid="([^"]+)"', page)
    assert ids and len(ids) == len(set(ids))
    refs = re.findall(r'url\(#([^)]+)\)', page) + re.findall(r'href="#([^"]+)"', page)
    assert refs and set(refs) <= set(ids)


def test_mathml_piecewise_and_paper_symbols() -> None:
    xt = sp.Symbol("xt", real=True)
    m = to_mathml(sp.Piecewise((1, xt >= 0), (xt**2, True)))
    assert "<mtable" in m and "otherwise" in m and "piecewise" not in m
    assert "x&#771;" in m  # x̃: x with a combining tilde
    assert "&InvisibleTimes;" not in to_mathml(sp.Symbol("a") * sp.Symbol("b"))


def test_observer_gain_in_the_page_is_the_papers() -> None:
    from designkit.problems import drone
    from designkit.report.definitions import observer_formulas

    f = dict(observer_formulas(drone(1.0), 3.0))
    gain = f["Gain K = (αI + A′)C′, computed from A and C"]
    # K′ = (α, 2, 0) as written in Section 2.2 of the paper
    cells = re.findall(r"<mtd>(.*?)</mtd>", gain)
    assert cells == ["<mi>&#945;</mi>", "<mn>2</mn>", "<mn>0</mn>"]


def test_default_alpha_maximizes_the_decay_rate() -> None:
    from designkit.observers import observer_error_matrix, paper_gain
    from designkit.problems import drone
    from designkit.report.inputs import resolve_alpha

    p = drone(1.0)
    choice = resolve_alpha(p, None)
    assert choice.source == "designkit.certificates.observer.best_alpha"
    best = choice.value

    def decay(a: float) -> float:
        return -max(np.linalg.eigvals(observer_error_matrix(p.system, paper_gain(p.system, a), 1.0)).real)

    # independent dense scan
    grid = np.linspace(0.5, 10, 1901)
    scan = grid[int(np.argmax([decay(a) for a in grid]))]
    assert abs(best - scan) <= 0.006
    assert decay(best) >= max(decay(best * 0.99), decay(best * 1.01))
    assert "maximizer of the decay rate" in choice.reason


# ---------------------------------------------------------------------------------------------
# CLI: bad input is exit status 2 with a one-line message
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("args, words", [
    (["--alpha", "0"], "alpha"),
    (["--alpha", "-1"], "alpha"),
    (["--alpha", "nan"], "alpha"),
    (["--problem", "no/such/file.toml"], "not found"),
    (["--problem", "helicopter"], "unknown problem"),
    (["--law", "no_such_law"], "unknown law"),
    (["--law", "missing.json"], "not found"),
    (["--law", "BADJSON"], "not valid JSON"),
    (["--law", "NOTALAW"], "lacks the key"),
    (["--out", "AFILE"], "not a directory"),
    (["--out", "AFILE/sub"], "not a writable directory"),
    (["--cache", "AFILE"], "not a directory"),
])
def test_bad_input_exits_2(args: list[str], words: str, tmp_path: Path) -> None:
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    not_law = tmp_path / "notlaw.json"
    not_law.write_text('{"name": "x"}')
    a_file = tmp_path / "afile"
    a_file.write_text("x")
    subst = {"BADJSON": str(bad_json), "NOTALAW": str(not_law), "AFILE": str(a_file)}
    args = [subst.get(a, a).replace("AFILE", str(a_file)) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    res = CliRunner().invoke(app, ["report", "--quick", *args])
    assert res.exit_code == 2, res.output
    msg = res.output.strip().splitlines()[-1]
    assert msg.startswith("error:") and words in msg
    assert not (tmp_path / "out" / "report.html").exists()


def test_law_json_round_trip_is_accepted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from designkit.feedback import smooth_step_law
    from designkit.problems import drone
    from designkit.report.inputs import resolve_law

    p = drone(1.0)
    path = tmp_path / "law.json"
    path.write_text(json.dumps(smooth_step_law(p, k=4, w=0.5).to_dict()))
    law, src = resolve_law(str(path), p)
    assert law.kind == "smooth_step" and law.params == {"k": 4, "w": 0.5} and str(path) in src
    with pytest.raises(ValueError, match="u_max"):
        resolve_law(str(path), drone(2.0))


# ---------------------------------------------------------------------------------------------
# integration: designkit report --quick, twice (shared by the xdist workers)
# ---------------------------------------------------------------------------------------------


def _run_cli(out: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="160")
    cmd = [sys.executable, "-m", "designkit.cli.main", "report", "--quick", "--out", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)


def quick_reports(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    """Two ``designkit report --quick`` runs (A and B), built once per test session.

    Under pytest-xdist the workers share the session's base temp directory and a lock, so only
    one of them builds.
    """
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "designkit-quick-report"
    root.mkdir(exist_ok=True)
    with open(root / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = root / "done.json"
        if not done.exists():
            rcs: dict = {"source_before": build_mod.source_hash()}
            for name in ("A", "B"):
                proc = _run_cli(root / name)
                rcs[name] = {"rc": proc.returncode, "stdout": proc.stdout[-4000:],
                             "stderr": proc.stderr[-4000:]}
            rcs["source_after"] = build_mod.source_hash()
            done.write_text(json.dumps(rcs))
        info = json.loads(done.read_text())
    return root / "A", root / "B", info


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    return quick_reports(tmp_path_factory)


def test_quick_report_files_and_exit_status(reports: tuple[Path, Path, dict]) -> None:
    a, _, info = reports
    rc = info["A"]["rc"]
    assert rc in (0, 1), info["A"]
    cert = json.loads((a / "certificate.json").read_text())
    for k in TOP_KEYS:
        assert k in cert, k
    assert (rc == 0) == (cert["verified"] is True)
    assert "report.html" in info["A"]["stdout"]
    for c in cert["claims"]:
        assert set(c) >= {"id", "statement", "status", "margin"}
        assert c["status"] in ("PASS", "FAIL", "NOT VERIFIED")
    if cert["verified"]:
        assert all(c["status"] == "PASS" for c in cert["claims"] if c["required"])
    assert cert["versions"]["designkit"] and cert["versions"]["sympy"]
    for key in TOP_KEYS[:10]:
        assert cert[key]["status"] in ("ok", "failed", "not built", "not applicable")
        for fig in cert[key]["figures"]:
            root = ET.parse(a / fig).getroot()  # well-formed SVG
            assert root.tag == "{http://www.w3.org/2000/svg}svg"
            assert (a / fig).with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (a / "report.html").read_text()
    assert "<script" not in html and "http://" not in html.replace("http://www.w3.org/", "")
    assert "https://" not in html
    for c in cert["claims"]:
        assert f'data-claim-id="{c["id"]}"' in html
    n_figs = sum(len(cert[k]["figures"]) for k in TOP_KEYS[:10])
    assert html.count('<svg class="figure"') == n_figs
    assert f"α = {cert['alpha']:g}" in html


def test_quick_report_is_deterministic(reports: tuple[Path, Path, dict]) -> None:
    a, b, info = reports
    if info["source_before"] != info["source_after"]:  # the same inputs include the same code
        pytest.skip("designkit/proofs sources were edited while the two reports ran")
    ta = (a / "certificate.json").read_text()
    tb = (b / "certificate.json").read_text()
    strip = re.compile(r'^  "generated_at": "[^"]*",?\n', re.M)
    assert len(strip.findall(ta)) == 1
    assert strip.sub("", ta) == strip.sub("", tb)
    for f in sorted((a / "figures").glob("*.svg")):
        assert f.read_text() == (b / "figures" / f.name).read_text(), f.name


@pytest.mark.parametrize("fail", [False, True])
def test_cli_json_and_exit_status(fail: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    beh = _all_ok()
    if fail:
        beh["observer"] = _ok("observer", [_claim("observer_rate", "FAIL", -0.1)])
    _install_fake(monkeypatch, beh, [_claim("paper_a")])
    res = CliRunner().invoke(app, ["report", "--quick", "--alpha", "2", "--out", str(tmp_path / "r"),
                                   "--json"])
    assert res.exit_code == (1 if fail else 0), res.output
    data = json.loads(res.stdout)
    assert data["verified"] is (not fail)
    assert data["sections"] == {k: "ok" for k in REQUIRED_SECTIONS}
    ids = {c["id"]: c["status"] for c in data["claims"]}
    assert ids["paper_a"] == "PASS"
    if fail:
        assert ids["observer_rate"] == "FAIL"
        assert "required claim observer_rate: FAIL" in data["not_verified_because"]
    assert Path(data["report"]).is_file() and Path(data["certificate"]).is_file()


# ---------------------------------------------------------------------------------------------
# one --problem resolver; the CLI prints the library's verdicts
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["missing", "malformed", "not toml"])
def test_every_command_resolves_problem_the_same_way(which: str, tmp_path: Path) -> None:
    bad = {"missing": tmp_path / "nope.toml", "malformed": tmp_path / "bad.toml",
           "not toml": tmp_path / "problem.json"}[which]
    if which != "missing":
        bad.write_text("[system\nA = ")
    commands = [
        ["derive"], ["observability"], ["synthesize"], ["simulate", "--alpha", "1"],
        ["certify", "observer", "--alpha", "1"], ["certify", "local"], ["certify", "lyapunov"],
        ["certify", "semiglobal", "--psi", "1", "--level", "9"],
        ["validate", "--psi", "1", "--level", "9"],
        ["report", "--quick", "--out", str(tmp_path / "out")],
    ]
    messages = set()
    for cmd in commands:
        res = CliRunner().invoke(app, [*cmd, "--problem", str(bad)])
        assert res.exit_code == 2, (cmd, res.output)
        out = "".join(res.output.split())  # rich wraps long lines anywhere: compare without spaces
        assert "error:--problem" in out and "Traceback" not in out, (cmd, res.output)
        messages.add(out[out.index("error:--problem"):])  # the report prints progress first
    assert len(messages) == 1, messages  # one resolver: the same bad file, the same message


def test_u_max_with_a_problem_file_is_refused_by_every_command(tmp_path: Path) -> None:
    f = Path(__file__).resolve().parents[1] / "examples" / "custom_system.toml"
    for cmd in (["derive"], ["observability"], ["synthesize"]):
        res = CliRunner().invoke(app, [*cmd, "--problem", str(f), "--u-max", "2"])
        assert res.exit_code == 2 and "--u-max" in res.output, (cmd, res.output)


def test_cli_observer_verdict_is_the_librarys(monkeypatch: pytest.MonkeyPatch) -> None:
    from designkit.certificates import observer as obs
    from designkit.problems import drone

    s = drone(1.0).system
    lib = obs.observer_certificates(s, 3.0, [1.0]).verify()
    res = CliRunner().invoke(app, ["certify", "observer", "--alpha", "3", "--json"])
    data = json.loads(res.stdout)
    assert data["verified"] is lib.verified is True and res.exit_code == 0
    # the polytope dual is part of the verdict: if it does not re-verify, neither does the
    # observer (the CLI used to print "verified" from identity (10) and the decay rate alone)
    real = obs.PolytopeDualCertificate.verify

    def unverified(self: obs.PolytopeDualCertificate) -> obs.Verdict:
        v = real(self)
        return obs.Verdict(False, v.margin, v.method, "forced by the test", v.details)

    monkeypatch.setattr(obs.PolytopeDualCertificate, "verify", unverified)
    res = CliRunner().invoke(app, ["certify", "observer", "--alpha", "3", "--json"])
    data = json.loads(res.stdout)
    assert res.exit_code == 1 and data["verified"] is False
    assert data["polytope"]["dual_verified"] is False and "polytope dual" in data["verdict"]
    lib = obs.observer_certificates(s, 3.0, [1.0]).verify()
    assert lib.verified is False


def test_compare_certificates_ignores_only_timestamp_and_timings() -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    try:
        import compare_certificates as cc
    finally:
        sys.path.pop(0)
    a = {"generated_at": "2026-01-01", "x": {"solve_time_s": 1.0, "v": [0.1 + 0.2, True, "s"]}}
    b = {"generated_at": "2027-01-01", "x": {"solve_time_s": 9.0, "v": [0.3, True, "s"]}}
    # 0.1 + 0.2 != 0.3 in the last bit: a difference, reported with its path
    assert cc.differences(a, b) == ["$.x.v[0]: 0.30000000000000004 != 0.3"]
    b["x"]["v"][0] = 0.1 + 0.2
    assert cc.differences(a, b) == []
    b["x"]["v"][1] = 1  # true and 1 are not the same JSON value
    b["x"]["extra"] = 0
    assert cc.differences(a, b) == ["$.x.v[1]: True != 1", "$.x.extra: <missing> != 0"]
    assert cc.differences({"generated_at": 1, "n": {"generated_at": 1}},
                          {"generated_at": 2, "n": {"generated_at": 2}}) == ["$.n.generated_at: 1 != 2"]
