"""The jerk-limited family's timing: search the inner knot states, ruckig does the rest.

One job per module (every name below is importable from this package, and from the older path
``planner.timing.knot_states``):

* ``problem``: :class:`KnotStateProblem` (the decision vector, the value and its graded
  penalty, the admissible parametrisation) and :func:`project_states`;
* ``starts``: the start states (:data:`START_NAMES`, :func:`default_starts`,
  :func:`knot_states_of`, :func:`spline_states`), the per-coordinate scales and the
  optimizer's box;
* ``polish``: block Nelder-Mead in the admissible parametrisation and the race of polishes;
* ``sweep``: per-joint sweeps on single-joint ruckig segment times;
* ``planner``: :func:`plan_jerk_limited`, the stages in order;
* ``constrained``: extra constraints (clearance, torque): :func:`respect_constraints`;
* ``results``: :class:`StartPoint`, :class:`SeedRun`, :class:`JerkLimitedPlan`.

See docs/jerk-limited.md for the method and the measurements behind the defaults.
"""

from __future__ import annotations

from planner.timing.jerk_limited.constrained import (
    DEFAULT_CONSTRAINED_FES,
    LAZY_PAD_M,
    LAZY_ROUNDS,
    ConstrainedResult,
    respect_constraints,
)
from planner.timing.jerk_limited.planner import (
    DEFAULT_MAX_FES,
    DEFAULT_POLISH_EACH,
    DEFAULT_POLISH_FES,
    plan_jerk_limited,
)
from planner.timing.jerk_limited.problem import (
    INVALID_VALUE,
    MARGIN,
    KnotStateProblem,
    project_states,
)
from planner.timing.jerk_limited.results import JerkLimitedPlan, SeedRun, StartPoint
from planner.timing.jerk_limited.starts import (
    SPLINE_ALPHAS,
    START_NAMES,
    default_starts,
    knot_states_of,
    spline_states,
)

__all__ = [
    "DEFAULT_CONSTRAINED_FES",
    "DEFAULT_MAX_FES",
    "DEFAULT_POLISH_EACH",
    "DEFAULT_POLISH_FES",
    "INVALID_VALUE",
    "LAZY_PAD_M",
    "LAZY_ROUNDS",
    "MARGIN",
    "SPLINE_ALPHAS",
    "START_NAMES",
    "ConstrainedResult",
    "JerkLimitedPlan",
    "KnotStateProblem",
    "SeedRun",
    "StartPoint",
    "default_starts",
    "knot_states_of",
    "plan_jerk_limited",
    "project_states",
    "respect_constraints",
    "spline_states",
]
