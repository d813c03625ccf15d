#!/usr/bin/env python
"""Benchmark: wall time of the default IRB 2600 run (`scripts/plan_irb2600.py`, all defaults).

    python scripts/bench_plan.py [--repeat 1] [--jobs 2]

Runs the command in a subprocess (imports included) into a temporary folder that is deleted
afterwards: it writes nothing else. Prints the wall time of each repeat, the phase timings of
report.json and the load average (the machine is shared: a high load makes the figure
pessimistic). Target: <= 20 s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="number of timed runs (default 1)")
    ap.add_argument("--jobs", type=int, default=2, help="--jobs of the run (default 2)")
    args = ap.parse_args()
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
