"""Feedback design for any planar closed problem: the smooth bounded family, its synthesis, its region.

Four problems: the rotor (u ∈ [−2, 2], u* = 0), a one-sided oscillator with its target at u_min,
a bilinear double integrator with u* = 1 inside the asymmetric range [−0.5, 3], and a saddle
derived from a ``[model]`` (not tuned for this design).  For each, the synthesized law

* is bounded: exactly, by the family's identities in sympy ((u − u_min)(b + a e^q) = a Δ e^q,
  (u_max − u)(b + a e^q) = b Δ, or (u* − u)(1 + Q) = ±Δ Q with Q a sum of squares), and on
  dense samples; its interval enclosure contains dense samples and lies in [u_min, u_max];
* has λ(z*) = u* exactly (float equality of the numpy view, rational equality of the sympy view);
* makes (9) converge from random states of its certified region {δz'Pδz ≤ c}: scipy's DOP853
  (rtol 1e-10) on the field written here from the problem's matrices, V non-increasing along
  the solution.

Also: the LQR start is the LQR gain (the Jacobian of the start law equals M − g K with K from an
independent ``control.lqr`` call), the target at a bound has ∇λ(z*) = 0 and says why there is no
LQR start, a non-closed feedback subsystem is "not applicable", the drone keeps its path.
"""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.certificates.region import certify_law_region
from designkit.feedback import FeedbackLaw, law_from_dict, recommended_law, synthesize
from designkit.feedback.linearization import closed_loop_jacobian
from designkit.feedback.smooth_bounded import family_mode, lqr_start, smooth_bounded_law
from designkit.problems import drone, load_problem, rotor
from designkit.systems import Problem

DATA = Path(__file__).parent / "data"
PROBLEMS = {
    "rotor": lambda: rotor(),
    "u_min": lambda: load_problem(str(DATA / "feedback_target_at_u_min.toml")),
    "interior": lambda: load_problem(str(DATA / "feedback_interior_asymmetric.toml")),
    "model": lambda: load_problem(str(DATA / "feedback_model_saddle.toml")),
}
XT, YT = sp.symbols("xt yt", real=True)


@pytest.fixture(scope="module")
def designs() -> dict[str, tuple[Problem, FeedbackLaw, object]]:
    out = {}
    for key, make in PROBLEMS.items():
        p = make()
        res = synthesize(p, n_train=8, max_iter=15)
        assert res.path == "general", key
        out[key] = (p, res.law, certify_law_region(p, res.law), res)
    return out


def _field(p: Problem, law: FeedbackLaw):
    """(9) written from the problem's matrices (not the library's FeedbackSubsystem)."""
    idx = list(p.feedback_indices)
    s = p.system
    A, B = s.A[np.ix_(idx, idx)], s.B[np.ix_(idx, idx)]
    b, bu = s.b[idx], s.b_u[idx]

    def f(_t: float, z: np.ndarray) -> np.ndarray:
        u = float(law(z[0], z[1]))
        return A @ z + u * (B @ z + bu) + b

    return f


@pytest.mark.parametrize("key", list(PROBLEMS))
def test_synthesized_law_is_bounded_and_hits_u_star_exactly(designs, key) -> None:
    p, law, _, res = designs[key]
    s = p.system
    assert (law.u_min, law.u_max, law.u_target) == (s.u_min, s.u_max, p.u_target)
    tx, ty = law.target
    # λ(z*) = u* exactly: the numpy view, and the closed form in rationals
    assert float(law(tx, ty)) == p.u_target
    expr = law.sympy(XT, YT)
    assert sp.simplify(expr.subs({XT: sp.Rational(tx), YT: sp.Rational(ty)})) == sp.Rational(p.u_target)
    # bounded by construction: the family's identities hold exactly
    th = law.params["theta"]
    X = (XT - sp.Rational(tx)) / sp.Rational(law.params["scale"])
    Y = (YT - sp.Rational(ty)) / sp.Rational(law.params["scale"])

    def q(c):
        c = [sp.Rational(v) for v in c]
        return c[0] * X + c[1] * Y + c[2] * X**2 + c[3] * X * Y + c[4] * Y**2

    lo, hi, us = (sp.Rational(v) for v in (s.u_min, s.u_max, p.u_target))
    mode = family_mode(s.u_min, s.u_max, p.u_target)
    if mode == "interior":
        a, b, e = us - lo, hi - us, sp.exp(q(th))
        assert sp.simplify((expr - lo) * (b + a * e) - a * (hi - lo) * e) == 0
        assert sp.simplify((hi - expr) * (b + a * e) - b * (hi - lo)) == 0
    else:
        Q = q(th[:5]) ** 2 + q(th[5:]) ** 2
        sign = -1 if mode == "upper" else 1
        assert sp.simplify((expr - us) * (1 + Q) - sign * (hi - lo) * Q) == 0
    # dense samples (the numpy view) and the interval enclosure over boxes
    L = 10 * law.length_scale
    rng = np.random.default_rng(7)
    pts = rng.uniform(-L, L, size=(2, 20000)) + np.array([[tx], [ty]])
    u = law(*pts)
    assert np.all(np.isfinite(u)) and s.u_min <= u.min() and u.max() <= s.u_max
    w = L / 40
    cx, cy = rng.uniform(-L, L, size=(2, 400)) + np.array([[tx], [ty]])
    ulo, uhi = law.interval(cx - w, cx + w, cy - w, cy + w)
    assert np.all(s.u_min <= ulo) and np.all(uhi <= s.u_max)
    inner = rng.uniform(-w, w, size=(2, 50, 400))
    vals = law(cx + inner[0], cy + inner[1])
    assert np.all(ulo <= vals) and np.all(vals <= uhi)
    assert law.check().ok
    # the JSON round trip (u_min written only when it is not −u_max)
    d = law.to_dict()
    assert ("u_min" in d) == (s.u_min != -s.u_max)
    back = law_from_dict(d)
    np.testing.assert_array_equal(back(*pts), u)
    assert back.u_min == law.u_min and back.u_target == law.u_target


