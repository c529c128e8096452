"""``designkit observability`` (JSON keys, TOML problems, errors) and the report section."""

import json

import numpy as np
from typer.testing import CliRunner

from designkit.cli.main import app
from designkit.feedback import smooth_step_law
from designkit.observability import report_data
from designkit.problems import drone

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


def test_report_section_and_failure_status():
    prob = drone(1.0)
    sec = report_data(prob, smooth_step_law(prob), alpha=3.0, quick=True, engine="scipy")
    assert sec.key == "observability" and sec.status == "ok", sec.message
    assert set(sec.figures) == {"figure1", "gramian_along_loop"}
    assert [c.status for c in sec.claims] == ["PASS"]  # error pair at ±u_max, α = 3
    d = sec.data
    assert d["rank_at"]["0.0"] == 2 and d["singular_inputs"] == [0.0]
    assert all(p["indistinguishable"] for p in d["indistinguishable_pairs"])
    g = d["gramian_along_loop"]
    # the smooth-step law changes sign where x̃ = −w r, so u crosses 0 along this loop; the
    # Gramian depends on u(t) only and loses rank at u ≡ 0, so λ_min dips there: the windows
    # centred at a crossing have λ_min well below the median, and the global minimum is there
    assert g["u_zero_crossings"] and g["dips_at_zero_crossings"]
    assert min(x["ratio_to_median"] for x in g["dips_at_zero_crossings"]) < 0.2
    assert g["global_min_at_zero_crossing"]
    json.dumps(d)  # JSON-ready
    assert np.isfinite(g["lambda_min_min"])
    bad = report_data(None, smooth_step_law(prob), alpha=3.0, quick=True)
    assert bad.status == "failed" and "problem" in bad.message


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


def test_report_section_without_planar_model(tmp_path):
    from designkit.problems import load_problem

    f = tmp_path / "rotor.toml"
    f.write_text(TOML)
    prob = load_problem(str(f))
    sec = report_data(prob, smooth_step_law(1.0), alpha=3.0, quick=True, engine="scipy")
    assert sec.status == "ok", sec.message
    assert sec.data["gramian_along_loop"] is None and "skipped" in sec.message
    assert sec.data["singular_inputs"] == [0.0]
