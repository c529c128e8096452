"""Tampering with a written certificate.json: ``designkit check`` must say "not verified".

The fixture ``tests/data/certificate_drone_quick.json`` is a real ``designkit report --quick``
certificate of the drone.  Each case perturbs one public field so that the statement it carries
becomes false — shown *independently* in the test where the falsity is not obvious (a point of the
annulus where L_f V > −m, found by sampling; an eigenvalue in the right half-plane) — and
:func:`designkit.cli.check.check_certificate` must not verify that certificate.  Perturbations that
keep the statement true (P → 2P, m → m/2, G → 2G, α₀ → 2α₀) must still verify.  (V → 2V with the
same levels is *not* a falsifying perturbation for the drone's SOS certificate: sampling shows
L_f(2V) ≤ −m and |∂(2V)/∂x̃| ≤ G still hold on the new annulus, and the check re-proves it.)
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp
from typer.testing import CliRunner

import designkit.analysis.recheck as chk
from designkit.cli.main import app
from designkit.problems import drone

FIXTURE = Path(__file__).parent / "data" / "certificate_drone_quick.json"
CERT = json.loads(FIXTURE.read_text(encoding="utf-8"))
PROBLEM = drone(1.0)
runner = CliRunner()

_cells_cache: dict[Any, Any] = {}


@pytest.fixture(autouse=True)
def _memo_cells(monkeypatch: pytest.MonkeyPatch) -> None:
    """The interval cover of one (V, levels) is deterministic: compute it once per module."""
    real = chk._cells

    def memo(problem: Any, law: Any, V: sp.Expr, levels: tuple[float, float], data: dict[str, Any]) -> Any:
        key = (sp.srepr(V), levels, json.dumps(data, sort_keys=True, default=str), law.to_dict().__repr__())
        if key not in _cells_cache:
            _cells_cache[key] = real(problem, law, V, levels, data)
        return _cells_cache[key]

    monkeypatch.setattr(chk, "_cells", memo)


SECTIONS = ("observer", "local_stability", "lyapunov", "semiglobal", "feedback")


def verdicts(cert: dict[str, Any], *keep: str) -> dict[str, chk.CheckResult]:
    """The check's verdicts, running only the sections ``keep`` (all when empty) to save time."""
    c = cert if not keep else {k: v for k, v in cert.items() if k not in SECTIONS or k in keep}
    return {r.name: r for r in chk.check_certificate(c, PROBLEM, full=False)}


