"""Bounding capsules of coal shapes and the closed-form segment distance (vectorised numpy).

The distance between two bounding capsules is a lower bound of the distance between the shapes
they contain (see :mod:`planner.kinematics.collision`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import coal
import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = ["segment_distance"]


def _bounding_capsule(geom: Any) -> tuple[NDArray[np.float64], float]:
    """A segment ``(2, 3)`` inside the shape (its local frame) and a radius whose capsule
    contains the shape; radius ``inf`` when no finite one exists (half-spaces, planes)."""
    z = np.zeros(3)
    if isinstance(geom, coal.Sphere):
        return np.array([z, z]), float(geom.radius)
    if isinstance(geom, (coal.Capsule, coal.Cylinder, coal.Cone)):
        h = float(geom.halfLength)
        return np.array([[0.0, 0.0, -h], [0.0, 0.0, h]]), float(geom.radius)
    if isinstance(geom, coal.Box):
        half = np.asarray(geom.halfSide, dtype=float)
        k = int(np.argmax(half))
        seg = np.zeros((2, 3))
        seg[0, k], seg[1, k] = -half[k], half[k]
        others = np.delete(half, k)
        return seg, float(np.hypot(*others))
    if isinstance(geom, coal.Ellipsoid):
        return np.array([z, z]), float(np.max(np.asarray(geom.radii, dtype=float)))
    pts = None
    if isinstance(geom, coal.BVHModelBase):
        pts = np.asarray(geom.vertices(), dtype=float)
    elif isinstance(geom, coal.ConvexBase):
        pts = np.asarray(geom.points(), dtype=float)
    if pts is not None and pts.size:
        c = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
        return np.array([c, c]), float(np.linalg.norm(pts - c, axis=1).max())
    return np.array([z, z]), math.inf


def _centre_inside(geom: Any) -> bool:
    """True when the bounding capsule's segment lies inside the shape (primitives)."""
    return isinstance(
        geom, (coal.Sphere, coal.Capsule, coal.Cylinder, coal.Cone, coal.Box, coal.Ellipsoid)
    )


def _segdist_soa(
    p0: Sequence[NDArray], p1: Sequence[NDArray], q0: Sequence[NDArray], q1: Sequence[NDArray]
) -> NDArray[np.float64]:
    """:func:`segment_distance` on components: each argument is ``(x, y, z)`` arrays."""
    d1 = [p1[i] - p0[i] for i in range(3)]
    d2 = [q1[i] - q0[i] for i in range(3)]
    r = [p0[i] - q0[i] for i in range(3)]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
    f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
    tiny = 1e-18
    a_s = np.maximum(a, tiny)
    e_ok = e > tiny
    e_s = np.maximum(e, tiny)
    denom = a * e - b * b
    general = denom > 1e-12 * a * e
    s = np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0)
    s = np.where(general, s, 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0.0, np.clip(-c / a_s, 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / a_s, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # the second segment is a point: closest point of the first segment to it
    s = np.where(e_ok, s, np.clip(-c / a_s, 0.0, 1.0))
    t = np.where(e_ok, t, 0.0)
    w = r[0] + d1[0] * s - d2[0] * t
    out = w * w
    for i in (1, 2):
        w = r[i] + d1[i] * s - d2[i] * t
        out += w * w
    return np.sqrt(out)


def segment_distance(
    p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike
) -> NDArray[np.float64]:
    """Distance (m) between segments ``[p0, p1]`` and ``[q0, q1]``, broadcast over ``(..., 3)``.

    The closest points of two segments in closed form: the parameters of the closest points of
    the two lines, clamped to [0, 1] and re-clamped (parallel segments take s = 0 first; a
    segment of length 0 is a point). Returns ``(...)``.
    """
    arrs = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p0, p1, q0, q1)))
    if arrs[0].shape[-1:] != (3,):
        raise InputError(f"segment end points must have shape (..., 3), got {arrs[0].shape}")
    comp = [[np.ascontiguousarray(x[..., i]) for i in range(3)] for x in arrs]
    return _segdist_soa(*comp)
