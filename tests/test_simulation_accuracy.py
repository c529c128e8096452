"""Accuracy of the simulator against scipy's DOP853 at rtol = atol = 1e-12 (issue 4).

The reference right-hand side is written here from the paper's equations, independently of
designkit: (7) with A, B, b, C of (5), K' = (α, 2, 0), and the C∞ law of [18] in closed form
u(x̄) = a + (u_max − a) / (1 + exp(1/(x̄ + ε) + 1/x̄)) on −ε < x̄ < 0 (u_max on x̄ ≥ 0, a on
x̄ ≤ −ε), a = 0.1, ε = 2, u_max = 1.  Horizon 100, the paper's initial state and 21 random ones
(z from (x̃, ỹ) uniform in [−10, 10]², ẑ = z + N(0, 3²), seeded), default tolerances: max abs
final-state error ≤ 1e-6.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designkit.feedback import maillot_law
from designkit.problems import drone
from designkit.simulation import simulate, simulate_batch

UM, A_LAW, EPS_LAW = 1.0, 0.1, 2.0


def u_paper(xb: float) -> float:
    if xb >= 0.0:
        return UM
    if xb <= -EPS_LAW:
        return A_LAW
    g = 1.0 / (xb + EPS_LAW) + 1.0 / xb
    if g > 700.0:
        return A_LAW
    return A_LAW + (UM - A_LAW) / (1.0 + math.exp(g))


def f_coupled(t: float, Y: np.ndarray, alpha: float, bias: float = 0.0) -> list[float]:
    """(7): ż = Az + uBz + b, dẑ/dt = Aẑ + uBẑ + b − K(Cẑ − Cz − β), θ̇ = u, K' = (α, 2, 0)."""
    z1, z2, z3, w1, w2, w3, _th = Y
    u = u_paper(w2)
    q = w1 - z1 - bias
    return [2 * z2, 1 + u * z3, -u * z2, 2 * w2 - alpha * q, 1 + u * w3 - 2 * q, -u * w2, u]


def reference(z0: np.ndarray, zh0: np.ndarray, alpha: float, T: float, t_eval=None, bias: float = 0.0):
    sol = solve_ivp(f_coupled, (0.0, T), np.concatenate([z0, zh0, [0.0]]), method="DOP853", rtol=1e-12,
                    atol=1e-12, args=(alpha, bias), t_eval=t_eval)
    assert sol.success
    return sol


def paper_z0() -> np.ndarray:
    x, y, th = 3.0, 5.0, math.pi / 4
    xt, yt = math.cos(th) * x + math.sin(th) * y, -math.sin(th) * x + math.cos(th) * y
    return np.array([xt * xt + yt * yt, xt, yt])


