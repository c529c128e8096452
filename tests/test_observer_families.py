"""Observer gain families from design_observer, the uniform decay rate, and the gain K(u).

What is stated (each check is independent of the LMI solver: numpy eigenvalues on fine input
grids, scipy DOP853 integration, or a hand proof written in the docstring):

* random systems: whenever ``design_observer`` certifies, λ_max(P M(u) + M(u)'P + γC'C) ≤ tol on
  201 inputs of [u_min, u_max] (and, for a uniform-decay design, λ_max(P M + M'P + 2βP) ≤ tol);
* the family K(α) = K₀ + αK₁: for α up to 10³, λ_max(P M_α(u) + M_α(u)'P + (γ₀ + 2α)C'C) ≤ tol at
  both bounds and on the u grid; (K₁)_F = 0 exactly; PK₁ = C';
* the double integrator: the certified uniform rate is ≥ 1 (a hand-made feasible point, below),
  and ‖ε(t)‖_P ≤ e^{−βt}‖ε(0)‖_P along DOP853 solutions;
* a system with no constant gain but a gain K(u) (hand proof below), checked on a u grid;
* the rotor's and the drone's designs where they should be unchanged; the paper's drone family
  satisfies the family's constraints; custom_system stays infeasible with both certificates.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designkit.observers import ConstantGainObserver, InputAffineObserver, design_observer
from designkit.problems import drone, load_problem, rotor
from designkit.systems import Problem, StateAffineSystem

ROOT = Path(__file__).resolve().parents[1]
N_GRID = 201


def _lmi_max(P: np.ndarray, M: np.ndarray, R: np.ndarray) -> float:
    """λ_max(P M + M'P + R) relative to ‖P‖₂."""
    S = P @ M + M.T @ P + R
    return float(np.max(np.linalg.eigvalsh(0.5 * (S + S.T)))) / float(np.linalg.norm(P, 2))


def _gain_at(d, u: float) -> np.ndarray:
    if d.gain_kind == "input_affine":
        return np.asarray(d.input_affine["K0"]) + u * np.asarray(d.input_affine["K1"])
    return d.K


def _grid_worst(d) -> tuple[float, float | None]:
    """max over 201 inputs of the dissipation LMI (and of the uniform-decay LMI when claimed)."""
    P = d.P if d.gain_kind == "constant" else np.asarray(d.input_affine["P"])
    CC = d.C.T @ d.C
    beta = d.details.get("uniform_decay_rate")
    worst, worst_b = -np.inf, (None if beta is None else -np.inf)
    for u in np.linspace(d.u_bounds[0], d.u_bounds[1], N_GRID):
        M = d.A + u * d.B - _gain_at(d, u) @ d.C
        worst = max(worst, _lmi_max(P, M, d.gamma * CC))
        if beta is not None:
            worst_b = max(worst_b, _lmi_max(P, M, 2 * beta * P))
    return worst, worst_b


def _family_checks(d, alphas=(0.0, 1e-3, 0.1, 1.0, 3.0, 10.0, 100.0, 1e3)) -> None:
    """The family's statements from its numbers (PK₁ = C', (K₁)_F = 0, γ₀ + 2α on a u grid)."""
    f = d.family
    K0, K1, P = (np.asarray(f[k], float) for k in ("K0", "K1", "P"))
    F = list(d.feedback_indices)
    assert np.all(K1[F, :] == 0.0)  # exactly, not to tolerance
    assert np.max(np.abs(P @ K1 - d.C.T)) <= 1e-10 * max(1.0, np.max(np.abs(P)))
    assert np.min(np.linalg.eigvalsh(P)) > 0 and f["gamma0"] >= 0
    CC = d.C.T @ d.C
    for a in alphas:
        for u in np.linspace(d.u_bounds[0], d.u_bounds[1], N_GRID):
            M = d.A + u * d.B - (K0 + a * K1) @ d.C
            assert _lmi_max(P, M, (f["gamma0"] + 2 * a) * CC) <= 1e-7, (a, u)
    Ma = d.A + d.u_target * d.B - (K0 + f["alpha_default"] * K1) @ d.C
    assert np.max(np.linalg.eigvals(Ma).real) < 0
    assert f["decay_rate_default"] <= -np.max(np.linalg.eigvals(Ma).real) + 1e-6
    assert 0 <= f["alpha_default"]


def _random_problem(seed: int) -> Problem:
    """n = 2..4, p = 1; half of them read only the first coordinates (C_F = 0, F = the last two)."""
    rng = np.random.default_rng(1000 + seed)
    n = 2 + seed % 3
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, n)) * (0.3 if seed % 2 else 1.0)
    F = (n - 2, n - 1)
    C = rng.normal(size=(1, n))
    if seed % 4 in (1, 2) and n > 2:
        C[0, list(F)] = 0.0
        A = A - 2.0 * np.eye(n)  # a dissipative structure is then likelier
    lo, hi = sorted(rng.uniform(-2, 2, size=2))
    s = StateAffineSystem(A, B, np.zeros(n), C, float(lo), float(hi + 0.1), name=f"random {seed}")
    return Problem(f"random{seed}", s, np.zeros(n), float(0.5 * (lo + hi)), F)


