"""``planner export``: a trajectory CSV as a ROS 2 ``trajectory_msgs/msg/JointTrajectory``.

Example::

    planner export --trajectory out/irb2600/trajectory.csv --robot irb2600-paper \\
        --format ros2-yaml -o out/irb2600/trajectory.yaml

Joint names come from the robot, positions, velocities and accelerations from the CSV (header
``t,q1..qn,qd1..qdn,qdd1..qddn[,qddd1..qdddn]``), times rounded to the nanosecond. Without
``-o`` the message is printed (e.g. for ``ros2 topic pub TOPIC trajectory_msgs/msg/JointTrajectory
"$(planner export ...)"``). See docs/usage.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: Suffixes of an existing file that ``--file`` may overwrite without ``--force``.
EXPORT_SUFFIXES = (".yaml", ".yml", ".json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``planner export``."""
    from planner.export import FORMATS

    parser.add_argument(
        "--trajectory",
        required=True,
        type=Path,
        help="trajectory CSV written by `planner plan` (header t,q1..qn,qd1..qdn,qdd1..qddn,...)",
    )
    parser.add_argument(
        "--robot",
        required=True,
        help="robot whose joint names are used (irb2600-paper, irb2600, ur5, ...) or a URDF file",
    )
    parser.add_argument(
        "--format",
        choices=FORMATS,
        default="ros2-yaml",
        help="ros2-yaml (default: what `ros2 topic pub` reads) or json",
    )
    from planner.commands._common import add_out_file

    add_out_file(parser, "message file", "default: print to stdout")
    parser.add_argument(
        "--goal",
        action="store_true",
        help="wrap the message as a control_msgs/action/FollowJointTrajectory goal "
        "({trajectory: ...}) for `ros2 action send_goal`",
    )
    parser.add_argument("--frame-id", default="", help="header.frame_id (default empty)")
    parser.add_argument(
        "--tool-frame",
        default="tool0",
        help="tool frame when --robot is a URDF file (default: tool0)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite --file even if it is an existing file that is not .yaml/.yml/.json",
    )


def run(args: argparse.Namespace) -> int:
    """Read the CSV, build the message, write or print it; return 0."""
    from planner._io import prepare_output_file, write_text_atomic
    from planner.commands.animate import _load_robot
    from planner.export import from_trajectory_csv, render

    if args.output is not None:
        prepare_output_file(
            args.output, force=args.force, suffixes=EXPORT_SUFFIXES, what="--file"
        )
    robot = _load_robot(args.robot, args.tool_frame)
    msg = from_trajectory_csv(args.trajectory, robot.joint_names, frame_id=args.frame_id)
    text = render(msg, args.format, goal=args.goal)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    write_text_atomic(args.output, text)
    last = msg.points[-1].time_from_start
    print(
        f"wrote {args.output} ({args.format}, {len(msg.points)} points, {len(msg.joint_names)} "
        f"joints, {last.sec}.{last.nanosec:09d} s)"
    )
    return 0
