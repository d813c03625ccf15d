"""Helpers shared by the CLI subcommands."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Any

__all__ = ["command_line", "load_robot"]


def load_robot(spec: str, tool_frame: str = "tool0") -> Any:
    """A :class:`planner.Robot` from a robot name (``Robot.load``) or a URDF file path."""
    from planner.kinematics.robot import Robot

    p = Path(spec)
    if p.suffix.lower() == ".urdf" or p.is_file():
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
