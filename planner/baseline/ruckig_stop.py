"""Baseline: ruckig stopping at every waypoint (zero velocity and acceleration at each knot).

The simplest jerk-limited via-point plan: every segment is ruckig's time-optimal rest-to-rest
motion with all joints synchronised, so the total is exactly the sum of ``N - 1`` independent
state-to-state ruckig calls. :func:`planner.timing.knot_states.plan_jerk_limited` searches the
knot states instead and is never slower (the zero states are one of its starts).

With ``stops`` (a routed plan: :mod:`planner.route` added via points between the user's
waypoints) it rests only where ``stops`` is True, the user's waypoints: each stretch between two
stops that holds via points is :func:`plan_jerk_limited` of that stretch (rest to rest, the via
points passed with its searched knot states), so a via point is never a stop here either.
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


def ruckig_stop(
    waypoints: ArrayLike, limits: JointLimits, stops: ArrayLike | None = None, seed: int = 0
) -> RuckigStopResult:
    """Plan ``waypoints (N, n)`` (rad) with rest at every waypoint under ``limits``.

    ``limits`` needs finite, positive ``velocity``, ``acceleration`` and ``jerk``
    (:class:`InputError` otherwise, the same message as the jerk-limited planner).
    ``stops``: ``(N,)`` bool, where the motion rests (default everywhere; the first and last
    waypoints always); the knots in between are passed with the knot states of
    :func:`planner.timing.knot_states.plan_jerk_limited` on each stretch (``seed``).
    """
    if not isinstance(limits, JointLimits):
        raise InputError(f"limits must be a JointLimits, got {type(limits).__name__}")
    w = np.asarray(waypoints, dtype=float)
    V = A = None
    if stops is not None:
        rest = np.array(stops, dtype=bool).ravel()
        if rest.shape != (w.shape[0],):
            raise InputError(f"stops: expected ({w.shape[0]},) flags, got shape {rest.shape}")
        rest[[0, -1]] = True
        if not rest.all():
            from planner.timing.knot_states import plan_jerk_limited

            V = np.zeros((w.shape[0] - 2, w.shape[1]))
            A = np.zeros_like(V)
            at = np.flatnonzero(rest)
            for a, b in zip(at[:-1], at[1:], strict=True):
                if b - a > 1:  # via points in between: rest to rest through them
                    p = plan_jerk_limited(w[a : b + 1], limits, seed=seed)
                    V[a : b - 1] = p.knot_velocities
                    A[a : b - 1] = p.knot_accelerations
    traj = JerkLimitedTrajectory(
        w, V, A, limits.velocity, limits.acceleration, limits.jerk
    )
    return RuckigStopResult(traj, traj.duration, traj.segment_durations)
