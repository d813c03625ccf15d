"""The paper's objective: total time plus a large graded penalty (Section 4.2, step 4)::

    f(x) = sum(x)                                      if every limit holds and x is in the box
    f(x) = sum(x) + P0 + P1 * min(v(x), 1e6)           otherwise

``v`` is the summed RELATIVE violation (every constraint's, plus the relative distance outside
the box). ``P0`` defaults to :func:`planner.objectives.base.penalty_base_for` (1000 s for the
paper's box, more for larger boxes, so that an infeasible candidate is never preferred to a
feasible one) and ``P1 = 1000``. The value decreases smoothly toward the feasible set, so a
search that starts infeasible can climb out.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from planner.errors import InputError
from planner.objectives.base import Objective, penalty_base_for

__all__ = ["PenaltyTime", "VIOLATION_CAP"]

#: Cap of the violation inside the penalty (keeps the values finite and ordered).
VIOLATION_CAP = 1e6


class PenaltyTime(Objective):
    """Total time with the graded penalty (see the module docstring).

    ``penalty_base`` (s, default from the box), ``penalty_scale`` (s per unit of relative
    violation, default 1000).
    """

    name: ClassVar[str] = "penalty"

    def __init__(self, penalty_base: float | None = None, penalty_scale: float = 1e3) -> None:
        for label, v in (("penalty_base", penalty_base), ("penalty_scale", penalty_scale)):
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{label} must be a finite number > 0, got {v!r}")
        self.penalty_base = None if penalty_base is None else float(penalty_base)
        self.penalty_scale = float(penalty_scale)

    def values(self, problem: Any, batch: Any) -> NDArray[np.float64]:
        v = problem.constraints.violation(batch) + problem.box_violation(batch.durations)
        total = batch.durations.sum(axis=1)
        base = self.penalty_base if self.penalty_base is not None else penalty_base_for(
            problem.bounds
        )
        pen = (base + total) + self.penalty_scale * np.minimum(v, VIOLATION_CAP)
        return np.where(v > 0.0, pen, total)
