#!/usr/bin/env python
"""Reproduce the paper's benchmark study (Section 4.1): Tables 3, 4, 5 and Figures 4, 6, 7.

Usage::

    python scripts/benchmark_functions.py [--runs 30] [--budget iterations|fes|both]
        [--jobs N] [--out DIR] [--functions F1,F2,...] [--no-shifted] [--seed S]
        [--dask-scheduler tcp://host:8786] [--from-results results.json]

Writes ``report.md``, ``results.json`` and PNG figures into ``DIR`` (default
``out/benchmarks/`` of the current folder), atomically; ``DIR`` is checked before any work (new,
empty or an earlier planner output, unless ``--force``: see docs/usage.md). ``--jobs -1``
(default) uses all cores through joblib; ``--dask-scheduler`` runs the same cells on a Dask
cluster via joblib's Dask backend (``pip install '.[cluster]'``). Bad arguments: one line on
stderr, exit 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner._io import prepare_output_dir, read_text_capped
from planner.cli import Terminated, sigterm_as_interrupt
from planner.errors import PlannerError

#: Largest results.json read by --from-results (bytes; a full study is a few MB).
MAX_RESULTS_BYTES = 256 * 1024 * 1024


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: list[str] | None = None) -> int:
    from planner.benchmarks.functions import FUNCTIONS, SHIFTED

    p = _Parser(prog="benchmark_functions.py", description=__doc__.splitlines()[0],
                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--runs", type=int, default=30, help="independent runs per cell (>= 2)")
    p.add_argument("--budget", choices=("iterations", "fes", "both"), default="both",
                   help="the paper's budgets: 500 iterations, 15,000 evaluations, or both")
    p.add_argument("--jobs", type=int, default=-1, help="joblib processes (-1: all cores)")
    p.add_argument("-o", "--out", default=str(Path("out") / "benchmarks"),
                   help="output folder (below the current folder)")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if it is a non-empty folder the planner did not write")
    p.add_argument("--functions", default=None,
                   help="comma-separated subset, e.g. F1,F5,F1s (none given: F1-F9 and the "
                   "shifted ones)")
    p.add_argument("--no-shifted", action="store_true", help="skip the shifted functions")
    p.add_argument("--extras", action="store_true",
                   help="add the columns FHO-paper and TFHO-lit (about a third more CPU)")
    p.add_argument("--seed", type=int, default=2026, help="master seed of the study")
    p.add_argument("--dask-scheduler", default=None, help="Dask scheduler address")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--from-results", default=None, metavar="JSON",
                   help="only rewrite report and figures from an existing results.json")
    args = p.parse_args(argv)
    if args.runs < 2:
        p.error(f"--runs must be >= 2, got {args.runs}")
    if args.jobs == 0:
        p.error("--jobs must be a positive number or -1, got 0")
    try:
        prepare_output_dir(args.out, force=args.force)  # before any work
    except PlannerError as exc:
        print(f"benchmark_functions.py: error: {exc}", file=sys.stderr)
        return 2
    from planner.benchmarks.study import (
        DEFAULT_ENTRIES,
        EXTRA_ENTRIES,
        StudyConfig,
        run_study,
        write_outputs,
    )

    budgets = ("iterations", "fes") if args.budget == "both" else (args.budget,)
    if args.functions:
        funcs = tuple(f.strip() for f in args.functions.split(",") if f.strip())
    else:
        funcs = tuple(FUNCTIONS) + (() if args.no_shifted else tuple(SHIFTED))
    if args.from_results:
        import json

        try:
            results = json.loads(read_text_capped(args.from_results, MAX_RESULTS_BYTES,
                                                  "results file", "JSON"))
            results.pop("analysis", None)
            out = write_outputs(results, args.out)
        except (PlannerError, ValueError, OSError, KeyError) as exc:
            print(f"benchmark_functions.py: error: {exc}", file=sys.stderr)
            return 2
        print(f"rewrote {out}/report.md and figures from {args.from_results}")
        return 0
    try:
        entries = DEFAULT_ENTRIES + (EXTRA_ENTRIES if args.extras else ())
        cfg = StudyConfig(runs=args.runs, budgets=budgets, functions=funcs, seed=args.seed,
                          entries=entries)
        cfg.validate()
        results = run_study(cfg, n_jobs=args.jobs, progress=not args.quiet,
                            dask_scheduler=args.dask_scheduler)
        out = write_outputs(results, args.out)
    except (PlannerError, ValueError, OSError) as exc:
        print(f"benchmark_functions.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}/report.md, results.json and figures in {results['elapsed_s']:.1f} s")
    return 0


def _main() -> int:
    """:func:`main` with SIGTERM unwinding like Ctrl-C (no temporary folder left behind)."""
    try:
        with sigterm_as_interrupt():
            return main()
    except Terminated:
        print("benchmark_functions.py: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("benchmark_functions.py: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(_main())
