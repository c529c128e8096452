"""The dissipation bound of designkit.certificates.dissipation, each inequality on its own.

* step (ii): κ_ψ is the sharp growth constant — brute force over e ∈ (0, ψ] — and the cell upper
  bound dominates it for every (g, ℓ) inside the cell's bounds, the branch point included;
* step (iii)–(iv): α₀ = ψ²/(2Σδ_j/κ_j) against exact rational arithmetic (fractions);
* step (i): ∫₀^T ε₁² dt = (‖ε(0)‖² − ‖ε(T)‖²)/(2α) along (7) integrated by scipy (DOP853,
  rtol 1e-11) from the paper's matrices, written out here independently of the simulator;
* the certified κ_j dominate κ_ψ(∂W/∂x̃, −L_f W) at dense samples of every band, and along a
  scipy trajectory dW/dt ≤ κ_j ε₁² whenever W is in band j, and each band crossing needs
  δ_j ≤ κ_j ∫ ε₁² over it;
* trajectories from B at α = α₀ never leave D_{k+1};
* verify() passes, and a tampered ingredient (a cell's g or ℓ, a κ_j, α₀, ψ) makes it fail.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from designkit.certificates.dissipation import (
    band_alpha0,
    dissipation_certificate,
    kappa_psi,
    kappa_upper,
)
from designkit.certificates.feedback_field import XT, YT, feedback_field
from designkit.feedback import recommended_law
from designkit.problems import drone


@pytest.fixture(scope="module")
def setup():
    p = drone(1.0)
    law = recommended_law(p)
    dc = dissipation_certificate(p, law, psi=1.0, level=25.0, outer_ratio=2.0)
    assert dc.status == "ok", dc.message
    return p, law, dc


# -- step (ii) -----------------------------------------------------------------------------------


def test_kappa_psi_is_the_sharp_growth_constant():
    rng = np.random.default_rng(3)
    e = np.linspace(1e-6, 1.0, 200_001)
    for _ in range(200):
        g = rng.uniform(-20, 20)
        ell = rng.uniform(0.05, 20)
        psi = rng.uniform(0.1, 3.0)
        k1 = rng.choice([1.0, 2.0, 3.5])
        kap = float(kappa_psi(g, ell, psi, k1))
        es = e * psi
        brute = float(np.max((-ell + k1 * abs(g) * es) / es**2))
        # the brute-force maximum over a grid can only be below the supremum, and close to it
        assert brute <= kap + 1e-9 * max(1.0, abs(kap))
        assert brute >= kap - 1e-3 * max(1.0, abs(kap))
        # never above the unconstrained AM–GM constant (k1 g)²/(4ℓ)
        assert kap <= (k1 * g) ** 2 / (4 * ell) * (1 + 1e-12)
    assert kappa_psi(1.0, 0.0, 1.0) == math.inf
    # ℓ ≥ k1|g|ψ: W cannot grow for |ε₁| ≤ ψ
    assert kappa_psi(1.0, 2.5, 1.0) < 0


def test_kappa_upper_dominates_inside_the_cell_bounds():
    rng = np.random.default_rng(4)
    G = rng.uniform(0, 30, 4000)
    L = rng.uniform(0.01, 30, 4000)
    psi = 1.3
    G[:50] = L[:50] / psi  # the branch point k1 G ψ = 2 L exactly (k1 = 2)
    up = kappa_upper(G, L, psi)
    for _ in range(5):
        g = G * rng.uniform(0, 1, G.shape) * rng.choice([-1, 1], G.shape)
        ell = L * rng.uniform(1, 3, L.shape)
        assert np.all(kappa_psi(g, ell, psi) <= up)
    assert np.all(kappa_psi(G, L, psi) <= up)
    # tight at the bounds: the upper bound is the value there up to rounding
    assert np.allclose(up, kappa_psi(G, L, psi), rtol=1e-12, atol=1e-12)


# -- steps (iii)–(iv) ----------------------------------------------------------------------------


def test_band_alpha0_against_exact_fractions():
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        edges = np.cumsum(rng.uniform(0.1, 5.0, n + 1)) + 10
        kap = rng.uniform(0.5, 200.0, n)
        kap[rng.random(n) < 0.1] = np.inf
        if not np.any(np.isfinite(kap)):
            kap[0] = 3.0
        psi = float(rng.uniform(0.2, 4))
        a0, phi = band_alpha0(edges, kap, psi)
        phi_exact = sum((Fraction(float(edges[j + 1])) - Fraction(float(edges[j])))
                        / Fraction(float(kap[j])) for j in range(n) if math.isfinite(kap[j]))
        a_exact = Fraction(psi) ** 2 / (2 * phi_exact)
        assert Fraction(phi) <= phi_exact
        assert Fraction(a0) > a_exact                      # strict: α = α₀ satisfies α > ψ²/(2Φ)
        assert float((Fraction(a0) - a_exact) / a_exact) < 1e-8
    assert band_alpha0([1.0, 2.0, 3.0], [5.0, -1.0], 1.0)[0] == 0.0   # a band that cannot be crossed
    assert band_alpha0([1.0, 2.0], [np.inf], 1.0)[0] == math.inf
    one, _ = band_alpha0([40.0, 80.0], [100.0], 1.0)
    assert one == pytest.approx(100.0 / (2 * 40.0), rel=1e-8)          # the hint: κψ²/(2δ)
    with pytest.raises(ValueError, match="edges"):
        band_alpha0([2.0, 1.0], [1.0], 1.0)
    with pytest.raises(ValueError, match="psi"):
        band_alpha0([1.0, 2.0], [1.0], -1.0)


# -- step (i) and the inequalities along trajectories ---------------------------------------------


def _loop_rhs(p, law, alpha):
    """(7) written out from the matrices of (5) and K = (αI + A')C' (not the simulator's code)."""
    A, B, C = p.system.A, p.system.B, p.system.C
    b = p.system.b.reshape(-1)
    K = (alpha * np.eye(3) + A.T) @ C.T

    def rhs(t, y):
        z, zh = y[:3], y[3:6]
        u = float(law(np.array([zh[1]]), np.array([zh[2]]))[0])
        dz = A @ z + u * (B @ z) + b
        dzh = A @ zh + u * (B @ zh) + b - (K @ (C @ (zh - z))).reshape(-1)
        e1 = (C @ (zh - z))[0]
        return np.concatenate([dz, dzh, [e1 * e1]])

    return rhs


def _start(p, w, eps):
    z = np.array([0.0, w[0] - eps[1], w[1] - eps[2]])
    z[0] = z[1] ** 2 + z[2] ** 2
    zh = np.array([z[0] + eps[0], w[0], w[1]])
    return z, zh


@pytest.mark.parametrize("alpha", [0.05, 0.8, 6.0])
def test_dissipation_identity_integral_of_eps1_squared(setup, alpha):
    p, law, _ = setup
    z, zh = _start(p, (3.0, 2.0), (0.6, -0.5, 0.4))
    T = 40.0
    sol = solve_ivp(_loop_rhs(p, law, alpha), (0, T), np.concatenate([z, zh, [0.0]]),
                    method="DOP853", rtol=1e-11, atol=1e-12)
    y = sol.y[:, -1]
    e0 = np.linalg.norm(zh - z) ** 2
    eT = np.linalg.norm(y[3:6] - y[:3]) ** 2
    assert y[6] == pytest.approx((e0 - eT) / (2 * alpha), rel=1e-7, abs=1e-10)
    assert y[6] <= e0 / (2 * alpha) * (1 + 1e-9)   # equality up to ‖ε(T)‖² ≥ 0 and round-off


def _w_functions(dc):
    ff = feedback_field(dc.problem)
    W = dc.lyapunov.V
    Wx, Wy = sp.diff(W, XT), sp.diff(W, YT)
    fW = sp.lambdify([XT, YT], W, "numpy")
    fWx = sp.lambdify([XT, YT], Wx, "numpy")
    fWy = sp.lambdify([XT, YT], Wy, "numpy")
    f0 = sp.lambdify([XT, YT], list(ff.f0), "numpy")
    f1 = sp.lambdify([XT, YT], list(ff.f1), "numpy")
    return fW, fWx, fWy, f0, f1


def _band_of(dc, w):
    return np.clip(np.searchsorted(dc.edges, w, side="right") - 1, 0, len(dc.kappas) - 1)


def test_certified_kappas_dominate_dense_samples_of_the_bands(setup):
    p, law, dc = setup
    fW, fWx, fWy, f0, f1 = _w_functions(dc)
    c_in, c_out = dc.levels
    rng = np.random.default_rng(6)
    t1, t2 = p.feedback_target
    rho = np.sqrt(rng.uniform(c_in / 2, 2 * c_out, 400_000))
    phi = rng.uniform(0, 2 * np.pi, rho.size)
    x, y = t1 + rho * np.sin(phi), t2 + rho * np.cos(phi)
    w = fW(x, y)
    keep = (w >= c_in) & (w <= c_out)
    x, y, w = x[keep], y[keep], w[keep]
    assert x.size > 50_000
    u = law(x, y)
    a0, a1 = f0(x, y), f1(x, y)
    fx = np.broadcast_to(a0[0], x.shape) + u * np.broadcast_to(a1[0], x.shape)
    fy = np.broadcast_to(a0[1], x.shape) + u * np.broadcast_to(a1[1], x.shape)
    gx, gy = fWx(x, y), fWy(x, y)
    ell = -(gx * fx + gy * fy)
    assert np.all(ell > 0)
    kap = kappa_psi(gx, ell, dc.psi, dc.k1)
    j = _band_of(dc, w)
    assert np.all(kap <= dc.kappas[j])
    # and not wildly conservative: the sampled maximum of every band within 25 % of κ_j
    for b in range(len(dc.kappas)):
        sel = j == b
        assert kap[sel].max() >= 0.75 * dc.kappas[b]


def test_growth_bound_and_band_crossings_along_a_trajectory(setup):
    p, law, dc = setup
    fW, fWx, fWy, f0, f1 = _w_functions(dc)
    c_in, c_out = dc.levels
    # start on ∂D_k (the inner boundary of the annulus) with ‖ε(0)‖ = ψ, in the direction the
    # adversarial search found worst (it climbs to W ≈ 0.7 c_out)
    from designkit.analysis.adversarial import states_from_params

    zz, zzh = states_from_params(p, dc.lyapunov, dc.psi, np.array([[0.903, 1, 1, -1.905, -0.565]]))
    z, zh = zz[0], zzh[0]
    assert fW(zh[1], zh[2]) == pytest.approx(c_in, rel=1e-9)
    alpha = 0.05
    sol = solve_ivp(_loop_rhs(p, law, alpha), (0, 30), np.concatenate([z, zh, [0.0]]),
                    method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
    t = np.linspace(0, 30, 60_001)
    Y = sol.sol(t)
    xs, ys = Y[4], Y[5]
    e1 = Y[3] - Y[0]
    w = fW(xs, ys)
    assert np.max(w) <= c_out                       # bounded, as the certificate says at any α ≥ α₀...
    u = law(xs, ys)
    a0, a1 = f0(xs, ys), f1(xs, ys)
    fx = np.broadcast_to(a0[0], xs.shape) + u * np.broadcast_to(a1[0], xs.shape)
    fy = np.broadcast_to(a0[1], xs.shape) + u * np.broadcast_to(a1[1], xs.shape)
    wdot = fWx(xs, ys) * (fx - dc.k1 * e1) + fWy(xs, ys) * fy
    inn = (w >= c_in) & (w <= c_out)
    assert inn.sum() > 1000
    j = _band_of(dc, w[inn])
    assert np.all(wdot[inn] <= dc.kappas[j] * e1[inn] ** 2 + 1e-9)
    # each band crossed upwards (last time at c_j before the first time at c_{j+1}) needs
    # δ_j ≤ κ_j ∫ ε₁² over the crossing
    I = Y[6]
    crossed = 0
    for b in range(len(dc.kappas)):
        hit = np.flatnonzero(w >= dc.edges[b + 1])
        if not hit.size:
            break
        s2 = hit[0]
        below = np.flatnonzero(w[:s2] <= dc.edges[b])
        if not below.size:
            continue
        s1 = below[-1]
        crossed += 1
        delta = dc.edges[b + 1] - dc.edges[b]
        assert delta <= dc.kappas[b] * (I[s2] - I[s1]) * (1 + 1e-6)
    assert crossed >= 2


def test_trajectories_from_B_at_alpha0_stay_in_D_k_plus_1(setup):
    from designkit.analysis.adversarial import bounded_check, random_params, states_from_params

    p, law, dc = setup
    x = random_params(96, seed=11, boundary_fraction=0.75)
    z0, zh0 = states_from_params(p, dc.lyapunov, dc.psi, x)
    res = bounded_check(p, law, dc, dc.alpha_0, z0, zh0, engine="numpy", t_max=240.0)
    assert np.all(res["code"] != 0)
    assert np.all(res["peak"] <= 1.0)
    assert np.all(res["eps_nonincreasing"])


# -- verify and tampering -------------------------------------------------------------------------


def test_verify_passes_and_every_tampered_ingredient_fails(setup):
    p, law, dc = setup
    v = dc.verify()
    assert v.verified, v.message
    assert v.margin >= 0
    j = int(np.argmax(dc.kappas))
    k = dc.kappas.copy()
    k[j] *= 0.9
    assert not dataclasses.replace(dc, kappas=k).verify().verified
    # the cell that defines κ_j: lower its |∂W/∂x̃| bound, or raise its ℓ bound
    ann = np.flatnonzero(dc.classes == 2)
    crit = ann[np.argmax(dc.kappa_cell[ann])]
    g = dc.g_sup.copy()
    g[crit] *= 0.8
    kc = dc.kappa_cell.copy()
    kc[crit] = kappa_upper(g[crit:crit + 1], dc.ell_inf[crit:crit + 1], dc.psi)[0]
    bad = dataclasses.replace(dc, g_sup=g, kappa_cell=kc)
    assert not bad.verify().verified
    ell = dc.ell_inf.copy()
    ell[crit] *= 1.5
    assert not dataclasses.replace(dc, ell_inf=ell).verify().verified
    assert not dataclasses.replace(dc, alpha_0=dc.alpha_0 * 0.99).verify().verified
    assert not dataclasses.replace(dc, psi=dc.psi * 1.05).verify().verified


def test_bad_input_is_a_named_value_error(setup):
    p, law, dc = setup
    with pytest.raises(ValueError, match="psi"):
        dissipation_certificate(p, law, psi=-1.0, level=25.0)
    with pytest.raises(ValueError, match="n_bands"):
        dissipation_certificate(p, law, psi=1.0, lyapunov=dc.lyapunov, n_bands=0)
    with pytest.raises(ValueError, match="outer_ratio"):
        dissipation_certificate(p, law, psi=1.0, level=25.0, outer_ratio=0.5)
    with pytest.raises(ValueError, match="level"):
        dissipation_certificate(p, law, psi=1.0)
    with pytest.raises(ValueError, match="psi"):
        dc.alpha_0_for(0.0)
