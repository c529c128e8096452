"""``designkit observability`` (JSON keys, TOML problems, errors) and the report section."""

import json

from typer.testing import CliRunner

from designkit.cli.main import app

runner = CliRunner()

TOML = """
name = "rotor"
[system]
A = [[0.0, 0.0], [0.0, 0.0]]
B = [[0.0, 1.0], [-1.0, 0.0]]
b = [0.0, 0.0]
C = [[1.0, 0.0]]
u_min = -2.0
u_max = 2.0
[target]
z = [0.0, 0.0]
u = 1.0
feedback_indices = [0, 1]
"""


def test_cli_json_drone():
    res = runner.invoke(app, ["observability", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    for key in ("rank_at", "singular_inputs", "never_observable", "nonlinear"):
        assert key in data
    # O(u) = [[1,0,0],[0,2,0],[0,0,2u]]: rank 3 at ±u_max, 2 at 0
    assert data["rank_at"] == {"-1.0": 3, "0.0": 2, "1.0": 3}
    assert data["singular_inputs"] == [0.0] and data["never_observable"] is False
    assert data["nonlinear"]["drop_inputs"] == [0.0]
    assert data["nonlinear"]["drop_conditions"] == [{"u": "0", "yt": "0"}]
    assert all(e["observable"] for e in data["error_pair"])


def test_cli_u_max_and_table():
    res = runner.invoke(app, ["observability", "--u-max", "2", "--json"])
    assert json.loads(res.stdout)["rank_at"] == {"-2.0": 3, "0.0": 2, "2.0": 3}
    res = runner.invoke(app, ["observability"])
    assert res.exit_code == 0 and "singular input set" in res.stdout


def test_cli_toml_problem_without_model(tmp_path):
    f = tmp_path / "rotor.toml"
    f.write_text(TOML)
    res = runner.invoke(app, ["observability", "--problem", str(f), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    # A + uB = u[[0,1],[−1,0]], C = (1, 0): O(u) = [[1, 0], [0, u]], singular set {0}
    assert data["rank_at"] == {"-2.0": 2, "0.0": 1, "2.0": 2}
    assert data["singular_inputs"] == [0.0] and data["nonlinear"] is None


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    res = runner.invoke(app, ["observability", "--problem", str(tmp_path / "missing.toml")])
    assert res.exit_code == 2 and "Traceback" not in res.output
    res = runner.invoke(app, ["observability", "--alpha", "-1"])
    assert res.exit_code == 2 and "alpha" in res.output


TOML_WITH_MODEL = """
name = "moving-frame vehicle"
[system]
u_min = -1.0
u_max = 1.0
[target]
z = [1.0, 0.0, -1.0]
u = 1.0
feedback_indices = [1, 2]
[model]
states = ["xt", "yt"]
drift = ["1", "0"]
control_field = ["yt", "-xt"]
output = "xt**2 + yt**2"
"""


def test_cli_toml_problem_with_model(tmp_path):
    # the model (4) given in a file: the embedding is derived, the nonlinear condition is reported
    f = tmp_path / "vehicle.toml"
    f.write_text(TOML_WITH_MODEL)
    res = runner.invoke(app, ["observability", "--problem", str(f), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["singular_inputs"] == [0.0]
    assert data["nonlinear"]["drop_conditions"] == [{"u": "0", "yt": "0"}]
