"""Joint jerk limit: ``|qddd_j(t)| <= limit_j`` (rad/s^3), checked on exact peaks."""

from __future__ import annotations

from typing import ClassVar

from planner.constraints.base import DerivativeLimit

__all__ = ["JerkLimit"]


class JerkLimit(DerivativeLimit):
    """Per-joint jerk limit (``(n,)`` rad/s^3, > 0; ``inf`` for an unlimited joint).

    Time-scalable: slowing down by ``k`` divides the peak by ``k^3``.
    """

    kind: ClassVar[str] = "jerk"
    unit: ClassVar[str] = "rad/s^3"
    order: ClassVar[int] = 3
    peak_key: ClassVar[str] = "qddd"
    needs: ClassVar[frozenset[str]] = frozenset({"qddd"})
