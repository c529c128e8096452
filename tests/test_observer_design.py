"""Observer design for any problem (designkit.observers.design_observer).

* the rotor: the designed K, P, γ satisfy P(A + uB − KC) + (·)'P ⪯ −γC'C on a fine grid of
  2001 inputs in [−2, 2] (brute force, not only the two end points the LMI imposes), and the
  decay rate at u* = 0 is within 1 % of the optimum 1 that this problem admits (by hand: the
  LMI at u = −1, where A + uB = 0, forces K = (0, k) and P ∝ I, and max_k −Re λ([[0, 1], [−1, −k]])
  = 1 at k = 2);
* the drone: the design reaches the paper's best rate 1 (α = 3, all eigenvalues at −1) within
  1 %, and the paper's K(3) satisfies the same LMI with P = I, γ = 6 (identity (10));
* random systems: every certified design re-checks on a fine u grid and its decay rate is below
  the spectral bound; systems built to admit P = I are certified;
* examples/custom_system.toml: infeasible, with the exact structural reason at u = 0 re-verified,
  and independently: for any K, the error from ε(0) = e₄ has ε₃(t) = t (scipy's expm).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from designkit.observers import ConstantGainObserver, design_observer
from designkit.problems import drone, load_problem, rotor
from designkit.systems import Problem, StateAffineSystem

ROOT = Path(__file__).resolve().parents[1]


def _grid_check(d, n_grid: int = 2001) -> float:
    """max over a fine u grid of λ_max(P M(u) + M(u)'P + γ C'C) / ‖P‖."""
    P, CC = d.P, d.C.T @ d.C
    worst = -np.inf
    for u in np.linspace(d.u_bounds[0], d.u_bounds[1], n_grid):
        M = d.error_matrix(u)
        worst = max(worst, float(np.max(np.linalg.eigvalsh(P @ M + M.T @ P + d.gamma * CC))))
    return worst / float(np.linalg.norm(P, 2))


def test_rotor_design_on_a_fine_grid_and_against_the_optimum() -> None:
    d = design_observer(rotor())
    assert d.status == "certified", d.message
    v = d.verify()
    assert v["verified"] and v["hurwitz_exact"]
    assert _grid_check(d) <= 1e-8
    assert 0.99 <= d.decay_rate <= 1.0 + 1e-6
    assert d.gamma >= 0 and np.min(np.linalg.eigvalsh(d.P)) > 0
    assert abs(d.K[0, 0]) <= 1e-5 * abs(d.K[1, 0])


def test_drone_design_reaches_the_papers_best_rate() -> None:
    p = drone(1.0)
    d = design_observer(p)
    assert d.status == "certified" and d.verify()["verified"]
    assert _grid_check(d, 401) <= 1e-8
    assert 0.99 <= d.decay_rate <= 1.0 + 1e-6
    # the paper's K(3) is a member of the same LMI with P = I, γ = 2α (identity (10))
    K3 = ConstantGainObserver.paper(p.system).at(3.0)
    for u in (-1.0, 1.0):
        M = p.system.A + u * p.system.B - K3 @ p.system.C
        assert np.max(np.linalg.eigvalsh(M + M.T + 6.0 * p.system.C.T @ p.system.C)) <= 1e-12
    assert np.max(np.linalg.eigvals(p.system.A + p.system.B - K3 @ p.system.C).real) == pytest.approx(-1.0)


def _random_problem(seed: int, dissipative: bool) -> Problem:
    rng = np.random.default_rng(seed)
    n = 3
    C = rng.normal(size=(1, n))
    if dissipative:  # A, B skew up to −c C'C: P = I, K = 0 works with γ = 2c
        S1, S2 = rng.normal(size=(n, n)), rng.normal(size=(n, n))
        A = (S1 - S1.T) - 0.5 * C.T @ C
        B = S2 - S2.T
    else:
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    s = StateAffineSystem(A, B, np.zeros(n), C, -1.0, 1.0, name=f"random {seed}")
    return Problem(f"random{seed}", s, np.zeros(n), 0.0, (0, 1))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dissipative", [True, False])
def test_random_systems_brute_force(seed: int, dissipative: bool) -> None:
    p = _random_problem(seed, dissipative)
    d = design_observer(p)
    if dissipative:
        assert d.status == "certified", d.message
    assert d.status in ("certified", "infeasible", "failed")
    if d.status == "certified":
        assert d.verify()["verified"]
        assert _grid_check(d, 1001) <= 1e-7
        M = d.error_matrix(0.0)
        assert d.decay_rate <= -np.max(np.linalg.eigvals(M).real) + 1e-6
        assert d.decay_rate > 0
    elif d.status == "infeasible":
        assert d.verify()["verified"], d.to_dict()
    else:
        assert d.message  # a failure says what happened


def test_custom_system_has_no_dissipative_observer() -> None:
    p = load_problem(str(ROOT / "examples" / "custom_system.toml"))
    d = design_observer(p)
    assert d.status == "infeasible" and d.K is None
    assert d.structural is not None and d.structural["u"] == "0"
    assert "Jordan block of size 2" in d.structural["reason"]
    v = d.verify()
    assert v["structural_verified"] and v["verified"]
    assert "issue 12" in d.way_out
    # independent: whatever K, ε(0) = e₄ gives ε₃(t) = t at u = 0 (z₃' = z₄, z₄' = 0 unseen)
    s = p.system
    rng = np.random.default_rng(0)
    e4 = np.eye(5)[3]
    for _ in range(3):
        K = rng.normal(size=(5, 1)) * 5
        for t in (1.0, 10.0):
            eps = expm((s.A - K @ s.C) * t) @ e4
            assert eps[2] == pytest.approx(t, rel=1e-9)


def test_cli_certify_observer_for_problems() -> None:
    env_py = sys.executable
    r = subprocess.run([env_py, "-m", "designkit.cli.main", "certify", "observer", "--problem", "rotor",
                        "--json"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["status"] == "certified" and out["verified"] and len(out["K"]) == 2
    r = subprocess.run([env_py, "-m", "designkit.cli.main", "certify", "observer", "--problem",
                        "examples/custom_system.toml", "--json"], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 1
    out = json.loads(r.stdout)
    assert out["status"] == "infeasible" and out["verification"]["structural_verified"]
    r = subprocess.run([env_py, "-m", "designkit.cli.main", "certify", "observer"], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 2 and "--alpha is required" in (r.stderr + r.stdout)


def test_exact_hurwitz_test_against_numpy() -> None:
    import sympy as sp

    from designkit.observers.design import _hurwitz_exact

    rng = np.random.default_rng(1)
    for _ in range(30):
        M = rng.integers(-3, 4, size=(3, 3)).astype(float)
        ab = float(np.max(np.linalg.eigvals(M).real))
        if abs(ab) < 1e-9:
            continue
        assert _hurwitz_exact(sp.Matrix(M.astype(int).tolist())) == (ab < 0)
