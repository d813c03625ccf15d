"""Trajectory families and their exact peaks (knows nothing of limits or optimizers).

``poly353`` is the paper's 3-5-3 closed form (4 waypoints); ``limits`` holds :class:`JointLimits`
and the exact peak kernels; ``batch`` the batches of candidates the timing problems evaluate.
The timing problems themselves live in :mod:`planner.timing`.
"""

from __future__ import annotations

from planner.trajectory.limits import (
    FeasibilityReport,
    JointLimits,
    Peaks,
    check_feasibility,
    compute_peaks,
)
from planner.trajectory.poly353 import Trajectory353, coefficients, solve_353_linear

__all__ = [
    "Trajectory353",
    "coefficients",
    "solve_353_linear",
    "JointLimits",
    "Peaks",
    "FeasibilityReport",
    "compute_peaks",
    "check_feasibility",
]
