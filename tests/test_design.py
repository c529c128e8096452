"""The design verdict, the paper's chain against tampering, and Figure 2's u = 0 crossings.

* a design is certified exactly when α ≥ α₀ for its B (every ingredient checking); the largest
  certified ψ at a given α is the boundary of {ψ : α₀(ψ) ≤ α} (checked on both sides);
* the paper's Lemma 1 chain (SemiGlobalCertificate.verify) fails when m, G or τ is tampered with;
* along Figure 2's trajectory a law of the paper's family with a > 0 never reaches u = 0
  (u ≥ a by construction) while a = −1 crosses it at α = 0.5: at each reported time u changes
  sign between the neighbouring samples (the law evaluated independently on the observer state).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from designkit.certificates.design import design_verdict, largest_certified_psi
from designkit.certificates.dissipation import dissipation_certificate
from designkit.certificates.semiglobal import semiglobal_certificate
from designkit.feedback import maillot_law, recommended_law
from designkit.problems import drone
from designkit.simulation import simulate
from designkit.simulation.crossings import FIGURE2_X0, FIGURE2_ZHAT0, figure2_crossings


@pytest.fixture(scope="module")
def certs():
    p = drone(1.0)
    law = recommended_law(p)
    sg = semiglobal_certificate(p, law, psi=2.0, level=25.0, outer_ratio=2.0)
    dc = dissipation_certificate(p, law, psi=2.0, level=25.0)   # the report's B and its own W
    return p, law, sg, dc


def test_design_certified_iff_alpha_at_least_alpha0(certs):
    p, law, sg, dc = certs
    v = dc.verify()
    assert v.verified, v.message
    assert 0.5 < dc.alpha_0 < 3.0
    good = design_verdict(dc, 3.0, verdict=v, alpha_0_paper=sg.alpha_0)
    assert good.certified, good.message
    assert all(x["ok"] for x in good.ingredients.values())
    d = good.to_dict()
    assert d["certified"] and d["alpha_ge_alpha_0"] and d["alpha_0_paper"] == sg.alpha_0
    assert design_verdict(dc, dc.alpha_0, verdict=v).certified          # α = α₀ is covered
    bad = design_verdict(dc, 0.5, verdict=v)
    assert not bad.certified and "not certified" in bad.message
    assert bad.to_dict()["smallest_certified_alpha"] == dc.alpha_0
    psi_star = bad.largest_psi
    assert psi_star is not None and psi_star < dc.psi
    assert dc.alpha_0_for(psi_star) <= 0.5 < dc.alpha_0_for(psi_star * (1 + 1e-4))
    assert largest_certified_psi(dc, 3.0) > dc.psi
    # an ingredient that does not check makes the design uncertified whatever α
    broken = dataclasses.replace(dc, alpha_0=dc.alpha_0 / 2)
    assert not design_verdict(broken, 3.0).certified


def test_paper_chain_verify_fails_on_tampered_m_G_tau(certs):
    _, _, sg, _ = certs
    assert sg.verify().verified
    for change in ({"m": sg.m * 1.5}, {"G": sg.G * 0.7}, {"tau": sg.tau * 1.5}):
        assert not dataclasses.replace(sg, **change).verify().verified, change


def test_figure2_crossings_need_a_law_with_negative_inputs():
    p = drone(1.0)
    rec = figure2_crossings(p, {"a=0.1": maillot_law(p), "a=-1": maillot_law(p, a=-1.0)},
                            alphas=(0.5,), t_final=30.0, n_points=3001)
    pos, neg = rec
    assert not pos["crosses"] and pos["u_min"] >= 0.1 - 1e-12
    assert neg["crosses"] and neg["u_min"] < 0
    law = maillot_law(p, a=-1.0)
    tr = simulate(p, law, 0.5, x0=FIGURE2_X0, zhat0=FIGURE2_ZHAT0, t_final=30.0, n_points=3001)
    u = law(tr.zhat[:, 1], tr.zhat[:, 2])
    for t in neg["u_zero_times"]:
        k = int(np.searchsorted(tr.t, t))
        assert u[k - 1] * u[k] <= 0
