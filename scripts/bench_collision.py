"""Benchmark the collision checker: distance queries per second and the certified clearance check.

    python scripts/bench_collision.py [--robot irb2600-paper] [--n 4000] [--batch 1440]

The IRB 2600 against the ten obstacles of robots/examples/irb2600_cell_obstacles.toml, first the
robot-obstacle pairs only, then with the self pairs. Per configuration, three ways:

* coal, every pair (``pinocchio.computeDistances``, what ``CollisionChecker.distances`` runs);
* ``CollisionChecker.min_distance`` (bounding-capsule bounds in numpy, coal for the few pairs
  that can be the closest), exact minimum per configuration;
* the same with ``cutoff=0`` (exact only where a bound says something may be too close).

Configurations: the paper's motion sampled (a realistic workload, clear of the obstacles) and
uniform random ones in the joint ranges (many in collision: the worst case for the pruning).
The batch line times ``min_distance`` on one ``(m * P * k, nq)`` array, e.g. 30 candidates x 3
pieces x 16 samples. Last, the certified clearance of a 10 s 3-5-3 motion through the paper's
waypoints (``clearance_of``, tol 5 mm). Medians of repeated timings; the machine is shared,
so figures are indicative. Prints only; writes nothing.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
import pinocchio as pin

from planner import Robot
from planner._io import robots_dir
from planner._machine import cpu_model, nproc
from planner.case import load_paper_case
from planner.case.obstacles import parse_clearance, parse_obstacles
from planner.kinematics.collision import CollisionChecker
from planner.trajectory.poly353 import Trajectory353

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

CELL = "examples/irb2600_cell_obstacles.toml"


def _median(fn, reps: int = 3) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _every_pair(checker: CollisionChecker, Q: np.ndarray) -> None:
    model, data = checker.model, checker.data
    gm, gd = checker.geometry_model, checker.geometry_data
    for q in Q:
        pin.computeDistances(model, data, gm, gd, q)
        min(r.min_distance for r in gd.distanceResults)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="irb2600-paper")
    parser.add_argument("--n", type=int, default=4000, help="configurations per workload")
    parser.add_argument("--batch", type=int, default=1440, help="rows of the batch timing")
    args = parser.parse_args(argv)

    print(
        f"machine: {cpu_model()}, {nproc()} CPU(s), Python {platform.python_version()}, "
        f"pinocchio {pin.__version__}"
    )
    robot = Robot.load(args.robot)
    doc = tomllib.loads((robots_dir() / CELL).read_text(encoding="utf-8"))
    obstacles = parse_obstacles(doc["obstacles"], CELL)
    margin = parse_clearance(doc.get("clearance"), CELL).margin
    case = load_paper_case()
    traj = Trajectory353(case.waypoints, [2.5, 4.0, 3.5])  # 10 s
    rng = np.random.default_rng(0)
    workloads = {
        "paper motion": traj.evaluate(np.linspace(0.0, traj.duration, args.n)),
        "random": rng.uniform(robot.lower, robot.upper, (args.n, robot.nq)),
    }
    print(f"robot {robot.name}, {len(obstacles)} obstacles ({CELL}), margin {margin * 1e3:g} mm")
    print(
        f"{'pairs':28s} {'workload':13s} {'coal every pair':>16s} {'min_distance':>14s} "
        f"{'cutoff=0':>10s}   (queries/s)"
    )
    for label, self_collision in (("robot-obstacle", False), ("robot-obstacle + self", True)):
        checker = CollisionChecker(robot, obstacles, margin=margin, self_collision=self_collision)
        title = f"{label} ({checker.n_pairs})"
        for wname, Q in workloads.items():
            n_every = min(len(Q), 1000)
            t_every = _median(lambda c=checker, Q=Q, n=n_every: _every_pair(c, Q[:n])) / n_every
            t_min = _median(lambda c=checker, Q=Q: c.min_distance(Q)) / len(Q)
            t_cut = _median(lambda c=checker, Q=Q: c.min_distance(Q, cutoff=0.0)) / len(Q)
            print(
                f"{title:28s} {wname:13s} {1 / t_every:16,.0f} {1 / t_min:14,.0f} "
                f"{1 / t_cut:10,.0f}"
            )
    checker = CollisionChecker(robot, obstacles, margin=margin)
    B = traj.evaluate(rng.uniform(0.0, traj.duration, args.batch))
    t_b = _median(lambda: checker.min_distance(B), reps=5)
    t_c = _median(lambda: checker.min_distance(B, cutoff=0.0), reps=5)
    print(
        f"batch of {args.batch} configurations (e.g. m=30 x P=3 x k=16) on the paper path, "
        f"all pairs: min_distance {t_b * 1e3:.1f} ms, cutoff=0 {t_c * 1e3:.1f} ms"
    )

    t_clear = _median(lambda: checker.clearance_of(traj, tol=0.005))
    res = checker.clearance_of(traj, tol=0.005)
    print(
        f"certified clearance of the {traj.duration:g} s motion (tol 5 mm, {checker.n_pairs} "
        f"pairs): {t_clear:.2f} s, {res.n_samples} samples, step <= {res.max_step * 1e3:.2f} ms,"
        f" pair speed bound <= {res.speed_bound:.2f} m/s"
    )
    print(f"  {res.summary()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
