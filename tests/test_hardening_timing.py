"""Input hardening of the round-1 timing modules (issue 15): ``JointLimits`` (n must be a positive
int) and ``reference_optimum(grid=...)``.

Kept apart from tests/test_hardening.py because these modules are being restructured in
parallel (``planner/constraints/limits.py``, ``planner/timing/reference.py``): when merging, port
these cases to the new modules (``JointLimits.uniform(2.5, velocity=1.0)`` must raise
InputError; every count argument of the new ``reference_optimum`` must be checked like
``grid`` here) and delete whatever no longer exists.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.errors import InputError
from planner.trajectory.limits import JointLimits


def test_joint_limits_n_must_be_a_positive_int():
    with pytest.raises(InputError, match=r"positive integer, got 2\.5"):
        JointLimits.uniform(2.5)
    with pytest.raises(InputError, match=r"positive integer, got 0"):
        JointLimits.uniform(0)


@pytest.mark.xfail(
    strict=True,
    raises=(TypeError, ValueError),
    reason="fix belongs in planner/trajectory/limits.py (lead's restructuring): _as_limit "
    "broadcasts a scalar with np.full(n, ...) before n is checked; check n first",
)
def test_joint_limits_n_checked_before_broadcasting():
    for n in (2.5, -1):
        with pytest.raises(InputError, match="positive integer"):
            JointLimits.uniform(n, velocity=1.0)


def test_reference_optimum_grid():
    from planner.trajectory.timing import JointTimingProblem, reference_optimum

    w = np.array([0.0, 0.5, 1.0, 1.2])
    p = JointTimingProblem(w, JointLimits.uniform(1, velocity=1.0))
    for grid in (0, 1, 2.5, True, "24", 10_000):
        with pytest.raises(InputError, match=r"grid must be an integer from 2 to 100"):
            reference_optimum(p, grid=grid)
