#!/usr/bin/env python
"""The comparison suite: every planner on a set of tasks (see docs/comparison.md).

    python scripts/compare_planners.py [--tasks robots/tasks/*.toml] [--jobs N]
        [--dask-scheduler ADDR] [--out out/compare] [--fes 15000] [--seed 0] [--write-docs]

Methods on every task: the 3-5-...-5-3 plan, the jerk-limited plan (ruckig segments, knot
states searched), ruckig stopping at every waypoint, TOPP-RA on the same path and on a cubic
spline (:mod:`planner.case.compare`). Default tasks: the paper's case (``@paper``: the
jerk-limited methods under the 3-5-3 plan's own peaks), the IRB 2600 with datasheet speeds
(``@datasheet``), UR5 and Panda with 3, 6 and 10 waypoints, the IRB 2600 with 6 and 10.
Tasks run in parallel through joblib (``--jobs``, default 2) or on a Dask cluster
(``--dask-scheduler``, the ``cluster`` extra); the numbers are the same either way.

Writes results.md, results.json and figure.png into ``--out`` (replaced whole, atomically) and
prints the summary; ``--write-docs`` also rewrites the measured section of docs/comparison.md;
``--from-results out/compare/results.json`` rewrites them from an earlier run (no planning).
Bad arguments: one line on stderr, exit 2; exit 1 when a task failed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.errors import PlannerError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: list[str] | None = None) -> int:
    p = _Parser(prog="compare_planners.py", description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="+", default=None, metavar="TASK",
                   help="task files or @paper / @datasheet (default: the 10-task suite)")
    p.add_argument("--jobs", type=int, default=2, help="local processes (default 2; -1: all)")
    p.add_argument("--dask-scheduler", default=None, metavar="ADDR",
                   help="run the tasks on this Dask scheduler's cluster (tcp://host:8786)")
    p.add_argument("-o", "--out", type=Path, default=Path("out") / "compare",
                   help="output folder (default out/compare)")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if the planner did not write it (never ., home or a "
                   "repository)")
    p.add_argument("--fes", type=int, default=15000,
                   help="evaluations of each 3-5-3 timing optimisation (default 15000)")
    p.add_argument("--seed", type=int, default=0, help="seed of every task (default 0)")
    p.add_argument("--algorithm", default="tfho", help="optimizer of the 3-5-3 timing")
    p.add_argument("--write-docs", action="store_true",
                   help="also rewrite the measured section of docs/comparison.md")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--from-results", type=Path, default=None, metavar="JSON",
                   help="plan nothing: rewrite the outputs (and with --write-docs the docs) from "
                   "an earlier results.json")
    args = p.parse_args(argv)
    if args.jobs == 0 or args.jobs < -1:
        p.error(f"--jobs must be a positive number or -1, got {args.jobs}")
    from planner._io import prepare_output_dir

    try:
        prepare_output_dir(args.out, force=args.force)  # before any work
    except PlannerError as exc:
        print(f"compare_planners.py: error: {exc}", file=sys.stderr)
        return 2
    from planner.case.compare import SuiteSettings, default_tasks, run_suite
    from planner.case.tasks import task_refs
    from planner.commands._common import command_line
    from planner.report.compare import write_suite

    try:
        if args.from_results is not None:
            import json

            from planner.report.compare import suite_from_dict

            data = json.loads(args.from_results.read_text(encoding="utf-8"))
            res = suite_from_dict(data)
            command = data.get("command") or command_line()
        else:
            refs = task_refs(args.tasks) if args.tasks else default_tasks()
            settings = SuiteSettings(algorithm=args.algorithm, max_fes=args.fes, seed=args.seed)
            res = run_suite(refs, settings, n_jobs=args.jobs,
                            dask_scheduler=args.dask_scheduler, progress=not args.quiet)
            command = command_line()
        write_suite(res, args.out, command=command)
        if args.write_docs:
            from planner.report.compare import update_docs

            update_docs(res, command)
    except (PlannerError, ValueError, OSError, KeyError, TypeError) as exc:
        print(f"compare_planners.py: error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(_summary(res))
        print(f"wrote {args.out}/results.md, results.json and figure.png "
              f"({res.layout}, {res.wall_s:.1f} s wall, {res.cpu_s:.1f} s CPU)")
    for f in res.failures:
        print(f"compare_planners.py: task {f.task} failed: {f.error}", file=sys.stderr)
    return 1 if res.failures else 0


def _summary(res) -> str:
    from planner.case.compare import METHOD_KEYS

    lines = [f"{'task':<18} {'N':>3} {'jerk-lim. s':>11} "
             + " ".join(f"{k[:13]:>13}" for k in METHOD_KEYS[1:])
             + "   JL wall/CPU s  targets"]
    for t, c in zip(res.tasks, res.targets, strict=True):
        jl = t.entry("jerk_limited")
        ratios = " ".join(
            f"{t.ratio(k):13.3f}" if t.ratio(k) is not None else f"{'-':>13}"
            for k in METHOD_KEYS[1:]
        )
        w = "-" if t.jerk_limited_wall_s is None else f"{t.jerk_limited_wall_s:.2f}"
        cpu = "-" if t.jerk_limited_cpu_s is None else f"{t.jerk_limited_cpu_s:.2f}"
        lines.append(f"{t.task:<18} {t.n_points:>3} {jl.total_s if jl else float('nan'):11.4f} "
                     f"{ratios}   {w:>5}/{cpu:<5}     {'met' if c.met else 'NOT MET'}")
    lines.append("(ratios: duration / the jerk-limited plan's)")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
