"""3-5-3 trajectories, exact joint-limit checks and the time-optimal timing problem.

``poly353`` builds the piecewise polynomials (paper Section 2.2), ``limits`` checks them exactly
(Eq. 9), ``timing`` states the time-optimal problem (Eq. 8) as vectorised objectives, with both
synchronisations, a deterministic reference solver and the manual baseline.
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
from planner.trajectory.timing import (
    CoupledTimingProblem,
    JointTimingProblem,
    ReferenceResult,
    SyncResult,
    manual_baseline,
    per_joint_optima,
    reference_optimum,
    solve_or_raise,
    synchronize_max,
)

__all__ = [
    "Trajectory353",
    "coefficients",
    "solve_353_linear",
    "JointLimits",
    "Peaks",
    "FeasibilityReport",
    "compute_peaks",
    "check_feasibility",
    "JointTimingProblem",
    "CoupledTimingProblem",
    "SyncResult",
    "ReferenceResult",
    "synchronize_max",
    "reference_optimum",
    "solve_or_raise",
    "manual_baseline",
    "per_joint_optima",
]
