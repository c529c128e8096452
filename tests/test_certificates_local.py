"""Local stability at P*: compared with an independent Jacobian and numpy eigenvalues."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from designkit.certificates.local import generic_zhat_block, law_gradient_at_target, local_stability
from designkit.feedback import maillot_law, smooth_step_law
from designkit.problems import drone


@pytest.mark.parametrize("u_max,alpha", [(1.0, 1.0), (2.0, 0.7)])
def test_blocks_and_eigenvalues_smooth_step(u_max, alpha):
    p = drone(u_max)
    res = local_stability(p, smooth_step_law(p), alpha=alpha)
    assert res.status == "ok" and res.coupling_block_zero and res.eps_hurwitz
    M = np.array([[-alpha, 2, 0], [-2, 0, u_max], [0, -u_max, 0]], float)  # A + u B − KC of the paper
    assert np.allclose(np.array(res.eps_block.evalf(), float), M)
    assert np.allclose(sorted(np.linalg.eigvals(M), key=lambda z: (z.real, z.imag)),
                       sorted(res.eps_eigenvalues, key=lambda z: (z.real, z.imag)))
    assert set(res.zhat_eigenvalues) == {sp.I * sp.nsimplify(u_max), -sp.I * sp.nsimplify(u_max)}
    v = res.verify()
    assert v.verified and v.details["zhat_max_abs_real_fd"] < 1e-6


def test_paper_law_gradient_is_zero_from_both_sides():
    p = drone(1.0)
    g = law_gradient_at_target(maillot_law(p), (0.0, -1.0))
    assert g["differentiable"] and g["gradient"] == (0, 0)
    assert {b["branch"] for b in g["branches"]} == {0, 2}  # u = u_max side and the exp side


def test_non_differentiable_law_is_reported():
    p = drone(1.0)
    res = local_stability(p, smooth_step_law(p, k=1), alpha=1.0)
    assert res.status == "failed" and "not differentiable" in res.conclusion
    # the one-sided slopes: 0 on x̄ ≥ 0 and 2/(w r) on x̄ < 0
    g = law_gradient_at_target(smooth_step_law(p, k=1), (0.0, -1.0))
    assert sorted(sp.nsimplify(b["grad"][0]) for b in g["branches"]) == [0, sp.Rational(20, 3)]


def test_generic_block_for_any_law():
    gen = generic_zhat_block(drone(3.0))
    assert gen["equals_u_max"]
    assert set(gen["eigenvalues"]) == {3 * sp.I, -3 * sp.I}


def test_eps_block_hurwitz_for_random_alpha():
    rng = np.random.default_rng(2)
    for _ in range(20):
        a, u = rng.uniform(0.01, 50), rng.uniform(0.1, 5)
        M = np.array([[-a, 2, 0], [-2, 0, u], [0, -u, 0]])
        assert np.max(np.linalg.eigvals(M).real) < 0
