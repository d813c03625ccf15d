"""Baseline: ruckig stopping at every waypoint (zero velocity and acceleration at each knot).

The simplest jerk-limited via-point plan: every segment is ruckig's time-optimal rest-to-rest
motion with all joints synchronised, so the total is exactly the sum of ``N - 1`` independent
state-to-state ruckig calls. :func:`planner.timing.knot_states.plan_jerk_limited` searches the
knot states instead and is never slower (the zero states are one of its starts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.trajectory.jerk_limited import JerkLimitedTrajectory

__all__ = ["RuckigStopResult", "ruckig_stop"]


@dataclass(frozen=True, eq=False)
class RuckigStopResult:
    """Stop-at-every-waypoint plan: ``trajectory``, ``total_s`` (s), ``segment_durations``
    ``(N-1,)`` (s)."""

    trajectory: JerkLimitedTrajectory
    total_s: float
    segment_durations: NDArray[np.float64]


def ruckig_stop(waypoints: ArrayLike, limits: JointLimits) -> RuckigStopResult:
    """Plan ``waypoints (N, n)`` (rad) with rest at every waypoint under ``limits``.

    ``limits`` needs finite, positive ``velocity``, ``acceleration`` and ``jerk``
    (:class:`InputError` otherwise, the same message as the jerk-limited planner).
    """
    if not isinstance(limits, JointLimits):
        raise InputError(f"limits must be a JointLimits, got {type(limits).__name__}")
    w = np.asarray(waypoints, dtype=float)
    traj = JerkLimitedTrajectory(
        w, None, None, limits.velocity, limits.acceleration, limits.jerk
    )
    return RuckigStopResult(traj, traj.duration, traj.segment_durations)