def tampered(mutate: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    c = copy.deepcopy(CERT)
    mutate(c)
    return c


def test_the_untouched_certificate_verifies_everywhere() -> None:
    v = verdicts(CERT)
    assert {"problem", "observer.decay_rate", "observer.polytope", "observer.identity_10",
            "observer.gain_synthesis", "local_stability", "lyapunov", "semiglobal", "feedback.gas"} <= set(v)
    assert all(r.verified for r in v.values()), {k: r.reason for k, r in v.items() if not r.verified}


# ---------------------------------------------------------------------------------------------
# observer: decay rate, polytope dual, gain synthesis
# ---------------------------------------------------------------------------------------------

def _dr(c: dict[str, Any]) -> dict[str, Any]:
    return c["observer"]["data"]["decay_rate"]


def _true_rate(P: np.ndarray, K: np.ndarray, us: list[float]) -> float:
    """Independent: the largest λ with MᵢᵀP + PMᵢ ⪯ −2λP, by the generalized eigenproblem (scipy)."""
    from scipy.linalg import eigh

    s = PROBLEM.system
    lam = []
    for u in us:
        M = s.A + u * s.B - K.reshape(3, 1) @ s.C
        W = M.T @ P + P @ M
        lam.append(-0.5 * float(np.max(eigh(0.5 * (W + W.T), P, eigvals_only=True))))
    return min(lam)


@pytest.mark.parametrize("name, mutate", [
    ("rate raised 10 %", lambda c: _dr(c).__setitem__("decay_rate", _dr(c)["decay_rate"] * 1.1)),
    ("gain of alpha = 2 swapped in", lambda c: _dr(c).__setitem__("K", [2.0, 2.0, 0.0])),
    ("gain entry changed", lambda c: _dr(c).__setitem__("K", [3.0, 2.5, 0.0])),
    ("P made indefinite", lambda c: _dr(c)["P"][0].__setitem__(0, -1.0)),
    ("P perturbed", lambda c: _dr(c)["P"][1].__setitem__(1, _dr(c)["P"][1][1] * 0.5)),
    ("input moved to the singular u = 0", lambda c: _dr(c).__setitem__("inputs", [0.0])),
    ("spectral bound forged", lambda c: _dr(c).__setitem__("upper_bound", 2.0)),
    ("P removed", lambda c: _dr(c).__setitem__("P", None)),
    ("P of a wrong shape", lambda c: _dr(c).__setitem__("P", [[1.0]])),
    ("P with a string", lambda c: _dr(c)["P"][0].__setitem__(0, "1e3")),
])
def test_decay_rate_tampering_is_caught(name: str, mutate: Callable[[dict[str, Any]], None]) -> None:
    c = tampered(mutate)
    d = _dr(c)
    P = d.get("P")
    if isinstance(P, list) and len(P) == 3 and all(isinstance(x, float) for r in P for x in r):
        K = np.array(d["K"], float)
        us = d["inputs"]
        true = _true_rate(np.array(d["P"]), K, us) if np.all(np.linalg.eigvalsh(np.array(d["P"])) > 0) else -1
        # the statement is false: the (possibly forged) rate is above what P certifies for that K, or
        # K is not the gain of the report's α, or the bound is forged
        assert (true < d["decay_rate"] - 1e-7 or d["K"] != [3.0, 2.0, 0.0] or d["upper_bound"] != 1.0
                or us != [1.0]), name
    assert not verdicts(c, "observer")["observer.decay_rate"].verified, name


def test_scaling_P_keeps_the_decay_rate_true() -> None:
    c = tampered(lambda c: _dr(c).__setitem__("P", (2 * np.array(_dr(c)["P"])).tolist()))
    assert verdicts(c, "observer")["observer.decay_rate"].verified


def test_lowering_the_rate_keeps_it_true() -> None:
    c = tampered(lambda c: _dr(c).__setitem__("decay_rate", 0.5))
    assert verdicts(c, "observer")["observer.decay_rate"].verified


def _poly(c: dict[str, Any]) -> dict[str, Any]:
    return c["observer"]["data"]["polytope"]


@pytest.mark.parametrize("mutate", [
    lambda c: _poly(c)["Z"][0][2].__setitem__(2, "1"),          # Σ tr Zᵢ = 3/2
    lambda c: _poly(c)["Z"][0][2].__setitem__(2, "-1/2"),       # Z₀ not PSD
    lambda c: _poly(c)["Z"][0][0].__setitem__(0, "1/2"),        # trace 3/2 and S changes
    lambda c: _poly(c).__setitem__("Z", None),
    lambda c: _poly(c)["Z"][0][2].__setitem__(2, "__import__('os')"),
    lambda c: _poly(c).__setitem__("inputs", [1.0, 1.0, 1.0]),
])
def test_polytope_dual_tampering_is_caught(mutate: Callable[[dict[str, Any]], None]) -> None:
    assert not verdicts(tampered(mutate), "observer")["observer.polytope"].verified


def _gs(c: dict[str, Any]) -> dict[str, Any]:
    return c["observer"]["data"]["gain_synthesis"]


@pytest.mark.parametrize("mutate", [
    lambda c: _gs(c).__setitem__("decay_rate", _gs(c)["decay_rate"] * 1.01),
    lambda c: _gs(c).__setitem__("K", [10.0, 0.0, 0.0]),
    lambda c: _gs(c).__setitem__("gain_bound", 1.0),
])
def test_gain_synthesis_tampering_is_caught(mutate: Callable[[dict[str, Any]], None]) -> None:
    assert not verdicts(tampered(mutate), "observer")["observer.gain_synthesis"].verified


# ---------------------------------------------------------------------------------------------
# local stability
# ---------------------------------------------------------------------------------------------

def _loc(c: dict[str, Any]) -> dict[str, Any]:
    return c["local_stability"]["data"]


def test_an_eps_block_swapped_for_a_non_hurwitz_one_is_caught() -> None:
    bad = [[1, 2, 0], [-2, 0, 1], [0, -1, 0]]
    assert max(np.linalg.eigvals(np.array(bad, float)).real) > 0  # independently: unstable
    c = tampered(lambda c: _loc(c).__setitem__("eps_block", str(bad)))
    assert not verdicts(c, "local_stability")["local_stability"].verified


def test_a_forged_gradient_at_the_target_is_caught() -> None:
    c = tampered(lambda c: _loc(c).__setitem__("gradient_at_target", ["1", "0"]))
    assert not verdicts(c, "local_stability")["local_stability"].verified


def test_changing_alpha_unbinds_every_observer_certificate() -> None:
    v = verdicts(tampered(lambda c: c.__setitem__("alpha", 5.0)), "observer", "local_stability")
    assert not v["observer.decay_rate"].verified and not v["local_stability"].verified


# ---------------------------------------------------------------------------------------------
# Lyapunov (SOS) and the semi-global chain
# ---------------------------------------------------------------------------------------------

def _lyap(c: dict[str, Any]) -> dict[str, Any]:
    return c["lyapunov"]["data"]


def _sampled_max_lfv(V_text: str, levels: tuple[float, float], n: int = 400) -> tuple[float, float]:
    """Independent sampling on a grid: (max L_f V, max |∂V/∂x̃|) over grid points of the annulus."""
    from designkit.feedback.law import law_from_dict

    d = dict(CERT["law"])
    d["certificate"] = None
    law = law_from_dict(d)
    xt, yt = sp.symbols("xt yt", real=True)
    V = chk._V(V_text, "V")
    fV = sp.lambdify((xt, yt), V, "numpy")
    fx = sp.lambdify((xt, yt), sp.diff(V, xt), "numpy")
    fy = sp.lambdify((xt, yt), sp.diff(V, yt), "numpy")
    g = np.linspace(-12, 12, n)
    X, Y = np.meshgrid(g, g - 1.0)
    vals = fV(X, Y)
    inside = (vals >= levels[0]) & (vals <= levels[1])
    if not inside.any():
        return -math.inf, 0.0
    x, y = X[inside], Y[inside]
    u = law(x, y)
    lfv = fx(x, y) * (u * y + 1) + fy(x, y) * (-u * x)
    return float(np.max(lfv)), float(np.max(np.abs(fx(x, y))))


@pytest.mark.parametrize("name, mutate", [
    ("m raised 5x", lambda c: _lyap(c).__setitem__("m", _lyap(c)["m"] * 5)),
    ("G lowered 10x", lambda c: _lyap(c).__setitem__("G", _lyap(c)["G"] / 10)),
    ("V sign flipped", lambda c: _lyap(c).__setitem__("V", f"-({_lyap(c)['V']})")),
    ("levels widened 10x", lambda c: _lyap(c).__setitem__("levels", [_lyap(c)["levels"][0],
                                                                     _lyap(c)["levels"][1] * 10])),
    ("V with code", lambda c: _lyap(c).__setitem__("V", "__import__('os').getcwd()")),
    ("m not a number", lambda c: _lyap(c).__setitem__("m", "big")),
])
def test_lyapunov_tampering_is_caught(name: str, mutate: Callable[[dict[str, Any]], None]) -> None:
    c = tampered(mutate)
    d = _lyap(c)
    if name.startswith(("m raised", "G lowered", "levels")):
        lfv, g = _sampled_max_lfv(d["V"], tuple(d["levels"]))
        assert lfv > -d["m"] or g > d["G"], f"{name}: the sampled statement still holds"  # it is false
    assert not verdicts(c, "lyapunov")["lyapunov"].verified, name


@pytest.mark.parametrize("mutate", [
    lambda c: _lyap(c).__setitem__("m", _lyap(c)["m"] / 2),
    lambda c: _lyap(c).__setitem__("G", _lyap(c)["G"] * 2),
])
def test_weakened_lyapunov_bounds_still_verify(mutate: Callable[[dict[str, Any]], None]) -> None:
    assert verdicts(tampered(mutate), "lyapunov")["lyapunov"].verified


def _sg(c: dict[str, Any]) -> dict[str, Any]:
    return c["semiglobal"]["data"]["certificate"]


@pytest.mark.parametrize("key, factor", [
    ("m", 1.002), ("m", 1.015), ("G", 0.99), ("alpha_0", 0.9), ("R", 0.9), ("tau", 1.1), ("dist", 1.1),
    ("k1", 0.5), ("c1", 0.5),
])
def test_semiglobal_tampering_is_caught(key: str, factor: float) -> None:
    c = tampered(lambda c: _sg(c).__setitem__(key, _sg(c)[key] * factor))
    r = verdicts(c, "semiglobal")["semiglobal"]
    assert not r.verified, (key, factor, r.reason)


def test_a_larger_alpha_0_is_a_weaker_true_statement() -> None:
    c = tampered(lambda c: _sg(c).__setitem__("alpha_0", _sg(c)["alpha_0"] * 2))
    assert verdicts(c, "semiglobal")["semiglobal"].verified


# ---------------------------------------------------------------------------------------------
# the problem, the law, the command
# ---------------------------------------------------------------------------------------------

def test_a_certificate_about_another_problem_is_not_verified() -> None:
    c = tampered(lambda c: c["problem"]["input"]["system"]["A"][0].__setitem__(1, 3.0))
    v = chk.check_certificate(c, PROBLEM, full=False)
    assert len(v) == 1 and not v[0].verified and "A" in v[0].reason


def test_a_forged_law_certificate_is_not_believed() -> None:
    """The law's GAS certificate is re-derived: a law whose structure fails is not verified."""
    c = tampered(lambda c: c["law"].__setitem__("certificate", {"ok": True, "message": "trust me"}))
    v = verdicts(c, "feedback")
    assert v["feedback.gas"].verified and "trust me" not in v["feedback.gas"].reason


def test_check_command_exit_codes(tmp_path: Path) -> None:
    bad = tampered(lambda c: _dr(c).__setitem__("decay_rate", 2.0))
    good = {k: v for k, v in CERT.items() if k not in SECTIONS or k == "observer"}
    f = tmp_path / "good.json"
    f.write_text(json.dumps(good), encoding="utf-8")
    res = runner.invoke(app, ["check", str(f)])
    assert res.exit_code == 0 and "VERIFIED" in res.stdout, res.output
    for c in ({k: v for k, v in bad.items() if k not in SECTIONS or k == "observer"},):
        f = tmp_path / "c.json"
        f.write_text(json.dumps(c), encoding="utf-8")
        res = runner.invoke(app, ["check", str(f), "--json"])
        assert res.exit_code == 1, res.output
        out = json.loads(res.stdout)
        assert out["verified"] is False
    for text in ("{", "[" * 100000, "", "\xff", json.dumps({"inputs": {"problem": "x.toml"}})):
        f = tmp_path / "bad.json"
        f.write_text(text, encoding="utf-8", errors="surrogateescape")
        res = runner.invoke(app, ["check", str(f)])
        assert res.exit_code == 2, (text[:20], res.output)
        assert isinstance(res.exception, SystemExit)
    res = runner.invoke(app, ["check", str(tmp_path / "missing.json")])
    assert res.exit_code == 2
