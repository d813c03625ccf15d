"""Joint acceleration limit: ``|qdd_j(t)| <= limit_j`` (rad/s^2), checked on exact peaks."""

from __future__ import annotations

from typing import ClassVar

from planner.constraints.base import DerivativeLimit

__all__ = ["AccelerationLimit"]


class AccelerationLimit(DerivativeLimit):
    """Per-joint acceleration limit (``(n,)`` rad/s^2, > 0; ``inf`` for an unlimited joint).

    Time-scalable: slowing down by ``k`` divides the peak by ``k^2``.
    """

    kind: ClassVar[str] = "acceleration"
    unit: ClassVar[str] = "rad/s^2"
    order: ClassVar[int] = 2
    peak_key: ClassVar[str] = "qdd"
    needs: ClassVar[frozenset[str]] = frozenset({"qdd"})
