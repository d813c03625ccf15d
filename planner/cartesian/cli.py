"""``planner plan --waypoints TASK.toml`` for a task with ``[[moves]]``: the thin glue between
the plan command and :func:`planner.cartesian.plan.plan_moves`."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from planner._io import prepare_output_dir, read_toml
from planner.cartesian.moves import MAX_FILE_BYTES, is_moves_document, parse_moves

__all__ = ["is_moves_file", "run_moves"]


def is_moves_file(path: str | Path) -> bool:
    """True when the task file has ``[[moves]]``; False for a file that is missing or not
    TOML (the waypoint reader then reports it, after the robot name is checked)."""
    from planner.errors import PlannerError

    p = Path(path)
    if not p.is_file():
        return False
    try:
        return is_moves_document(read_toml(p, "waypoint file", MAX_FILE_BYTES))
    except (PlannerError, OSError):
        return False


def run_moves(args: argparse.Namespace, command: str = "") -> int:
    """Plan the program of ``args.waypoints`` and write the report folder (``args.out``)."""
    from planner.cartesian.plan import MovesSettings, plan_moves
    from planner.cartesian.report import write_moves_outputs
    from planner.commands._common import load_robot

    t0 = time.perf_counter()
    path = Path(args.waypoints)
    task = parse_moves(read_toml(path, "task file", MAX_FILE_BYTES), source=str(path))
    if args.robot:
        robot = load_robot(args.robot)
    elif task.robot:
        robot = load_robot(task.robot, relative_to=path)
    else:
        from planner.errors import InputError

        raise InputError(f'no robot: give --robot NAME|FILE.urdf or robot = "..." in {path}')
    out = args.out or Path("out") / Path(robot.name).stem
    if args.out is None:
        prepare_output_dir(out, force=getattr(args, "force", False))
    quiet = getattr(args, "quiet", False)

    def progress(msg: str) -> None:
        if not quiet:
            print(msg, file=sys.stderr)

    mode = getattr(args, "torque_limits", "file")
    plan = plan_moves(task, robot, MovesSettings(torque=mode), progress=progress)
    rd = write_moves_outputs(plan, out, command=command,
                             animation=not getattr(args, "no_animation", False))  # fmt: skip
    if not quiet:
        print(
            f"moves: {len(task.moves)} in {len(plan.segments)} segments, {rd['duration_s']:.4f} s "
            f"jerk-limited, TOPP-RA bound {rd['toppra_duration_s']:.4f} s "
            f"(gap {rd['gap_to_toppra_percent']:.1f} %), IK {rd['ik_solver']}\n"
            f"tool path: max deviation {rd['max_deviation_outside_zones_mm']:.4f} mm outside the "
            f"zones, {rd['max_deviation_in_zones_mm'] or 0.0:.2f} mm in them; max TCP speed "
            f"ratio {rd['max_tcp_speed_ratio'] or 0.0:.4f}\n"
            f"wrote {out} in {time.perf_counter() - t0:.1f} s"
        )
    return 0
