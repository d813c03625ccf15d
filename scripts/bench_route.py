"""Benchmark of routing around obstacles (planner.route): routing time per blocked segment, and
the plan's duration compared with the same waypoints without the obstacles.

    PYTHONPATH=. python scripts/bench_route.py [--fes 300] [--repeats 1] [--write-docs]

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
    for task in TASKS:
        spec = load_waypoints(REPO / task)
        robot = Robot.load(spec.robot)
        best = None
        for _ in range(args.repeats):
            case = case_from_spec(robot, spec)
            t0 = time.perf_counter()
            res = plan_case(case, max_fes=args.fes, runs=0, toppra=False, n_jobs=1)
            wall = time.perf_counter() - t0
            if best is None or wall < best[1]:
                best = (res, wall)
        res, wall = best
        free = dataclasses.replace(
            case_from_spec(robot, spec), obstacles=(), clearance=None, checker=None
        )
        ref = plan_case(free, max_fes=args.fes, runs=0, toppra=False, n_jobs=1)
        r = res.case.route
        for s in r.segments:
            rows.append(
                f"| `{Path(task).name}` | {s.segment + 1} | {len(s.vias)} | {s.planner} | "
                f"{s.solve_s:.3f} | {s.simplify_s:.2f} | {s.choose_s:.2f} ({s.curve_evaluations}"
                f" curve sets) | {s.route_s:.2f} | {res.plan_name} {res.plan_total_s:.4f} | "
                f"{ref.plan_name} {ref.plan_total_s:.4f} | {wall:.1f} |"
            )
    load1 = os.getloadavg()[0]
    head = (
        f"Command: `PYTHONPATH=. python scripts/bench_route.py --fes {args.fes} --repeats "
        f"{args.repeats}`; {os.cpu_count()} CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}; load average {load0:.1f} at the start, {load1:.1f} at "
        "the end (shared machine: the times are indicative).\n\n"
        "| task | segment | via points | OMPL planner | OMPL solve (s) | shortcuts (s) | via "
        "choice (s) | routing in all (s) | plan with obstacles (s) | same waypoints, no "
        "obstacle (s) | plan_case wall (s) |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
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
