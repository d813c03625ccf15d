"""Fixed obstacles of a task (:class:`Obstacle`, poses in the robot's base frame), their shapes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = ["SHAPES", "Obstacle"]

#: Obstacle shapes and the sizes they take (m).
SHAPES: dict[str, tuple[str, ...]] = {
    "box": ("x", "y", "z"),  # full edge lengths
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),  # length along the local z axis
    "capsule": ("radius", "length"),  # length of the cylindrical part (between sphere centres)
}


def _pose(pose: ArrayLike, what: str) -> NDArray[np.float64]:
    T = np.array(pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{what}: pose must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    dev = float(np.abs(R.T @ R - np.eye(3)).max())
    if dev > 1e-6 or np.linalg.det(R) < 0 or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-12:
        raise InputError(
            f"{what}: pose is not a rigid transform (|R^T R - I| = {dev:.3g}, last row "
            f"{T[3].tolist()})"
        )
    T.setflags(write=False)
    return T


def _translation_pose(xyz: ArrayLike, rotation: ArrayLike | None = None) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    if rotation is not None:
        T[:3, :3] = np.asarray(rotation, dtype=float)
    return T


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A fixed obstacle in the robot's base frame.

    Attributes:
        name: unique name (used in pair names and messages).
        shape: ``"box"``, ``"sphere"``, ``"cylinder"`` or ``"capsule"``.
        size: sizes (m), as in :data:`SHAPES`: box ``(x, y, z)`` full edge lengths; sphere
            ``(radius,)``; cylinder and capsule ``(radius, length)``, the length along the local
            z axis (for a capsule the cylindrical part, between its two sphere centres).
        pose: ``(4, 4)`` pose of the shape's centre in the robot base frame (m), read-only.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    pose: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InputError(f"obstacle name must be a non-empty string, got {self.name!r}")
        if self.shape not in SHAPES:
            raise InputError(
                f"obstacle {self.name!r}: shape {self.shape!r}; expected one of {list(SHAPES)}"
            )
        want = SHAPES[self.shape]
        try:
            size = tuple(float(s) for s in np.atleast_1d(np.asarray(self.size, dtype=float)))
        except (TypeError, ValueError):
            raise InputError(
                f"obstacle {self.name!r}: size {self.size!r}; expected numbers {want} in m"
            ) from None
        if len(size) != len(want):
            raise InputError(
                f"obstacle {self.name!r}: {self.shape} takes {len(want)} size(s) {want} in m, "
                f"got {list(size)}"
            )
        bad = [(w, s) for w, s in zip(want, size, strict=True) if not (math.isfinite(s) and s > 0)]
        if self.shape == "capsule" and bad == [("length", 0.0)]:
            bad = []  # a capsule of length 0 is a sphere
        if bad:
            w, s = bad[0]
            raise InputError(
                f"obstacle {self.name!r}: {self.shape} {w} = {s!r}; expected a finite size > 0 m"
            )
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pose", _pose(self.pose, f"obstacle {self.name!r}"))

    # ---- constructors ---------------------------------------------------------------------
    @classmethod
    def box(
        cls, name: str, size: Sequence[float], xyz: Sequence[float], rotation: Any = None
    ) -> Obstacle:
        """Box with full edge lengths ``size`` (m) centred at ``xyz`` (m), optional 3x3 rotation."""
        return cls(name, "box", tuple(size), _translation_pose(xyz, rotation))

    @classmethod
    def sphere(cls, name: str, radius: float, xyz: Sequence[float]) -> Obstacle:
        """Sphere of ``radius`` (m) centred at ``xyz`` (m)."""
        return cls(name, "sphere", (radius,), _translation_pose(xyz))

    @classmethod
    def cylinder(
        cls, name: str, radius: float, length: float, xyz: Sequence[float], rotation: Any = None
    ) -> Obstacle:
        """Cylinder (m) along its local z axis, centred at ``xyz``, optional 3x3 rotation."""
        return cls(name, "cylinder", (radius, length), _translation_pose(xyz, rotation))

    @classmethod
    def capsule(
        cls, name: str, radius: float, length: float, xyz: Sequence[float], rotation: Any = None
    ) -> Obstacle:
        """Capsule (m): segment of ``length`` along local z, centred at ``xyz``, and ``radius``."""
        return cls(name, "capsule", (radius, length), _translation_pose(xyz, rotation))

    # ---- derived --------------------------------------------------------------------------
    @property
    def centre(self) -> NDArray[np.float64]:
        """Centre (3,) in the base frame (m)."""
        return self.pose[:3, 3].copy()

    def geometry(self) -> coal.ShapeBase:
        """The coal shape (in its local frame)."""
        s = self.size
        if self.shape == "box":
            return coal.Box(*s)
        if self.shape == "sphere":
            return coal.Sphere(s[0])
        if self.shape == "cylinder":
            return coal.Cylinder(s[0], s[1])
        return coal.Capsule(s[0], s[1])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Obstacle):
            return NotImplemented
        return (self.name, self.shape, self.size) == (other.name, other.shape, other.size) and bool(
            np.array_equal(self.pose, other.pose)
        )

    def __hash__(self) -> int:
        return hash((self.name, self.shape, self.size, self.pose.tobytes()))