@pytest.mark.parametrize("seed", range(20))
def test_random_systems_on_a_fine_input_grid(seed: int) -> None:
    d = design_observer(_random_problem(seed))
    assert d.status in ("certified", "infeasible", "failed"), d.status
    if d.status == "certified":
        assert d.verify()["verified"]
        worst, worst_b = _grid_worst(d)
        assert worst <= 1e-7
        if worst_b is not None:
            assert d.details["design"] == "uniform decay" and d.details["uniform_decay_rate"] > 1e-6
            assert worst_b <= 1e-7
        Ms = d.A + d.u_target * d.B - _gain_at(d, d.u_target) @ d.C
        assert 0 < d.decay_rate <= -np.max(np.linalg.eigvals(Ms).real) + 1e-6
        if d.family is not None:
            _family_checks(d)
        else:
            assert d.family_reason
        json.dumps(d.to_dict())  # JSON-ready
    elif d.status == "infeasible":
        assert d.verify()["verified"]
    else:
        assert d.message


def test_double_integrator_uniform_rate_and_dop853() -> None:
    """ż₁ = z₂, ż₂ = u, y = z₁ (B = 0): ε̇ = (A − KC)ε whatever u is.

    A feasible point of the uniform LMI with rate exactly 1: K = (3, 2)' gives A − KC =
    [[−3, 1], [−2, 0]] with eigenvalues −1, −2 and eigenvectors V = [[1, 1], [2, 1]]; with
    P = c V^{−T}V^{−1} = c [[5, −3], [−3, 2]], P(A − KC) + (·)'P = c V^{−T} diag(−2, −4) V^{−1} ⪯ −2P.
    λ(V^{−T}V^{−1}) = (7 ± √45)/2, so c = 2/(7 − √45) gives I ⪯ P, cond(P) = 47 ≤ 10⁴, and
    ‖PK‖₂ ≈ 70.6 ≤ 100: the optimum β* ≥ 1 (checked numerically below), while the two-stage
    design before this change certified 0.0109.
    """
    p = load_problem(str(ROOT / "tests" / "data" / "double_integrator.toml"))
    c = 2.0 / (7.0 - np.sqrt(45.0))
    Ph = c * np.array([[5.0, -3.0], [-3.0, 2.0]])
    Kh = np.array([[3.0], [2.0]])
    Mh = p.system.A - Kh @ p.system.C
    assert np.min(np.linalg.eigvalsh(Ph)) >= 1 - 1e-12 and np.max(np.linalg.eigvalsh(Ph)) <= 1e4
    assert np.linalg.norm(Ph @ Kh, 2) <= 100
    assert np.max(np.linalg.eigvalsh(Ph @ Mh + Mh.T @ Ph + 2 * Ph)) <= 1e-12
    d = design_observer(p)
    assert d.status == "certified" and d.verify()["verified"]
    beta = d.details["uniform_decay_rate"]
    assert d.details["design"] == "uniform decay"
    assert beta >= 1.0 - 1e-3  # the bisection reaches the hand-made point's rate
    assert d.decay_rate >= beta - 1e-6
    worst, worst_b = _grid_worst(d)
    assert worst <= 1e-7 and worst_b <= 1e-7
    M = d.A - d.K @ d.C
    P = d.P
    rng = np.random.default_rng(7)
    ts = np.linspace(0.0, 5.0, 101)
    for _ in range(5):
        e0 = rng.normal(size=2)
        sol = solve_ivp(lambda t, e: M @ e, (0.0, 5.0), e0, method="DOP853", rtol=1e-10, atol=1e-13,
                        t_eval=ts)
        assert sol.success
        nP = np.sqrt(np.einsum("it,ij,jt->t", sol.y, P, sol.y))
        bound = np.exp(-beta * ts) * np.sqrt(e0 @ P @ e0)
        assert np.all(nP <= bound * (1 + 1e-7) + 1e-12)


