"""Interval arithmetic and the cell Lyapunov certificates, checked against independent mathematics.

* every interval enclosure contains the exact value (mpmath, 60 digits) at random points of the box;
* V₀ = x̄² + ȳ² is not strict for the structured laws (L_f V₀ = 2x̄(1 − r u) = 0 on {x̄ ≥ 0});
* for the constructed W, the certified m and G are compared with dense sampling of the polar closed
  form Ẇ = 2x̄κ(1 + μh) + μh'(ρ²u + ȳκ), κ = 1 − r u (a formula the engine never uses): the samples
  must never beat the bounds;
* a tampered certificate must fail ``verify()``.
"""

from __future__ import annotations

import dataclasses
import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from designkit.certificates.cells import CellLyapunovCertificate, certify_lyapunov_cells
from designkit.certificates.feedback_field import XT, YT
from designkit.certificates.intervals import Interval, compile_interval, compile_mpmath_iv
from designkit.certificates.strict import h_range, harmonic_h_range, strict_lyapunov_candidate
from designkit.certificates.strict_search import certify_strict_lyapunov
from designkit.feedback import maillot_law, smooth_step_law
from designkit.problems import drone

EXPR = (XT**3 - sp.Rational(1, 3) * XT * YT + sp.sqrt(XT**2 + (YT + 1) ** 2) * (YT + 1)
        + sp.Rational(7, 10) * XT**2 * YT**2 - (XT + YT) ** -2)


@settings(max_examples=60, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(1e-9, 2), st.floats(1e-9, 2),
       st.integers(0, 2**31))
def test_interval_enclosure_contains_exact_values(x, y, wx, wy, seed):
    xlo, xhi, ylo, yhi = x, x + wx, y, y + wy
    f = compile_interval([EXPR], [XT, YT])
    enc = f(Interval(np.array([xlo]), np.array([xhi])),
            Interval(np.array([ylo]), np.array([yhi])))[0]
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(xlo, xhi, 20), rng.uniform(ylo, yhi, 20)])
    pts = np.vstack([pts, [[xlo, ylo], [xhi, yhi], [xlo, yhi], [xhi, ylo]]])
    mpmath.mp.dps = 60
    g = sp.lambdify([XT, YT], EXPR, "mpmath")
    for px, py in pts:
        if abs(px + py) < 1e-6:
            continue
        val = g(mpmath.mpf(float(px)), mpmath.mpf(float(py)))
        assert mpmath.mpf(enc.lo[0]) <= val <= mpmath.mpf(enc.hi[0])


def test_outward_rounding_contains_exact_sum_and_sqrt():
    a = Interval.point(np.array([0.1]))
    b = Interval.point(np.array([0.2]))
    s = a + b
    exact = mpmath.mpf(0.1) + mpmath.mpf(0.2)  # exact at 60 digits
    mpmath.mp.dps = 60
    assert s.lo[0] < s.hi[0]
    assert mpmath.mpf(s.lo[0]) <= exact <= mpmath.mpf(s.hi[0])
    r = Interval.point(np.array([2.0])).sqrt()
    assert mpmath.mpf(r.lo[0]) <= mpmath.sqrt(2) <= mpmath.mpf(r.hi[0])
    # x² of an interval straddling 0 is [0, max²], never negative
    q = Interval(np.array([-1.0]), np.array([2.0])).sqr()
    assert q.lo[0] == 0.0 and q.hi[0] >= 4.0


def test_mpmath_backend_agrees_in_containment():
    from mpmath import iv
    f = compile_mpmath_iv([EXPR], [XT, YT])
    out = f(iv.mpf([0.5, 0.7]), iv.mpf([1.0, 1.3]))[0]
    g = sp.lambdify([XT, YT], EXPR, "mpmath")
    for px in np.linspace(0.5, 0.7, 5):
        for py in np.linspace(1.0, 1.3, 5):
            assert out.a <= g(mpmath.mpf(px), mpmath.mpf(py)) <= out.b


def test_h_range_brackets_dense_values():
    phi = np.linspace(0, 2 * np.pi, 200_001)
    for beta in (0.1, 0.5, 0.9):
        lo, hi = h_range(beta)
        h = np.cos(phi) - 0.5 * beta * np.sin(2 * phi)
        assert lo <= h.min() and h.max() <= hi
        assert hi - h.max() < 1e-3 and h.min() - lo < 1e-3
    c = [0.3, -0.2, 0.1, 0.05, -0.04, 0.02]
    lo, hi = harmonic_h_range(c)
    h = sum(c[2 * j - 2] * np.cos(j * phi) + c[2 * j - 1] * np.sin(j * phi) for j in (1, 2, 3))
    assert lo <= h.min() and h.max() <= hi and hi - h.max() < 1e-3


@pytest.mark.parametrize("lawf", [maillot_law, smooth_step_law])
def test_V0_is_not_strict_for_structured_laws(lawf):
    p = drone(1.0)
    law = lawf(p)
    cert = certify_lyapunov_cells(p, law, XT**2 + (YT + 1) ** 2, (9.0, 16.0))
    assert cert.status == "not_strict"
    assert cert.m == 0.0
    # the witness lies in the closed right half-plane, where L_f V0 = 2 x̄ (1 - r u) = 0
    assert cert.witness is not None and cert.witness[0] >= 0


