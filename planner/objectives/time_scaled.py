"""Total time at the smallest feasible uniform time scaling of the candidate.

For a candidate ``x`` (durations, s) let ``k_lim`` be the largest
:meth:`planner.constraints.Constraint.min_scale` over the time-scalable constraints (velocity
``qd/v``, acceleration ``sqrt(qdd/a)``, jerk ``cbrt(qddd/j)``, torque: closed form per sample)
and ``k = max(k_lim (1 + 1e-10), max_i lower_i / x_i)``. Then ``k x`` is the fastest feasible
timing on the ray through ``x`` (a uniform time scaling keeps the path) and the value is
``sum(x) k``. If ``k x`` leaves the box, or a constraint no scaling repairs (joint ranges,
clearance) is violated, the value is the penalty base plus the relative excess. It has the same
minimiser as :class:`planner.objectives.PenaltyTime`, without the penalty cliff at the optimum.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from planner.errors import InputError
from planner.objectives.base import Objective, penalty_base_for

__all__ = ["SCALE_MARGIN", "ScaledTime"]

#: Relative margin of the scale factor: ``k`` is enlarged by it so that the scaled timing is
#: strictly feasible after rounding (it costs ~1e-9 s on a 10 s plan).
SCALE_MARGIN = 1e-10


class ScaledTime(Objective):
    """Total time of the candidate scaled onto its limits (see the module docstring)."""

    name: ClassVar[str] = "scaled"

    def scale(self, problem: Any, batch: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(k (m,), bad (m,))``: the factor and the relative excess of what scaling cannot
        repair (box upper bound, joint ranges, clearance; 0 when fine)."""
        cs = problem.constraints
        if not cs.scalable:
            raise InputError(
                "the scaled objective needs a velocity, acceleration, jerk or torque limit"
            )
        D = batch.durations
        lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
        k = (lo / D).max(axis=1) if not np.all(lo == lo[0]) else lo[0] / D.min(axis=1)
        k = np.maximum(k, cs.min_scale(batch) * (1.0 + SCALE_MARGIN))
        if np.all(hi == hi[0]):
            over = np.maximum(D.max(axis=1) * k - hi[0], 0.0) / hi[0]
        else:
            over = (np.maximum(D * k[:, None] - hi, 0.0) / hi).max(axis=1)
        return k, over + cs.fixed_violation(batch)

    def values(self, problem: Any, batch: Any) -> NDArray[np.float64]:
        k, bad = self.scale(problem, batch)
        total = batch.durations.sum(axis=1) * k
        isbad = bad > 0.0
        if isbad.any():
            base = penalty_base_for(problem.bounds)
            total = np.where(isbad, total + base * (1.0 + np.minimum(bad, 1e6)), total)
        if not np.isfinite(total).all():
            total = np.where(np.isfinite(total), total, 1e12)
        return total

    def decode(self, problem: Any, batch: Any) -> NDArray[np.float64]:
        k, _ = self.scale(problem, batch)
        # k >= lower_i / d_i up to the last bit: clip so the decoded timing is in the box
        return np.maximum(batch.durations * k[:, None], problem.bounds[:, 0])
