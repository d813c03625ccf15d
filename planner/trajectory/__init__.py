"""Trajectory families and their exact peaks (knows nothing of limits or optimizers).

* :mod:`planner.trajectory.piecewise` -- the polynomial family through N waypoints
  (3-5-...-5-3, 4-4, quintic): :class:`PolyTrajectory`, batched coefficients, exact peaks.
* :mod:`planner.trajectory.poly353` -- the paper's 3-5-3 closed form (N = 4, the oracle).
* :mod:`planner.trajectory.jerk_limited` -- ruckig segments between waypoint states.
* :mod:`planner.trajectory.peaks` -- :class:`Peaks` and the root-based peak kernels.
* :mod:`planner.trajectory.batch` -- batches of candidates the timing problems evaluate.
* :mod:`planner.trajectory.samples` -- the sampled forms (:class:`Samples`).

Limits live in :mod:`planner.constraints`, the timing problems in :mod:`planner.timing`.
"""

from __future__ import annotations

from planner.trajectory.peaks import Peaks
from planner.trajectory.piecewise import PolyTrajectory, compute_peaks, family_name
from planner.trajectory.poly353 import Trajectory353, coefficients, solve_353_linear
from planner.trajectory.samples import PieceSamples, Samples

__all__ = [
    "Peaks",
    "PieceSamples",
    "PolyTrajectory",
    "Samples",
    "Trajectory353",
    "coefficients",
    "compute_peaks",
    "family_name",
    "solve_353_linear",
]
