"""The task (waypoint) file: a TOML description of one planning case for any robot.

A plan passes through **N >= 2** waypoints (start, any number of via points, goal), at rest at
both ends. Format (every key is checked; an unknown key or a bad value raises
:class:`planner.errors.FileFormatError` naming the field)::

    name = "ur5-demo"              # optional, free text
    robot = "ur5"                  # optional; the robot the file was written for (used when
                                   # the command line gives no --robot)
    method = "auto"                # optional: "auto" (default), "353" or "jerk-limited"

    [waypoints]
    # EITHER joint-space waypoints, N rows of nq values, in rad or deg:
    joints_rad = [[0.0, -1.57, 1.57, 0.0, 1.57, 0.0], ...]        # or joints_deg = [...]
    # OR Cartesian tool positions, N rows of (x, y, z), in m or mm:
    positions_m = [[0.4, 0.1, 0.3], ...]                           # or positions_mm = [...]
    # with, optionally, the tool orientations (else position-only IK):
    rotations = [[[1,0,0],[0,1,0],[0,0,1]], ...]                    # N rotation matrices
    # or rpy_rad / rpy_deg = [[roll, pitch, yaw], ...]   (R = Rz(yaw) Ry(pitch) Rx(roll))
    seed_rad = [0.0, -1.0, 1.0, 0.0, 1.0, 0.0]    # optional IK seed for the first point
                                                  # (or seed_deg; default: mid-range)

    [limits]
    # per joint (a list of nq values) or uniform (one number); velocity is required
    velocity_rad_s = 1.0            # or velocity_deg_s
    acceleration_rad_s2 = 5.0       # optional, or acceleration_deg_s2
    jerk_rad_s3 = 50.0              # optional, or jerk_deg_s3
    torque_nm = [150, 150, 150, 28, 28, 28]   # optional torque limits (N m; uniform or per
                                    # joint), or torque = "robot": the robot's effort limits
                                    # (URDF / DH file); absent: no torque limit (docs/dynamics.md)

    [search]                        # optional
    lower_s = 0.1                   # box for every segment duration (s), default 0.1
    upper_s = 4.0                   # default: max(4, 5 x the time each segment needs at rest)
                                    # (both in [1e-6, 1e6] s, lower < upper)
    manual_durations_s = [4.0, 4.0, 4.0]   # a hand-picked baseline to compare with, N-1
                                    # values (default: none)

    [[obstacles]]                   # optional, any number: fixed obstacles in the base frame
    name = "fixture"
    shape = "sphere"                # "box" | "sphere" | "cylinder" | "capsule"
    radius_m = 0.1
    xyz_m = [1.2, 0.0, 0.9]

    [clearance]                     # optional
    margin_m = 0.03                 # every link keeps this from every obstacle (or margin_mm)
    self_collision = true           # default true

(the obstacle and clearance keys: :mod:`planner.case.obstacles`; with either table the plan
keeps the clearance, see docs/collisions.md).

Units are converted to SI (rad, m, s) when the file is read. Waypoints that are all the same
point are refused (nothing moves); equal consecutive waypoints among different ones are a
dwell and plan. ``[search]`` durations must lie in [:data:`MIN_SEGMENT_S`,
:data:`MAX_SEGMENT_S`] s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import read_toml
from planner.errors import FileFormatError
from planner.families import METHOD_CHOICES
from planner.kinematics.rotations import rpy_to_matrix

__all__ = ["WaypointSpec", "load_waypoints", "parse_waypoints", "rpy_to_matrix"]

#: Fewest and most waypoints of a task (a start and a goal; 1000 is far beyond any real task).
MIN_WAYPOINTS = 2
MAX_WAYPOINTS = 1000
#: Trajectory families a task may ask for.
#: ``method`` values: "auto" and every family of :mod:`planner.families`.
METHODS = METHOD_CHOICES
_TOP_KEYS = {"name", "robot", "method", "waypoints", "limits", "search", "obstacles", "clearance"}
_WP_KEYS = {
    "joints_rad",
    "joints_deg",
    "positions_m",
    "positions_mm",
    "rotations",
    "rpy_rad",
    "rpy_deg",
    "seed_rad",
    "seed_deg",
}
_LIMIT_KEYS = {
    "velocity_rad_s": ("velocity", 1.0),
    "velocity_deg_s": ("velocity", math.pi / 180.0),
    "acceleration_rad_s2": ("acceleration", 1.0),
    "acceleration_deg_s2": ("acceleration", math.pi / 180.0),
    "jerk_rad_s3": ("jerk", 1.0),
    "jerk_deg_s3": ("jerk", math.pi / 180.0),
}
_SEARCH_KEYS = {"lower_s", "upper_s", "manual_durations_s"}
#: ``[limits] torque = ...`` values (besides ``torque_nm``): the robot's own effort limits.
TORQUE_FROM_ROBOT = "robot"


def limit_arrays(spec: Any, nq: int) -> dict[str, np.ndarray | None]:
    """``spec.velocity / acceleration / jerk`` as ``(nq,)`` arrays (``None``: not given).

    ``spec`` is a task read from a file (:class:`WaypointSpec` or a ``[[moves]]`` program): one
    number is uniform over the joints, a list must have one value per joint; a wrong length is a
    :class:`FileFormatError` naming ``spec.source``.
    """
    out: dict[str, np.ndarray | None] = {}
    for key in ("velocity", "acceleration", "jerk"):
        val = getattr(spec, key)
        if val is None:
            out[key] = None
            continue
        arr = np.asarray(val, dtype=float)
        if arr.ndim == 0:
            arr = np.full(nq, float(arr))
        elif arr.shape != (nq,):
            raise FileFormatError(
                f"{spec.source}: [limits] {key} has {arr.shape[0]} values; the robot has "
                f"{nq} joints (give {nq} values or one uniform number)"
            )
        out[key] = arr
    return out


def torque_array(spec: Any, nq: int) -> np.ndarray | None:
    """``spec.torque`` as ``(nq,)`` N m (``None`` when absent or ``"robot"``)."""
    if spec.torque is None or isinstance(spec.torque, str):
        return None
    arr = np.asarray(spec.torque, dtype=float)
    if arr.ndim == 0:
        return np.full(nq, float(arr))
    if arr.shape != (nq,):
        raise FileFormatError(
            f"{spec.source}: [limits] torque_nm has {arr.shape[0]} values; the robot has "
            f"{nq} joints (give {nq} values or one uniform number)"
        )
    return arr


@dataclass
class WaypointSpec:
    """A parsed waypoint file (SI units).

    Attributes
    ----------
    name, robot: free text from the file (``robot`` may be ``None``).
    kind: ``"joint"`` or ``"cartesian"``.
    joints: ``(N, nq)`` rad (joint kind) or ``None``.
    positions: ``(N, 3)`` m (Cartesian kind) or ``None``.
    rotations: ``(N, 3, 3)`` (Cartesian kind with orientations) or ``None``.
    seed: ``(nq,)`` rad IK seed or ``None``.
    velocity, acceleration, jerk: per joint ``(nq,)`` or uniform scalar (rad/s, rad/s^2,
        rad/s^3); ``acceleration`` and ``jerk`` may be ``None``.
    lower, upper: search box of every segment duration (s); ``upper`` is ``None`` when the
        file does not set it (the planner's default box then grows with the joint distance).
    manual_durations: ``(N-1,)`` s.
    torque: torque limits (N m): per joint ``(nq,)``, a uniform scalar, ``"robot"`` (the
        robot's effort limits) or ``None`` (no torque limit).
    method: ``"auto"``, ``"353"`` or ``"jerk-limited"``.
    source: the file it came from (or ``"<string>"``).
    obstacles: the ``[[obstacles]]`` (:class:`planner.kinematics.collision.Obstacle`, SI).
    clearance: the ``[clearance]`` table (:class:`planner.case.obstacles.ClearanceSpec`), or
        ``None`` when the file has neither obstacles nor that table (no clearance check).
    constraint_specs: hook key -> its configuration, parsed by the constraint hooks of
        :mod:`planner.case.hooks` from the ``[limits]`` keys they own (e.g. ``tcp_speed``).
    """

    kind: str
    velocity: np.ndarray | float
    name: str = ""
    robot: str | None = None
    joints: np.ndarray | None = None
    positions: np.ndarray | None = None
    rotations: np.ndarray | None = None
    seed: np.ndarray | None = None
    acceleration: np.ndarray | float | None = None
    jerk: np.ndarray | float | None = None
    lower: float = 0.1
    upper: float | None = None
    manual_durations: np.ndarray | None = None
    method: str = "auto"
    source: str = "<string>"
    torque: np.ndarray | float | str | None = None
    obstacles: tuple = ()
    clearance: Any = None
    constraint_specs: dict = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        """Number of waypoints N."""
        arr = self.joints if self.joints is not None else self.positions
        return 0 if arr is None else int(arr.shape[0])

    def limit_arrays(self, nq: int) -> dict[str, np.ndarray | None]:
        """The limits as ``(nq,)`` arrays (``None`` when not given); checks per-joint lengths."""
        return limit_arrays(self, nq)

    def torque_array(self, nq: int) -> np.ndarray | None:
        """The numeric torque limits as ``(nq,)`` N m (``None`` when absent or ``"robot"``)."""
        return torque_array(self, nq)


#: Largest waypoint file read (bytes): a 1000 x 64 table is about 1 MB.
MAX_FILE_BYTES = 2_000_000
#: Most joints per waypoint (the DH format allows 64 too).
MAX_JOINTS = 64
#: Largest |joint value| accepted (rad) and |position| (m): anything larger is a unit error.
MAX_ABS_JOINT_RAD = 1.0e3
MAX_ABS_POSITION_M = 1.0e4
#: Accepted range of ``[search] lower_s`` / ``upper_s`` (s): a segment duration from 1 us to
#: 1e6 s (11.6 days; far beyond any real motion, and far from where the polynomial
#: coefficients ~ 1 / T^5 overflow).
MIN_SEGMENT_S = 1.0e-6
#: Waypoints closer than this (rad or m, in every coordinate) are the same point.
SAME_POINT_TOL = 1.0e-12
MAX_SEGMENT_S = 1.0e6


def _fail(src: str, field_name: str, msg: str) -> FileFormatError:
    return FileFormatError(f"{src}: {field_name}: {msg}")


def _first_bool(value: object, where: str = "") -> str | None:
    """The position of the first boolean inside nested lists (``"[2][0]"``), or ``None``."""
    if isinstance(value, bool):
        return where or "the value"
    if isinstance(value, list):
        for i, v in enumerate(value):
            hit = _first_bool(v, f"{where}[{i}]")
            if hit is not None:
                return hit
    return None


def _ragged(value: object) -> str | None:
    """A message locating the first row whose length differs from the first row's."""
    if not (isinstance(value, list) and value and all(isinstance(r, list) for r in value)):
        return None
    n0 = len(value[0])
    for i, r in enumerate(value):
        if len(r) != n0:
            return f"row {i + 1} has {len(r)} values, row 1 has {n0} (every row needs the same)"
        hit = _ragged(r)
        if hit is not None:
            return f"row {i + 1}: {hit}"
    return None


def _array(src: str, name: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
    """A finite float array of the given shape (``None`` = any length > 0)."""
    where = _first_bool(value)
    if where is not None:
        raise _fail(src, name, f"expected numbers, got a boolean at {where}")
    rag = _ragged(value)
    if rag is not None:
        raise _fail(src, name, rag)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise _fail(src, name, f"expected numbers, got {str(value)[:80]}") from exc
    if arr.ndim != len(shape) or any(
        s is not None and a != s for a, s in zip(arr.shape, shape, strict=True)
    ):
        want = " x ".join("n" if s is None else str(s) for s in shape)
        raise _fail(src, name, f"expected an array of shape {want}, got shape {arr.shape}")
    if arr.size == 0:
        raise _fail(src, name, "is empty")
    if not np.all(np.isfinite(arr)):
        raise _fail(src, name, f"must be finite, got {arr.tolist()}")
    return arr


def _limit(src: str, name: str, value: object) -> np.ndarray | float:
    if isinstance(value, bool):
        raise _fail(src, f"[limits] {name}", f"expected a number or a list, got {value!r}")
    if isinstance(value, (int, float)):
        v = float(value)
        if not (math.isfinite(v) and v > 0):
            raise _fail(src, f"[limits] {name}", f"must be a finite number > 0, got {value!r}")
        return v
    arr = _array(src, f"[limits] {name}", value, (None,))
    if np.any(arr <= 0):
        raise _fail(src, f"[limits] {name}", f"every value must be > 0, got {arr.tolist()}")
    return arr


def _torque(src: str, lim: dict) -> np.ndarray | float | str | None:
    """``[limits] torque_nm`` (N m, number or list) or ``torque = "robot"``, or ``None``."""
    if "torque_nm" in lim and "torque" in lim:
        raise _fail(src, "[limits]", "give at most one of torque_nm, torque")
    if "torque" in lim:
        v = lim["torque"]
        if v != TORQUE_FROM_ROBOT:
            raise _fail(
                src,
                "[limits] torque",
                f'expected "{TORQUE_FROM_ROBOT}" (the robot\'s effort limits), got {v!r}; give '
                "numbers as torque_nm",
            )
        return TORQUE_FROM_ROBOT
    if "torque_nm" in lim:
        return _limit(src, "torque_nm", lim["torque_nm"])
    return None


def _check_keys(src: str, table: str, data: dict, allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise _fail(
            src, f"{table} {unknown[0]}", f"unknown key (expected one of {sorted(allowed)})"
        )


def parse_waypoints(data: dict, source: str = "<string>") -> WaypointSpec:
    """Validate a waypoint document (already parsed TOML) and convert it to SI.

    Raises :class:`FileFormatError` naming the first bad field.
    """
    src = source
    if not isinstance(data, dict):
        raise FileFormatError(f"{src}: expected a TOML table at the top level")
    if "moves" in data:
        raise _fail(
            src,
            "[[moves]]",
            "a program of Cartesian moves, planned by `planner plan --waypoints FILE` "
            "(docs/cartesian.md); this reader takes joint-space waypoint tasks",
        )
    _check_keys(src, "top-level", data, _TOP_KEYS)
    for key in ("name", "robot", "method"):
        if key in data and not isinstance(data[key], str):
            raise _fail(src, key, f"expected a string, got {data[key]!r}")
    method = data.get("method", "auto")
    if method not in METHODS:
        raise _fail(src, "method", f"expected one of {', '.join(METHODS)}, got {method!r}")
    wp = data.get("waypoints")
    if not isinstance(wp, dict):
        raise _fail(src, "[waypoints]", "missing table (joints_rad/_deg or positions_m/_mm)")
    _check_keys(src, "[waypoints]", wp, _WP_KEYS)
    joint_keys = [k for k in ("joints_rad", "joints_deg") if k in wp]
    cart_keys = [k for k in ("positions_m", "positions_mm") if k in wp]
    if len(joint_keys) + len(cart_keys) != 1:
        raise _fail(
            src,
            "[waypoints]",
            "give exactly one of joints_rad, joints_deg, positions_m, positions_mm "
            f"(got {joint_keys + cart_keys or 'none'})",
        )
    spec_kw: dict = {
        "source": src,
        "name": data.get("name", ""),
        "robot": data.get("robot"),
        "method": method,
    }
    if joint_keys:
        key = joint_keys[0]
        rows = wp[key]
        if isinstance(rows, list) and any(
            isinstance(r, list) and len(r) > MAX_JOINTS for r in rows
        ):
            longest = max(len(r) for r in rows if isinstance(r, list))
            raise _fail(
                src, f"[waypoints] {key}", f"{longest} joints given; expected 1..{MAX_JOINTS}"
            )
        arr = _array(src, f"[waypoints] {key}", rows, (None, None))
        _check_count(src, f"[waypoints] {key}", arr.shape[0])
        spec_kw["kind"] = "joint"
        spec_kw["joints"] = np.deg2rad(arr) if key.endswith("deg") else arr
        if np.abs(spec_kw["joints"]).max() > MAX_ABS_JOINT_RAD:
            raise _fail(
                src,
                f"[waypoints] {key}",
                f"joints up to {np.abs(arr).max():.3g} {key[7:]}; expected |q| <= "
                f"{MAX_ABS_JOINT_RAD:g} rad (a unit error?)",
            )
        for k in ("rotations", "rpy_rad", "rpy_deg", "seed_rad", "seed_deg"):
            if k in wp:
                raise _fail(src, f"[waypoints] {k}", "only allowed with Cartesian positions")
        _check_moves(src, f"[waypoints] {key}", spec_kw["joints"])
    else:
        key = cart_keys[0]
        arr = _array(src, f"[waypoints] {key}", wp[key], (None, 3))
        _check_count(src, f"[waypoints] {key}", arr.shape[0])
        n_pts = arr.shape[0]
        spec_kw["kind"] = "cartesian"
        spec_kw["positions"] = arr * 1e-3 if key.endswith("mm") else arr
        if np.abs(spec_kw["positions"]).max() > MAX_ABS_POSITION_M:
            raise _fail(
                src,
                f"[waypoints] {key}",
                f"positions up to {np.abs(arr).max():.3g} {key[10:]}; expected |p| <= "
                f"{MAX_ABS_POSITION_M:g} m (a unit error?)",
            )
        rot_keys = [k for k in ("rotations", "rpy_rad", "rpy_deg") if k in wp]
        if len(rot_keys) > 1:
            raise _fail(src, "[waypoints]", f"give at most one orientation key, got {rot_keys}")
        if rot_keys == ["rotations"]:
            R = _array(src, "[waypoints] rotations", wp["rotations"], (n_pts, 3, 3))
            err = np.abs(np.einsum("kij,kil->kjl", R, R) - np.eye(3)).max(axis=(1, 2))
            det = np.linalg.det(R)
            bad = np.nonzero((err > 1e-6) | (np.abs(det - 1.0) > 1e-6))[0]
            if bad.size:
                raise _fail(
                    src,
                    f"[waypoints] rotations[{int(bad[0])}]",
                    "is not a rotation matrix (R^T R = I, det R = 1 to 1e-6)",
                )
            spec_kw["rotations"] = R
        elif rot_keys:
            k = rot_keys[0]
            rpy = _array(src, f"[waypoints] {k}", wp[k], (n_pts, 3))
            spec_kw["rotations"] = rpy_to_matrix(np.deg2rad(rpy) if k.endswith("deg") else rpy)
        rot = spec_kw.get("rotations")
        _check_moves(
            src,
            f"[waypoints] {key}",
            spec_kw["positions"] if rot is None else np.hstack([spec_kw["positions"],
                                                                 rot.reshape(n_pts, 9)]),
        )  # fmt: skip
        seed_keys = [k for k in ("seed_rad", "seed_deg") if k in wp]
        if len(seed_keys) > 1:
            raise _fail(src, "[waypoints]", "give at most one of seed_rad, seed_deg")
        if seed_keys:
            k = seed_keys[0]
            seed = _array(src, f"[waypoints] {k}", wp[k], (None,))
            spec_kw["seed"] = np.deg2rad(seed) if k.endswith("deg") else seed

    lim = data.get("limits")
    if not isinstance(lim, dict):
        raise _fail(src, "[limits]", "missing table (velocity_rad_s or velocity_deg_s required)")
    from planner.case import hooks

    allowed = set(_LIMIT_KEYS) | {"torque_nm", "torque"} | hooks.limit_keys()
    _check_keys(src, "[limits]", lim, allowed)
    for kind in ("velocity", "acceleration", "jerk"):
        keys = [k for k, (what, _) in _LIMIT_KEYS.items() if what == kind and k in lim]
        if len(keys) > 1:
            raise _fail(src, "[limits]", f"give at most one of {keys}")
        if not keys:
            if kind == "velocity":
                raise _fail(src, "[limits] velocity_rad_s", "missing (or velocity_deg_s)")
            continue
        k = keys[0]
        val = _limit(src, k, lim[k])
        spec_kw[kind] = val * _LIMIT_KEYS[k][1]
    spec_kw["torque"] = _torque(src, lim)
    spec_kw["constraint_specs"] = hooks.parse_limits(src, lim)

    search = data.get("search", {})
    if not isinstance(search, dict):
        raise _fail(src, "[search]", "expected a table")
    _check_keys(src, "[search]", search, _SEARCH_KEYS)
    for k in ("lower_s", "upper_s"):
        if k in search:
            v = search[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _fail(src, f"[search] {k}", f"expected a finite number, got {v!r}")
            if not (MIN_SEGMENT_S <= v <= MAX_SEGMENT_S):
                raise _fail(
                    src,
                    f"[search] {k}",
                    f"{v!r} s is outside the accepted range [{MIN_SEGMENT_S:g}, "
                    f"{MAX_SEGMENT_S:g}] s (a segment duration)",
                )
    lower = float(search.get("lower_s", 0.1))
    upper = float(search["upper_s"]) if "upper_s" in search else None
    if not (0 < lower and (upper is None or lower < upper)):
        raise _fail(
            src, "[search] lower_s/upper_s", f"need 0 < lower < upper, got {lower}, {upper}"
        )
    spec_kw["lower"], spec_kw["upper"] = lower, upper
    n_seg = (spec_kw.get("joints") if "joints" in spec_kw else spec_kw["positions"]).shape[0] - 1
    if "manual_durations_s" in search:
        man = _array(src, "[search] manual_durations_s", search["manual_durations_s"], (None,))
        if man.shape[0] != n_seg:
            raise _fail(
                src,
                "[search] manual_durations_s",
                f"has {man.shape[0]} values; {n_seg + 1} waypoints need {n_seg} (one duration "
                "per segment, s)",
            )
        if np.any(man <= 0):
            raise _fail(src, "[search] manual_durations_s", f"must be > 0, got {man.tolist()}")
        if np.any(man > MAX_SEGMENT_S):
            raise _fail(
                src,
                "[search] manual_durations_s",
                f"{float(man.max())!r} s is longer than {MAX_SEGMENT_S:g} s (a segment duration)",
            )
        spec_kw["manual_durations"] = man
    spec_kw.update(_obstacle_tables(data, src))
    return WaypointSpec(**spec_kw)


def _obstacle_tables(data: dict, src: str) -> dict[str, Any]:
    """The ``[[obstacles]]`` and ``[clearance]`` tables (:mod:`planner.case.obstacles`)."""
    if "obstacles" not in data and "clearance" not in data:
        return {}
    from planner.case.obstacles import parse_clearance, parse_obstacles  # coal: on first use

    obstacles = parse_obstacles(data["obstacles"], src) if "obstacles" in data else ()
    return {"obstacles": obstacles, "clearance": parse_clearance(data.get("clearance"), src)}


def _check_count(src: str, name: str, n: int) -> None:
    if n < MIN_WAYPOINTS:
        raise _fail(
            src,
            name,
            f"has {n} row; a motion needs at least {MIN_WAYPOINTS} waypoints (a start and a goal)",
        )
    if n > MAX_WAYPOINTS:
        raise _fail(src, name, f"has {n} rows; expected at most {MAX_WAYPOINTS} waypoints")


def _check_moves(src: str, name: str, rows: np.ndarray) -> None:
    """Refuse a task whose waypoints are all the same point (``rows (N, k)``, SI): there is no
    motion to plan. Some equal consecutive waypoints (a dwell) are fine: the jerk-limited
    family stops there, the polynomial family passes through the point twice."""
    if float(np.ptp(rows, axis=0).max()) <= SAME_POINT_TOL:
        raise _fail(
            src,
            name,
            f"all {rows.shape[0]} waypoints are the same point; a motion needs at least two "
            "different waypoints (equal consecutive waypoints, a dwell, are fine)",
        )


def load_waypoints(path: str | Path) -> WaypointSpec:
    """Read and validate a waypoint TOML file (see the module docstring for the format).

    Files over :data:`MAX_FILE_BYTES` are refused before they are read.
    """
    p = Path(path)
    data = read_toml(p, "waypoint file", MAX_FILE_BYTES)
    return parse_waypoints(data, source=str(p))
