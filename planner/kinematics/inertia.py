"""Rigid-body inertial data: the :class:`Inertial` record, its validation and primitive solids.

An inertial is a mass (kg), a centre of mass ``com`` (m, in the link frame) and the inertia
tensor about the centre of mass (kg m^2, link-frame axes), stored as the six independent
entries ``(ixx, iyy, izz, ixy, ixz, iyz)`` (the URDF convention: the tensor is
``[[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]``).

A physical tensor is positive definite and its principal moments obey the triangle inequality
``I1 + I2 >= I3`` (for every ordering): :func:`validate_inertial` refuses anything else with an
:class:`~planner.errors.InputError` that names the link. Solids (:func:`cylinder`,
:func:`box`) and :func:`combine` build inertials from geometry (used for the ESTIMATED IRB 2600
inertias, see :mod:`planner.kinematics.irb2600_estimate`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

#: Relative tolerance of the positive-definiteness and triangle-inequality checks.
INERTIA_RTOL = 1e-9
#: Largest mass accepted (kg): no link of a serial arm weighs 100 t.
MAX_MASS_KG = 1.0e5
#: Largest |com| coordinate accepted (m).
MAX_COM_M = 1.0e2
#: Names of the six tensor entries, in storage order.
INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


@dataclass(frozen=True)
class Inertial:
    """Mass, centre of mass and inertia tensor of one rigid body.

    Attributes:
        mass: kg (> 0; a payload given as a point mass may have a zero tensor).
        com: centre of mass (m) in the link frame, ``(3,)`` tuple.
        inertia: ``(ixx, iyy, izz, ixy, ixz, iyz)`` (kg m^2) about the centre of mass, in the
            link frame's axes.
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The symmetric inertia tensor about the centre of mass (kg m^2), ``(3, 3)``."""
        return tensor(self.inertia)

    @classmethod
    def from_matrix(cls, mass: float, com: ArrayLike, inertia: ArrayLike) -> Inertial:
        """Build from a mass (kg), a ``(3,)`` com (m) and a ``(3, 3)`` tensor (kg m^2)."""
        I = np.asarray(inertia, dtype=float)
        c = np.asarray(com, dtype=float)
        if I.shape != (3, 3) or c.shape != (3,):
            raise InputError(
                f"an inertial needs a (3,) com and a (3, 3) tensor, got {c.shape} and {I.shape}"
            )
        I = 0.5 * (I + I.T)
        six = (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
        return cls(float(mass), tuple(float(v) for v in c), tuple(float(v) for v in six))  # type: ignore[arg-type]

    def rounded(self, digits: int = 6) -> Inertial:
        """The same inertial with every number rounded to ``digits`` significant digits."""

        def r(x: float) -> float:
            return 0.0 if abs(x) < 1e-12 else float(f"{x:.{digits}g}")

        return Inertial(
            r(self.mass),
            tuple(r(v) for v in self.com),  # type: ignore[arg-type]
            tuple(r(v) for v in self.inertia),  # type: ignore[arg-type]
        )


def tensor(six: Sequence[float]) -> NDArray[np.float64]:
    """``(ixx, iyy, izz, ixy, ixz, iyz)`` -> the symmetric ``(3, 3)`` tensor (kg m^2)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in six)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def validate_inertial(
    mass: float,
    com: Sequence[float],
    inertia: Sequence[float],
    label: str,
    allow_point_mass: bool = False,
) -> Inertial:
    """Check an inertial and return it as an :class:`Inertial`.

    Args:
        mass: kg, finite and > 0.
        com: ``(3,)`` centre of mass (m), finite, each ``|c| <= MAX_COM_M``.
        inertia: ``(ixx, iyy, izz, ixy, ixz, iyz)`` (kg m^2) about the centre of mass.
        label: what the inertial belongs to (``"link 'link_2'"``), put in every message.
        allow_point_mass: accept a positive semi-definite tensor (all zeros = a point mass),
            e.g. for a payload.

    Raises:
        InputError: non-finite values, mass <= 0 or too large, a tensor that is not positive
            definite (semi-definite with ``allow_point_mass``), or principal moments that break
            the triangle inequality; the message names ``label`` and the values.
    """
    vals = [mass, *com, *inertia]
    if len(com) != 3 or len(inertia) != 6:
        raise InputError(
            f"{label}: an inertial needs 3 com values and 6 tensor values {INERTIA_KEYS}, got "
            f"{len(com)} and {len(inertia)}"
        )
    if not all(isinstance(v, (int, float, np.floating)) and math.isfinite(v) for v in vals):
        raise InputError(f"{label}: inertial values must be finite numbers, got {vals}")
    if not 0.0 < mass <= MAX_MASS_KG:
        raise InputError(f"{label}: mass = {mass!r} kg; expected 0 < mass <= {MAX_MASS_KG:g} kg")
    if max(abs(float(c)) for c in com) > MAX_COM_M:
        raise InputError(f"{label}: com = {list(com)} m; expected |com| <= {MAX_COM_M:g} m")
    I = tensor(inertia)
    ev = np.linalg.eigvalsh(I)  # ascending
    scale = max(float(np.max(np.abs(ev))), 1e-300)
    if allow_point_mass:
        if ev[0] < -INERTIA_RTOL * scale:
            raise InputError(
                f"{label}: inertia tensor {list(inertia)} (kg m^2) is not positive semi-definite "
                f"(principal moments {np.round(ev, 9).tolist()})"
            )
    elif not ev[0] > INERTIA_RTOL * scale:
        raise InputError(
            f"{label}: inertia tensor {list(inertia)} (kg m^2) is not positive definite "
            f"(principal moments {np.round(ev, 9).tolist()}); expected all > 0"
        )
    if ev[0] + ev[1] < ev[2] - INERTIA_RTOL * scale:
        raise InputError(
            f"{label}: principal moments {np.round(ev, 9).tolist()} (kg m^2) break the triangle "
            f"inequality I1 + I2 >= I3 ({ev[0] + ev[1]:.6g} < {ev[2]:.6g}); no rigid body has them"
        )
    return Inertial(
        float(mass),
        tuple(float(c) for c in com),  # type: ignore[arg-type]
        tuple(float(v) for v in inertia),  # type: ignore[arg-type]
    )


