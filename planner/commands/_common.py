"""Helpers shared by the CLI subcommands."""

from __future__ import annotations

import argparse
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


# ------------------------------------------------------------------------------------------
# One vocabulary: the options every subcommand spells and defaults the same way
# (docs/usage.md, "One vocabulary"); tests/test_cli_vocabulary.py walks the parsers.
# ------------------------------------------------------------------------------------------
#: ``--jobs`` of every subcommand that runs work in parallel (processes).
DEFAULT_JOBS = 2
#: ``--seed`` of every subcommand (the master seed; each optimisation derives its own).
DEFAULT_SEED = 0


class DeprecatedAlias(argparse.Action):
    """An old spelling of an option, kept for one release: it stores into the new option's
    ``dest`` and says on stderr which spelling to use."""

    def __init__(self, option_strings: list[str], dest: str, use: str = "", **kwargs: Any) -> None:
        self.use = use
        super().__init__(option_strings, dest, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        print(
            f"{parser.prog}: warning: {option_string} is deprecated and will be removed in the "
            f"next release; use {self.use}",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, values)


def _alias(
    parser: argparse.ArgumentParser, old: str, use: str, dest: str, **kwargs: Any
) -> None:
    parser.add_argument(
        old, dest=dest, action=DeprecatedAlias, use=use, default=argparse.SUPPRESS,
        help=f"deprecated spelling of {use}", **kwargs,
    )  # fmt: skip


def add_family(
    parser: argparse.ArgumentParser, default: str | None, default_help: str,
    method_alias: bool = False, pareto: bool = False,
) -> None:  # fmt: skip
    """``--family``: the trajectory family (``args.family``), its choices from the registry
    (:mod:`planner.families`): :data:`~planner.families.PLAN_CHOICES` (every family: plan,
    batch) or, with ``pareto``, :data:`~planner.families.PARETO_CHOICES` (the families with a
    Pareto adapter).

    ``method_alias``: also accept the old ``--method`` (plan, batch) with a warning."""
    from planner.families import PARETO_CHOICES, PLAN_CHOICES

    choices = PARETO_CHOICES if pareto else PLAN_CHOICES
    cart = (
        "" if pareto else ", cartesian (a [[moves]] task's family: the tool's lines and arcs, "
        "TOPP-RA bound and jerk-limited path timing)"
    )
    parser.add_argument(
        "--family",
        choices=choices,
        default=default,
        help="trajectory family: 353 (the polynomial 3-5-...-5-3 family, the paper's), "
        f"jerk-limited (ruckig segments through searched knot states){cart} or auto "
        "(a [[moves]] task: cartesian; a waypoint task: jerk-limited when the limits give "
        f"acceleration and jerk, else 353); default: {default_help}",
    )
    if method_alias:
        _alias(parser, "--method", "--family", "family", choices=choices)


def add_out_dir(
    parser: argparse.ArgumentParser, default_help: str, required: bool = False,
    whole: bool = True,
) -> None:  # fmt: skip
    """``-o/--out DIR``: the output folder of a folder-writing command (``args.out``);
    ``whole``: the command replaces the folder whole (else it adds to it, as batch does)."""
    rule = (
        "; written whole, so it must be new, empty or an earlier planner output (see --force)"
        if whole
        else ""
    )
    parser.add_argument(
        "-o", "--out", type=Path, default=None, required=required, metavar="DIR",
        help=f"output folder ({default_help}){rule}",
    )  # fmt: skip


def add_out_file(parser: argparse.ArgumentParser, what: str, default_help: str) -> None:
    """``--file FILE`` (``-o FILE`` too): the one file a single-file command writes
    (``args.output``); the old ``--output`` is kept with a warning."""
    parser.add_argument(
        "--file", "-o", dest="output", type=Path, default=None, metavar="FILE",
        help=f"{what} to write (atomically; {default_help}); an existing file of another kind "
        "is overwritten only with --force",
    )  # fmt: skip
    _alias(parser, "--output", "--file", "output", type=Path, metavar="FILE")


def add_force(parser: argparse.ArgumentParser, what: str = "the output folder") -> None:
    """``--force``: replace what the planner did not write (``args.force``)."""
    parser.add_argument(
        "--force", action="store_true",
        help=f"replace {what} even if the planner did not write it (never ., home or a "
        "repository)",
    )  # fmt: skip


def add_jobs(parser: argparse.ArgumentParser, what: str) -> None:
    """``--jobs N`` (default :data:`DEFAULT_JOBS`)."""
    parser.add_argument(
        "--jobs", type=int, default=DEFAULT_JOBS,
        help=f"processes for {what} (default {DEFAULT_JOBS})",
    )  # fmt: skip


def add_seed(parser: argparse.ArgumentParser, what: str = "master seed") -> None:
    """``--seed S`` (default :data:`DEFAULT_SEED`)."""
    parser.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help=f"{what} (default {DEFAULT_SEED})"
    )


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress on stderr, no summary."""
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bars on stderr, no summary"
    )


def add_no_toppra(parser: argparse.ArgumentParser) -> None:
    """``--no-toppra``: skip the TOPP-RA comparison (``args.no_toppra``)."""
    parser.add_argument("--no-toppra", action="store_true", help="skip the TOPP-RA comparison")


def add_model_error(
    parser: argparse.ArgumentParser, old_alias: bool = False, type_: Any = float
) -> None:
    """``--model-error E``: the closed-loop controller's masses and inertias x (1 + E)
    (``args.model_error``); ``old_alias``: also the old ``--closed-loop-model-error``."""
    parser.add_argument(
        "--model-error", type=type_, default=0.0, metavar="E",
        help="model error of the closed-loop controller: its link masses and inertias x "
        "(1 + E), E in (-1, 10] (default 0)",
    )  # fmt: skip
    if old_alias:
        _alias(parser, "--closed-loop-model-error", "--model-error", "model_error", type=type_)


def check_jobs(jobs: int, allow_all: bool = False) -> None:
    """``--jobs`` must be >= 1 (or -1: all cores, where ``allow_all``)."""
    from planner.errors import InputError

    if jobs >= 1 or (allow_all and jobs == -1):
        return
    raise InputError(
        f"--jobs must be >= 1{' or -1 (all cores)' if allow_all else ''}, got {jobs}"
    )
