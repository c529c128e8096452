"""``designkit derive``: JSON keys, matrices equal to the sympy derivation, errors exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import sympy as sp
from typer.testing import CliRunner

from designkit.cli.main import app
from designkit.problems.drone import drone_original_model
from designkit.symbolic import embed, moving_frame_reduction

runner = CliRunner()
EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "custom_system.toml")
KEYS = {"moving_frame", "coordinates", "A", "B", "b", "C", "relations"}


def _json(args):
    res = runner.invoke(app, ["derive", *args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_derive_drone_json_matches_an_independent_sympy_derivation():
    data = _json([])
    assert KEYS <= set(data)
    # derive (4) and (5) here from model (1) and compare
    red = moving_frame_reduction(drone_original_model())
    emb = embed(red.drift, red.control_field, red.output, red.states)
    for key, exact in (("A", emb.A_exact), ("B", emb.B_exact), ("C", emb.C_exact)):
        assert data[key] == np.array(exact.tolist(), float).tolist()
    assert data["b"] == [float(v) for v in emb.b_exact]
    # and the paper's (5)
    assert data["A"] == [[0, 2, 0], [0, 0, 0], [0, 0, 0]]
    assert data["B"] == [[0, 0, 0], [0, 0, 1], [0, -1, 0]]
    assert data["b"] == [0, 1, 0] and data["C"] == [[1, 0, 0]]
    xt, yt = sp.symbols("xt yt", real=True)
    exprs = [sp.sympify(c["expression"], locals={"xt": xt, "yt": yt}) for c in data["coordinates"]]
    assert [sp.expand(e - t) for e, t in zip(exprs, [xt**2 + yt**2, xt, yt], strict=True)] == [0, 0, 0]
    z1, z2, z3 = sp.symbols("z1 z2 z3")
    assert [sp.expand(sp.sympify(r) - (z1 - z2**2 - z3**2)) for r in data["relations"]] == [0]
    mf = data["moving_frame"]
    assert mf["reduced"]["equations"] == ["d/dt xt = u*yt + 1", "d/dt yt = -u*xt"]
    assert mf["original"]["output"] == "x**2 + y**2"


def test_derive_u_max_sets_the_bounds():
    data = _json(["--u-max", "2.5"])
    assert data["u_min"] == -2.5 and data["u_max"] == 2.5


def test_derive_toml_problem():
    data = _json(["--problem", EXAMPLE])
    assert KEYS <= set(data)
    assert data["moving_frame"] is None
    assert len(data["A"]) == 5 and all(len(row) == 5 for row in data["A"])
    assert len(data["relations"]) == 3


def test_derive_toml_without_model(tmp_path):
    f = tmp_path / "plain.toml"
    f.write_text("""
[system]
A = [[0, 1], [0, 0]]
B = [[0, 0], [-1, 0]]
b = [0, 1]
C = [[1, 0]]
u_min = 0.5
u_max = 2.0
[target]
z = [1.0, 0.0]
u = 1.0
feedback_indices = [0, 1]
""")
    data = _json(["--problem", str(f)])
    assert data["moving_frame"] is None and data["model"] is None
    assert [c["expression"] for c in data["coordinates"]] == ["z1", "z2"]
    assert data["B"] == [[0, 0], [-1, 0]]


def test_derive_table_output():
    res = runner.invoke(app, ["derive"])
    assert res.exit_code == 0
    assert "Moving frame" in res.stdout and "z1 - z2**2 - z3**2" in res.stdout


def test_bad_problem_path_exits_2_with_a_clear_message():
    res = runner.invoke(app, ["derive", "--problem", "no/such/file.toml"])
    assert res.exit_code == 2
    assert "problem file not found" in res.output and "no/such/file.toml" in res.output
    res = runner.invoke(app, ["derive", "--problem", "helicopter"])
    assert res.exit_code == 2 and "unknown problem 'helicopter'" in res.output


def test_malformed_toml_exits_2_naming_the_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[system]\nA = [[0, 1]]\nB = [[0, 0]]\nb = [0]\nC = [[1, 0]]\nu_min = -1\nu_max = 1\n"
                 "[target]\nz = [0]\nu = 0\nfeedback_indices = [0]\n")
    res = runner.invoke(app, ["derive", "--problem", str(f)])
    assert res.exit_code == 2
    assert "[system]" in res.output and "A must be square" in res.output


def test_u_max_with_a_problem_file_is_refused():
    res = runner.invoke(app, ["derive", "--problem", EXAMPLE, "--u-max", "2"])
    assert res.exit_code == 2 and "--u-max applies only" in res.output
