"""Benchmark torque-limited planning: the constraint's cost and accuracy, and what torque limits
cost a plan against the kinematic one.

    python scripts/bench_torque.py [--quick] [--full-reference] [--write-docs]

Prints (UR5 from example-robot-data, torque limits at half its URDF effort):

0. RNEA per sample: the batched call of ``joint_torques`` against the per-sample loop;
1. the hot path: ``TorqueLimit.min_scale`` on populations of 30 and 150 candidates of 3 and 9
   pieces (8 samples per piece + Hermite x4), per candidate, beside the kinematic scaled
   objective of the same problem;
2. what sampling misses: the closed-form factor ``k`` of 60 candidates around the kinematic
   optimum (durations x lognormal(0, 0.25)) at several samplings, against a dense sampling
   (2000 points per piece);
3. the planning cost: kinematic reference optimum vs the torque stage of ``plan_case``
   (``torque_setup`` + ``TorqueContext.finish``) on a 4-waypoint UR5 motion whose torque binds
   (and ``robots/tasks/ur5_6.toml`` unless ``--quick``), totals and wall / CPU times; with
   ``--full-reference`` also the reference solver's full budget on the torque problem; unless
   ``--quick`` also ``plan_case`` (polynomial family, default budget) with and without the
   torque limits;
4. the jerk-limited family: the kinematic plan slowed down onto the torque limits uniformly
   (``slow_down_onto``), per segment (``planner.timing.torque_segments.slow_segments``) and
   per segment from TOPP-RA's knot states (``toppra_knot_states``), against TOPP-RA on that
   plan's own path (the 4-waypoint motion and ur5_6 at three limits);
5. the closed loop of the paper's case (3 motions, RK4 at 1 kHz): CPU per simulated second.

Timings depend on the machine's load (printed): on the shared 2-core machine they are
indicative. ``--write-docs`` writes the table into docs/performance.md (between the
``bench_torque`` markers; the rest of the file is kept).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from planner import Robot
from planner.case.plan import case_from_spec
from planner.case.torque import REFERENCE_BUDGET, slow_down_onto, torque_setup
from planner.case.waypoints import load_waypoints, parse_waypoints
from planner.constraints.torque import TorqueLimit
from planner.timing import DurationProblem, reference_optimum
from planner.trajectory.batch import PolyBatch

REPO = Path(__file__).resolve().parents[1]
W_DEG = [
    [0, -90, 90, -90, -90, 0],
    [40, -40, 40, -90, -90, 0],
    [-20, -120, 120, -80, -90, 10],
    [30, -60, 60, -90, -90, 0],
]
MARK = "bench_torque"


def _timed(fn):
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def _case(robot, torque):
    doc = {"name": "ur5-torque", "waypoints": {"joints_deg": W_DEG},
           "limits": {"velocity_rad_s": 3.15, "acceleration_rad_s2": 8.0, "jerk_rad_s3": 80.0,
                      "torque_nm": list(torque)}}  # fmt: skip
    return case_from_spec(robot, parse_waypoints(doc))


def rnea_rate(robot, rows: list[list[str]]) -> None:
    from planner.kinematics.dynamics import joint_torques

    rng = np.random.default_rng(2)
    q, qd, qdd = rng.normal(size=(3, 20000, robot.nq))
    _, _, cb = _timed(lambda: joint_torques(robot, q, qd, qdd))
    _, _, cl = _timed(lambda: robot.inverse_dynamics(q, qd, qdd))
    line = ("RNEA per sample, 20,000 samples: joint_torques (C++ batch, 1 thread) / "
            "Robot.inverse_dynamics (pinocchio.rnea loop)",
            f"{1e6 * cb / 2e4:.2f} us / {1e6 * cl / 2e4:.2f} us CPU")  # fmt: skip
    print(" | ".join(line))
    rows.append(list(line))


def hot_path(robot, rows: list[list[str]]) -> None:
    lim = 0.5 * robot.effort_limits
    tasks = {3: np.radians(W_DEG), 9: load_waypoints(REPO / "robots/tasks/ur5_10.toml").joints}
    rng = np.random.default_rng(0)
    for P, W in tasks.items():
        kin = DurationProblem(W, _case(robot, lim).limits, box=(0.1, 10.0),
                              objective="scaled") if P == 3 else None  # fmt: skip
        for m in (30, 150):
            X = rng.uniform(0.5, 2.0, (m, P))
            tl = TorqueLimit(robot, lim)
            reps = 5
            _, w, c = _timed(lambda: [tl.min_scale(PolyBatch(W, X)) for _ in range(reps)])  # noqa: B023
            line = (
                f"TorqueLimit.min_scale, {m} candidates x {P} pieces x 8 samples (+Hermite x4)",
                f"{1e3 * w / reps / m:.3f} ms / candidate wall, {1e3 * c / reps / m:.3f} ms CPU",
            )
            if kin is not None:
                _, wk, ck = _timed(lambda: [kin(X) for _ in range(reps)])  # noqa: B023
                line = (line[0], line[1] + f" (kinematic scaled objective: "
                        f"{1e3 * ck / reps / m:.3f} ms CPU)")  # fmt: skip
            print(" | ".join(line))
            rows.append(list(line))


def sampling_miss(robot, rows: list[list[str]]) -> None:
    lim = 0.5 * robot.effort_limits
    ur5_6 = load_waypoints(REPO / "robots/tasks/ur5_6.toml")
    for name, case in (("4-waypoint UR5 motion", _case(robot, lim)),
                       ("ur5_6", case_from_spec(robot, ur5_6))):  # fmt: skip
        W = case.waypoints
        ref = reference_optimum(DurationProblem(W, case.limits, case.bounds, objective="scaled"))
        D = ref.durations * np.exp(np.random.default_rng(1).normal(0, 0.25, (60, len(W) - 1)))
        dense = TorqueLimit(robot, lim, 2000, upsample=1).min_scale(PolyBatch(W, D))
        parts = []
        for k, up in ((8, 1), (8, 4), (16, 4), (48, 4)):
            ks = TorqueLimit(robot, lim, k, upsample=up).min_scale(PolyBatch(W, D))
            e = ks / dense - 1.0
            parts.append(f"{k}{'+H' if up > 1 else ''}: {e.min():+.1e}..{e.max():+.1e}")
        line = (f"k error vs 2000 samples/piece, 60 candidates near the optimum, {name}",
                "; ".join(parts))  # fmt: skip
        print(" | ".join(line))
        rows.append(list(line))


def planning_cost(robot, rows: list[list[str]], quick: bool, full: bool) -> None:
    lim = 0.5 * robot.effort_limits
    cases = [("4-waypoint UR5 motion", _case(robot, lim))]
    if not quick:
        c6 = case_from_spec(robot, load_waypoints(REPO / "robots/tasks/ur5_6.toml"))
        c6.torque_limits, c6.torque_source = lim, "half the URDF effort"
        cases.append(("ur5_6", c6))
    for name, case in cases:
        kin = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")
        kref, wk, ck = _timed(lambda: reference_optimum(kin))  # noqa: B023

        def stage():
            ctx, prob, ref = torque_setup(case, kin, kref, "scaled")  # noqa: B023
            d, _ = ctx.finish(prob, ref.durations, "reference")
            return ctx, d

        (ctx, d), wt, ct = _timed(stage)
        line = (
            f"plan, {name}: kinematic optimum {kref.total_s:.4f} s ({wk:.1f} s wall, {ck:.1f} s "
            f"CPU) -> torque-limited {d.sum():.4f} s (+{100 * (d.sum() / kref.total_s - 1):.2f} %)",
            f"torque stage {wt:.1f} s wall, {ct:.1f} s CPU ({ct / max(ck, 1e-9):.1f} x the "
            f"kinematic reference); dense check {ctx.check.max_ratio:.6f} x limit, "
            f"fix factor {ctx.fix_factor:.9f}",
        )
        print(" | ".join(line))
        rows.append(list(line))
        if full:
            tl = TorqueLimit(robot, lim, 8, source="bench")
            p = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled",
                                constraints=[tl])  # fmt: skip
            fref, wf, cf = _timed(lambda: reference_optimum(p))  # noqa: B023
            ctx2, _, _ = torque_setup(case, kin, kref, "scaled")
            d2, _ = ctx2.finish(p, fref.durations, "full")
            budget = ", ".join(f"{k} {v}" for k, v in REFERENCE_BUDGET.items())
            line = (f"same case, the reference solver's full budget (default: {budget})",
                    f"{d2.sum():.4f} s after the same polish; search {wf:.1f} s wall, {cf:.1f} s "
                    f"CPU ({fref.nfev} evaluations)")  # fmt: skip
            print(" | ".join(line))
            rows.append(list(line))


def whole_plan(robot, rows: list[list[str]]) -> None:
    """plan_case (polynomial family only, default optimizer budget) with and without torque."""
    from planner.case import plan_case

    for torque in (None, 0.5 * robot.effort_limits):
        case = _case(robot, 0.5 * robot.effort_limits)
        if torque is None:
            case.torque_limits, case.torque_source = None, ""
        res, w, c = _timed(lambda: plan_case(case, runs=0, n_jobs=1, jerk_limited=False,  # noqa: B023
                                             toppra=False, dynamics=False))  # fmt: skip
        what = "kinematic" if torque is None else "torque-limited"
        line = (f"plan_case, 4-waypoint UR5 motion, {what} (15,000 TFHO evaluations, no "
                "ablation, jerk-limited family, TOPP-RA or report)",
                f"{res.poly_trajectory.duration:.4f} s plan; {w:.1f} s wall, {c:.1f} s CPU")
        print(" | ".join(line))
        rows.append(list(line))


def _toppra_jl_path(robot, traj, lim, case) -> float:
    """TOPP-RA under the torque (and v, a) limits on the jerk-limited plan's own path (a cubic
    spline through 600 samples of it, parametrised by its time): the bound for that path."""
    import toppra

    from planner.baseline.toppra import retime_path_torque
    from planner.errors import PlannerError

    t = np.linspace(0.0, traj.duration, 600)
    path = toppra.SplineInterpolator(t, traj.evaluate(t, 0))
    try:
        return float(retime_path_torque(path, robot, lim, case.limits.velocity,
                                        case.limits.acceleration).duration)  # fmt: skip
    except PlannerError as exc:  # the sampled spline path is not retimable: say so
        print(f"TOPP-RA on the jerk-limited path failed: {str(exc)[:120]}")
        return float("nan")


def jerk_limited(robot, rows: list[list[str]]) -> None:
    """The kinematic jerk-limited plan slowed down uniformly and per segment
    (:func:`planner.timing.torque_segments.slow_segments`) against TOPP-RA on its path."""
    from planner.errors import PlannerError
    from planner.timing.knot_states import plan_jerk_limited
    from planner.timing.torque_segments import slow_segments, toppra_knot_states
    from planner.trajectory.jerk_limited import JerkLimitedTrajectory

    tasks = [("4-waypoint motion", np.array([75.0, 55.0, 75.0, 14.0, 14.0, 14.0]), None)]
    ur5_6 = case_from_spec(robot, load_waypoints(REPO / "robots/tasks/ur5_6.toml"))
    for lim in ([75.0, 55.0, 75.0, 14.0, 14.0, 14.0], [60.0, 60.0, 60.0, 10.0, 10.0, 10.0],
                [50.0, 50.0, 50.0, 7.0, 7.0, 7.0]):  # fmt: skip
        tasks.append(("ur5_6", np.array(lim), ur5_6))
    for name, lim, case in tasks:
        case = _case(robot, lim) if case is None else case
        jl, wj, cj = _timed(lambda case=case: plan_jerk_limited(case.waypoints, case.limits,
                                                                 seed=0))  # fmt: skip
        tl = TorqueLimit(robot, lim)
        (slowed, sp), ws, cs = _timed(lambda tl=tl, jl=jl: slow_down_onto(tl, jl.trajectory))
        seg, wg, cg = _timed(lambda tl=tl, jl=jl: slow_segments(tl, jl.trajectory))
        top = _toppra_jl_path(robot, jl.trajectory, lim, case)
        alt = None
        try:  # the knot states of TOPP-RA's parametrisation of the path, then per segment
            V, A, _ = toppra_knot_states(robot, lim, jl.trajectory)
            alt, wa, ca = _timed(lambda tl=tl, V=V, A=A, jl=jl: slow_segments(
                tl, JerkLimitedTrajectory(jl.trajectory.waypoints, V, A, *jl.trajectory.limits)))
        except PlannerError as exc:
            print(f"TOPP-RA knot states failed: {str(exc)[:120]}")
        alt_txt = "failed" if alt is None else (
            f"{alt.total_s:.4f} s ({alt.total_s / top:.3f} x TOPP-RA, {ca:.2f} s CPU)")
        line = (
            f"jerk-limited, {name}, torque {lim.tolist()} N m: kinematic plan {jl.total_s:.4f} s "
            f"({cj:.1f} s CPU); TOPP-RA on its path {top:.4f} s",
            f"uniform x{sp.factor:.4f} -> {sp.total_s:.4f} s ({sp.total_s / top:.3f} x TOPP-RA); "
            f"per segment (factors {', '.join(f'{f:.3f}' for f in seg.factors)}) -> "
            f"{seg.total_s:.4f} s ({seg.total_s / top:.3f} x TOPP-RA, {cg:.2f} s CPU); "
            f"TOPP-RA knot states + per segment -> {alt_txt}; the plan takes the shortest",
        )
        print(" | ".join(line))
        rows.append(list(line))


def closed_loop(rows: list[list[str]]) -> None:
    from planner.case import load_paper_case, plan_case
    from planner.case.dynamics import dynamics_report

    res = plan_case(load_paper_case("paper"), runs=0, n_jobs=1, dynamics=False)
    _, w0, c0 = _timed(lambda: dynamics_report(res, closed_loop=False))
    rep, w1, c1 = _timed(lambda: dynamics_report(res, closed_loop=True))
    sim_s = sum(e.duration_s + 0.5 for e in rep.closed_loop.entries)
    line = (
        f"paper case report: energy of {len(rep.motions)} motions {c0:.2f} s CPU; closed loop "
        f"of {len(rep.closed_loop.entries)} motions ({sim_s:.1f} s simulated)",
        f"{c1 - c0:.2f} s CPU ({w1 - w0:.2f} s wall), {(c1 - c0) / sim_s * 1e3:.0f} ms CPU per "
        "simulated second",
    )
    print(" | ".join(line))
    rows.append(list(line))


def write_docs(rows: list[list[str]], load: str) -> None:
    path = REPO / "docs" / "performance.md"
    text = path.read_text(encoding="utf-8")
    body = [
        f"<!-- {MARK}:begin -->",
        "## Torque limits",
        "",
        "`python scripts/bench_torque.py` (UR5, torque limits at half its URDF effort; "
        f"load average {load} on the shared 2-core machine: indicative). See docs/dynamics.md.",
        "",
        "| what | measured |",
        "|---|---|",
    ] + [f"| {a} | {b} |" for a, b in rows] + [f"<!-- {MARK}:end -->"]
    block = "\n".join(body)
    begin, end = f"<!-- {MARK}:begin -->", f"<!-- {MARK}:end -->"
    if begin in text and end in text:
        text = text[: text.index(begin)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    from planner._io import write_text_atomic

    write_text_atomic(path, text)
    print(f"wrote the torque section of {path.relative_to(REPO)}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="skip the ur5_6 planning case")
    p.add_argument("--full-reference", action="store_true",
                   help="also run the reference solver's full budget on the torque problem")
    p.add_argument("--write-docs", action="store_true", help="write docs/performance.md")
    args = p.parse_args(argv)
    load = "{:.1f} / {:.1f} / {:.1f}".format(*os.getloadavg())
    print(f"load average {load}")
    robot = Robot.load("ur5")
    rows: list[list[str]] = []
    rnea_rate(robot, rows)
    hot_path(robot, rows)
    sampling_miss(robot, rows)
    planning_cost(robot, rows, args.quick, args.full_reference)
    if not args.quick:
        whole_plan(robot, rows)
    jerk_limited(robot, rows)
    closed_loop(rows)
    load_end = f"{os.getloadavg()[0]:.1f}"
    if args.write_docs:
        write_docs(rows, f"{load.split(' / ')[0]}-{load_end}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
