"""Helpers shared by the CLI subcommands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["load_robot"]


def load_robot(spec: str, tool_frame: str = "tool0") -> Any:
    """A :class:`planner.Robot` from a robot name (``Robot.load``) or a URDF file path."""
    from planner.kinematics.robot import Robot

    p = Path(spec)
    if p.suffix.lower() == ".urdf" or p.is_file():
        return Robot.from_urdf(p, tool_frame=tool_frame)
    return Robot.load(spec)
