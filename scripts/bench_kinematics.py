"""Benchmark the kinematics: FK per call, DLS IK per solve, OPW IK per pose (batched).

    python scripts/bench_kinematics.py [--robot irb2600-paper] [--n-ik 300] [--n-opw 10000]

Targets on a 2-core machine: FK <= 20 us per call (from Python), DLS <= 1 ms per solve,
OPW <= 20 us per pose. Numbers are medians of repeated timings; a loaded machine makes them
pessimistic.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planner import Robot
from planner.kinematics.opw import irb2600_ik_paper


def _median_us(fn, reps: int, inner: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times) * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="irb2600-paper")
    parser.add_argument("--n-ik", type=int, default=300, help="DLS solves to time")
    parser.add_argument("--n-opw", type=int, default=10_000, help="poses per OPW batch")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    robot = Robot.load(args.robot)
    rng = np.random.default_rng(args.seed)
    q = rng.uniform(robot.lower, robot.upper)
    fk_us = _median_us(lambda: robot.fk(q), reps=21, inner=2000)

    Q = rng.uniform(robot.lower, robot.upper, (args.n_ik, robot.nq))
    T = robot.fk_batch(Q)
    robot.ik(T[0])  # build the restart seed sample outside the timing
    ik_times, ok, iters = [], 0, []
    for t in T:
        t0 = time.perf_counter()
        res = robot.ik(t)
        ik_times.append(time.perf_counter() - t0)
        ok += res.success
        iters.append(res.iterations)
    ik_us = statistics.median(ik_times) * 1e6
    ik_mean_us = statistics.fmean(ik_times) * 1e6

    rows = [
        ("FK (Robot.fk, one call)", fk_us, 20.0, ""),
        (
            "DLS IK (Robot.ik, median solve)",
            ik_us,
            1000.0,
            f"mean {ik_mean_us:.0f} us, success {ok}/{len(T)}, "
            f"median {statistics.median(iters):.0f} iterations",
        ),
    ]
    if args.robot.startswith("irb2600"):
        Qo = rng.uniform(robot.lower, robot.upper, (args.n_opw, robot.nq))
        To = robot.fk_batch(Qo)
        if args.robot == "irb2600":
            from planner.kinematics.opw import irb2600_ik_abb as solve
        else:
            solve = irb2600_ik_paper
        opw_us = _median_us(lambda: solve(To), reps=7, inner=1) / args.n_opw
        rows.append((f"OPW IK (8 solutions, batch of {args.n_opw})", opw_us, 20.0, "per pose"))

    print(f"kinematics benchmark, robot {args.robot!r} (median times)")
    print(f"{'operation':<42} {'time':>12} {'target':>10}  status  notes")
    for name, us, target, note in rows:
        status = "ok" if us <= target else "SLOW"
        print(f"{name:<42} {us:>9.2f} us {target:>7.0f} us  {status:<6}  {note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
