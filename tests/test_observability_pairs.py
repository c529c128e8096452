"""Figure-1 pairs against closed-form trajectories and an independent DOP853 integration."""

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.observability import figure1_pairs, simulate_pair, symmetry_inputs
from designkit.observability.pairs import frame_reflection_map, rotation_map
from designkit.problems import drone

X0 = (3.0, 5.0, np.pi / 4)


def _model1(t, s, u):  # the paper's (1), typed by hand
    return [np.cos(s[2]), np.sin(s[2]), u(t)]


def _reference(x0, u, t):
    sol = solve_ivp(_model1, (0, t[-1]), x0, args=(u,), method="DOP853", t_eval=t,
                    rtol=1e-12, atol=1e-12)
    return sol.y.T


@pytest.fixture(scope="module")
def pairs():
    prob = drone(1.0)
    return figure1_pairs(prob.original, prob.reduced, x0=X0, n_samples=201)


def test_rotation_pair_same_output_distinct_states(pairs):
    rot = pairs[0]
    assert rot.symmetry.all_inputs and rot.symmetry.output_invariant
    t = rot.simulation.t
    phi = 2 * np.pi / 3
    c, s = np.cos(phi), np.sin(phi)
    np.testing.assert_allclose(rot.x0_b, [c * 3 - s * 5, s * 3 + c * 5, np.pi / 4 + phi], atol=1e-14)
    ref_a = _reference(rot.x0_a, lambda t: 0.8 * np.sin(t), t)
    ref_b = _reference(rot.x0_b, lambda t: 0.8 * np.sin(t), t)
    np.testing.assert_allclose(rot.simulation.states_a, ref_a, atol=1e-8)
    rho_a = ref_a[:, 0] ** 2 + ref_a[:, 1] ** 2
    rho_b = ref_b[:, 0] ** 2 + ref_b[:, 1] ** 2
    assert np.max(np.abs(rho_a - rho_b)) <= 1e-9 * np.max(rho_a)
    assert rot.simulation.relative_output_difference <= 1e-9
    # the positions stay rotated by φ: ‖p_a − p_b‖ = 2 sin(φ/2) ρ, headings differ by φ
    dist = np.sqrt((2 * np.sin(phi / 2)) ** 2 * rho_a + phi**2)
    np.testing.assert_allclose(rot.simulation.min_state_distance, dist.min(), rtol=1e-8)
    assert rot.indistinguishable


def test_straight_reflection_pair_matches_closed_form(pairs):
    refl = pairs[1]
    t = refl.simulation.t
    th = np.pi / 4
    for x0, states in ((refl.x0_a, refl.simulation.states_a), (refl.x0_b, refl.simulation.states_b)):
        exact = np.column_stack([x0[0] + t * np.cos(th), x0[1] + t * np.sin(th), np.full_like(t, th)])
        np.testing.assert_allclose(states, exact, atol=1e-10)
    # mirror across the heading line: (3, 5) ↦ (5, 3) for θ = π/4; both lines at distance
    # |x sinθ − y cosθ| = √2 from the origin, so ρ²(t) agree exactly
    np.testing.assert_allclose(refl.x0_b, [5.0, 3.0, th], atol=1e-14)
    assert refl.simulation.max_output_difference <= 1e-9
    np.testing.assert_allclose(refl.simulation.min_state_distance, 2 * np.sqrt(2), rtol=1e-10)
    assert refl.symmetry.inputs == (0,)


def test_frame_reflection_only_for_straight_flight(pairs):
    prob = drone(1.0)
    red = prob.reduced
    refl4 = pairs[2]
    assert refl4.indistinguishable and refl4.symmetry.inputs == (0,)
    # ỹ = −x sinθ + y cosθ = √2 at x0; the pair is (x̃, ±√2)
    np.testing.assert_allclose(np.abs(refl4.x0_a[1]), np.sqrt(2), rtol=1e-14)
    # under a turning input the reflected state is distinguishable
    turning = simulate_pair(red, refl4.x0_a, refl4.x0_b, 0.5, 10.0, n_samples=201)
    # closed form for constant u = c: (x̃, ỹ) rotates about (0, −1/c); ρ² = |w(t)|² differs
    assert turning.max_output_difference > 1e-2


def test_symmetry_check_rejects_a_non_symmetry():
    prob = drone(1.0)
    x, y, th = prob.original.states
    # a translation changes ρ²: not an output symmetry
    chk = symmetry_inputs(prob.original, [x + 1, y, th])
    assert not chk.output_invariant and chk.all_inputs
    chk = symmetry_inputs(prob.original, rotation_map(prob.original.states, sp.Symbol("phi")))
    assert chk.all_inputs and chk.output_invariant
    chk = symmetry_inputs(prob.reduced, frame_reflection_map(prob.reduced.states))
    assert chk.inputs == (0,)


def test_pair_bad_input():
    prob = drone(1.0)
    with pytest.raises(ValueError, match="x0_a must have 3 entries"):
        simulate_pair(prob.original, (1.0, 2.0), (1.0, 2.0, 3.0), 0.0, 1.0)
    with pytest.raises(ValueError, match="t_final"):
        simulate_pair(prob.original, X0, X0, 0.0, -1.0)
    with pytest.raises(ValueError, match="x0 must not be at the origin"):
        figure1_pairs(prob.original, x0=(0.0, 0.0, 1.0))
