#!/usr/bin/env python
"""Benchmark: wall time of the default IRB 2600 run (`scripts/plan_irb2600.py`, all defaults).

    python scripts/bench_plan.py [--repeat 1] [--jobs 2] [--solves 5] [--no-peer]

Runs the command in a subprocess (imports included) into a temporary folder that is deleted
afterwards: it writes nothing else. Prints the wall time of each repeat, the phase timings of
report.json and the load average (the machine is shared: a high load makes the figure
pessimistic). Target: <= 20 s on a 2-core machine.

In the same run, beside it (unless ``--no-peer``), in this process: the planning core alone
(``plan_case(load_paper_case("paper"), runs=0, toppra=False)``: reference optima, per-joint and
coupled TFHO timing at 15,000 evaluations, no ablation, no outputs) and its peer, the
time-optimal planner TOPP-RA on the same case (the four Table 8 waypoints, 80 deg/s velocity
limits, acceleration limits equal to the 3-5-3 plan's peaks as the pipeline sets them), on the
plan's own path and on a cubic spline through the waypoints; medians of ``--solves`` solves.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _median(values: list[float]) -> float:
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def bench_inprocess(solves: int) -> list[tuple[str, float, str]]:
    """Planning core and TOPP-RA on the paper case in this process: ``(label, median s, note)``."""
    import numpy as np

    t0 = time.perf_counter()
    from planner.baseline import retime_ppoly, retime_spline
    from planner.case import load_paper_case, plan_case

    t_import = time.perf_counter() - t0
    case_s, core_s, plan_s = [], [], []
    res = None
    for _ in range(solves):
        t0 = time.perf_counter()
        case = load_paper_case("paper")
        t1 = time.perf_counter()
        res = plan_case(case, runs=0, toppra=False, n_jobs=1)
        t2 = time.perf_counter()
        case_s.append(t1 - t0)
        plan_s.append(t2 - t1)
        core_s.append(res.timings["per_joint"] + res.timings["synchronize"])
    assert res is not None
    total = res.sync_coupled["total_s"]
    lim = res.case.limits
    vel = np.asarray(lim.velocity, dtype=float)
    acc = np.asarray(res.trajectory.peaks().qdd, dtype=float).copy()  # as the pipeline does
    acc = np.where(acc > 1e-12, acc, 1.0)
    ppoly = res.trajectory.to_ppoly()
    rows = [
        ("imports (planner.case, planner.baseline)", t_import, "once"),
        ("load_paper_case: TOML, robot model, IK of the 4 waypoints", _median(case_s), ""),
        (
            "planner core: per-joint + coupled TFHO, 15,000 evaluations each",
            _median(core_s),
            f"coupled total {total:.4f} s",
        ),
        (
            "plan_case(runs=0, toppra=False): + 7 reference optima, sampling",
            _median(plan_s),
            f"coupled total {total:.4f} s",
        ),
    ]
    for label, fn in (
        ("peer TOPP-RA, the plan's own path", lambda: retime_ppoly(ppoly, vel, acc)),
        ("peer TOPP-RA, cubic spline through the waypoints",
         lambda: retime_spline(res.case.waypoints, vel, acc)),
    ):
        t0 = time.perf_counter()
        fn()  # warm-up (first call: toppra's imports and set-up)
        first = time.perf_counter() - t0
        times, dur, grid = [], 0.0, 0
        for _ in range(solves):
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
            dur, grid = out.duration, len(out.gridpoints)
        rows.append((label, _median(times), f"duration {dur:.4f} s, {grid} grid points; first call "
                     f"{first * 1e3:.0f} ms"))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="number of timed runs (default 1)")
    ap.add_argument("--jobs", type=int, default=2, help="--jobs of the run (default 2)")
    ap.add_argument("--solves", type=int, default=5,
                    help="in-process solves per peer figure, median (default 5)")
    ap.add_argument("--no-peer", action="store_true", help="skip the in-process peers")
    args = ap.parse_args()
    if args.repeat < 1 or args.solves < 1:
        ap.error(f"--repeat and --solves must be >= 1, got {args.repeat}, {args.solves}")
    walls = []
    for k in range(args.repeat):
        with tempfile.TemporaryDirectory(prefix="bench_plan_") as tmp:
            out = Path(tmp) / "irb2600"
            load0 = os.getloadavg()[0]
            t0 = time.perf_counter()
            res = subprocess.run(
                [
                    sys.executable,
                    str(REPO / "scripts" / "plan_irb2600.py"),
                    "--out",
                    str(out),
                    "--quiet",
                    "--jobs",
                    str(args.jobs),
                ],
                capture_output=True,
                text=True,
                cwd=tmp,
            )
            wall = time.perf_counter() - t0
            load1 = os.getloadavg()[0]
            if res.returncode != 0:
                print(res.stderr, file=sys.stderr)
                return res.returncode
            rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
        walls.append(wall)
        phases = ", ".join(f"{p} {v:.2f}" for p, v in rep["timings_s"].items())
        print(
            f"run {k + 1}: wall {wall:.2f} s (load average {load0:.2f} -> {load1:.2f}, "
            f"{os.cpu_count()} CPUs)"
        )
        print(f"  phases (s): {phases}")
        print(
            f"  total {rep['synchronized_coupled']['total_s']:.4f} s, TFHO ablation mean "
            f"{rep['ablation']['TFHO']['mean']:.6f} std {rep['ablation']['TFHO']['std']:.2e}"
        )
    print(
        f"default run wall time: min {min(walls):.2f} s over {len(walls)} run(s); "
        f"target <= 20 s: {'met' if min(walls) <= 20.0 else 'NOT met'}"
    )
    if args.no_peer:
        return 0
    load0 = os.getloadavg()[0]
    rows = bench_inprocess(args.solves)
    load1 = os.getloadavg()[0]
    import numpy as np

    print(
        f"\nsame run, in process, median of {args.solves} (load average {load0:.2f} -> "
        f"{load1:.2f}; Python {platform.python_version()}, numpy {np.__version__}, "
        f"{os.cpu_count()} CPUs, {_cpu_model()}):"
    )
    print("| measurement | wall | note |")
    print("|---|---|---|")
    for label, t, note in rows:
        print(f"| {label} | {t * 1e3:.0f} ms | {note} |")
    print(f"| whole command `plan_irb2600.py` (subprocess, min) | {min(walls) * 1e3:.0f} ms | "
          f"{len(walls)} run(s), --jobs {args.jobs} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
