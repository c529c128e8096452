"""What every report section reads: the resolved inputs of one report, frozen.

A :class:`ReportContext` is built once by :func:`designkit.report.build.build_report` from the
resolved ``--problem``, ``--law`` and ``--alpha`` and handed to every stage of
:data:`designkit.report.stages.STAGES` as ``stage.section(ctx)``.  It carries the problem (5),
the feedback law λ of (9), the observer (6) as a :class:`~designkit.observers.ConstantGainObserver`
and the α of the report, validated here once; :attr:`ReportContext.loop` is the coupled system (7)
they make.

For the drone the observer is the paper's family K(α) = (αI + A')C' and α > 0 is given.  For any
other problem the observer comes from the design by LMI (:func:`designkit.observers.design_observer`,
its record :class:`~designkit.observers.design.ObserverDesign`): when the design has a gain family
K(α) = K₀ + αK₁ (``design.family``) the context carries it as :attr:`ReportContext.family` and the
observer every stage uses is its member at the report's α, K(α) as a fixed gain (so that a stage
reading ``observer.at(·)`` gets K(α)); otherwise the observer is the designed fixed K
(:meth:`ConstantGainObserver.fixed`, K₁ = 0) and α is None (no family to tune).  A step of
the design that has no solution (no stabilizing law was found, no observer exists) leaves its
input None and says why in :attr:`ReportContext.unavailable`; the stages that need it are then
reported as not built, with that reason (:func:`designkit.report.stages.run_stage`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ClosedLoop, ConstantGainObserver, validate_alpha
from designkit.observers.design import ObserverDesign
from designkit.systems import Problem

__all__ = ["ReportContext", "INPUT_STEPS"]

#: the inputs a stage may need, and the step of the design that produces each
INPUT_STEPS = {"law": "feedback design (designkit synthesize)",
               "observer": "observer design (designkit certify observer)"}


@dataclass(frozen=True, eq=False)
class ReportContext:
    """The inputs of one report, resolved and validated once.

    Parameters
    ----------
    problem : Problem
        The problem: the system (5), its target (z*, u*) and the feedback coordinates.
    law : FeedbackLaw or None
        The feedback λ of (9), u = λ(ẑ_F); None when no law exists (``unavailable["law"]`` says
        why).
    observer : ConstantGainObserver or None
        The observer (6), K(α) = K₀ + αK₁; it must observe ``problem.system``.  None when no
        observer exists (``unavailable["observer"]`` says why).
    alpha : float or None
        The report's α > 0 (validated by :func:`designkit.observers.validate_alpha`); None only
        for an observer whose gain does not depend on α (K₁ = 0) or when there is no observer.
    quick : bool, optional
        Coarser grids and fewer samples in every section (a smoke run, not the certificate).
    cache_dir : Path or None, optional
        The report's ``--cache`` directory, or None.
    observer_design : ObserverDesign or None, optional
        The design record of a designed observer (:func:`designkit.observers.design_observer`):
        its K, P, γ, decay rate, or the certificate that no gain exists.
    unavailable : dict, optional
        ``{"law" | "observer": why}`` for each input that has no solution.
    sweep_store : Path or None, optional
        The report's ``--sweep`` store (its (α, ψ) picture goes into the semiglobal section,
        :mod:`designkit.report.sections.sweep_picture`), or None.
    family : ConstantGainObserver or None, optional
        The designed gain family K(α) = K₀ + αK₁ (``design.family_observer``) whose member at
        ``alpha`` is ``observer``; None for the paper's family (it is ``observer`` itself) and for a
        fixed gain.

    Raises
    ------
    ValueError
        If an argument has the wrong type, α is not positive and finite (or None for a gain that
        depends on α), the observer observes another system than the problem's, the law's u_max
        differs from the problem's, an input is None without a reason in ``unavailable``, or
        ``family`` is given without α or its member K(α) is not ``observer``'s gain.
    """

    problem: Problem
    law: FeedbackLaw | None
    observer: ConstantGainObserver | None
    alpha: float | None
    quick: bool = False
    cache_dir: Path | None = None
    observer_design: ObserverDesign | None = None
    unavailable: dict[str, str] = field(default_factory=dict)
    sweep_store: Path | None = None
    family: ConstantGainObserver | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.problem, Problem):
            raise ValueError(f"problem must be a designkit Problem; got {type(self.problem).__name__}")
        if not isinstance(self.unavailable, dict) or any(
                k not in INPUT_STEPS or not isinstance(v, str) for k, v in self.unavailable.items()):
            raise ValueError(f"unavailable must map {sorted(INPUT_STEPS)} to a reason; got "
                             f"{self.unavailable!r:.200}")
        object.__setattr__(self, "unavailable", dict(self.unavailable))
        if self.law is None:
            if "law" not in self.unavailable:
                raise ValueError("law is None but unavailable does not say why")
        elif not isinstance(self.law, FeedbackLaw):
            raise ValueError(f"law must be a designkit FeedbackLaw; got {type(self.law).__name__}")
        elif not math.isclose(self.law.u_max, self.problem.system.u_max, rel_tol=1e-12):
            raise ValueError(f"law: u_max = {self.law.u_max:g} differs from the problem's u_max = "
                             f"{self.problem.system.u_max:g}")
        if self.observer is None:
            if "observer" not in self.unavailable:
                raise ValueError("observer is None but unavailable does not say why")
        elif not isinstance(self.observer, ConstantGainObserver):
            raise ValueError("observer must be a ConstantGainObserver; got "
                             f"{type(self.observer).__name__}")
        elif self.observer.system is not self.problem.system:
            raise ValueError("observer: it observes another system than the problem's")
        if self.observer_design is not None and not isinstance(self.observer_design, ObserverDesign):
            raise ValueError("observer_design must be an ObserverDesign; got "
                             f"{type(self.observer_design).__name__}")
        if self.alpha is None:
            if self.observer is not None and self.observer.depends_on_alpha:
                raise ValueError("alpha is required for an observer family K(α) = K₀ + αK₁ with K₁ ≠ 0")
        else:
            object.__setattr__(self, "alpha", validate_alpha(self.alpha))
        if self.family is not None:
            if (not isinstance(self.family, ConstantGainObserver)
                    or self.family.system is not self.problem.system):
                raise ValueError("family must be a ConstantGainObserver of the problem's system")
            if self.alpha is None or self.observer is None:
                raise ValueError("a gain family needs α and its member K(α) as the observer")
            if not np.array_equal(self.family.at(self.alpha), self.observer.at(self.alpha)):
                raise ValueError("observer: its gain is not the family's member K(α) at the report's α")
        object.__setattr__(self, "quick", bool(self.quick))
        if self.cache_dir is not None:
            object.__setattr__(self, "cache_dir", Path(self.cache_dir))
        if self.sweep_store is not None:
            object.__setattr__(self, "sweep_store", Path(self.sweep_store))

    @classmethod
    def paper(cls, problem: Problem, law: FeedbackLaw, alpha: float, *, quick: bool = False,
              cache_dir: Path | None = None, sweep_store: Path | None = None) -> ReportContext:
        """A context with the paper's observer family K' = (α, 2, 0) (Section 2.2).

        Parameters
        ----------
        problem : Problem
            The problem (5).
        law : FeedbackLaw
            The feedback law of (9).
        alpha : float
            α > 0.
        quick : bool, optional
            Quick mode (see the class).
        cache_dir : Path or None, optional
            The report's cache directory.
        sweep_store : Path or None, optional
            The report's sweep store (see the class).

        Returns
        -------
        ReportContext
            With ``observer = ConstantGainObserver.paper(problem.system)``.

        Raises
        ------
        ValueError
            As the class does.
        """
        if not isinstance(problem, Problem):
            raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
        return cls(problem, law, ConstantGainObserver.paper(problem.system), alpha, quick=quick,
                   cache_dir=cache_dir, sweep_store=sweep_store)

    @classmethod
    def designed(cls, problem: Problem, law: FeedbackLaw | None, design: ObserverDesign, *,
                 quick: bool = False, cache_dir: Path | None = None,
                 unavailable: dict[str, str] | None = None,
                 alpha: float | None = None) -> ReportContext:
        """A context whose observer is designed by LMI: a family's member K(α), a fixed K, or none.

        Parameters
        ----------
        problem : Problem
            The problem (5).
        law : FeedbackLaw or None
            The feedback law of (9) (None with the reason in ``unavailable``).
        design : ObserverDesign
            :func:`designkit.observers.design_observer`'s result for ``problem``; when it is not
            ``"certified"`` the context has no observer and ``unavailable["observer"]`` is its
            message.
        quick : bool, optional
            Quick mode (see the class).
        cache_dir : Path or None, optional
            The report's cache directory.
        unavailable : dict or None, optional
            Reasons for other missing inputs (the law's).
        alpha : float or None, optional
            α of a design with a gain family (default the family's ``alpha_default``); must be
            None for a fixed gain.

        Returns
        -------
        ReportContext
            With a family: ``family = design.family_observer(problem.system)``, observer its
            member K(α) (:meth:`ConstantGainObserver.fixed`) and α; otherwise
            ``observer = ConstantGainObserver.fixed(problem.system, design.K)`` and α = None.

        Raises
        ------
        ValueError
            As the class does, or when ``design`` is not an ObserverDesign.
        """
        if not isinstance(design, ObserverDesign):
            raise ValueError(f"design must be an ObserverDesign; got {type(design).__name__}")
        why = dict(unavailable or {})
        observer = None
        family = None
        a = None
        if design.status == "certified" and design.family is not None:
            family = design.family_observer(problem.system)
            a = validate_alpha(float(design.family["alpha_default"]) if alpha is None else alpha)
            observer = ConstantGainObserver(problem.system, family.at(a), np.zeros_like(family.K1),
                                            name=f"designed family at α = {a:g}")
        elif alpha is not None:
            raise ValueError(f"alpha: the observer design of {problem.name!r} has no gain family "
                             f"({design.family_reason or design.status}), so there is no α to set")
        elif design.status == "certified" and design.K is not None:
            observer = ConstantGainObserver.fixed(problem.system, design.K)
        else:
            why["observer"] = (f"no observer for {problem.name!r}: the observer design is "
                               f"{design.status}: {design.message}")
        return cls(problem, law, observer, a, quick=quick, cache_dir=cache_dir,
                   observer_design=design, unavailable=why, family=family)

    @property
    def is_designed(self) -> bool:
        """Whether the observer comes from an observer design (a fixed gain), not the paper's family."""
        return self.observer_design is not None

    @property
    def loop(self) -> ClosedLoop:
        """The coupled closed loop (7) of this problem, law, observer and α.

        For a fixed gain (K₁ = 0) α is not used; the loop records α = 1.

        Raises
        ------
        ValueError
            When the law or the observer is unavailable.
        """
        for name in ("law", "observer"):
            if getattr(self, name) is None:
                raise ValueError(f"no closed loop (7): {self.unavailable.get(name, 'no ' + name)}")
        return ClosedLoop(self.problem, self.law, self.observer, 1.0 if self.alpha is None else self.alpha)

    def describe(self) -> dict[str, Any]:
        """What this context holds, as JSON (for the page's "the user's design" block).

        Returns
        -------
        dict
            ``law``, ``observer`` (its ``to_dict()`` or None), ``alpha``, ``unavailable``.
        """
        out = {"law": None if self.law is None else self.law.name,
               "observer": None if self.observer is None else self.observer.to_dict(),
               "alpha": self.alpha, "unavailable": dict(self.unavailable)}
        if self.family is not None:
            out["family"] = self.family.to_dict()
        return out
