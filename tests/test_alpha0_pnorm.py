"""Theorem 2's α₀ with Lemma 1 in ‖·‖_P (designkit.certificates.semiglobal, module docstring).

What is stated here, each against an independent computation:

* the paper's default (no family, no P) is the drone's chain bit for bit: the explicit paper
  family with P = I gives the same numbers, and both agree with the stored
  ``tests/data/certificate_drone_quick.json`` (10 significant digits);
* the P-norm constants are invariant under a change of coordinates z̃ = Sz (the rescaled drone,
  P̃ = S⁻ᵀS⁻¹ ≠ I): the same α₀;
* a reparametrized family K(α) = K₀ + (α/π)C' in the norm P = πI (numerical path, π is no simple
  rational) gives α₀ = π·α₀_paper for the same V and the same set B — an identity of the
  parametrization, not of the code;
* the P-norm Lemma 1 bound dominates the output error of the error dynamics integrated with
  scipy's DOP853 (rtol 1e−11) under a time-varying admissible input, for a family with
  P = diag(1, 2, 2), γ₀ = 1, c = 3/2 derived by hand;
* families and problems where the hypotheses fail are refused with the hypothesis named; the
  chain's verify() recomputes μ, c, k₁ and the injection from the problem and the family.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designkit.certificates.general import (
    general_design_verdict,
    theorem2_applicability,
    with_region_certificate,
)
from designkit.certificates.lemma1 import alpha_threshold, lemma1_bound
from designkit.certificates.semiglobal import pnorm_constants, semiglobal_certificate
from designkit.feedback import recommended_law
from designkit.observers import ConstantGainObserver
from designkit.observers.design import design_observer
from designkit.problems import drone, rotor
from designkit.problems.registry import load_problem
from designkit.report.context import ReportContext
from designkit.report.inputs import designed_alpha
from designkit.report.sections.semiglobal import section
from designkit.systems import Problem, StateAffineSystem

DATA = Path(__file__).parent / "data"
S = np.diag([2.0, 1.0, 1.0])  # z̃ = S z of tests/data/drone_scaled.toml


@pytest.fixture(scope="module")
def drone_pair():
    p = drone(1.0)
    law = recommended_law(p)
    return p, law, semiglobal_certificate(p, law, psi=2.0, level=25.0, quick=True)


@pytest.fixture(scope="module")
def scaled():
    q = load_problem(str(DATA / "drone_scaled.toml"))
    pap = ConstantGainObserver.paper(drone(1.0).system)
    fam = ConstantGainObserver(q.system, S @ pap.K0, S @ pap.K1, name="the paper's family, transported")
    Pt = np.linalg.inv(S).T @ np.linalg.inv(S)
    return q, fam, Pt


def test_default_is_the_paper_chain_bit_for_bit(drone_pair):
    """None/None is the paper's family in ‖·‖: identical to the explicit (K₀ = A'C', K₁ = C', P = I)."""
    p, law, sg = drone_pair
    ex = semiglobal_certificate(p, law, psi=2.0, level=25.0, quick=True,
                                observer=ConstantGainObserver.paper(p.system), P=np.eye(3))
    for k in ("alpha_0", "R", "tau", "dist", "m", "G", "k1", "c1", "mu", "injection", "levels"):
        assert getattr(ex, k) == getattr(sg, k), k
    assert (sg.k1, sg.c1, sg.mu, sg.injection) == (2.0, 2.0, 1.0, (2.0, 0.0))  # (8), Lemma 1
    assert sg.verify().verified and ex.verify().verified
    # the default keeps the JSON keys of certificate.json; the explicit family adds "pnorm"
    d = sg.to_dict()
    assert "pnorm" not in d and "pnorm" in ex.to_dict()
    assert ex.pnorm["checks"]["tolerance"] == "none (exact)"


def test_default_agrees_with_the_stored_drone_certificate(drone_pair):
    """The fixture (a real ``designkit report --quick``, B: ψ = 5, level 25) to its 10 digits."""
    p, law, _ = drone_pair
    fx = json.loads((DATA / "certificate_drone_quick.json").read_text())["semiglobal"]["data"]["certificate"]
    sg = semiglobal_certificate(p, law, psi=fx["psi"], level=fx["level"], quick=True)
    for k in ("alpha_0", "R", "tau", "dist", "m", "G", "k1", "c1"):
        assert math.isclose(getattr(sg, k), fx[k], rel_tol=1e-9), k


def test_rescaled_drone_has_the_same_alpha0(drone_pair, scaled):
    """Invariance of the P-norm chain under z̃ = Sz, S = diag(2, 1, 1).

    Ã = SAS⁻¹, B̃ = SBS⁻¹, C̃ = CS⁻¹, K̃(α) = SK(α), P̃ = S⁻ᵀS⁻¹ = diag(1/4, 1, 1), ε̃ = Sε.  Then
    ‖ε̃‖_P̃ = ‖ε‖, P̃K̃₁ = S⁻ᵀS⁻¹SC' = S⁻ᵀC' = C̃' (ν = 1), W̃ = C̃P̃⁻¹C̃' = CS⁻¹SSᵀS⁻ᵀC' = CC' = W,
    M̃₀ = SM₀S⁻¹ and P̃^{−1/2} = S (S diagonal), so W̃^{−1/2}C̃M̃₀P̃^{−1/2} = W^{−1/2}CM₀ (c is the
    same), and (K̃₀)_F = (SK₀)_F = (K₀)_F since S is the identity on F.  The feedback rows, the law,
    V and the annulus are those of the drone: every ingredient, hence α₀, is the same.
    """
    p, law, sg = drone_pair
    q, fam, Pt = scaled
    assert not np.allclose(Pt, np.eye(3))
    assert np.allclose(q.system.A, S @ p.system.A @ np.linalg.inv(S))
    assert np.allclose(q.system.C, p.system.C @ np.linalg.inv(S))
    pc = pnorm_constants(q, fam, Pt)
    assert (pc.W, pc.mu, pc.c, pc.injection, pc.nu) == (1.0, 1.0, 2.0, (2.0, 0.0), 1.0)
    assert pc.checks["tolerance"] == "none (exact)"
    sq = semiglobal_certificate(q, recommended_law(q), psi=2.0, level=25.0, quick=True,
                                observer=fam, P=Pt)
    assert sq.status == "ok", sq.message
    assert math.isclose(sq.alpha_0, sg.alpha_0, rel_tol=1e-9)
    v = sq.verify()
    assert v.verified, v.message
    assert "‖ẑ(0) − z(0)‖_P ≤ ψ" in sq.guarantee
    assert theorem2_applicability(q, fam, Pt)["applies"]


def test_reparametrized_family_scales_alpha0_by_pi(drone_pair):
    """P = πI, K(α) = A'C' + (α/π)C': the paper's member at α/π, so α₀ = π·α₀_paper.

    With the same V and the same initial errors (‖ε‖_P = √π‖ε‖, so ψ_P = √π ψ): PK₁ = C' (ν = 1),
    W = 1/π, μ = 1/π, c = ‖W^{−1/2}CM₀P^{−1/2}‖ = √π·2/√π = 2, k₁ = 2W^{1/2} = 2/√π, so
    k₁ψ_P = 2ψ and R, τ, the inequality k₁Gψ_P·b(αμ) ≤ m are the paper's at αμ = α/π.  The data
    are not simple rationals: the numerical path of the P-norm checks is the one exercised.
    """
    p, law, sg = drone_pair
    fam = ConstantGainObserver(p.system, p.system.A.T @ p.system.C.T, p.system.C.T / math.pi, name="α/π")
    sp_ = semiglobal_certificate(p, law, psi=2.0 * math.sqrt(math.pi), certificate=sg.lyapunov,
                                 observer=fam, P=math.pi * np.eye(3))
    assert sp_.status == "ok", sp_.message
    assert sp_.pnorm["checks"]["method"].startswith("numerical")
    assert math.isclose(sp_.mu, 1 / math.pi, rel_tol=1e-14) and math.isclose(sp_.c1, 2.0, rel_tol=1e-14)
    assert math.isclose(sp_.R, sg.R, rel_tol=1e-12)
    assert math.isclose(sp_.alpha_0, math.pi * sg.alpha_0, rel_tol=1e-9)
    assert sp_.verify().verified


def _hand_family(p: Problem) -> tuple[ConstantGainObserver, np.ndarray]:
    """P = diag(1, 2, 2), K₀ = (1/2, 1, 0)', K₁ = P⁻¹C' = e₁ on the drone.

    P(A − K₀C) = 2e₁₂ − (1/2)e₁₁ − 2e₂₁ (p₂k₁ = 2 = 2p₁ cancels the skew part) and PB + B'P = 0
    (p₂ = p₃, B skew on (2, 3)), so P M₀ + M₀'P = −e₁₁ = −γ₀C'C with γ₀ = 1 for every u.
    W = CP⁻¹C' = 1, μ = 1; CM₀(u) = (−1/2, 2, 0) (row 1 of B is 0), P^{−1/2} = diag(1, 2^{−1/2},
    2^{−1/2}): c = ‖(−1/2, √2, 0)‖ = 3/2; injection (K₀)_F = (1, 0).
    """
    fam = ConstantGainObserver(p.system, [[0.5], [1.0], [0.0]], [[1.0], [0.0], [0.0]], name="hand")
    return fam, np.diag([1.0, 2.0, 2.0])


def test_hand_family_constants_and_the_alpha0_inequality(drone_pair):
    p, law, sg = drone_pair
    fam, P = _hand_family(p)
    pc = pnorm_constants(p, fam, P, gamma0=1.0)
    assert (pc.W, pc.mu, pc.nu, pc.injection, pc.k) == (1.0, 1.0, 1.0, (1.0, 0.0), (1.0, 0.0))
    assert math.isclose(pc.c, 1.5, rel_tol=1e-15)
    with pytest.raises(ValueError, match="non-increasing"):
        pnorm_constants(p, fam, P, gamma0=1.5)  # γ₀ = 1 is the largest
    s = semiglobal_certificate(p, law, psi=2.0, certificate=sg.lyapunov, observer=fam, P=P, gamma0=1.0)
    assert s.status == "ok" and s.verify().verified
    # α₀ is the threshold of 1·G·ψ·sup_{t>τ}[e^{−αt} + 1.5(1 − e^{−αt})/α] ≤ m, on a dense t grid
    ts = np.linspace(s.tau, s.tau + 60.0, 300_001)

    def sup_b(a: float) -> float:
        return float(np.max(np.exp(-a * ts) * (1 - 1.5 / a) + 1.5 / a)) if a > 1.5 else 1.5 / a

    theta = s.m / (1.0 * s.G * 2.0)
    assert sup_b(s.alpha_0) <= theta * (1 + 1e-9)
    assert sup_b(0.99 * s.alpha_0) > theta
    # smaller injection and c than the paper's (k₁ = 2, c = 2) with the same V: a smaller α₀
    assert s.alpha_0 < sg.alpha_0


@pytest.mark.parametrize("alpha", [0.5, 4.0, 30.0])
def test_pnorm_lemma1_dominates_the_integrated_error(alpha):
    """w(t) = |Cε|/√W ≤ e^{−αμt}w(0) + cψ(1 − e^{−αμt})/(αμ) and ‖ε(t)‖_P ≤ ‖ε(0)‖_P = ψ (DOP853)."""
    p = drone(1.0)
    fam, P = _hand_family(p)
    pc = pnorm_constants(p, fam, P, gamma0=1.0)
    s = p.system

    def u_of(t: float) -> float:  # admissible, time-varying, hits both bounds
        return float(np.clip(1.3 * math.sin(2.1 * t) + 0.4 * math.cos(5.3 * t), s.u_min, s.u_max))

    def rhs(t: float, e: np.ndarray) -> np.ndarray:
        return fam.error_matrix(u_of(t), alpha) @ e

    rng = np.random.default_rng(7)
    ts = np.linspace(0.0, 8.0, 1601)
    a = alpha * pc.mu
    for _ in range(4):
        e0 = rng.normal(size=3)
        sol = solve_ivp(rhs, (0.0, 8.0), e0, t_eval=ts, method="DOP853", rtol=1e-11, atol=1e-13)
        psi = math.sqrt(e0 @ P @ e0)
        nP = np.sqrt(np.einsum("it,ij,jt->t", sol.y, P, sol.y))
        assert np.all(np.diff(nP) <= 1e-9 * psi)
        w = np.abs(s.C @ sol.y)[0] / math.sqrt(pc.W)
        bound = np.exp(-a * ts) * w[0] + pc.c * psi * (1 - np.exp(-a * ts)) / a
        assert np.all(w <= bound + 1e-9 * psi)
        tau = 0.25
        assert np.max(w[ts > tau]) / psi <= lemma1_bound(a, tau, pc.c) + 1e-9


def _leaky_problem() -> Problem:
    """The drone's matrices with ż₂ += z₁ and b = 0: rows F = (2, 3) of A involve z₁ ((ii) fails)."""
    A = np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    sysm = StateAffineSystem(A=A, B=B, b=np.zeros(3), C=np.array([[1.0, 0.0, 0.0]]), u_min=-1.0,
                             u_max=1.0, name="leaky drone")
    return Problem(name="leaky", system=sysm, z_target=np.array([1.0, 0.0, -1.0]), u_target=1.0,
                   feedback_indices=(1, 2))


