"""Joint range limit: ``lower_j <= q_j(t) <= upper_j`` (rad or m), checked on exact peaks.

A uniform time scaling does not move the path, so it cannot repair a range violation.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints.base import Constraint, as_joint_array
from planner.errors import InputError

__all__ = ["PositionLimit"]


class PositionLimit(Constraint):
    """Joint ranges ``lower``, ``upper`` (``(n,)``, ``-inf`` / ``inf`` allowed per joint).

    The relative violation divides the excess by the range width (by 1 rad where the range is
    open).
    """

    kind: ClassVar[str] = "position"
    unit: ClassVar[str] = "rad"
    time_scalable: ClassVar[bool] = False
    needs: ClassVar[frozenset[str]] = frozenset({"q"})

    def __init__(self, lower: ArrayLike, upper: ArrayLike, n: int | None = None) -> None:
        self.lower = as_joint_array(lower, n, "lower", positive=False)
        self.upper = as_joint_array(upper, self.lower.shape[0], "upper", positive=False)
        if np.any(self.lower > self.upper):
            j = int(np.argmax(self.lower > self.upper))
            raise InputError(
                f"lower must be <= upper, got lower={self.lower[j]!r} > upper={self.upper[j]!r} "
                f"for joint {j}"
            )
        span = self.upper - self.lower
        self.span = np.where(np.isfinite(span) & (span > 0), span, 1.0)

    @property
    def n(self) -> int:
        return int(self.lower.shape[0])

    def _range(self, batch: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        pk = batch.peaks(self.needs, (self.lower, self.upper))
        return pk.q_min, pk.q_max

    def excess(self, batch: Any) -> NDArray[np.float64]:
        lo, hi = self._range(batch)
        return np.maximum(np.maximum(self.lower - lo, hi - self.upper), 0.0)

    def ratio(self, batch: Any) -> NDArray[np.float64]:
        """``(m, n)`` 1 + excess / width where outside, else the used fraction of the range's
        tighter side (<= 1)."""
        lo, hi = self._range(batch)
        ex = np.maximum(np.maximum(self.lower - lo, hi - self.upper), 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mid = 0.5 * (self.lower + self.upper)
            half = 0.5 * (self.upper - self.lower)
            used = np.maximum(np.abs(hi - mid), np.abs(lo - mid)) / half
        used = np.where(np.isfinite(used), used, 0.0)
        return np.where(ex > 0, 1.0 + ex / self.span, np.minimum(used, 1.0))

    def violation(self, batch: Any) -> NDArray[np.float64]:
        return (self.excess(batch) / self.span).sum(axis=1)

    def slacks(self, batch: Any) -> NDArray[np.float64]:
        pk = batch.piece_peaks(self.needs)  # (m, n, P)
        lo = ((pk.q_min - self.lower[None, :, None]) / self.span[None, :, None])
        hi = ((self.upper[None, :, None] - pk.q_max) / self.span[None, :, None])
        sl = np.concatenate([lo.reshape(lo.shape[0], -1), hi.reshape(hi.shape[0], -1)], axis=1)
        return np.where(np.isfinite(sl), sl, 1.0)

    def describe(self) -> str:
        return "joint ranges " + ", ".join(
            f"[{lo:.4g}, {up:.4g}]" for lo, up in zip(self.lower, self.upper, strict=True)
        ) + " rad"

    def subset(self, joints) -> PositionLimit:
        idx = np.atleast_1d(joints)
        return PositionLimit(self.lower[idx], self.upper[idx])
