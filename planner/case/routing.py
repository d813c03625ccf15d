"""``plan_case`` with routing: when the clearance proves a segment blocked, OMPL adds via points
(:mod:`planner.route`) and the case is planned through the user's waypoints plus those.

When is a segment blocked?

* **Proven before planning** (polynomial family): the 3-5-...-5-3 end pieces are straight lines
  in joint space for every timing, so a first or last segment whose straight line breaks the
  margin (certified check) cannot be saved by any timing; it is routed at once.
* **Proven by the plan**: the plan raises :class:`planner.errors.InfeasibleError` on the
  clearance (no timing keeps the margin, or no jerk-limited plan does). Then every segment
  whose straight line breaks the margin is routed, or, when none does, the segment of the
  closest approach the error carries (``InfeasibleError.segment``, set where the clearance
  infeasibility is raised; never parsed from the message); the routed case is planned once
  more.

The routed case (:func:`routed_case`) has the new waypoints (an added via point is a knot
like the others: both families pass it with a free velocity, never stopping), a duration box
from the same rule as the task's, and ``Case.route`` (:class:`planner.route.RouteResult`) for
the report. OMPL finding nothing in a segment raises :class:`planner.route.RouteError` (a
:class:`planner.errors.PlannerError`: the CLI prints one line naming the segment, exit 2).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from planner.errors import InfeasibleError, InputError
from planner.families import POLYNOMIAL

__all__ = ["ROUTE_MODES", "naming_user_segment", "plan_routed", "route_case", "routed_case"]

#: ``--route`` values.
ROUTE_MODES = ("auto", "off")


def _labels(n_seg: int) -> list[str]:
    return [f"segment {k + 1} (waypoint {k + 1} -> {k + 2})" for k in range(n_seg)]


def _resolved_method(case: Any, method: str | None) -> str:
    """The name of the family that plans (:func:`planner.families.resolve_family`)."""
    from planner.families import resolve_family

    return resolve_family(case.method if method is None else method, case.limits).name


def routed_case(case: Any, route: Any) -> Any:
    """``case`` with the waypoints of ``route`` (a :class:`planner.route.RouteResult`): box
    from the task's rule (:func:`planner.timing.problem.default_box` with its lower bound, or
    its fixed box per segment), manual baseline split over the sub-segments by joint-path
    length, ``route`` kept for the report."""
    from planner.timing.problem import default_box

    W = route.waypoints
    n_seg = W.shape[0] - 1
    lo = float(case.bounds[:, 0].min())
    bounds = default_box(W, case.limits, lo)
    if np.allclose(case.bounds, case.bounds[0]) and not np.allclose(
        case.bounds, default_box(case.waypoints, case.limits, lo)
    ):  # a fixed box from the task file: the same box per segment
        bounds = np.tile(case.bounds[0], (n_seg, 1))
    # manual baseline: each user segment's duration split by path length
    user = np.flatnonzero(~route.is_via)
    manual = None if case.manual is None else np.empty(n_seg)
    for k in range(len(user) - 1 if manual is not None else 0):
        a, b = user[k], user[k + 1]
        lengths = np.linalg.norm(np.diff(W[a : b + 1], axis=0), axis=1)
        w = lengths / lengths.sum() if lengths.sum() > 0 else np.full(b - a, 1.0 / (b - a))
        manual[a:b] = case.manual[k] * w
    notes = list(case.notes) + [
        f"OMPL added {route.n_added} via point(s) to route around the obstacles "
        f"({', '.join(f'segment {s.segment + 1}' for s in route.segments)} of the task); they "
        "are passed without stopping (see the Route section)."
    ]
    return dataclasses.replace(
        case, waypoints=W.copy(), bounds=bounds, manual=manual, notes=notes, route=route,
        timings=dict(case.timings),
    )  # fmt: skip


def route_case(
    case: Any,
    segments: list[int],
    settings: Any = None,
    progress: Callable[[str, int], Any] | None = None,
) -> Any:
    """Route ``segments`` (0-based, of the user's waypoints) of ``case``; return the routed
    case. With an earlier route (``case.route``), the segments are those of the user's
    waypoints again and the route is made afresh."""
    from planner.case.progress import start_phase
    from planner.route import RouteSettings, family_curves, route_waypoints

    base = case if case.route is None else _unrouted(case)
    start_phase(progress, "route", len(segments))  # its total: the blocked segments
    t0 = time.perf_counter()
    lim = base.limits
    r = route_waypoints(
        base.checker, base.waypoints, segments, lim.lower, lim.upper, lim.velocity,
        settings or RouteSettings(), curves=family_curves(lim),
        labels=_labels(base.n_points - 1),
    )  # fmt: skip
    out = routed_case(base, r)
    out.timings["route"] = time.perf_counter() - t0
    if progress:
        progress("route", len(segments))
    return out


def _unrouted(case: Any) -> Any:
    r = case.route
    return dataclasses.replace(
        case, waypoints=r.user_waypoints.copy(), route=None, timings=dict(case.timings)
    )


def plan_routed(
    plan: Callable[[Any], Any],
    case: Any,
    route: str,
    route_settings: Any,
    method: str | None = None,
    progress: Callable[[str, int], Any] | None = None,
) -> Any:
    """``plan(case)`` (the plan without routing) with the routing of the module docstring."""
    from planner.route import blocked_segments

    if route not in ROUTE_MODES:
        raise InputError(f"route must be one of {', '.join(ROUTE_MODES)}, got {route!r}")
    if route == "off" or case.checker is None or case.route is not None:
        return plan(case)
    W = case.waypoints
    n_seg = W.shape[0] - 1
    if _resolved_method(case, method) == POLYNOMIAL.name:
        ends = sorted({0, n_seg - 1})
        proven = [k for k in blocked_segments(case.checker, W) if k in ends]
        if proven:
            case = route_case(case, proven, route_settings, progress)
    try:
        return plan(case)
    except InfeasibleError as exc:
        if exc.segment is None:  # not the clearance (or not a witnessed closest approach)
            raise
        user = case if case.route is None else _unrouted(case)
        done = set() if case.route is None else {s.segment for s in case.route.segments}
        todo = set(blocked_segments(user.checker, user.waypoints))
        if not todo:  # the closest approach's segment (structured, see InfeasibleError)
            k = int(exc.segment)
            if case.route is not None:  # a segment of the routed waypoints: the user's one
                k = int(np.searchsorted(case.route.user_index, k, side="right") - 1)
            if 0 <= k < user.n_points - 1:
                todo = {k}
        if not todo or todo <= done:
            raise naming_user_segment(exc, case) from None
        routed = route_case(user, sorted(todo | done), route_settings, progress)
        try:
            return plan(routed)
        except InfeasibleError as again:
            raise naming_user_segment(again, routed) from None


def naming_user_segment(exc: InfeasibleError, case: Any) -> InfeasibleError:
    """``exc`` of a routed ``case`` with the user's segment of its closest approach
    (``exc.segment``, 0-based, of the routed waypoints) named at the start of the message, e.g.
    ``"segment 1 (waypoint 1 -> 2), routed through OMPL's via points: ..."``; ``exc`` itself
    when it carries no segment or ``case`` is not routed. The attributes are kept."""
    if exc.segment is None or case.route is None:
        return exc
    r = case.route
    k = int(np.searchsorted(r.user_index, int(exc.segment), side="right") - 1)
    n_user = r.user_index.size
    if not 0 <= k < n_user - 1:
        return exc
    return InfeasibleError(
        f"{_labels(n_user - 1)[k]}, routed through OMPL's via points: {exc}",
        exc.min_violation,
        exc.least_violating,
        exc.binding,
        segment=exc.segment,
        time_s=exc.time_s,
    )
