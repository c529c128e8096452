"""The CLI reference tells the truth: documented JSON keys are the keys the commands print.

The reference (``docs/_ext/cligen.py``) reads each command's top-level JSON keys from the
``JSON keys:`` paragraph of its docstring.  Here the commands that finish in seconds are run with
``--json`` (in-process, typer's runner) and the keys of what they print must be exactly the
documented ones — a key added to the output without documenting it, or documented and gone,
fails (a key documented "only with …"/"only when …" may be absent).  Every command with a
``--json`` option must document its keys.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))

import cligen  # noqa: E402


def _documented() -> dict[str, list[str] | None]:
    return {c.path: ([k for k, _ in c.json_keys] if c.json_keys is not None else None)
            for c in cligen.cli_commands() if c.has_json}


def _optional() -> dict[str, set[str]]:
    """Keys documented as conditional ("only with --plot", "only when …")."""
    return {c.path: {k for k, note in c.json_keys if "only with" in note or "only when" in note}
            for c in cligen.cli_commands() if c.has_json and c.json_keys is not None}


def test_every_json_command_documents_its_keys() -> None:
    docs = _documented()
    assert len(docs) >= 10, sorted(docs)
    missing = sorted(p for p, keys in docs.items() if not keys)
    assert missing == [], f"commands with --json but no 'JSON keys:' paragraph: {missing}"


def test_json_keys_paragraph_parser() -> None:
    text, keys = cligen.json_keys_of(
        "Do a thing.\n\nJSON keys: a (list, or null when x), b_c, and d (object: e, f).\n")
    assert text == "Do a thing."
    assert keys == [("a", "list, or null when x"), ("b_c", ""), ("d", "object: e, f")]
    assert cligen.json_keys_of("No keys here.")[1] is None


CHEAP = [
    ["derive"],
    ["derive", "--problem", "docs/examples/along_track.toml"],
    ["observability"],
    ["certify", "observer", "--alpha", "3"],
    ["certify", "local", "--law", "paper"],
    ["simulate", "--alpha", "3", "--t-final", "5"],
    ["prove", "--only", "identity_10"],
    ["certify", "lyapunov", "--degree", "2"],
    ["certify", "semiglobal", "--psi", "1", "--level", "25", "--quick"],
]


@pytest.mark.parametrize("args", CHEAP, ids=[" ".join(a) for a in CHEAP])
def test_json_output_has_exactly_the_documented_keys(args: list[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from designkit.cli.main import app

    monkeypatch.chdir(ROOT)
    path = "designkit " + " ".join(a for a in args if not a.startswith("-") and not _is_value(args, a))
    documented = _documented().get(path)
    assert documented, f"`{path}` documents no JSON keys"
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code in (0, 1), result.output
    data = json.loads(result.stdout)
    optional = _optional().get(path, set())
    assert set(documented) - optional <= set(data) <= set(documented), (
        f"`{path}`: printed {sorted(data)}, documented {sorted(documented)} (optional {sorted(optional)})")


def _is_value(args: list[str], a: str) -> bool:
    i = args.index(a)
    return i > 0 and args[i - 1].startswith("-")
