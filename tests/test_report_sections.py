"""The report's sections, one by one, and the typed context they read (issue 12).

Each ``designkit.report.sections.<key>.section(ctx)`` is run on a :class:`ReportContext` and its
numbers are compared with independent computations or with the paper (K′ = (α, 2, 0), the
moving-frame identities, Figure 2's initial state).  These tests moved here with the sections
from the domain packages' test files (``report_data`` of symbolic/, observability/, feedback/,
simulation/ and certificates/semiglobal).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from designkit.feedback import FeedbackLaw, maillot_law, recommended_law, smooth_step_law
from designkit.observers import ClosedLoop, ConstantGainObserver
from designkit.problems import drone, load_problem
from designkit.report.context import ReportContext
from designkit.report.sections import (
    embedding,
    feedback,
    observability,
    problem,
    semiglobal,
    simulations,
)
from designkit.report.stages import REQUIRED_SECTIONS, STAGES
from designkit.symbolic.moving_frame import rotation_matrix

EXAMPLE_TOML = str(Path(__file__).resolve().parents[1] / "examples" / "custom_system.toml")
A_PAPER = np.array([[0, 2, 0], [0, 0, 0], [0, 0, 0]], float)

ROTOR_TOML = """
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


# ---------------------------------------------------------------------------------------------
# the context and the stage list
# ---------------------------------------------------------------------------------------------


def test_context_carries_the_papers_observer_and_the_loop() -> None:
    p = drone(1.0)
    law = maillot_law(p)
    ctx = ReportContext.paper(p, law, 3.0, quick=True)
    # K′ = (α, 2, 0) of Section 2.2, from A and C
    assert np.asarray(ctx.observer.at(3.0)).ravel().tolist() == [3.0, 2.0, 0.0]
    loop = ctx.loop
    assert isinstance(loop, ClosedLoop) and loop.alpha == 3.0 and loop.law is law
    # the error matrix of (8) at u = u_max: A + uB − KC, compared entrywise with the paper's form
    M = loop.error_matrix(1.0)
    B = p.system.B
    expected = A_PAPER + B - np.array([[3.0, 0, 0], [2.0, 0, 0], [0, 0, 0]])
    assert np.array_equal(M, expected)
    with pytest.raises(AttributeError):
        ctx.alpha = 2.0  # type: ignore[misc]


@pytest.mark.parametrize("alpha", [0.0, -1.0, math.nan, math.inf, True, "3"])
def test_context_rejects_a_bad_alpha(alpha: object) -> None:
    p = drone(1.0)
    with pytest.raises(ValueError, match="alpha"):
        ReportContext.paper(p, maillot_law(p), alpha)  # type: ignore[arg-type]


def test_context_rejects_mismatched_inputs() -> None:
    p, q = drone(1.0), drone(1.0)
    with pytest.raises(ValueError, match="problem"):
        ReportContext.paper(None, maillot_law(p), 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="law"):
        ReportContext.paper(p, "maillot", 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="observer"):
        ReportContext(p, maillot_law(p), ConstantGainObserver.paper(q.system), 1.0)
    with pytest.raises(ValueError, match="u_max"):
        ReportContext.paper(p, maillot_law(drone(2.0)), 1.0)


def test_stages_are_the_ten_sections_in_order_imported_statically() -> None:
    keys = [s.key for s in STAGES]
    assert keys == ["problem", "embedding", "observability", "feedback", "observer",
                    "local_stability", "lyapunov", "semiglobal", "simulations", "kalman_comparison"]
    assert "kalman_comparison" not in REQUIRED_SECTIONS
    for s in STAGES:
        # each stage runs the function named section of its own module: no string lookup
        assert s.section.__name__ == "section"
        assert s.section.__module__ == f"designkit.report.sections.{s.key}"
        assert s.entry_point == f"designkit.report.sections.{s.key}.section"


# ---------------------------------------------------------------------------------------------
# problem and embedding (from test_symbolic)
# ---------------------------------------------------------------------------------------------


def test_problem_and_embedding_sections_for_the_drone_and_a_problem_file() -> None:
    sec = embedding.section(ReportContext.paper(drone(1.0), maillot_law(drone(1.0)), 3.0))
    assert sec.key == "embedding" and sec.status == "ok"
    assert sec.data["A"] == A_PAPER.tolist() and sec.data["all_identities_hold"]
    assert sec.data["gain_K"] == [3.0, 2.0, 0.0] and "manifold" in sec.figures
    assert {c.id for c in sec.claims} >= {"identity_10", "kc_identity", "error_dynamics_8"}
    json.dumps(sec.data)
    p2 = drone(2.0)
    prob = problem.section(ReportContext.paper(p2, maillot_law(p2), 1.0))
    assert prob.status == "ok" and prob.data["target_is_equilibrium"] and "target_set" in prob.figures
    assert prob.data["paper_printed_target_residual"] == pytest.approx(1.0)  # max |(−2r, 1, 1)|, r = ½
    custom = load_problem(EXAMPLE_TOML)
    sec = embedding.section(ReportContext.paper(custom, smooth_step_law(custom), 1.0, quick=True))
    assert sec.status == "ok" and sec.data["moving_frame"] is None and sec.claims == []
    # (10) does not hold for this system (B is not skew-symmetric): reported, not hidden
    holds = {i["name"]: i["holds"] for i in sec.data["identities"]}
    assert holds == {"manifold_invariance": True, "identity_10": False, "observability_pm_umax": True}


