"""``planner batch``: plan many task files (any method) into one folder, on this machine or a
Dask cluster.

    planner batch TASK.toml... --out DIR [--jobs N] [--dask-scheduler ADDR] [--family F]

Writes ``DIR/<task>/`` per task (the ``planner plan`` outputs and the completion marker
``batch.json``) and ``DIR/summary.csv`` / ``DIR/summary.md`` (task, method, total time,
feasible, compute time, error). A failing task is a row of the summary and never stops the
others (exit code 1 when any failed); rerunning the same command skips the finished tasks.
``--out DIR`` is kept and added to (never replaced whole); each task's folder ``DIR/<task>/``
is replaced whole when that task is planned, and one the planner did not write (no marker) is
refused before any planning unless ``--force``, which replaces it; ``--force`` does not plan
finished tasks again (that is ``--no-resume``).
``@paper`` and ``@datasheet`` name the built-in IRB 2600 cases. See
:mod:`planner.case.batch`.
"""

from __future__ import annotations

import argparse
import sys

from planner.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``planner batch``."""
    from planner.commands._common import (
        add_family,
        add_force,
        add_jobs,
        add_no_toppra,
        add_out_dir,
        add_quiet,
        add_seed,
    )

    parser.add_argument(
        "tasks", nargs="+", metavar="TASK",
        help="task TOML files (format: planner.case.waypoints), or @paper / @datasheet",
    )  # fmt: skip
    add_out_dir(parser, "required; kept and resumed: a folder per task, tasks finished earlier "
                "are not planned again", required=True, whole=False)  # fmt: skip
    add_force(parser, "a task's folder DIR/<task>/ (it is replaced whole when the task is "
              "planned; the batch folder itself is kept, and finished tasks are still resumed: "
              "--no-resume plans them again)")  # fmt: skip
    add_jobs(parser, "the tasks planned at once (-1: all cores)")
    parser.add_argument(
        "--dask-scheduler", default=None, metavar="ADDR",
        help="plan on the Dask cluster of this scheduler (e.g. tcp://host:8786; needs the "
        "'cluster' extra); --jobs is then ignored",
    )  # fmt: skip
    add_family(parser, None, "each task file's own method, else auto", method_alias=True)
    parser.add_argument("--robot", default=None,
                        help="robot name or URDF for every task file (default: each file's own)")
    add_seed(parser, "master seed of every task")
    parser.add_argument("--algorithm", default="tfho", help="optimizer (default tfho)")
    parser.add_argument("--fes", type=int, default=15000,
                        help="evaluations per optimisation (default 15000)")
    parser.add_argument("--pop", type=int, default=30, help="population size (default 30)")
    parser.add_argument("--runs", type=int, default=0,
                        help="ablation runs per algorithm (default 0: no ablation)")
    parser.add_argument("--objective", choices=("scaled", "penalty"), default="scaled",
                        help="timing objective (default scaled)")
    add_no_toppra(parser)
    parser.add_argument("--no-animation", action="store_true", help="no animation.html")
    parser.add_argument("--no-resume", action="store_true",
                        help="plan every task again, even those finished earlier")
    add_quiet(parser)


def run(args: argparse.Namespace) -> int:
    """Plan the batch; exit code 0 when every task planned, 1 when some failed."""
    from planner.case.batch import BatchSettings, run_batch
    from planner.case.tasks import task_refs
    from planner.commands._common import command_line

    if args.jobs == 0 or args.jobs < -1:
        raise InputError(f"--jobs must be a positive number or -1 (all cores), got {args.jobs}")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} is a file, expected a folder")
    refs = task_refs(args.tasks, robot=args.robot)
    settings = BatchSettings(
        method=args.family,
        algorithm=args.algorithm,
        max_fes=args.fes,
        pop_size=args.pop,
        runs=args.runs,
        seed=args.seed,
        objective=args.objective,
        toppra=not args.no_toppra,
        animation=not args.no_animation,
        command=command_line(),
    )
    res = run_batch(
        refs,
        args.out,
        settings,
        n_jobs=args.jobs,
        dask_scheduler=args.dask_scheduler,
        progress=not args.quiet,
        resume=not args.no_resume,
        force=args.force,
    )
    if not args.quiet:
        for r in res.rows:
            total = f"{r.total_s:.4f} s" if r.total_s is not None else "-"
            extra = f"  {r.error}" if r.error else ""
            print(f"{r.task:<24} {r.status:<8} {r.method or '-':<13} {total:>12}{extra}")
        print(f"wrote {args.out}/summary.md and summary.csv in {res.wall_s:.1f} s "
              f"({res.layout})")
    for r in res.failed:
        print(f"planner batch: task {r.task} {r.status}: {r.error or 'interrupted'}",
              file=sys.stderr)
    return 1 if res.failed else 0
