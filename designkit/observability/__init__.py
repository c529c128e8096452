"""Observability analysis of state-affine systems (5) and of their symbolic models (issue 3).

* frozen inputs: :func:`frozen_rank`, :func:`frozen_observability`, :func:`rank_scan`
  (python-control's ``obsv`` and its singular values);
* the exact singular input set: :func:`singular_inputs`;
* the nonlinear rank condition: :func:`nonlinear_rank`;
* indistinguishable pairs (Figure 1): :func:`symmetry_inputs`, :func:`simulate_pair`,
  :func:`figure1_pairs`;
* Gramians along a trajectory: :func:`observability_gramian`, :func:`sliding_gramian`, with the
  closed-loop input as data :class:`ClosedLoopInput` (computed by
  :func:`designkit.analysis.loop_input.closed_loop_input`);
* the error pair of Section 3.1: :func:`error_pair_observability` (of an observer object);
* the diagnostics summary behind ``designkit observability``: :func:`summary`.
"""

from designkit.observability.diagnostics import summary
from designkit.observability.error_pair import (
    ErrorMatrixFamily,
    ErrorPairObservability,
    error_pair_observability,
)
from designkit.observability.frozen import (
    PairObservability,
    RankScan,
    frozen_observability,
    frozen_rank,
    pair_observability,
    rank_scan,
)
from designkit.observability.gramian import (
    InputSignal,
    SlidingGramian,
    input_signal,
    observability_gramian,
    sliding_gramian,
)
from designkit.observability.loop import ClosedLoopInput
from designkit.observability.nonlinear import NonlinearRank, nonlinear_rank
from designkit.observability.pairs import (
    IndistinguishablePair,
    PairSimulation,
    SymmetryCheck,
    figure1_pairs,
    simulate_pair,
    symmetry_inputs,
)
from designkit.observability.singular import SingularInputs, singular_inputs

__all__ = [
    "ClosedLoopInput",
    "ErrorMatrixFamily",
    "ErrorPairObservability",
    "IndistinguishablePair",
    "InputSignal",
    "NonlinearRank",
    "PairObservability",
    "PairSimulation",
    "RankScan",
    "SingularInputs",
    "SlidingGramian",
    "SymmetryCheck",
    "error_pair_observability",
    "figure1_pairs",
    "frozen_observability",
    "frozen_rank",
    "input_signal",
    "nonlinear_rank",
    "observability_gramian",
    "pair_observability",
    "rank_scan",
    "simulate_pair",
    "singular_inputs",
    "sliding_gramian",
    "summary",
    "symmetry_inputs",
]