# ---------------------------------------------------------------------------------------------
# observability (from test_observability_cli)
# ---------------------------------------------------------------------------------------------


def test_observability_section() -> None:
    prob = drone(1.0)
    ctx = ReportContext.paper(prob, smooth_step_law(prob), 3.0, quick=True)
    sec = observability.observability_section(ctx, engine="scipy")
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


def test_observability_section_without_planar_model(tmp_path: Path) -> None:
    f = tmp_path / "rotor.toml"
    f.write_text(ROTOR_TOML)
    prob = load_problem(str(f))
    ctx = ReportContext.paper(prob, smooth_step_law(prob), 3.0, quick=True)
    sec = observability.observability_section(ctx, engine="scipy")
    assert sec.status == "ok", sec.message
    assert sec.data["gramian_along_loop"] is None and "skipped" in sec.message
    assert sec.data["singular_inputs"] == [0.0]


# ---------------------------------------------------------------------------------------------
# feedback (from test_feedback_synthesis)
# ---------------------------------------------------------------------------------------------


def test_feedback_section_ok_and_failure_is_a_status() -> None:
    p = drone(1.0)
    law = recommended_law(p)
    sec = feedback.section(ReportContext.paper(p, law, 3.0, quick=True))
    assert sec.key == "feedback" and sec.status == "ok", sec.message
    assert sec.data["evaluation"]["fraction_reached"] == 1.0
    for key in ("formula", "parameters", "smoothness", "bound_check", "gas", "evaluation", "notes"):
        assert key in sec.data
    assert sec.data["gas"]["ok"] and sec.data["smoothness"] == "C^2"
    assert sec.data["name"] == law.name
    json.dumps(sec.data)
    assert "feedback_law" in sec.figures

    def broken(x: object, y: object) -> object:
        raise RuntimeError("law evaluation failed")

    bad = FeedbackLaw(name="broken", kind="custom", u_max=1.0, target=(0.0, -1.0), params={},
                      smoothness=math.inf, numpy_fn=broken)
    sec = feedback.section(ReportContext.paper(p, bad, 3.0, quick=True))
    assert sec.status == "failed" and "law evaluation failed" in sec.message


# ---------------------------------------------------------------------------------------------
# semiglobal (from test_semiglobal)
# ---------------------------------------------------------------------------------------------


def test_semiglobal_section_quick_never_raises() -> None:
    p = drone(1.0)
    ctx = ReportContext.paper(p, maillot_law(p), 30.0, quick=True)
    res = semiglobal.section(ctx)
    assert res.key == "semiglobal"
    assert res.status == "ok", res.message
    d = res.data
    assert d["certificate"]["verified"] is True
    assert d["validation"]["stayed_bounded"] == d["validation"]["samples"]
    # α₀ is the dissipation bound's; the paper's chain keeps its own α₀ and flag
    assert d["alpha_above_alpha_0"] == (30.0 >= d["alpha_0"])
    assert d["alpha_above_alpha_0_paper"] == (30.0 > d["certificate"]["alpha_0"])
    assert d["alpha_0"] <= d["alpha_0_paper"] == d["certificate"]["alpha_0"]
    assert d["design"]["certified"] == (30.0 >= d["alpha_0"]) and d["dissipation"]["verified"]
    # bad input becomes a failed section, not an exception
    bad = semiglobal.semiglobal_section(ctx, psi=-1.0)
    assert bad.status == "failed" and "psi" in bad.message


# ---------------------------------------------------------------------------------------------
# simulations (from test_simulation)
# ---------------------------------------------------------------------------------------------


def test_simulations_section_reproduces_figure_2_setup() -> None:
    P = drone(1.0)
    sec = simulations.section(ReportContext.paper(P, maillot_law(P), 30.0, quick=True))
    assert sec.key == "simulations" and sec.status == "ok", sec.message
    assert "figure2" in sec.figures
    f2 = sec.data["figure2"]
    assert [d["alpha"] for d in f2] == [30.0, 0.5]
    R = np.array(sp.N(rotation_matrix(sp.pi / 4)), dtype=float)
    z0 = np.concatenate([[3.0**2 + 5.0**2], R @ np.array([3.0, 5.0])])
    eps0 = float(np.linalg.norm(np.array([-7.0, 5.0, 4.0]) - z0))
    # the paper's initial state (x, y, θ) = (3, 5, π/4), ẑ(0) = (−7, 5, 4)
    assert sec.data["x0"] == [3.0, 5.0, math.pi / 4] and sec.data["zhat0"] == [-7.0, 5.0, 4.0]
    for d in f2:
        for key in ("status", "final_z", "final_zhat", "time_to_target", "max_eps", "n_u_sign_changes"):
            assert key in d
        # identity (10): ‖ε‖ never increases, so the final error is at most the initial one,
        # ε(0) = ẑ(0) − z(0) with z(0) = (x² + y², R(θ)(x, y)) the moving frame (3) of (1)
        assert d["final_eps_norm"] <= eps0 * (1 + 1e-7)
    json.dumps(sec.data)
    assert sec.claims and sec.claims[0].passed
    assert 0.0 <= sec.data["basin"]["fraction"] <= 1.0
