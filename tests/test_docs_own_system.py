"""The worked example of the own-system guide gives the report the page says it gives.

``docs/own_system.rst`` walks a user from ``docs/examples/along_track.toml`` to
``designkit report --problem docs/examples/along_track.toml --quick`` and tabulates the status of
every section and the verdict line.  This runs that command, as the page does, and compares:
every section of ``certificate.json`` with the table's status, the exit status with the verdict,
and the page's verdict line with ``not_verified_because``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "own_system.rst"
PROBLEM = "docs/examples/along_track.toml"


def _page_table() -> dict[str, str]:
    text = PAGE.read_text(encoding="utf-8")
    block = text.split(":class: own-system-report", 1)[1].split("\n\n", 2)[1]
    rows = re.findall(r"^   \* - (\w+)\n     - (\w[\w ]*)$", block, flags=re.M)
    return dict(rows[1:])  # the first row is the header


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path_factory.mktemp("own-system") / "along_track_report"
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="160", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "designkit.cli.main", "report", "--problem", PROBLEM, "--quick",
           "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    assert (out / "certificate.json").is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc, json.loads((out / "certificate.json").read_text(encoding="utf-8"))


def test_the_page_mentions_the_command_it_runs() -> None:
    text = PAGE.read_text(encoding="utf-8")
    assert f"designkit report --problem {PROBLEM} --quick" in text
    assert (ROOT / PROBLEM).is_file()


def test_section_statuses_are_those_of_the_page(report: tuple[subprocess.CompletedProcess, dict]) -> None:
    _, cert = report
    table = _page_table()
    sections = [k for k, v in cert.items() if isinstance(v, dict) and "status" in v and "entry_point" in v]
    assert sorted(table) == sorted(sections), (sorted(table), sorted(sections))
    got = {k: cert[k]["status"] for k in sections}
    assert got == table


def test_verdict_is_that_of_the_page(report: tuple[subprocess.CompletedProcess, dict]) -> None:
    proc, cert = report
    text = " ".join(PAGE.read_text(encoding="utf-8").split())
    assert proc.returncode == (0 if cert["verified"] else 1)
    if cert["verified"]:
        assert "ends ``VERIFIED``" in text
    else:
        line = "NOT VERIFIED: " + "; ".join(cert["not_verified_because"])
        assert f"``{line}``" in text, line
