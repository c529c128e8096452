"""The Section 3.3 chain: Lemma 1, the α₀ threshold, R, dist and the validation, against mathematics.

* Lemma 1's bound is compared with ε(t) integrated by scipy (DOP853) for an arbitrary input u(t);
* α₀ solves k₁Gψ·sup_{t>τ} b_α(t)/ψ = m: the closed form for m ≥ k₁Gψ, and just below α₀ the
  sup (evaluated by dense sampling in t) exceeds m/(k₁Gψ);
* R bounds the field of (8) at dense samples of D_{k+1} × {|ε₁| ≤ ψ}; dist is below the sampled
  distance between ∂D_k and ∂D_{k+1};
* exact facts: identity (10), c₁ = 2, and det of the observability matrix of (C, A + uB − KC) = 4u
  (by hand: rows (1,0,0), (−α,2,0), (α²−4, −2α, 2u));
* validation at α₀ on samples of B with the numpy engine: nothing leaves D_{k+1}, ‖ε‖ never grows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from designkit.certificates.feedback_field import XT, YT
from designkit.certificates.semiglobal import (
    alpha_threshold,
    error_structure,
    lemma1_bound,
    semiglobal_certificate,
)
from designkit.feedback import maillot_law
from designkit.problems import drone


@pytest.mark.parametrize("alpha", [0.7, 3.0, 25.0])
def test_lemma1_bound_dominates_integrated_error(alpha):
    p = drone(1.0)
    A, B, C = p.system.A, p.system.B, p.system.C
    K = np.array([[alpha], [2.0], [0.0]])

    def rhs(t, e):
        u = math.sin(3 * t) + 0.3 * math.cos(7 * t)  # any input in [−1.3, 1.3] is fine for (10)
        return (A + u * B - K @ C) @ e

    rng = np.random.default_rng(0)
    for _ in range(5):
        e0 = rng.normal(size=3)
        ts = np.linspace(0, 10, 2001)
        sol = solve_ivp(rhs, (0, 10), e0, t_eval=ts, method="DOP853", rtol=1e-11, atol=1e-13)
        n0 = np.linalg.norm(e0)
        b = np.exp(-alpha * ts) * abs(e0[0]) + 2 * n0 * (1 - np.exp(-alpha * ts)) / alpha
        assert np.all(np.abs(sol.y[0]) <= b + 1e-9)
        # and the sup over t > τ used for α₀ dominates b/ψ after τ (ψ = max(|ε1(0)|, ‖ε(0)‖))
        tau = 0.3
        assert np.max(b[ts > tau]) / n0 <= lemma1_bound(alpha, tau) + 1e-12


def test_alpha_threshold_closed_form_and_root():
    # m ≥ k1 G ψ: θ = m/(k1 G ψ) ≥ 1 and α₀ = c1/θ
    assert math.isclose(alpha_threshold(m=8.0, G=1.0, psi=1.0, tau=0.1), 2.0 / 4.0, rel_tol=1e-8)
    m, G, psi, tau = 1.3, 7.0, 2.0, 0.05
    a0 = alpha_threshold(m=m, G=G, psi=psi, tau=tau)
    theta = m / (2 * G * psi)
    ts = np.linspace(tau, tau + 50, 200_001)

    def sup_b(a):
        return np.max(np.exp(-a * ts) * (1 - 2 / a) + 2 / a)

    assert sup_b(a0) <= theta + 1e-9
    assert sup_b(0.99 * a0) > theta
    assert alpha_threshold(m=0.0, G=1.0, psi=1.0, tau=1.0) == math.inf


def test_error_structure_exact_facts():
    es = error_structure(drone(1.0))
    assert es["identity_10"] and es["row1_diag_is_minus_alpha"] and es["row1_offdiag_alpha_free"]
    assert es["c1"] == 2.0
    assert sp.simplify(sp.sympify(es["observability_det"]) - 4 * sp.Symbol("u")) == 0
    assert all(v["observable_for_all_alpha_gt_0"] for v in es["observability"].values())


@pytest.fixture(scope="module")
def sg():
    p = drone(1.0)
    return semiglobal_certificate(p, maillot_law(p), psi=1.0, level=9.0, quick=True)


def test_R_and_dist_dominate_dense_samples(sg):
    law = sg.law
    V = sp.lambdify([XT, YT], sg.lyapunov.V, "numpy")
    rng = np.random.default_rng(1)
    L = 2 * math.sqrt(sg.levels[1])
    x, y = rng.uniform(-L, L, 300_000), rng.uniform(-1 - L, -1 + L, 300_000)
    v = V(x, y)
    D = v <= sg.levels[1]
    u = law(x[D], y[D])
    for e1 in (-sg.psi, sg.psi):  # the norm is convex in ε₁: extremes at |ε₁| = ψ
        speed = np.hypot(u * y[D] + 1 - 2 * e1, -u * x[D])
        assert speed.max() <= sg.R
    # boundary points of D_k and of D_{k+1} by bisection along rays from the target
    phi = np.linspace(0, 2 * np.pi, 721)

    def boundary(c):
        lo, hi = np.zeros_like(phi), np.full_like(phi, 3 * math.sqrt(c))
        for _ in range(60):
            mid = (lo + hi) / 2
            inside = V(mid * np.sin(phi), -1 + mid * np.cos(phi)) <= c
            lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
        return np.column_stack([lo * np.sin(phi), -1 + lo * np.cos(phi)])

    b_in, b_out = boundary(sg.levels[0]), boundary(sg.levels[1])
    d = np.min(np.linalg.norm(b_in[:, None, :] - b_out[None, :, :], axis=2))
    assert sg.dist <= d
    assert sg.tau == pytest.approx(sg.dist / (sg.R + 1), rel=1e-12)
    assert sg.alpha_0 > 0 and math.isfinite(sg.alpha_0)
    assert sg.verify().verified


def test_validation_at_alpha0_numpy_engine(sg):
    from designkit.analysis.validate import sample_B, validate

    p, law = sg.problem, sg.law
    z0, zh0 = sample_B(p, sg.lyapunov, sg.psi, 200, seed=2)
    assert np.allclose(z0[:, 0], z0[:, 1] ** 2 + z0[:, 2] ** 2)  # on the manifold 𝒵
    assert np.all(np.linalg.norm(zh0 - z0, axis=1) <= sg.psi + 1e-12)
    V = sp.lambdify([XT, YT], sg.lyapunov.V, "numpy")
    assert np.all(V(zh0[:, 1], zh0[:, 2]) <= sg.levels[0])
    out = validate(p, law, alpha=sg.alpha_0, psi=sg.psi, cert=sg.lyapunov, samples=12, seed=0,
                   engine="numpy", t_final=120.0)
    assert out["stayed_bounded"] == 12
    assert out["eps_nonincreasing"] == 12
    assert out["max_V_over_c_out"] <= 1.0


def test_bad_input_and_no_strict_certificate():
    p = drone(1.0)
    law = maillot_law(p)
    with pytest.raises(ValueError, match="psi"):
        semiglobal_certificate(p, law, psi=-1.0, level=4.0)
    with pytest.raises(ValueError, match="level"):
        semiglobal_certificate(p, law, psi=1.0)
    from designkit.certificates.cells import certify_lyapunov_cells

    c0 = certify_lyapunov_cells(p, law, XT**2 + (YT + 1) ** 2, (4.0, 9.0))
    sg0 = semiglobal_certificate(p, law, psi=1.0, certificate=c0)
    assert sg0.status == "failed" and sg0.alpha_0 == math.inf
    assert not sg0.verify().verified


def test_cli_certify_semiglobal_json_keys_and_bad_input():
    import typer

    from designkit.cli import certify_semiglobal

    app = typer.Typer()
    sub = typer.Typer()
    certify_semiglobal.register(sub)
    app.add_typer(sub, name="certify")

    @app.callback()
    def _cb() -> None:
        pass

    r = CliRunner().invoke(app, ["certify", "semiglobal", "--psi", "1", "--level", "9", "--law",
                                 "paper", "--quick", "--json"])
    assert r.exit_code == 0, r.output
    import json

    d = json.loads(r.output)
    for k in ("alpha_0", "alpha_0_paper", "R", "tau", "m", "G", "levels", "psi", "verified"):
        assert k in d
    assert d["verified"] is True
    # the dissipation bound is the sharper one; the paper's chain is kept beside it
    assert 0 <= d["alpha_0"] < d["alpha_0_paper"] == d["paper"]["alpha_0"]
    r = CliRunner().invoke(app, ["certify", "semiglobal", "--psi", "-1", "--level", "9", "--json"])
    assert r.exit_code == 2


def test_cli_validate_json_keys_numpy_engine():
    import json

    import typer

    from designkit.cli import validate as vcli

    app = typer.Typer()
    vcli.register(app)

    @app.callback()
    def _cb() -> None:
        pass

    r = CliRunner().invoke(app, ["validate", "--psi", "1", "--level", "9", "--samples", "4",
                                 "--law", "paper", "--engine", "numpy", "--t-final", "20", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    for k in ("alpha", "samples", "stayed_bounded", "converged", "failures", "alpha_bounded",
              "alpha_converged", "alpha_empirical", "bounded_for_all_t"):
        assert k in d
    assert d["samples"] == 4 and d["stayed_bounded"] == 4  # α = α₀: the certificate's claim
    assert d["bounded_for_all_t"]["left_D_k+1"] == 0
    assert d["alpha_bounded"] is None and not d["thresholds_searched"]  # no --find-threshold
    r = CliRunner().invoke(app, ["validate", "--psi", "1", "--level", "9", "--samples", "0", "--json"])
    assert r.exit_code == 2


def test_default_law_does_not_hide_a_recommended_law_failure(monkeypatch):
    # the recommended law is the default; when it cannot be built the caller is told, it is not
    # silently replaced by the paper's law
    from designkit.certificates import semiglobal

    p = drone(1.0)
    assert semiglobal.default_law(p).name != maillot_law(p).name

    def broken(problem):
        raise ValueError("recommended law: synthesis failed")

    monkeypatch.setattr(semiglobal, "recommended_law", broken)
    with pytest.raises(ValueError, match="synthesis failed"):
        semiglobal.default_law(p)


def test_alpha_threshold_is_the_root_of_lemma1_for_another_c1():
    # α₀ for c₁ = 3 (not the drone's 2): k₁Gψ·bound(α₀) = m to 1e-8, and just below α₀ it exceeds m
    from designkit.certificates.lemma1 import alpha_threshold, lemma1_bound, lemma1_bound_iv

    m, G, psi, tau, k1, c1 = 0.3, 2.0, 1.5, 0.4, 2.0, 3.0
    a0 = alpha_threshold(m=m, G=G, psi=psi, tau=tau, k1=k1, c1=c1)
    assert a0 > c1
    assert math.isclose(k1 * G * psi * lemma1_bound(a0, tau, c1), m, rel_tol=1e-8)
    assert k1 * G * psi * lemma1_bound(a0 * (1 - 1e-6), tau, c1) > m
    # the interval version encloses the float one; closed form e^{−ατ}(1 − c₁/α) + c₁/α by hand
    enc = lemma1_bound_iv(a0, tau, c1)
    exact = math.exp(-a0 * tau) * (1 - c1 / a0) + c1 / a0
    assert float(enc.a) <= exact <= float(enc.b)