def test_rotor_design_unchanged_and_no_family() -> None:
    d = design_observer(rotor())
    assert d.status == "certified" and d.details["design"] == "two-stage"
    assert "polytope" in d.details["uniform_decay"]
    assert d.K[0, 0] == pytest.approx(0.0, abs=1e-5) and d.K[1, 0] == pytest.approx(1.996, abs=2e-3)
    assert d.decay_rate == pytest.approx(0.998, abs=1e-3)
    assert d.family is None and "every coordinate is a feedback coordinate" in d.family_reason
    with pytest.raises(ValueError, match="no gain family"):
        d.family_observer(rotor().system)


def test_drone_family_and_the_papers_family_satisfies_its_constraints() -> None:
    p = drone(1.0)
    s = p.system
    d = design_observer(p)
    assert d.status == "certified" and d.verify()["verified"]
    assert d.details["design"] == "two-stage"  # u = 0 is singular inside [−1, 1]
    assert d.family is not None, d.family_reason
    _family_checks(d)
    assert d.verify_family()["verified"]
    obs = d.family_observer(s)
    assert isinstance(obs, ConstantGainObserver) and obs.name == "designed family"
    assert np.array_equal(obs.K1, d.family["K1"]) and obs.depends_on_alpha
    # the paper's family (P = I, K₀ = A'C' = (0, 2, 0)', K₁ = C') meets the same constraints:
    # P block-diagonal between F^c = (0,) and F = (1, 2), (K₁)_F = 0, PK₁ = C', and the α = 0 LMI
    # with γ₀ = 0 at both bounds (Sym(A + uB − A'C'C) = 0: identity (10) at α = 0)
    paper = ConstantGainObserver.paper(s)
    F = list(p.feedback_indices)
    assert np.array_equal(paper.K0.ravel(), [0.0, 2.0, 0.0]) and np.all(paper.K1[F] == 0)
    assert np.array_equal(np.eye(3) @ paper.K1, s.C.T)
    for u in (s.u_min, s.u_max):
        M = s.A + u * s.B - paper.K0 @ s.C
        assert np.max(np.abs(M + M.T)) == 0.0
    # the designed member is close to the paper's best rate 1 (α = 3)
    assert d.family["decay_rate_default"] >= 0.98
    assert 2.0 <= d.family["alpha_default"] <= 4.0
    rec = json.loads(json.dumps(d.to_dict()))
    assert set(rec["family"]) == {"K0", "K1", "P", "gamma0", "alpha_default", "decay_rate_default",
                                  "Q_default", "structure"}


def test_a_corrupted_family_does_not_verify() -> None:
    import dataclasses

    d = design_observer(drone(1.0))
    K1 = np.array(d.family["K1"], float)
    K1[1, 0] = 1e-9
    bad = dataclasses.replace(d, family={**d.family, "K1": K1})
    v = bad.verify_family()
    assert not v["verified"] and "(K₁)_F ≠ 0" in v["message"]
    assert not bad.verify()["verified"]
    bad2 = dataclasses.replace(d, family={**d.family, "gamma0": d.family["gamma0"] + 1.0})
    assert not bad2.verify_family()["verified"]


def _hyperbolic() -> Problem:
    s = StateAffineSystem(np.zeros((2, 2)), np.array([[0.0, 1.0], [1.0, 0.0]]), np.zeros(2),
                          np.array([[1.0, 0.0]]), -1.0, 1.0, name="hyperbolic")
    return Problem("hyperbolic", s, np.zeros(2), 0.5, (0, 1))


