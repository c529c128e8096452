"""The system class ż = A z + u (B z + b_u) + b: the input vector b_u at every stage.

* ``embed`` produces b_u (the double integrator ẍ = u: z = (x, ẋ), b_u = (0, 1)), and
  ``embed_coordinates`` derives the matrices of given coordinates (Brivadis's oscillator
  ẋ = J x + (0, 1) u, y = |x|²/2 with z = (x₁, x₂, y)); both are re-checked here by an independent
  sympy differentiation, not by the embedding's own residuals;
* the relation z₃ = (z₁² + z₂²)/2 of the oscillator is invariant only *with* b_u;
* a TOML ``[model]`` with coordinates and no matrices gets them derived, and ``b_u`` is a key;
* the target check A z* + u* (B z* + b_u) + b = 0 (Problem and the exact identity) uses b_u;
* the built-in rotor: det obsv = 1 + u exactly, singular at u = −1 inside [−2, 2];
* the simulator (numpy path and compiled kernel) integrates the b_u term: final states agree with
  scipy's DOP853 at 1e-12 on the loop written here from the equations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.feedback.law import FeedbackLaw
from designkit.observability.singular import singular_inputs
from designkit.observers import ClosedLoop, ConstantGainObserver
from designkit.problems import drone, load_problem, load_toml_problem, rotor
from designkit.problems import drone_identities as dids
from designkit.simulation import simulate_loop
from designkit.symbolic import embed, embed_coordinates, target_equilibrium
from designkit.symbolic.identities import manifold_invariance
from designkit.systems import Problem, StateAffineSystem

x, v, x1, x2 = sp.symbols("x v x1 x2", real=True)
u = sp.Symbol("u", real=True)


def _independent_identity(emb, f0, f1, states) -> None:
    """∂z/∂x (f₀ + u f₁) − (A z + u (B z + b_u) + b) = 0 and h = C z, by plain sympy."""
    z = sp.Matrix(emb.coordinates)
    lhs = z.jacobian(sp.Matrix(states)) * (sp.Matrix(f0) + u * sp.Matrix(f1))
    A, B, b, bu, C = (sp.Matrix(emb.system.A.tolist()), sp.Matrix(emb.system.B.tolist()),
                      sp.Matrix(emb.system.b.tolist()), sp.Matrix(emb.system.b_u.tolist()),
                      sp.Matrix(emb.system.C.tolist()))
    rhs = A * z + u * (B * z + bu) + b
    assert sp.simplify(lhs - rhs) == sp.zeros(len(z), 1)
    assert sp.simplify(sp.Matrix(list(emb.outputs)) - C * z) == sp.zeros(C.shape[0], 1)


def test_double_integrator_embeds_with_an_input_vector() -> None:
    f0, f1 = sp.Matrix([v, 0]), sp.Matrix([0, 1])
    emb = embed(f0, f1, x, (x, v))
    assert list(emb.coordinates) == [x, v]
    assert emb.A_exact == sp.ImmutableMatrix([[0, 1], [0, 0]])
    assert emb.B_exact == sp.zeros(2, 2) and emb.b_exact == sp.zeros(2, 1)
    assert emb.b_u == sp.ImmutableMatrix([0, 1]) and emb.C_exact == sp.ImmutableMatrix([[1, 0]])
    _independent_identity(emb, f0, f1, (x, v))
    r_f, r_h = emb.identity_residuals()
    assert all(e == 0 for e in r_f) and all(e == 0 for e in r_h)
    # numerically: the system's field is the model's field at random points and inputs
    rng = np.random.default_rng(0)
    pts, us = rng.normal(size=(20, 2)), rng.uniform(-1, 1, 20)
    model = np.stack([pts[:, 1], us], axis=1)
    np.testing.assert_allclose(emb.system.vector_field(pts, us), model, atol=1e-15)


def test_brivadis_oscillator_from_its_coordinates() -> None:
    f0, f1, h = sp.Matrix([x2, -x1]), sp.Matrix([0, 1]), (x1**2 + x2**2) / 2
    emb = embed_coordinates(f0, f1, h, (x1, x2), [x1, x2, h])
    # by hand: ż₁ = z₂, ż₂ = −z₁ + u, ż₃ = x₁x₂ + x₂(−x₁ + u) = u z₂
    assert emb.A_exact == sp.ImmutableMatrix([[0, 1, 0], [-1, 0, 0], [0, 0, 0]])
    assert emb.B_exact == sp.ImmutableMatrix([[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    assert emb.b_u == sp.ImmutableMatrix([0, 1, 0]) and emb.b_exact == sp.zeros(3, 1)
    assert emb.C_exact == sp.ImmutableMatrix([[0, 0, 1]])
    _independent_identity(emb, f0, f1, (x1, x2))
    z1, z2, z3 = emb.system.symbols
    assert any(sp.expand(2 * g - 2 * (z3 - (z1**2 + z2**2) / 2)) == 0 or
               sp.expand(g + 2 * (z3 - (z1**2 + z2**2) / 2)) == 0 for g in emb.relations)
    assert manifold_invariance(emb).holds
    # without b_u the manifold z₃ = |z|²/2 is not invariant: b_u is part of the field
    no_bu = StateAffineSystem(emb.system.A, emb.system.B, emb.system.b, emb.system.C, -1, 1,
                              relations=emb.system.relations, symbols=emb.system.symbols)
    assert not manifold_invariance(no_bu).holds
    # the closure finds the same system up to the order of the coordinates
    closed = embed(f0, f1, h, (x1, x2))
    assert closed.system.n == 3 and any(e != 0 for e in closed.b_u)
    T = sp.Matrix([[0, 0, 1], [0, 1, 0], [1, 0, 0]])  # (h, x₂, x₁) → (x₁, x₂, h)
    moved = closed.change_coordinates(T)
    assert moved.A_exact == emb.A_exact and moved.B_exact == emb.B_exact and moved.b_u == emb.b_u


def test_coordinates_that_do_not_close_are_named() -> None:
    with pytest.raises(ValueError, match=r"Lie derivative along f0 .* of coordinate 1, -x1, .*add it"):
        embed_coordinates(sp.Matrix([x2, -x1]), sp.Matrix([0, 1]), x2, (x1, x2), [x2])
    with pytest.raises(ValueError, match="linearly independent"):
        embed_coordinates(sp.Matrix([x2, -x1]), sp.Matrix([0, 1]), x2, (x1, x2), [x1, x2, 2 * x1 + 1])


OSC_TOML = """
name = "oscillator"
[system]
u_min = -1.0
u_max = 1.0
[target]
z = [0.5, 0.0, 0.125]
u = 0.5
feedback_indices = [0, 1]
[model]
states = ["x1", "x2"]
drift = ["x2", "-x1"]
control_field = ["0", "1"]
output = "(x1**2 + x2**2)/2"
coordinates = ["x1", "x2", "(x1**2 + x2**2)/2"]
"""


def test_toml_model_with_coordinates_derives_the_matrices(tmp_path) -> None:
    f = tmp_path / "osc.toml"
    f.write_text(OSC_TOML)
    p = load_toml_problem(f)
    s = p.system
    np.testing.assert_array_equal(s.b_u, [0, 1, 0])
    np.testing.assert_array_equal(s.A, [[0, 1, 0], [-1, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(s.C, [[0, 0, 1]])
    assert s.relations and s.to_dict()["b_u"] == [0.0, 1.0, 0.0]
    # z* = (u*, 0, u*²/2) is the equilibrium at u*; (0, 0, 0) is not (−z₁ + u* = 0.5), though
    # it would be without b_u
    assert target_equilibrium(p).holds
    with pytest.raises(ValueError, match=r"not an equilibrium.*b_u"):
        Problem("osc", s, np.zeros(3), 0.5, (0, 1))
    # a b_u that contradicts the derivation is refused, naming the key
    bad = OSC_TOML.replace("u_max = 1.0", "u_max = 1.0\nb_u = [0, 2, 0]")
    f.write_text(bad)
    with pytest.raises(ValueError, match=r"\[system\]: b_u = .* disagrees"):
        load_toml_problem(f)
    f.write_text(OSC_TOML.replace('"(x1**2 + x2**2)/2"]', '"x1*x2"]'))
    with pytest.raises(ValueError, match=r"\[model\]: the coordinates do not give"):
        load_toml_problem(f)


def test_toml_b_u_key_and_shape(tmp_path) -> None:
    text = """