def test_refusals_name_the_hypothesis(drone_pair):
    p, law, _ = drone_pair
    s = p.system
    bad_i = ConstantGainObserver(s, s.A.T @ s.C.T, [[1.0], [1.0], [0.0]], name="α into F")
    with pytest.raises(ValueError, match=r"\(i\) fails.*\(K₁\)_F"):
        semiglobal_certificate(p, law, psi=1.0, level=25.0, quick=True, observer=bad_i)
    app = theorem2_applicability(p, bad_i)
    assert not app["applies"] and app["reason"].startswith("not applicable") and "(K₁)_F" in app["reason"]
    lk = _leaky_problem()
    app = theorem2_applicability(lk, ConstantGainObserver.paper(lk.system))
    assert not app["applies"] and "(ii) fails" in app["reason"]
    fixed = ConstantGainObserver.fixed(s, [[3.0], [2.0], [0.0]])
    assert "fixed gain" in theorem2_applicability(p, fixed)["reason"]
    with pytest.raises(ValueError, match="fixed gain"):
        pnorm_constants(p, fixed)
    # PK₁ ≠ νC' in a norm that is not the family's
    with pytest.raises(ValueError, match="PK₁ ≠ νC'"):
        pnorm_constants(p, None, [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 1.0]])
    # K₀ = (−1, 2, 0)': P M₀ + M₀'P = +2e₁₁ — the error grows in ‖·‖
    grow = ConstantGainObserver(s, [[-1.0], [2.0], [0.0]], s.C.T, name="growing")
    with pytest.raises(ValueError, match="non-increasing"):
        pnorm_constants(p, grow)
    with pytest.raises(ValueError, match="positive definite"):
        pnorm_constants(p, None, -np.eye(3))


