"""The Kalman-like observer (K1)–(K2), its identity (K3), the window Gramian (G1) and the switched design.

Each test states an identity, a bound or a comparison with an independent computation (scipy's
DOP853 at rtol 1e-10, Simpson quadrature, a closed-form Gramian by sympy).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from designkit.observers import KalmanLikeObserver
from designkit.observers.kalman import sym_to_vec, validate_spd, vec_to_sym
from designkit.observers.kalman_identity import kalman_identity
from designkit.observers.switched import SwitchedKalmanDesign, rotor_switched_design
from designkit.observers.window_gramian import WindowGramian, lambda_min, window_gramian_quadrature
from designkit.problems import drone, rotor
from designkit.simulation import simulate_batch
from designkit.simulation.kernel import kernel_source_for
from designkit.simulation.spec import build_spec
from designkit.simulation.switched import simulate_switched


@pytest.fixture(scope="module")
def ro():
    return rotor()


@pytest.fixture(scope="module")
def law(ro):
    return rotor_switched_design(ro).stabilizing_law()


# ---------------------------------------------------------------------------- the identity (K3)


@pytest.mark.parametrize("make", [rotor, drone])
def test_identity_K3_exact(make):
    """d/dt(ε'Sε) = −θ ε'Sε − |Cε|² cancels exactly (system's A + uB and a generic A(u))."""
    r = kalman_identity(make())
    assert r.holds
    assert all(e == 0 for e in r.residual)


def test_identity_K3_fails_for_a_wrong_riccati(ro):
    """The check can fail: with Ṡ missing C'C the same expansion leaves −|Cε|² ≠ 0 (a control)."""
    th = sp.Symbol("theta", positive=True)
    S11, S12, S22 = sp.symbols("S11 S12 S22", real=True)
    S = sp.Matrix([[S11, S12], [S12, S22]])
    e = sp.Matrix(sp.symbols("e1 e2", real=True))
    u = sp.Symbol("u", real=True)
    A = sp.Matrix(ro.system.A.astype(int)) + u * sp.Matrix(ro.system.B.astype(int))
    C = sp.Matrix(ro.system.C.astype(int))
    eps_dot = (A - S.inv() * C.T * C) * e
    S_dot_wrong = -th * S - A.T * S - S * A
    lhs = (eps_dot.T * S * e + e.T * S_dot_wrong * e + e.T * S * eps_dot)[0, 0]
    res = sp.cancel(sp.together(sp.expand(lhs + th * (e.T * S * e)[0, 0] + (e.T * C.T * C * e)[0, 0])))
    assert sp.expand(res + e[1] ** 2) == 0  # exactly −|Cε|² left over (d/dt(ε'Sε) = −θε'Sε − 2|Cε|²)


# ---------------------------------------------------------------------------- the compiled kernel


def _scipy_kalman(ro, z0, zh0, theta, S0, T, te):
    A, B, C, bu = ro.system.A, ro.system.B, ro.system.C, ro.system.b_u
    um = ro.system.u_max

    def f(t, y):
        z, zh, S = y[:2], y[2:4], y[4:8].reshape(2, 2)
        u = min(max(-zh[0], -um), um)
        Au = A + u * B
        return np.concatenate([Au @ z + u * bu, Au @ zh + u * bu - np.linalg.solve(S, C.T @ (C @ (zh - z))),
                               (-theta * S - Au.T @ S - S @ Au + C.T @ C).ravel()])

    y0 = np.concatenate([z0, zh0, np.asarray(S0, float).ravel()])
    return solve_ivp(f, (0, T), y0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=te)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_kernel_kalman_against_dop853(ro, law, engine):
    """The simulator's (K1)–(K2) trajectories equal scipy's DOP853 (rtol 1e-10) to 1e-6."""
    S0 = np.array([[2.0, 0.3], [0.3, 1.0]])
    obs = KalmanLikeObserver(ro.system, theta=0.7, S0=S0)
    te = np.linspace(0.0, 15.0, 151)
    z0, zh0 = np.array([-3.0, 1.0]), np.array([-4.0, 2.5])
    r = simulate_batch(ro, law, None, [z0], [zh0], 15.0, observer=obs, t_eval=te, stop_on_target=False,
                       engine=engine, atol=1e-10)
    sol = _scipy_kalman(ro, z0, zh0, 0.7, S0, 15.0, te)
    assert np.max(np.abs(r.samples_z[0] - sol.y[:2].T)) < 1e-6
    assert np.max(np.abs(r.samples_zhat[0] - sol.y[2:4].T)) < 1e-6
    assert np.max(np.abs(r.samples_S[0].reshape(-1, 4) - sol.y[4:8].T)) < 1e-6
    # along the trajectory, (K3) gives V(t) ≤ V(0) e^{−θt} for V = ε'Sε (a bound, sampled)
    eps = r.samples_zhat[0] - r.samples_z[0]
    V = np.einsum("ti,tij,tj->t", eps, r.samples_S[0], eps)
    assert np.all(V <= V[0] * np.exp(-0.7 * te) * (1 + 1e-6) + 1e-12)
    # S stays positive definite along the run
    assert np.min(np.linalg.eigvalsh(r.samples_S[0])) > 0


def test_constant_gain_kernel_has_no_kalman_code(ro, law):
    """A constant-gain loop's generated source carries none of the Kalman-like branch."""
    src = kernel_source_for(build_spec(ro, law, "coupled", K=[[0.0], [2.0]]), None, "dopri5")
    assert "thk" not in src and "ic0" not in src and "k0_0_0 = kp[0]" in src
    spec = build_spec(ro, law, "coupled", observer=KalmanLikeObserver(ro.system))
    assert spec.ns == 2 * 2 + 3 + 1 and "thk = kp[0]" in kernel_source_for(spec, None, "dopri5")


# ---------------------------------------------------------------------------- the monitor (G1)


def _design(ro, **kw):
    base = dict(gain=(1.0, 0.0), monitor=WindowGramian(1.0, 10.0), t_obs=2.0, t_stab=3.0, g_min=5e-4)
    base.update(kw)
    return SwitchedKalmanDesign(ro, KalmanLikeObserver(ro.system, 1.0, 1.0), **base)


def test_switched_fixed_phases_against_dop853_and_quadrature(ro):
    """On [0, 5] (observation u = 0 on [0, 2], then u = sat(−x̂₁) for t_stab = 3) the RK4 integrator
    matches scipy's DOP853 (rtol 1e-10) integrated phase by phase, and its monitor G(5) by (G3)
    matches Simpson quadrature of (G1) along scipy's dense solution."""
    d = _design(ro, g_min=0.0)
    z0, zh0 = np.array([-10.0, 0.0]), np.array([-15.0, 5.0])
    r = simulate_switched(d, z0, zh0, 5.0, sample_every=10)
    A, B, C, bu = ro.system.A, ro.system.B, ro.system.C, ro.system.b_u

    def field(uf):
        def f(t, y):
            z, zh, S = y[:2], y[2:4], y[4:8].reshape(2, 2)
            u = uf(zh)
            Au = A + u * B
            corr = np.linalg.solve(S, C.T @ (C @ (zh - z)))
            return np.concatenate([Au @ z + u * bu, Au @ zh + u * bu - corr,
                                   (-S - Au.T @ S - S @ Au + C.T @ C).ravel()])
        return f

    lam = lambda zh: min(max(-zh[0], -2.0), 2.0)  # noqa: E731
    s1 = solve_ivp(field(lambda zh: 0.0), (0, 2), np.concatenate([z0, zh0, np.eye(2).ravel()]),
                   method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
    s2 = solve_ivp(field(lam), (2, 5), s1.y[:, -1], method="DOP853", rtol=1e-10, atol=1e-12,
                   dense_output=True)
    yf = s2.y[:, -1]
    assert np.max(np.abs(r.final_z[0] - yf[:2])) < 1e-6
    assert np.max(np.abs(r.final_zhat[0] - yf[2:4])) < 1e-6
    assert r.phases[0] == [(0.0, "observation"), (2.0, "stabilization")]

    def A_of_t(t):
        return A if t < 2.0 else A + lam(s2.sol(t)[2:4]) * B

    G5 = window_gramian_quadrature(A_of_t, C, 5.0, 1.0, 10.0, n_nodes=2001)
    G2 = window_gramian_quadrature(lambda t: A, C, 2.0, 1.0, 10.0, n_nodes=2001)
    sm = r.samples
    j2 = int(np.argmin(np.abs(sm["t"] - 2.0)))
    j5 = int(np.argmin(np.abs(sm["t"] - 5.0)))
    assert sm["lambda_G"][0, j2] == pytest.approx(lambda_min(G2), rel=1e-5)
    assert sm["lambda_G"][0, j5] == pytest.approx(lambda_min(G5), rel=1e-3, abs=1e-9)


def test_switching_times_against_closed_form_gramian(ro):
    """A hand-computed case: u = 0 in observation (A = J), u ≡ −1 in stabilization (A(u) = 0, the pair
    (C, 0) unobservable), so for t ∈ [t_obs, t_obs + ΔT]

        G(t) = ∫_{t−ΔT}^{t_obs} e^{−γ(t−s)} R(s−t_obs)' C'C R(s−t_obs) ds + C'C (1 − e^{−γ(t−t_obs)})/γ,

    R(τ) = e^{Jτ} (closed form by sympy).  The switch back to observation happens at the first grid time
    ≥ t*, λ_min(G(t*)) = g_min; then the cycle repeats with the same times shifted by t_obs + (t* − t_obs)."""
    t_obs, t_stab, dT, gam, g_min = 2.0, 0.1, 1.0, 10.0, 3e-4
    d = _design(ro, gain=(0.0, 0.0), u_offset=-1.0, t_obs=t_obs, t_stab=t_stab, g_min=g_min,
                monitor=WindowGramian(dT, gam), bounded=True)
    s, t = sp.symbols("s t", real=True)
    tau = s - t_obs
    Rm = sp.Matrix([[sp.cos(tau), sp.sin(tau)], [-sp.sin(tau), sp.cos(tau)]])  # e^{Jτ}, J = [[0,1],[-1,0]]
    assert sp.simplify(Rm.diff(s) - sp.Matrix(ro.system.A.astype(int)) * Rm) == sp.zeros(2, 2)
    Cm = sp.Matrix([[0, 1]])
    integrand = (sp.exp(-gam * (t - s)) * (Cm * Rm).T * (Cm * Rm)).applyfunc(sp.expand)
    G_obs = integrand.applyfunc(lambda e: sp.integrate(e, (s, t - dT, t_obs)))
    G = G_obs + Cm.T * Cm * (1 - sp.exp(-gam * (t - t_obs))) / gam
    Gf = sp.lambdify(t, G, "numpy")

    def lmin(tt: float) -> float:
        return float(np.linalg.eigvalsh(np.array(Gf(tt), float))[0])

    assert lmin(t_obs + t_stab) > g_min > lmin(t_obs + dT - 1e-9)
    t_star = brentq(lambda tt: lmin(tt) - g_min, t_obs + t_stab, t_obs + dT - 1e-9, xtol=1e-12)
    r = simulate_switched(d, [1.0, 0.0], [1.0, 0.0], 12.0, steps_per_window=1000)
    h = r.h
    ph = r.phases[0]
    assert ph[0] == (0.0, "observation") and ph[1][1] == "stabilization"
    assert ph[1][0] == pytest.approx(t_obs, abs=1e-12)
    t_sw = ph[2][0]
    assert ph[2][1] == "observation"
    assert t_star - 1e-9 <= t_sw <= t_star + h + 1e-9
    # the next cycle: observation for t_obs, then the same crossing delay after its stabilization start
    assert ph[3] == (pytest.approx(t_sw + t_obs, abs=1e-9), "stabilization")
    assert ph[4][0] - ph[3][0] == pytest.approx(t_sw - t_obs, abs=h + 1e-9)


def test_window_gramian_constant_input_closed_form():
    """For A = J (u = 0) the full-window Gramian is ∫₀^ΔT e^{−γτ} R(−τ)'C'CR(−τ) dτ: quadrature against
    the closed form G = ½[(1 − e^{−γΔT})/γ] I + oscillating terms, here checked entrywise by sympy."""
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    C = np.array([[0.0, 1.0]])
    Gq = window_gramian_quadrature(lambda t: J, C, 3.0, 1.0, 10.0)
    tau = sp.Symbol("tau", real=True)
    R = sp.Matrix([[sp.cos(tau), -sp.sin(tau)], [sp.sin(tau), sp.cos(tau)]])  # e^{−Jτ}
    Cs = sp.Matrix([[0, 1]])
    Ge = (sp.exp(-10 * tau) * (Cs * R).T * (Cs * R)).applyfunc(lambda e: sp.integrate(e, (tau, 0, 1)))
    assert np.max(np.abs(Gq - np.array(Ge.evalf(), float))) < 1e-10


# ---------------------------------------------------------------------------- the rotor's switched design


@pytest.mark.parametrize("bounded", [False, True])
def test_rotor_switched_converges_from_authors_state(ro, bounded):
    """The authors' example (θ = 1, S(0) = I, ΔT = 1, γ = 10, t_obs = 2, t_stab = 3, g_min = 5e-4) from
    x(0) = (−10, 0), x̂(0) = (−15, 5): |x(50)| and |ε(50)| small, S ≻ 0 throughout, phases alternate."""
    d = rotor_switched_design(ro, bounded=bounded)
    r = simulate_switched(d, [-10.0, 0.0], [-15.0, 5.0], 50.0)
    assert r.status[0] == "converged"
    assert np.linalg.norm(r.final_z[0]) < 1e-3
    assert np.linalg.norm(r.final_zhat[0] - r.final_z[0]) < 1e-6
    assert r.min_lambda_S[0] > 0
    kinds = [k for _, k in r.phases[0]]
    assert kinds[:2] == ["observation", "stabilization"]
    assert all(a != b for a, b in zip(kinds, kinds[1:], strict=False))


def test_rotor_switched_random_states(ro):
    """40 random states in the box |x_i| ≤ 10, |x̂_i − x_i| ≤ 5 converge by t = 50 (bounded input)."""
    rng = np.random.default_rng(15)
    z0 = rng.uniform(-10, 10, (40, 2))
    zh0 = z0 + rng.uniform(-5, 5, (40, 2))
    r = simulate_switched(rotor_switched_design(ro, bounded=True), z0, zh0, 50.0)
    assert np.all(r.converged), r.status
    assert np.all(r.min_lambda_S > 0)


# ---------------------------------------------------------------------------- bad parameters


@pytest.mark.parametrize("theta", [0.0, -1.0, math.nan, math.inf, "1", True])
def test_bad_theta(ro, theta):
    with pytest.raises(ValueError, match="theta"):
        KalmanLikeObserver(ro.system, theta=theta)


@pytest.mark.parametrize("S0", [[[1.0, 0.0], [0.0, -1.0]], [[1.0, 2.0], [0.0, 1.0]],
                                [[1.0, math.nan], [math.nan, 1]], np.eye(3), -1.0, "I"])
def test_bad_S0(ro, S0):
    with pytest.raises(ValueError, match="S0"):
        KalmanLikeObserver(ro.system, theta=1.0, S0=S0)


@pytest.mark.parametrize("kw,name", [({"t_obs": 0.0}, "t_obs"), ({"t_stab": math.nan}, "t_stab"),
                                     ({"g_min": -1.0}, "g_min"), ({"gain": (1.0,)}, "gain"),
                                     ({"u_obs": 5.0}, "u_obs")])
def test_bad_switching_parameters(ro, kw, name):
    with pytest.raises(ValueError, match=name):
        _design(ro, **kw)


@pytest.mark.parametrize("kw,name", [({"window": 0.0}, "window"), ({"gamma": -1.0}, "gamma"),
                                     ({"window": math.nan}, "window")])
def test_bad_monitor(kw, name):
    with pytest.raises(ValueError, match=name):
        WindowGramian(**kw)


def test_sym_roundtrip_and_spd():
    S = np.array([[2.0, 0.5, 0.1], [0.5, 1.0, 0.2], [0.1, 0.2, 3.0]])
    assert np.array_equal(vec_to_sym(sym_to_vec(S), 3), S)
    assert validate_spd(2.0, 2).tolist() == [[2.0, 0.0], [0.0, 2.0]]


def test_kalman_observer_rejects_gain_questions(ro, law):
    spec = build_spec(ro, law, "coupled", observer=KalmanLikeObserver(ro.system))
    with pytest.raises(ValueError, match="Kalman"):
        spec.gain(1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = simulate_batch(ro, law, None, [[-1.0, 0.0]], [[-1.5, 0.5]], 1.0,
                           observer=KalmanLikeObserver(ro.system), engine="numpy")
    assert r.final_S is not None and np.isnan(r.alpha[0])


# ---------------------------------------------------------------------------- the CLI


def _cli(args):
    from typer.testing import CliRunner

    from designkit.cli.main import app

    return CliRunner().invoke(app, ["simulate", *args])


def test_cli_switched_kalman_json_keys_and_phases():
    """--observer switched-kalman on the rotor: the documented keys, the phases as in the API."""
    import json

    r = _cli(["--problem", "rotor", "--observer", "switched-kalman", "--z0", "-10", "0", "--zhat0", "-15",
              "5", "--t-final", "12", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert {"status", "t_final", "final_z", "final_zhat", "max_eps", "time_to_target", "n_sign_changes",
            "method", "n_accepted", "alpha", "law", "problem", "observer", "phases", "min_lambda_S",
            "min_lambda_G"} == set(d)
    assert d["observer"]["kind"] == "switched-kalman" and d["observer"]["t_obs"] == 2.0
    assert [p["t"] for p in d["phases"]][:3] == [0.0, 2.0, 5.0]
    assert [p["kind"] for p in d["phases"]][:2] == ["observation", "stabilization"]


def test_cli_kalman_json_and_bad_options():
    import json

    r = _cli(["--problem", "rotor", "--observer", "kalman", "--theta", "0.5", "--z0", "-1", "0", "--zhat0",
              "-1.5", "0.5", "--t-final", "5", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["observer"] == {"kind": "kalman", "name": "Kalman-like", "theta": 0.5,
                             "S0": [[1.0, 0.0], [0.0, 1.0]]}
    assert d["min_lambda_S"] > 0
    for bad, name in ((["--theta", "0"], "--theta"), (["--s0-scale", "-1"], "--s0-scale"),
                      (["--theta", "nan"], "--theta"), (["--observer", "nope"], "--observer")):
        args = ["--problem", "rotor", "--observer", "kalman", "--z0", "-1", "0", "--zhat0", "-1.5", "0.5",
                *bad]
        r = _cli(args)
        assert r.exit_code == 2 and name in r.output, r.output
    r = _cli(["--problem", "rotor", "--observer", "switched-kalman", "--g-min", "-1", "--z0", "1", "0",
              "--zhat0", "1", "0"])
    assert r.exit_code == 2 and "--g-min" in r.output


# ---------------------------------------------------------------------------- the report section


def test_report_section_rotor_quick(ro):
    """The 'kalman_comparison' section on the rotor (quick): (K3) certified, the switched design
    converges on all 40 draws, the rows name their observers; JSON-ready data."""
    import json

    from designkit.observers import ConstantGainObserver
    from designkit.report.context import ReportContext
    from designkit.report.sections.kalman_comparison import section

    law = rotor_switched_design(ro).stabilizing_law()
    obs = ConstantGainObserver.fixed(ro.system, [[0.0], [2.0]])
    sec = section(ReportContext(ro, law, obs, 1.0, quick=True))
    assert sec.status == "ok", sec.message
    assert sec.data["identity_K3"]["holds"] is True
    rows = {rw["observer"]: rw for rw in sec.data["rows"]}
    assert rows["switched Kalman-like"]["converged"] == rows["switched Kalman-like"]["n"] == 40
    assert sec.claims == []
    json.dumps(sec.data)


def test_closed_loop_with_a_kalman_observer(ro, law):
    """A ClosedLoop carries a Kalman-like observer to the simulator; it has no constant gain."""
    from designkit.observers import ClosedLoop
    from designkit.simulation import simulate_loop

    obs = KalmanLikeObserver(ro.system, theta=1.0)
    loop = ClosedLoop(ro, law, obs, 1.0)
    with pytest.raises(TypeError, match="kalman"):
        _ = loop.K
    a = simulate_loop(loop, [[-1.0, 0.0]], [[-1.5, 0.5]], 10.0, engine="numpy", stop_on_target=False)
    b = simulate_batch(ro, law, None, [[-1.0, 0.0]], [[-1.5, 0.5]], 10.0, observer=obs, engine="numpy",
                       stop_on_target=False)
    assert np.array_equal(a.final_z, b.final_z) and np.array_equal(a.final_S, b.final_S)
