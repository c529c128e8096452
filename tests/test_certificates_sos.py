"""SOS layer and annulus Lyapunov certificates: exact helpers against sympy, certificates against
sampled vector fields of the laws' numpy views, tampered certificates, CLI keys."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import sympy as sp
from sympy import QQ

from designkit.certificates.piecewise import has_piecewise_rational_view, piecewise_field
from designkit.certificates.sos import (
    monomials,
    project_gram,
    qpoly_from_sympy,
    qpoly_gram,
    qpoly_mul,
    qpoly_to_sympy,
)
from designkit.certificates.sos_annulus import sos_lyapunov
from designkit.feedback import maillot_law, smooth_step_law
from designkit.problems import drone

x, y = sp.symbols("x y")


def test_exact_polynomial_helpers_against_sympy():
    p = x**3 - sp.Rational(2, 3) * x * y + 5
    q = y**2 + sp.Rational(1, 7) * x
    pq = qpoly_mul(qpoly_from_sympy(p, (x, y)), qpoly_from_sympy(q, (x, y)))
    assert sp.expand(qpoly_to_sympy(pq, (x, y)) - p * q) == 0
    basis = monomials(2, 0, 2)
    Q = [[QQ(int(i == j) * (i + 1)) for j in range(len(basis))] for i in range(len(basis))]
    mm = sp.Matrix([x**a * y**b for a, b in basis])
    expected = (mm.T * sp.diag(*range(1, 7)) * mm)[0]
    assert sp.expand(qpoly_to_sympy(qpoly_gram(basis, Q), (x, y)) - expected) == 0
    target = qpoly_from_sympy((x**2 + y - 1) ** 2 + x**2 * y**2 + 1, (x, y))
    Qp, why = project_gram(basis, Q, target)
    assert Qp is not None, why
    assert qpoly_gram(basis, Qp) == target  # the projection makes the identity exact
    assert project_gram(monomials(2, 0, 1), Q[:3], {(4, 0): QQ(1)})[0] is None


def test_piecewise_field_of_smooth_step_matches_numpy():
    p = drone(1.0)
    law = smooth_step_law(p)
    pf = piecewise_field(p, law)
    assert len(pf.regions) == 2
    rng = np.random.default_rng(3)
    for xb, yb in rng.uniform(-2, 2, size=(20, 2)):
        u = float(law(xb, yb - 1.0))
        f = np.array([u * (yb - 1.0) + 1.0, -u * xb])  # (9) at (x̃, ỹ) = (x̄, ȳ − r)
        reg = pf.regions[0] if xb >= 0 else pf.regions[1]
        ev = {XY: float(sp.N(qpoly_to_sympy(P, (x, y)).subs({x: xb, y: yb}))) for XY, P in
              (("D", reg.D), ("fx", reg.Df[0]), ("fy", reg.Df[1]))}
        assert ev["D"] > 0
        assert np.allclose([ev["fx"] / ev["D"], ev["fy"] / ev["D"]], f, atol=1e-9)


def test_degree_2_is_infeasible():
    # a quadratic V cannot decrease strictly along the rotation that (9) is on x̄ ≥ 0
    p = drone(1.0)
    c = sos_lyapunov(p, smooth_step_law(p), degree=2)
    assert c.status == "infeasible" and not c.verify().verified


@pytest.fixture(scope="module")
def cert4():
    p = drone(1.0)
    return p, smooth_step_law(p), sos_lyapunov(p, smooth_step_law(p), degree=4)


def test_degree_4_certificate_verifies_and_holds_on_samples(cert4):
    p, law, c = cert4
    assert c.status == "optimal", c.message
    v = c.verify()
    assert v.verified, v.message
    c_in, c_out = c.levels
    assert 0 < c_in < c_out and c.m > 0 and c.G > 0
    xt, yt = sp.symbols("xt yt", real=True)
    V = sp.lambdify((xt, yt), c.V, "numpy")
    Vx = sp.lambdify((xt, yt), sp.diff(c.V, xt), "numpy")
    Vy = sp.lambdify((xt, yt), sp.diff(c.V, yt), "numpy")
    rng = np.random.default_rng(4)
    X = rng.uniform(-4.2, 4.2, 200_000)
    Y = rng.uniform(-4.2, 4.2, 200_000) - 1.0
    vals = V(X, Y)
    rho = np.hypot(X, Y + 1.0)
    inside = (vals >= c_in) & (vals <= c_out)
    assert inside.sum() > 1000
    u = law(X[inside], Y[inside])
    LfV = Vx(X[inside], Y[inside]) * (u * Y[inside] + 1) + Vy(X[inside], Y[inside]) * (-u * X[inside])
    assert np.max(LfV) <= -c.m * (1 - 1e-9)
    assert np.max(np.abs(Vx(X[inside], Y[inside]))) <= c.G
    assert np.all(vals[rho < c.data["rho_in"]] < c_in) and np.all(vals[rho > c.data["rho_out"]] > c_out)
    assert np.all(vals[rho > 0.01] > 0)


def test_tampered_sos_certificate_is_rejected(cert4):
    _, _, c = cert4
    bigger_m = replace(c, data={**c.data, "m_exact": c.data["m_exact"] * 50})
    v = bigger_m.verify()
    assert not v.verified and "not PSD" in v.message
    wrong_level = replace(c, data={**c.data, "c_out_plus_exact": c.data["c_out_plus_exact"] * 3})
    assert not wrong_level.verify().verified


def test_non_rational_law_is_a_status_not_an_exception():
    p = drone(1.0)
    assert not has_piecewise_rational_view(maillot_law(p))
    assert has_piecewise_rational_view(smooth_step_law(p))
    c = sos_lyapunov(p, maillot_law(p), degree=4)
    assert c.status == "failed" and "piecewise-rational" in c.message and not c.verify().verified
    assert sos_lyapunov(p, smooth_step_law(p), degree=3).status == "failed"


def test_cli_keys():
    from typer.testing import CliRunner

    from designkit.cli.main import app

    run = CliRunner()
    r = run.invoke(app, ["certify", "observer", "--alpha", "2", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    for k in ("alpha", "inputs", "decay_rate", "spectral_abscissa", "P", "polytope", "verified"):
        assert k in d
    assert d["polytope"]["feasible"] is False and d["polytope"]["dual_verified"] is True
    assert abs(d["decay_rate"] + d["spectral_abscissa"][0]) < 1e-6 * d["decay_rate"]
    r = run.invoke(app, ["certify", "observer", "--alpha", "0"])
    assert r.exit_code == 2
    r = run.invoke(app, ["certify", "lyapunov", "--law", "smooth_step", "--degree", "4", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    for k in ("V", "levels", "m", "G", "status", "solve_time_s", "verified"):
        assert k in d
    assert d["verified"] is True
    r = run.invoke(app, ["certify", "local", "--law", "smooth_step", "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["zhat_eigenvalues"] == ["-I", "I"]


def _tiny_program():
    import cvxpy as cp

    from designkit.certificates.sos import SOSProgram

    P = SOSProgram(2, 4)
    s = P.gram("s", monomials(2, 0, 1))
    c = P.scalar("c")
    P.identity("id", P.const({(2, 0): 1.0, (0, 2): 1.0, (0, 0): 1.0}) - c - s)  # x² + y² + 1 − c = SOS
    P.build(cp.Maximize(P.blocks["c"]))
    return P


def test_solver_fallback_is_recorded(monkeypatch):
    import cvxpy as cp

    real = cp.Problem.solve

    def clarabel_breaks(self, *a, **kw):
        if kw.get("solver") == "CLARABEL":
            raise cp.error.SolverError("simulated Clarabel failure")
        return real(self, *a, **kw)

    monkeypatch.setattr(cp.Problem, "solve", clarabel_breaks)
    rec = _tiny_program().solve()
    assert rec.solver == "SCS" and rec.fallback and rec.objective == pytest.approx(1.0, abs=1e-4)

    def all_break(self, *a, **kw):
        raise cp.error.SolverError("simulated failure")

    monkeypatch.setattr(cp.Problem, "solve", all_break)
    rec = _tiny_program().solve()
    assert rec.status == "solver_error" and "simulated" in rec.message
