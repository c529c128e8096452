"""The centre-case region certificate (designkit.certificates.centre_region), checked independently.

* c₄ equals 2 l₁, l₁ the first Lyapunov coefficient by the Guckenheimer–Holmes formula (exact
  sympy derivatives of the field in normal coordinates, no homological equations): on a
  hand-made polynomial weak focus (where V̇ = −2ρ⁴ exactly) and on the rotor's rational law;
* the homological identities hold exactly and the degree-0…3 coefficients of D·V̇ vanish, with
  D·V̇ recomputed here from the problem's matrices and the law's closed form;
* the certified region: V̇ < 0 at random points of K (numpy field of the problem), and
  trajectories from ∂K integrated by scipy's DOP853 (rtol 1e−10) stay in K with V decreasing;
* an unstable weak focus (c₄ > 0) is refused with the reason; an edited certificate (level raised,
  V or c₄ changed) fails ``verify()``; the JSON round trip re-verifies; the stored V is parsed,
  never evaluated.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import designkit.report.build as build_mod
import designkit.report.inputs as inputs_mod
from designkit.certificates.centre_region import (
    D1,
    D2,
    centre_certificate_from_dict,
    centre_focus_data,
    certify_centre_region,
    parse_polynomial,
)
from designkit.feedback import recommended_law
from designkit.feedback.smooth_bounded import bound_weak_focus_c4, smooth_bounded_law
from designkit.feedback.weak_focus import lie_derivative, solve_homological
from designkit.problems import load_problem

X, Y = sp.symbols("x y", real=True)
XT, YT = sp.symbols("xt yt", real=True)
PROBLEM = "tests/data/rotor_target_at_umin.toml"
# a law of the bound family for the rotor with u ∈ [0, 2] (trained with the c₄ constraint; fixed here)
THETA = (0.4473741554404811, -0.03821785499378562, -7.5397975228887635, -1.1862030702192365,
         0.0720028189710309, -0.3952354058677953, 1.0622345202201866, -0.09442914274823945,
         -0.6939186682502916, 0.23720128594984796)


def gh_l1(F: sp.Expr, G: sp.Expr, omega: sp.Expr) -> sp.Expr:
    """Guckenheimer & Holmes (3.4.11): ẋ = −ωy + F, ẏ = ωx + G, derivatives at the origin."""
    at = {X: 0, Y: 0}

    def d(e: sp.Expr, *v: sp.Symbol) -> sp.Expr:
        return sp.diff(e, *v).subs(at)

    return (sp.Rational(1, 16) * (d(F, X, X, X) + d(F, X, Y, Y) + d(G, X, X, Y) + d(G, Y, Y, Y))
            + (d(F, X, Y) * (d(F, X, X) + d(F, Y, Y)) - d(G, X, Y) * (d(G, X, X) + d(G, Y, Y))
               - d(F, X, X) * d(G, X, X) + d(F, Y, Y) * d(G, Y, Y)) / (16 * omega))


@pytest.fixture(scope="module")
def rotor_centre():
    p = load_problem(PROBLEM)
    law = smooth_bounded_law(p, THETA)
    return p, law, certify_centre_region(p, law)


def test_c4_is_twice_l1_on_a_hand_made_weak_focus() -> None:
    r2 = X**2 + Y**2
    for sign in (-1, 1):
        f = (-Y + sign * X * r2, X + sign * Y * r2)
        J = sp.Matrix([[0, -1], [1, 0]])
        f3 = [sp.expand(f[0] + Y), sp.expand(f[1] - X)]
        hom = solve_homological(J, [0, 0], f3, (X, Y))
        assert hom["c4"] == 2 * gh_l1(f3[0], f3[1], 1) == 2 * sign
        V = hom["V2"] + hom["V3"] + hom["V4"]
        assert sp.expand(V - r2) == 0
        assert sp.expand(lie_derivative(V, f, (X, Y)) - 2 * sign * r2**2) == 0  # V̇ = ∓2ρ⁴ exactly


def test_c4_is_twice_l1_on_the_rotor_law() -> None:
    p = load_problem(PROBLEM)
    law = smooth_bounded_law(p, THETA)
    # the closed loop of (9) from the problem's matrices: ẋ₁ = x₂ + u(x₂ + 1), ẋ₂ = −x₁ − u x₁
    s = p.system
    A, B, bu = (sp.Matrix(np.atleast_2d(m).tolist()).applyfunc(sp.nsimplify) for m in (s.A, s.B, s.b_u))
    u = law.sympy(XT, YT)
    z = sp.Matrix([XT, YT])
    f = A * z + u * (B * z + bu.T)
    # J = [[0, 1], [−1, 0]]: x = δ₂, y = δ₁ gives ẋ = −y, ẏ = x (ω = 1) and V₂ = x² + y²
    F = f[1].subs({XT: Y, YT: X}, simultaneous=True) + Y
    G = f[0].subs({XT: Y, YT: X}, simultaneous=True) - X
    l1 = gh_l1(F, G, 1)
    data = centre_focus_data(p, law)
    assert data["P"] == sp.eye(2)
    assert data["c4"] == sp.nsimplify(2 * l1) and data["c4"] < 0
    wf = bound_weak_focus_c4(p)
    assert wf["c4"].subs(dict(zip(wf["symbols"], [sp.Rational(v) for v in THETA], strict=True))) == data["c4"]


def test_the_homological_identities_and_low_orders_hold_exactly() -> None:
    p = load_problem(PROBLEM)
    law = smooth_bounded_law(p, THETA)
    d = centre_focus_data(p, law)
    J, sym = d["J"], (D1, D2)
    lin = (J[0, 0] * D1 + J[0, 1] * D2, J[1, 0] * D1 + J[1, 1] * D2)
    assert lie_derivative(d["V2"], lin, sym) == 0
    assert sp.expand(lie_derivative(d["V3"], lin, sym) + lie_derivative(d["V2"], d["f2"], sym)) == 0
    assert sp.expand(lie_derivative(d["V4"], lin, sym) + lie_derivative(d["V2"], d["f3"], sym)
                     + lie_derivative(d["V3"], d["f2"], sym) - d["c4"] * d["V2"] ** 2) == 0
    # D·V̇ recomputed here: u = N/D from the law's closed form, the field from the problem
    num, den = sp.fraction(sp.together(law.sympy(XT, YT).subs({XT: D1, YT: D2})))
    d0 = den.subs({D1: 0, D2: 0})
    fld = [(D2 * den + num * (D2 + 1)) / d0, (-D1 * den - num * D1) / d0]
    W = sp.Poly(sp.expand(lie_derivative(d["V"], fld, sym)), D1, D2)
    low = {m: c for m, c in W.terms() if sum(m) <= 3}
    assert not low
    quart = sp.Add(*[c * D1**m[0] * D2**m[1] for m, c in W.terms() if sum(m) == 4])
    assert sp.expand(quart - d["c4"] * d["V2"] ** 2) == 0


def _field(p, law):
    s = p.system
    A, B, bu, b = s.A, s.B, s.b_u, s.b

    def f(_t, x):
        u = float(law(x[0], x[1]))
        return A @ x + u * (B @ x + bu) + b

    return f


def test_the_certified_region_decreases_V_and_is_invariant(rotor_centre) -> None:
    p, law, cert = rotor_centre
    assert cert.status == "certified" and cert.level > 0 and cert.rho0 > 0
    v = cert.verify()
    assert v.verified and v.margin > 0, v.message
    V = parse_polynomial(cert.V)
    fV = sp.lambdify((D1, D2), [V, sp.diff(V, D1), sp.diff(V, D2)], "numpy")
    f = _field(p, law)
    H = cert.grid["h0"] * cert.grid["nx"] / 2
    rng = np.random.default_rng(3)
    d = rng.uniform(-H, H, size=(200000, 2))
    Vv, gx, gy = fV(d[:, 0], d[:, 1])
    inside = (Vv <= cert.level) & (np.abs(d).max(axis=1) > 0)
    assert inside.sum() > 500 and np.all(cert.contains(d[inside]))
    fx = np.array([f(0, x) for x in d[inside][:3000]])
    vdot = gx[inside][:3000] * fx[:, 0] + gy[inside][:3000] * fx[:, 1]
    assert np.all(vdot < 0)
    # ∂K: bisection on rays for V = c, then DOP853; V(t) never increases and K is never left
    for phi in np.linspace(0, 2 * np.pi, 6, endpoint=False):
        e = np.array([np.cos(phi), np.sin(phi)])
        lo, hi = 0.0, H
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fV(*(mid * e))[0] <= cert.level else (lo, mid)
        x0 = lo * e
        sol = solve_ivp(f, (0, 40.0), x0, method="DOP853", rtol=1e-10, atol=1e-14, dense_output=True)
        assert sol.success
        xs = sol.sol(np.linspace(0, 40.0, 4001))
        Vt = np.asarray(fV(xs[0], xs[1])[0], float)
        assert np.all(np.diff(Vt) <= 1e-12 * cert.level) and Vt[-1] < 0.9 * Vt[0]
        assert np.all(Vt <= cert.level * (1 + 1e-9)) and np.all(np.abs(xs).max(axis=0) < H)


def test_an_unstable_weak_focus_is_refused() -> None:
    p = load_problem(PROBLEM)
    for theta in ((1.0, 0.0, 1 / 3, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0),   # hand-made: c₄ = +8
                  (1.805995162, -1.204298839, -0.2205323479, 0.07205084366, -1.365267295,   # the
                   -0.5813047326, 1.37059218, -0.1894921054, -0.04840637598, 0.3923548295)):  # untrained-
        law = smooth_bounded_law(p, theta)                                                 # constraint
        cert = certify_centre_region(p, law)                                               # optimum
        assert cert.status == "failed" and "unstable weak focus" in cert.message
        assert float(sp.Rational(cert.c4)) > 0 and not cert.verify().verified
    interior = load_problem("tests/data/feedback_interior_asymmetric.toml")
    out = certify_centre_region(interior, recommended_law(interior, train=False))
    assert out.status == "not applicable" and "not a centre" in out.message


def test_edited_certificates_fail_and_the_json_round_trip_verifies(rotor_centre) -> None:
    p, law, cert = rotor_centre
    assert not dataclasses.replace(cert, level=2 * cert.level).verify().verified
    assert not dataclasses.replace(cert, V=cert.V + " + d1**3/1000").verify().verified
    assert not dataclasses.replace(cert, V=f"2*({cert.V})").verify().verified
    assert not dataclasses.replace(cert, c4=str(2 * sp.Rational(cert.c4))).verify().verified
    assert not dataclasses.replace(cert, rho0=4 * cert.rho0).verify().verified
    data = json.loads(json.dumps(cert.to_dict(cells=True)))
    assert centre_certificate_from_dict(p, law, data).verify().verified
    data["level"] = 3 * data["level"]
    assert not centre_certificate_from_dict(p, law, data).verify().verified
    with pytest.raises(ValueError, match="lacks the key 'leaves'"):
        centre_certificate_from_dict(p, law, {k: v for k, v in data.items() if k != "leaves"})


@pytest.mark.parametrize("text", ["__import__('os').system('true')", "d1.real", "x + d1", "d1**d2",
                                  "d1/d2", "[d1]", "d1**40", "1.5*d1"])
def test_the_stored_V_is_parsed_never_evaluated(text: str) -> None:
    with pytest.raises(ValueError):
        parse_polynomial(text)
    assert parse_polynomial("3*d1**2/4 - d1*d2 + (d2 - 1)**2 - 1") == (
        sp.Rational(3, 4) * D1**2 - D1 * D2 + D2**2 - 2 * D2)


def test_the_report_on_a_target_at_u_min_is_verified(tmp_path, monkeypatch) -> None:
    # the family's untrained start (c₄ = 2·centre_c4_bound by construction) keeps this test short;
    # `designkit report --problem tests/data/rotor_target_at_umin.toml --quick` trains it (measured run)
    monkeypatch.setattr(inputs_mod, "recommended_law",
                        lambda problem, **kw: recommended_law(problem, train=False))
    res = build_mod.build_report(problem=PROBLEM, out=tmp_path / "r", quick=True, jobs=1)
    cert = res.certificate
    assert res.exit_code == 0, cert["not_verified_because"]
    assert cert["design"]["certified"] is True
    kind = cert["design"]["law"]["certified_region"]["kind"]
    assert kind == "sublevel set of a quartic weak-focus Lyapunov function"
    lyap = cert["lyapunov"]["data"]
    assert lyap["verified"] and cert["local_stability"]["data"]["kind"] == "centre"
    assert lyap["sampled"]["negative"] and lyap["sampled"]["n"] == 1000
    # the inscribed ellipse (plots, initial states) lies in K = {δ ∈ S : V ≤ c}
    reg = cert["design"]["law"]["certified_region"]
    V = sp.lambdify((D1, D2), parse_polynomial(reg["V"]), "numpy")
    P, cE = np.array(reg["inscribed_ellipse"]["P"]), reg["inscribed_ellipse"]["c"]
    w, U = np.linalg.eigh(P)
    th = np.linspace(0, 2 * np.pi, 720)
    pts = (np.sqrt(cE) * np.stack([np.cos(th), np.sin(th)], 1)) @ (U @ np.diag(w**-0.5) @ U.T)
    assert np.all(V(pts[:, 0], pts[:, 1]) <= reg["level"])
    assert np.all(np.abs(pts) <= reg["square_half_width"])
    # the simulations start inside the certified region and move towards z* (algebraically, not
    # exponentially: a weak focus), u within the bounds
    sim = cert["simulations"]["data"]
    r0 = np.linalg.norm(np.array(sim["z0"]), axis=1)
    assert sim["u_within_bounds"] and np.all(np.array(sim["final_distance_to_target"]) < r0)
    # …at the certified weak focus's rate: the report's convergence claim is the decay law
    # V₂(T) ≤ 2·V₂(0)/(1 − c₄V₂(0)T) (tests/test_weak_focus_simulation.py checks the rule itself)
    wf = sim["weak_focus"]
    assert wf is not None and wf["c4"] < 0
    conv = next(c for c in cert["claims"] if c["id"] == "simulations_converge")
    assert conv["status"] == "PASS", conv
    assert np.all(np.array(wf["V2_T"]) <= wf["margin"] * np.array(wf["V2_predicted"]))