def random_states(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    w = rng.uniform(-10, 10, (n, 2))
    z0 = np.column_stack([w[:, 0] ** 2 + w[:, 1] ** 2, w[:, 0], w[:, 1]])
    return z0, z0 + rng.normal(0.0, 3.0, z0.shape)


@functools.cache
def final_references(alpha: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's state and 7 random ones, and their DOP853 (1e-12) states at T = 100."""
    zr, zhr = random_states(seed, 7)
    z0 = np.vstack([paper_z0(), zr])
    zh0 = np.vstack([[-7.0, 5.0, 4.0], zhr])
    ref = np.array([reference(z0[k], zh0[k], alpha, 100.0).y[:, -1] for k in range(len(z0))])
    return z0, zh0, ref


# every α with both pairs at the default tolerances: "auto" takes DOP853 for α = 0.5 and 3 and
# DOPRI5 for α = 30 (test_simulation.py), and either must meet the contract wherever it is asked for
@pytest.mark.parametrize("method", ["dop853", "dopri5"])
@pytest.mark.parametrize("alpha,seed", [(0.5, 11), (3.0, 12), (30.0, 13)])
def test_final_state_matches_dop853(alpha: float, seed: int, method: str) -> None:
    P = drone(1.0)
    law = maillot_law(P)
    z0, zh0, ref = final_references(alpha, seed)
    res = simulate_batch(P, law, alpha, z0, zh0, 100.0, stop_on_target=False, method=method)
    assert res.engine == "compiled" and res.options["method"] == method
    assert np.all(res.t_end == 100.0)
    got = np.hstack([res.final_z, res.final_zhat, res.final_theta[:, None]])
    err = np.max(np.abs(got[:, :6] - ref[:, :6]), axis=1)
    assert err.max() <= 1e-6, f"worst final-state error {err.max():.3g} at row {err.argmax()}"
    # θ = ∫u dt is integrated alongside (not error-controlled): it must be as accurate for x, y
    assert np.max(np.abs(got[:, 6] - ref[:, 6])) <= 1e-5
    # the numpy path (laws without kernels) meets the same contract on a subset
    resn = simulate_batch(P, law, alpha, z0[:3], zh0[:3], 100.0, stop_on_target=False, engine="numpy",
                          method=method)
    errn = np.max(np.abs(np.hstack([resn.final_z, resn.final_zhat]) - ref[:3, :6]))
    assert errn <= 1e-6


def test_dense_output_and_original_frame_against_model_1() -> None:
    """Samples on a grid vs DOP853's dense output, and (x, y, θ) vs integrating model (1) itself."""
    P = drone(1.0)
    law = maillot_law(P)
    T = 20.0
    grid = np.linspace(0.0, T, 41)
    tr = simulate(P, law, 3.0, x0=(3.0, 5.0, math.pi / 4), zhat0=(-7.0, 5.0, 4.0), t_final=T, t_eval=grid)
    ref = reference(paper_z0(), np.array([-7.0, 5.0, 4.0]), 3.0, T, t_eval=grid)
    assert tr.method == "dopri5"  # "auto" with samples (engine.choose_method)
    assert np.max(np.abs(tr.z - ref.y[:3].T)) <= 1e-6
    assert np.max(np.abs(tr.zhat - ref.y[3:6].T)) <= 1e-6
    # DOP853's 7th-order extension on its ≈ 3× longer steps: within 1e-5 (scipy's own DOP853 dense
    # output is off by 2e-6 on this trajectory at the same tolerance), its step points far better
    t8 = simulate(P, law, 3.0, x0=(3.0, 5.0, math.pi / 4), zhat0=(-7.0, 5.0, 4.0), t_final=T, t_eval=grid,
                  method="dop853")
    assert t8.method == "dop853" and t8.n_accepted < tr.n_accepted / 2
    assert np.max(np.abs(np.hstack([t8.z, t8.zhat]) - ref.y[:6].T)) <= 1e-5
    assert np.max(np.abs(np.hstack([t8.z, t8.zhat])[-1] - ref.y[:6, -1])) <= 1e-7  # t = T is a step end

    # model (1) in the original frame with the observer fed by ρ² = x² + y²
    def f1(t, Y):
        x, y, th, w1, w2, w3 = Y
        u = u_paper(w2)
        q = w1 - (x * x + y * y)
        return [math.cos(th), math.sin(th), u, 2 * w2 - 3.0 * q, 1 + u * w3 - 2 * q, -u * w2]

    s1 = solve_ivp(f1, (0, T), [3.0, 5.0, math.pi / 4, -7.0, 5.0, 4.0], method="DOP853", rtol=1e-12,
                   atol=1e-12, t_eval=grid)
    assert np.max(np.abs(tr.x - s1.y[0])) <= 1e-6
    assert np.max(np.abs(tr.y - s1.y[1])) <= 1e-6
    assert np.max(np.abs(tr.theta - s1.y[2])) <= 1e-6
    # the output of (5) is ρ² of (1)
    assert np.max(np.abs(tr.s[:, 0] - (tr.x**2 + tr.y**2))) <= 1e-9 * np.max(tr.s)


def test_constant_bias_matches_reference() -> None:
    """s = Cz + β enters the observer as −K(Cẑ − Cz − β)."""
    P = drone(1.0)
    law = maillot_law(P)
    z0, zh0 = random_states(5, 3)
    res = simulate_batch(P, law, 3.0, z0, zh0, 10.0, bias=0.3, stop_on_target=False)
    ref = np.array([reference(z0[k], zh0[k], 3.0, 10.0, bias=0.3).y[:6, -1] for k in range(3)])
    assert np.max(np.abs(np.hstack([res.final_z, res.final_zhat]) - ref)) <= 1e-6
