"""The shared IPOPT solve of the law-training NLPs (``designkit.feedback.ipopt``), on NLPs whose
minimizers are known in closed form.

* a strictly convex quadratic Σ (θᵢ − cᵢ)² + (w − θ₀)²: IPOPT's θ* is c (to its tolerance), the
  status ``optimal``, the cost 0, the history one cost per iteration and non-increasing at the end;
* Rosenbrock's function stopped after 2 iterations: status ``max_iter``, θ the last iterate, and
  the cost the one ``remeasure`` returns for it (not IPOPT's own J there);
* a ``remeasure`` that says the last iterate is worse than the start: ``failed``, θ₀ and J(θ₀) kept,
  and the message says so.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from designkit.feedback.ipopt import solve_training_nlp


def _quadratic(c: np.ndarray) -> tuple[ca.Opti, ca.MX, ca.MX]:
    opti = ca.Opti()
    theta = opti.variable(len(c))
    w = opti.variable()
    J = ca.sumsqr(theta - ca.DM(c)) + (w - theta[0]) ** 2
    opti.minimize(J)
    opti.set_initial(theta, 0.0)
    opti.set_initial(w, 0.0)
    return opti, theta, J


def test_optimal_on_a_quadratic_with_a_known_minimizer() -> None:
    c = np.array([3.0, -1.5])
    opti, theta, J = _quadratic(c)
    seen: list[tuple[int, float]] = []
    cost_start = float(np.sum(c**2))
    out = solve_training_nlp(opti, theta, J, theta_start=(0.0, 0.0), cost_start=cost_start, max_iter=50,
                             remeasure=lambda th: float("nan"), on_iteration=lambda k, v: seen.append((k, v)))
    assert out.status == "optimal" and out.message == "Solve_Succeeded"
    np.testing.assert_allclose(out.theta, c, atol=1e-6)
    assert 0.0 <= out.cost <= 1e-10
    assert out.iterations >= 1 and len(out.history) == len(seen) >= out.iterations
    assert [v for _, v in seen] == out.history
    assert out.history[-1] <= out.history[0]


def test_max_iter_takes_the_last_iterate_and_its_remeasured_cost() -> None:
    opti = ca.Opti()
    theta = opti.variable(2)
    J = (1 - theta[0]) ** 2 + 100 * (theta[1] - theta[0] ** 2) ** 2
    opti.minimize(J)
    opti.set_initial(theta, ca.DM([-1.2, 1.0]))
    cost_start = 24.2  # Rosenbrock at (−1.2, 1): 2.2² + 100·0.44²
    seen: list[tuple[float, ...]] = []

    def remeasure(th: tuple[float, ...]) -> float:
        seen.append(th)
        return (1 - th[0]) ** 2 + 100 * (th[1] - th[0] ** 2) ** 2

    out = solve_training_nlp(opti, theta, J, theta_start=(-1.2, 1.0), cost_start=cost_start, max_iter=2,
                             remeasure=remeasure)
    assert out.status == "max_iter", out.message
    assert "Maximum_Iterations_Exceeded" in out.message and out.iterations == 2
    assert seen == [out.theta] and out.cost == remeasure(out.theta) < cost_start


def test_a_result_not_below_the_start_keeps_the_start() -> None:
    opti = ca.Opti()
    theta = opti.variable(2)
    J = (1 - theta[0]) ** 2 + 100 * (theta[1] - theta[0] ** 2) ** 2
    opti.minimize(J)
    opti.set_initial(theta, ca.DM([-1.2, 1.0]))
    out = solve_training_nlp(opti, theta, J, theta_start=(-1.2, 1.0), cost_start=24.2, max_iter=2,
                             remeasure=lambda th: 1e9)
    assert out.status == "failed" and out.theta == (-1.2, 1.0) and out.cost == 24.2
    assert "is not below J(θ₀)" in out.message and "keeping θ₀" in out.message
