"""The work behind ``designkit synthesize`` (imported lazily by :mod:`designkit.cli.synthesize`).

Kept apart from the command so that the command module stays light (CasADi, numba and the
certificates are imported only when the command runs, not for ``designkit --help``): synthesize
the law, certify it — the half-plane GAS certificate on the drone's path, the region certificate
of :func:`designkit.certificates.region.certify_law_region` (stored on the law) on the general
path — and evaluate it against its baseline.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from designkit.analysis.law_evaluation import evaluate_law, evaluation_states
from designkit.certificates.region import RegionCertificate, certify_law_region
from designkit.feedback import SynthesisResult, save_law, smooth_step_law, synthesize
from designkit.feedback.smooth_bounded import smooth_bounded_law
from designkit.systems import Problem

__all__ = ["run_synthesis", "save_law"]


def run_synthesis(prob: Problem, *, n_train: int, max_iter: int, horizon: float | None, n_eval: int,
                  eval_horizon: float, engine: str, on_iteration: Callable[[int, float], None],
                  on_stage: Callable[[str], None]) -> tuple[SynthesisResult, RegionCertificate | None,
                                                            list[dict[str, Any]]]:
    """Synthesize, certify and evaluate (module docstring).

    Parameters
    ----------
    prob : Problem
        The problem.
    n_train : int
        Training states.
    max_iter : int
        IPOPT's iteration limit.
    horizon : float or None
        Training horizon (see :func:`designkit.feedback.synthesize`).
    n_eval : int
        Evaluation states (0: none).
    eval_horizon : float
        Evaluation horizon.
    engine : str
        ``auto``, ``numpy`` or ``scipy``.
    on_iteration : callable (k, J)
        IPOPT progress.
    on_stage : callable (str)
        Stage progress (the description shown).

    Returns
    -------
    (SynthesisResult, RegionCertificate or None, list of dict)
        The result (its law carrying its certificate), the region certificate (general path
        only) and the evaluations (baseline first).
    """
    res = synthesize(prob, n_train=n_train, max_iter=max_iter, horizon=horizon, on_iteration=on_iteration)
    region = None
    if res.path == "general":
        on_stage("certifying the region")
        region = certify_law_region(prob, res.law)
        res = dataclasses.replace(res, law=dataclasses.replace(res.law, certificate=region.to_dict()))
    evals: list[dict[str, Any]] = []
    if n_eval > 0:
        if region is not None:
            tr = res.training
            X = (np.asarray(prob.feedback_target) + tr["scale"] * np.random.default_rng(0).uniform(
                -tr["half_width_scale"], tr["half_width_scale"], size=(n_eval, 2)))
            baseline = smooth_bounded_law(prob, res.theta_start, scale=tr["scale"])
            baseline = dataclasses.replace(baseline, name="LQR start")
        else:
            X = evaluation_states(prob, n=n_eval)
            baseline = smooth_step_law(prob, k=3, w=0.3)
        for law in (baseline, res.law):
            on_stage(f"evaluating {law.name}")
            ev = evaluate_law(prob, law, X, horizon=eval_horizon,
                              engine="scipy" if engine == "scipy" else "auto",
                              simulator_engine="numpy" if engine == "numpy" else "auto")
            evals.append(ev.to_dict())
    return res, region, evals
