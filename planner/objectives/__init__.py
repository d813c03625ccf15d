"""What a timing problem minimises: one object per objective, one contract (:class:`Objective`).

* :class:`PenaltyTime` -- the paper's procedure (Section 4.2, step 4): total time plus a large,
  graded penalty where a limit or the box is violated.
* :class:`ScaledTime` -- the same candidate evaluated at its smallest feasible uniform time
  scaling (closed form for velocity, acceleration, jerk and torque limits): same minimiser, no
  penalty cliff at the optimum.
* :class:`IntegratedSquaredJerk`, :class:`PeakJerkRatio` -- smoothness (:mod:`planner.objectives.
  jerk`): the integrated squared jerk and the peak jerk over its limit, exact for both families.
* :class:`MechanicalEnergy`, :class:`ThermalProxy` (energy.py) -- ``sum_j integral |tau_j qd_j|
  dt`` (J) and ``sum_j integral tau_j^2 dt`` (N^2 m^2 s) by RNEA on samples per piece (imported
  on first use: they load Pinocchio).
"""

from __future__ import annotations

from planner.errors import InputError
from planner.objectives.base import OBJECTIVES, Objective, penalty_base_for
from planner.objectives.jerk import IntegratedSquaredJerk, PeakJerkRatio
from planner.objectives.time_penalty import PenaltyTime
from planner.objectives.time_scaled import SCALE_MARGIN, ScaledTime

__all__ = [
    "OBJECTIVES",
    "IntegratedSquaredJerk",
    "Objective",
    "PeakJerkRatio",
    "PenaltyTime",
    "ScaledTime",
    "SCALE_MARGIN",
    "make_objective",
    "penalty_base_for",
    "MechanicalEnergy",
    "ThermalProxy",
]


def make_objective(kind: str | Objective) -> Objective:
    """An :class:`Objective` from a name in :data:`OBJECTIVES` (or the object itself)."""
    if isinstance(kind, Objective):
        return kind
    if kind == "penalty":
        return PenaltyTime()
    if kind == "scaled":
        return ScaledTime()
    raise InputError(f"objective must be one of {OBJECTIVES}, got {kind!r}")


def __getattr__(name: str):
    if name in ("MechanicalEnergy", "ThermalProxy"):
        from planner.objectives import energy

        return getattr(energy, name)
    raise AttributeError(f"module 'planner.objectives' has no attribute {name!r}")
