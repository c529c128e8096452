"""Adversarial search and empirical thresholds (designkit.analysis.adversarial), against mathematics.

* every parameter vector maps into B: W(Π(ẑ(0))) ≤ c_in, ‖ε(0)‖ ≤ ψ, z(0) on 𝒵 (s = t = 1 on ∂B);
* the decay rate λ(α) matches the exact values in /work/shared/notes (α = 3 → 1, 0.5 → 0.1008,
  30 → 0.0669), and its small-α slope is 1/5;
* the worst peak the search reports is reproduced by an independent scipy integration (DOP853,
  rtol 1e-10) of (7) written out from the matrices;
* for ψ = 5 the boundedness threshold is bracketed: at the failing α the worst state found
  really leaves D_{k+1} (scipy), at the certified α₀ the search finds no exit, and the certified
  α₀ is within 10× of the empirical threshold.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.analysis.adversarial import (
    error_decay_rate,
    random_params,
    search_worst,
    states_from_params,
    threshold,
)
from designkit.certificates.dissipation import dissipation_certificate
from designkit.certificates.feedback_field import XT, YT
from designkit.feedback import recommended_law
from designkit.problems import drone


@pytest.fixture(scope="module")
def loop():
    p = drone(1.0)
    return p, recommended_law(p)


@pytest.fixture(scope="module")
def dc1(loop):
    p, law = loop
    return dissipation_certificate(p, law, psi=1.0, level=25.0, outer_ratio=2.0)


@pytest.fixture(scope="module")
def dc5(loop, dc1):
    p, law = loop
    return dissipation_certificate(p, law, psi=5.0, lyapunov=dc1.lyapunov, level=25.0)


def _scipy_peak(p, law, dc, alpha, z, zh, T):
    A, B, C = p.system.A, p.system.B, p.system.C
    b = p.system.b.reshape(-1)
    K = (alpha * np.eye(3) + A.T) @ C.T

    def rhs(t, y):
        zz, zzh = y[:3], y[3:]
        u = float(law(np.array([zzh[1]]), np.array([zzh[2]]))[0])
        return np.concatenate([A @ zz + u * (B @ zz) + b,
                               A @ zzh + u * (B @ zzh) + b - (K @ (C @ (zzh - zz))).reshape(-1)])

    sol = solve_ivp(rhs, (0, T), np.concatenate([z, zh]), method="DOP853", rtol=1e-10, atol=1e-11,
                    dense_output=True)
    Y = sol.sol(np.linspace(0, T, 40_001))
    fW = sp.lambdify([XT, YT], dc.lyapunov.V, "numpy")
    with np.errstate(all="ignore"):
        w = fW(Y[4], Y[5])
    return float(np.nanmax(w)) / dc.levels[1]


def test_parameters_map_into_B(loop, dc1):
    p, _ = loop
    rng = np.random.default_rng(0)
    x = np.vstack([random_params(500, seed=2), rng.normal(scale=5.0, size=(500, 5))])
    z, zh = states_from_params(p, dc1.lyapunov, 1.0, x)
    fW = sp.lambdify([XT, YT], dc1.lyapunov.V, "numpy")
    c_in = dc1.levels[0]
    assert np.all(fW(zh[:, 1], zh[:, 2]) <= c_in * (1 + 1e-12))
    assert np.all(np.linalg.norm(zh - z, axis=1) <= 1.0 + 1e-12)
    assert np.allclose(z[:, 0], z[:, 1] ** 2 + z[:, 2] ** 2, rtol=0, atol=0)
    xb = random_params(50, seed=3, boundary_fraction=1.0)
    zb, zhb = states_from_params(p, dc1.lyapunov, 1.0, xb)
    assert np.allclose(np.linalg.norm(zhb - zb, axis=1), 1.0, rtol=1e-12)
    assert np.allclose(fW(zhb[:, 1], zhb[:, 2]), c_in, rtol=1e-9)
    with pytest.raises(ValueError, match="x must be"):
        states_from_params(p, dc1.lyapunov, 1.0, np.zeros((3, 4)))


def test_decay_rate_matches_the_exact_values(loop):
    p, _ = loop
    assert error_decay_rate(p, 3.0) == pytest.approx(1.0, abs=1e-6)
    assert error_decay_rate(p, 0.5) == pytest.approx(0.1008, abs=1e-4)
    assert error_decay_rate(p, 30.0) == pytest.approx(0.0669, abs=1e-4)
    assert error_decay_rate(p, 1e-4) / 1e-4 == pytest.approx(0.2, rel=1e-3)


def test_search_worst_peak_is_reproduced_by_scipy(loop, dc1):
    p, law = loop
    sw = search_worst(p, law, dc1, 0.05, objective="peak", samples=96, starts=3, generations=4,
                      population=6, seed=1)
    assert sw["worst_value"] >= sw["random_worst_value"]
    peak = _scipy_peak(p, law, dc1, 0.05, np.array(sw["worst_z0"]), np.array(sw["worst_zhat0"]),
                       sw["t_final"])
    # the simulator's monitor samples accepted steps only: never above the dense maximum
    assert sw["worst_value"] <= peak * (1 + 1e-6)
    assert sw["worst_value"] >= peak * (1 - 2e-3)


def test_boundedness_threshold_for_psi_5_is_a_real_exit_and_within_10x(loop, dc5):
    p, law = loop
    assert dc5.status == "ok"
    a0 = dc5.alpha_0
    th = threshold(p, law, dc5, "bounded", alpha_hi=a0, rel_tol=0.15,
                   search={"samples": 128, "starts": 4, "generations": 5, "population": 6})
    assert th["alpha"] is not None and th["alpha"] > 0, th["message"]
    lo = th["alpha_failing"]
    worst = th["worst_failing"]
    # the counter-example is real: an independent integration leaves D_{k+1}
    peak = _scipy_peak(p, law, dc5, lo, np.array(worst["worst_z0"]), np.array(worst["worst_zhat0"]),
                       worst["t_final"])
    assert peak > 1.0
    # at the certified α₀ the search finds nothing
    held = [t for t in th["tried"] if t[0] >= a0 * (1 - 1e-12)]
    assert held and all(ok for _, _, ok in held)
    assert a0 / th["alpha"] <= 10.0