[system]
A = [[0, 1], [0, 0]]
B = [[0, 0], [0, 0]]
b = [0, 0]
b_u = [0, 1]
C = [[1, 0]]
u_min = -1.0
u_max = 1.0
[target]
z = [3.0, 0.0]
u = 0.0
feedback_indices = [0, 1]
"""
    f = tmp_path / "di.toml"
    f.write_text(text)
    p = load_toml_problem(f)
    np.testing.assert_array_equal(p.system.vector_field([1.0, 2.0], 0.5), [2.0, 0.5])
    f.write_text(text.replace("b_u = [0, 1]", "b_u = [0, 1, 0]"))
    with pytest.raises(ValueError, match=r"\[system\]: b_u must have shape \(2,\)"):
        load_toml_problem(f)


def test_target_equilibrium_is_general_and_the_drone_claim_refuses_other_systems() -> None:
    di = load_problem("rotor")
    t = target_equilibrium(di)
    assert t.holds and t.rhs == sp.ImmutableMatrix([0, 0])
    assert target_equilibrium(drone(2.0)).holds
    with pytest.raises(ValueError, match="n = 2 and b_u ≠ 0"):
        dids.target_equilibrium(di.system)
    assert dids.target_equilibrium().holds  # the drone's claim is unchanged


def test_rotor_is_non_uniformly_observable_exactly() -> None:
    p = rotor()
    s = p.system
    np.testing.assert_array_equal(s.A, [[0, 1], [-1, 0]])
    np.testing.assert_array_equal(s.B, [[0, 1], [-1, 0]])
    np.testing.assert_array_equal(s.b_u, [1, 0])
    np.testing.assert_array_equal(s.C, [[0, 1]])
    assert (s.u_min, s.u_max, p.u_target) == (-2.0, 2.0, 0.0)
    J = sp.Matrix([[0, 1], [-1, 0]])
    C = sp.Matrix([[0, 1]])
    O = sp.Matrix.vstack(C, C * (J + u * J))
    assert sp.expand(O.det() - (1 + u)) == 0
    sing = singular_inputs(s)
    assert list(sing.in_bounds) == [-1.0]
    assert O.subs(u, 0).rank() == 2  # the target's input is observable
    assert load_problem("rotor").name == "rotor"


def _tanh_law(um: float) -> FeedbackLaw:
    return FeedbackLaw(
        name="test tanh", kind="test_tanh", u_max=um, target=(0.0, 0.0), params={},
        smoothness=math.inf, numpy_fn=lambda a, b: -um * np.tanh(np.asarray(a) / um + 0.0 * b),
        kernel_source="def law_u(xt, yt, p):\n    return -p[0] * math.tanh(xt / p[0])\n",
        kernel_params=(um,),
    )


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_simulator_integrates_the_input_vector(engine: str) -> None:
    p = rotor()
    law = _tanh_law(2.0)
    K = np.array([[1.0], [1.5]])
    obs = ConstantGainObserver.fixed(p.system, K)
    rng = np.random.default_rng(3)
    z0 = rng.uniform(-1, 1, (3, 2))
    zh0 = z0 + rng.normal(0, 0.3, z0.shape)
    T = 6.0
    res = simulate_loop(ClosedLoop(p, law, obs, 1.0), z0, zh0, T, stop_on_target=False, engine=engine)
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    e1 = np.array([1.0, 0.0])
    C = np.array([[0.0, 1.0]])

    def f(_t: float, Y: np.ndarray) -> np.ndarray:
        z, zh = Y[:2], Y[2:4]
        uu = -2.0 * math.tanh(zh[0] / 2.0)
        dz = J @ z + uu * (J @ z + e1)
        dzh = J @ zh + uu * (J @ zh + e1) - K @ (C @ (zh - z))
        return np.concatenate([dz, dzh, [uu]])

    for k in range(3):
        sol = solve_ivp(f, (0, T), np.concatenate([z0[k], zh0[k], [0.0]]), method="DOP853",
                        rtol=1e-12, atol=1e-12)
        got = np.concatenate([res.final_z[k], res.final_zhat[k]])
        assert np.max(np.abs(got - sol.y[:4, -1])) <= 1e-6


def test_the_drone_keeps_its_json_and_a_zero_input_vector() -> None:
    s = drone(1.0).system
    assert not s.has_input_vector and s.b_u.tolist() == [0.0, 0.0, 0.0]
    assert "b_u" not in s.to_dict()  # certificate.json of the drone is unchanged
    assert rotor().system.to_dict()["b_u"] == [1.0, 0.0]


def test_derive_shows_the_input_vector() -> None:
    import json

    from typer.testing import CliRunner

    from designkit.cli.main import app

    runner = CliRunner()
    out = runner.invoke(app, ["derive", "--problem", "rotor", "--json"])
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    assert data["b_u"] == [1.0, 0.0] and data["A"] == [[0.0, 1.0], [-1.0, 0.0]]
    drone_out = json.loads(runner.invoke(app, ["derive", "--json"]).stdout)
    assert "b_u" not in drone_out
