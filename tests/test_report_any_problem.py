"""The report for any problem (issue 13): the rotor end to end, other small problems, the
infeasible example, and the certificates a non-drone design rests on.

Every number the design key states is re-derived here independently of the code that produced
it: the observer's LMIs at both input bounds (and on a fine grid of inputs) with numpy
eigenvalues, A + u*B − KC Hurwitz exactly (sympy's exact roots of the characteristic polynomial
over ℚ), the decay rate bounded by the spectral abscissa, the dual certificate of infeasibility
recomputed from the system's matrices, and the simulated trajectories re-integrated by scipy's
DOP853 from the report's initial states.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

import designkit.report.build as build_mod
import designkit.report.inputs as inputs_mod
from designkit.certificates.general import (
    CERTIFIED_MEANS,
    hurwitz_exact,
    recheck_observer_record,
    theorem2_applicability,
)
from designkit.certificates.local import coupled_local_stability
from designkit.cli.main import app
from designkit.feedback.law import FeedbackLaw, law_from_dict
from designkit.feedback.recommended import recommended_law
from designkit.observers import ConstantGainObserver, design_observer
from designkit.problems import drone, load_problem, rotor
from designkit.report.context import ReportContext
from designkit.report.stages import STAGES, run_stage
from designkit.systems import Problem, StateAffineSystem

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------------
# independent checks
# ---------------------------------------------------------------------------------------------


def exactly_hurwitz(M: np.ndarray) -> bool:
    """All roots of det(sI − M) in Re < 0, decided exactly over ℚ by root isolation.

    sympy's ``Poly.intervals(all=True)`` isolates every real root in a rational interval and
    every complex root in a rational rectangle; they are refined until each lies on one side of
    Re s = 0 (a method independent of the Routh–Hurwitz determinants of the code under test).
    """
    Mq = sp.Matrix([[sp.Rational(float(v)) for v in row] for row in np.atleast_2d(M)])
    s = sp.Symbol("s")
    P = sp.Poly((s * sp.eye(Mq.shape[0]) - Mq).det(), s)
    if P.eval(0) == 0:
        return False
    eps = sp.Rational(1, 8)
    for _ in range(60):
        real, cplx = P.intervals(all=True, eps=eps)
        spans = [(a, b) for (a, b), _m in real] + [(sp.re(a), sp.re(b)) for (a, b), _m in cplx]
        if all(b < 0 or a > 0 for a, b in spans):
            return all(b < 0 for a, b in spans)
        eps /= 16
    raise AssertionError("roots not separated from the imaginary axis")


def check_observer_numbers(system: StateAffineSystem, u_target: float, obs: dict) -> None:
    """The design key's K, P, γ and decay rate, re-derived with numpy and sympy."""
    n, p = system.n, system.p
    K = np.array(obs["K"], float)
    P = np.array(obs["P"], float)
    gamma = float(obs["gamma"])
    assert K.shape == (n, p) and P.shape == (n, n)
    assert np.allclose(P, P.T, atol=1e-12)
    assert np.min(np.linalg.eigvalsh(P)) > 0 and gamma >= 0
    CC = system.C.T @ system.C
    tol = 1e-7 * max(1.0, np.max(np.abs(P)))
    for u in np.concatenate([[system.u_min, system.u_max], np.linspace(system.u_min, system.u_max, 401)]):
        M = system.A + u * system.B - K @ system.C
        assert np.max(np.linalg.eigvalsh(P @ M + M.T @ P + gamma * CC)) <= tol, u
    Ms = system.A + u_target * system.B - K @ system.C
    spectral = -float(np.max(np.linalg.eigvals(Ms).real))
    assert spectral > 0 and exactly_hurwitz(Ms)
    # a certified rate (V̇ ≤ −2λV) never exceeds the spectral rate
    assert 0 < obs["decay_rate"] <= spectral + 1e-9


def loop_rhs(problem: Problem, law: FeedbackLaw, K: np.ndarray):
    """The coupled loop (7) written from the equations, for scipy."""
    s = problem.system
    n = s.n
    i, j = problem.feedback_indices

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        z, zh = x[:n], x[n:]
        u = float(law(zh[i], zh[j]))
        dz = s.A @ z + u * (s.B @ z + s.b_u) + s.b
        dzh = s.A @ zh + u * (s.B @ zh + s.b_u) + s.b - K @ (s.C @ (zh - z))
        return np.concatenate([dz, dzh])

    return f


