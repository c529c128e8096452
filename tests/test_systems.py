"""StateAffineSystem / Problem validation and the drone problem's basic facts."""

import math

import numpy as np
import pytest

from designkit import StateAffineSystem
from designkit.problems import drone


def _sys(**kw):
    base = dict(A=np.zeros((3, 3)), B=np.zeros((3, 3)), b=np.zeros(3), C=[[1, 0, 0]],
                u_min=-1.0, u_max=1.0)
    base.update(kw)
    return StateAffineSystem(**base)


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(A=np.zeros((3, 2))), "A must be square"),
        (dict(B=np.zeros((2, 2))), "B must have the shape of A"),
        (dict(b=np.zeros(2)), "b must have shape (3,)"),
        (dict(C=np.zeros((1, 2))), "C must have 3 columns"),
        (dict(A=[[0, 0, 0], [0, math.nan, 0], [0, 0, 0]]), "A has non-finite"),
        (dict(u_min=1.0, u_max=1.0), "u_min must be < u_max"),
        (dict(u_max=math.inf), "u_max must be finite"),
    ],
)
def test_state_affine_system_rejects_bad_input(kw, fragment):
    with pytest.raises(ValueError, match=None) as info:
        _sys(**kw)
    assert fragment in str(info.value)


@pytest.mark.parametrize("u_max", [0.0, -1.0, math.nan, "abc"])
def test_drone_rejects_nonpositive_u_max(u_max):
    with pytest.raises(ValueError, match="u_max"):
        drone(u_max)


@pytest.mark.parametrize("u_max", [0.5, 1.0, 3.0])
def test_drone_target_is_equilibrium_on_manifold(u_max):
    p = drone(u_max)
    r = 1.0 / u_max
    z = p.z_target
    # z* = (x̃² + ỹ², x̃, ỹ) at (x̃, ỹ) = (0, −r): on the manifold and an equilibrium at u_max
    np.testing.assert_allclose(z, [r * r, 0.0, -r], atol=1e-15)
    assert abs(p.system.relation_residuals(z)[0]) < 1e-15
    np.testing.assert_allclose(p.system.vector_field(z, u_max), 0.0, atol=1e-15)
    # and not an equilibrium at any other input value
    assert np.max(np.abs(p.system.vector_field(z, 0.5 * u_max))) > 0.1 * r
