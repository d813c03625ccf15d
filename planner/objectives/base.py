"""The objective contract.

An objective maps a batch of candidates of a timing problem (:mod:`planner.timing`) to ``m``
values, and says which trajectory parameters each candidate stands for (:meth:`Objective.
decode`: the scaled objective evaluates ``k x``, not ``x``). Values are finite; every infeasible
candidate is worse than every feasible one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["OBJECTIVES", "Objective", "penalty_base_for"]

#: Names accepted by :func:`planner.objectives.make_objective`.
OBJECTIVES = ("scaled", "penalty")


def penalty_base_for(bounds: NDArray[np.float64]) -> float:
    """Smallest value of any infeasible candidate (s): ``max(1000, 10 x sum of the upper
    bounds)``, so that it exceeds every feasible total in the box (1000 s for the paper's box)."""
    return float(max(1e3, 10.0 * float(np.sum(bounds[:, 1]))))


class Objective(ABC):
    """Maps a batch of candidates to values (see the module docstring)."""

    #: short name ("penalty", "scaled", ...)
    name: ClassVar[str] = ""

    @abstractmethod
    def values(self, problem: Any, batch: Any) -> NDArray[np.float64]:
        """``(m,)`` values of the batch's candidates (finite)."""

    def decode(self, problem: Any, batch: Any) -> NDArray[np.float64]:
        """``(m, dim)`` the parameters each candidate stands for (default: unchanged)."""
        return batch.durations.copy()