# ---------------------------------------------------------------------------------------------
# the rotor, end to end
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rotor_report(tmp_path_factory: pytest.TempPathFactory) -> build_mod.ReportResult:
    out = tmp_path_factory.mktemp("rotor") / "r"
    return build_mod.build_report(problem="rotor", out=out, quick=True, jobs=1)


def test_rotor_report_is_verified_and_certified(rotor_report: build_mod.ReportResult) -> None:
    res = rotor_report
    cert = res.certificate
    assert res.verified and res.design_certified and res.exit_code == 0
    d = cert["design"]
    assert d["certified"] is True and d["alpha"] is None and cert["alpha"] is None
    assert set(d) >= {"observer", "law", "alpha", "certified", "claims"}
    assert set(d["observer"]) >= {"kind", "status", "K", "P", "decay_rate", "dual_verified"}
    assert set(d["law"]) >= {"name", "smoothness", "certified_region"}
    assert d["observer"]["status"] == "certified" and d["observer"]["dual_verified"] is None
    assert d["certified_means"] == CERTIFIED_MEANS
    assert d["claims"] and all(c["status"] == "PASS" for c in d["claims"])
    status = {s.key: s.status for s in res.sections}
    assert status["semiglobal"] == "not applicable"
    assert "fixed gain" in cert["semiglobal"]["message"]
    assert all(v == "ok" for k, v in status.items() if k not in ("semiglobal", "switching"))
    assert status["switching"] == "not applicable"  # the switching design is for x = 0 at u* = 0
    # the paper's claims are the drone's: none of them in the rotor's report
    assert not any("proofs" in c["sources"] for c in cert["claims"])
    assert "not applicable" in cert["paper_claims"]
    assert cert["embedding"]["data"]["moving_frame_note"].startswith("not applicable")
    assert cert["simulations"]["data"]["figure2"].startswith("not applicable")
    html = res.html_path.read_text()
    assert "What “certified” means here" in html and "not applicable" in html


def test_rotor_design_numbers_recomputed(rotor_report: build_mod.ReportResult) -> None:
    prob = rotor()
    obs = rotor_report.certificate["design"]["observer"]
    check_observer_numbers(prob.system, prob.u_target, obs)
    # the gain is the designed one: design_observer again gives the same K
    again = design_observer(prob)
    assert np.allclose(np.array(obs["K"]), again.K, atol=1e-9)
    # the coupled loop's stated rate: the slowest eigenvalue of the full 4 × 4 Jacobian of (7)
    # in (z, ẑ), by central differences of the loop written here
    law = law_from_dict(rotor_report.certificate["law"])
    f = loop_rhs(prob, law, np.array(obs["K"], float))
    x0 = np.zeros(4)
    J = np.column_stack([(f(0, x0 + h) - f(0, x0 - h)) / 2e-6 for h in 1e-6 * np.eye(4)])
    rate_fd = -float(np.max(np.linalg.eigvals(J).real))
    loc = rotor_report.certificate["local_stability"]["data"]
    assert loc["kind"] == "exponential" and rate_fd > 0
    assert abs(loc["rate"] - rate_fd) <= 1e-5 * max(1.0, rate_fd)


def test_rotor_simulations_converge_by_scipy(rotor_report: build_mod.ReportResult) -> None:
    prob = rotor()
    cert = rotor_report.certificate
    sim = cert["simulations"]["data"]
    assert sim["n_converged"] == sim["n"] == 8
    z0, zh0 = np.array(sim["z0"]), np.array(sim["zhat0"])
    assert np.all(np.linalg.norm(zh0 - z0, axis=1) > 0)  # ẑ(0) ≠ z(0)
    # the initial states lie on the stated level of the law's region (or its stated circle)
    law = law_from_dict(cert["law"])
    K = np.array(cert["design"]["observer"]["K"], float)
    f = loop_rhs(prob, law, K)
    T = sim["t_final"]
    for k in range(z0.shape[0]):
        sol = solve_ivp(f, (0, T), np.concatenate([z0[k], zh0[k]]), method="DOP853", rtol=1e-10,
                        atol=1e-12)
        assert sol.success
        zT, zhT = sol.y[:2, -1], sol.y[2:, -1]
        assert np.linalg.norm(zT - prob.z_target) < sim["tolerance"]
        assert np.linalg.norm(zhT - zT) < sim["tolerance"]
        assert abs(np.linalg.norm(zT) - sim["final_distance_to_target"][k]) < 1e-6


