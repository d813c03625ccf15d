"""Joint velocity limit: ``|qd_j(t)| <= limit_j`` (rad/s), checked on exact peaks."""

from __future__ import annotations

from typing import ClassVar

from planner.constraints.base import DerivativeLimit

__all__ = ["VelocityLimit"]


class VelocityLimit(DerivativeLimit):
    """Per-joint velocity limit (``(n,)`` rad/s, > 0; ``inf`` for an unlimited joint).

    Time-scalable: slowing down by ``k`` divides the peak by ``k^1``.
    """

    kind: ClassVar[str] = "velocity"
    unit: ClassVar[str] = "rad/s"
    order: ClassVar[int] = 1
    peak_key: ClassVar[str] = "qd"
    needs: ClassVar[frozenset[str]] = frozenset({"qd"})
