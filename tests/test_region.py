"""The region certificate of a feedback law (designkit.certificates.region), checked independently.

* V̇ < 0 on random samples of the certified set {0 < V ≤ c}, V̇ computed here with numpy from the
  problem's matrices (not the library's field), at the law's numpy view;
* the law's enclosures (``interval``, ``jacobian_interval``) contain the exact closed form and its
  exact gradient evaluated with mpmath at 30 digits at random points of random boxes;
* a deliberately too-large level is refused with a witness that re-checks (V ≤ level, V̇ ≥ 0);
* a destabilizing law (the LQR gain with the wrong sign) is refused;
* ``verify()`` recomputes the certificate from its public fields; a tampered level, P or cell
  list fails it; the certificate rebuilt from its JSON re-verifies;
* P solves the Lyapunov equation J'P + PJ = −Q of the exact Jacobian (residual at float rounding).
"""

from __future__ import annotations

import dataclasses
import json

import mpmath
import numpy as np
import pytest
import sympy as sp

from designkit.certificates.cells import _leaf_boxes
from designkit.certificates.region import certify_law_region, region_certificate_from_dict
from designkit.feedback import recommended_law
from designkit.feedback.linearization import closed_loop_jacobian
from designkit.feedback.smooth_bounded import lqr_start, smooth_bounded_law
from designkit.problems import load_problem, rotor

XT, YT = sp.symbols("xt yt", real=True)


@pytest.fixture(scope="module")
def rotor_cert():
    p = rotor()
    law = recommended_law(p, train=False)
    return p, law, certify_law_region(p, law)


