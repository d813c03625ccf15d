"""The obstacle and clearance tables of a task (waypoint) file.

Obstacles are fixed, in the robot's base frame; sizes and positions in m or mm, orientations in
degrees or radians (converted to SI here)::

    [[obstacles]]
    name = "fixture"            # optional (default "obstacle_<k>", k from 1)
    shape = "sphere"            # "box" | "sphere" | "cylinder" | "capsule"
    radius_m = 0.05             # sphere, cylinder, capsule (or radius_mm)
    length_m = 0.2              # cylinder, capsule: along the local z axis (or length_mm); for
                                # a capsule the cylindrical part, between the sphere centres
    size_m = [0.1, 0.2, 0.3]    # box: full edge lengths (or size_mm)
    xyz_m = [0.4, 0.0, 0.3]     # position of the centre (or xyz_mm), required
    rpy_deg = [0.0, 0.0, 0.0]   # optional, or rpy_rad; R = Rz(yaw) Ry(pitch) Rx(roll)

    [clearance]                 # optional
    margin_m = 0.02             # distance every link keeps from every obstacle (or margin_mm)
    self_collision = true       # optional, default true
    allowed_pairs = [["link_1", "link_3"]]   # optional: pairs never checked (link or obstacle
                                             # names)

Every key is checked: an unknown key, a size the shape does not take, a missing or non-positive
size raise :class:`planner.errors.FileFormatError` naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import FileFormatError
from planner.kinematics.collision import SHAPES, CollisionChecker, Obstacle
from planner.kinematics.rotations import rpy_to_matrix

__all__ = ["ClearanceSpec", "parse_clearance", "parse_obstacles"]

#: Most obstacles a task file may list.
MAX_OBSTACLES = 1000
#: Largest |coordinate| and size (m) accepted: anything larger is a unit error.
MAX_LENGTH_M = 1.0e3

_SIZE_KEYS = {
    "radius": ("radius_m", "radius_mm"),
    "length": ("length_m", "length_mm"),
    "size": ("size_m", "size_mm"),
}
_SHAPE_SIZES = {
    "box": ("size",),
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),
    "capsule": ("radius", "length"),
}
_OBSTACLE_KEYS = {"name", "shape", "xyz_m", "xyz_mm", "rpy_deg", "rpy_rad"} | {
    k for keys in _SIZE_KEYS.values() for k in keys
}
_CLEARANCE_KEYS = {"margin_m", "margin_mm", "self_collision", "allowed_pairs"}


@dataclass(frozen=True)
class ClearanceSpec:
    """The ``[clearance]`` table (SI).

    Attributes:
        margin: distance (m) every robot geometry keeps from every obstacle, >= 0.
        self_collision: also check the robot against itself.
        allowed_pairs: pairs of link or obstacle names never checked.
    """

    margin: float = 0.0
    self_collision: bool = True
    allowed_pairs: tuple[tuple[str, str], ...] = ()

    def checker(self, robot: Any, obstacles: Iterable[Obstacle] = ()) -> CollisionChecker:
        """The :class:`CollisionChecker` of this spec for ``robot`` and ``obstacles``."""
        return CollisionChecker(
            robot,
            obstacles,
            margin=self.margin,
            self_collision=self.self_collision,
            allowed_pairs=self.allowed_pairs,
        )


def _fail(where: str, field_name: str, msg: str) -> FileFormatError:
    return FileFormatError(f"{where} {field_name}: {msg}")


def _one_of(where: str, table: dict, keys: tuple[str, ...]) -> str | None:
    given = [k for k in keys if k in table]
    if len(given) > 1:
        raise _fail(where, given[1], f"give only one of {list(keys)}")
    return given[0] if given else None


def _numbers(where: str, key: str, value: object, n: int | None) -> np.ndarray:
    """Finite floats: one number (n None) or a list of n."""
    if n is None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(where, key, f"expected a number, got {value!r}")
        arr = np.array([float(value)])
    else:
        if (
            not isinstance(value, list)
            or len(value) != n
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
        ):
            raise _fail(where, key, f"expected a list of {n} numbers, got {value!r}")
        arr = np.array(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise _fail(where, key, f"must be finite, got {value!r}")
    return arr


def _length(where: str, table: dict, keys: tuple[str, str], n: int | None) -> np.ndarray | None:
    """A length (or n of them) given in m or mm, converted to m (None if absent)."""
    key = _one_of(where, table, keys)
    if key is None:
        return None
    arr = _numbers(where, key, table[key], n)
    if key.endswith("_mm"):
        arr = arr * 1e-3
    if np.abs(arr).max() > MAX_LENGTH_M:
        raise _fail(where, key, f"{table[key]!r} is beyond {MAX_LENGTH_M:g} m (a unit error?)")
    return arr


def parse_obstacles(tables: list[dict], source: str = "<string>") -> tuple[Obstacle, ...]:
    """Validate the ``[[obstacles]]`` tables of a task file and build the obstacles (SI).

    Args:
        tables: the parsed TOML array of tables (a list of dicts).
        source: file name for messages.

    Raises:
        FileFormatError: naming the obstacle (index from 1, and its name) and the field.
    """
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise FileFormatError(
            f"{source}: obstacles: expected an array of tables [[obstacles]], got "
            f"{type(tables).__name__}"
        )
    if len(tables) > MAX_OBSTACLES:
        raise FileFormatError(
            f"{source}: {len(tables)} obstacles; expected at most {MAX_OBSTACLES}"
        )
    out: list[Obstacle] = []
    names: set[str] = set()
    for i, tab in enumerate(tables):
        name = tab.get("name", f"obstacle_{i + 1}")
        where = f"{source}: [[obstacles]] #{i + 1}"
        if not isinstance(name, str) or not name.strip():
            raise _fail(where, "name", f"expected a non-empty string, got {name!r}")
        where = f"{where} ({name})"
        unknown = sorted(set(tab) - _OBSTACLE_KEYS)
        if unknown:
            raise _fail(
                where, unknown[0], f"unknown key (expected one of {sorted(_OBSTACLE_KEYS)})"
            )
        if name in names:
            raise _fail(
                where, "name", f"{name!r} is used by an earlier obstacle; names must be unique"
            )
        names.add(name)
        shape = tab.get("shape")
        if shape not in SHAPES:
            raise _fail(where, "shape", f"{shape!r}; expected one of {list(SHAPES)}")
        takes = _SHAPE_SIZES[shape]
        sizes: dict[str, np.ndarray] = {}
        for what, keys in _SIZE_KEYS.items():
            val = _length(where, tab, keys, 3 if what == "size" else None)
            if val is None:
                if what in takes:
                    raise _fail(
                        where, f"{keys[0]}", f"missing (a {shape} needs {keys[0]} or {keys[1]})"
                    )
                continue
            key = _one_of(where, tab, keys)
            if what not in takes:
                raise _fail(where, str(key), f"a {shape} takes no {what}; it takes {list(takes)}")
            zero_ok = shape == "capsule" and what == "length"
            if np.any(val < 0) or (not zero_ok and np.any(val == 0)):
                raise _fail(
                    where, str(key), f"{tab[key]!r}; expected {'>= 0' if zero_ok else '> 0'}"
                )
            sizes[what] = val
        xyz = _length(where, tab, ("xyz_m", "xyz_mm"), 3)
        if xyz is None:
            raise _fail(where, "xyz_m", "missing (the centre, xyz_m or xyz_mm)")
        rkey = _one_of(where, tab, ("rpy_deg", "rpy_rad"))
        R = np.eye(3)
        if rkey is not None:
            rpy = _numbers(where, rkey, tab[rkey], 3)
            if rkey == "rpy_deg":
                rpy = np.deg2rad(rpy)
            if np.abs(rpy).max() > 100 * math.pi:
                raise _fail(where, rkey, f"{tab[rkey]!r} is beyond 100 pi rad (a unit error?)")
            R = rpy_to_matrix(rpy)
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = R, xyz
        if shape == "box":
            size = tuple(float(v) for v in sizes["size"])
        elif shape == "sphere":
            size = (float(sizes["radius"][0]),)
        else:
            size = (float(sizes["radius"][0]), float(sizes["length"][0]))
        out.append(Obstacle(name, shape, size, pose))
    return tuple(out)


def parse_clearance(table: dict | None, source: str = "<string>") -> ClearanceSpec:
    """Validate the ``[clearance]`` table (``None``: defaults, margin 0, self-collision on).

    Raises:
        FileFormatError: naming the field.
    """
    if table is None:
        return ClearanceSpec()
    where = f"{source}: [clearance]"
    if not isinstance(table, dict):
        raise FileFormatError(f"{where}: expected a table, got {type(table).__name__}")
    unknown = sorted(set(table) - _CLEARANCE_KEYS)
    if unknown:
        raise _fail(where, unknown[0], f"unknown key (expected one of {sorted(_CLEARANCE_KEYS)})")
    margin = _length(where, table, ("margin_m", "margin_mm"), None)
    m = 0.0 if margin is None else float(margin[0])
    if m < 0:
        key = _one_of(where, table, ("margin_m", "margin_mm"))
        raise _fail(where, str(key), f"{table[key]!r}; expected a distance >= 0")
    self_collision = table.get("self_collision", True)
    if not isinstance(self_collision, bool):
        raise _fail(where, "self_collision", f"expected true or false, got {self_collision!r}")
    pairs_raw = table.get("allowed_pairs", [])
    if not isinstance(pairs_raw, list):
        raise _fail(where, "allowed_pairs", f"expected a list of [name, name], got {pairs_raw!r}")
    pairs: list[tuple[str, str]] = []
    for k, item in enumerate(pairs_raw):
        if (
            not isinstance(item, list)
            or len(item) != 2
            or not all(isinstance(x, str) and x for x in item)
        ):
            raise _fail(
                where, f"allowed_pairs[{k}]", f"expected two link or obstacle names, got {item!r}"
            )
        pairs.append((item[0], item[1]))
    return ClearanceSpec(margin=m, self_collision=self_collision, allowed_pairs=tuple(pairs))
