"""What every report section reads: the resolved inputs of one report, frozen.

A :class:`ReportContext` is built once by :func:`designkit.report.build.build_report` from the
resolved ``--problem``, ``--law`` and ``--alpha`` and handed to every stage of
:data:`designkit.report.stages.STAGES` as ``stage.section(ctx)``.  It carries the problem (5),
the feedback law λ of (9), the observer (6) as a :class:`~designkit.observers.ConstantGainObserver`
(the paper's family K(α) = (αI + A')C' unless another is given) and the one α of the report,
validated here once; :attr:`ReportContext.loop` is the coupled system (7) they make.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ClosedLoop, ConstantGainObserver, validate_alpha
from designkit.systems import Problem

__all__ = ["ReportContext"]


@dataclass(frozen=True, eq=False)
class ReportContext:
    """The inputs of one report, resolved and validated once.

    Parameters
    ----------
    problem : Problem
        The problem: the system (5), its target (z*, u*) and the feedback coordinates.
    law : FeedbackLaw
        The feedback λ of (9), u = λ(ẑ₂, ẑ₃).
    observer : ConstantGainObserver
        The observer (6), K(α) = K₀ + αK₁; it must observe ``problem.system``.
    alpha : float
        The report's α > 0 (validated by :func:`designkit.observers.validate_alpha`).
    quick : bool, optional
        Coarser grids and fewer samples in every section (a smoke run, not the certificate).
    cache_dir : Path or None, optional
        The report's ``--cache`` directory, or None.
    sweep_store : Path or None, optional
        The report's ``--sweep`` store (its (α, ψ) picture goes into the semiglobal section,
        :mod:`designkit.report.sections.sweep_picture`), or None.

    Raises
    ------
    ValueError
        If an argument has the wrong type, α is not positive and finite, the observer observes
        another system than the problem's, or the law's u_max differs from the problem's.
    """

    problem: Problem
    law: FeedbackLaw
    observer: ConstantGainObserver
    alpha: float
    quick: bool = False
    cache_dir: Path | None = None
    sweep_store: Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.problem, Problem):
            raise ValueError(f"problem must be a designkit Problem; got {type(self.problem).__name__}")
        if not isinstance(self.law, FeedbackLaw):
            raise ValueError(f"law must be a designkit FeedbackLaw; got {type(self.law).__name__}")
        if not isinstance(self.observer, ConstantGainObserver):
            raise ValueError("observer must be a ConstantGainObserver; got "
                             f"{type(self.observer).__name__}")
        if self.observer.system is not self.problem.system:
            raise ValueError("observer: it observes another system than the problem's")
        if not math.isclose(self.law.u_max, self.problem.system.u_max, rel_tol=1e-12):
            raise ValueError(f"law: u_max = {self.law.u_max:g} differs from the problem's u_max = "
                             f"{self.problem.system.u_max:g}")
        object.__setattr__(self, "alpha", validate_alpha(self.alpha))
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

    @property
    def loop(self) -> ClosedLoop:
        """The coupled closed loop (7) of this problem, law, observer and α."""
        return ClosedLoop(self.problem, self.law, self.observer, self.alpha)
