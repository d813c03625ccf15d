"""The planning case: task files, the paper's case, typed results, the ablation, the pipeline.

* :mod:`planner.case.waypoints` -- the TOML task (waypoint) format (any robot, N waypoints).
* :mod:`planner.case.paper` -- the paper's IRB 2600 case (:func:`load_paper_case`).
* :mod:`planner.case.results` -- the typed results (:class:`Case`, :class:`PlanResult`, ...).
* :mod:`planner.case.ablation` -- the optimizer ablation (Table 9).
* :mod:`planner.case.plan` -- :func:`case_from_spec` and :func:`plan_case`, which only
  orchestrate calls into :mod:`planner.timing`, :mod:`planner.optimize`, :mod:`planner.baseline`.

The outputs (report, figures, trajectory.csv) are made by :mod:`planner.report`.
"""

from planner.case.paper import load_paper_case
from planner.case.plan import case_from_spec, plan_case
from planner.case.results import Case, PlanResult
from planner.case.waypoints import WaypointSpec, load_waypoints, parse_waypoints

__all__ = [
    "Case",
    "PlanResult",
    "WaypointSpec",
    "case_from_spec",
    "load_paper_case",
    "load_waypoints",
    "parse_waypoints",
    "plan_case",
]
