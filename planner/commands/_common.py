"""Helpers shared by the CLI subcommands."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Any

__all__ = ["command_line", "load_robot"]


def load_robot(spec: str, tool_frame: str = "tool0", relative_to: Path | None = None) -> Any:
    """A :class:`planner.Robot` from a robot name (``Robot.load``) or a URDF file path.

    ``relative_to``: the task file that names the robot; a relative URDF path is looked up beside
    it first (then in the current folder), so a task file and its URDF can travel together.
    """
    from planner.errors import InputError
    from planner.kinematics.robot import Robot

    p = Path(spec)
    if relative_to is not None and not p.is_absolute():
        beside = Path(relative_to).parent / p
        if beside.is_file():
            p = beside
    if p.suffix.lower() == ".urdf" or p.is_file():
        if not p.is_file():
            where = f" (nor beside {relative_to})" if relative_to is not None else ""
            raise InputError(
                f"robot file {spec} does not exist{where}; expected a robot name or a URDF file"
            )
        return Robot.from_urdf(p, tool_frame=tool_frame)
    return Robot.load(spec)


def command_line() -> str:
    """The command that was run, for reports (``python -m planner`` shown as ``planner``,
    a script as ``python scripts/NAME.py``)."""
    argv0 = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "planner"
    if argv0 in ("__main__.py", "planner", "-c", ""):
        return shlex.join(["planner", *sys.argv[1:]])
    return shlex.join(
        ["python", f"scripts/{argv0}" if argv0.endswith(".py") else argv0, *sys.argv[1:]]
    )
