"""Task files with ``[[moves]]``: a robot program of joint, linear and circular tool moves.

Format (every key is checked; a bad value raises :class:`planner.errors.FileFormatError`
naming the file, the move and the value)::

    name = "irb2600-moves"          # optional, free text
    robot = "irb2600"               # optional: the robot the program was written for

    [start]                         # where the program starts (the robot at rest)
    joints_deg = [0, 0, 0, 0, 45, 0]          # or joints_rad
    # OR a tool pose, solved by IK (nearest seed_deg / seed_rad when given):
    # xyz_m = [0.9, 0.0, 1.0]  (or xyz_mm)   rpy_deg = [180, 0, 0]  (or rpy_rad)

    [limits]                        # optional; absent values are the robot's own
    velocity_deg_s = 175.0          # as in waypoint files: *_rad_s / *_deg_s, uniform or per
    acceleration_deg_s2 = 700.0     #   joint; torque_nm = [...] or torque = "robot"
    jerk_deg_s3 = 7000.0
    tcp_speed_m_s = 1.0             # optional: the tool's speed limit for every move (m/s)

    [[moves]]                       # one table per move, in program order (1..1000 moves)
    kind = "line"                   # "joint" | "line" | "arc"
    to_xyz_m = [1.0, 0.3, 0.8]      # target tool position (or to_xyz_mm)
    to_rpy_deg = [180, 0, 0]        # target orientation, R = Rz(yaw) Ry(pitch) Rx(roll)
                                    #   (or to_rpy_rad; absent: the orientation is kept)
    via_xyz_m = [1.1, 0.4, 0.8]     # arc only: a point of the circle between start and target
    zone_m = 0.01                   # blend radius into the next move (or zone_mm); 0 or absent:
                                    #   a fine point, the tool stops there
    tcp_speed_m_s = 0.5             # optional tool speed limit of this move (m/s)
    # kind = "joint" only: to_joints_deg / to_joints_rad instead of a tool target

Line and arc moves keep the tool on the straight line / the circle through start, via point
and target, with the orientation slerped along the move; joint moves interpolate the joints
linearly (the tool's path is then whatever that makes it). A zone blends a line or arc into
the next line or arc (a curvature-continuous curve inside the zone, see
:mod:`planner.cartesian.path`); a zone at a joint move, into a joint move or at the last
move is a fine point (the tool stops there), as is a zone where the path reverses.

Units are converted to SI (m, rad, s) when the file is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import read_toml
from planner.case.waypoints import (
    _LIMIT_KEYS,
    TORQUE_FROM_ROBOT,
    _array,
    _limit,
    _torque,
    limit_arrays,
    rpy_to_matrix,
    torque_array,
)
from planner.errors import FileFormatError

__all__ = [
    "MOVE_KINDS",
    "Move",
    "MoveTask",
    "is_moves_document",
    "load_moves",
    "parse_moves",
]

#: Kinds of move.
MOVE_KINDS = ("joint", "line", "arc")
#: Most moves of one program.
MAX_MOVES = 1000
#: Largest |position| (m) and zone (m) accepted: anything larger is a unit error.
MAX_ABS_POSITION_M = 100.0
MAX_ZONE_M = 10.0
#: Largest task file read (bytes).
MAX_FILE_BYTES = 2_000_000

_TOP_KEYS = {"name", "robot", "start", "limits", "moves"}
_START_KEYS = {"joints_deg", "joints_rad", "xyz_m", "xyz_mm", "rpy_deg", "rpy_rad", "seed_deg",
               "seed_rad"}  # fmt: skip
_MOVE_KEYS = {"kind", "to_xyz_m", "to_xyz_mm", "to_rpy_deg", "to_rpy_rad", "via_xyz_m",
              "via_xyz_mm", "zone_m", "zone_mm", "tcp_speed_m_s", "to_joints_deg",
              "to_joints_rad"}  # fmt: skip


@dataclass(frozen=True)
class Move:
    """One move of the program (SI units).

    Attributes:
        index: 1-based position in the program (used in every message about it).
        kind: ``"joint"``, ``"line"`` or ``"arc"``.
        to_xyz: ``(3,)`` target tool position (m), or ``None`` (joint move given in joints).
        to_rot: ``(3, 3)`` target orientation, or ``None`` (keep the previous one).
        to_joints: ``(nq,)`` target joints (rad) of a joint move given in joints, else ``None``.
        via_xyz: ``(3,)`` the arc's via point (m), arcs only.
        zone: blend radius into the next move (m); 0 = fine point.
        tcp_speed: the move's tool speed limit (m/s) or ``None``.
    """

    index: int
    kind: str
    to_xyz: np.ndarray | None = None
    to_rot: np.ndarray | None = None
    to_joints: np.ndarray | None = None
    via_xyz: np.ndarray | None = None
    zone: float = 0.0
    tcp_speed: float | None = None

    @property
    def label(self) -> str:
        """``"move 3 (line)"``."""
        return f"move {self.index} ({self.kind})"


@dataclass(frozen=True)
class MoveTask:
    """A parsed ``[[moves]]`` task file (SI units).

    Attributes:
        moves: the moves in program order.
        start_joints: ``(nq,)`` start configuration (rad), or ``None`` when the start is a pose.
        start_xyz, start_rot: the start tool pose when given as a pose (m, ``(3, 3)``).
        start_seed: ``(nq,)`` IK seed of a start pose (rad) or ``None``.
        velocity, acceleration, jerk: per joint ``(nq,)``, uniform scalar or ``None`` (the
            robot's own) (rad/s, rad/s^2, rad/s^3).
        torque: ``(nq,)`` / scalar N m, ``"robot"`` or ``None`` (no torque limit).
        tcp_speed: the tool speed limit of every move (m/s) or ``None``.
        name, robot, source: from the file.
    """

    moves: tuple[Move, ...]
    start_joints: np.ndarray | None = None
    start_xyz: np.ndarray | None = None
    start_rot: np.ndarray | None = None
    start_seed: np.ndarray | None = None
    velocity: np.ndarray | float | None = None
    acceleration: np.ndarray | float | None = None
    jerk: np.ndarray | float | None = None
    torque: np.ndarray | float | str | None = None
    tcp_speed: float | None = None
    name: str = ""
    robot: str | None = None
    source: str = "<string>"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_moves(self) -> int:
        """Number of moves."""
        return len(self.moves)

    def limit_arrays(self, nq: int) -> dict[str, np.ndarray | None]:
        """``velocity``, ``acceleration``, ``jerk`` as ``(nq,)`` arrays (``None``: not given)."""
        return limit_arrays(self, nq)

    def torque_array(self, nq: int) -> np.ndarray | None:
        """Numeric torque limits ``(nq,)`` N m (``None`` when absent or ``"robot"``)."""
        return torque_array(self, nq)


def is_moves_document(data: object) -> bool:
    """True when a parsed TOML document is a ``[[moves]]`` program (not a waypoint task)."""
    return isinstance(data, dict) and "moves" in data


def _fail(src: str, where: str, msg: str) -> FileFormatError:
    return FileFormatError(f"{src}: {where}: {msg}")


def _number(src: str, where: str, value: object, *, positive: bool, maximum: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(src, where, f"expected a number, got {value!r}")
    v = float(value)
    ok = math.isfinite(v) and (v > 0 if positive else v >= 0) and v <= maximum
    if not ok:
        rel = "> 0" if positive else ">= 0"
        raise _fail(src, where, f"expected a finite number {rel} and <= {maximum:g}, got {value!r}")
    return v


def _one_of(src: str, where: str, table: dict, keys: tuple[str, ...]) -> str | None:
    given = [k for k in keys if k in table]
    if len(given) > 1:
        raise _fail(src, where, f"give at most one of {', '.join(given)}")
    return given[0] if given else None


def _xyz(src: str, where: str, table: dict, base: str) -> np.ndarray | None:
    key = _one_of(src, where, table, (f"{base}_m", f"{base}_mm"))
    if key is None:
        return None
    arr = _array(src, f"{where} {key}", table[key], (3,))
    p = arr * 1e-3 if key.endswith("_mm") else arr
    if np.abs(p).max() > MAX_ABS_POSITION_M:
        raise _fail(
            src, f"{where} {key}",
            f"{arr.tolist()} is beyond {MAX_ABS_POSITION_M:g} m from the base (a unit error?)",
        )  # fmt: skip
    return p


def _rot(src: str, where: str, table: dict, base: str) -> np.ndarray | None:
    key = _one_of(src, where, table, (f"{base}_deg", f"{base}_rad"))
    if key is None:
        return None
    arr = _array(src, f"{where} {key}", table[key], (3,))
    if np.abs(arr).max() > (720.0 if key.endswith("deg") else 4 * math.pi):
        raise _fail(src, f"{where} {key}", f"angles {arr.tolist()} beyond two turns")
    return rpy_to_matrix(np.deg2rad(arr) if key.endswith("deg") else arr)


def _joints(src: str, where: str, table: dict, base: str) -> np.ndarray | None:
    key = _one_of(src, where, table, (f"{base}_deg", f"{base}_rad"))
    if key is None:
        return None
    arr = _array(src, f"{where} {key}", table[key], (None,))
    q = np.deg2rad(arr) if key.endswith("deg") else arr
    if np.abs(q).max() > 1e3:
        raise _fail(src, f"{where} {key}", f"joint values up to {np.abs(arr).max():.3g}")
    return q


def _check_keys(src: str, where: str, table: dict, allowed: set[str]) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise _fail(
            src, f"{where} {unknown[0]}", f"unknown key (expected one of {sorted(allowed)})"
        )


def _parse_move(src: str, i: int, table: object) -> Move:
    where = f"move {i}"
    if not isinstance(table, dict):
        raise _fail(src, where, f"expected a table ([[moves]]), got {table!r}")
    _check_keys(src, where, table, _MOVE_KEYS)
    kind = table.get("kind")
    if kind not in MOVE_KINDS:
        raise _fail(src, f"{where} kind", f"expected one of {', '.join(MOVE_KINDS)}, got {kind!r}")
    where = f"move {i} ({kind})"
    to_xyz = _xyz(src, where, table, "to_xyz")
    to_rot = _rot(src, where, table, "to_rpy")
    to_joints = _joints(src, where, table, "to_joints")
    via = _xyz(src, where, table, "via_xyz")
    if kind == "joint":
        if to_joints is not None and (to_xyz is not None or to_rot is not None):
            raise _fail(src, where, "give either to_joints_* or a tool target (to_xyz_*), not both")
        if to_joints is None and to_xyz is None:
            raise _fail(src, where, "missing target: to_xyz_m (or to_xyz_mm) or to_joints_deg")
        if via is not None:
            raise _fail(src, f"{where} via_xyz", "only arcs have a via point")
    else:
        if to_joints is not None:
            raise _fail(src, f"{where} to_joints", "only joint moves take joint targets")
        if to_xyz is None:
            raise _fail(src, where, "missing target: to_xyz_m (or to_xyz_mm)")
        if kind == "arc" and via is None:
            raise _fail(src, where, "missing via_xyz_m (or via_xyz_mm): a point of the circle")
        if kind == "line" and via is not None:
            raise _fail(src, f"{where} via_xyz", "only arcs have a via point")
    zone = 0.0
    zkey = _one_of(src, where, table, ("zone_m", "zone_mm"))
    if zkey is not None:
        scale = 1e-3 if zkey == "zone_mm" else 1.0
        zone = scale * _number(
            src, f"{where} {zkey}", table[zkey], positive=False, maximum=MAX_ZONE_M / scale
        )
    speed = None
    if "tcp_speed_m_s" in table:
        speed = _number(
            src, f"{where} tcp_speed_m_s", table["tcp_speed_m_s"], positive=True, maximum=100.0
        )
    return Move(i, kind, to_xyz, to_rot, to_joints, via, zone, speed)


def parse_moves(data: dict, source: str = "<string>") -> MoveTask:
    """Validate a ``[[moves]]`` document (parsed TOML) and convert it to SI.

    Raises :class:`FileFormatError` naming the first bad field (and the move).
    """
    src = source
    if not isinstance(data, dict):
        raise FileFormatError(f"{src}: expected a TOML table at the top level")
    _check_keys(src, "top-level", data, _TOP_KEYS)
    for key in ("name", "robot"):
        if key in data and not isinstance(data[key], str):
            raise _fail(src, key, f"expected a string, got {data[key]!r}")
    moves_raw = data.get("moves")
    if not isinstance(moves_raw, list) or not moves_raw:
        raise _fail(src, "[[moves]]", "expected one or more [[moves]] tables")
    if len(moves_raw) > MAX_MOVES:
        raise _fail(src, "[[moves]]", f"{len(moves_raw)} moves; expected at most {MAX_MOVES}")
    moves = tuple(_parse_move(src, i + 1, m) for i, m in enumerate(moves_raw))

    start = data.get("start")
    if not isinstance(start, dict):
        raise _fail(src, "[start]", "missing table: joints_deg (or joints_rad) or xyz_m + rpy_deg")
    _check_keys(src, "[start]", start, _START_KEYS)
    kw: dict[str, Any] = {}
    sj = _joints(src, "[start]", start, "joints")
    sx = _xyz(src, "[start]", start, "xyz")
    sr = _rot(src, "[start]", start, "rpy")
    seed = _joints(src, "[start]", start, "seed")
    if sj is not None:
        if sx is not None or sr is not None or seed is not None:
            raise _fail(src, "[start]", "give joints_* or a pose (xyz_* + rpy_*), not both")
        kw["start_joints"] = sj
    else:
        if sx is None or sr is None:
            raise _fail(src, "[start]", "give joints_deg (or joints_rad), or xyz_m and rpy_deg")
        kw.update(start_xyz=sx, start_rot=sr, start_seed=seed)

    lim = data.get("limits", {})
    if not isinstance(lim, dict):
        raise _fail(src, "[limits]", "expected a table")
    _check_keys(src, "[limits]", lim, set(_LIMIT_KEYS) | {"torque_nm", "torque", "tcp_speed_m_s"})
    for kind in ("velocity", "acceleration", "jerk"):
        keys = [k for k, (what, _) in _LIMIT_KEYS.items() if what == kind and k in lim]
        if len(keys) > 1:
            raise _fail(src, "[limits]", f"give at most one of {keys}")
        if keys:
            k = keys[0]
            kw[kind] = _limit(src, k, lim[k]) * _LIMIT_KEYS[k][1]
    kw["torque"] = _torque(src, lim)
    if "tcp_speed_m_s" in lim:
        kw["tcp_speed"] = _number(
            src, "[limits] tcp_speed_m_s", lim["tcp_speed_m_s"], positive=True, maximum=100.0
        )
    return MoveTask(
        moves=moves, name=data.get("name", ""), robot=data.get("robot"), source=src, **kw
    )


def load_moves(path: str | Path) -> MoveTask:
    """Read and validate a ``[[moves]]`` task file (format: the module docstring)."""
    p = Path(path)
    data = read_toml(p, "task file", MAX_FILE_BYTES)
    return parse_moves(data, source=str(p))


#: re-exported for callers that check ``torque == TORQUE_FROM_ROBOT``
TORQUE_ROBOT = TORQUE_FROM_ROBOT
