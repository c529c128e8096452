"""Observer-error LMIs: compared with numpy eigenvalues, exact sympy and tampered certificates."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from designkit.certificates.observer import (
    ObserverIdentityCertificate,
    PolytopeDualCertificate,
    certified_rate,
    decay_rate_lmi,
    paper_observer_certificate,
    polytope_dual_certificate,
    synthesize_gain,
)
from designkit.certificates.sos import exact_psd, qq_matrix
from designkit.observers import observer_error_matrix, paper_gain
from designkit.problems import drone


@pytest.fixture(scope="module")
def sys1():
    return drone(1.0).system


def _drone_M(alpha: float, u: float) -> np.ndarray:
    """A + uB − KC written from the paper's matrices (5) and K' = (α, 2, 0), not from the code."""
    A = np.array([[0, 2, 0], [0, 0, 0], [0, 0, 0]], float)
    B = np.array([[0, 0, 0], [0, 0, 1], [0, -1, 0]], float)
    K = np.array([[alpha], [2.0], [0.0]])
    C = np.array([[1.0, 0, 0]])
    return A + u * B - K @ C


def test_identity_10_exact_and_numeric(sys1):
    cert = paper_observer_certificate(sys1)
    a = sp.Symbol("alpha", positive=True)
    assert cert.verify().verified
    assert sp.simplify(cert.symmetric_part - sp.Matrix([[-a, 0, 0], [0, 0, 0], [0, 0, 0]])) == sp.zeros(3, 3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        al, u = rng.uniform(0.1, 20), rng.uniform(-1, 1)
        M = _drone_M(al, u)
        assert np.allclose(0.5 * (M + M.T), np.diag([-al, 0, 0]), atol=1e-14)


def test_identity_certificate_detects_a_wrong_claim(sys1):
    good = paper_observer_certificate(sys1)
    bad = ObserverIdentityCertificate(good.system_name, good.symmetric_part, -2 * good.expected, good.alpha,
                                      good.u, good.A, good.B, good.C)
    assert not bad.verify().verified


@pytest.mark.parametrize("u_max,alpha", [(1.0, 0.5), (1.0, 2.0), (1.0, 10.0), (2.0, 1.0), (0.5, 3.0)])
def test_decay_rate_matches_spectral_abscissa(u_max, alpha):
    s = drone(u_max).system
    c = decay_rate_lmi(s, paper_gain(s, alpha), [u_max])
    spec = -np.max(np.linalg.eigvals(_drone_M(alpha, u_max)).real)
    assert abs(c.decay_rate - spec) <= 1e-6 * spec
    assert c.decay_rate <= spec * (1 + 1e-9)  # a common-P rate never beats the spectrum
    v = c.verify()
    assert v.verified and v.margin == pytest.approx(c.decay_rate, rel=1e-9)


def test_certified_rate_is_that_of_p(sys1):
    M = _drone_M(2.0, 1.0)
    # P = I certifies exactly −½ λ_max(M + M') = 0 (identity (10))
    assert certified_rate(np.eye(3), [M]) == pytest.approx(0.0, abs=1e-12)
    # a P built from the real Jordan form certifies the spectral rate
    w, V = np.linalg.eig(M)
    T = np.column_stack([V[:, 0].real, V[:, 0].imag, V[:, 2].real]) if abs(w[0].imag) > 0 else None
    if T is None:
        T = np.column_stack([V[:, 1].real, V[:, 1].imag, V[:, 0].real])
    Ti = np.linalg.inv(T)
    P = Ti.T @ Ti
    assert certified_rate(P, [M]) == pytest.approx(-np.max(w.real), rel=1e-8)
    assert certified_rate(-np.eye(3), [M]) == -np.inf


def test_tampered_decay_rate_fails(sys1):
    c = decay_rate_lmi(sys1, paper_gain(sys1, 2.0), [1.0])
    from dataclasses import replace

    fake = replace(c, decay_rate=c.decay_rate * 1.01)
    assert not fake.verify().verified


def test_polytope_dual_exact(sys1):
    for a in (0.5, 5.0):
        c = polytope_dual_certificate(sys1, paper_gain(sys1, a))
        assert c.status == "infeasible" and not c.primal_feasible
        v = c.verify()
        assert v.verified
        # independent float check of the theorem of alternatives
        Z = [np.array([[float(sp.Rational(str(x))) for x in row] for row in Zi]) for Zi in c.to_dict()["Z"]]
        Ms = [_drone_M(a, -1.0), _drone_M(a, 1.0)]
        S = sum(M @ Zi + Zi @ M.T for M, Zi in zip(Ms, Z, strict=True))
        assert min(np.linalg.eigvalsh(S)) >= -1e-12
        assert all(min(np.linalg.eigvalsh(Zi)) >= -1e-12 for Zi in Z)
        assert sum(np.trace(Zi) for Zi in Z) == pytest.approx(1.0)
        # for any P ≻ 0 the pairing gives Σ⟨M'P + PM, Z⟩ = ⟨P, S⟩ ≥ 0: no strict decrease
        P = np.diag([1.0, 2.0, 3.0])
        assert sum(np.sum((M.T @ P + P @ M) * Zi) for M, Zi in zip(Ms, Z, strict=True)) >= -1e-12


def test_polytope_dual_tampered_and_feasible_case(sys1):
    c = polytope_dual_certificate(sys1, paper_gain(sys1, 1.0))
    # e₁e₁' at both vertices: S = Σ (M e₁e₁' + e₁e₁' M') has the (1,1) entry −2α·... < 0
    half = qq_matrix(np.diag([0.5, 0.0, 0.0]))
    bad = PolytopeDualCertificate(c.inputs, c.K, (half, half), "infeasible", "", 0.0, c.Ms)
    assert not bad.verify().verified
    # at the single observable input u_max a strictly decreasing P exists: no dual certificate
    single = polytope_dual_certificate(sys1, paper_gain(sys1, 1.0), inputs=[1.0])
    assert single.primal_feasible and not single.verify().verified


def test_exact_psd_agrees_with_eigenvalues():
    rng = np.random.default_rng(1)
    for n in (2, 4, 7):
        for _ in range(6):
            A = rng.integers(-3, 4, size=(n, n)).astype(float)
            Q = A @ A.T + rng.choice([-2.0, 0.0, 0.5]) * np.eye(n)
            ev = np.linalg.eigvalsh(Q)
            if abs(ev.min()) < 1e-9:
                continue
            assert exact_psd(qq_matrix(Q)).psd == (ev.min() > 0)
    # semidefinite (rank-deficient) with a zero pivot is PSD
    assert exact_psd(qq_matrix(np.diag([0.0, 1.0, 0.0]))).psd
    assert not exact_psd(qq_matrix(np.array([[0.0, 1.0], [1.0, 0.0]]))).psd


def test_gain_synthesis_rate_is_real(sys1):
    g = synthesize_gain(sys1, gain_bound=10.0)
    assert g.status == "optimal" and g.verify().verified
    M = observer_error_matrix(sys1, g.K, 1.0)
    spec = -np.max(np.linalg.eigvals(M).real)
    assert g.certificate.decay_rate <= spec * (1 + 1e-9)
    assert g.certificate.decay_rate > 1.0  # beats the paper's best rate 1 (α = 3) with ‖K‖ ≤ 10
    assert np.linalg.norm(g.K, 2) <= 10.0 * (1 + 1e-6)


def test_exact_gain_is_the_observer_gain_and_the_papers_k():
    # the sympy gain used by the exact certificates equals the numeric ConstantGainObserver at any α,
    # and for the drone it is K' = (α, 2, 0) of Section 2.2 (typed here, independently of the code)
    from designkit.certificates.base import exact_gain
    from designkit.observers import ConstantGainObserver

    s = drone(1.0).system
    obs = ConstantGainObserver.paper(s)
    a = sp.Symbol("alpha", positive=True)
    K = exact_gain(obs, a)
    assert K == sp.Matrix([a, 2, 0])
    for av in (0.3, 1.0, 7.25):
        np.testing.assert_array_equal(np.array(K.subs(a, av), dtype=float), obs.at(av))
    fixed = ConstantGainObserver.fixed(s, [[1.5], [-2.0], [0.25]])
    assert exact_gain(fixed, a) == sp.Matrix([sp.Rational(3, 2), -2, sp.Rational(1, 4)])
