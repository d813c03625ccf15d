"""A trajectory slowed down uniformly: ``q_k(t) = q(t / k)`` for a factor ``k > 0``.

Any trajectory of either family (the contract of docs/round2-contracts.md: ``duration``,
``knots``, ``evaluate(t, order)``, ``sample(dt)``, ``peaks()``) can be slowed down without
rebuilding it: positions are unchanged along the path, velocities scale by ``1/k``,
accelerations by ``1/k^2``, jerks by ``1/k^3``. So a slowed trajectory (``k >= 1``) stays within
every kinematic limit the original kept, and its exact peaks are the original's, scaled. The
planner uses it to slow a jerk-limited plan down onto torque limits (docs/dynamics.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError
from planner.trajectory.peaks import Peaks
from planner.trajectory.samples import Samples

__all__ = ["TimeScaledTrajectory"]

_Arr = NDArray[np.float64]


def _scale_peaks(pk: Peaks, k: float) -> Peaks:
    def s(a: Any, p: int) -> Any:
        return None if a is None else np.asarray(a, dtype=float) / k**p

    return Peaks(pk.q_min, pk.q_max, s(pk.qd, 1), s(pk.qdd, 2), s(pk.qddd, 3))


class TimeScaledTrajectory:
    """``base`` slowed down uniformly by ``scale`` (``t -> scale t``).

    Parameters
    ----------
    base: a trajectory (``duration``, ``knots``, ``evaluate``, ``sample``, ``peaks``).
    scale: the factor ``k`` (finite, > 0; ``k > 1`` slows down). A
        :class:`TimeScaledTrajectory` base is unwrapped (the factors multiply).
    """

    def __init__(self, base: Any, scale: float) -> None:
        k = float(scale)
        if not (math.isfinite(k) and k > 0):
            raise InputError(f"scale must be a finite factor > 0, got {scale!r}")
        if isinstance(base, TimeScaledTrajectory):
            k *= base.scale
            base = base.base
        self.base = base
        self.scale = k

    @property
    def waypoints(self) -> _Arr:
        """``(N, n)`` waypoints (rad)."""
        return np.asarray(self.base.waypoints, dtype=float)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.base.n_joints)

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints."""
        return int(self.base.n_waypoints)

    @property
    def duration(self) -> float:
        """Total time (s)."""
        return self.scale * float(self.base.duration)

    @property
    def knots(self) -> _Arr:
        """``(N,)`` knot times (s)."""
        return self.scale * np.asarray(self.base.knots, dtype=float)

    @property
    def segment_durations(self) -> _Arr:
        """``(N-1,)`` segment durations (s)."""
        return np.diff(self.knots)

    def evaluate(self, t: ArrayLike, order: int = 0) -> _Arr:
        """``(T, n)`` values of derivative ``order`` (0..3) at times ``t`` (s)."""
        if order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        tt = np.asarray(t, dtype=float) / self.scale
        return np.asarray(self.base.evaluate(tt, order), dtype=float) / self.scale**order

    def sample(self, dt: float = 0.01) -> Samples:
        """Samples with a step <= ``dt`` (s), knots included (the base sampled at ``dt / k``)."""
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite step > 0 s, got {dt!r}")
        t, q, qd, qdd, qddd = self.base.sample(dt / self.scale)
        k = self.scale
        return Samples(k * t, q, qd / k, qdd / k**2, qddd / k**3)

    def peaks(self) -> Peaks:
        """Exact peaks: the base's, scaled (``(n,)`` arrays)."""
        return _scale_peaks(self.base.peaks(), self.scale)

    def segment_peaks(self) -> Peaks:
        """Exact peaks per segment ``(N-1, n)`` (when the base has them)."""
        return _scale_peaks(self.base.segment_peaks(), self.scale)

    def __repr__(self) -> str:
        return f"TimeScaledTrajectory({self.base!r}, scale={self.scale:.9g})"