def _vdot(p, law, P, dz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    idx = list(p.feedback_indices)
    s = p.system
    A, B = s.A[np.ix_(idx, idx)], s.B[np.ix_(idx, idx)]
    b, bu = s.b[idx], s.b_u[idx]
    z = np.asarray(law.target)[:, None] + dz
    u = law(z[0], z[1])
    f = A @ z + u * (B @ z + bu[:, None]) + b[:, None]
    return np.einsum("in,ij,jn->n", dz, P, dz), 2 * np.einsum("in,ij,jn->n", dz, P, f)


def test_vdot_is_negative_on_random_samples_of_the_certified_set(rotor_cert) -> None:
    p, law, cert = rotor_cert
    assert cert.status == "certified" and cert.kind == "sublevel set"
    P, c = cert.P, cert.level
    rng = np.random.default_rng(11)
    Lc = np.linalg.cholesky(P)
    d = rng.normal(size=(2, 20000))
    w = d / np.linalg.norm(d, axis=0) * np.sqrt(c * rng.uniform(0, 1, size=20000))
    dz = np.linalg.solve(Lc.T, w)
    V, Vd = _vdot(p, law, P, dz)
    assert np.all(V <= c * (1 + 1e-12)) and np.all(Vd < 0)
    assert np.all(cert.contains((np.asarray(law.target)[:, None] + dz).T))
    # the certified region is no paper tiger: it holds points at a distance of 0.3 ℓ at least
    assert c / np.max(np.linalg.eigvalsh(P)) > (0.3 * law.length_scale) ** 2
    region = cert.certified_region()
    assert region["kind"] == "sublevel set" and region["level"] == c and region["P"] == P.tolist()
    json.dumps(cert.to_dict())


def test_the_enclosures_contain_the_exact_law_and_gradient_mpmath() -> None:
    for p in (rotor(), load_problem("tests/data/feedback_target_at_u_min.toml")):
        theta, _ = lqr_start(p)
        law = smooth_bounded_law(p, [v * 1.3 for v in theta])
        expr = law.sympy(XT, YT)
        fns = [sp.lambdify((XT, YT), e, "mpmath") for e in (expr, sp.diff(expr, XT), sp.diff(expr, YT))]
        rng = np.random.default_rng(5)
        tx, ty = law.target
        mpmath.mp.dps = 30
        for _ in range(60):
            c = rng.uniform(-3, 3, size=2) + (tx, ty)
            h = 10.0 ** rng.uniform(-4, 0)
            box = (c[0] - h, c[0] + h, c[1] - h, c[1] + h)
            ulo, uhi = law.interval(*[np.array([v]) for v in box])
            (gxl, gxh), (gyl, gyh) = law.jacobian_interval(*[np.array([v]) for v in box])
            for _ in range(5):
                x = mpmath.mpf(float(rng.uniform(box[0], box[1])))
                y = mpmath.mpf(float(rng.uniform(box[2], box[3])))
                u, gx, gy = (fn(x, y) for fn in fns)
                assert ulo[0] <= u <= uhi[0]
                assert gxl[0] <= gx <= gxh[0] and gyl[0] <= gy <= gyh[0]


def test_a_too_large_level_is_refused_with_a_witness(rotor_cert) -> None:
    p, law, cert = rotor_cert
    ok = certify_law_region(p, law, level=0.5 * cert.level)
    assert ok.status == "certified" and ok.level == 0.5 * cert.level and ok.verify().verified
    big = certify_law_region(p, law, level=50 * cert.level)
    assert big.status == "failed" and big.message.startswith("refused")
    wit = big.witness
    assert wit is not None
    dz = (np.array(wit["z_F"]) - np.asarray(law.target))[:, None]
    V, Vd = _vdot(p, law, big.P, dz)
    assert 0 < V[0] <= 50 * cert.level and Vd[0] >= 0


def test_a_destabilizing_law_is_refused() -> None:
    p = rotor()
    theta, _ = lqr_start(p)
    bad = smooth_bounded_law(p, [-v for v in theta])
    cert = certify_law_region(p, bad)
    assert cert.status == "failed" and "destabilizes" in cert.message and not cert.ok
    assert not cert.verify().verified and not cert.contains([[0.0, 0.0]]).any()
    J = np.array(closed_loop_jacobian(p, bad)["J"].tolist(), dtype=float)
    assert np.max(np.linalg.eigvals(J).real) > 0


def test_verify_recomputes_and_catches_tampering(rotor_cert) -> None:
    p, law, cert = rotor_cert
    v = cert.verify()
    assert v.verified and v.margin > 0
    assert not dataclasses.replace(cert, level=4 * cert.level).verify().verified
    assert not dataclasses.replace(cert, P=cert.P * 0.5).verify().verified
    assert not dataclasses.replace(cert, leaves=cert.leaves[1:], methods=cert.methods[1:]).verify().verified
    xlo, xhi, ylo, yhi = _leaf_boxes(cert.grid, cert.leaves)
    at_target = np.flatnonzero((xlo <= 0) & (0 <= xhi) & (ylo <= 0) & (0 <= yhi))
    wrong = cert.methods.copy()
    wrong[at_target] = 3  # the cells at the target declared outside {V ≤ c}
    assert not dataclasses.replace(cert, methods=wrong).verify().verified
    other = smooth_bounded_law(p, [1.5 * t for t in law.params["theta"]])
    assert not dataclasses.replace(cert, law=other).verify().verified
    data = json.loads(json.dumps(cert.to_dict(cells=True)))
    back = region_certificate_from_dict(p, law, data)
    assert back.verify().verified
    data["level"] = 3 * data["level"]
    assert not region_certificate_from_dict(p, law, data).verify().verified
    with pytest.raises(ValueError, match="lacks the key 'leaves'"):
        region_certificate_from_dict(p, law, {k: v for k, v in data.items() if k != "leaves"})


def test_P_solves_the_lyapunov_equation_of_the_exact_jacobian(rotor_cert) -> None:
    p, law, cert = rotor_cert
    J = np.array(closed_loop_jacobian(p, law)["J"].tolist(), dtype=float)
    Q = np.array(cert.details["Q"])
    R = J.T @ cert.P + cert.P @ J + Q
    assert np.max(np.abs(R)) < 1e-10 * np.max(np.abs(Q))
    assert np.all(np.linalg.eigvalsh(cert.P) > 0) and np.all(np.linalg.eigvalsh(Q) > 0)
    loc = cert.local
    assert loc["exponential"] and np.isclose(loc["max_real_part"], np.max(np.linalg.eigvals(J).real))


def test_bad_options_are_named() -> None:
    p = rotor()
    law = recommended_law(p, train=False)
    for kw, frag in ((dict(n0=3), "n0 must be a power of two"), (dict(level=-1.0), "level must be"),
                     (dict(radius=0), "radius must be"), (dict(max_cells=10**9), "max_cells must be")):
        with pytest.raises(ValueError, match=frag):
            certify_law_region(p, law, **kw)
