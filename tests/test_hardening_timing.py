"""Input hardening of the timing modules (issue 15): ``JointLimits`` (n must be a positive int,
checked before any broadcasting) and every count argument of ``reference_optimum``."""

from __future__ import annotations

import numpy as np
import pytest

from planner.constraints.limits import JointLimits
from planner.errors import InputError


def test_joint_limits_n_must_be_a_positive_int():
    for n in (2.5, 0, -1, True, "6"):
        with pytest.raises(InputError, match=r"positive integer"):
            JointLimits.uniform(n)
        with pytest.raises(InputError, match="positive integer"):
            JointLimits.uniform(n, velocity=1.0)


def test_reference_optimum_counts():
    from planner.timing import JointTimingProblem, reference_optimum

    w = np.array([0.0, 0.5, 1.0, 1.2])
    p = JointTimingProblem(w, JointLimits.uniform(1, velocity=1.0))
    bad = (
        {"seed": -1}, {"seed": 1.5}, {"n_local": 0}, {"n_local": True},
        {"n_sobol": -2}, {"n_sobol": "64"}, {"de_maxiter": 0}, {"local_iter": -1},
    )  # fmt: skip
    for kw in bad:
        name = next(iter(kw))
        with pytest.raises(InputError, match=rf"{name} must be an integer"):
            reference_optimum(p, **kw)
