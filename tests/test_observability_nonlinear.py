"""The nonlinear rank condition, against the embedding (5) and hand-computed models."""

import numpy as np
import pytest
import sympy as sp

from designkit import SymbolicModel
from designkit.observability import nonlinear_rank
from designkit.problems import drone


def test_jacobian_of_lie_derivatives_factors_through_the_embedding():
    # On (4), L_f^k h = C M^k z + C M^{k−1} b (k ≥ 1) with M = A + uB and z = (x̃²+ỹ², x̃, ỹ),
    # so J = O(u) · ∂z/∂x with O(u) the observability matrix of the paper's (C, A + uB).
    prob = drone(1.0)
    res = nonlinear_rank(prob.reduced)
    xt, yt = prob.reduced.states
    u = prob.reduced.input_symbol
    A = sp.Matrix([[0, 2, 0], [0, 0, 0], [0, 0, 0]])
    B = sp.Matrix([[0, 0, 0], [0, 0, 1], [0, -1, 0]])
    C = sp.Matrix([[1, 0, 0]])
    M = A + u * B
    O = sp.Matrix.vstack(C, C * M, C * M * M)
    Dz = sp.Matrix([[2 * xt, 2 * yt], [1, 0], [0, 1]])
    assert sp.simplify(res.jacobian - O * Dz) == sp.zeros(3, 2)


def test_drone_rank_drops_exactly_on_u0_ytilde0():
    prob = drone(1.0)
    res = nonlinear_rank(prob.reduced)
    xt, yt = prob.reduced.states
    u = prob.reduced.input_symbol
    assert res.full_rank_somewhere and res.generic_rank == 2
    assert [dict(c) for c in res.drop_conditions] == [{u: 0, yt: 0}]
    assert res.drop_inputs == (0,) and not res.drops_for_every_input
    rng = np.random.default_rng(0)
    for x in rng.uniform(-4, 4, (25, 2)):
        for uu in (-1.0, -0.01, 0.3, 1.0):
            assert res.rank_at(x, uu) == 2
        assert res.rank_at(x, 0.0) == 2  # ỹ ≠ 0 almost surely: locally observable at u = 0
        assert res.rank_at((x[0], 0.0), 0.0) == 1
    # the codistribution's numerical Jacobian (finite differences of (h, L h, L² h)) agrees
    f = sp.lambdify((xt, yt, u), list(res.lie_derivatives), "numpy")
    x0, h = np.array([0.7, -1.3]), 1e-6
    J_fd = np.column_stack([(np.array(f(*(x0 + h * e), 0.4)) - np.array(f(*(x0 - h * e), 0.4))) / (2 * h)
                            for e in np.eye(2)])
    J = np.array(sp.lambdify((xt, yt, u), res.jacobian)(*x0, 0.4), float)
    np.testing.assert_allclose(J, J_fd, atol=1e-7)


def test_original_model_is_nowhere_locally_observable():
    res = nonlinear_rank(drone(1.0).original)
    assert res.generic_rank == 2 and res.n == 3 and not res.full_rank_somewhere
    assert res.drops_for_every_input
    assert res.rank_at((3.0, 5.0, 0.7), 0.4) == 2


def test_always_observable_and_input_dependent_models():
    x, y, u = sp.symbols("x y u", real=True)
    # double integrator measured in position: J = [[1, 0], [0, 1], [0, 0]], never drops
    m = SymbolicModel(states=(x, y), drift=sp.Matrix([y, 0]), control_field=sp.Matrix([0, 1]),
                      output=x, input_symbol=u)
    res = nonlinear_rank(m)
    assert res.full_rank_somewhere and res.drop_conditions == () and res.drop_inputs == ()
    # ẋ = u y, ẏ = 0, h = x: J = [[1, 0], [0, u], [0, 0]]: drops at u = 0 for every state
    m2 = SymbolicModel(states=(x, y), drift=sp.Matrix([0, 0]), control_field=sp.Matrix([y, 0]),
                       output=x, input_symbol=u)
    res2 = nonlinear_rank(m2)
    assert [dict(c) for c in res2.drop_conditions] == [{u: 0}]
    assert res2.drop_inputs == (0,) and res2.rank_at_drop_inputs == (1,)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="model must be a SymbolicModel"):
        nonlinear_rank("not a model")
    with pytest.raises(ValueError, match="max_order"):
        nonlinear_rank(drone(1.0).reduced, max_order=-1)
    with pytest.raises(ValueError, match="x must have 2 entries"):
        nonlinear_rank(drone(1.0).reduced).rank_at((1.0, 2.0, 3.0), 0.0)
