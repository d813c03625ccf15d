#!/usr/bin/env python
"""The cost of the clearance constraint in a plan (prints; ``--write-docs`` updates the docs).

    PYTHONPATH=. python scripts/bench_clearance.py [--fes 1500] [--repeats 2] [--write-docs]

Task: robots/tasks/irb2600_obstacle.toml (IRB 2600, four waypoints, one sphere, 30 mm margin,
no self pairs). Measured:

1. the constraint on batches of 45 candidates: candidates drawn log-uniformly in the duration
   box, near the constrained optimum (+-5 %, most on the boundary) and near the fastest timing
   (+-5 %, colliding): ms per candidate, configurations checked per candidate, checker calls
   per batch; beside it the kinematic limits (exact peaks) on the same batches;
2. the polynomial plan (``plan_case``, ``--fes`` evaluations, no ablation, no TOPP-RA, no
   jerk-limited comparison) with and without the obstacle: wall time per stage and the plan's
   duration;
3. the jerk-limited plan (``plan_jerk_limited``, default budgets) with and without the
   constraint.

``--ratios`` instead measures the issue-21 target: every obstacle task of robots/tasks planned
end to end with the CLI (``planner plan --runs 0 --no-animation --quiet``, default budgets) and the
same task without its ``[[obstacles]]`` and ``[clearance]`` tables, alternately in one run
(``--repeats`` pairs, the smallest wall time of each kept): the ratio with / without (target
<= 3). A task no timing can solve (exit 2) is timed to its refusal.

``--write-docs`` replaces the block between ``<!-- bench_clearance:begin -->`` and
``<!-- bench_clearance:end -->`` in docs/performance.md and docs/collisions.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from planner import Robot
from planner._io import REPO_ROOT, write_text_atomic
from planner.case import case_from_spec, load_waypoints, plan_case
from planner.constraints.clearance import ClearanceLimit
from planner.timing import DurationProblem, reference_optimum
from planner.timing.knot_states import plan_jerk_limited
from planner.trajectory.batch import PolyBatch

TASK = REPO_ROOT / "robots" / "tasks" / "irb2600_obstacle.toml"
BEGIN, END = "<!-- bench_clearance:begin -->", "<!-- bench_clearance:end -->"
RATIOS_BEGIN = "<!-- bench_clearance_ratios:begin -->"
RATIOS_END = "<!-- bench_clearance_ratios:end -->"


def _write_block(path: Path, begin: str, end: str, text: str) -> None:
    doc = path.read_text(encoding="utf-8")
    if begin not in doc or end not in doc:
        raise SystemExit(f"{path}: no {begin} ... {end} block to replace")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    write_text_atomic(path, head + begin + "\n" + text + "\n" + end + tail)
    print("wrote", path)


def _counting(checker):
    """Wrap ``checker.min_distance`` to count calls and configurations."""
    stats = {"calls": 0, "configs": 0}
    orig = checker.min_distance

    def md(Q, cutoff=None, exact_cutoff=None):
        stats["calls"] += 1
        stats["configs"] += len(Q)
        return orig(Q, cutoff=cutoff, exact_cutoff=exact_cutoff)

    checker.min_distance = md
    return stats, orig


def bench_constraint(case, fast: np.ndarray, plan: np.ndarray, rng) -> list[list[str]]:
    ch = case.checker
    stats, orig = _counting(ch)
    lo, hi = np.log(case.bounds[:, 0]), np.log(case.bounds[:, 1])
    kin = DurationProblem(case.waypoints, case.limits, case.bounds).constraints
    rows = []
    sets = {
        "log-uniform in the box": np.exp(lo + rng.uniform(size=(450, 3)) * (hi - lo)),
        "near the constrained optimum (+-5 %)": plan * np.exp(rng.uniform(-0.05, 0.05, (450, 3))),
        "near the fastest timing (+-5 %, colliding)": fast
        * np.exp(rng.uniform(-0.05, 0.05, (450, 3))),
    }
    for name, X in sets.items():
        clr = ClearanceLimit(ch)
        stats.update(calls=0, configs=0)
        t0 = time.perf_counter()
        clear = 0
        for i in range(0, len(X), 45):
            clear += int(clr.evaluate(PolyBatch(case.waypoints, X[i : i + 45])).certified.sum())
        dt = (time.perf_counter() - t0) / len(X)
        t0 = time.perf_counter()
        for i in range(0, len(X), 45):
            kin.violation(PolyBatch(case.waypoints, X[i : i + 45]))
        dk = (time.perf_counter() - t0) / len(X)
        rows.append(
            [name, f"{dt * 1e3:.2f}", f"{stats['configs'] / len(X):.0f}",
             f"{stats['calls'] / (len(X) / 45):.1f}", f"{clear}/{len(X)}", f"{dk * 1e6:.0f}"]
        )  # fmt: skip
    ch.min_distance = orig
    return rows


def bench_plan(case, fes: int, repeats: int) -> tuple[list[list[str]], dict]:
    """Each plan ``repeats`` times; the smallest wall time of every stage and in total (the
    machine is shared: the minimum is the least disturbed run) and the CPU time."""
    rows, out = [], {}
    free = dataclasses.replace(case, obstacles=(), clearance=None, checker=None)
    for label, c in (("without the obstacle", free), ("with the obstacle", case)):
        best: dict[str, float] = {}
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = plan_case(c, max_fes=fes, runs=0, n_jobs=1, toppra=False, jerk_limited=False)
            tm = dict(res.timings)
            tm["kinematic"] = tm.get("reference", 0.0) - tm.get("clearance_reference", 0.0)
            tm["wall"], tm["cpu"] = time.perf_counter() - t0, time.process_time() - c0
            for k, v in tm.items():
                best[k] = min(best.get(k, np.inf), v)
        rows.append(
            [label, f"{res.plan_total_s:.4f}", f"{best['kinematic']:.2f}",
             f"{best.get('clearance_reference', 0.0):.2f}", f"{best.get('synchronize', 0.0):.2f}",
             f"{best.get('clearance_check', 0.0):.2f}", f"{best['wall']:.2f}",
             f"{best['cpu']:.2f}"]
        )  # fmt: skip
        out[label] = res
    return rows, out


def bench_jerk_limited(case) -> list[list[str]]:
    rows = []
    for label, cons in (("without", ()), ("with", (ClearanceLimit(case.checker),))):
        t0 = time.perf_counter()
        plan = plan_jerk_limited(case.waypoints, case.limits, constraints=cons)
        wall = time.perf_counter() - t0
        r = case.checker.clearance_of(plan.trajectory, tol=0.002)
        rows.append(
            [f"{label} the constraint", f"{plan.total_s:.4f}", f"{r.min_distance * 1e3:.1f}",
             "yes" if r.clear else "no", f"{wall:.2f}"]
        )  # fmt: skip
    return rows


#: Every obstacle task of robots/tasks (by name).
OBSTACLE_TASKS = tuple(
    sorted(p.stem for p in (REPO_ROOT / "robots" / "tasks").glob("*obstacle*.toml"))
)


def _strip(text: str) -> str:
    """The task without its ``[[obstacles]]`` and ``[clearance]`` tables."""
    out, skip = [], False
    for line in text.splitlines():
        if re.match(r"^\s*\[", line):
            skip = line.strip() in ("[[obstacles]]", "[clearance]")
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n"


def _cli(task: Path, out: Path) -> tuple[float, int]:
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    cmd = [sys.executable, "-m", "planner", "plan", "--waypoints", str(task), "--runs", "0",
           "--no-animation", "--quiet", "--force", "--out", str(out)]  # fmt: skip
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, env=env, capture_output=True, check=False).returncode
    return time.perf_counter() - t0, rc


def bench_ratios(repeats: int) -> list[list[str]]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in OBSTACLE_TASKS:
            task = REPO_ROOT / "robots" / "tasks" / f"{name}.toml"
            free = Path(tmp) / f"{name}_free.toml"
            free.write_text(_strip(task.read_text(encoding="utf-8")), encoding="utf-8")
            best = {"with": (np.inf, 0), "without": (np.inf, 0)}
            for _ in range(repeats):
                for key, path in (("without", free), ("with", task)):
                    wall, rc = _cli(path, Path(tmp) / "out")
                    if wall < best[key][0]:
                        best[key] = (wall, rc)
            w, wo = best["with"], best["without"]
            rows.append([name, f"{wo[0]:.1f}", f"{w[0]:.1f}" + (" (refused, exit 2)" if w[1] == 2
                         else ""), f"{w[0] / wo[0]:.2f}"])  # fmt: skip
            print(rows[-1], flush=True)
    return rows


def table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(out + ["| " + " | ".join(r) + " |" for r in rows])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fes", type=int, default=1500, help="optimizer evaluations per plan")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=2, help="runs of each plan (min is kept)")
    ap.add_argument("--write-docs", action="store_true", help="update docs/performance.md and "
                    "docs/collisions.md")  # fmt: skip
    ap.add_argument("--ratios", action="store_true", help="measure planner plan with / without "
                    "the obstacles of every obstacle task (prints only)")  # fmt: skip
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    if args.ratios:
        rows = bench_ratios(args.repeats)
        text = "\n".join([
            f"Command: `PYTHONPATH=. python scripts/bench_clearance.py --ratios --repeats "
            f"{args.repeats}`: `planner plan --runs 0 --no-animation --quiet` (default budgets) "
            "on every obstacle task of robots/tasks and on the same task without its "
            "`[[obstacles]]` and `[clearance]` tables, alternately in one run, the smallest wall "
            f"time of {args.repeats} pair(s) each. Machine: {os.cpu_count()} CPUs, "
            f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; "
            f"load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end (other "
            "engineers' jobs: both sides of each ratio ran under the same load). Target "
            "(issue 21): ratio <= 3.",
            "",
            table(["task", "without obstacles (s)", "with (s)", "ratio"], rows),
        ])  # fmt: skip
        print(text)
        if args.write_docs:
            _write_block(REPO_ROOT / "docs" / "performance.md", RATIOS_BEGIN, RATIOS_END, text)
        return 0
    robot = Robot.load("irb2600")
    case = case_from_spec(robot, load_waypoints(TASK))
    rng = np.random.default_rng(args.seed)
    fast = reference_optimum(
        DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")
    ).durations
    plan_rows, plans = bench_plan(case, args.fes, args.repeats)
    plan_d = plans["with the obstacle"].coupled.durations
    c_rows = bench_constraint(case, fast, plan_d, rng)
    jl_rows = bench_jerk_limited(case)
    load1 = os.getloadavg()[0]
    text = "\n".join(
        [
            f"Command: `PYTHONPATH=. python scripts/bench_clearance.py --fes {args.fes} "
            f"--repeats {args.repeats}`; task "
            "`robots/tasks/irb2600_obstacle.toml` (IRB 2600, 4 waypoints, one sphere, 30 mm "
            f"margin, 12 robot-obstacle pairs). Machine: {os.cpu_count()} CPUs, "
            f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; "
            f"load average {load0:.1f} at the start, {load1:.1f} at the end (other engineers' "
            "jobs: the times are indicative and pessimistic).",
            "",
            "The constraint on batches of 45 candidates (9 samples per piece, refined to 5 mm):",
            "",
            table(["candidates", "ms / candidate", "configurations / candidate",
                   "checker calls / batch", "certified clear", "kinematic limits, us / candidate"],
                  c_rows),  # fmt: skip
            "",
            f"The polynomial plan (`plan_case`, {args.fes} TFHO evaluations, no ablation, no "
            "TOPP-RA, no jerk-limited comparison), the smallest wall time per stage over "
            f"{args.repeats} runs (s):",
            "",
            table(["case", "plan (s)", "kinematic references (coupled, per joint)",
                   "constrained reference", "optimizer + polish", "certified re-check",
                   "total wall", "total CPU"], plan_rows),  # fmt: skip
            "",
            "The jerk-limited plan (`plan_jerk_limited`, default budgets):",
            "",
            table(["plan", "duration (s)", "closest (mm)", "keeps 30 mm", "wall (s)"],
                  jl_rows),  # fmt: skip
        ]
    )
    print(text)
    if args.write_docs:
        for name in ("performance.md", "collisions.md"):
            path = REPO_ROOT / "docs" / name
            doc = path.read_text(encoding="utf-8")
            if BEGIN not in doc or END not in doc:
                raise SystemExit(f"{path}: no {BEGIN} ... {END} block to replace")
            head, rest = doc.split(BEGIN, 1)
            _, tail = rest.split(END, 1)
            write_text_atomic(path, head + BEGIN + "\n" + text + "\n" + END + tail)
            print("wrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
