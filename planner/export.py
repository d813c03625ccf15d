"""Export a timed joint trajectory as a ROS 2 ``trajectory_msgs/msg/JointTrajectory``.

The message, field for field::

    header:            std_msgs/Header   stamp {sec, nanosec} = 0 ("start now"), frame_id
    joint_names:       string[]          the robot's moving joints, base to tool
    points:            JointTrajectoryPoint[]
      positions:       float64[]         rad (m for prismatic joints)
      velocities:      float64[]         rad/s   (empty when the source has none)
      accelerations:   float64[]         rad/s^2 (empty when the source has none)
      effort:          float64[]         always empty
      time_from_start: builtin_interfaces/Duration {sec, nanosec}

Two renderings of the same message: YAML that ``ros2 topic pub`` (and, wrapped as
``{trajectory: ...}`` with ``goal=True``, ``ros2 action send_goal`` to a
``control_msgs/action/FollowJointTrajectory`` server such as a joint_trajectory_controller)
accepts, and JSON (the same dictionary). The YAML is written by a small emitter of our own (no
YAML library needed): block mappings, flow sequences of numbers, single-quoted strings, and
floats always with a ``.`` and a signed exponent (``1.0e-05``), so that YAML 1.1 readers such
as PyYAML (what ``ros2`` uses) read them as floats. Floats are written with ``repr``: they
read back bit for bit. Times are rounded to the nearest nanosecond.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planner._io import write_text_atomic
from planner.errors import InputError

#: Output formats of :func:`render` (``planner export --format``).
FORMATS = ("ros2-yaml", "json")
#: Largest time_from_start (s): ``builtin_interfaces/Duration.sec`` is an int32.
MAX_TIME_S = float(2**31 - 1)

_NS = 1_000_000_000


@dataclass(frozen=True)
class Duration:
    """``builtin_interfaces/msg/Duration``: ``sec`` (int32) and ``nanosec`` (0 .. 999,999,999)."""

    sec: int
    nanosec: int

    @classmethod
    def from_seconds(cls, t: float) -> Duration:
        """The duration nearest ``t`` seconds (``t >= 0``), rounded to the nanosecond (exactly:
        the float's binary value times 10^9, ties to even)."""
        total = round(Fraction(float(t)) * _NS)
        sec, nanosec = divmod(total, _NS)
        return cls(int(sec), int(nanosec))

    def to_seconds(self) -> float:
        """Seconds as a float."""
        return self.sec + self.nanosec / _NS

    def to_dict(self) -> dict[str, int]:
        return {"sec": self.sec, "nanosec": self.nanosec}


@dataclass(frozen=True)
class JointTrajectoryPoint:
    """``trajectory_msgs/msg/JointTrajectoryPoint`` (SI: rad, rad/s, rad/s^2).

    ``velocities`` / ``accelerations`` are empty tuples when unknown (ROS: "not specified").
    """

    positions: tuple[float, ...]
    velocities: tuple[float, ...]
    accelerations: tuple[float, ...]
    time_from_start: Duration

    def to_dict(self) -> dict[str, Any]:
        return {
            "positions": list(self.positions),
            "velocities": list(self.velocities),
            "accelerations": list(self.accelerations),
            "effort": [],
            "time_from_start": self.time_from_start.to_dict(),
        }


@dataclass(frozen=True)
class JointTrajectory:
    """``trajectory_msgs/msg/JointTrajectory``; the header stamp is 0 (controllers: start now)."""

    joint_names: tuple[str, ...]
    points: tuple[JointTrajectoryPoint, ...]
    frame_id: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The message as nested dicts and lists, in the message's field order."""
        return {
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": self.frame_id},
            "joint_names": list(self.joint_names),
            "points": [p.to_dict() for p in self.points],
        }


def _check_name(name: str, what: str) -> str:
    if not isinstance(name, str) or not name:
        raise InputError(f"{what} must be a non-empty string, got {name!r}")
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise InputError(f"{what} {name!r} contains control characters")
    return name


def _matrix(values: ArrayLike | None, shape: tuple[int, int], what: str) -> np.ndarray | None:
    if values is None:
        return None
    a = np.asarray(values, dtype=float)
    if a.shape != shape:
        raise InputError(f"{what} must have shape {shape} (samples, joints), got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise InputError(f"{what}[{i}, {j}] is {a[i, j]}; expected finite values")
    return a


def joint_trajectory(
    times: ArrayLike,
    positions: ArrayLike,
    joint_names: Sequence[str],
    velocities: ArrayLike | None = None,
    accelerations: ArrayLike | None = None,
    frame_id: str = "",
) -> JointTrajectory:
    """Build the message from sampled arrays.

    Args:
        times: ``(T,)`` time from start of each sample (s), ``>= 0``, strictly increasing, and
            still strictly increasing after rounding to the nanosecond.
        positions: ``(T, n)`` joint positions (rad or m).
        joint_names: ``n`` joint names (e.g. ``planner.Robot.load(name).joint_names``).
        velocities, accelerations: ``(T, n)`` (rad/s, rad/s^2) or ``None`` (left empty).
        frame_id: ``header.frame_id``.

    Raises:
        InputError: a joint count that differs from ``len(joint_names)``, non-finite values,
            negative or non-increasing times, times beyond the int32 seconds of a Duration.
    """
    names = tuple(_check_name(n, "joint name") for n in joint_names)
    if not names:
        raise InputError("joint_names is empty; expected one name per joint")
    if len(set(names)) != len(names):
        raise InputError(f"joint_names has duplicates: {list(names)}")
    if not isinstance(frame_id, str) or any(ord(c) < 32 for c in frame_id):
        raise InputError(f"frame_id must be a string without control characters, got {frame_id!r}")
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise InputError(f"times must be a 1-D array (T,) with T >= 1 in s, got shape {t.shape}")
    q = np.asarray(positions, dtype=float)
    if q.ndim != 2 or q.shape[0] != t.size:
        raise InputError(
            f"positions must have shape ({t.size}, n) (one row per time), got {q.shape}"
        )
    if q.shape[1] != len(names):
        raise InputError(
            f"the trajectory has {q.shape[1]} joints but the robot has {len(names)} "
            f"({', '.join(names)}); expected the same number"
        )
    shape = (t.size, len(names))
    q = _matrix(q, shape, "positions")
    qd = _matrix(velocities, shape, "velocities")
    qdd = _matrix(accelerations, shape, "accelerations")
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        raise InputError(f"times[{int(bad_t[0])}] is {t[bad_t[0]]}; expected finite seconds")
    if t[0] < 0:
        raise InputError(f"times[0] is {t[0]:g} s; time_from_start must be >= 0")
    if t[-1] > MAX_TIME_S:
        raise InputError(
            f"the last time is {t[-1]:g} s, beyond the {MAX_TIME_S:g} s of a ROS 2 Duration"
        )
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        i = int(step[0]) + 1
        raise InputError(
            f"times must be strictly increasing, but times[{i}] = {t[i]!r} s <= "
            f"times[{i - 1}] = {t[i - 1]!r} s"
        )
    stamps = [Duration.from_seconds(v) for v in t.tolist()]
    for i in range(1, len(stamps)):
        if (stamps[i].sec, stamps[i].nanosec) <= (stamps[i - 1].sec, stamps[i - 1].nanosec):
            raise InputError(
                f"times[{i - 1}] = {t[i - 1]!r} s and times[{i}] = {t[i]!r} s are the same "
                "nanosecond; expected samples at least 1 ns apart"
            )
    empty: tuple[float, ...] = ()
    points = tuple(
        JointTrajectoryPoint(
            positions=tuple(q[i].tolist()),
            velocities=tuple(qd[i].tolist()) if qd is not None else empty,
            accelerations=tuple(qdd[i].tolist()) if qdd is not None else empty,
            time_from_start=stamps[i],
        )
        for i in range(t.size)
    )
    return JointTrajectory(joint_names=names, points=points, frame_id=frame_id)


def from_trajectory_csv(
    path: str | os.PathLike[str], joint_names: Sequence[str], frame_id: str = ""
) -> JointTrajectory:
    """The message of a planner ``trajectory.csv`` (header ``t,q1..qn[,qd1..qdn,qdd1..qddn,...]``).

    Positions, velocities and accelerations come from the file (velocities / accelerations
    empty when it has no such columns).

    Raises:
        FileFormatError: unreadable or malformed CSV (see
            :func:`planner.viz.animation.read_trajectory_table`).
        InputError: the joint count differs from ``len(joint_names)``, times not increasing.
    """
    from planner.viz.animation import read_trajectory_table

    names = list(joint_names)
    table = read_trajectory_table(path)
    if table.n != len(names):
        raise InputError(
            f"{path}: {table.n} joint columns (q1..q{table.n}), but the robot has "
            f"{len(names)} joints ({', '.join(names)})"
        )
    return joint_trajectory(
        table.t, table.q, names, velocities=table.qd, accelerations=table.qdd, frame_id=frame_id
    )


# ------------------------------------------------------------------------------- rendering
def yaml_float(x: float) -> str:
    """A float as YAML that YAML 1.1 and 1.2 readers both read back as the same float."""
    v = float(x)
    if not math.isfinite(v):
        raise InputError(f"cannot write {v} into a ROS 2 message; expected finite values")
    r = repr(v)
    mantissa, e, exponent = r.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + (e + exponent if e else "")


def _yaml_str(s: str) -> str:
    return "'" + s.replace("'", "''") + "'"


def _flow(values: Sequence[float]) -> str:
    return "[" + ", ".join(yaml_float(v) for v in values) + "]"


def to_yaml(msg: JointTrajectory, goal: bool = False) -> str:
    """The message as YAML (``goal``: wrapped as a FollowJointTrajectory goal, ``trajectory:``)."""
    ind = "  " if goal else ""
    lines = ["trajectory:"] if goal else []
    lines += [
        f"{ind}header:",
        f"{ind}  stamp:",
        f"{ind}    sec: 0",
        f"{ind}    nanosec: 0",
        f"{ind}  frame_id: {_yaml_str(msg.frame_id)}",
        f"{ind}joint_names: [{', '.join(_yaml_str(n) for n in msg.joint_names)}]",
        f"{ind}points:",
    ]
    for p in msg.points:
        lines += [
            f"{ind}- positions: {_flow(p.positions)}",
            f"{ind}  velocities: {_flow(p.velocities)}",
            f"{ind}  accelerations: {_flow(p.accelerations)}",
            f"{ind}  effort: []",
            f"{ind}  time_from_start:",
            f"{ind}    sec: {p.time_from_start.sec}",
            f"{ind}    nanosec: {p.time_from_start.nanosec}",
        ]
    return "\n".join(lines) + "\n"


def to_json(msg: JointTrajectory, goal: bool = False) -> str:
    """The message as JSON (the same fields as :func:`to_yaml`)."""
    d = msg.to_dict()
    return json.dumps({"trajectory": d} if goal else d, indent=1, allow_nan=False) + "\n"


def render(msg: JointTrajectory, fmt: str = "ros2-yaml", goal: bool = False) -> str:
    """The message in one of :data:`FORMATS`."""
    if fmt == "ros2-yaml":
        return to_yaml(msg, goal)
    if fmt == "json":
        return to_json(msg, goal)
    raise InputError(f"unknown export format {fmt!r}; expected one of {list(FORMATS)}")


def write_joint_trajectory(
    msg: JointTrajectory, path: str | os.PathLike[str], fmt: str = "ros2-yaml", goal: bool = False
) -> Path:
    """Write :func:`render` to ``path`` atomically; return the path."""
    return write_text_atomic(path, render(msg, fmt, goal))


__all__ = [
    "FORMATS",
    "Duration",
    "JointTrajectory",
    "JointTrajectoryPoint",
    "from_trajectory_csv",
    "joint_trajectory",
    "render",
    "to_json",
    "to_yaml",
    "write_joint_trajectory",
    "yaml_float",
]
