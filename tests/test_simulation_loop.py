"""The simulator consumes the observer object: ClosedLoop / observer= in, the gain as data.

* a non-paper gain family K(α) = K₀ + α K₁ reaches both back ends: their final states agree with
  scipy's DOP853 at 1e-12 on (7) written here from the equations with that K (≤ 1e-6, the
  simulator's accuracy contract);
* ``simulate_loop(ClosedLoop)`` and ``observer=`` are the same loop as ``simulate_batch(alpha, K)``:
  the paper's family at α and the fixed gain K(α) give the same trajectories (K₀ + αK₁ is exact
  in binary for the drone's integer K₀, K₁ and a dyadic α);
* ``Options.build`` validates every argument with a one-line error naming it, and its defaults
  are the documented ones;
* the noise has one source: the numba ``_gauss`` generated from :mod:`designkit.simulation.noise`
  equals ``gauss_noise`` bit for bit.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designkit.feedback import smooth_step_law
from designkit.observers import ClosedLoop, ConstantGainObserver
from designkit.problems import drone
from designkit.simulation import simulate, simulate_batch, simulate_loop, z_from_reduced
from designkit.simulation import tableau as tb
from designkit.simulation.noise import NUMBA_SOURCE, gauss_noise
from designkit.simulation.spec import DEFAULT_ATOL, DEFAULT_RTOL, H_MIN_REL, Options, build_spec, loop_spec

P = drone(1.0)
LAW = smooth_step_law(P)
K0 = np.array([[1.0], [2.0], [0.5]])
K1 = np.array([[1.0], [0.25], [0.0]])


def _states(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    z0 = z_from_reduced(P, rng.uniform(-3.0, 3.0, size=(n, 2)))
    return z0, z0 + rng.normal(0.0, 0.5, size=z0.shape)


def _reference(z0: np.ndarray, zh0: np.ndarray, K: np.ndarray, T: float) -> np.ndarray:
    """(7) from the equations, with the drone's A, B, b, C and the gain K given (not the paper's)."""
    A = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    b = np.array([0.0, 1.0, 0.0])
    C = np.array([[1.0, 0.0, 0.0]])

    def f(_t: float, Y: np.ndarray) -> np.ndarray:
        z, zh = Y[:3], Y[3:6]
        u = float(LAW(zh[1], zh[2]))
        dz = A @ z + u * (B @ z) + b
        dzh = A @ zh + u * (B @ zh) + b - K @ (C @ (zh - z))
        return np.concatenate([dz, dzh, [u]])

    sol = solve_ivp(f, (0.0, T), np.concatenate([z0, zh0, [0.0]]), method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y[:6, -1]


def test_drone_matrices_are_the_ones_of_the_reference() -> None:
    s = P.system
    assert np.array_equal(s.A, [[0, 2, 0], [0, 0, 0], [0, 0, 0]])
    assert np.array_equal(s.B, [[0, 0, 0], [0, 0, 1], [0, -1, 0]])
    assert np.array_equal(s.b, [0, 1, 0]) and np.array_equal(s.C, [[1, 0, 0]])


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_a_non_paper_gain_family_reaches_the_integrator(engine: str) -> None:
    obs = ConstantGainObserver(P.system, K0, K1, name="test family")
    alpha = 2.0
    z0, zh0 = _states(11, 3)
    T = 15.0
    res = simulate_loop(ClosedLoop(P, LAW, obs, alpha), z0, zh0, T, stop_on_target=False, engine=engine)
    assert set(res.status) == {"horizon"}
    got = np.hstack([res.final_z, res.final_zhat])
    ref = np.array([_reference(z0[k], zh0[k], K0 + alpha * K1, T) for k in range(3)])
    assert np.max(np.abs(got - ref)) <= 1e-6
    # and it is not the paper's gain: that loop ends elsewhere
    paper = simulate_batch(P, LAW, alpha, z0, zh0, T, stop_on_target=False, engine=engine)
    assert np.max(np.abs(paper.final_zhat - res.final_zhat)) > 1e-3


def test_closed_loop_observer_and_fixed_gain_are_one_loop() -> None:
    z0, zh0 = _states(12, 4)
    alpha = 1.5  # dyadic: K₀ + αK₁ = (1.5, 2, 0) is exact
    T = 10.0
    kw: dict[str, Any] = {"engine": "numpy", "stop_on_target": False}
    a = simulate_batch(P, LAW, alpha, z0, zh0, T, **kw)
    b = simulate_loop(ClosedLoop.paper(P, LAW, alpha), z0, zh0, T, **kw)
    c = simulate_batch(P, LAW, alpha, z0, zh0, T, observer=ConstantGainObserver.paper(P.system), **kw)
    K = ConstantGainObserver.paper(P.system).at(alpha)
    np.testing.assert_array_equal(K, [[alpha], [2.0], [0.0]])
    d = simulate_batch(P, LAW, None, z0, zh0, T, K=K, **kw)
    e = simulate_loop(ClosedLoop(P, LAW, ConstantGainObserver.fixed(P.system, K), alpha), z0, zh0, T, **kw)
    for r in (b, c, d, e):
        np.testing.assert_array_equal(r.final_z, a.final_z)
        np.testing.assert_array_equal(r.final_zhat, a.final_zhat)
        np.testing.assert_array_equal(r.n_accepted, a.n_accepted)
    np.testing.assert_array_equal(b.alpha, np.full(4, alpha))
    assert np.all(np.isnan(d.alpha)) and np.all(np.isnan(e.alpha))  # a fixed gain: α only recorded
    # simulate (one trajectory, dense samples) takes the observer too
    t1 = simulate(P, LAW, alpha, z0=z0[0], zhat0=zh0[0], t_final=T, engine="numpy")
    t2 = simulate(P, LAW, alpha, z0=z0[0], zhat0=zh0[0], t_final=T, engine="numpy",
                  observer=ConstantGainObserver.paper(P.system))
    np.testing.assert_array_equal(t1.zhat, t2.zhat)


def test_loop_spec_carries_the_observers_gain() -> None:
    obs = ConstantGainObserver(P.system, K0, K1)
    spec = loop_spec(ClosedLoop(P, LAW, obs, 3.0))
    assert spec.observer is obs
    np.testing.assert_array_equal(spec.K0, K0)
    np.testing.assert_array_equal(spec.K1, K1)
    np.testing.assert_array_equal(spec.gain(3.0), K0 + 3.0 * K1)
    fixed = build_spec(P, LAW, "coupled", K0)
    np.testing.assert_array_equal(fixed.gain(0.0), K0)  # K₁ = 0: any α, even 0
    paper = build_spec(P, LAW, "coupled")
    np.testing.assert_array_equal(paper.K0, P.system.A.T @ P.system.C.T)
    np.testing.assert_array_equal(paper.K1, P.system.C.T)


@dataclass(frozen=True)
class _Kalmanish:
    """Satisfies the Observer protocol but is not a constant gain: the simulator must refuse it."""

    system: Any
    kind: str = "kalman"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind}


def test_observer_errors_are_one_line_and_name_the_problem() -> None:
    z0, zh0 = _states(13, 1)
    with pytest.raises(ValueError, match="either a fixed gain K or an observer"):
        simulate_batch(P, LAW, 1.0, z0, zh0, 1.0, K=K0, observer=ConstantGainObserver.paper(P.system))
    with pytest.raises(ValueError, match="'kalman' observer"):
        simulate_batch(P, LAW, 1.0, z0, zh0, 1.0, observer=_Kalmanish(P.system))
    other = drone(2.0)
    with pytest.raises(ValueError, match="another system"):
        simulate_batch(P, LAW, 1.0, z0, zh0, 1.0, observer=ConstantGainObserver.paper(other.system))
    with pytest.raises(ValueError, match="K cannot be given with a ClosedLoop"):
        simulate_loop(ClosedLoop.paper(P, LAW, 1.0), z0, zh0, 1.0, K=K0)
    with pytest.raises(ValueError, match="loop must be a designkit ClosedLoop"):
        simulate_loop((P, LAW, 1.0), z0, zh0, 1.0)
    with pytest.raises(ValueError, match="alpha is required"):
        simulate_batch(P, LAW, None, z0, zh0, 1.0, observer=ConstantGainObserver(P.system, K0, K1))
    with pytest.raises(ValueError, match="mode must be one of"):
        build_spec(P, LAW, "open")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(UserWarning, match="only recorded"):
            simulate_batch(P, LAW, 2.0, z0, zh0, 1.0, observer=ConstantGainObserver.fixed(P.system, K0))


def test_options_build_defaults() -> None:
    o = Options.build(p=1, t_final=50.0, method="dop853")
    assert o.rtol == DEFAULT_RTOL and o.atol == DEFAULT_ATOL["dop853"] == 5e-9
    assert Options.build(p=1, t_final=50.0).atol == DEFAULT_ATOL["dopri5"] == 1e-8
    assert o.h_min == H_MIN_REL * 50.0 and Options.build(p=1, t_final=0.5).h_min == H_MIN_REL
    assert o.h0 is None and o.t_eval is None and not o.noisy
    np.testing.assert_array_equal(Options.build(p=2, t_final=1.0, bias=0.25).bias, [0.25, 0.25])
    assert (o.max_steps, o.box, o.target_tol, o.eps_tol, o.noise_dt) == (1_000_000, 1e4, 0.05, 0.05, 0.01)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"t_final": -1.0}, "t_final"),
        ({"t_final": math.nan}, "t_final"),
        ({"rtol": 0.0}, "rtol"),
        ({"atol": "x"}, "atol"),
        ({"h0": -1e-3}, "h0"),
        ({"max_steps": 0}, "max_steps"),
        ({"box": math.inf}, "box"),
        ({"target_tol": 0.0}, "target_tol"),
        ({"eps_tol": -1.0}, "eps_tol"),
        ({"noise_sigma": -0.1}, "noise_sigma"),
        ({"bias": [1.0, 2.0]}, "bias"),
        ({"seed": "s"}, "seed"),
        ({"noise_dt": 0.0}, "noise_dt"),
        ({"t_eval": [2.0, 1.0]}, "t_eval"),
        ({"t_eval": [0.0, 20.0]}, "t_eval"),
        ({"method": "rk4"}, "method"),
    ],
)
def test_options_build_rejects(kw: dict[str, Any], name: str) -> None:
    args: dict[str, Any] = {"p": 1, "t_final": 10.0, **kw}
    with pytest.raises(ValueError, match=name) as ei:
        Options.build(**args)
    assert "\n" not in str(ei.value)


def test_controller_constants_belong_to_each_pair() -> None:
    for M in tb.METHODS.values():
        assert (M.safe, M.facold_min) == (0.9, 1e-4)  # dopri5.f and dop853.f
    # the dyadic exponents are the documented fractions
    assert math.isclose(tb.DOPRI5.expo, 11 / 64) and math.isclose(tb.DOP853.expo, 15 / 128)
    assert tb.DOPRI5.beta == tb.DOP853.beta == 5 / 128


def test_numba_noise_is_the_numpy_noise() -> None:
    numba = pytest.importorskip("numba")
    ns: dict[str, Any] = {"np": np, "math": math, "njit": numba.njit}
    src = NUMBA_SOURCE.replace("cache=True", "cache=False")  # numba caches only functions from files
    exec(compile(src, "<designkit.simulation.noise>", "exec"), ns)  # noqa: S102 - our own source
    g = ns["_gauss"]
    rng = np.random.default_rng(0)
    for seed in (0, 7, 2**62 + 3):
        tr, ix, cp = rng.integers(0, 10**6, 200), rng.integers(0, 10**5, 200), rng.integers(0, 3, 200)
        ref = gauss_noise(seed, tr, ix, cp)
        got = np.array([g(seed, int(a), int(b), int(c)) for a, b, c in zip(tr, ix, cp, strict=True)])
        np.testing.assert_array_equal(got, ref)