@pytest.mark.parametrize("key", list(PROBLEMS))
def test_trajectories_from_the_certified_region_converge_dop853(designs, key) -> None:
    p, law, cert, res = designs[key]
    assert cert.status == "certified" and cert.kind == "sublevel set", cert.message
    assert cert.verify().verified
    P, c = cert.P, cert.level
    rng = np.random.default_rng(3)
    # random states of {V ≤ c}: uniform directions, V uniform in (0, c]
    L = np.linalg.cholesky(P)
    f = _field(p, law)
    decay = -float(cert.local["max_real_part"])
    for _ in range(6):
        d = rng.normal(size=2)
        w = d / np.linalg.norm(d) * math.sqrt(c * rng.uniform(0.05, 1.0))
        dz = np.linalg.solve(L.T, w)  # dz' P dz = |w|² ≤ c
        z0 = np.asarray(law.target) + dz
        T = 40.0 / decay
        sol = solve_ivp(f, (0.0, T), z0, method="DOP853", rtol=1e-10, atol=1e-13, dense_output=True)
        assert sol.success
        t = np.linspace(0, T, 400)
        Z = sol.sol(t).T - np.asarray(law.target)
        V = np.einsum("ti,ij,tj->t", Z, P, Z)
        assert V[0] <= c * (1 + 1e-9)
        assert np.all(np.diff(V) <= 1e-12 * c), "V must not increase inside the certified set"
        assert np.linalg.norm(Z[-1]) < 1e-6 * max(1.0, np.linalg.norm(dz)), (key, Z[-1])
    assert res.status in ("optimal", "acceptable", "max_iter", "failed")
    assert res.cost <= res.cost_start


def test_the_lqr_start_is_the_lqr_gain_mapped_through_sigma() -> None:
    for key in ("rotor", "interior", "model"):
        p = PROBLEMS[key]()
        theta, info = lqr_start(p)
        assert info["method"] == "lqr"
        law = smooth_bounded_law(p, theta)
        J = np.array(closed_loop_jacobian(p, law)["J"].tolist(), dtype=float)
        idx = list(p.feedback_indices)
        s = p.system
        M = s.A[np.ix_(idx, idx)] + p.u_target * s.B[np.ix_(idx, idx)]
        g = s.B[np.ix_(idx, idx)] @ p.feedback_target + s.b_u[idx]
        # LQR in the physical coordinates with the weights of ξ = δz/ℓ, w = δu/Δ: Q = I/ℓ², R = 1/Δ²
        ell, D = law.params["scale"], s.u_max - s.u_min
        K, _, _ = control.lqr(M, g.reshape(2, 1), np.eye(2) / ell**2, np.eye(1) / D**2)
        np.testing.assert_allclose(J, M - g.reshape(2, 1) @ np.asarray(K).reshape(1, 2), rtol=1e-8, atol=1e-8)