def test_input_affine_gain_where_no_constant_gain_exists() -> None:
    """ż = uBz, B = [[0, 1], [1, 0]], y = z₁, u ∈ [−1, 1], u* = 1/2.

    No constant gain: for P ≻ 0, Y = PK, N(u) = uPB + uB'P − YC − C'Y' + γC'C. With e₂ ∈ ker C,
    N₂₂(u) = 2uP₂₁ ≤ 0 at u = ±1 forces P₂₁ = 0; then N₂₂ ≡ 0, so N ⪯ 0 needs N₁₂(u) =
    u(P₁₁ + P₂₂) − y₂ = 0 at u = 1 and u = −1, i.e. P₁₁ + P₂₂ = 0: impossible for P ≻ 0 (any γ ≥ 0).
    A gain affine in u exists: P = I, K(u) = (k, 2u)' gives N(u) = diag(−2k, 0) + γC'C ⪯ 0 with
    γ = 2k, and A + u*B − K(u*)C = [[−k, u*], [−u*, 0]] is Hurwitz (trace −k < 0, det u*² > 0):
    the correction of the unmeasured z₂ must change sign with u.
    """
    p = _hyperbolic()
    d = design_observer(p)
    assert d.status == "certified" and d.gain_kind == "input_affine", d.message
    assert d.K is None and d.details["gain_kind"] == "input_affine"
    assert set(d.input_affine) == {"K0", "K1", "P", "gamma"}
    assert d.verify()["verified"]
    worst, _ = _grid_worst(d)
    assert worst <= 1e-7 and d.gamma > 0
    K1 = np.asarray(d.input_affine["K1"])
    assert abs(K1[1, 0]) > 0.5  # the u-dependence is essential (the proof above)
    assert 0 < d.decay_rate <= 0.5 + 1e-6  # max_k of −max Re λ([[−k, ½], [−½, 0]]) is ½ (k = 1)
    obs = d.input_affine_observer(p.system)
    assert isinstance(obs, InputAffineObserver)
    for u in np.linspace(-1.0, 1.0, 21):
        assert np.allclose(obs.error_matrix(float(u)), d.A + u * d.B - _gain_at(d, u) @ d.C)
    assert d.dual is not None and d.verify()["dual_verified"]  # no constant gain decreases strictly
    assert "no constant gain" in d.message
    rec = json.loads(json.dumps(d.to_dict()))
    assert rec["gain_kind"] == "input_affine" and rec["K"] is None


def test_custom_system_still_infeasible_with_both_certificates() -> None:
    d = design_observer(load_problem(str(ROOT / "examples" / "custom_system.toml")))
    assert d.status == "infeasible" and d.K is None and d.input_affine is None and d.family is None
    v = d.verify()
    assert v["verified"] and v["structural_verified"] and v["dual_verified"]
    assert "affine in u" in d.details["input_affine_reason"]


def test_bad_arguments_are_one_line_errors() -> None:
    with pytest.raises(ValueError, match="bisection_steps"):
        design_observer(rotor(), bisection_steps=0)
    with pytest.raises(ValueError, match="gain_bound"):
        design_observer(rotor(), gain_bound=True)
    d = design_observer(_hyperbolic())
    with pytest.raises(ValueError, match="not the system"):
        d.input_affine_observer(rotor().system)


def test_cli_certify_observer_json_carries_family_and_input_affine(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from designkit.cli.main import app

    toml = tmp_path / "hyperbolic.toml"
    toml.write_text('name = "hyperbolic"\n[system]\nA = [[0, 0], [0, 0]]\nB = [[0, 1], [1, 0]]\n'
                    'b = [0, 0]\nC = [[1, 0]]\nu_min = -1.0\nu_max = 1.0\n'
                    '[target]\nz = [0.0, 0.0]\nu = 0.5\nfeedback_indices = [0, 1]\n')
    r = CliRunner().invoke(app, ["certify", "observer", "--problem", str(toml), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["gain_kind"] == "input_affine" and out["verified"] and out["K"] is None
    assert set(out["input_affine"]) == {"K0", "K1", "P", "gamma"} and out["family"] is None
    assert out["family_reason"]
    r = CliRunner().invoke(app, ["certify", "observer", "--problem",
                                 str(ROOT / "tests" / "data" / "double_integrator.toml"), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["details"]["design"] == "uniform decay" and out["details"]["uniform_decay_rate"] >= 0.999
    r = CliRunner().invoke(app, ["certify", "local", "--problem", str(toml)])
    assert r.exit_code == 1 and "Traceback" not in r.output and "constant K" in " ".join(r.output.split())


def test_observer_section_shows_the_family_and_refuses_kofu_politely() -> None:
    from designkit.report.context import ReportContext
    from designkit.report.sections.observer_design import section

    d0 = drone(1.0)  # the drone's matrices under another name: the designed-observer report path
    p = Problem("drone-like", d0.system, d0.z_target, d0.u_target, d0.feedback_indices)
    d = design_observer(p)
    sec = section(ReportContext.designed(p, None, d, unavailable={"law": "no law (test)"}))
    assert sec.status == "ok", sec.message
    assert "Gain family" in sec.text and "γ(α) = γ₀ + 2α" in sec.text and "α_default" in sec.text
    assert sec.data["family_verification"]["verified"]
    assert set(sec.data["family"]) >= {"K0", "K1", "P", "gamma0", "alpha_default"}
    h = _hyperbolic()
    dh = design_observer(h)
    sec = section(ReportContext.designed(h, None, dh, unavailable={"law": "no law (test)"}))
    assert sec.status == "not applicable"
    assert "not used by the report's stages" in sec.message and "K(u) = K₀ + uK₁" in sec.text
