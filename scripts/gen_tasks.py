#!/usr/bin/env python
"""Write the task files of robots/tasks/ (seeded, so the same files every time).

    python scripts/gen_tasks.py [--out robots/tasks]

UR5 and Panda tasks with 3, 6, 10 (and for the Panda 20) joint-space waypoints: a random walk
from a mid-range start (steps of 0.25-0.9 rad per joint, kept within 80 % of each range), with
the Panda's published joint limits (velocity, acceleration, jerk: Franka's FCI documentation)
and, for the UR5, the URDF's velocity limits with ASSUMED acceleration and jerk limits (Universal
Robots publishes none for joint moves).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from planner._io import REPO_ROOT, write_text_atomic

#: Franka Emika Panda joint limits (FCI documentation, "Limits for Panda"): rad/s, rad/s^2,
#: rad/s^3.
PANDA_LIMITS = {
    "velocity_rad_s": [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
    "acceleration_rad_s2": [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
    "jerk_rad_s3": [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
}
#: UR5: the URDF's velocity limits; acceleration and jerk are ASSUMPTIONS of the size UR arms
#: reach in joint moves.
UR5_LIMITS = {
    "velocity_rad_s": [3.15, 3.15, 3.15, 3.2, 3.2, 3.2],
    "acceleration_rad_s2": [8.0, 8.0, 8.0, 12.0, 12.0, 12.0],
    "jerk_rad_s3": [80.0, 80.0, 80.0, 150.0, 150.0, 150.0],
}
#: IRB 2600-12/1.65 (ABB convention): datasheet axis speeds; the accelerations and jerks are the
#: ASSUMPTIONS of robots/irb2600/abb.dh.toml (ABB publishes none).
IRB2600_LIMITS = {
    "velocity_deg_s": [175, 175, 175, 360, 360, 500],
    "acceleration_deg_s2": [700, 700, 700, 1440, 1440, 2000],
    "jerk_deg_s3": [7000, 7000, 7000, 14400, 14400, 20000],
}
RANGES = {
    "irb2600": (
        [-3.1416, -1.6581, -3.1416, -6.9813, -2.0944, -6.9813],
        [3.1416, 2.7053, 1.309, 6.9813, 2.0944, 6.9813],
    ),
    "ur5": (
        [-6.283, -6.283, -3.142, -6.283, -6.283, -6.283],
        [6.283, 6.283, 3.142, 6.283, 6.283, 6.283],
    ),
    "panda": (
        [-2.897, -1.763, -2.897, -3.072, -2.897, -0.018, -2.897],
        [2.897, 1.763, 2.897, -0.07, 2.897, 3.752, 2.897],
    ),
}
STARTS = {
    "irb2600": [0.0, 0.5236, -0.8727, 0.0, 0.7854, 0.0],
    "ur5": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
    "panda": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
}


def walk(robot: str, n_points: int, seed: int) -> np.ndarray:
    """``(n_points, nq)`` joint waypoints (rad)."""
    rng = np.random.default_rng(seed)
    lo, hi = (np.array(v) for v in RANGES[robot])
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    lo80, hi80 = mid - 0.8 * np.minimum(half, math.pi), mid + 0.8 * np.minimum(half, math.pi)
    q = np.array(STARTS[robot], dtype=float)
    out = [q.copy()]
    for _ in range(n_points - 1):
        step = rng.uniform(0.25, 0.9, q.size) * rng.choice([-1.0, 1.0], q.size)
        nxt = q + step
        bounce = (nxt < lo80) | (nxt > hi80)
        nxt[bounce] = q[bounce] - step[bounce]
        q = np.clip(nxt, lo80, hi80)
        out.append(q.copy())
    return np.array(out)


def task_text(name: str, robot: str, W: np.ndarray, limits: dict, comment: str) -> str:
    rows = ",\n".join("  [" + ", ".join(f"{v:.3f}" for v in np.degrees(r)) + "]" for r in W)
    lim = "\n".join(f"{k} = [{', '.join(f'{v:g}' for v in vals)}]" for k, vals in limits.items())
    return (
        f"# {comment}\n# Written by scripts/gen_tasks.py.\n\n"
        f'name = "{name}"\nrobot = "{robot}"\n\n[waypoints]\njoints_deg = [\n{rows},\n]\n\n'
        f"[limits]\n{lim}\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "robots" / "tasks")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for robot, counts, limits, what in (
        ("ur5", (3, 4, 6, 10), UR5_LIMITS, "UR5: URDF velocity limits, ASSUMED acc./jerks"),
        ("panda", (3, 4, 6, 10, 20), PANDA_LIMITS, "Panda: Franka's published joint limits"),
        (
            "irb2600",
            (6, 10),
            IRB2600_LIMITS,
            "IRB 2600 (ABB convention): datasheet speeds, ASSUMED accelerations/jerks",
        ),
    ):
        for n in counts:
            W = walk(robot, n, seed=100 * len(robot) + n)
            name = f"{robot}-{n}"
            text = task_text(name, robot, W, limits, f"{n} joint waypoints. {what}.")
            path = args.out / f"{robot}_{n}.toml"
            write_text_atomic(path, text)
            print(path)


if __name__ == "__main__":
    main()
