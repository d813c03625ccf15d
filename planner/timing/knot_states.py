"""The older import path of the jerk-limited family's timing: re-exports
:mod:`planner.timing.jerk_limited` (the package holds the code: problem, starts, polish, sweep,
planner, constrained, results), so ``from planner.timing.knot_states import plan_jerk_limited``
keeps working."""

from __future__ import annotations

from planner.timing.jerk_limited import *  # noqa: F403
from planner.timing.jerk_limited import __all__ as __all__  # noqa: PLE0605
