"""Invariance of the relations when the field has rational (non-integer) coefficients.

The damped oscillator ẋ₁ = x₂, ẋ₂ = −x₁ − x₂/4 + u with the quadratic coordinates
z = (x₁, x₂, x₁², x₁x₂, x₂²) is state-affine; its relations (z₃ = z₁², z₄ = z₁z₂, …) are invariant
because they are the image of the embedding.  The check reduces d/dt g modulo the relations'
Gröbner basis, which must be computed over ℚ when the derivative carries the coefficient 1/4.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from designkit.feedback.laws import maillot_law
from designkit.problems import rotor
from designkit.problems.toml_problem import problem_from_dict
from designkit.simulation.spec import build_spec
from designkit.symbolic.identities import manifold_invariance
from designkit.systems import Problem, StateAffineSystem


def _damped() -> dict:
    return {
        "name": "damped",
        "model": {"states": ["x1", "x2"], "drift": ["x2", "-x1 - x2/4"], "control_field": ["0", "1"],
                  "output": "x1**2", "coordinates": ["x1", "x2", "x1**2", "x1*x2", "x2**2"]},
        "system": {"u_min": -1.0, "u_max": 1.0},
        "target": {"z": [0.0] * 5, "u": 0.0, "feedback_indices": [0, 1]},
    }


def test_model_with_a_quarter_damping_loads_and_its_relations_are_invariant() -> None:
    p = problem_from_dict(_damped(), source="damped")
    # every relation vanishes on the image of the embedding (independent numeric check)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 2))
    z = np.column_stack([x[:, 0], x[:, 1], x[:, 0] ** 2, x[:, 0] * x[:, 1], x[:, 1] ** 2])
    assert np.max(np.abs(p.system.relation_residuals(z))) < 1e-12
    assert manifold_invariance(p.system).holds
    # the 1/4 is in A exactly where the model puts it
    assert p.system.A[1, 1] == pytest.approx(-0.25)


def test_a_relation_that_is_not_invariant_is_still_refused_with_rational_coefficients() -> None:
    z1, z2, z3 = sp.symbols("z1:4", real=True)
    A = [[0, 1, 0], [-1, -0.25, 0], [0, 0, 0]]
    s = StateAffineSystem(A=A, B=np.zeros((3, 3)), b=np.zeros(3), C=[[0, 0, 1]], u_min=-1, u_max=1,
                          relations=["z3 - z1**2"], symbols=(z1, z2, z3))
    inv = manifold_invariance(s)
    assert not inv.holds
    # d/dt (z3 − z1²) = 0 − 2 z1 z2, which the single relation cannot reduce
    assert sp.expand(inv.residual[0] + 2 * z1 * z2) == 0


def test_a_law_whose_range_leaves_the_input_bounds_is_refused_by_the_simulator() -> None:
    p = rotor()
    # a problem with u ∈ [0, 2]: a law with inputs down to −2 would drive it outside [u_min, u_max]
    sysm = StateAffineSystem(A=p.system.A, B=p.system.B, b=p.system.b, C=p.system.C, u_min=0.0,
                             u_max=2.0, b_u=p.system.b_u)
    q = Problem(name="rotor, u in [0, 2]", system=sysm, z_target=np.zeros(2), u_target=0.0,
                feedback_indices=(0, 1))
    with pytest.raises(ValueError, match="u_min"):
        build_spec(q, maillot_law(2.0), mode="coupled")
