"""``planner simulate``: closed-loop simulation of a trajectory CSV (computed-torque control).

Example::

    planner simulate --robot irb2600-paper --trajectory out/irb2600/trajectory.csv \\
        --model-error 0.1 --noise 1e-4 --payload-kg 12 -o out/irb2600/sim

Writes report.md, report.json and figures/*.png into the output folder (atomically). The CSV
needs the columns ``t,q1..qn,qd1..qdn,qdd1..qddn`` (as ``planner plan`` writes them).
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from pathlib import Path

from planner.errors import InputError


def _float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return x


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``planner simulate``."""
    from planner.commands._common import _alias, add_force, add_model_error, add_out_dir, add_seed
    from planner.simulate.simulate import (
        DEFAULT_DAMPING,
        DEFAULT_HOLD,
        DEFAULT_NATURAL_FREQUENCY,
        METHODS,
    )

    parser.add_argument(
        "--robot",
        required=True,
        help="robot name (irb2600-paper, irb2600, ur5, panda, ...) or a URDF file with inertias",
    )
    parser.add_argument(
        "--tool-frame",
        default="tool0",
        help="tool frame for the tool position error when --robot is a URDF (default: tool0)",
    )
    parser.add_argument(
        "--trajectory",
        required=True,
        type=Path,
        help="trajectory CSV with header t,q1..qn,qd1..qdn,qdd1..qddn[,qddd..] (s, rad)",
    )
    add_out_dir(parser, "required", required=True)
    add_force(parser)
    add_model_error(parser, type_=_float)
    parser.add_argument(
        "--noise", type=_float, default=0.0, help="position measurement noise, std (rad)"
    )
    parser.add_argument(
        "--velocity-noise",
        type=_float,
        default=0.0,
        help="velocity measurement noise, std (rad/s) (default 0)",
    )
    parser.add_argument(
        "--payload-kg",
        type=_float,
        default=None,
        help="payload at the tool (kg); the IRB 2600's at its rated centre of mass",
    )
    add_seed(parser, "seed of the noise")
    parser.add_argument("--dt", type=_float, default=1e-3, help="step (s), default 0.001")
    parser.add_argument(
        "--integrator", choices=METHODS, default="rk4", help="integrator (default rk4)"
    )
    _alias(parser, "--method", "--integrator", "integrator", choices=METHODS)
    parser.add_argument(
        "--wn",
        type=_float,
        default=DEFAULT_NATURAL_FREQUENCY,
        help=f"closed-loop natural frequency (rad/s), default {DEFAULT_NATURAL_FREQUENCY:g}",
    )
    parser.add_argument(
        "--zeta", type=_float, default=DEFAULT_DAMPING, help="damping ratio, default 1"
    )
    parser.add_argument(
        "--hold", type=_float, default=DEFAULT_HOLD,
        help=f"time simulated after the end (s), default {DEFAULT_HOLD:g} (as the closed loop "
        "of `planner plan`'s report)",
    )  # fmt: skip
    parser.add_argument(
        "--settle-tol",
        type=_float,
        default=1e-4,
        help="settling tolerance (rad), default 1e-4",
    )
    parser.add_argument(
        "--no-saturation", action="store_true", help="do not clip torques at the effort limits"
    )


def run(args: argparse.Namespace) -> int:
    """Load robot and trajectory, simulate, write the outputs; print one summary line."""
    from planner._io import prepare_output_dir
    from planner.kinematics.robot import Robot
    from planner.simulate.reference import read_trajectory_samples
    from planner.simulate.report import write_outputs
    from planner.simulate.simulate import simulate

    prepare_output_dir(args.out, force=args.force)  # before any work
    if args.payload_kg is not None and args.payload_kg < 0:
        raise InputError(f"--payload-kg = {args.payload_kg:g}; expected >= 0 kg")
    if args.model_error <= -1:
        raise InputError(f"--model-error = {args.model_error:g}; expected > -1")
    if args.noise < 0 or args.velocity_noise < 0:
        raise InputError(
            f"--noise = {args.noise:g}, --velocity-noise = {args.velocity_noise:g}; expected >= 0"
        )
    spec = Path(args.robot)
    if spec.suffix.lower() == ".urdf" or spec.is_file():
        robot = Robot.from_urdf(spec, tool_frame=args.tool_frame)
        if args.payload_kg is not None:
            robot = robot.with_payload(args.payload_kg)
    else:
        robot = Robot.load(args.robot, payload_kg=args.payload_kg)
    samples = read_trajectory_samples(args.trajectory, nq=robot.nq)
    start = time.perf_counter()
    res = simulate(
        robot,
        samples,
        dt=args.dt,
        method=args.integrator,
        natural_frequency=args.wn,
        damping=args.zeta,
        model_error=args.model_error,
        noise=args.noise,
        velocity_noise=args.velocity_noise,
        seed=args.seed,
        saturate=not args.no_saturation,
        hold=args.hold,
        settle_tol=args.settle_tol,
    )
    elapsed = time.perf_counter() - start
    command = "planner " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["simulate"] else ""
    write_outputs(res, args.out, command=command)
    m = res.metrics
    settle = "not settled" if m.settling_time is None else f"settled in {m.settling_time:.3g} s"
    print(
        f"wrote {args.out}: max tracking error {m.max_error_all:.3g} rad, tool "
        f"{m.tool_max_error:.3g} m, {settle}, saturated {m.saturation_time:.3g} s "
        f"(simulated {res.t[-1]:.3g} s in {elapsed:.2f} s)"
    )
    return 0
