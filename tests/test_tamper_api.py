"""``verify()`` binds what a certificate reports to what it checks (issue 17, API side).

For each certificate type, a public field is perturbed with :func:`dataclasses.replace` so that
the statement it carries becomes false; ``verify()`` must then say not verified.  Perturbations
that keep it true (P → 2P, a lower rate, a smaller m, a larger G) still verify.  Falsity is shown
independently where it is not evident (scipy's generalized eigenvalues for a rate).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import eigh

from designkit.certificates.observer import decay_rate_lmi
from designkit.observers import ConstantGainObserver
from designkit.problems import drone

PROBLEM = drone(1.0)
S = PROBLEM.system
K3 = ConstantGainObserver.paper(S).at(3.0)


@pytest.fixture(scope="module")
def rate_cert():
    return decay_rate_lmi(S, K3, [S.u_max])  # one input: rate ≈ 1 (on ±u_max it is 0, the singular polytope)


def _rate(P: np.ndarray, K: np.ndarray, us) -> float:
    return min(-0.5 * float(np.max(eigh((M := S.A + u * S.B - K @ S.C).T @ P + P @ M, P, eigvals_only=True)))
               for u in us)


def test_the_decay_rate_certificate_verifies(rate_cert) -> None:
    assert rate_cert.verify().verified


@pytest.mark.parametrize("name", ["gain swapped", "M swapped", "rate raised", "inputs moved", "bound forged"])
def test_decay_rate_tampering(rate_cert, name: str) -> None:
    c = rate_cert
    if name == "gain swapped":
        K2 = ConstantGainObserver.paper(S).at(0.5)
        t = dataclasses.replace(c, K=K2)
        assert _rate(np.asarray(c.P), K2, c.inputs) < c.decay_rate - 1e-6  # false for that K
    elif name == "M swapped":
        t = dataclasses.replace(c, Ms=tuple(M - np.eye(3) for M in c.Ms))
    elif name == "rate raised":
        t = dataclasses.replace(c, decay_rate=c.decay_rate + 0.1)
    elif name == "inputs moved":
        t = dataclasses.replace(c, inputs=(0.0,))
    else:
        t = dataclasses.replace(c, upper_bound=c.upper_bound + 1.0)
    assert not t.verify().verified, name


def test_decay_rate_true_perturbations_still_verify(rate_cert) -> None:
    assert dataclasses.replace(rate_cert, P=2 * np.asarray(rate_cert.P)).verify().verified
    assert dataclasses.replace(rate_cert, decay_rate=rate_cert.decay_rate / 2).verify().verified


@pytest.fixture(scope="module")
def sos_cert():
    from designkit.certificates.lyapunov import sos_lyapunov
    from designkit.feedback import recommended_law

    cert = sos_lyapunov(PROBLEM, recommended_law(PROBLEM), degree=4)
    if not cert.verify().verified:
        pytest.skip(f"no verified degree-4 SOS certificate here: {cert.message}")
    return cert


@pytest.mark.parametrize("name", ["V scaled by 2", "V sign flipped", "levels widened", "m raised",
                                  "G lowered"])
def test_sos_tampering(sos_cert, name: str) -> None:
    c = sos_cert
    t = {
        "V scaled by 2": lambda: dataclasses.replace(c, V=2 * c.V),
        "V sign flipped": lambda: dataclasses.replace(c, V=-c.V),
        "levels widened": lambda: dataclasses.replace(c, levels=(c.levels[0], 10 * c.levels[1])),
        "m raised": lambda: dataclasses.replace(c, m=2 * c.m),
        "G lowered": lambda: dataclasses.replace(c, G=c.G / 2),
    }[name]()
    assert not t.verify().verified, name


def test_sos_weakenings_still_verify(sos_cert) -> None:
    c = sos_cert
    assert dataclasses.replace(c, m=c.m / 2).verify().verified
    assert dataclasses.replace(c, G=2 * c.G).verify().verified
    mid = 0.5 * (c.levels[0] + c.levels[1])
    assert dataclasses.replace(c, levels=(c.levels[0], mid)).verify().verified


@pytest.fixture(scope="module")
def sg_cert():
    from designkit.certificates.semiglobal import semiglobal_certificate
    from designkit.feedback import recommended_law

    sg = semiglobal_certificate(PROBLEM, recommended_law(PROBLEM), psi=5.0, level=25.0, quick=True)
    if sg.status != "ok":
        pytest.skip(f"no semi-global certificate here: {sg.message}")
    return sg


@pytest.mark.parametrize("key, factor", [("m", 1.01), ("G", 0.99), ("k1", 0.5), ("c1", 0.5),
                                         ("alpha_0", 0.9), ("R", 0.9), ("tau", 1.1)])
def test_semiglobal_tampering(sg_cert, key: str, factor: float) -> None:
    t = dataclasses.replace(sg_cert, **{key: getattr(sg_cert, key) * factor})
    assert not t.verify().verified, key


def test_cells_forged_leaves_are_caught_by_the_default_check(sg_cert) -> None:
    """Overstate m by 1 % and forge the leaves that violate it: the default verify recomputes them."""
    cc = sg_cert.lyapunov
    m_forged = cc.m * 1.01
    lfv = np.array(cc.lfv_hi, float)
    bad = lfv > -m_forged
    assert bad.any()  # the overstated m is false on some leaves
    lfv[bad] = -m_forged * 1.001  # the forger's edit
    t = dataclasses.replace(cc, m=m_forged, lfv_hi=lfv)
    assert not t.verify().verified
    assert cc.verify().verified


def test_a_true_semiglobal_perturbation_still_verifies(sg_cert) -> None:
    assert dataclasses.replace(sg_cert, alpha_0=2 * sg_cert.alpha_0).verify().verified

