"""Timing problems: waypoints + a duration box + constraints + an objective -> a plain
vectorised objective for :func:`planner.optimize.minimize`, and the solvers around them.

* :class:`DurationProblem` -- the polynomial family (3-5-...-5-3, 4-4, quintic): the decision
  vector is the N-1 segment durations (s); :func:`joint_problem` / :func:`coupled_problem`
  build the per-joint and the coupled (all joints share the timing) problems.
* :mod:`planner.timing.sync` -- the paper's max-per-segment synchronisation (re-checked), the
  manual baseline, per-joint optima.
* :mod:`planner.timing.reference` -- the deterministic multi-start reference solver.
* :mod:`planner.timing.knot_states` -- the jerk-limited family (ruckig segments): the decision
  vector is the inner knots' velocities and accelerations.
"""

from __future__ import annotations

from planner.timing.problem import (
    DEFAULT_BOX,
    INVALID_VALUE,
    CoupledTimingProblem,
    DurationProblem,
    FeasibilityReport,
    JointTimingProblem,
    default_box,
)
from planner.timing.reference import ReferenceResult, reference_optimum, solve_or_raise
from planner.timing.sync import (
    SyncResult,
    manual_baseline,
    per_joint_optima,
    synchronize_max,
)

__all__ = [
    "DEFAULT_BOX",
    "INVALID_VALUE",
    "DurationProblem",
    "JointTimingProblem",
    "CoupledTimingProblem",
    "FeasibilityReport",
    "default_box",
    "ReferenceResult",
    "reference_optimum",
    "solve_or_raise",
    "SyncResult",
    "manual_baseline",
    "per_joint_optima",
    "synchronize_max",
]
