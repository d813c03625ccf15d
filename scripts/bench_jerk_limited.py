"""Benchmark of the jerk-limited via-point planner (prints only; writes nothing).

1. The paper's IRB 2600 case (``load_paper_case()``): velocity 80 deg/s, acceleration and jerk
   limits = the time-optimal 3-5-3 plan's own per-joint peaks (a joint with a zero peak would
   get 1 rad/s^2, 1 rad/s^3). Printed beside it: the 3-5-3 plan, ruckig stopping at every
   waypoint, ruckig through the 3-5-3 plan's knot states. Per seed: the default
   ``plan_jerk_limited`` total, the stage that found it, wall and CPU time. Targets: total
   <= 6.40 s in <= 1 s.
2. The batch builder: chains per second of ``KnotStateProblem(X)`` against bare ruckig calls.
3. A 10-waypoint UR5 task (``Robot.load("ur5")``): joint waypoints below, the URDF's velocity
   limits and position ranges, ASSUMED acceleration 6 rad/s^2 and jerk 60 rad/s^3 on every
   joint (UR publishes neither). Per seed: total against the stop-at-every-waypoint baseline,
   wall and CPU time. Target: <= 5 s.
4. The paper's case through ``plan_case`` (what the default ``planner plan`` runs), per master
   seed: the jerk-limited plan's total, wall and CPU time of the planner.
5. ``--ablation``: what each stage contributes on the paper case (starts only, no optimizer,
   no polish, no sweeps, other algorithms, TFHO alone on the full box).

Wall-clock times depend on the load of this shared machine (the load average is printed);
CPU time is the steadier figure.

Usage: ``python scripts/bench_jerk_limited.py [--seeds 0 1 2 3 4] [--ablation] [--quick]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from planner._machine import cpu_model, nproc


def _paper_limits():
    from planner.case import load_paper_case
    from planner.constraints.limits import JointLimits
    from planner.timing import CoupledTimingProblem, reference_optimum
    from planner.trajectory.poly353 import Trajectory353

    t0 = time.perf_counter()
    case = load_paper_case()
    t_case = time.perf_counter() - t0
    W = case.waypoints
    ref = reference_optimum(CoupledTimingProblem(W, case.limits))
    pk = Trajectory353(W, ref.durations).peaks()
    acc = np.where(pk.qdd > 0, pk.qdd, 1.0)
    jerk = np.where(pk.qddd > 0, pk.qddd, 1.0)
    lim = JointLimits(velocity=case.limits.velocity, acceleration=acc, jerk=jerk)
    tr = Trajectory353(W, ref.durations)
    return W, lim, ref, tr, t_case


def _run(W, lim, seed: int, **kw):
    from planner.timing.knot_states import plan_jerk_limited

    w0, c0 = time.perf_counter(), time.process_time()
    plan = plan_jerk_limited(W, lim, seed=seed, **kw)
    return plan, time.perf_counter() - w0, time.process_time() - c0


def paper_case(seeds: list[int]) -> tuple:
    from planner.baseline.ruckig_stop import ruckig_stop
    from planner.trajectory.jerk_limited import JerkLimitedTrajectory

    W, lim, ref, tr, t_case = _paper_limits()
    k = tr.knots
    t353 = JerkLimitedTrajectory(
        W, tr.evaluate(k, 1)[1:-1], tr.evaluate(k, 2)[1:-1], lim.velocity, lim.acceleration,
        lim.jerk,
    ).duration
    stop = ruckig_stop(W, lim).total_s
    print("## Paper case (IRB 2600, 4 waypoints, 6 joints)")
    print(f"case loading (IK, not counted): {t_case:.3f} s")
    print("limits: velocity 80 deg/s; acceleration, jerk = the 3-5-3 plan's peaks:")
    print("  acceleration rad/s^2:", np.array2string(lim.acceleration, precision=6))
    print("  jerk rad/s^3:        ", np.array2string(lim.jerk, precision=6))
    print(f"3-5-3 plan (reference optimum):               {ref.total_s:.4f} s")
    print(f"ruckig, stop at every waypoint:               {stop:.4f} s")
    print(f"ruckig through the 3-5-3 knot states:         {t353:.4f} s")
    print("seed | total s | stage | optimizer s | wall s | CPU s | segments | joint calls | ok")
    rows = []
    for s in seeds:
        plan, wall, cpu = _run(W, lim, s)
        ok = plan.total_s <= 6.40 and wall <= 1.0
        rows.append((plan.total_s, wall, cpu))
        print(
            f"{s:4d} | {plan.total_s:.4f} | {plan.stage} | {plan.runs[0].optimizer_total_s:.4f}"
            f" | {wall:.3f} | {cpu:.3f} | {plan.segments} | {plan.joint_calls} | "
            f"{'yes' if ok else 'NO'}"
        )
    t = np.array(rows)
    print(
        f"over {len(seeds)} seeds: total best {t[:, 0].min():.4f} mean {t[:, 0].mean():.4f} "
        f"worst {t[:, 0].max():.4f} s; wall mean {t[:, 1].mean():.3f} max {t[:, 1].max():.3f} s;"
        f" CPU mean {t[:, 2].mean():.3f} max {t[:, 2].max():.3f} s"
    )
    print("starts:", ", ".join(f"{p.name} {p.total_s:.4f} s" for p in plan.starts))
    return W, lim


def paper_case_via_plan(seeds: list[int]) -> None:
    """The jerk-limited plan as the default ``planner plan`` makes it: ``plan_case`` on the
    paper's case (its jerk limits = the polynomial plan's own peaks, its polynomial plan as the
    poly353 start, the child seed of the master seed)."""
    from planner.case import load_paper_case, plan_case

    case = load_paper_case()
    print("## Paper case through plan_case (what `planner plan` runs; master seed per row)")
    print("seed | total s | stage | planner wall s | planner CPU s | ok (<= 6.40 s, CPU <= 1 s)")
    rows = []
    for s in seeds:
        res = plan_case(case, runs=0, toppra=False, n_jobs=1, seed=s)
        jl = res.jerk_limited
        wall = res.timings["jerk_limited"]
        ok = jl.total_s <= 6.40 and jl.cpu_s <= 1.0
        rows.append((jl.total_s, wall, jl.cpu_s))
        print(f"{s:4d} | {jl.total_s:.4f} | {jl.stage} | {wall:.3f} | {jl.cpu_s:.3f} | "
              f"{'yes' if ok else 'NO'}")
    t = np.array(rows)
    print(f"over {len(seeds)} seeds: total worst {t[:, 0].max():.4f} s; wall mean "
          f"{t[:, 1].mean():.3f} max {t[:, 1].max():.3f} s; CPU mean {t[:, 2].mean():.3f} max "
          f"{t[:, 2].max():.3f} s")


def batch_speed(W, lim, m: int = 600) -> None:
    from ruckig import InputParameter, Ruckig, Trajectory

    from planner.timing.knot_states import KnotStateProblem

    p = KnotStateProblem(W, lim)
    rng = np.random.default_rng(0)
    X = p.to_admissible(rng.uniform(-1, 1, (m, p.dim)) * 0.3)
    p(X[:10])
    w0, c0 = time.perf_counter(), time.process_time()
    p(X)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    n = W.shape[1]
    otg, inp, out = Ruckig(n), InputParameter(n), Trajectory(n)
    inp.max_velocity, inp.max_acceleration = lim.velocity.tolist(), lim.acceleration.tolist()
    inp.max_jerk = lim.jerk.tolist()
    V, A = p.decode(X[0])
    inp.current_position, inp.target_position = W[1].tolist(), W[2].tolist()
    inp.current_velocity, inp.current_acceleration = V[0].tolist(), A[0].tolist()
    inp.target_velocity, inp.target_acceleration = V[1].tolist(), A[1].tolist()
    reps = 3 * m
    c1 = time.process_time()
    for _ in range(reps):
        otg.calculate(inp, out)
    bare = (time.process_time() - c1) / reps
    seg = W.shape[0] - 1
    print("## Batch builder (KnotStateProblem on m admissible candidates)")
    print(
        f"m = {m}: {wall / m * 1e6:.1f} us wall, {cpu / m * 1e6:.1f} us CPU per chain of {seg} "
        f"segments; bare ruckig calculate {bare * 1e6:.1f} us CPU per segment -> "
        f"{cpu / (m * seg * bare):.2f} x the bare ruckig cost"
    )


UR5_WAYPOINTS_DEG = [
    [0, -90, 90, -90, -90, 0],
    [30, -70, 80, -100, -90, 20],
    [60, -60, 60, -90, -80, 40],
    [90, -80, 100, -110, -90, 60],
    [60, -100, 110, -100, -100, 30],
    [20, -110, 120, -90, -90, 0],
    [-20, -90, 100, -100, -80, -30],
    [-50, -70, 70, -90, -90, -60],
    [-30, -80, 90, -110, -100, -20],
    [0, -90, 90, -90, -90, 0],
]


def ur5(seeds: list[int]) -> None:
    from planner.constraints.limits import JointLimits
    from planner.kinematics.robot import Robot

    robot = Robot.load("ur5")
    W = np.radians(np.array(UR5_WAYPOINTS_DEG, dtype=float))
    lim = JointLimits(
        lower=robot.lower, upper=robot.upper, velocity=robot.velocity_limits,
        acceleration=6.0, jerk=60.0, n=robot.nq,
    )
    print("## UR5, 10 joint waypoints (deg):", UR5_WAYPOINTS_DEG)
    print(
        "limits: URDF velocity", np.array2string(robot.velocity_limits, precision=2),
        "rad/s and position ranges; ASSUMED acceleration 6 rad/s^2, jerk 60 rad/s^3"
    )
    print("seed | total s | stop s | gain % | stage | wall s | CPU s | segments | ok")
    for s in seeds:
        plan, wall, cpu = _run(W, lim, s)
        gain = 100 * (1 - plan.total_s / plan.stop_total_s)
        print(
            f"{s:4d} | {plan.total_s:.4f} | {plan.stop_total_s:.4f} | {gain:.1f} | {plan.stage} "
            f"| {wall:.3f} | {cpu:.3f} | {plan.segments} | {'yes' if wall <= 5.0 else 'NO'}"
        )
    print("starts:", ", ".join(f"{p.name} {p.total_s:.4f} s" for p in plan.starts))


def ablation(W, lim, seeds: list[int]) -> None:
    from planner.optimize import minimize
    from planner.timing.knot_states import KnotStateProblem

    print("## Ablation on the paper case (default settings unless named)")
    variants = [
        ("starts only", dict(max_fes=0, polish=False)),
        ("no optimizer (max_fes=0)", dict(max_fes=0)),
        ("no polish", dict(polish=False)),
        ("no joint sweeps (sweeps=0)", dict(sweeps=0)),
        ("optimizer pso", dict(algorithm="pso")),
        ("optimizer gwo", dict(algorithm="gwo")),
        ("optimizer woa", dict(algorithm="woa")),
        ("optimizer fho", dict(algorithm="fho")),
        ("max_fes=2000", dict(max_fes=2000)),
        ("polish_fes=12000", dict(polish_fes=12000)),
    ]
    for name, kw in variants:
        res = [_run(W, lim, s, **kw) for s in seeds]
        tot = np.array([r[0].total_s for r in res])
        cpu = np.array([r[2] for r in res])
        print(
            f"{name:28s} total best {tot.min():.4f} mean {tot.mean():.4f} worst {tot.max():.4f}"
            f" s; CPU mean {cpu.mean():.3f} s"
        )
    p = KnotStateProblem(W, lim)
    for fes in (15000,):
        vals = []
        c0 = time.process_time()
        for s in seeds:
            r = minimize(p, p.bounds, algorithm="tfho", pop_size=30, max_fes=fes, seed=s)
            vals.append(r.fun)
        cpu = (time.process_time() - c0) / len(seeds)
        feas = [v for v in vals if v < p.upper_bound]
        print(
            f"TFHO alone, full box [-1, 1], {fes} FEs: best {min(vals):.4f} worst "
            f"{max(vals):.4f} (feasible {len(feas)}/{len(vals)}); CPU {cpu:.2f} s per run"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--ablation", action="store_true", help="also run the stage ablation")
    ap.add_argument("--quick", action="store_true", help="paper case only, seeds 0 1")
    args = ap.parse_args()
    seeds = args.seeds if not args.quick else [0, 1]
    print(f"# Jerk-limited planner benchmark ({cpu_model()}, {nproc()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    W, lim = paper_case(seeds)
    paper_case_via_plan(seeds)
    if args.quick:
        return 0
    batch_speed(W, lim)
    ur5(seeds)
    if args.ablation:
        ablation(W, lim, seeds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
