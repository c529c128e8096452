"""The shared simulator: the coupled closed loop (7) (plant (5), observer (6), feedback u(ẑ)),
batched, with per-trajectory step control (DOP853, or DOPRI5 where the observer error is stiff or
samples are asked for: :func:`choose_method`), events, noise, and a compiled fast path.

Public API: :func:`simulate` (one trajectory, both frames), :func:`simulate_batch` (N trajectories
of (7)), :func:`simulate_loop` (the same for a :class:`~designkit.observers.ClosedLoop`: problem, law,
observer, α), :func:`simulate_feedback_batch` (the state-feedback loop (9), ε ≡ 0 exactly),
:func:`basin_statistics`/:func:`estimate_basin`/:func:`sample_initial_states` (basin helper).
Figure 2 is drawn by the report layer (:mod:`designkit.report.sections.simulations`).
"""

from designkit.simulation.basin import (
    BasinStats,
    basin_statistics,
    estimate_basin,
    sample_initial_states,
    wilson_interval,
)
from designkit.simulation.engine import (
    AUTO_STIFF_RADIUS,
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    BatchResult,
    Trajectory,
    choose_method,
    planar_frame,
    simulate,
    simulate_batch,
    simulate_feedback_batch,
    simulate_loop,
    z_from_reduced,
)
from designkit.simulation.figures import draw_feedback_coordinates
from designkit.simulation.spec import STATUS_NAMES
from designkit.simulation.switched import SwitchedResult, simulate_switched
from designkit.simulation.switched_figures import draw_switched

__all__ = [
    "basin_statistics",
    "estimate_basin",
    "sample_initial_states",
    "BasinStats",
    "wilson_interval",
    "AUTO_STIFF_RADIUS",
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "choose_method",
    "STATUS_NAMES",
    "BatchResult",
    "Trajectory",
    "planar_frame",
    "draw_feedback_coordinates",
    "simulate",
    "simulate_batch",
    "simulate_feedback_batch",
    "simulate_loop",
    "z_from_reduced",
    "SwitchedResult",
    "simulate_switched",
    "draw_switched",
]