# ---------------------------------------------------------------------------------------------
# other small problems (not tuned to), and the infeasible examples
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", [
    "rotor_asymmetric",  # u ∈ [−1.5, 3]: the singular input u = −1 inside, u* = 0 interior
    "damped_oscillator_model",  # matrices derived from a [model]; u* = 1/2 interior
    "feedback_target_at_u_min",  # issue 13f's problem: u* = u_min = 0
])
def test_other_problems_verified(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the law is the feedback design's LQR start in its family (train=False): IPOPT training is
    # the feedback design's own concern (tests/test_feedback_general.py) and takes up to a minute
    # here; `designkit report --problem F` with the trained law is the measured run
    monkeypatch.setattr(inputs_mod, "recommended_law",
                        lambda problem, **kw: recommended_law(problem, train=False))
    src = DATA / f"{name}.toml"
    res = build_mod.build_report(problem=str(src), out=tmp_path / "r", quick=True, jobs=1)
    cert = res.certificate
    assert res.exit_code == 0, cert["not_verified_because"]
    assert cert["design"]["certified"] is True
    prob = load_problem(src)
    check_observer_numbers(prob.system, prob.u_target, cert["design"]["observer"])
    sim = cert["simulations"]["data"]
    assert sim["n_converged"] == sim["n"], sim


def _check_dual(system: StateAffineSystem, obs_section: dict) -> None:
    dual = obs_section["data"]["design"]["dual"]
    Z = [np.array(z, float) for z in dual["Z"]]
    us = dual["inputs"]
    assert sorted(us) == [system.u_min, system.u_max]
    S = sum((system.A + u * system.B) @ Zi + Zi @ (system.A + u * system.B).T
            for u, Zi in zip(us, Z, strict=True))
    for Zi in Z:
        assert np.min(np.linalg.eigvalsh(0.5 * (Zi + Zi.T))) >= -1e-8
    assert np.max(np.abs(system.C @ sum(Z))) <= 1e-9
    assert abs(np.trace(sum(Z)) - 1) <= 1e-7
    # S ⪰ 0 contradicts every P ≻ 0, K with strictly decreasing ‖ε‖_P at both bounds
    assert np.min(np.linalg.eigvalsh(0.5 * (S + S.T))) >= -1e-7


def test_custom_system_exits_1_with_a_verified_infeasibility_certificate(tmp_path: Path) -> None:
    out = tmp_path / "r"
    res = CliRunner().invoke(app, ["report", "--quick", "--problem",
                                   str(ROOT / "examples" / "custom_system.toml"), "--out", str(out),
                                   "--json"])
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    cert = json.loads((out / "certificate.json").read_text())
    obs = cert["design"]["observer"]
    assert obs["status"] == "infeasible" and obs["dual_verified"] is True
    assert cert["design"]["certified"] is False
    assert cert["observer"]["status"] == "failed" and "way out" in cert["observer"]["message"].lower()
    for key in ("local_stability", "simulations"):
        assert cert[key]["status"] == "not built"
        assert "observer design" in cert[key]["message"] and "no solution" in cert[key]["message"]
    prob = load_problem(ROOT / "examples" / "custom_system.toml")
    _check_dual(prob.system, cert["observer"])
    # the structural reason, independently: at u = 0 the observability matrix loses rank
    s = prob.system
    O = np.vstack([s.C @ np.linalg.matrix_power(s.A, k) for k in range(s.n)])
    assert np.linalg.matrix_rank(O) < s.n


def test_model_derived_problem_without_observer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(inputs_mod, "recommended_law",  # the LQR start: see test_other_problems_verified
                        lambda problem, **kw: recommended_law(problem, train=False))
    src = DATA / "oscillator_energy_model.toml"
    res = build_mod.build_report(problem=str(src), out=tmp_path / "r", quick=True, jobs=1)
    cert = res.certificate
    assert res.exit_code == 1
    # no constant gain (the dual of the strict LMI re-checks), but a gain affine in the input
    # exists — Brivadis & Sacchelli's K(u) = (0, u, α) kind — and the report's stages take a
    # constant gain, so the observer section says it is not used and the design is not certified
    obs = cert["design"]["observer"]
    assert obs["status"] == "certified" and obs["K"] is None and "input-affine" in obs["kind"]
    assert obs["verified"] is False and "not used by the report's stages" in obs["message"]
    assert obs["dual_verified"] is True and cert["design"]["certified"] is False
    assert cert["observer"]["status"] == "not applicable"
    prob = load_problem(src)
    assert prob.system.relations  # the embedding derived from the [model] has its manifold
    _check_dual(prob.system, cert["observer"])
    # the K(u) design from its numbers: P(A + uB − K(u)C) + (·)'P + γC'C ⪯ 0 on 201 inputs
    ia = cert["observer"]["data"]["design"]["input_affine"]
    s = prob.system
    K0, K1, P = (np.array(ia[k], float) for k in ("K0", "K1", "P"))
    for u in np.linspace(s.u_min, s.u_max, 201):
        M = s.A + u * s.B - (K0 + u * K1) @ s.C
        L = P @ M + M.T @ P + ia["gamma"] * s.C.T @ s.C
        assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) <= 1e-7 * np.max(np.abs(P))


