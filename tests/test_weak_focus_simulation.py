"""The centre case's convergence test in the report (simulations_general.weak_focus_decay).

For the weak focus ẋ = −y − x(x² + y²), ẏ = x − y(x² + y²) one has, with V₂ = x² + y² (P = I),
V̇₂ = −2V₂² exactly (c₄ = −2), so V₂(t) = V₂(0)/(1 + 2V₂(0)t) in closed form.  The report's rule
V₂(δ(T)) ≤ margin·V₂(δ(0))/(1 − c₄V₂(δ(0))T), V₂(δ(T)) < V₂(δ(T/2)) must accept the exact solution,
integrated independently by scipy DOP853, and refuse a trajectory that decays more slowly than the
law by more than the margin, or that has stopped decaying.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp

from designkit.certificates.centre_region import REGION_KIND
from designkit.report.sections.simulations_general import WEAK_FOCUS_MARGIN, weak_focus_decay

LAW = SimpleNamespace(certificate={"certified_region": {"kind": REGION_KIND, "P_V2": np.eye(2).tolist(),
                                                        "c4_float": -2.0}})


def _focus(_t: float, w: np.ndarray) -> list[float]:
    x, y = w
    r2 = x * x + y * y
    return [-y - x * r2, x - y * r2]


def test_the_exact_weak_focus_passes_and_matches_the_closed_form() -> None:
    T = 400.0
    angles = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    starts = [np.array([0.3 * np.cos(a), 0.3 * np.sin(a)]) for a in angles]
    d0, dm, dT = [], [], []
    for w0 in starts:
        sol = solve_ivp(_focus, (0.0, T), w0, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=[T / 2, T])
        d0.append(w0)
        dm.append(sol.y[:, 0])
        dT.append(sol.y[:, 1])
    wf = weak_focus_decay(LAW, np.array(d0), np.array(dm), np.array(dT), T)
    assert wf is not None and bool(np.all(wf["ok"]))
    exact = 0.09 / (1 + 2 * 0.09 * T)
    assert np.allclose(wf["V2_T"], exact, rtol=1e-8)
    assert np.allclose(wf["V2_predicted"], exact, rtol=1e-12)


def test_a_slower_or_stalled_decay_is_refused() -> None:
    T = 400.0
    d0 = np.array([[0.3, 0.0]])
    pred = 0.09 / (1 + 2 * 0.09 * T)
    slow = np.array([[np.sqrt(1.01 * WEAK_FOCUS_MARGIN * pred), 0.0]])  # above the margin
    assert not weak_focus_decay(LAW, d0, np.array([[0.2, 0.0]]), slow, T)["ok"][0]
    stalled = np.array([[np.sqrt(pred), 0.0]])                          # V₂(T) = V₂(T/2)
    assert not weak_focus_decay(LAW, d0, stalled, stalled, T)["ok"][0]


def test_no_centre_certificate_means_the_ordinary_test() -> None:
    d = np.zeros((1, 2))
    assert weak_focus_decay(SimpleNamespace(certificate=None), d, d, d, 1.0) is None
    quad = SimpleNamespace(certificate={"certified_region": {"kind": "ellipse", "P": [[1, 0], [0, 1]]}})
    assert weak_focus_decay(quad, d, d, d, 1.0) is None
