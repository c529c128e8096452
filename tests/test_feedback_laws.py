"""FeedbackLaw views of the built-in and structured laws: bounds, NaN-free CasADi derivatives,
agreement of the numpy / CasADi / sympy / kernel / interval views, smoothness, bad input."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from designkit.feedback import (
    FeedbackLaw,
    law_from_dict,
    load_law,
    maillot_law,
    recommended_law,
    save_law,
    smooth_step_law,
    structured_law,
)
from designkit.feedback.laws import maillot_band_margin
from designkit.feedback.structured import THETA_START
from designkit.problems import drone


def _laws(u_max: float) -> list[FeedbackLaw]:
    p = drone(u_max)
    return [maillot_law(p), maillot_law(p, a=-u_max, eps=0.5), smooth_step_law(p),
            smooth_step_law(p, k=1, w=1.0), structured_law(u_max, THETA_START), recommended_law(p)]


LAWS = [(um, i) for um in (1.0, 2.5) for i in range(6)]


def _grid(law: FeedbackLaw) -> tuple[np.ndarray, np.ndarray]:
    """Grid in (x̃, ỹ) including the switching lines x̄ = 0, x̄ = −ε (± band margin) and the target."""
    r = law.r
    xs = list(np.linspace(-10 * r, 10 * r, 41)) + [0.0, -1e-300, 1e-300, -1e-12, 1e-12]
    if law.kind == "maillot":
        eps = law.params["eps"]
        d = maillot_band_margin(eps)
        xs += [-eps, -eps + 1e-12, -eps - 1e-12, -d, -eps + d, -d * (1 + 1e-9), -eps / 2]
    if law.kind == "smooth_step":
        xs += [-law.params["w"] * r]
    ys = list(np.linspace(-10 * r, 10 * r, 21)) + [-r]
    X, Y = np.meshgrid(np.array(xs), np.array(ys))
    return X.ravel(), Y.ravel()


@pytest.mark.parametrize("u_max, i", LAWS)
def test_casadi_view_nan_free_with_two_derivatives_and_equal_to_numpy(u_max, i):
    law = _laws(u_max)[i]
    z = ca.SX.sym("z", 2)
    u = law.casadi(z[0], z[1])
    g = ca.gradient(u, z)
    H = ca.hessian(u, z)[0]
    F = ca.Function("F", [z], [u, g, H]).map(1)
    X, Y = _grid(law)
    vals = [F(ca.DM([x, y])) for x, y in zip(X, Y, strict=True)]
    U = np.array([float(v[0]) for v in vals])
    G = np.array([np.array(v[1]).ravel() for v in vals])
    HH = np.array([np.array(v[2]).ravel() for v in vals])
    assert np.all(np.isfinite(U)) and np.all(np.isfinite(G)) and np.all(np.isfinite(HH))
    # the CasADi view clips the paper's transition where it is within e^{-40} of 0 or 1
    np.testing.assert_allclose(U, law(X, Y), rtol=0, atol=1e-15 * u_max)


@pytest.mark.parametrize("u_max, i", LAWS)
def test_bounded_equal_u_max_on_right_half_plane_and_below_on_left(u_max, i):
    law = _laws(u_max)[i]
    assert law.check().ok
    r = law.r
    rng = np.random.default_rng(3)
    xr = rng.uniform(0, 20 * r, 500)
    y = rng.uniform(-20 * r, 20 * r, 500)
    np.testing.assert_array_equal(law(xr, y), u_max)  # u = u_max on {x̄ ≥ 0}
    # strictly below u_max on {x̄ < 0}; in floating point only where u_max − u exceeds one ulp (the
    # paper's law is flat to all orders at x̄ = 0: at x̄ = −1e−3 r, u_max − u ≈ e^{−1000} rounds to 0)
    ul = law(-rng.uniform(max(0.05 * r, 0.1), 20 * r, 500), y)
    assert np.all(ul < u_max) and np.all(ul >= -u_max)
    assert np.all(law(-rng.uniform(0, 1e-3 * r, 500), y) <= u_max)
    # V̇ = 2x̄(ũ ỹ + 1) − 2ȳ u x̃ along (9) with x̄ = x̃, ȳ = ỹ + r is ≤ 0 everywhere
    xt = rng.uniform(-10 * r, 10 * r, 2000)
    yt = rng.uniform(-10 * r, 10 * r, 2000)
    uu = law(xt, yt)
    vdot = 2 * xt * (uu * yt + 1) + 2 * (yt + r) * (-uu * xt)
    assert np.all(vdot <= 1e-12 * (1 + np.abs(xt)))


@pytest.mark.parametrize("u_max, i", LAWS)
def test_sympy_and_kernel_views_agree_with_numpy(u_max, i):
    law = _laws(u_max)[i]
    r = law.r
    rng = np.random.default_rng(4)
    X = np.concatenate([rng.uniform(-10 * r, 10 * r, 60), [-0.3 * r, -1.5 * r, 0.0]])
    Y = np.concatenate([rng.uniform(-10 * r, 10 * r, 60), [-r, 2 * r, 0.0]])
    xt, yt = sp.symbols("xt yt", real=True)
    expr = law.sympy(xt, yt)
    if law.kind in ("smooth_step", "structured"):  # Piecewise of rational pieces
        assert isinstance(expr, sp.Piecewise)
        assert all(v.is_rational_function(xt, yt) for v, _ in expr.args)
    f = sp.lambdify((xt, yt), expr, "mpmath")
    us = np.array([float(f(x, y)) for x, y in zip(X, Y, strict=True)])
    np.testing.assert_allclose(us, law(X, Y), rtol=1e-12, atol=1e-13 * u_max)
    ns: dict = {}
    exec(law.kernel_source, {"math": math}, ns)  # noqa: S102 - the simulator compiles the same text
    p = np.array(law.kernel_params)
    uk = np.array([ns["law_u"](float(x), float(y), p) for x, y in zip(X, Y, strict=True)])
    np.testing.assert_allclose(uk, law(X, Y), rtol=1e-13, atol=1e-14 * u_max)


@pytest.mark.parametrize("u_max, i", LAWS)
def test_interval_enclosure_contains_sampled_values(u_max, i):
    law = _laws(u_max)[i]
    r = law.r
    rng = np.random.default_rng(5)
    n = 300
    c = rng.uniform(-8 * r, 8 * r, (n, 2))
    c[:40, 0] = rng.uniform(-0.05 * r, 0.05 * r, 40)  # boxes straddling x̄ = 0
    w = rng.uniform(0, 0.5 * r, (n, 2)) * (rng.uniform(size=(n, 1)) < 0.9)
    lo, hi = law.interval(c[:, 0] - w[:, 0], c[:, 0] + w[:, 0], c[:, 1] - w[:, 1], c[:, 1] + w[:, 1])
    assert np.all(lo <= hi) and np.all(lo >= -u_max) and np.all(hi <= u_max)
    s = rng.uniform(-1, 1, (n, 25, 2))
    xs = c[:, None, 0] + s[..., 0] * w[:, None, 0]
    ys = c[:, None, 1] + s[..., 1] * w[:, None, 1]
    us = law(xs, ys)
    assert np.all(us >= lo[:, None]) and np.all(us <= hi[:, None])
    # point boxes give a tight enclosure
    plo, phi = law.interval(c[:, 0], c[:, 0], c[:, 1], c[:, 1])
    assert np.max(phi - plo) < 1e-9 * u_max


def test_structured_law_is_c2_not_c3_at_the_switching_line():
    law = recommended_law(drone(1.0))
    z = ca.SX.sym("z", 2)
    H = ca.Function("H", [z], [ca.hessian(law.casadi(z[0], z[1]), z)[0]])
    y = -0.4

    def uxx(x: float) -> float:
        return float(np.array(H(ca.DM([x, y])))[0, 0])

    # u ≡ u_max on x̄ ≥ 0, so all second derivatives vanish on the right ...
    assert np.max(np.abs(np.array(H(ca.DM([1e-4, y]))))) < 1e-12
    # ... and u_xx(−h) → 0 like h (C²), with u_xx(−h)/h tending to a non-zero limit: the third
    # derivative jumps at x̄ = 0 (u − u_max ≈ −2u_max T, T ∝ m³), so u is not C³
    q = [uxx(-h) / h for h in (1e-3, 1e-4, 1e-5)]
    assert abs(uxx(-1e-6)) < 1e-3
    assert min(abs(v) for v in q) > 1.0
    assert abs(q[1] - q[2]) < 0.02 * abs(q[2])


def test_values_the_formulas_fix():
    p = drone(2.0)
    r = p.r
    # smooth step: t = 1 at x̄ = −w r, so s = 1/2 and u = 0
    assert abs(float(smooth_step_law(p, k=3, w=0.3)(-0.3 * r, 5.0))) < 1e-15
    # paper's law: g = 1/(x̄+ε) + 1/x̄ = 0 at x̄ = −ε/2, so u = (a + u_max)/2
    assert abs(float(maillot_law(p, a=0.1, eps=2.0)(-1.0, 0.0)) - (0.1 + 2.0) / 2) < 1e-14
    # scaling (x̃, ỹ, t, u) ↦ (x̃/r, ỹ/r, t/r, u r): u_{u_max}(x̃, ỹ) = u_max · u_1(x̃/r, ỹ/r)
    l1, l2 = recommended_law(drone(1.0)), recommended_law(p)
    rng = np.random.default_rng(6)
    x, y = rng.uniform(-5, 5, (2, 100))
    np.testing.assert_allclose(l2(x, y), 2.0 * l1(2.0 * x, 2.0 * y), rtol=1e-12, atol=1e-14)


def test_json_round_trip_and_law_files(tmp_path):
    for law in _laws(1.5):
        back = law_from_dict(json.loads(json.dumps(law.to_dict())))
        x, y = np.random.default_rng(7).uniform(-6, 6, (2, 50))
        np.testing.assert_array_equal(back(x, y), law(x, y))
        assert back.kind == law.kind and back.smoothness == law.smoothness
    path = tmp_path / "law.json"
    save_law(recommended_law(drone(1.0)), path)
    assert load_law(path).params["theta"] == recommended_law(drone(1.0)).params["theta"]
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_law(bad)
    bad.write_text(json.dumps({"kind": "structured", "u_max": 1.0, "params": {"theta": [1, 2]}}))
    with pytest.raises(ValueError, match="theta must have 10 entries"):
        load_law(bad)
    with pytest.raises(FileNotFoundError):
        load_law(tmp_path / "missing.json")


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda: maillot_law(1.0, a=1.0), "a must lie in"),
        (lambda: maillot_law(1.0, eps=0.0), "eps must be"),
        (lambda: smooth_step_law(1.0, k=2.5), "k must be a positive integer"),
        (lambda: smooth_step_law(1.0, w=-1), "w must be"),
        (lambda: structured_law(1.0, [0.0] * 9), "theta must have 10"),
        (lambda: structured_law(1.0, [math.nan] * 10), "theta must be finite"),
        (lambda: structured_law(1.0, [0, 0, 0, 0, 80, 0, 0, 0, 0, 0]), "exponent"),
        (lambda: structured_law(0.0), "u_max"),
        (lambda: law_from_dict({"kind": "nope", "u_max": 1, "params": {}}), "unknown law kind"),
        (lambda: law_from_dict({"kind": "maillot", "params": {}}), "lacks the key 'u_max'"),
    ],
)
def test_bad_parameters_raise_clear_value_errors(make, fragment):
    with pytest.raises(ValueError) as info:
        make()
    assert fragment in str(info.value)


def _custom(fn) -> FeedbackLaw:
    return FeedbackLaw(name="custom", kind="custom", u_max=1.0, target=(0.0, -1.0), params={},
                       smoothness=math.inf, numpy_fn=fn)


def test_check_reports_unbounded_nonfinite_and_wrong_target_value():
    unbounded = _custom(lambda x, y: 1.0 + 0.0 * x + 0.01 * np.maximum(0, y))
    res = unbounded.check()
    assert not res.ok and any("u_max" in m for m in res.messages)
    nonfinite = _custom(lambda x, y: np.where(x > 3, np.nan, 1.0))
    assert not nonfinite.check().ok
    wrong_target = _custom(lambda x, y: np.full(np.broadcast(x, y).shape, 0.5))
    res = wrong_target.check()
    assert not res.ok and any("u(target)" in m for m in res.messages)


@pytest.mark.parametrize("k", [1, 2])
def test_check_rejects_an_overclaimed_smoothness_class(k):
    # t^k with t = max(0, −x̄/(w r)) has a jump of its k-th derivative at x̄ = 0: it is C^{k−1} only
    true = smooth_step_law(1.0, k=k)
    assert true.check().ok
    lie = FeedbackLaw(name="overclaimed", kind="custom", u_max=1.0, target=(0.0, -1.0), params={},
                      smoothness=k, numpy_fn=true.numpy_fn, casadi_fn=true.casadi_fn)
    res = lie.check()
    assert not res.ok and any(f"order {k} jumps" in m for m in res.messages)


def test_structured_enclosure_on_the_right_half_plane_and_on_huge_boxes():
    law = recommended_law(drone(2.0))
    # u ≡ u_max on {x̄ ≥ 0}: the enclosure of a box there is u_max up to the outward padding
    lo, hi = law.interval(np.array([0.0, 1.0]), np.array([3.0, 2.0]), np.array([-5.0, 1.0]),
                          np.array([5.0, 9.0]))
    assert np.all(hi == 2.0) and np.all(lo >= 2.0 - 1e-12)
    # overflow inside the formula must end in the trivial, still rigorous, bound — not NaN
    with np.errstate(all="raise"):
        lo, hi = law.interval(np.array([-1e200]), np.array([1e200]), np.array([-1e200]), np.array([1e200]))
    assert lo[0] == -2.0 and hi[0] == 2.0


def test_centred_structured_law_is_the_translate_of_the_drone_one():
    base = structured_law(2.0, THETA_START)
    moved = structured_law(2.0, THETA_START, center=(0.7, 1.1))
    assert moved.target == (0.7, 1.1) and moved.check().ok
    rng = np.random.default_rng(8)
    a, b = rng.uniform(-4, 4, (2, 200))
    # x̄ = x̃ − x̃*, ȳ = ỹ − ỹ*: u_moved(x̃* + x̄, ỹ* + ȳ) = u_base(x̄, −r + ȳ)
    np.testing.assert_allclose(moved(0.7 + a, 1.1 + b), base(a, -0.5 + b), rtol=1e-12, atol=1e-13)
    xt, yt = sp.symbols("xt yt", real=True)
    f = sp.lambdify((xt, yt), moved.sympy(xt, yt), "mpmath")
    ns: dict = {}
    exec(moved.kernel_source, {"math": math}, ns)  # noqa: S102
    for x, y in zip(0.7 + a[:20], 1.1 + b[:20], strict=True):
        assert abs(float(f(x, y)) - float(moved(x, y))) < 1e-12
        assert abs(ns["law_u"](x, y, np.array(moved.kernel_params)) - float(moved(x, y))) < 1e-13
    lo, hi = moved.interval(0.7 + a - 0.1, 0.7 + a + 0.1, 1.1 + b - 0.1, 1.1 + b + 0.1)
    assert np.all(lo <= moved(0.7 + a, 1.1 + b)) and np.all(moved(0.7 + a, 1.1 + b) <= hi)
    back = law_from_dict(json.loads(json.dumps(moved.to_dict())))
    assert back.target == (0.7, 1.1)
    with pytest.raises(ValueError, match="center"):
        structured_law(1.0, center=(0.0, math.inf))


def test_law_from_dict_in_a_fresh_process_knows_the_builtin_families():
    """law_from_dict relies on designkit/feedback/__init__.py having registered the built-in
    families (no function-local import): importing only designkit.feedback.law must suffice."""
    import subprocess
    import sys

    code = (
        "from designkit.feedback.law import law_from_dict\n"
        "from designkit.feedback.structured import THETA_START\n"
        "a = law_from_dict({'kind': 'maillot', 'u_max': 2.0, 'params': {}})\n"
        "b = law_from_dict({'kind': 'structured', 'u_max': 1.0, 'params': {'theta': list(THETA_START)}})\n"
        "print(a.kind, a.u_max, b.kind)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         timeout=300)
    assert out.stdout.split() == ["maillot", "2.0", "structured"]


def test_recommended_law_is_a_new_frozen_object_with_its_certificate():
    import dataclasses

    p = drone(1.0)
    law = recommended_law(p)
    assert law.certificate is not None and law.certificate["ok"]
    assert law.name == "designkit recommended (synthesized C² structured law)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        law.name = "x"  # type: ignore[misc]
    # the law rebuilt from the shipped data is not touched by recommended_law: it keeps its own name
    from designkit.feedback.recommended import shipped_law_data

    data = dict(shipped_law_data())
    data["certificate"] = None
    plain = law_from_dict(data)
    assert plain.certificate is None and plain.name != law.name
    assert plain.params["theta"] == law.params["theta"]
    # a certificate read from a file is never believed (issue 17): law_from_dict drops it, and
    # re-deriving it for the problem gives the same verdict
    back = law_from_dict(json.loads(json.dumps(law.to_dict(), default=str)))
    assert back.certificate is None
    from designkit.feedback.gas import half_plane_gas_certificate

    assert half_plane_gas_certificate(drone(1.0), back) == law.certificate
