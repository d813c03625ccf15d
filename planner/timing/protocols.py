"""The declared contract of a timing problem (``typing.Protocol``, checked at run time).

:class:`TimingProblem` is what the optimizers (:func:`planner.optimize.minimize`), the Pareto
search and :mod:`planner.families` use: claimed by
:class:`planner.timing.problem.DurationProblem` (the polynomial family: segment durations)
and :class:`planner.timing.knot_states.KnotStateProblem` (the jerk-limited family: knot
states). Both take ``constraints=`` (any :class:`planner.constraints.Constraint`).
``tests/test_protocols.py`` checks both.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["TimingProblem"]

_Arr = NDArray[np.float64]


@runtime_checkable
class TimingProblem(Protocol):
    """A minimum-time problem over a boxed decision vector.

    ``dim``; ``bounds (dim, 2)``; ``constraints`` (a
    :class:`planner.constraints.ConstraintSet`); ``__call__(X (m, dim)) -> (m,)`` values (s,
    penalised where infeasible, finite); ``violation(X) -> (m,)`` summed relative violation
    (0 iff feasible); ``is_feasible(X) -> (m,)`` bool; ``trajectory(x (dim,))`` a
    :class:`planner.trajectory.protocols.Trajectory`.
    """

    bounds: _Arr
    constraints: Any

    @property
    def dim(self) -> int: ...

    def __call__(self, X: ArrayLike) -> _Arr: ...

    def violation(self, X: ArrayLike) -> _Arr: ...

    def is_feasible(self, X: ArrayLike) -> NDArray[np.bool_]: ...

    def trajectory(self, x: ArrayLike) -> Any: ...
