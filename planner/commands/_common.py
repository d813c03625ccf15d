"""Helpers shared by the CLI subcommands."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Any

__all__ = [
    "add_route_arguments",
    "case_from_args",
    "check_same_robot",
    "command_line",
    "load_robot",
    "route_settings",
]


def load_robot(spec: str, tool_frame: str = "tool0", relative_to: Path | None = None) -> Any:
    """:func:`planner.kinematics.robot.load_robot` (a robot name or a URDF file path)."""
    from planner.kinematics.robot import load_robot as _load

    return _load(spec, tool_frame, relative_to)


def case_from_args(
    robot: str | None, waypoints: Path | None, limits: str | None, prog: str = "planner"
) -> Any:
    """The :class:`planner.case.Case` of ``--robot``, ``--waypoints`` and ``--limits``.

    Without a task file: the paper's IRB 2600 case with the ``paper`` or ``datasheet`` limits
    (the robot, if given, must be that preset's model). With one: its waypoints and limits for
    ``--robot`` or, without it, the file's own ``robot = ...`` (a URDF path is looked up beside
    the file). Bad combinations raise :class:`planner.errors.InputError` naming them. A task
    velocity limit above the robot's own is clipped to it, which ``prog`` says on stderr.
    """
    from planner.case import case_from_spec, load_paper_case
    from planner.case.paper import PAPER_ROBOTS
    from planner.errors import InputError

    if waypoints is None:
        robot_name = robot or ("irb2600" if limits == "datasheet" else "irb2600-paper")
        if robot_name not in PAPER_ROBOTS:
            from planner.kinematics.robot import robot_names

            if robot_name not in robot_names() and not Path(robot_name).is_file():
                raise InputError(
                    f"unknown robot {robot_name!r}; valid names: {', '.join(robot_names())} "
                    "or a URDF file"
                )
            raise InputError(
                f"--waypoints FILE.toml is required for robot {robot_name!r} (only the IRB 2600 "
                "has a built-in case)"
            )
        preset = limits or ("datasheet" if robot_name == "irb2600" else "paper")
        wanted = "irb2600-paper" if preset == "paper" else "irb2600"
        if robot_name != wanted:
            raise InputError(
                f"--limits {preset} plans the model {wanted!r} (the paper's joint convention for "
                f"'paper', the ABB one for 'datasheet'), not {robot_name!r}; use --robot "
                f"{wanted} or --limits {'datasheet' if preset == 'paper' else 'paper'}"
            )
        return load_paper_case(preset)
    if limits is not None:
        raise InputError(
            "--limits applies to the built-in IRB 2600 case only; the limits of "
            f"{waypoints} come from its [limits] table"
        )
    from planner.case.waypoints import load_waypoints

    rob = load_robot(robot) if robot else None  # a bad name fails first
    spec = load_waypoints(waypoints)
    if rob is not None and spec.robot is not None:
        check_same_robot(robot, rob, spec.robot, Path(waypoints))
    if rob is None:
        if spec.robot is None:
            raise InputError(
                f"no robot: give --robot NAME|FILE.urdf or robot = \"...\" in {waypoints}"
            )
        rob = load_robot(spec.robot, relative_to=Path(waypoints))
    case = case_from_spec(rob, spec, robot_name=rob.name)
    from planner.case.plan import VELOCITY_CLIP_NOTE

    for note in case.notes:  # a limit the plan does not take as given: always said
        if note.startswith(VELOCITY_CLIP_NOTE):
            print(f"{prog}: note: {note}", file=sys.stderr)
    return case


def check_same_robot(arg: str, rob: Any, named: str, task: Path) -> None:
    """:func:`planner.case.tasks.check_same_robot` (``--robot`` against the task's robot)."""
    from planner.case.tasks import check_same_robot as _check

    _check(arg, rob, named, task)


def command_line() -> str:
    """The command that was run, for reports (``python -m planner`` shown as ``planner``,
    a script as ``python scripts/NAME.py``)."""
    argv0 = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "planner"
    if argv0 in ("__main__.py", "planner", "-c", ""):
        return shlex.join(["planner", *sys.argv[1:]])
    return shlex.join(
        ["python", f"scripts/{argv0}" if argv0.endswith(".py") else argv0, *sys.argv[1:]]
    )


def add_route_arguments(parser: Any, what: str = "the plan passes through them") -> None:
    """``--route``, ``--route-planner``, ``--route-budget``, ``--route-seed`` (OMPL routing of
    blocked segments, :mod:`planner.route`)."""
    parser.add_argument(
        "--route",
        choices=("auto", "off"),
        default="auto",
        help="auto (default): when the clearance proves a segment blocked, OMPL adds via points "
        f"around the obstacles and {what}; off: report it infeasible",
    )
    parser.add_argument(
        "--route-planner",
        choices=("rrtconnect", "bitstar", "rrtstar"),
        default="rrtconnect",
        help="OMPL planner of the route: rrtconnect (default), bitstar or rrtstar "
        "(asymptotically optimal)",
    )
    parser.add_argument(
        "--route-budget",
        type=float,
        default=10.0,
        help="OMPL's time budget per blocked segment in s (default 10)",
    )
    parser.add_argument("--route-seed", type=int, default=1, help="OMPL's seed (default 1)")


def route_settings(args: Any) -> Any:
    """The :class:`planner.route.RouteSettings` of :func:`add_route_arguments`' options."""
    from planner.route import RouteSettings

    return RouteSettings(
        planner=args.route_planner, time_budget_s=args.route_budget, seed=args.route_seed
    )
