"""Solver-failure injection: every cvxpy-backed entry point returns a status, never a false "verified".

``cvxpy.Problem.solve`` is patched to raise, to report ``infeasible``, or to report ``optimal`` /
``optimal_inaccurate`` with garbage values in the variables.  For each entry point the test states:

* it does not raise (the "never raises" contracts of the docstrings);
* when every solve failed (raise, infeasible) the status is not a success and ``verify()`` is False;
* with garbage values, whatever ``verify()`` accepts is re-checked here independently (scipy's
  generalized symmetric eigenvalues for a decay rate, numpy eigenvalues for a dual certificate):
  a garbage solution can never be reported as verified unless it really is a certificate.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import eigh
from typer.testing import CliRunner

from designkit.certificates.observer import decay_rate_lmi, polytope_dual_certificate, synthesize_gain
from designkit.cli.main import app
from designkit.observers import ConstantGainObserver
from designkit.problems import drone

PROBLEM = drone(1.0)
SYSTEM = PROBLEM.system
K3 = ConstantGainObserver.paper(SYSTEM).at(3.0)
MODES = ("raise", "infeasible", "optimal_garbage", "inaccurate_garbage", "nan")
FAILED = ("raise", "infeasible")
runner = CliRunner()


def _fake_solve(mode: str, rng: np.random.Generator) -> Any:
    def solve(self: cp.Problem, *args: Any, **kwargs: Any) -> float:
        if mode == "raise":
            raise cp.error.SolverError("injected solver failure")
        if mode == "infeasible":
            for v in self.variables():
                v.value = None
            self._status = "infeasible"
            return float("inf")
        for v in self.variables():
            shape = v.shape
            val = rng.normal(scale=10.0, size=shape) if shape else float(rng.normal(scale=10.0))
            if shape and len(shape) == 2 and shape[0] == shape[1]:
                val = 0.5 * (val + val.T)
            if mode == "nan":
                val = np.full(shape, np.nan) if shape else float("nan")
            try:
                v.value = val
            except ValueError:
                v.value = None
        self._status = "optimal" if mode == "optimal_garbage" else "optimal_inaccurate"
        return float(rng.normal())

    return solve


@pytest.fixture(params=MODES)
def injected(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    monkeypatch.setattr(cp.Problem, "solve", _fake_solve(request.param, np.random.default_rng(0)))
    yield request.param


def _independent_rate(P: np.ndarray, Ms: list[np.ndarray]) -> float:
    """max λ with MᵀP + PM ⪯ −2λP for all M, by the generalized eigenproblem (scipy), −inf if P ⊁ 0."""
    if np.min(np.linalg.eigvalsh(P)) <= 0:
        return -np.inf
    return min(-0.5 * float(np.max(eigh(M.T @ P + P @ M, P, eigvals_only=True))) for M in Ms)


def test_decay_rate_lmi_under_injection(injected: str) -> None:
    cert = decay_rate_lmi(SYSTEM, K3, [SYSTEM.u_max])
    v = cert.verify()
    if injected in FAILED:
        assert cert.status not in ("optimal",), cert.status
        assert not v.verified, "every SDP solve failed: the LMI result must not be reported as verified"
    if v.verified:
        M = SYSTEM.A + SYSTEM.u_max * SYSTEM.B - K3 @ SYSTEM.C
        assert _independent_rate(np.asarray(cert.P), [M]) >= cert.decay_rate - 1e-9


def test_polytope_dual_under_injection(injected: str) -> None:
    cert = polytope_dual_certificate(SYSTEM, K3)
    v = cert.verify()
    if injected in FAILED:
        assert cert.status != "infeasible" and not v.verified
    if v.verified:  # an exact dual: PSD Zᵢ with unit total trace and PSD S
        Ms = [SYSTEM.A + u * SYSTEM.B - K3 @ SYSTEM.C for u in cert.inputs]
        Z = [np.array([[float(x) for x in row] for row in Zi]) for Zi in cert.Z]
        S = sum(M @ Zi + Zi @ M.T for M, Zi in zip(Ms, Z, strict=True))
        assert all(np.min(np.linalg.eigvalsh(Zi)) >= -1e-12 for Zi in Z)
        assert np.min(np.linalg.eigvalsh(S)) >= -1e-12 and abs(sum(np.trace(Zi) for Zi in Z) - 1) < 1e-12


def test_synthesize_gain_under_injection(injected: str) -> None:
    res = synthesize_gain(SYSTEM, SYSTEM.u_max)
    v = res.verify() if hasattr(res, "verify") else None
    if injected in FAILED:
        assert res.status not in ("optimal",) and (v is None or not v.verified)


def test_sos_lyapunov_never_raises_under_injection(injected: str) -> None:
    from designkit.certificates.lyapunov import sos_lyapunov
    from designkit.feedback import maillot_law

    cert = sos_lyapunov(PROBLEM, maillot_law(PROBLEM), degree=4, bisection_steps=1)
    if injected in FAILED:
        assert cert.status not in ("optimal", "verified_bound") and not cert.verify().verified


@pytest.mark.parametrize("mode", FAILED)
def test_certify_observer_exits_non_zero_when_every_solve_fails(mode: str,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cp.Problem, "solve", _fake_solve(mode, np.random.default_rng(0)))
    res = runner.invoke(app, ["certify", "observer", "--alpha", "3", "--json"])
    assert res.exit_code != 0, res.output
    assert isinstance(res.exception, SystemExit)


@pytest.mark.parametrize("kwargs", [{"cond_bound": 0.0}, {"cond_bound": -1.0}, {"max_iter": -1},
                                    {"cond_bound": float("nan")}, {"rel_tol": -1.0}])
def test_decay_rate_lmi_refuses_bad_arguments(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        decay_rate_lmi(SYSTEM, K3, [SYSTEM.u_max], **kwargs)
