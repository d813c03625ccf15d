"""Benchmark: size and write time of the Meshcat animation HTML (planner.viz.animation).

A 10 s, 6-joint trajectory through the paper's four IRB 2600 waypoints (Table 8), sampled every
1 ms like a planner output, is read from CSV and exported with ``write_animation`` (the work of
``planner animate``). Prints the file size and the best / median time of a few runs. Targets
(issue 6): at most 3 MB and at most 3 s for the IRB 2600 case. The machine is shared, so the
times are pessimistic.

    python scripts/bench_animation.py [--repeats 5] [--fps 30] [--ur5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from planner._io import robots_dir

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


def _trajectory(waypoints: np.ndarray, duration: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Quintic (rest-to-rest) blends between consecutive waypoints, equal segment durations."""
    t = np.arange(0.0, duration + dt / 2, dt)
    n_seg = len(waypoints) - 1
    seg = np.minimum((t / duration * n_seg).astype(int), n_seg - 1)
    u = t / duration * n_seg - seg
    s = u**3 * (10 - 15 * u + 6 * u**2)
    q = waypoints[seg] + s[:, None] * (waypoints[seg + 1] - waypoints[seg])
    return t, q


def _write_csv(path: Path, t: np.ndarray, q: np.ndarray) -> None:
    n = q.shape[1]
    header = "t," + ",".join(f"q{i + 1}" for i in range(n))
    np.savetxt(path, np.column_stack([t, q]), delimiter=",", header=header, comments="", fmt="%.9g")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--ur5", action="store_true", help="also time the UR5 (meshes)")
    args = ap.parse_args()

    t0 = time.perf_counter()
    import planner
    from planner.viz.animation import read_trajectory_csv, write_animation

    print(f"import planner.viz.animation: {time.perf_counter() - t0:.2f} s")
    case = tomllib.loads((robots_dir() / "irb2600" / "paper_case.toml").read_text())
    wp = np.array(case["table8"]["joints_rad"])
    cases = [("irb2600-paper", wp)]
    if args.ur5:
        ur5_wp = np.radians(
            [[0, -90, 90, -90, -90, 0], [30, -75, 80, -95, -90, 15], [75, -60, 60, -90, -90, 40]]
        )
        cases.append(("ur5", ur5_wp))
    with tempfile.TemporaryDirectory() as tmp:
        for name, waypoints in cases:
            robot = planner.Robot.load(name)
            t, q = _trajectory(waypoints, 10.0, 1e-3)
            csv_path = Path(tmp) / f"{name}.csv"
            _write_csv(csv_path, t, q)
            out = Path(tmp) / f"{name}.html"
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                tt, qq = read_trajectory_csv(csv_path, nq=robot.nq)
                write_animation(robot, tt, qq, out, waypoints=waypoints, fps=args.fps)
                times.append(time.perf_counter() - start)
            size = out.stat().st_size
            print(
                f"{name}: {len(t)} samples, 10 s, {robot.nq} joints, fps {args.fps:g}: "
                f"file {size / 1e6:.2f} MB, read CSV + write HTML best {min(times):.2f} s, "
                f"median {float(np.median(times)):.2f} s ({args.repeats} runs)"
            )


if __name__ == "__main__":
    main()
