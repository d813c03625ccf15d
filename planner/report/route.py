"""The route of a routed plan in report.json (``route``) and report.md (the Route section):
the via points OMPL added (joint values and tool positions), the planner, its times, and the
clearance of each routed segment before (the straight joint line) and after (the plan)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.case.results import PlanResult

__all__ = ["route_dict", "section_route"]

#: Samples of the plan per routed segment for its "after" clearance (plus the certified check
#: of the whole plan in the Clearance section).
AFTER_SAMPLES = 801


def _ompl_version() -> str:
    try:
        from importlib.metadata import version

        return version("ompl")
    except Exception:  # pragma: no cover - metadata missing
        return "unknown"


def _after(res: PlanResult, first: int, last: int) -> tuple[float, float, float]:
    """Smallest sampled distance and clearance (m) of the plan between knots ``first`` and
    ``last``, and the time (s) of the smallest clearance."""
    traj = res.trajectory
    kn = np.asarray(traj.knots, dtype=float)
    t = np.linspace(kn[first], kn[last], AFTER_SAMPLES)
    md = res.case.checker.min_distance(traj.evaluate(t, 0))
    k = int(np.argmin(md.clearance))
    return float(md.distance.min()), float(md.clearance[k]), float(t[k])


def route_dict(res: PlanResult) -> dict[str, Any] | None:
    """The ``route`` entry of report.json (``None`` when no via point was added)."""
    route = res.case.route
    if route is None:
        return None
    robot = res.case.robot
    user = route.user_index
    segs = []
    for s in route.segments:
        first, last = int(user[s.segment]), int(user[s.segment + 1])
        d_after, c_after, t_after = _after(res, first, last)
        tcp = robot.fk_batch(s.vias)[:, :3, 3] if len(s.vias) else np.zeros((0, 3))
        segs.append(
            {
                "segment": s.segment + 1,
                "between_waypoints": [s.segment + 1, s.segment + 2],
                "found_by": f"OMPL {_ompl_version()} {s.planner}",
                "planner": s.planner,
                "via_points_rad": s.vias.tolist(),
                "via_points_deg": np.degrees(s.vias).tolist(),
                "via_points_tcp_m": tcp.tolist(),
                "via_knot_indices": list(range(first + 1, last)),
                "ompl_solve_s": s.solve_s,
                "simplify_s": s.simplify_s,
                "via_choice_s": s.choose_s,
                "route_s": s.route_s,
                "curve_evaluations": s.curve_evaluations,
                "states_checked": s.n_states,
                "search_buffer_m": s.buffer_m,
                "full_joint_range": s.full_range,
                "path_vertices": int(s.path.shape[0]),
                "clearance_before_m": s.straight.lower_bound,
                "clearance_after_m": c_after,
                "min_distance_after_m": d_after,
                "time_of_closest_after_s": t_after,
                "curve_checks": [
                    {
                        "family": c.family,
                        "duration_s": c.duration_s,
                        "certified_clearance_m": c.clearance_lower_bound,
                        "clear": c.clear,
                    }
                    for c in s.curves
                ],
            }
        )
    st = route.settings
    return {
        "found_by": "OMPL",
        "ompl_version": _ompl_version(),
        "planner": st.planner,
        "time_budget_per_segment_s": st.time_budget_s,
        "seed": st.seed,
        "n_added": route.n_added,
        "is_via": route.is_via.tolist(),
        "user_waypoints_rad": route.user_waypoints.tolist(),
        "seconds": float(res.case.timings.get("route", route.seconds)),
        "segments": segs,
    }


def section_route(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """The Route section of report.md (nothing for an unrouted plan)."""
    r = rd.get("route")
    if not r:
        return []
    from planner.report.markdown import md_table

    L = [
        "",
        "## Route around the obstacles (OMPL)",
        "",
        f"The clearance proved {len(r['segments'])} segment(s) blocked: no timing of the "
        f"straight path keeps the margin. OMPL {r['ompl_version']} ({r['planner']}, seed "
        f"{r['seed']}, {r['time_budget_per_segment_s']:g} s budget per segment) found a path "
        "in joint space with the task's collision checker and margin (motions certified by the "
        "lever-arm bound), shortened by shortcuts; the fewest via points that keep the margin "
        f"under both families' curves were added ({r['n_added']} in all). The plan passes "
        "every via point without stopping and every user waypoint in order.",
        "",
    ]
    rows = []
    for s in r["segments"]:
        for k, (q, p) in enumerate(zip(s["via_points_deg"], s["via_points_tcp_m"], strict=True)):
            rows.append(
                [
                    f"{s['segment']}",
                    f"via {k + 1} (knot {s['via_knot_indices'][k] + 1})",
                    ", ".join(f"{v:.2f}" for v in q),
                    ", ".join(f"{1e3 * v:.1f}" for v in p),
                ]
            )
    L.append(md_table(["segment", "point", "joints (deg)", "TCP position (mm)"], rows))
    L.append("")
    rows = []
    for s in r["segments"]:
        curves = "; ".join(
            f"{c['family']} {c['duration_s']:.3f} s, {c['certified_clearance_m'] * 1e3:+.1f} mm"
            for c in s["curve_checks"]
        )
        rows.append(
            [
                f"{s['segment']} (waypoints {s['between_waypoints'][0]} -> "
                f"{s['between_waypoints'][1]})",
                s["found_by"],
                f"{s['ompl_solve_s']:.3f}",
                f"{s['route_s']:.2f}",
                f"{s['clearance_before_m'] * 1e3:+.1f}",
                f"{s['clearance_after_m'] * 1e3:+.1f}",
                curves or "n/a",
            ]
        )
    L.append(
        md_table(
            [
                "segment",
                "found by",
                "OMPL solve (s)",
                "routing in all (s)",
                "clearance before (mm)",
                "clearance after (mm)",
                "curve checks (certified clearance beyond the margin)",
            ],
            rows,
        )
    )
    L += [
        "",
        "Clearance is distance minus the margin (negative: the margin is broken). Before: the "
        "straight joint line of the segment (the smallest of 401 samples). After: the plan in "
        "that segment (smallest of 801 samples; the certified check of the whole plan is in "
        "the Clearance section).",
    ]
    if not math.isfinite(r["seconds"]):  # pragma: no cover
        return L
    L.append(f"Routing took {r['seconds']:.2f} s in all.")
    return L
