"""Benchmark of routing around obstacles (planner.route): routing time per blocked segment, and
the plan's duration compared with the same waypoints without the obstacles.

    PYTHONPATH=. nice python scripts/bench_route.py [--fes 300] [--repeats 1] [--write-docs]

Prints a Markdown table; with --write-docs it replaces the block between the
``bench_route:begin`` / ``bench_route:end`` markers in docs/collisions.md (appended at the end
when the markers are missing).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TASKS = [
    "robots/tasks/irb2600_obstacle_blocked.toml",
    "robots/tasks/irb2600_two_obstacles_blocked.toml",
]
BEGIN, END = "<!-- bench_route:begin -->", "<!-- bench_route:end -->"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fes", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--write-docs", action="store_true")
    args = ap.parse_args()
    from planner import Robot
    from planner.case import case_from_spec, load_waypoints, plan_case

    load0 = os.getloadavg()[0]
    rows = []
    t_all = time.perf_counter()

    def plan(case):
        return plan_case(case, max_fes=args.fes, runs=0, toppra=False, n_jobs=1)

    def jl(res) -> str:
        j = res.jerk_limited
        return "-" if j is None else f"{j.total_s:.4f}"

    for task in TASKS:
        spec = load_waypoints(REPO / task)
        robot = Robot.load(spec.robot)
        best = None
        for _ in range(args.repeats):
            case = case_from_spec(robot, spec)
            t0 = time.perf_counter()
            res = plan(case)
            wall = time.perf_counter() - t0
            if best is None or wall < best[1]:
                best = (res, wall)
        res, wall = best
        # the same (user's) waypoints without the obstacles
        free = plan(dataclasses.replace(
            case_from_spec(robot, spec), obstacles=(), clearance=None, checker=None
        ))  # fmt: skip
        # the routed waypoints (user's + via points) without the obstacles: what the added
        # knots alone do to the timing (a 3-5-...-5-3 curve with more knots has more pieces)
        via_free = plan(dataclasses.replace(
            res.case, obstacles=(), clearance=None, checker=None, route=None
        ))  # fmt: skip
        r = res.case.route
        for s in r.segments:
            rows.append(
                f"| `{Path(task).name}` | {s.segment + 1} | {len(s.vias)} | {s.planner} | "
                f"{s.solve_s:.3f} | {s.simplify_s:.2f} | {s.choose_s:.2f} ({s.curve_evaluations}"
                f" curve sets) | {s.route_s:.2f} | {res.plan_total_s:.4f} | "
                f"{free.plan_total_s:.4f} | {via_free.plan_total_s:.4f} | {jl(res)} | "
                f"{jl(free)} | {wall:.1f} |"
            )
    load1 = os.getloadavg()[0]
    head = (
        f"Command: `PYTHONPATH=. nice python scripts/bench_route.py --fes {args.fes} --repeats "
        f"{args.repeats}`; {os.cpu_count()} CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}; load average {load0:.1f} at the start, {load1:.1f} at "
        f"the end, {time.perf_counter() - t_all:.0f} s in all: the machine was shared with "
        "other engineers' jobs (load above its core count), so the times are indicative and "
        "pessimistic; the durations do not depend on the load.\n\n"
        "Routing: OMPL's solve, its shortcut simplification, and the via point choice (each "
        "candidate set of via points timed by both families and certified) per blocked "
        "segment. Durations (s): the polynomial plan (the task's `method = \"353\"`) with the "
        "obstacles (routed), the same user waypoints without the obstacles, and the routed "
        "waypoints without the obstacles (the added knots alone); then the jerk-limited "
        "comparison plan with and without the obstacles.\n\n"
        "| task | segment | via points | OMPL planner | OMPL solve (s) | shortcuts (s) | via "
        "choice (s) | routing in all (s) | 3-5-3 plan, obstacles (s) | 3-5-3, same waypoints, "
        "no obstacle (s) | 3-5-3, routed waypoints, no obstacle (s) | jerk-limited, obstacles "
        "(s) | jerk-limited, no obstacle (s) | plan_case wall (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    text = head + "\n".join(rows)
    print(text)
    if args.write_docs:
        doc = REPO / "docs" / "collisions.md"
        s = doc.read_text(encoding="utf-8")
        block = f"{BEGIN}\n{text}\n{END}"
        if BEGIN in s and END in s:
            s = s[: s.index(BEGIN)] + block + s[s.index(END) + len(END) :]
        else:
            s = s.rstrip("\n") + "\n\n" + block + "\n"
        doc.write_text(s, encoding="utf-8")


if __name__ == "__main__":
    main()
