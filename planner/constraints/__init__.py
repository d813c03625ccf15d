"""What limits a motion: one object per limit kind, one contract (:class:`Constraint`).

Every constraint reads what it needs from a batch of candidate trajectories (exact peaks, or
samples per piece) and returns the summed relative violation per candidate, the absolute excess
per joint, and, when slowing the motion down uniformly can repair it, the smallest such slow-down
factor. :class:`ConstraintSet` combines them for the timing problems.

Kinds: :class:`PositionLimit` (joint ranges), :class:`VelocityLimit`,
:class:`AccelerationLimit`, :class:`JerkLimit`, :class:`TorqueLimit` (torque.py: RNEA on samples
per piece, imported on first use so that Pinocchio loads only when needed); clearance follows the
same contract.
"""

from __future__ import annotations

from planner.constraints.acceleration import AccelerationLimit
from planner.constraints.base import (
    Constraint,
    ConstraintSet,
    DerivativeLimit,
    FeasibilityReport,
    PeaksBatch,
)
from planner.constraints.jerk import JerkLimit
from planner.constraints.limits import JointLimits, check_feasibility
from planner.constraints.position import PositionLimit
from planner.constraints.velocity import VelocityLimit

__all__ = [
    "Constraint",
    "ConstraintSet",
    "DerivativeLimit",
    "FeasibilityReport",
    "JointLimits",
    "PeaksBatch",
    "check_feasibility",
    "PositionLimit",
    "VelocityLimit",
    "AccelerationLimit",
    "JerkLimit",
    "TorqueLimit",
]


def __getattr__(name: str):
    if name == "TorqueLimit":
        from planner.constraints.torque import TorqueLimit

        return TorqueLimit
    raise AttributeError(f"module 'planner.constraints' has no attribute {name!r}")