def test_a_target_at_a_bound_has_no_first_order_gain_and_says_so() -> None:
    p = PROBLEMS["u_min"]()
    theta, info = lqr_start(p)
    assert info["method"] == "fixed" and "∇λ(z_F*) = 0" in info["message"]
    law = smooth_bounded_law(p, theta)
    jac = closed_loop_jacobian(p, law)
    assert jac["grad"] == [0, 0] and jac["u_at_target"] == 0
    # u ≥ u* = u_min everywhere, u = u_min only at the target
    g = np.linspace(-3, 3, 301)
    Xg, Yg = np.meshgrid(g, g)
    u = law(Xg, Yg)
    assert u.min() == 0.0 and np.count_nonzero(u == 0.0) == 1
    # the same law at u_max: a problem with the range [−1, 0]
    upper = Problem(name="upper", system=p.system.__class__(
        A=p.system.A, B=p.system.B, b=p.system.b, C=p.system.C, u_min=-1.0, u_max=0.0, b_u=p.system.b_u),
        z_target=np.zeros(2), u_target=0.0, feedback_indices=(0, 1))
    lu = recommended_law(upper, train=False)
    assert family_mode(-1.0, 0.0, 0.0) == "upper"
    assert lu(0.0, 0.0) == 0.0 and lu(*np.random.default_rng(0).normal(size=(2, 100))).max() <= 0.0
    assert lu.certificate["kind"] == "local" and lu.certificate["ok"]


def test_not_a_closed_planar_subsystem_is_not_applicable() -> None:
    base = drone(1.0)
    open_loop = Problem(name="open", system=base.system, z_target=base.z_target, u_target=1.0,
                        feedback_indices=(0, 1))
    with pytest.raises(ValueError, match="not applicable: the feedback coordinates are not a closed planar"):
        recommended_law(open_loop)
    cert = certify_law_region(open_loop, recommended_law(base))
    assert cert.status == "not applicable" and "closed planar" in cert.message


def test_the_drone_keeps_its_path_and_law() -> None:
    p = drone(1.0)
    law = recommended_law(p)
    assert law.kind == "structured" and law.certificate["ok"] and "u_min" not in law.to_dict()
    res = synthesize(p, n_train=2, max_iter=0)
    assert res.path == "structured" and "path" not in res.to_dict()
    cert = certify_law_region(p, law)
    assert cert.kind == "global" and cert.ok and cert.verify().verified


def test_feedback_law_u_min_checks_and_json() -> None:
    p = PROBLEMS["interior"]()
    law = recommended_law(p, train=False)
    assert law.u_min == -0.5 and law.to_dict()["u_min"] == -0.5
    with pytest.raises(ValueError, match="u_min must be a finite number below u_max"):
        FeedbackLaw(name="x", kind="x", u_max=1.0, target=(0, 0), params={}, smoothness=1,
                    numpy_fn=lambda x, y: 0 * x, u_min=2.0)
    # a law leaving [u_min, u_max] on the low side is caught by check()
    low = FeedbackLaw(name="low", kind="x", u_max=3.0, target=(1.0, 0.0), params={}, smoothness=math.inf,
                      numpy_fn=lambda x, y: 1.0 - (x - 1.0) ** 2 - y**2, u_min=-0.5, u_target=1.0)
    chk = low.check(half_width=2.0)
    assert not chk.ok and "not inside [u_min, u_max]" in " ".join(chk.messages)
    with pytest.raises(ValueError, match="law 'u_min' must be"):
        law_from_dict(law.to_dict() | {"u_min": 5.0})


def test_cli_synthesize_on_the_rotor_documents_its_keys(tmp_path) -> None:
    import json as _json
    import sys

    from typer.testing import CliRunner

    from designkit.cli.main import app

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
    import cligen

    docs = {c.path: [k for k, _ in c.json_keys] for c in cligen.cli_commands() if c.has_json}
    doc = docs["designkit synthesize"]
    out = tmp_path / "rotor_law.json"
    result = CliRunner().invoke(app, ["synthesize", "--problem", "rotor", "--n-train", "4", "--max-iter", "5",
                                      "--n-eval", "0", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    data = _json.loads(result.stdout)
    assert set(data) == set(doc)
    assert data["path"] == "general" and data["certified"] is True
    assert data["region"]["kind"] == "sublevel set" and data["region"]["level"] > 0
    saved = _json.loads(out.read_text())
    assert saved["kind"] == "smooth_bounded" and saved["certificate"]["ok"] is True
    law = law_from_dict(saved)  # the stored certificate is not believed on load
    assert law.certificate is None and float(law(0.0, 0.0)) == 0.0
    bad = CliRunner().invoke(app, ["synthesize", "--problem", "rotor", "--engine", "fast", "--json"])
    assert bad.exit_code == 2 and "--engine" in bad.output
