"""Stage 3 of :func:`planner.case.plan_case`: the baselines the plan is compared with.

* :func:`manual` -- the hand-picked timing (the paper's 4 s per segment; a task file's only
  when it gives ``[search] manual_durations_s``), checked like the plan;
* :func:`toppra` -- TOPP-RA retiming of the plan's own path and of a cubic spline (optional; a
  path TOPP-RA cannot retime is skipped with a note, never fails the plan);
* :func:`ruckig_stop` -- ruckig stopping at every (user) waypoint, under the jerk-limited
  family's limits (run with that family).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planner.case.progress import start_phase, step
from planner.case.results import Case, ToppraComparison
from planner.case.stages.context import Progress, StageContext, check_timing, child_seed
from planner.errors import PlannerError

__all__ = ["manual", "retime_toppra", "ruckig_stop", "toppra"]


def manual(sc: StageContext) -> None:
    """``result.manual``: the case's hand-picked timing checked (``None`` without one)."""
    case = sc.case
    sc.res.manual = None if case.manual is None else check_timing(case, case.manual)


def toppra(sc: StageContext) -> None:
    """``result.toppra`` (when ``settings.toppra``) of the polynomial plan; timing ``toppra``."""
    res = sc.res
    t0 = time.perf_counter()
    res.toppra = (
        retime_toppra(sc.case, res.poly_trajectory, sc.progress) if sc.settings.toppra else None
    )
    sc.timings["toppra"] = time.perf_counter() - t0


def ruckig_stop(sc: StageContext) -> None:
    """``result.ruckig_stop`` under ``result.jerk_limits`` (the second step of the
    ``"jerk_limited"`` progress phase; skipped with a note when ruckig fails); timing
    ``ruckig_stop``."""
    from planner.baseline.ruckig_stop import ruckig_stop as stop_at_waypoints

    res, case = sc.res, sc.case
    t0 = time.perf_counter()
    try:
        route = getattr(case, "route", None)  # stop at the user's waypoints only
        stops = None if route is None else ~route.is_via
        res.ruckig_stop = stop_at_waypoints(
            case.waypoints, res.jerk_limits, stops, child_seed(sc.settings.seed, 3)
        )
        if stops is not None:
            res.notes.append(
                "ruckig stopping at every waypoint rests at the user's waypoints only: it "
                "passes OMPL's via points with the jerk-limited planner's knot states of "
                "each stretch between two user waypoints (rest to rest)."
            )
    except PlannerError as exc:
        res.notes.append(f"ruckig stopping at every waypoint was skipped: {exc}")
    res.timings["ruckig_stop"] = time.perf_counter() - t0
    step(sc.progress, "jerk_limited")


def retime_toppra(case: Case, traj: Any, progress: Progress | None = None) -> ToppraComparison:
    """TOPP-RA on the plan's path and on a cubic spline through the waypoints; a path TOPP-RA
    cannot retime is skipped with a note."""
    from planner.baseline import retime_ppoly, retime_spline

    lim = case.limits
    pk = traj.peaks()
    vel = np.asarray(lim.velocity, dtype=float)
    if lim.acceleration is not None and np.all(np.isfinite(lim.acceleration)):
        acc = np.asarray(lim.acceleration, dtype=float)
        source = "the robot's acceleration limits"
    else:
        acc = np.asarray(pk.qdd, dtype=float).copy()
        source = "the peak acceleration of each joint in the 3-5-3 plan (no acceleration limit)"
    # a joint that does not move has a zero peak: give it a harmless positive limit
    acc = np.where(acc > 1e-12, acc, 1.0)
    tnotes: list[str] = []
    same = spline = None
    t0 = time.perf_counter()
    start_phase(progress, "toppra", 2)
    try:
        same = retime_ppoly(traj.to_ppoly(), vel, acc)
    except PlannerError as exc:
        tnotes.append(f"TOPP-RA could not retime the plan's own path: {exc}")
    step(progress, "toppra")
    t1 = time.perf_counter()
    try:
        spline = retime_spline(case.waypoints, vel, acc)
    except PlannerError as exc:
        tnotes.append(f"TOPP-RA could not retime a cubic spline through the waypoints: {exc}")
    step(progress, "toppra")
    t2 = time.perf_counter()
    return ToppraComparison(
        same_path=same,
        spline_path=spline,
        velocity_limits=vel,
        acceleration_limits=acc,
        acceleration_source=source,
        plan_peak_velocity=np.asarray(pk.qd),
        plan_peak_acceleration=np.asarray(pk.qdd),
        plan_peak_jerk=np.asarray(pk.qddd),
        notes=tuple(tnotes),
        same_path_compute_s=t1 - t0,
        spline_compute_s=t2 - t1,
    )
