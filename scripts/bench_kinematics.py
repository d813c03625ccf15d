"""Benchmark the kinematics: FK per call, DLS IK per solve, OPW IK per pose (batched).

    python scripts/bench_kinematics.py [--robot irb2600-paper] [--n-ik 300] [--n-opw 10000]

Each figure is printed beside a peer measured in the same run: yourdfpy FK beside Pinocchio FK
(same configurations, results cross-checked), scipy ``least_squares`` IK beside DLS IK (same
targets, tolerance and start strategy) and DLS per pose beside OPW per pose.

Targets on a 2-core machine: FK <= 20 us per call (from Python), DLS <= 1 ms per solve,
OPW <= 20 us per pose. Numbers are medians of repeated timings; a loaded machine makes them
pessimistic.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from importlib.metadata import version as _version

import numpy as np
import pinocchio as pin
import yourdfpy
from scipy.optimize import least_squares

from planner import Robot
from planner._machine import cpu_model, nproc
from planner.kinematics.opw import irb2600_ik_paper


def _median_us(fn, reps: int, inner: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times) * 1e6


def _lsq_ik(robot: Robot, target: np.ndarray, tol: float, restarts: int, rng) -> bool:
    """Peer IK: scipy ``least_squares`` (dogbox, joint bounds, 2-point Jacobian) on the pose
    residual ``[p - p_des, log3(R^T R_des)]`` from Pinocchio FK; same starts as ``Robot.ik``
    (nearest sampled configurations, then random ones), each stopped once within ``tol``
    (m, rad) by a callback. True on success."""
    model, data = robot.model, robot.data
    fid = model.getFrameId(robot.tool_frame)
    p_des, R_des = target[:3, 3], target[:3, :3]

    def res(q):
        pin.forwardKinematics(model, data, q)
        f = pin.updateFramePlacement(model, data, fid)
        return np.concatenate([f.translation - p_des, pin.log3(f.rotation.T @ R_des)])

    def done(r):
        return np.linalg.norm(r[:3]) <= tol and np.linalg.norm(r[3:]) <= tol

    def stop(intermediate_result):  # stop at the tolerance, as Robot.ik does
        if done(intermediate_result.fun):
            raise StopIteration

    starts = robot._nearest_seeds(pin.SE3(R_des, p_des), False, restarts // 2 + 1)
    lo, hi = robot.lower, robot.upper
    for k in range(1 + restarts):
        q0 = starts[k] if k < len(starts) else rng.uniform(robot._sample_lo, robot._sample_hi)
        q0 = np.clip(q0, lo + 1e-9, hi - 1e-9)
        sol = least_squares(
            res,
            q0,
            bounds=(lo, hi),
            method="dogbox",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            callback=stop,
        )  # dogbox: "trf" with bounds crawled (hundreds of iterations) on the 7-joint Panda
        if done(res(sol.x)):
            return True
    return False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="irb2600-paper")
    parser.add_argument("--n-ik", type=int, default=300, help="DLS solves to time")
    parser.add_argument("--n-opw", type=int, default=10_000, help="poses per OPW batch")
    parser.add_argument(
        "--n-lsq", type=int, default=None, help="scipy least_squares solves (default n-ik)"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    robot = Robot.load(args.robot)
    rng = np.random.default_rng(args.seed)
    q = rng.uniform(robot.lower, robot.upper)
    fk_us = _median_us(lambda: robot.fk(q), reps=21, inner=2000)
    # peer: yourdfpy on the same URDF and configuration (no meshes)
    urdf = yourdfpy.URDF.load(
        str(robot.urdf_path), load_meshes=False, build_collision_scene_graph=False
    )
    cfg = dict(zip(robot.joint_names, q, strict=True))  # by name: locked joints stay at 0

    def ydp_fk():
        urdf.update_cfg(cfg)
        return urdf.get_transform(robot.tool_frame)

    ydp_us = _median_us(ydp_fk, reps=11, inner=200)
    fk_diff = float(np.abs(ydp_fk() - robot.fk(q)).max())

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
    # peer: scipy least_squares on the same targets, same tolerance (1e-6 m, 1e-6 rad)
    lsq_times, lsq_ok = [], 0
    lsq_rng = np.random.default_rng(args.seed + 1)
    for t in T[: args.n_lsq or len(T)]:
        t0 = time.perf_counter()
        lsq_ok += _lsq_ik(robot, t, 1e-6, 40, lsq_rng)
        lsq_times.append(time.perf_counter() - t0)
    lsq_us = statistics.median(lsq_times) * 1e6
    lsq_mean_us = statistics.fmean(lsq_times) * 1e6

    rows = [
        ("FK (Robot.fk, Pinocchio, one call)", fk_us, 20.0, ""),
        (
            "  peer: FK yourdfpy update_cfg+get_transform",
            ydp_us,
            float("nan"),
            f"{ydp_us / fk_us:.0f}x Pinocchio; max |T diff| {fk_diff:.1e}",
        ),
        (
            "DLS IK (Robot.ik, median solve)",
            ik_us,
            1000.0,
            f"mean {ik_mean_us:.0f} us, success {ok}/{len(T)}, "
            f"median {statistics.median(iters):.0f} iterations",
        ),
        (
            "  peer: scipy least_squares IK (median)",
            lsq_us,
            float("nan"),
            f"mean {lsq_mean_us:.0f} us, success {lsq_ok}/{len(lsq_times)} (first "
            f"{len(lsq_times)} targets), {lsq_us / ik_us:.1f}x DLS median",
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
        rows.append(
            (
                "  peer: DLS IK per pose (1 solution)",
                ik_us,
                float("nan"),
                f"{ik_us / opw_us:.0f}x OPW per pose (DLS median above, same run)",
            )
        )

    print(f"kinematics benchmark, robot {args.robot!r} (median times)")
    print(f"{'operation':<46} {'time':>12} {'target':>10}  status  notes")
    for name, us, target, note in rows:
        if np.isnan(target):
            print(f"{name:<46} {us:>9.2f} us {'-':>10}  {'peer':<6}  {note}")
            continue
        status = "ok" if us <= target else "SLOW"
        print(f"{name:<46} {us:>9.2f} us {target:>7.0f} us  {status:<6}  {note}")
    load = os.getloadavg()[0]
    print(
        f"machine: {nproc()} CPUs (nproc), {cpu_model()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, pinocchio {pin.__version__}, yourdfpy {_version('yourdfpy')}, "
        f"scipy {_version('scipy')}; load average (1 min) at the end {load:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
