"""``planner animate``: export a planned trajectory as a self-contained Meshcat HTML file.

Example::

    planner animate --robot irb2600-paper --trajectory out/irb2600/trajectory.csv \\
        -o out/irb2600/animation.html

The page replays the motion in real time, looping, with no server and no network.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from planner._io import data_path
from planner.errors import InputError

#: Suffixes of an existing file that ``--file`` may overwrite without ``--force``.
HTML_SUFFIXES = (".html", ".htm")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``planner animate``."""
    parser.add_argument(
        "--robot",
        required=True,
        help="robot name (irb2600-paper, irb2600, ur5, panda, ...) or a URDF file",
    )
    parser.add_argument(
        "--trajectory",
        required=True,
        type=Path,
        help="trajectory CSV with header t,q1..qn[,qd1..qdn,...] (s, rad)",
    )
    from planner.commands._common import add_out_file

    add_out_file(parser, "HTML file", "required")
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite --file even if it is an existing file that is not .html/.htm",
    )
    parser.add_argument(
        "--waypoints",
        type=data_path,
        default=None,
        help="waypoint TOML (the format of `planner plan`) whose points are drawn as markers",
    )
    parser.add_argument(
        "--tool-frame",
        default="tool0",
        help="tool frame for the end-effector path when --robot is a URDF (default: tool0)",
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="animation key frames per second of trajectory time (default: 30)",
    )
    parser.add_argument(
        "--model-colors",
        action="store_true",
        help="keep the colours of the robot model instead of one uniform orange",
    )


def _load_robot(spec: str, tool_frame: str):
    from planner.kinematics.robot import Robot

    p = Path(spec)
    if p.suffix.lower() == ".urdf" or p.is_file():
        return Robot.from_urdf(p, tool_frame=tool_frame)
    return Robot.load(spec)


def _load_waypoints(path: Path):
    from planner.case.waypoints import load_waypoints

    spec = load_waypoints(path)
    return spec.joints if spec.joints is not None else spec.positions


def run(args: argparse.Namespace) -> int:
    """Read the trajectory, build the scene, write the HTML; print one summary line."""
    from planner._io import prepare_output_file
    from planner.viz.animation import (
        MAX_KEY_FRAMES,
        ROBOT_COLOR,
        joints_outside_ranges,
        key_frame_count,
        read_trajectory_csv,
        write_animation,
    )

    if args.output is None:
        raise InputError("the HTML file to write is required: --file FILE.html (or -o FILE.html)")
    prepare_output_file(args.output, force=args.force, suffixes=HTML_SUFFIXES, what="--file")
    robot = _load_robot(args.robot, args.tool_frame)
    times, q = read_trajectory_csv(args.trajectory, nq=robot.nq)
    outside = joints_outside_ranges(robot, times, q)
    if outside:
        print(
            f"planner animate: warning: {args.trajectory}: {'; '.join(outside)} (joint values "
            "are read in rad: a file in degrees?); animating it anyway",
            file=sys.stderr,
        )
    if args.fps is not None and 1.0 <= args.fps <= 240.0:
        n_keys = key_frame_count(float(times[-1] - times[0]), args.fps)
        if n_keys > MAX_KEY_FRAMES:
            print(
                f"planner animate: note: {times[-1] - times[0]:.6g} s at {args.fps:g} fps would "
                f"be {n_keys:,} key frames; capped at {MAX_KEY_FRAMES:,}, equally spaced "
                f"(one every {(times[-1] - times[0]) / (MAX_KEY_FRAMES - 1):.3g} s; the browser "
                "interpolates between them)",
                file=sys.stderr,
            )
    waypoints = _load_waypoints(args.waypoints) if args.waypoints is not None else None
    start = time.perf_counter()
    out = write_animation(
        robot,
        times,
        q,
        args.output,
        waypoints=waypoints,
        fps=args.fps,
        color=None if args.model_colors else ROBOT_COLOR,
    )
    elapsed = time.perf_counter() - start
    size = out.stat().st_size
    print(
        f"wrote {out} ({size / 1e6:.2f} MB, {times[-1] - times[0]:.3f} s of motion, "
        f"{len(times)} samples, built in {elapsed:.2f} s)"
    )
    return 0