# ------------------------------------------------------------------ primitive solids
def cylinder(mass: float, radius: float, length: float) -> NDArray[np.float64]:
    """Tensor (kg m^2) of a solid cylinder about its centre, axis along z: ``(3, 3)``.

    ``Ixx = Iyy = m (3 r^2 + L^2) / 12``, ``Izz = m r^2 / 2``.
    """
    ixx = mass * (3.0 * radius**2 + length**2) / 12.0
    return np.diag([ixx, ixx, 0.5 * mass * radius**2])


def box(mass: float, size: Sequence[float]) -> NDArray[np.float64]:
    """Tensor (kg m^2) of a solid box of edge lengths ``size`` (m) about its centre: ``(3, 3)``."""
    x, y, z = (float(s) for s in size)
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def axis_frame(direction: ArrayLike) -> NDArray[np.float64]:
    """A deterministic rotation ``(3, 3)`` whose third column is the unit ``direction``."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def combine(parts: Iterable[tuple[float, ArrayLike, ArrayLike]]) -> Inertial:
    """Total inertial of rigidly joined parts (parallel-axis theorem).

    Args:
        parts: ``(mass kg, centre (3,) m, tensor (3, 3) kg m^2 about the part's centre)``, all
            in the same frame.

    Returns:
        The :class:`Inertial` of the union about its centre of mass.
    """
    items = [(float(m), np.asarray(c, float), np.asarray(I, float)) for m, c, I in parts]
    if not items:
        raise InputError("combine() needs at least one part")
    mass = sum(m for m, _, _ in items)
    if not mass > 0:
        raise InputError(f"combine(): total mass {mass} kg; expected > 0")
    com = sum(m * c for m, c, _ in items) / mass
    total = np.zeros((3, 3))
    for m, c, I in items:
        d = c - com
        total += I + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return Inertial.from_matrix(mass, com, total)


__all__ = [
    "INERTIA_KEYS",
    "Inertial",
    "axis_frame",
    "box",
    "combine",
    "cylinder",
    "tensor",
    "validate_inertial",
]