def test_rotor_is_not_applicable_K1_F():
    """The rotor's feedback reads every coordinate: any family K₁ = P⁻¹C' ≠ 0 has (K₁)_F ≠ 0."""
    r = rotor()
    fam = ConstantGainObserver(r.system, [[0.0], [2.0]], r.system.C.T, name="K₁ = C'")
    app = theorem2_applicability(r, fam)
    assert not app["applies"]
    assert "(i) fails — (K₁)_F ≠ 0" in app["reason"] and "all the coordinates" in app["reason"]
    fixed = ConstantGainObserver.fixed(r.system, [[0.0], [2.0]])
    app = theorem2_applicability(r, fixed, np.eye(2))
    assert not app["applies"] and "(K₁)_F ≠ 0" in app["reason"] and app["family_possible"] is False


def test_verify_recomputes_the_pnorm_constants(scaled, drone_pair):
    q, fam, Pt = scaled
    _, _, sg = drone_pair
    sq = semiglobal_certificate(q, recommended_law(q), psi=2.0, certificate=sg.lyapunov, observer=fam, P=Pt)
    assert sq.verify().verified
    for change in ({"mu": 2.0}, {"c1": 1.0}, {"k1": 1.0}, {"injection": (1.0, 0.0)},
                   {"P": np.diag([1.0, 1.0, 1.0])}, {"alpha_0": 0.9 * sq.alpha_0}):
        t = dataclasses.replace(sq, **change)
        assert not t.verify().verified, change
    assert dataclasses.replace(sq, alpha_0=2 * sq.alpha_0).verify().verified
    # the recomputation is the problem's: the paper's α₀ is not the rescaled one's by assumption
    assert math.isclose(alpha_threshold(m=sq.m, G=sq.G, psi=2.0, tau=sq.tau, k1=2.0, c1=2.0),
                        sq.alpha_0, rel_tol=1e-12)


