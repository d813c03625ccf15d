"""Denavit-Hartenberg tables: the TOML file format, validation, and a plain numpy FK.

A DH file describes a serial chain of revolute joints (see ``docs/kinematics.md``)::

    name = "irb2600"
    convention = "modified"      # "modified" (Craig) or "standard" (classic DH)
    length_unit = "mm"           # "m" or "mm"
    angle_unit = "deg"           # "deg" or "rad"
    base_link = "base_link"
    tool_frame = "tool0"

    [[joints]]                   # one table per joint, base to tool
    name = "joint_1"
    alpha = 0.0                  # modified: alpha_{i-1}; standard: alpha_i
    a = 0.0                      # modified: a_{i-1};     standard: a_i
    d = 445.0                    # d_i
    theta_offset = 0.0           # added to the joint value: theta_i = q_i + theta_offset
    lower = -180.0               # joint range (angle_unit)
    upper = 180.0
    velocity = 175.0             # angle_unit per second
    acceleration = 700.0         # optional, angle_unit per second^2
    jerk = 7000.0                # optional, angle_unit per second^3
    effort = 1500.0              # optional, N m (always SI): the joint's torque limit
    [joints.inertial]            # optional: the link this joint moves (URDF link_i)
    mass = 40.0                  # kg
    com = [350.0, 0.0, 0.0]      # centre of mass in the link frame (length_unit)
    inertia = { ixx = 0.2, iyy = 2.0, izz = 2.0, ixy = 0.0, ixz = 0.0, iyz = 0.0 }  # kg m^2

    [base_inertial]              # optional: the fixed base link (counts in the total mass)
    mass = 60.0
    com = [0.0, 0.0, 200.0]
    inertia = { ixx = 1.0, iyy = 1.0, izz = 1.0 }   # off-diagonal entries default to 0

    [payload]                    # optional: the rated payload, in the tool frame; not in the
    mass = 12.0                  # URDF (Robot.load(name, payload_kg=...) adds it)
    com = [0.0, 0.0, 100.0]
    inertia = { ixx = 0.01, iyy = 0.01, izz = 0.01 }  # optional here (default: a point mass)

Link transforms (``theta = q + theta_offset``):

* modified: ``A_i = Rot_x(alpha_{i-1}) Trans_x(a_{i-1}) Rot_z(theta_i) Trans_z(d_i)``
* standard: ``A_i = Rot_z(theta_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)``

The tool pose is ``A_1 A_2 ... A_n`` (DH frame n in DH frame 0). Everything is converted to SI
(m, rad, s) when the file is read. Inertial data are optional but all-or-none over the joints
(like acceleration, jerk and effort); the link frame of ``link_i`` is the frame of joint i in the
generated URDF (modified DH: DH frame i). Inertia tensors are always in kg m^2 about the centre
of mass, whatever ``length_unit`` says; masses in kg.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import read_text_capped
from planner.errors import FileFormatError, InputError
from planner.kinematics.inertia import INERTIA_KEYS, Inertial, validate_inertial

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

#: Largest number of joints a DH file may have.
MAX_JOINTS = 64
#: Largest DH file accepted (bytes); anything bigger is refused before parsing.
MAX_FILE_BYTES = 1_000_000
#: Largest |length| accepted (m) for a, d: no revolute arm has a 100 m link, and a table in mm
#: that says ``length_unit = "m"`` (a 445 m column) is caught.
MAX_LENGTH_M = 1.0e2
#: Largest |angle| accepted (rad) for alpha and theta_offset.
MAX_DH_ANGLE_RAD = 2.0 * math.pi + 1e-9
#: Largest |joint limit| accepted (rad).
MAX_LIMIT_RAD = 10.0 * math.pi
#: Largest velocity / acceleration / jerk accepted (rad/s, rad/s^2, rad/s^3).
MAX_RATE = {"velocity": 1.0e4, "acceleration": 1.0e6, "jerk": 1.0e9}

CONVENTIONS = ("modified", "standard")
#: unit -> how many of it make one SI unit (values are divided by it: 700 mm -> 0.7 m exactly)
LENGTH_UNITS = {"m": 1.0, "mm": 1.0e3}
ANGLE_UNITS = {"rad": 1.0, "deg": 180.0 / math.pi}

_TOP_REQUIRED = ("name", "convention", "length_unit", "angle_unit", "base_link", "tool_frame")
_TOP_OPTIONAL = ("description",)
_TOP_TABLES = ("base_inertial", "payload")
_JOINT_REQUIRED = ("name", "alpha", "a", "d", "theta_offset", "lower", "upper", "velocity")
_JOINT_OPTIONAL = ("acceleration", "jerk", "effort", "inertial")
_INERTIAL_FIELDS = ("mass", "com", "inertia")
#: Largest joint torque limit accepted (N m).
MAX_EFFORT_NM = 1.0e6


@dataclass(frozen=True)
class DHJoint:
    """One revolute joint of a DH table, in SI units.

    For the modified convention ``alpha`` and ``a`` are alpha_{i-1} and a_{i-1} (rad, m); for the
    standard convention alpha_i and a_i. ``d`` (m) is d_i, ``theta_offset`` (rad) is added to the
    joint value. ``lower``/``upper`` (rad), ``velocity`` (rad/s), optional ``acceleration``
    (rad/s^2) and ``jerk`` (rad/s^3). Optional ``effort`` (N m, the torque limit) and
    ``inertial`` (the link the joint moves, ``link_i`` of the generated URDF).
    """

    name: str
    alpha: float
    a: float
    d: float
    theta_offset: float
    lower: float
    upper: float
    velocity: float
    acceleration: float | None = None
    jerk: float | None = None
    effort: float | None = None
    inertial: Inertial | None = None


@dataclass(frozen=True)
class DHTable:
    """A validated DH table (SI units inside).

    Attributes:
        name: robot name.
        convention: ``"modified"`` or ``"standard"``.
        base_link: name of the base link (DH frame 0).
        tool_frame: name of the tool frame (DH frame n).
        joints: the joints, base to tool.
        source: the file it was read from, if any.
        description: optional free text.
        base_inertial: inertial of the fixed base link (kg, m, kg m^2), if given.
        payload: the rated payload in the tool frame (not part of the URDF), if given.
    """

    name: str
    convention: str
    base_link: str
    tool_frame: str
    joints: tuple[DHJoint, ...]
    source: Path | None = None
    description: str = ""
    base_inertial: Inertial | None = None
    payload: Inertial | None = None
    _rows: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.convention not in CONVENTIONS:
            raise InputError(
                f"DH convention {self.convention!r} is not one of {', '.join(CONVENTIONS)}"
            )
        if not 1 <= len(self.joints) <= MAX_JOINTS:
            raise InputError(f"a DH table needs 1..{MAX_JOINTS} joints, got {len(self.joints)}")
        rows = np.array([[j.alpha, j.a, j.d, j.theta_offset] for j in self.joints], dtype=float)
        object.__setattr__(self, "_rows", rows)

    # ---------------------------------------------------------------- properties
    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        """Joint names, base to tool."""
        return [j.name for j in self.joints]

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad), shape ``(n,)``."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad), shape ``(n,)``."""
        return np.array([j.upper for j in self.joints])

    @property
    def velocity(self) -> np.ndarray:
        """Velocity limits (rad/s), shape ``(n,)``."""
        return np.array([j.velocity for j in self.joints])

    @property
    def acceleration(self) -> np.ndarray | None:
        """Acceleration limits (rad/s^2), shape ``(n,)``, or ``None`` when the file has none."""
        if self.joints[0].acceleration is None:
            return None
        return np.array([j.acceleration for j in self.joints], dtype=float)

    @property
    def jerk(self) -> np.ndarray | None:
        """Jerk limits (rad/s^3), shape ``(n,)``, or ``None`` when the file has none."""
        if self.joints[0].jerk is None:
            return None
        return np.array([j.jerk for j in self.joints], dtype=float)

    @property
    def effort(self) -> np.ndarray | None:
        """Joint torque limits (N m), shape ``(n,)``, or ``None`` when the file has none."""
        if self.joints[0].effort is None:
            return None
        return np.array([j.effort for j in self.joints], dtype=float)

    @property
    def has_inertias(self) -> bool:
        """True when every moving link has inertial data."""
        return all(j.inertial is not None for j in self.joints)

    @property
    def total_mass(self) -> float | None:
        """Mass of the base and all moving links (kg), without payload; ``None`` without data."""
        if not self.has_inertias:
            return None
        base = self.base_inertial.mass if self.base_inertial is not None else 0.0
        return base + sum(j.inertial.mass for j in self.joints)  # type: ignore[union-attr]

    # ---------------------------------------------------------------- kinematics
    def link_transforms(self, q: np.ndarray) -> np.ndarray:
        """Per-joint transforms ``A_i(q_i)``.

        Args:
            q: joint values (rad), shape ``(..., n)``.

        Returns:
            Array of shape ``(..., n, 4, 4)``.
        """
        q = _check_q(q, self.n)
        alpha, a, d, off = self._rows.T
        th = q + off
        ct, st = np.cos(th), np.sin(th)
        ca = np.broadcast_to(np.cos(alpha), th.shape)
        sa = np.broadcast_to(np.sin(alpha), th.shape)
        a = np.broadcast_to(a, th.shape)
        d = np.broadcast_to(d, th.shape)
        zero = np.zeros_like(th)
        one = np.ones_like(th)
        if self.convention == "modified":
            rows = [
                [ct, -st, zero, a],
                [st * ca, ct * ca, -sa, -sa * d],
                [st * sa, ct * sa, ca, ca * d],
                [zero, zero, zero, one],
            ]
        else:
            rows = [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [zero, sa, ca, d],
                [zero, zero, zero, one],
            ]
        return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool pose (DH frame n in DH frame 0) by the plain matrix product.

        Args:
            q: joint values (rad), shape ``(..., n)``.

        Returns:
            Homogeneous transforms (m), shape ``(..., 4, 4)``.
        """
        A = self.link_transforms(q)
        T = A[..., 0, :, :]
        for i in range(1, self.n):
            T = T @ A[..., i, :, :]
        return T


def _check_q(q: Any, n: int) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != n:
        raise InputError(f"q must have {n} joint values in its last axis, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError("q contains NaN or infinite values")
    return q


# -------------------------------------------------------------------- file reading
def load_dh(path: str | os.PathLike[str]) -> DHTable:
    """Read and validate a DH table file (TOML); values are returned in SI units.

    Raises:
        FileFormatError: the file is not valid TOML or a field is missing, of the wrong type,
            not finite, out of range, or in an unknown unit. The message names the field, the
            joint and the value.
        OSError: the file cannot be read.
    """
    p = Path(path)
    text = read_text_capped(p, MAX_FILE_BYTES, "DH file", "TOML")
    return parse_dh(text, source=p)


def parse_dh(text: str, source: str | os.PathLike[str] | None = None) -> DHTable:
    """Parse and validate DH TOML text (see :func:`load_dh`)."""
    where = f"{source}: " if source is not None else ""
    if len(text) > MAX_FILE_BYTES:
        raise FileFormatError(f"{where}DH text is {len(text)} characters, more than allowed")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FileFormatError(f"{where}not valid TOML: {exc}") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise FileFormatError(f"{where}not valid TOML: {str(exc).split(';')[0]}") from None
    except RecursionError:  # thousands of nested inline tables
        raise FileFormatError(f"{where}not valid TOML: nested too deeply") from None

    unknown = sorted(
        set(doc) - set(_TOP_REQUIRED) - set(_TOP_OPTIONAL) - set(_TOP_TABLES) - {"joints"}
    )
    if unknown:
        raise FileFormatError(
            f"{where}unknown top-level field(s) {unknown}; expected "
            f"{list(_TOP_REQUIRED) + list(_TOP_OPTIONAL) + list(_TOP_TABLES) + ['joints']}"
        )
    for key in _TOP_REQUIRED:
        if key not in doc:
            raise FileFormatError(f"{where}missing top-level field {key!r}")
        if not isinstance(doc[key], str) or not doc[key].strip():
            raise FileFormatError(
                f"{where}field {key!r} must be a non-empty string, got {doc[key]!r}"
            )
    convention = doc["convention"]
    if convention not in CONVENTIONS:
        raise FileFormatError(
            f"{where}convention = {convention!r} is not one of {list(CONVENTIONS)}"
        )
    lu = doc["length_unit"]
    if lu not in LENGTH_UNITS:
        raise FileFormatError(f"{where}length_unit = {lu!r} is not one of {list(LENGTH_UNITS)}")
    au = doc["angle_unit"]
    if au not in ANGLE_UNITS:
        raise FileFormatError(f"{where}angle_unit = {au!r} is not one of {list(ANGLE_UNITS)}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise FileFormatError(f"{where}description must be a string, got {description!r}")

    joints_raw = doc.get("joints")
    if joints_raw is None:
        raise FileFormatError(f"{where}missing [[joints]] tables")
    if not isinstance(joints_raw, list) or not all(isinstance(j, dict) for j in joints_raw):
        raise FileFormatError(f"{where}'joints' must be an array of tables ([[joints]])")
    if not 1 <= len(joints_raw) <= MAX_JOINTS:
        raise FileFormatError(f"{where}{len(joints_raw)} joints given; expected 1..{MAX_JOINTS}")

    joints: list[DHJoint] = []
    names: set[str] = set()
    for idx, jr in enumerate(joints_raw, start=1):
        label = f"joint {idx}"
        if isinstance(jr.get("name"), str):
            label = f"joint {idx} ({jr['name']!r})"
        unknown = sorted(set(jr) - set(_JOINT_REQUIRED) - set(_JOINT_OPTIONAL))
        if unknown:
            raise FileFormatError(
                f"{where}{label}: unknown field(s) {unknown}; expected "
                f"{list(_JOINT_REQUIRED) + list(_JOINT_OPTIONAL)}"
            )
        for key in _JOINT_REQUIRED:
            if key not in jr:
                raise FileFormatError(f"{where}{label}: missing field {key!r}")
        name = jr["name"]
        if not isinstance(name, str) or not name.strip() or any(c.isspace() for c in name):
            raise FileFormatError(
                f"{where}{label}: name must be a non-empty string without spaces, got {name!r}"
            )
        if name in names:
            raise FileFormatError(f"{where}{label}: duplicate joint name {name!r}")
        names.add(name)

        def num(key: str, kind: str, bound: float, label: str = label, jr: dict = jr) -> float:
            scale = lu if kind == "length" else au
            v = jr[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise FileFormatError(f"{where}{label}: {key} must be a number, got {v!r}")
            x = float(v)
            if not math.isfinite(x):
                raise FileFormatError(f"{where}{label}: {key} = {v!r} is not finite")
            x = math.radians(x) if scale == "deg" else (x / 1000.0 if scale == "mm" else x)
            if abs(x) > bound:
                unit = lu if kind == "length" else au
                lim = bound * (1000.0 if unit == "mm" else 180.0 / math.pi if unit == "deg" else 1)
                hint = "length_unit" if kind == "length" else "angle_unit"
                raise FileFormatError(
                    f"{where}{label}: {key} = {v!r} is out of range (|{key}| <= {lim:g} {unit}; "
                    f"is {hint} = {unit!r} right?)"
                )
            return x

        alpha = num("alpha", "angle", MAX_DH_ANGLE_RAD)
        a = num("a", "length", MAX_LENGTH_M)
        d = num("d", "length", MAX_LENGTH_M)
        off = num("theta_offset", "angle", MAX_DH_ANGLE_RAD)
        lower = num("lower", "angle", MAX_LIMIT_RAD)
        upper = num("upper", "angle", MAX_LIMIT_RAD)
        if not lower < upper:
            raise FileFormatError(
                f"{where}{label}: lower = {jr['lower']!r} must be smaller than upper = "
                f"{jr['upper']!r}"
            )
        rates: dict[str, float | None] = {}
        for key in ("velocity", "acceleration", "jerk"):
            if key not in jr:
                rates[key] = None
                continue
            x = num(key, "angle", MAX_RATE[key])
            if x <= 0.0:
                raise FileFormatError(f"{where}{label}: {key} = {jr[key]!r} must be > 0")
            rates[key] = x
        effort = None
        if "effort" in jr:
            v = jr["effort"]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise FileFormatError(f"{where}{label}: effort must be a number, got {v!r}")
            if not (math.isfinite(float(v)) and 0.0 < float(v) <= MAX_EFFORT_NM):
                raise FileFormatError(
                    f"{where}{label}: effort = {v!r} N m; expected 0 < effort <= {MAX_EFFORT_NM:g}"
                )
            effort = float(v)
        inertial = None
        if "inertial" in jr:
            inertial = _parse_inertial(
                jr["inertial"], f"{where}{label} (link_{idx})", lu, point_mass=False
            )
        joints.append(
            DHJoint(
                name,
                alpha,
                a,
                d,
                off,
                lower,
                upper,
                rates["velocity"],  # type: ignore[arg-type]
                rates["acceleration"],
                rates["jerk"],
                effort,
                inertial,
            )
        )

    for key in _JOINT_OPTIONAL:
        given = [getattr(j, key) is not None for j in joints]
        if any(given) and not all(given):
            missing = [j.name for j, g in zip(joints, given, strict=True) if not g]
            raise FileFormatError(
                f"{where}{key} is given for some joints but missing for {missing}; give it for "
                "every joint or for none"
            )

    names_all = set(names) | {doc["base_link"], doc["tool_frame"]}
    if doc["base_link"] == doc["tool_frame"] or len(names_all) != len(names) + 2:
        raise FileFormatError(
            f"{where}base_link {doc['base_link']!r} and tool_frame {doc['tool_frame']!r} must "
            "differ from each other and from the joint names"
        )
    base_inertial = payload = None
    if "base_inertial" in doc:
        base_inertial = _parse_inertial(
            doc["base_inertial"], f"{where}[base_inertial] (link {doc['base_link']!r})", lu, False
        )
    if "payload" in doc:
        payload = _parse_inertial(doc["payload"], f"{where}[payload]", lu, point_mass=True)
    return DHTable(
        name=doc["name"],
        convention=convention,
        base_link=doc["base_link"],
        tool_frame=doc["tool_frame"],
        joints=tuple(joints),
        source=Path(source) if source is not None else None,
        description=description,
        base_inertial=base_inertial,
        payload=payload,
    )


def _parse_inertial(raw: Any, label: str, length_unit: str, point_mass: bool) -> Inertial:
    """Read an inertial table ``{mass, com, inertia = {ixx, ...}}`` (com in ``length_unit``).

    ``point_mass``: ``inertia`` may be omitted (zero tensor) and may be semi-definite.
    """
    if not isinstance(raw, dict):
        raise FileFormatError(f"{label}: inertial must be a table {{mass, com, inertia}}")
    unknown = sorted(set(raw) - set(_INERTIAL_FIELDS))
    if unknown:
        raise FileFormatError(
            f"{label}: unknown inertial field(s) {unknown}; expected {list(_INERTIAL_FIELDS)}"
        )
    required = ("mass", "com") if point_mass else _INERTIAL_FIELDS
    for key in required:
        if key not in raw:
            raise FileFormatError(f"{label}: missing inertial field {key!r}")
    mass = raw["mass"]
    if isinstance(mass, bool) or not isinstance(mass, (int, float)):
        raise FileFormatError(f"{label}: mass must be a number (kg), got {mass!r}")
    com = raw["com"]
    if (
        not isinstance(com, list)
        or len(com) != 3
        or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in com)
    ):
        raise FileFormatError(f"{label}: com must be 3 numbers ({length_unit}), got {com!r}")
    inertia = raw.get("inertia", {})
    if not isinstance(inertia, dict):
        raise FileFormatError(
            f"{label}: inertia must be a table {{ixx, iyy, izz, ixy, ixz, iyz}} (kg m^2), got "
            f"{inertia!r}"
        )
    bad = sorted(set(inertia) - set(INERTIA_KEYS))
    if bad:
        raise FileFormatError(
            f"{label}: unknown inertia entries {bad}; expected {list(INERTIA_KEYS)}"
        )
    for key in ("ixx", "iyy", "izz"):
        if key not in inertia and not point_mass:
            raise FileFormatError(f"{label}: inertia misses {key!r} (kg m^2)")
    six = []
    for key in INERTIA_KEYS:
        v = inertia.get(key, 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise FileFormatError(f"{label}: inertia {key} must be a number (kg m^2), got {v!r}")
        six.append(float(v))
    scale = LENGTH_UNITS[length_unit]
    try:
        return validate_inertial(
            float(mass), [float(c) / scale for c in com], six, label, allow_point_mass=point_mass
        )
    except FileFormatError:
        raise
    except InputError as exc:
        raise FileFormatError(str(exc)) from None


__all__ = ["DHJoint", "DHTable", "Inertial", "load_dh", "parse_dh", "CONVENTIONS"]
