"""A forged report-cache entry or law certificate is never reported as verified (issue 17).

The cache's entries carry an HMAC under a key kept outside the cache directory; the test runs the
report with fake stages (as tests/test_report.py does) so that it states, cheaply:

* a cached section is reused only when its entry is untouched (the stage runs once for two runs);
* an entry edited by hand (α₀ 164 → 0.001), replaced by ``{}``, truncated, or written under
  another key is a miss: the stage runs again and the forged number appears nowhere;
* a law file's ``"certificate": {"ok": true}`` is dropped on load, never shown.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import designkit.report.build as build_mod
from designkit.claims import ClaimResult
from designkit.feedback import law_from_dict
from designkit.report.context import ReportContext
from designkit.report.stages import REQUIRED_SECTIONS, Stage
from designkit.sections import SectionResult


def _claim(cid: str) -> ClaimResult:
    return ClaimResult(id=cid, statement=f"statement of {cid}", method="test", status="PASS",  # type: ignore[arg-type]
                       margin=1.0, section="test")


@pytest.fixture()
def fake_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Fake stages; the semiglobal one reports α₀ = 164.0962 and counts its runs."""
    calls = {"semiglobal": 0}
    stages = []
    for key in REQUIRED_SECTIONS:
        def fn(ctx: ReportContext, _k: str = key) -> SectionResult:
            if _k == "semiglobal":
                calls["semiglobal"] += 1
            return SectionResult(key=_k, title=f"T {_k}", claims=[_claim(f"{_k}_claim")],
                                 data={"alpha_0": 164.0962, "key": _k})
        stages.append(Stage(key, f"Title {key}", "things", fn))
    monkeypatch.setenv("DESIGNKIT_REPORT_JOBS", "1")
    monkeypatch.setenv("DESIGNKIT_CACHE_KEY_FILE", str(tmp_path / "key" / "cache.key"))
    monkeypatch.setattr(build_mod, "STAGES", tuple(stages))
    monkeypatch.setattr(build_mod, "run_paper_claims", lambda on_start=None: [_claim("paper")])
    return calls


def _entry(cache: Path, key: str) -> Path:
    (p,) = [q for q in cache.glob(f"{key}-*.json")]
    return p


def _run(tmp_path: Path, name: str) -> dict:
    res = build_mod.build_report(alpha=1.0, out=tmp_path / name, quick=True, cache=tmp_path / "c")
    return {"res": res, "json": (tmp_path / name / "certificate.json").read_text(),
            "html": (tmp_path / name / "report.html").read_text()}


def test_an_untouched_entry_is_reused(tmp_path: Path, fake_report: dict[str, int]) -> None:
    _run(tmp_path, "a")
    b = _run(tmp_path, "b")
    assert fake_report["semiglobal"] == 1
    assert {s.key: s.cached for s in b["res"].sections}["semiglobal"] is True
    assert not (tmp_path / "c" / "cache.key").exists()  # the key is not in the cache directory


@pytest.mark.parametrize("forge", [
    lambda p: p.write_text(p.read_text().replace("164.0962", "0.001")),                   # edit the payload
    lambda p: p.write_text(json.dumps({**json.loads(p.read_text()),
                                       "payload": json.loads(p.read_text())["payload"].replace("164.0962",
                                                                                               "0.001")})),
    lambda p: p.write_text("{}"),
    lambda p: p.write_text(p.read_text()[: len(p.read_text()) // 2]),
    lambda p: p.write_text("[" * 100000),
    lambda p: p.write_text(json.dumps({"mac": "0" * 64, "payload": json.dumps({"key": "semiglobal"})})),
    lambda p: p.write_bytes(b"\xff\xfe"),
])
def test_a_forged_entry_is_a_miss(tmp_path: Path, fake_report: dict[str, int], forge) -> None:
    _run(tmp_path, "a")
    forge(_entry(tmp_path / "c", "semiglobal"))
    b = _run(tmp_path, "b")
    assert fake_report["semiglobal"] == 2  # recomputed
    assert {s.key: s.cached for s in b["res"].sections}["semiglobal"] is False
    assert "0.001" not in b["json"] and "0.001" not in b["html"]
    assert json.loads(b["json"])["semiglobal"]["data"]["alpha_0"] == 164.0962


def test_an_entry_written_under_another_key_is_a_miss(tmp_path: Path, fake_report: dict[str, int],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    _run(tmp_path, "a")
    monkeypatch.setenv("DESIGNKIT_CACHE_KEY_FILE", str(tmp_path / "other" / "cache.key"))
    _run(tmp_path, "b")
    assert fake_report["semiglobal"] == 2


def test_a_law_files_certificate_is_never_believed() -> None:
    forged = {"kind": "maillot", "u_max": 1.0, "params": {},
              "certificate": {"ok": True, "message": "FORGED: trust me", "steps": {}}}
    law = law_from_dict(forged)
    assert law.certificate is None
