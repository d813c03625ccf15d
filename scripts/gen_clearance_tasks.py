#!/usr/bin/env python
"""Design the two obstacle tasks of robots/tasks/ (deterministic: the same files every time).

    python scripts/gen_clearance_tasks.py [--out robots/tasks] [--check]

Both are IRB 2600 (ABB convention) tasks through four joint waypoints, planned with the
polynomial 3-5-3 family (``method = "353"``), datasheet speeds and the ASSUMED accelerations
and jerks of robots/tasks/irb2600_*.toml, one sphere and a 30 mm margin:

* ``irb2600_obstacle.toml``: the sphere sits where the kinematically fastest plan's middle
  piece passes: that plan would put link geometry 10 mm INTO the sphere. In the 3-5-3 family
  the middle quintic's shape depends on the duration ratios, so a slower ratio bends the path
  away: the plan with the clearance constraint keeps the margin.
* ``irb2600_obstacle_blocked.toml``: the sphere sits beside the FIRST piece, 15 mm from the
  arm (inside the 30 mm margin). The 3-5-3 end pieces are straight lines in joint space for
  every timing (``x0 + (x1 - x0) (t / d1)^3``), so no timing can keep the margin: the plan is
  reported infeasible, naming the closest approach.

How the first sphere is placed: the tool position in the middle of the middle piece is
computed for the fastest plan and for 300 seeded alternative duration vectors (log-uniform,
+-0.5 around it); the sphere goes on the side opposite to their mean displacement, at the
offset (bisection) where the fastest plan's certified closest distance is -10 mm.
``--check`` also plans both with :func:`planner.case.plan_case` and prints the results.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from planner import Robot
from planner._io import REPO_ROOT, write_text_atomic
from planner.constraints.limits import JointLimits
from planner.kinematics.collision import CollisionChecker, Obstacle
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import default_box, poly_trajectory

#: The four waypoints (deg, ABB convention): a sweep of joint 1 with the arm raised.
WAYPOINTS_DEG = [
    [-60.0, 20.0, -20.0, 0.0, 40.0, 0.0],
    [-30.0, 40.0, -40.0, 20.0, 50.0, 10.0],
    [30.0, 10.0, -10.0, -20.0, 30.0, -10.0],
    [60.0, 30.0, -30.0, 0.0, 45.0, 0.0],
]
#: IRB 2600 datasheet speeds; accelerations and jerks are ASSUMPTIONS (as in gen_tasks.py).
LIMITS = {
    "velocity_deg_s": [175, 175, 175, 360, 360, 500],
    "acceleration_deg_s2": [700, 700, 700, 1440, 1440, 2000],
    "jerk_deg_s3": [7000, 7000, 7000, 14400, 14400, 20000],
}
MARGIN_M = 0.03
RADIUS_M = 0.1
#: Certified closest distance (m) of the fastest plan to the first sphere (negative: inside).
TARGET_AVOIDABLE_M = -0.010
#: Distance (m) of the first piece to the second sphere (inside the margin).
TARGET_BLOCKED_M = 0.015


def _limits(robot: Robot) -> JointLimits:
    d = math.pi / 180.0
    return JointLimits(
        lower=robot.lower,
        upper=robot.upper,
        velocity=np.array(LIMITS["velocity_deg_s"]) * d,
        acceleration=np.array(LIMITS["acceleration_deg_s2"]) * d,
        jerk=np.array(LIMITS["jerk_deg_s3"]) * d,
        n=robot.nq,
    )


def _tool_at(robot: Robot, W: np.ndarray, d: np.ndarray, piece: int, u: float) -> np.ndarray:
    tr = poly_trajectory(W, d)
    kn = tr.knots
    t = kn[piece] + u * (kn[piece + 1] - kn[piece])
    return robot.fk_batch(tr.evaluate([t], 0))[0, :3, 3]


def _place(robot: Robot, traj, centre_of, target: float) -> Obstacle:
    """The sphere at ``centre_of(offset)`` whose certified closest distance to ``traj`` is
    ``target`` (bisection on the offset, m)."""

    def dist(off: float) -> float:
        ob = Obstacle.sphere("ball", RADIUS_M, centre_of(off))
        ch = CollisionChecker(robot, [ob], margin=MARGIN_M, self_collision=False)
        return ch.clearance_of(traj, tol=0.001).min_distance

    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if dist(mid) < target else (lo, mid)
    return Obstacle.sphere("ball", RADIUS_M, np.round(centre_of(hi), 4))


def design() -> dict[str, tuple[Obstacle, str]]:
    """The two obstacles and a comment line each."""
    robot = Robot.load("irb2600")
    W = np.deg2rad(WAYPOINTS_DEG)
    lim = _limits(robot)
    ref = reference_optimum(DurationProblem(W, lim, default_box(W, lim), objective="scaled"))
    fast = poly_trajectory(W, ref.durations)
    rng = np.random.default_rng(2600)
    alts = ref.durations * np.exp(rng.uniform(-0.5, 0.5, (300, W.shape[0] - 1)))
    p0 = _tool_at(robot, W, ref.durations, 1, 0.5)
    dev = np.array([_tool_at(robot, W, a, 1, 0.5) for a in alts]) - p0
    e = dev.mean(axis=0)
    e /= np.linalg.norm(e)
    avoidable = _place(robot, fast, lambda off: p0 - e * off, TARGET_AVOIDABLE_M)
    # beside the first (straight) piece: away from the base axis, horizontally
    p1 = _tool_at(robot, W, ref.durations, 0, 0.5)
    side = np.array([p1[0], p1[1], 0.0]) / np.linalg.norm(p1[:2])
    blocked = _place(robot, fast, lambda off: p1 + side * off, TARGET_BLOCKED_M)
    return {
        "irb2600_obstacle": (
            avoidable,
            f"the kinematically fastest plan ({ref.total_s:.4f} s) would put the arm "
            f"{-TARGET_AVOIDABLE_M * 1e3:.0f} mm into the sphere; other duration ratios bend "
            "the middle piece away",
        ),
        "irb2600_obstacle_blocked": (
            blocked,
            f"the sphere is {TARGET_BLOCKED_M * 1e3:.0f} mm from the first piece, a straight "
            "line in joint space for every 3-5-3 timing: no timing keeps the margin",
        ),
    }


def task_text(name: str, obstacle: Obstacle, comment: str) -> str:
    rows = ",\n".join("  [" + ", ".join(f"{v:.3f}" for v in r) + "]" for r in WAYPOINTS_DEG)
    lim = "\n".join(f"{k} = [{', '.join(f'{v:g}' for v in vals)}]" for k, vals in LIMITS.items())
    c = obstacle.centre
    return (
        f"# IRB 2600 (ABB convention) with an obstacle: {comment}.\n"
        "# Datasheet speeds, ASSUMED accelerations/jerks. Written by "
        "scripts/gen_clearance_tasks.py.\n\n"
        f'name = "{name.replace("_", "-")}"\nrobot = "irb2600"\nmethod = "353"\n\n'
        f"[waypoints]\njoints_deg = [\n{rows},\n]\n\n[limits]\n{lim}\n\n"
        f'[[obstacles]]\nname = "{obstacle.name}"\nshape = "sphere"\n'
        f"radius_m = {obstacle.size[0]:g}\n"
        f"xyz_m = [{c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}]\n\n"
        f"[clearance]\nmargin_m = {MARGIN_M:g}\nself_collision = false\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "robots" / "tasks")
    parser.add_argument("--check", action="store_true", help="plan both tasks and print")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (ob, comment) in design().items():
        path = args.out / f"{name}.toml"
        write_text_atomic(path, task_text(name, ob, comment))
        paths.append(path)
        print(path, ob.centre.tolist())
    if args.check:
        from planner.case import case_from_spec, load_waypoints, plan_case
        from planner.errors import InfeasibleError

        for path in paths:
            spec = load_waypoints(path)
            case = case_from_spec(Robot.load("irb2600"), spec)
            try:
                res = plan_case(case, max_fes=300, runs=0, n_jobs=1, toppra=False,
                                jerk_limited=False)  # fmt: skip
                print(path.name, f"{res.plan_total_s:.4f} s", res.clearance.plan.result.summary())
            except InfeasibleError as exc:
                print(path.name, "infeasible:", exc)


if __name__ == "__main__":
    main()
