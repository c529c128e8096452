"""Time-optimal benchmark: exact arc flows, brute force vs OCP, structure, bounds, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designkit.feedback import brute_force_min_time, time_optimal
from designkit.feedback.time_optimal import arc_flow, control_structure, sequence_endpoint
from designkit.problems import drone


@pytest.mark.parametrize("c", [1.0, -2.0, 0.0, 0.7])
def test_arc_flow_is_the_flow_of_4(c):
    x0, y0, tau = 1.3, -0.4, 2.7
    sol = solve_ivp(lambda t, s: [c * s[1] + 1, -c * s[0]], (0, tau), [x0, y0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arc_flow(np.array(x0), np.array(y0), c, np.array(tau)), sol.y[:, -1],
                               atol=1e-9)


@pytest.mark.parametrize("x0", [(3.0, 5.0), (-4.0, -1.0)])
def test_brute_force_and_ocp_agree_and_the_control_is_bang_singular(x0):
    p = drone(1.0)
    bf = brute_force_min_time(p, x0, n_grid=20, n_fine=250)
    assert bf.ok
    # the found sequence reaches the target exactly (exact flows) and has ≤ 3 switchings
    np.testing.assert_allclose(sequence_endpoint(x0, bf.sequence, bf.durations), [0.0, -1.0], atol=1e-8)
    assert len(bf.sequence) <= 4 and set(bf.sequence) <= {1.0, -1.0, 0.0}
    assert math.isclose(sum(bf.durations), bf.T, rel_tol=1e-12)
    # lower bound: |ρ̇| ≤ 1 for ρ = ‖(x̃, ỹ)‖ and ρ = r at the target
    assert bf.T >= abs(math.hypot(*x0) - 1.0)
    oc = time_optimal(p, x0, n_intervals=50)
    assert oc.ok, oc.message
    assert abs(oc.T - bf.T) <= 3e-3 * bf.T
    st = control_structure(oc.u, 1.0)
    assert st["switchings"] <= 3 and st["fraction_other"] <= 0.15
    assert np.all(np.abs(oc.u) <= 1.0 + 1e-8)


def test_straight_approach_bounds_the_time_from_the_ray():
    # from (−d, −r) the straight arc u = 0 reaches the target in time d: the minimum is ≤ d
    p = drone(2.0)
    d = 3.0
    res = time_optimal(p, (-d, -0.5), n_intervals=30)
    assert res.ok and res.T <= d + 1e-6
    assert res.T >= math.hypot(d, 0.5) - 0.5


def test_bad_input():
    p = drone(1.0)
    with pytest.raises(ValueError, match="x0"):
        time_optimal(p, (math.nan, 0.0))
    with pytest.raises(ValueError, match="x0"):
        brute_force_min_time(p, (1.0,))
    with pytest.raises(ValueError, match="n_intervals"):
        time_optimal(p, (1.0, 1.0), n_intervals=2)
    with pytest.raises(ValueError, match="initial_guess"):
        time_optimal(p, (1.0, 1.0), initial_guess="magic")
