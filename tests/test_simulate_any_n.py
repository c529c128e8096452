"""Simulation for any n: the CLI takes as many numbers as the problem has states (or a file),
and the designed observer converges on the rotor.

* ``designkit simulate --problem examples/custom_system.toml`` with 5-number ``--z0``/``--zhat0``
  gives the final state of the library's ``simulate`` for the same inputs (to 1e-12), writes the
  feedback-coordinate figure, and reads a JSON file of several initial states and an NPY file;
  wrong counts are one-line errors (exit 2); without ``--alpha`` the design's certificate of
  infeasibility is printed and the exit code is 1;
* the rotor with the LMI-designed K (``design_observer``) and a bounded law u = −2 tanh(ẑ₁/2):
  from random states the observer error and the state go to 0, and the trajectories agree with an
  independent scipy DOP853 integration of ż = (A + uB)z + b_u u, dẑ/dt = … − K(Cẑ − Cz) (1e-6).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from designkit.cli.main import app
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.recommended import recommended_law
from designkit.observers import design_observer
from designkit.problems import load_problem, rotor
from designkit.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
CUSTOM = str(ROOT / "examples" / "custom_system.toml")
Z0 = [3.0, 1.0, -1.0, -1.0, 0.0]  # z(x̃, ỹ) at (1, −1): on the relations
ZH0 = [2.1, 0.0, 0.0, -1.0, -1.0]


def test_cli_simulate_five_states(tmp_path) -> None:
    runner = CliRunner()
    png = tmp_path / "f.png"
    args = ["simulate", "--problem", CUSTOM, "--alpha", "3", "--t-final", "3", "--json",
            "--z0", *map(str, Z0), "--zhat0", *map(str, ZH0), "--plot", str(png)]
    out = runner.invoke(app, args)
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    p = load_problem(CUSTOM)
    tr = simulate(p, recommended_law(p), 3.0, z0=Z0, zhat0=ZH0, t_final=3.0)
    assert np.allclose(data["final_z"], tr.final_z, atol=1e-12, rtol=0)
    assert np.allclose(data["final_zhat"], tr.final_zhat, atol=1e-12, rtol=0)
    assert png.stat().st_size > 1000
    assert "unstable" in out.output  # the paper's gain diverges here: said, not hidden
    # several initial states from a JSON file; one observer state from an NPY file
    js = tmp_path / "z0.json"
    js.write_text(json.dumps([Z0, [2.0, 0.0, 0.0, -1.0, -1.0]]))
    npy = tmp_path / "zh.npy"
    np.save(npy, np.array(ZH0))
    out2 = runner.invoke(app, ["simulate", "--problem", CUSTOM, "--alpha", "3", "--t-final", "3", "--json",
                               "--z0", str(js), "--zhat0", str(npy)])
    assert out2.exit_code == 0, out2.output
    d2 = json.loads(out2.stdout)
    assert len(d2["trajectories"]) == 2
    assert np.allclose(d2["trajectories"][0]["final_z"], data["final_z"], atol=1e-12, rtol=0)
    assert d2["trajectories"][1]["final_z"] != d2["trajectories"][0]["final_z"]


def test_cli_simulate_errors() -> None:
    runner = CliRunner()
    bad = runner.invoke(app, ["simulate", "--problem", CUSTOM, "--alpha", "3", "--z0", "1", "2", "3",
                              "--zhat0", *map(str, ZH0)])
    assert bad.exit_code == 2 and "take 5 numbers each" in bad.output
    bad = runner.invoke(app, ["simulate", "--problem", CUSTOM, "--alpha", "3", "--z0", "1,2", "--zhat0",
                              *map(str, ZH0)])
    assert bad.exit_code == 2 and "5 numbers per state" in bad.output
    bad = runner.invoke(app, ["simulate", "--problem", CUSTOM, "--alpha", "3", "--z0", *map(str, Z0)])
    assert bad.exit_code == 2 and "--zhat0 is required" in bad.output
    none = runner.invoke(app, ["simulate", "--problem", CUSTOM, "--z0", *map(str, Z0), "--zhat0",
                               *map(str, ZH0)])
    assert none.exit_code == 1 and "Jordan block" in " ".join(none.output.split())


def test_rotor_designed_observer_converges_against_scipy() -> None:
    p = rotor()
    d = design_observer(p)
    assert d.status == "certified"
    K = d.K
    law = FeedbackLaw(name="tanh", kind="test_tanh", u_max=2.0, target=(0.0, 0.0), params={},
                      smoothness=math.inf, numpy_fn=lambda a, b: -2.0 * np.tanh(np.asarray(a) / 2 + 0 * b),
                      kernel_source="def law_u(xt, yt, p):\n    return -p[0] * math.tanh(xt / p[0])\n",
                      kernel_params=(2.0,))
    J, e1, C = np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([1.0, 0.0]), np.array([[0.0, 1.0]])

    def f(_t: float, Y: np.ndarray) -> np.ndarray:
        z, zh = Y[:2], Y[2:]
        u = -2.0 * math.tanh(zh[0] / 2.0)
        return np.concatenate([J @ z + u * (J @ z + e1), J @ zh + u * (J @ zh + e1) - K @ (C @ (zh - z))])

    rng = np.random.default_rng(5)
    T = 30.0
    for _ in range(4):
        z0 = rng.uniform(-1.5, 1.5, 2)
        zh0 = z0 + rng.normal(0, 0.5, 2)
        tr = simulate(p, law, None, z0=z0, zhat0=zh0, t_final=T, K=K)
        ref = solve_ivp(f, (0, T), np.concatenate([z0, zh0]), method="DOP853", rtol=1e-12, atol=1e-12)
        assert np.max(np.abs(np.concatenate([tr.final_z, tr.final_zhat]) - ref.y[:, -1])) <= 1e-6
        # the error is non-increasing in the P-norm (the design's guarantee), and it decays
        eps = tr.zhat - tr.z
        v = np.einsum("ti,ij,tj->t", eps, d.P, eps)
        assert np.all(np.diff(v) <= 1e-9 * max(1.0, v[0]))
        assert np.linalg.norm(eps[-1]) <= 1e-6 and np.linalg.norm(tr.final_z) <= 1e-3