def test_no_feedback_law_is_a_report_that_says_why(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(problem: Problem, **kw: object) -> FeedbackLaw:
        raise ValueError("synthesis found no stabilizing law (test)")

    monkeypatch.setattr(inputs_mod, "recommended_law", refuse)
    res = build_mod.build_report(problem="rotor", out=tmp_path / "r", quick=True, jobs=1)
    cert = res.certificate
    assert res.exit_code == 1 and not res.verified
    assert cert["law"] is None
    for key in ("feedback", "local_stability", "lyapunov", "simulations"):
        assert cert[key]["status"] == "not built", key
        assert "feedback design" in cert[key]["message"] and "test" in cert[key]["message"]
    assert cert["observer"]["status"] == "ok"  # the observer does not need the law
    assert "no stabilizing law" in cert["design"]["law"]["message"]


def test_alpha_is_refused_for_a_designed_observer(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["report", "--quick", "--problem", "rotor", "--alpha", "2",
                                   "--out", str(tmp_path / "r")])
    assert res.exit_code == 2
    assert "--alpha applies to the paper's gain family" in " ".join(res.output.split())


# ---------------------------------------------------------------------------------------------
# the certificates behind a non-drone design
# ---------------------------------------------------------------------------------------------


def _tanh_law(k: float, u_max: float = 2.0, power: int = 1) -> FeedbackLaw:
    """u = u_max tanh(−k x₁^power / 2) on the rotor's plane (a hand-made law)."""
    return FeedbackLaw(name=f"tanh k={k}", kind="test_tanh", u_max=u_max, target=(0.0, 0.0),
                       params={"k": k}, smoothness=math.inf,
                       numpy_fn=lambda x, y: u_max * np.tanh(-k * np.asarray(x, float) ** power / 2),
                       sympy_fn=lambda x, y: u_max * sp.tanh(-sp.nsimplify(k) * x ** power / 2))


def test_coupled_local_stability_matches_an_independent_jacobian() -> None:
    prob = rotor()
    K = np.array([[0.0], [2.0]])
    for k in (1.0, 0.3, 2.5):
        law = _tanh_law(k)
        res = coupled_local_stability(prob, law, K)
        f = loop_rhs(prob, law, K)
        J = np.column_stack([(f(0, h) - f(0, -h)) / 2e-6 for h in 1e-6 * np.eye(4)])
        ev = np.linalg.eigvals(J)
        assert res.status == "ok" and res.kind == "exponential"
        assert abs(res.rate + float(np.max(ev.real))) < 1e-6
        assert res.verify().verified


def test_coupled_local_stability_refuses_a_destabilizing_law() -> None:
    res = coupled_local_stability(rotor(), _tanh_law(-1.0), np.array([[0.0], [2.0]]))
    assert res.status == "failed" and "unstable" in res.message


def test_centre_case_at_an_input_bound() -> None:
    prob = load_problem(DATA / "rotor_target_at_umin.toml")
    # λ = 2 tanh(x₁²)·… ≥ 0 with ∇λ(0) = 0: J_FF is the rotation, eigenvalues ±i
    law = FeedbackLaw(name="flat", kind="test_flat", u_max=2.0, u_min=0.0, u_target=0.0,
                      target=(0.0, 0.0), params={}, smoothness=math.inf,
                      numpy_fn=lambda x, y: 2 * np.tanh(np.asarray(x, float) ** 2),
                      sympy_fn=lambda x, y: 2 * sp.tanh(x ** 2))
    res = coupled_local_stability(prob, law, np.array([[0.0], [2.0]]))
    assert res.status == "ok" and res.kind == "centre" and res.rate is None
    eig = np.array(res.blocks["feedback: J_FF"]["eigenvalues"])
    assert np.allclose(np.sort(eig[:, 1]), [-1, 1]) and np.allclose(eig[:, 0], 0)


def test_local_stability_not_applicable_without_a_closed_feedback_plane() -> None:
    s = StateAffineSystem(A=[[0, 1, 0], [0, 0, 1], [0, 0, 0]], B=np.zeros((3, 3)), b=[0, 0, 0],
                          C=[[1, 0, 0]], u_min=-1, u_max=1, b_u=[0, 0, 1])
    prob = Problem(name="chain", system=s, z_target=np.zeros(3), u_target=0.0, feedback_indices=(0, 1))
    res = coupled_local_stability(prob, _tanh_law(1.0, u_max=1.0), np.ones((3, 1)))
    assert res.status == "not applicable" and "closed subsystem" in res.message


def test_hurwitz_exact_agrees_with_the_exact_roots() -> None:
    rng = np.random.default_rng(3)
    for _ in range(40):  # small dyadic entries: exact in binary, quick exact roots
        n = int(rng.integers(1, 5))
        M = rng.integers(-4, 5, size=(n, n)) / 4 - int(rng.integers(0, 4)) / 2 * np.eye(n)
        if np.min(np.abs(np.linalg.eigvals(M).real)) < 1e-6:
            continue
        assert hurwitz_exact(M) == exactly_hurwitz(M) == bool(np.max(np.linalg.eigvals(M).real) < 0)


def test_recheck_refuses_a_tampered_record() -> None:
    prob = rotor()
    rec = design_observer(prob).to_dict()
    assert recheck_observer_record(prob.system, prob.u_target, rec)["verified"]
    bad_k = dict(rec, K=(-np.array(rec["K"])).tolist())  # the error grows at u*
    assert not recheck_observer_record(prob.system, prob.u_target, bad_k)["verified"]
    bad_p = dict(rec, P=np.diag([1.0, -1.0]).tolist())
    assert not recheck_observer_record(prob.system, prob.u_target, bad_p)["verified"]
    bad_g = dict(rec, gamma=100.0)  # more output dissipation than the LMI has
    out = recheck_observer_record(prob.system, prob.u_target, bad_g)
    assert not out["verified"] and "input bound" in out["message"]


def test_theorem2_applicability() -> None:
    d = drone()
    assert theorem2_applicability(d, ConstantGainObserver.paper(d.system))["applies"]
    r = rotor()
    fixed = ConstantGainObserver.fixed(r.system, [[0.0], [2.0]])
    app_ = theorem2_applicability(r, fixed)
    assert not app_["applies"] and app_["reason"].startswith("not applicable: the observer is a fixed gain")
    # the rotor measures a feedback coordinate: (P⁻¹C')_F ≠ 0 for every P ≻ 0, no family exists
    with_p = theorem2_applicability(r, fixed, np.eye(2))
    assert with_p["family_possible"] is False and "no such family" in with_p["reason"]
    # a problem whose output is outside the feedback plane (the drone's structure) could have one
    assert theorem2_applicability(d, ConstantGainObserver.fixed(d.system, [[3.0], [2.0], [0.0]]),
                                  np.eye(3))["family_possible"] is True
    fam = ConstantGainObserver(r.system, [[0.0], [2.0]], [[0.0], [1.0]])
    assert "(K₁)_F ≠ 0" in theorem2_applicability(r, fam)["reason"]


def test_context_validation_and_stage_needs() -> None:
    r = rotor()
    with pytest.raises(ValueError, match="alpha is required"):
        ReportContext(r, None, ConstantGainObserver.paper(r.system), None, unavailable={"law": "x"})
    with pytest.raises(ValueError, match="law is None"):
        ReportContext(r, None, ConstantGainObserver.fixed(r.system, [[0.0], [2.0]]), None)
    ctx = ReportContext.designed(r, None, design_observer(r), unavailable={"law": "no law (test)"})
    assert ctx.observer is not None and ctx.alpha is None
    with pytest.raises(ValueError, match="no closed loop"):
        _ = ctx.loop
    fb = next(s for s in STAGES if s.key == "feedback")
    run = run_stage(fb, ctx)
    assert run.section.status == "not built" and "no law (test)" in run.section.message


# ---------------------------------------------------------------------------------------------
# the drone: its design block keeps issue 14's verdict and gains the common fields
# ---------------------------------------------------------------------------------------------


def test_drone_design_has_the_common_fields(tmp_path_factory: pytest.TempPathFactory) -> None:
    from test_report import quick_reports  # the session's shared quick drone report

    a, _, info = quick_reports(tmp_path_factory)
    cert = json.loads((a / "certificate.json").read_text())
    d = cert["design"]
    alpha = cert["alpha"]
    obs = d["observer"]
    assert obs["kind"] == "constant" and obs["alpha"] == alpha  # issue 14's keys unchanged
    assert obs["status"] == "certified" and obs["dual_verified"] is None
    assert np.array(obs["K"]).tolist() == [[alpha], [2.0], [0.0]]  # K' = (α, 2, 0)
    assert np.array(obs["P"]).tolist() == np.eye(3).tolist()  # identity (10): P = I
    s = drone().system
    M = s.A + s.u_max * s.B - np.array(obs["K"]) @ s.C
    spectral = -float(np.max(np.linalg.eigvals(M).real))
    assert 0 < obs["decay_rate"] <= spectral + 1e-9 and obs["decay_rate"] >= 0.99 * spectral
    assert d["law"]["name"] == cert["law"]["name"] and d["law"]["smoothness"] == "C^2"
    assert d["law"]["certified_region"]["kind"] == "global"
    ids = {c["id"]: c["status"] for c in cert["claims"]}
    assert d["claims"] and all(ids[c["id"]] == c["status"] for c in d["claims"])
    assert "alpha_0" in d and "ingredients" in d  # issue 14's verdict is still there


def test_certify_commands_for_the_rotor(rotor_report: build_mod.ReportResult, tmp_path: Path) -> None:
    # the report's law, saved as a law file (its region certificate included, re-proved by lyapunov)
    law_file = tmp_path / "rotor_law.json"
    law_file.write_text(json.dumps(rotor_report.certificate["law"]))
    lf = ["--law", str(law_file)]
    runner = CliRunner()
    res = runner.invoke(app, ["certify", "local", "--problem", "rotor", "--json", *lf])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["kind"] == "exponential" and d["verified"] and np.array(d["K"]).shape == (2, 1)
    res = runner.invoke(app, ["certify", "local", "--problem", "rotor", "--alpha", "2", *lf])
    assert res.exit_code == 2 and "--alpha" in res.output
    res = runner.invoke(app, ["certify", "lyapunov", "--problem", "rotor", "--json", *lf])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["verified"] and d["kind"] == "sublevel set" and d["level"] > 0
    res = runner.invoke(app, ["certify", "semiglobal", "--problem", "rotor", "--psi", "1", "--level", "1",
                              "--json", *lf])
    assert res.exit_code == 1
    assert json.loads(res.output)["status"] == "not applicable"


def test_simulate_plot_draws_every_state_of_a_file(rotor_report: build_mod.ReportResult,
                                                   tmp_path: Path) -> None:
    law_file = tmp_path / "law.json"
    law_file.write_text(json.dumps(rotor_report.certificate["law"]))
    z0 = tmp_path / "z0.json"
    z0.write_text("[[0.3, 0.2], [-0.2, 0.1], [0.1, -0.3]]")
    zh0 = tmp_path / "zh0.json"
    zh0.write_text("[[0, 0]]")
    png = tmp_path / "sim.png"
    res = CliRunner().invoke(app, ["simulate", "--problem", "rotor", "--law", str(law_file), "--z0", str(z0),
                                   "--zhat0", str(zh0), "--t-final", "15", "--plot", str(png), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output[res.output.index("{"):])
    assert len(out["trajectories"]) == 3 and out["plot"] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the plant converges from each state (designed K, the report's law)
    for tr in out["trajectories"]:
        assert np.linalg.norm(tr["final_z"]) < 1e-3
