"""The oscillator and the switching design at its unobservable target (issue 15, part S).

What the tests state:

* the embedding of ẋ = J x + (0, 1) u, y = |x|²/2 in z = (x₁, x₂, y) is A = J ⊕ 0, B = e₃e₂',
  b_u = (0, 1, 0), C = e₃' (hand values), and the observability matrix of (C, A + uB) has
  determinant u² exactly (sympy), so the target u = 0 is unobservable;
* the gain L(u) = (0, u, α) makes sym(A + uB − L(u)C) = −α e₃₃ for every u, exactly, and a
  system where it cannot (an anti-damped oscillator) is refused with the reason;
* the hybrid simulator agrees with an independent scipy DOP853 (rtol 1e-10) phase-by-phase
  integration of the same hybrid system to 1e-6, on both engines;
* the phase schedule and the resets agree with a hand computation (K = 0: the stabilization phase
  is a free rotation with ε₃ decaying as e^{−αt});
* from the authors' state the per-cycle maxima of |x|² + |x̂|² decrease, and an upper power-law
  line fitted on cycles 100–500 bounds every cycle maximum of cycles 900–1000 (a prediction
  checked on data it was not fitted to);
* |ε| is non-increasing along the simulated loop, as the exact certificate says it must be;
* bad parameters are one-line ValueErrors naming the argument.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.observers.input_affine import InputAffineObserver
from designkit.problems import load_problem
from designkit.problems.oscillator import norm_output_problem, oscillator
from designkit.simulation.switching import SwitchingDesign, envelope_decay, simulate_switching

A2 = np.array([[0.0, 1.0], [-1.0, 0.0]])
B2 = np.array([0.0, 1.0])
R2 = math.sqrt(2.0) / 2.0


def test_embedding_matches_hand_values() -> None:
    s = oscillator().system
    np.testing.assert_array_equal(s.A, [[0, 1, 0], [-1, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(s.B, [[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(s.b_u, [0, 1, 0])
    np.testing.assert_array_equal(s.b, [0, 0, 0])
    np.testing.assert_array_equal(s.C, [[0, 0, 1]])
    z1, z2, z3 = s.symbols
    assert [sp.expand(r - (z1**2 + z2**2 - 2 * z3)) for r in s.relations] == [0]
    assert load_problem("oscillator").name == "oscillator"
    assert oscillator().u_target == 0.0 and np.all(oscillator().z_target == 0)


def test_observability_determinant_is_u_squared_exactly() -> None:
    s = oscillator().system
    u = sp.Symbol("u", real=True)
    M = sp.Matrix(s.A.astype(int)) + u * sp.Matrix(s.B.astype(int))
    C = sp.Matrix(s.C.astype(int))
    O = sp.Matrix.vstack(C, C * M, C * M * M)
    assert sp.expand(O.det() - u**2) == 0 or sp.expand(O.det() + u**2) == 0
    assert sp.expand(O.det() ** 2 - u**4) == 0


def test_dissipative_gain_is_exact_for_every_u() -> None:
    s = oscillator().system
    obs = InputAffineObserver.dissipative(s, alpha=1.0)
    np.testing.assert_array_equal(obs.at(0.7).ravel(), [0.0, 0.7, 1.0])  # L(u) = (0, u, α)
    d = obs.dissipativity()
    assert d.holds
    assert d.S1 == sp.zeros(3, 3)
    assert d.S0 == sp.diag(0, 0, -1)
    e3 = sp.Symbol("eps3", real=True)
    assert sp.expand(d.rate_form + e3**2) == 0
    # independently: ε'M(u)ε with symbolic u and ε, from the matrices themselves
    u = sp.Symbol("u", real=True)
    eps = sp.Matrix(sp.symbols("e1:4", real=True))
    M = (sp.Matrix(s.A.astype(int)) + u * sp.Matrix(s.B.astype(int))
         - (sp.Matrix([0, 0, 1]) + u * sp.Matrix([0, 1, 0])) * sp.Matrix(s.C.astype(int)))
    assert sp.expand((eps.T * M * eps)[0, 0] + eps[2] ** 2) == 0
    assert obs.dissipativity_claim().status == "PASS"


def test_anti_damped_oscillator_has_no_dissipative_gain_of_this_form() -> None:
    p = norm_output_problem([[0.0625, 1.0], [-1.0, 0.0625]], [0.0, 1.0], name="anti-damped")
    d = InputAffineObserver.dissipative(p.system).dissipativity()
    assert not d.holds
    assert any("not negative semidefinite" in r for r in d.reasons)
    assert InputAffineObserver.dissipative(p.system).dissipativity_claim().status == "FAIL"


def _reference(x0, xh0, n_cycles, T, K, alpha, t_grid):
    """At the times t_grid[k] of each phase k, scipy DOP853 (rtol 1e-10) of the hybrid system:
    plant (x, y) with the applied input, the observer (x̂, ẑ₃) with L(u) = (0, u, α), ẑ₃ reset
    to y at each observation phase."""
    s = np.concatenate([x0, [0.5 * x0 @ x0], xh0, [0.5 * x0 @ x0]])

    def f(t, s, obs):
        x, y, xh, zh3 = s[:2], s[2], s[3:5], s[5]
        u = math.sqrt(max(y, 0.0)) + math.sqrt(0.5 * (xh @ xh)) if obs else -(K @ xh)
        e3 = zh3 - y
        return np.concatenate([A2 @ x + B2 * u, [u * x[1]], A2 @ xh + B2 * u - B2 * u * e3,
                               [u * xh[1] - alpha * e3]])

    out = []
    for k in range(2 * n_cycles):
        obs = k % 2 == 0
        if obs:
            s[5] = s[2]
        sol = solve_ivp(f, (k * T, (k + 1) * T), s, method="DOP853", rtol=1e-10, atol=1e-12,
                        dense_output=True, args=(obs,))
        out.append(sol.sol(np.minimum(t_grid[k], (k + 1) * T)).T)
        s = sol.y[:, -1].copy()
    return np.concatenate(out)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_hybrid_simulator_matches_scipy_phase_by_phase(engine: str) -> None:
    d = SwitchingDesign.authors(oscillator())
    x0 = np.array([[1.0, 0.0], [0.3, -0.8]])
    xh0 = np.array([[R2, R2], [-0.5, 0.2]])
    n_cyc = 5 if engine == "compiled" else 2
    r = simulate_switching(d, x0, xh0, n_cyc, samples_per_phase=4, engine=engine)
    assert r.engine == engine
    for row in range(2):
        ref = _reference(x0[row], xh0[row], n_cyc, d.T, d.K, d.alpha, r.t[1:].reshape(2 * n_cyc, -1))
        got = np.concatenate([r.z[row, 1:], r.zhat[row, 1:]], axis=1)
        ref6 = ref[:, [0, 1, 2, 3, 4, 5]]
        assert np.max(np.abs(got - ref6)) < 1e-6


def test_phase_times_and_resets_against_a_hand_computation() -> None:
    """K = 0: the stabilization phase is ẋ = Jx, ẋ̂ = Jx̂, ε₃ = ε₃(T) e^{−α(t − T)} (hand solution).

    On the numpy engine: the phase schedule and the resets are the hybrid driver's, shared by both
    engines, and a K = 0 kernel would be compiled for this test alone (≈ 2 min of numba on a cold,
    loaded machine); both engines are compared with scipy phase by phase in
    ``test_hybrid_simulator_matches_scipy_phase_by_phase``.
    """
    alpha = 0.5
    d = SwitchingDesign(oscillator(), T=1.25, K=[0.0, 0.0], alpha=alpha)
    spp = 5
    r = simulate_switching(d, [[0.4, -0.9]], [[1.1, 0.3]], 3, samples_per_phase=spp, engine="numpy")
    assert r.engine == "numpy"
    assert r.phases == [(0.0, "observation"), (1.25, "stabilization"), (2.5, "observation"),
                        (3.75, "stabilization"), (5.0, "observation"), (6.25, "stabilization")]
    np.testing.assert_allclose(r.t[spp::spp], 1.25 * np.arange(1, 7), rtol=0, atol=1e-12)
    # the reset at t = 0: ẑ₃(0) = y(0) = |x(0)|²/2, x̂ as given
    np.testing.assert_allclose(r.zhat[0, 0], [1.1, 0.3, 0.5 * (0.16 + 0.81)], atol=1e-15)
    for k in (0, 1, 2):
        i0, i1 = (2 * k + 1) * spp, (2 * k + 2) * spp  # stabilization phase [(2k+1)T, (2k+2)T]
        x, xh, zh3, y = r.z[0, i0, :2], r.zhat[0, i0, :2], r.zhat[0, i0, 2], r.z[0, i0, 2]
        tau = r.t[i0:i1 + 1] - r.t[i0]
        c, s = np.cos(tau), np.sin(tau)
        rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # e^{Jτ}
        np.testing.assert_allclose(r.z[0, i0:i1 + 1, :2], rot @ x, atol=1e-8)
        np.testing.assert_allclose(r.zhat[0, i0:i1 + 1, :2], rot @ xh, atol=1e-8)
        np.testing.assert_allclose(r.z[0, i0:i1 + 1, 2], y, atol=1e-9)  # u = 0: y constant
        np.testing.assert_allclose(r.zhat[0, i0:i1 + 1, 2], y + (zh3 - y) * np.exp(-alpha * tau), atol=1e-8)
        assert abs(zh3 - y) > 1e-4  # the observation phase left an output error to reset
    # the resets at t = 2T and 4T: x̂ continuous, ẑ₃ := y(2kT), from the hand solution of the
    # stabilization phase before it (ε₃ had decayed by e^{−αT} but was not zero)
    for k in (1, 2):
        ia = 2 * k * spp  # the sample at t = 2kT: the end of the stabilization phase, before the reset
        np.testing.assert_allclose(r.zhat_reset[0, k, :2], r.zhat[0, ia, :2], rtol=0, atol=1e-13)
        np.testing.assert_allclose(r.zhat_reset[0, k, 2], r.z[0, ia, 2], rtol=0, atol=1e-13)
        assert abs(r.zhat[0, ia, 2] - r.z[0, ia, 2]) > 1e-5
    np.testing.assert_allclose(r.zhat_reset[0, 0], r.zhat[0, 0], rtol=0, atol=0)


def test_error_norm_is_non_increasing_along_the_loop() -> None:
    d = SwitchingDesign.authors(oscillator())
    rng = np.random.default_rng(3)
    x0 = rng.uniform(-0.7, 0.7, (16, 2))
    xh0 = rng.uniform(-0.7, 0.7, (16, 2))
    r = simulate_switching(d, x0, xh0, 20, samples_per_phase=8)
    e = r.eps_norm
    # between resets |ε| may not grow (a reset only removes the ε₃ part, so it cannot grow there either)
    assert np.all(np.diff(e, axis=1) <= 1e-9 * (1 + e[:, :-1]))


def test_convergence_from_the_authors_state() -> None:
    d = SwitchingDesign.authors(oscillator())
    r = simulate_switching(d, [[1.0, 0.0]], [[R2, R2]], 1000, samples_per_phase=16)
    assert r.status[0] == "horizon"
    assert r.max_abs_u < oscillator().u_max  # the saturation never acted
    f = envelope_decay(r, first=0.1, last=0.5)
    assert f.slope < 0 and f.power_exponent < -0.5
    # an upper power-law line c·t^p through the cycle maxima of cycles 100–500, shifted up to touch
    # the highest of them, bounds every cycle maximum of cycles 900–1000 (not fitted to them)
    lt, lv = np.log10(f.t_cycles), np.log10(f.v_max)
    fit = slice(100, 500)
    p, c = np.polyfit(lt[fit], lv[fit], 1)
    shift = np.max(lv[fit] - (c + p * lt[fit]))
    assert np.all(lv[900:] <= c + shift + p * lt[900:])
    # and that bound is below 1 % of V(0) = |x(0)|² + |x̂(0)|² = 2 at t = 2000 T
    assert 10 ** (c + shift + p * math.log10(f.t_cycles[-1])) < 0.01 * 2.0


@pytest.mark.parametrize("kwargs, match", [
    ({"T": 0.0}, "T must be a positive"),
    ({"T": -1.0}, "T must be a positive"),
    ({"T": float("nan")}, "T must be a positive"),
    ({"T": True}, "T must be a positive"),
    ({"K": [0.0, float("nan")]}, "K must be two finite"),
    ({"K": [1.0, 2.0, 3.0]}, "K must be two finite"),
    ({"alpha": 0.0}, "alpha must be a positive"),
    ({"alpha": float("nan")}, "alpha must be a positive"),
])
def test_bad_design_parameters_are_clear_errors(kwargs: dict, match: str) -> None:
    base = {"T": math.sqrt(2.0), "K": [0.0, 2.0], "alpha": 1.0}
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        SwitchingDesign(oscillator(), **base)


def test_bad_run_arguments_are_clear_errors() -> None:
    d = SwitchingDesign.authors(oscillator())
    with pytest.raises(ValueError, match="n_cycles"):
        simulate_switching(d, [[1, 0]], [[0, 1]], 0)
    with pytest.raises(ValueError, match="x0"):
        simulate_switching(d, [[1, float("nan")]], [[0, 1]], 1)
    with pytest.raises(ValueError, match="xhat0"):
        simulate_switching(d, [[1, 0]], [[0, 1, 2]], 1)
    with pytest.raises(ValueError, match="same number of rows"):
        simulate_switching(d, [[1, 0], [0, 1]], [[0, 1]], 1)
    with pytest.raises(ValueError, match="u_max"):
        oscillator(u_max=-1)


def test_cli_simulate_switching_json_phases_and_errors() -> None:
    import json

    from typer.testing import CliRunner

    from designkit.cli.main import app

    runner = CliRunner()
    res = runner.invoke(app, ["simulate", "--problem", "oscillator", "--observer", "switching",
                              "--t-final", "5", "--period", "1.25", "--k", "0,2", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["observer"]["T"] == 1.25 and out["observer"]["K"] == [0.0, 2.0]
    assert out["observer"]["observer"]["K1"] == [[0.0], [1.0], [0.0]]  # L(u) = (0, u, α)
    # ⌈5 / 2.5⌉ = 2 cycles: phases at 0, T, 2T, 3T alternating, starting with observation
    assert out["phases"] == [{"t": 0.0, "kind": "observation"}, {"t": 1.25, "kind": "stabilization"},
                             {"t": 2.5, "kind": "observation"}, {"t": 3.75, "kind": "stabilization"}]
    assert out["t_final"] == pytest.approx(5.0)
    # every printed key is documented in the command's "JSON keys:" paragraph
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
    import cligen

    cmd = next(c for c in cligen.cli_commands() if c.path == "designkit simulate")
    documented = {k for k, _ in cmd.json_keys}
    assert set(out) <= documented, sorted(set(out) - documented)
    assert {"phases", "n_cycles", "V_final", "max_abs_u"} <= {
        k for k, note in cmd.json_keys if note.startswith("only with") and "switching" in note}
    for bad in (["--period", "0"], ["--period", "nan"], ["--k", "1"], ["--alpha", "-1"]):
        r2 = runner.invoke(app, ["simulate", "--problem", "oscillator", "--observer", "switching", *bad])
        assert r2.exit_code == 2, (bad, r2.output)
    r3 = runner.invoke(app, ["simulate", "--problem", "drone", "--observer", "switching"])
    assert r3.exit_code == 2 and "norm output" in r3.output


def test_report_section_certified_and_observed_and_not_applicable() -> None:
    from types import SimpleNamespace

    from designkit.problems import drone
    from designkit.report.sections import switching as sec

    p = oscillator()
    res = sec.section(SimpleNamespace(problem=p, quick=True))
    assert res.status == "ok"
    ids = {c.id: c for c in res.claims}
    assert ids["observer_dissipative_every_u"].status == "PASS"
    assert ids["observer_dissipative_every_u"].margin == math.inf  # exact
    assert ids["switching_observed_authors_state"].statement.startswith("OBSERVED")
    assert "Theorem 2" in res.data["not_claimed"]
    assert set(res.figures) == {"plane", "error", "envelope"}
    # the drone: this section does not apply, and it replaces no stage of the drone's report
    d = drone()
    assert sec.section(SimpleNamespace(problem=d, quick=True)).status == "not applicable"
    assert all(sec.replaced_reason(d, k) == "" for k in sec.REPLACES)
    assert all(sec.replaced_reason(p, k).startswith("not applicable") for k in sec.REPLACES)
    assert sec.replaced_reason(p, "switching") == "" and sec.replaced_reason(p, "problem") == ""


@pytest.mark.parametrize("stem, A, B", [
    ("oscillator_fast", [[0.0, 2.0], [-2.0, 0.0]], [0.0, 1.0]),
    ("oscillator_tilted_input", [[0.0, 1.0], [-1.0, 0.0]], [1.0, 1.0]),
])
def test_problem_files_of_the_other_problems_are_the_derived_ones(stem: str, A, B) -> None:
    from pathlib import Path

    p = load_problem(str(Path(__file__).resolve().parents[1] / "examples" / f"{stem}.toml"))
    q = norm_output_problem(A, B)  # derived by embed_coordinates, not typed in
    for k in ("A", "B", "b", "b_u", "C"):
        np.testing.assert_array_equal(getattr(p.system, k), getattr(q.system, k))
    d = SwitchingDesign.authors(p)
    assert d.observer.dissipativity().holds
    Bv = np.array(B)
    assert d.T == pytest.approx(math.sqrt(2.0) / np.linalg.norm(Bv)) and np.allclose(d.K, 2 * Bv)


def test_the_design_applies_only_at_the_unobservable_target() -> None:
    from pathlib import Path

    from designkit.simulation.switching import is_norm_output_problem

    assert is_norm_output_problem(oscillator())
    # the same plant and output with the target x = (0.5, 0) at u* = 0.5: observable there
    p = load_problem(str(Path(__file__).resolve().parent / "data" / "oscillator_energy_model.toml"))
    assert p.reduced is not None and not is_norm_output_problem(p)
    assert not is_norm_output_problem(load_problem("rotor"))
