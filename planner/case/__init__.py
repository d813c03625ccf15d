"""The planning case: waypoint files, the pipeline, the report, the figures.

* :mod:`planner.case.waypoints` -- the TOML waypoint format (any robot).
* :mod:`planner.case.pipeline` -- IK -> per-joint timings -> synchronisation -> ablation ->
  TOPP-RA, as library functions (:func:`load_paper_case`, :func:`case_from_spec`,
  :func:`plan_case`).
* :mod:`planner.case.report` -- report.md / report.json / trajectory.csv / figures, atomically.
* :mod:`planner.case.figures` -- the matplotlib figures (Figures 8, 9, 10 and TOPP-RA).
"""

from planner.case.waypoints import WaypointSpec, load_waypoints, parse_waypoints

__all__ = ["WaypointSpec", "load_waypoints", "parse_waypoints"]
