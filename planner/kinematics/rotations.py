"""Rotations from the angles task files give (SI: rad).

:func:`rpy_to_matrix` is shared by the task format (:mod:`planner.case.waypoints`), the obstacles
(:mod:`planner.case.obstacles`) and the Cartesian moves (:mod:`planner.cartesian.moves`); it lives
here, below all of them, so that none imports another for it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rpy_to_matrix"]


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrices from roll-pitch-yaw (rad), ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    ``rpy``: ``(..., 3)``; returns ``(..., 3, 3)``.
    """
    rpy = np.asarray(rpy, dtype=float)
    r, p, y = rpy[..., 0], rpy[..., 1], rpy[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R
