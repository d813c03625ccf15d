"""Torques, energy and closed-loop tracking of the paper's IRB 2600 case: 3-5-3 vs TOPP-RA.

    python scripts/compare_dynamics.py [--preset paper|datasheet|both] [--payload-kg 12]

For each limit preset of the paper's case (``paper``: 80 deg/s on every joint, as in the
paper; ``datasheet``: ABB's axis speeds with the assumed accelerations and jerks), on the
IRB 2600 (paper convention) carrying its rated payload and with the ESTIMATED torque limits:

1. ``3-5-3``: the time-optimal shared-duration 3-5-3 plan (``reference_optimum``);
2. ``TOPP-RA v,a``: TOPP-RA of the same path under the same velocity limits and the plan's own
   peak accelerations (the baseline of docs/reproduction.md): bang-bang path acceleration;
3. ``TOPP-RA v,a slowed``: motion 2 uniformly slowed to the 3-5-3 plan's duration (the same
   time, a different timing law: isolates the effect of smoothness);
4. ``TOPP-RA torque``: TOPP-RA of the same path under the preset's velocity (and acceleration)
   limits and the estimated torque limits;

and prints one Markdown table: duration, peak torque / limit, peak |dtau/dt|, mechanical
energy, thermal proxy (from RNEA on the samples), and the closed-loop tracking of each motion
(computed torque at 1 kHz, RK4; perfect model, then +10 % model error), plus the closed-form
time scale ``k`` at which the 3-5-3 plan would touch the torque limits. Prints only; the
numbers in docs/dynamics.md come from this script.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planner import Robot
from planner.baseline import retime_ppoly, retime_ppoly_torque
from planner.case import load_paper_case
from planner.kinematics.dynamics import (
    energy_metrics,
    gravity_torques,
    joint_torques,
    min_time_scale_for_torque,
)
from planner.simulate import simulate
from planner.timing import CoupledTimingProblem, reference_optimum
from planner.trajectory.poly353 import Trajectory353


def _row(name, robot, t, q, qd, qdd, reference, limits):
    tau = joint_torques(robot, q, qd, qdd)
    em = energy_metrics(t, tau, qd)
    perfect = simulate(robot, reference, hold=0.5).metrics
    biased = simulate(robot, reference, hold=0.5, model_error=0.1).metrics
    ratio = em.peak_torque / limits
    return (
        f"| {name} | {em.duration:.3f} | {ratio.max():.3f} (joint {int(np.argmax(ratio)) + 1}) | "
        f"{em.peak_torque_rate.max():.4g} | {em.mechanical_energy:.4g} | "
        f"{em.thermal_proxy:.4g} | {perfect.max_error_all:.2e} | {biased.max_error_all:.2e} | "
        f"{1e3 * biased.tool_max_error:.3f} | {biased.saturation_time:.3f} |"
    )


def compare(preset: str, payload_kg: float) -> list[str]:
    """The Markdown lines of one preset."""
    case = load_paper_case(preset)
    robot = Robot.load("irb2600-paper", payload_kg=payload_kg)
    limits = robot.effort_limits
    w, lim = case.waypoints, case.limits
    best = reference_optimum(CoupledTimingProblem(w, lim, (case.lower, case.upper)))
    plan = Trajectory353(w, best.durations)
    t, q, qd, qdd, _ = plan.sample(0.001)
    lines = [
        f"Preset `{preset}` (velocity {np.degrees(lim.velocity).round(0).tolist()} deg/s"
        + (
            f", acceleration {np.degrees(lim.acceleration).round(0).tolist()} deg/s^2"
            if lim.acceleration is not None
            else ""
        )
        + f"), payload {payload_kg:g} kg, torque limits {limits.tolist()} N m (ASSUMPTION).",
        "",
        "| motion | duration (s) | peak torque / limit | peak dtau/dt (N m/s) | "
        "energy (J) | thermal (N^2 m^2 s) | max error, exact model (rad) | "
        "max error, +10 % model (rad) | tool error, +10 % (mm) | saturated (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines.append(_row("3-5-3", robot, t, q, qd, qdd, plan, limits))
    amax = np.abs(qdd).max(axis=0)
    vel = lim.velocity
    acc = lim.acceleration if lim.acceleration is not None else amax
    tva = retime_ppoly(plan.to_ppoly(), vel, acc, dt=5e-4)
    lines.append(
        _row(
            "TOPP-RA v,a",
            robot,
            tva.times,
            tva.q,
            tva.qd,
            tva.qdd,
            (tva.times, tva.q, tva.qd, tva.qdd),
            limits,
        )
    )
    ks = plan.duration / tva.duration  # the same TOPP-RA motion, slowed to the plan's duration
    slow = (ks * tva.times, tva.q, tva.qd / ks, tva.qdd / ks**2)
    lines.append(_row("TOPP-RA v,a slowed to the 3-5-3 time", robot, *slow, slow, limits))
    ttq = retime_ppoly_torque(plan.to_ppoly(), robot, limits, vel, lim.acceleration)
    lines.append(
        _row(
            "TOPP-RA torque",
            robot,
            ttq.times,
            ttq.q,
            ttq.qd,
            ttq.qdd,
            (ttq.times, ttq.q, ttq.qd, ttq.qdd),
            limits,
        )
    )
    tau = joint_torques(robot, q, qd, qdd)
    k = float(min_time_scale_for_torque(tau, gravity_torques(robot, q), limits).max())
    lines += [
        "",
        f"Closed-form torque time scale of the 3-5-3 plan: k = {k:.3f} (the plan could run "
        f"{k:.3f} x its duration, {k * plan.duration:.3f} s, before a torque reaches its "
        "limit; its velocity limits bind first when k < 1).",
        "",
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", choices=("paper", "datasheet", "both"), default="both")
    parser.add_argument("--payload-kg", type=float, default=12.0)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    presets = ("paper", "datasheet") if args.preset == "both" else (args.preset,)
    for preset in presets:
        print("\n".join(compare(preset, args.payload_kg)))
    print(f"({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