# ---------------------------------------------------------------------------------------------
# the report with a designed family (the rescaled drone): observer K(α), α₀ in ‖·‖_P, the verdict


@pytest.fixture(scope="module")
def scaled_design():
    q = load_problem(str(DATA / "drone_scaled.toml"))
    d = design_observer(q)
    if d.family is None:
        pytest.skip(f"no family designed here: {d.family_reason}")
    return q, with_region_certificate(q, recommended_law(q)), d


def _ok_parts() -> dict:
    return {"observer": {"status": "certified", "verified": True, "decay_rate": 1.0, "message": ""},
            "law": {"verified": True, "message": ""},
            "local": {"ok": True, "kind": "exponential", "rate": 0.5, "message": ""}}


def test_report_family_semiglobal_and_verdict(scaled_design):
    """The family's α₀ decides design.certified: not certified at α ≤ α₀ (with the way out), else
    certified."""
    q, law, d = scaled_design
    ctx = ReportContext.designed(q, law, d, quick=True)
    fam = d.family_observer(q.system)
    a = float(d.family["alpha_default"])
    assert ctx.alpha == a and ctx.family is not None
    assert np.array_equal(ctx.observer.at(123.0), fam.at(a))  # every stage reads K(α)
    res = section(ctx)
    assert res.status == "ok", res.message
    t2 = res.data["theorem2"]
    assert t2["applies"] and t2["verified"] and res.claims[0].status == "PASS"
    a0 = t2["alpha_0"]
    parts = _ok_parts()
    claims = [{"id": "x", "status": "PASS"}]
    v = general_design_verdict(q, observer=parts["observer"], law=parts["law"], local=parts["local"],
                               claims=claims, theorem2=t2, alpha=a)
    assert v["alpha"] == a
    assert v["certified"] is (a > a0)
    if a <= a0:
        assert "--alpha > α₀" in v["message"]
    # above α₀ the same chain certifies the design (α₀ does not depend on α)
    ctx2 = ReportContext.designed(q, law, d, quick=True, alpha=1.1 * a0)
    t2b = section(ctx2).data["theorem2"]
    assert math.isclose(t2b["alpha_0"], a0, rel_tol=1e-12) and t2b["alpha_above_alpha_0"]
    v2 = general_design_verdict(q, observer=parts["observer"], law=parts["law"], local=parts["local"],
                                claims=claims, theorem2=t2b, alpha=1.1 * a0)
    assert v2["certified"] and "semi-globally" in v2["message"]


def test_designed_alpha_for_a_family_and_a_fixed_gain(scaled_design):
    q, _, d = scaled_design
    assert designed_alpha(q, None, d).value == float(d.family["alpha_default"])
    assert designed_alpha(q, 7.5, d).value == 7.5
    with pytest.raises(ValueError, match="alpha"):
        designed_alpha(q, -1.0, d)
    r = rotor()
    dr = design_observer(r)
    assert dr.family is None
    with pytest.raises(ValueError, match="--alpha applies"):
        designed_alpha(r, 2.0, dr)
    ch = designed_alpha(r, None, dr)
    assert ch.value is None and "fixed gain" in ch.reason and "no family" in ch.reason
