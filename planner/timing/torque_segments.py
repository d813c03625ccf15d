"""Torque limits per segment for the jerk-limited family (instead of one uniform slow-down).

A uniform slow-down ``t -> k t`` of a jerk-limited plan pays everywhere for the one place
where a torque limit binds. Here every ruckig segment gets its own factor ``k_s >= 1``: segment
``s`` is re-planned by ruckig with the limits ``v / k_s``, ``a / k_s^2``, ``j / k_s^3``, and the
knot state between two segments is the kinematic plan's slowed by the larger of its two
factors (``v / k``, ``a / k^2``: admissible under both neighbours' limits, so the chain stays
continuous in position, velocity and acceleration, and within every kinematic limit).

The factors come from the closed form of a time scaling, ``tau(k) = g + (tau - g) / k^2``
(:func:`planner.kinematics.dynamics.min_time_scale_for_torque`), applied per segment to a dense
sampling (``DENSE_DT``) with the torque check's bound on what the sampling can miss: each
round multiplies the factor of every segment that breaks a limit by what that segment needs,
re-plans, and checks again, until the dense check certifies the whole plan. Segments that keep
their limits stay at ``k_s = 1`` (their neighbours' knot states can still slow them a little).

What it cannot do: a ruckig segment has ONE set of limits, so its factor is set by its worst
instant, while TOPP-RA slows down only around that instant (docs/dynamics.md has the numbers).
Tried and dropped: a Nelder-Mead over per-knot scales of the knot states with this slow-down
inside (no shorter plan on ur5_6), and extra via points splitting the segments (their slowed
states force the unslowed sub-segments to brake and re-accelerate: 2, 4, 8 splits per segment
gave 9.1, 26.0, 52.6 s against 5.3 s without), and extra knots ON the path with TOPP-RA's
states (worse still: the jerk limit cannot follow TOPP-RA's acceleration switches between close
knots). :func:`toppra_knot_states` gives the original knots TOPP-RA's states instead of the
kinematic plan's; :meth:`planner.case.torque.TorqueContext.slow_segments` keeps the shorter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.constraints.torque import DENSE_DT, _local_miss
from planner.errors import InfeasibleError, InputError
from planner.kinematics.dynamics import min_time_scale_for_torque
from planner.trajectory.jerk_limited import JerkLimitedTrajectory, knot_violation

__all__ = ["SegmentSlowDown", "slow_segments", "toppra_knot_states"]

_Arr = NDArray[np.float64]

#: Most re-planning rounds of :func:`slow_segments`.
MAX_ROUNDS = 30
#: Relative margin on every factor (rounding).
_MARGIN = 1e-6


@dataclass(frozen=True, eq=False)
class SegmentSlowDown:
    """A jerk-limited plan slowed down per segment onto torque limits.

    ``trajectory`` (a :class:`JerkLimitedTrajectory` with ``segment_scale``), ``factors``
    ``(N-1,)``, ``total_s``, ``kinematic_total_s`` (the plan before), ``rounds`` re-planning
    rounds, ``check`` the dense :class:`planner.constraints.torque.TorqueCheck` of the result
    (certified).
    """

    trajectory: JerkLimitedTrajectory
    factors: _Arr
    total_s: float
    kinematic_total_s: float
    rounds: int
    check: Any


def _build(traj: JerkLimitedTrajectory, kv: _Arr, ka: _Arr, k: _Arr) -> JerkLimitedTrajectory:
    vmax, amax, jmax = traj.limits
    kk = np.maximum(k[:-1], k[1:])[:, None] if k.size > 1 else np.ones((0, 1))
    return JerkLimitedTrajectory(
        traj.waypoints, kv / kk, ka / kk**2, vmax, amax, jmax, segment_scale=k
    )


def _segment_needs(limit: Any, traj: JerkLimitedTrajectory, dt: float) -> _Arr:
    """``(N-1,)`` the factor each segment still needs (1 where it keeps the limits): the
    closed-form scale of its dense samples against the limits lowered by what the sampling
    can miss (``inf`` where gravity alone exceeds a limit)."""
    t, q, qd, qdd, _ = traj.sample(dt)
    robot = limit.robot
    tau = np.asarray(robot.inverse_dynamics(q, qd, qdd), dtype=float)
    g = np.asarray(robot.gravity(q), dtype=float)
    miss = _local_miss(t, tau, g)
    lowered = np.maximum(limit.limit[None, :] - miss, 1e-12)
    k = min_time_scale_for_torque(tau, g, lowered)  # (T,)
    kn = traj.knots
    seg = np.clip(np.searchsorted(kn, t, side="right") - 1, 0, kn.size - 2)
    out = np.ones(kn.size - 1)
    np.maximum.at(out, seg, k)
    # a knot sample belongs to both segments
    at = np.isin(t, kn[1:-1])
    np.maximum.at(out, np.clip(seg[at] - 1, 0, kn.size - 2), k[at])
    return out


def slow_segments(
    limit: Any, traj: JerkLimitedTrajectory, dt: float = DENSE_DT, max_rounds: int = MAX_ROUNDS,
    on_round: Any = None,
) -> SegmentSlowDown:
    """``traj`` (a kinematic jerk-limited plan) slowed down per segment onto the torque
    ``limit`` (a :class:`planner.constraints.torque.TorqueLimit`); module docstring.
    ``on_round``: called without arguments after every round (progress).

    Raises :class:`InfeasibleError` where gravity alone exceeds a limit on the path or the
    rounds do not certify the plan.
    """
    if not isinstance(traj, JerkLimitedTrajectory):
        raise InputError(f"traj must be a JerkLimitedTrajectory, got {type(traj).__name__}")
    kv = np.asarray(traj.knot_velocities, dtype=float)
    ka = np.asarray(traj.knot_accelerations, dtype=float)
    k = np.ones(traj.n_waypoints - 1)
    cur = traj
    for r in range(max_rounds + 1):
        check = limit.check(cur, dt)
        if on_round is not None:
            on_round()
        if check.certified:
            return SegmentSlowDown(cur, k.copy(), float(cur.duration), float(traj.duration),
                                   r, check)  # fmt: skip
        need = _segment_needs(limit, cur, dt)
        if not np.all(np.isfinite(need)):
            raise InfeasibleError(
                f"the path needs more than the torque limit of joint {check.joint} to hold it "
                f"against gravity (t = {check.time_s:.4g} s): no slowing down helps",
                binding=[f"joint {check.joint} torque"],
            )
        grow = need > 1.0
        if not grow.any():  # the check and the per-segment needs disagree: nudge the worst
            grow = need >= need.max()
            need = np.where(grow, 1.0 + 1e-4, 1.0)
        k = np.where(grow, k * need * (1.0 + _MARGIN), k)
        cur = _build(traj, kv, ka, k)
    raise InfeasibleError(
        f"the per-segment slow-down did not pass the dense torque check in {max_rounds} rounds "
        f"(joint {check.joint}, {check.max_ratio:.6f} x limit)",
        binding=[f"joint {check.joint} torque"],
    )



#: Samples of the plan's path fed to TOPP-RA (a cubic spline through them and the knots).
PATH_SAMPLES = 600


def toppra_knot_states(
    robot: Any, torque: _Arr, traj: JerkLimitedTrajectory
) -> tuple[_Arr, _Arr, float]:
    """Inner knot states ``(V, A)`` (``(N-2, n)``, rad/s, rad/s^2) of ``traj``'s path under
    TOPP-RA's torque-limited parametrisation of that path, and TOPP-RA's total (s).

    The path is ``traj``'s own (a cubic spline through :data:`PATH_SAMPLES` samples and the
    knots, parametrised by ``traj``'s time ``s``); TOPP-RA runs under ``traj``'s velocity and
    acceleration limits and the ``torque`` limits (``(n,)`` N m). At knot ``s_i``:
    ``V = q'(s) sd``, ``A = q''(s) sd^2 + q'(s) sdd`` (``q'``, ``q''`` exact, ``sd^2`` linear in
    ``s`` inside TOPP-RA's grid interval). A state the jerk limit cannot pass through
    (:func:`knot_violation`) is shrunk by 3 % steps (``V x c``, ``A x c^2``) until it can.
    Raises :class:`planner.errors.PlannerError` when TOPP-RA fails."""
    import toppra

    from planner.baseline.toppra import retime_path_torque

    kn = traj.knots
    t = np.union1d(np.linspace(0.0, traj.duration, PATH_SAMPLES), kn)
    path = toppra.SplineInterpolator(t, traj.evaluate(t, 0))
    vmax, amax, jmax = traj.limits
    tp = retime_path_torque(path, robot, torque, vmax, amax)
    ss, sd = np.asarray(tp.gridpoints, dtype=float), np.asarray(tp.path_velocities, dtype=float)
    u = 0.5 * (sd[1:] ** 2 - sd[:-1] ** 2) / np.diff(ss)
    inner = kn[1:-1]
    i = np.clip(np.searchsorted(ss, inner, side="right") - 1, 0, u.size - 1)
    sdi = np.sqrt(np.maximum(sd[i] ** 2 + 2.0 * u[i] * (inner - ss[i]), 0.0))[:, None]
    q1, q2 = traj.evaluate(inner, 1), traj.evaluate(inner, 2)
    V = q1 * sdi
    A = q2 * sdi**2 + q1 * u[i][:, None]
    for _ in range(200):
        bad = knot_violation(V, A, vmax, amax, jmax).max(axis=1) > 0.0
        if not bad.any():
            break
        V[bad] *= 0.97
        A[bad] *= 0.97**2
    return V, A, float(tp.duration)
