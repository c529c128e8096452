"""Synthesis (tiny IPOPT runs), the recommended law, evaluation engines, report section, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from designkit import Problem, StateAffineSystem
from designkit.analysis.law_evaluation import evaluate_law
from designkit.cli.main import app
from designkit.feedback import (
    recommended_law,
    synthesize,
)
from designkit.problems import drone


def test_tiny_synthesis_lowers_the_cost_and_keeps_a_certified_bounded_law():
    p = drone(1.0)
    res = synthesize(p, n_train=3, horizon=8.0, step=0.1, steps_per_interval=5, max_iter=6)
    assert res.status in ("optimal", "acceptable", "max_iter", "failed")
    assert res.cost <= res.cost_start
    if res.status != "failed":
        assert res.theta != res.theta_start
    law = res.law
    assert law.kind == "structured" and law.smoothness == 2
    assert law.certificate["ok"], law.certificate["message"]
    assert law.check().ok
    assert res.training["n_train"] == 3 and len(res.training["history"]) >= 1
    # the NLP's RK4 (h = 0.1 r) agrees with RK4 at h/4 on the training set: the optimized cost is
    # a cost of the continuous-time loop (9), not of a discretization artefact
    assert res.training["rk4_max_end_deviation_r"] < 1e-3


def test_zero_iterations_is_reported_not_silent():
    res = synthesize(drone(1.0), n_train=2, horizon=4.0, step=0.1, steps_per_interval=5, max_iter=0)
    assert res.status in ("max_iter", "failed")
    assert "IPOPT" in res.message or "Maximum" in res.message
    assert res.iterations == 0


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(horizon=0.0), "horizon must be"),
        (dict(step=math.nan), "step must be"),
        (dict(theta_start=[1.0, 2.0]), "theta_start must be 10"),
        (dict(n_train=0), "n_train must be"),
        (dict(max_iter=-1), "max_iter must be"),
    ],
)
def test_synthesis_rejects_bad_options(kw, fragment):
    with pytest.raises(ValueError) as info:
        synthesize(drone(1.0), **kw)
    assert fragment in str(info.value)


def _drone_with_target_input(u_star: float) -> Problem:
    base = drone(1.0)
    r = 1.0 / u_star  # equilibrium of (4) at u = u* is (0, −1/u*)
    return Problem(name="drone at u*", system=base.system, z_target=np.array([r * r, 0.0, -r]),
                   u_target=u_star, feedback_indices=(1, 2))


def test_synthesis_takes_the_general_path_off_u_max_and_needs_a_closed_planar_subsystem():
    # u* = 0.5 inside [−1, 1]: no half-plane structure, the smooth bounded family from its LQR start
    res = synthesize(_drone_with_target_input(0.5), max_iter=0)
    assert res.to_dict()["path"] == "general" and res.law.kind == "smooth_bounded"
    assert res.start["method"] == "lqr" and res.local["exponential"]
    assert float(res.law(0.0, -2.0)) == 0.5
    base = drone(1.0)
    open_loop = Problem(name="open", system=base.system, z_target=base.z_target, u_target=1.0,
                        feedback_indices=(0, 1))  # ż₁ = 2 z₂ uses z₂, but ż₂ = u z₃ + 1 needs z₃
    with pytest.raises(ValueError, match="not a closed subsystem"):
        synthesize(open_loop)


def test_recommended_law_is_the_shipped_law_for_any_u_max_with_its_certificate():
    for um in (0.5, 3.0):
        law = recommended_law(drone(um))
        assert law.u_max == um and law.certificate["ok"]
        assert law.target == (0.0, -1.0 / um)
    with pytest.raises(ValueError, match="Problem"):
        recommended_law("drone")  # type: ignore[arg-type]


def test_scipy_and_simulator_engines_agree_on_times_to_target():
    p = drone(2.0)
    law = recommended_law(p)
    X = np.array([[2.0, 1.5], [-3.0, -4.0], [4.5, -0.2]])
    a = evaluate_law(p, law, X, horizon=60.0, engine="scipy")
    b = evaluate_law(p, law, X, horizon=60.0, engine="simulator", simulator_engine="numpy")
    assert a.fraction_reached == b.fraction_reached == 1.0
    # LSODA locates the crossing ‖·‖ = 0.05 r; the shared simulator reports the end of its first
    # accepted step inside the neighbourhood, so it is later by at most one step
    assert np.all(a.times <= b.times + 1e-6) and np.all(b.times - a.times < 0.05)
    # unit speed in the plane: ρ = ‖(x̃, ỹ)‖ changes at rate |ρ̇| ≤ 1, so time ≥ |ρ₀ − r| − 0.05 r
    rho0 = np.hypot(X[:, 0], X[:, 1])
    assert np.all(a.times >= np.abs(rho0 - p.r) - 0.05 * p.r)
    with pytest.raises(ValueError, match="engine"):
        evaluate_law(p, law, X, engine="fast")


def test_cli_synthesize_json_and_bad_input(tmp_path):
    runner = CliRunner()
    out = tmp_path / "law.json"
    res = runner.invoke(app, ["synthesize", "--n-train", "2", "--max-iter", "2", "--horizon", "4",
                              "--n-eval", "2", "--eval-horizon", "50", "--engine", "numpy", "--out", str(out),
                              "--json"])
    assert res.exit_code in (0, 1), res.output
    data = json.loads(res.stdout)
    assert data["status"] in ("optimal", "acceptable", "max_iter", "failed")
    assert data["certified"] is True and len(data["evaluation"]) == 2
    assert json.loads(out.read_text())["kind"] == "structured"
    res = runner.invoke(app, ["synthesize", "--n-train", "0"])
    assert res.exit_code == 2 and "--n-train" in res.output


def test_problem_with_other_target_input_is_not_drone_like():
    # sanity of the helper above: its target is an equilibrium at u* and StateAffineSystem is shared
    prob = _drone_with_target_input(0.5)
    assert isinstance(prob.system, StateAffineSystem)
    np.testing.assert_allclose(prob.system.vector_field(prob.z_target, 0.5), 0.0, atol=1e-15)


def test_synthesis_is_scale_invariant():
    # (9) is invariant under (x̃, ỹ, t, u) ↦ (x̃/r, ỹ/r, t/r, u r) and the NLP is posed in those
    # normalized units, so u_max = 1 and u_max = 4 give the same θ and the same cost
    kw = dict(n_train=3, horizon=6.0, step=0.1, steps_per_interval=5, max_iter=4)
    a = synthesize(drone(1.0), **kw)
    b = synthesize(drone(4.0), **kw)
    assert a.status == b.status
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-6, atol=1e-8)
    assert math.isclose(a.cost_start, b.cost_start, rel_tol=1e-9)