def _polar(problem, law, xb, yb, coeffs):
    """Ẇ = 2x̄κ(1 + h) + h'(ρ²u + ȳκ), κ = 1 − r u, and ∂W/∂x̄ = 2x̄(1 + h) + h'ȳ for
    W = ρ²(1 + h(φ)), x̄ = ρ sin φ, ȳ = ρ cos φ, h = Σ a_j cos jφ + b_j sin jφ (by hand)."""
    r = problem.r
    rho = np.hypot(xb, yb)
    phi = np.arctan2(xb, yb)
    u = law(xb, yb - r)
    kap = 1 - r * u
    h = np.zeros_like(phi)
    hp = np.zeros_like(phi)
    for j in range(1, len(coeffs) // 2 + 1):
        a, b = coeffs[2 * j - 2], coeffs[2 * j - 1]
        h += a * np.cos(j * phi) + b * np.sin(j * phi)
        hp += j * (b * np.cos(j * phi) - a * np.sin(j * phi))
    wdot = 2 * xb * kap * (1 + h) + hp * (rho**2 * u + yb * kap)
    wx = 2 * xb * (1 + h) + hp * yb
    return wdot, wx, (rho**2) * (1 + h)


@pytest.mark.parametrize("lawf,u_max", [(maillot_law, 1.0), (smooth_step_law, 2.0)])
def test_strict_certificate_bounds_dominate_dense_samples(lawf, u_max):
    p = drone(u_max)
    law = lawf(p)
    r = p.r
    cert = certify_strict_lyapunov(p, law, level=16 * r * r, psi=0.5)
    assert cert.status == "verified_bound", cert.message
    coeffs = cert.data["harmonics"]
    c_in, c_out = cert.levels
    rng = np.random.default_rng(3)
    L = math.sqrt(c_out / (1 + cert.data["h_range"][0]))
    xb, yb = rng.uniform(-L, L, (2, 400_000))
    _, _, Wp = _polar(p, law, xb, yb, coeffs)
    W = sp.lambdify([XT, YT], cert.V, "numpy")(xb, yb - r)
    np.testing.assert_allclose(W, Wp, rtol=1e-9, atol=1e-9)  # the Cartesian W is ρ²(1 + h(φ))
    inside = (W >= c_in) & (W <= c_out)
    assert inside.sum() > 10_000
    wd, wx, _ = _polar(p, law, xb[inside], yb[inside], coeffs)
    assert np.max(wd) <= -cert.m  # dense samples never beat the certified m
    assert np.max(np.abs(wx)) <= cert.G
    # and the bounds are not vacuous: within 30 % of the sampled extremes
    assert cert.m >= 0.7 * (-np.max(wd))
    assert cert.G <= 1.3 * np.max(np.abs(wx))
    v = cert.verify()
    assert v.verified, v.message


def test_tampered_certificate_fails_verification():
    p = drone(1.0)
    cert = certify_strict_lyapunov(p, maillot_law(p), level=9.0, psi=1.0, quick=True)
    assert cert.status == "verified_bound"
    bad = dataclasses.replace(cert, m=cert.m_sampled * 1.5)
    v = bad.verify()
    assert not v.verified
    leaves = cert.leaves.copy()
    leaves = leaves[1:]  # a hole in the cover
    assert not dataclasses.replace(cert, leaves=leaves, classes=cert.classes[1:],
                                   lfv_hi=cert.lfv_hi[1:], vx_abs=cert.vx_abs[1:]).verify().verified


def test_bad_input_is_a_clear_error():
    p = drone(1.0)
    law = maillot_law(p)
    with pytest.raises(ValueError, match="levels"):
        certify_lyapunov_cells(p, law, None, (5.0, 2.0))
    with pytest.raises(ValueError, match="xt, yt"):
        certify_lyapunov_cells(p, law, sp.Symbol("q") ** 2, (1.0, 2.0))
    with pytest.raises(ValueError, match="beta"):
        strict_lyapunov_candidate(p, 0.1, 1.5)
    assert isinstance(certify_lyapunov_cells(p, law, XT**2 + (YT + 1) ** 2, (1.0, 2.0)),
                      CellLyapunovCertificate)


def test_feedback_field_reads_the_injection_from_the_observer():
    # (9) for the drone: f₀ = (1, 0), f₁ = (ỹ, −x̃); the injection (K)_idx = (2, 0) of K' = (α, 2, 0)
    from designkit.certificates.feedback_field import feedback_field
    from designkit.observers import ConstantGainObserver

    p = drone(1.0)
    ff = feedback_field(p)
    assert ff.f0 == (1, 0) and ff.f1 == (YT, -XT) and ff.inj == (2.0, 0.0)
    s = p.system
    assert feedback_field(p, ConstantGainObserver.fixed(s, [[4.0], [3.0], [0.0]])).inj == (3.0, 0.0)
    # an α-dependent injection into the feedback coordinates is refused (Section 3.3 needs k₁ fixed)
    bad = ConstantGainObserver(s, K0=[[0.0], [2.0], [0.0]], K1=[[1.0], [1.0], [0.0]])
    with pytest.raises(ValueError, match="depends on α"):
        feedback_field(p, bad)
