"""Route around obstacles: OMPL 2 finds via points in joint space when no timing of the
user's waypoints keeps the clearance margin, and the trajectory families time the new path.

* :mod:`planner.route.motion` -- state validity (the task's collision checker and margin) and
  certified straight-line motions (the lever-arm bound, no fixed resolution);
* :mod:`planner.route.search` -- the OMPL search (RRT-Connect, BIT*, RRT*), seeded, with
  OMPL's shortcut simplification;
* :mod:`planner.route.via` -- the fewest via points that keep the margin under both families'
  curves;
* :mod:`planner.route.route` -- :func:`route_waypoints`, :func:`blocked_segments` and the
  typed results (:class:`RouteResult`, :class:`SegmentRoute`, :class:`RouteSettings`).

See docs/collisions.md, "Routing around obstacles".
"""

from planner.route.motion import MotionCheck, MotionChecker
from planner.route.route import (
    DEFAULT_BUDGET_S,
    RouteError,
    RouteResult,
    RouteSettings,
    SegmentRoute,
    blocked_segments,
    route_waypoints,
    straight_clearance,
)
from planner.route.search import PLANNERS, NoPathError, SearchResult, search_path
from planner.route.via import CurveCheck, choose_vias, family_curves, insert_vias

__all__ = [
    "DEFAULT_BUDGET_S",
    "PLANNERS",
    "CurveCheck",
    "MotionCheck",
    "MotionChecker",
    "NoPathError",
    "RouteError",
    "RouteResult",
    "RouteSettings",
    "SearchResult",
    "SegmentRoute",
    "blocked_segments",
    "choose_vias",
    "family_curves",
    "insert_vias",
    "route_waypoints",
    "search_path",
    "straight_clearance",
]
