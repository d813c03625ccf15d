"""The trajectory families a case can be planned with: one :class:`Family` object each.

A family is found by its name or any alias (:func:`family`); ``"auto"`` is resolved from the
case's limits in one place (:func:`resolve_family`). The CLI's ``choices=`` come from
:data:`METHOD_CHOICES` / :data:`FAMILY_NAMES`, the report's labels from :attr:`Family.label`,
the comparison's and report.json's keys from :attr:`Family.key`.

================  ===============  ========================  ========================  =========
name              key              plan_name                 aliases                   task
================  ===============  ========================  ========================  =========
``353``           ``poly``         ``synchronized_coupled``  ``poly``, ``polynomial``  waypoints
``jerk-limited``  ``jerk_limited`` ``jerk_limited``          ``ruckig``                waypoints
``cartesian``     ``cartesian``    ``cartesian``             ``moves``                 moves
================  ===============  ========================  ========================  =========

A family plans one kind of task (:attr:`Family.task`): ``"waypoints"`` (a joint-space waypoint
task, :mod:`planner.case.waypoints`) or ``"moves"`` (a ``[[moves]]`` program of Cartesian
moves, :mod:`planner.cartesian`). :data:`FAMILIES` / :data:`METHOD_CHOICES` are the waypoint
families (a task file's ``method``, ``planner pareto --family``); :data:`REGISTRY` /
:data:`PLAN_CHOICES` are all of them (``planner plan --family``, ``planner batch --family``).
:func:`family_for_task` resolves ``--family`` for a task kind, with one clear line when the
family does not plan that kind; :attr:`Family.has_pareto` says whether ``planner pareto`` can
search its front (the Cartesian family has no Pareto adapter: it has no decision vector).

Each family builds its timing problem (:meth:`Family.problem`: a
:class:`planner.timing.protocols.TimingProblem`, the extra constraints of
:func:`planner.case.plan.case_constraints` accepted by both), turns decision vectors into
trajectories and batches (:meth:`Family.trajectory`, :meth:`Family.batch`: what the Pareto
search evaluates), and names its planner (:attr:`Family.planner`, imported on use): for the
waypoint families the stage of :mod:`planner.case.stages` that :func:`planner.case.plan_case`
calls for it (:meth:`Family.plan`, ``(StageContext) -> Plan | None``).

A new family is one more :class:`Family` in :data:`REGISTRY` (its problem and trajectory live
in :mod:`planner.timing` / :mod:`planner.trajectory`; a waypoint family's planner stage in
:mod:`planner.case.stages`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from planner.errors import InputError

if TYPE_CHECKING:  # numpy is imported where a family builds something (the CLI starts fast)
    from numpy.typing import ArrayLike

__all__ = [
    "CARTESIAN",
    "FAMILIES",
    "FAMILY_NAMES",
    "Family",
    "JERK_LIMITED",
    "METHOD_CHOICES",
    "PARETO_CHOICES",
    "PLAN_CHOICES",
    "POLYNOMIAL",
    "REGISTRY",
    "TASK_KINDS",
    "families_for",
    "family",
    "family_for_task",
    "family_of_plan",
    "resolve_family",
]

#: What each task kind is, for messages.
TASK_KINDS: dict[str, str] = {
    "waypoints": "a joint-space waypoint task",
    "moves": "a [[moves]] program of Cartesian moves",
}


def _load(path: str) -> Callable[..., Any]:
    mod, _, attr = path.partition(":")
    return getattr(importlib.import_module(mod), attr)


def _poly_problem(
    waypoints: Any, limits: Any, box: Any = None, objective: Any = "scaled", constraints=()
) -> Any:
    from planner.timing import DurationProblem

    return DurationProblem(waypoints, limits, box, objective=objective, constraints=constraints)


def _jl_problem(
    waypoints: Any, limits: Any, box: Any = None, objective: Any = None, constraints=()
) -> Any:
    from planner.timing.knot_states import KnotStateProblem

    return KnotStateProblem(waypoints, limits, constraints=constraints)


def _poly_trajectory(problem: Any, x: ArrayLike) -> Any:
    import numpy as np

    return problem.trajectory(np.asarray(x, dtype=float), decode=False)


def _jl_trajectory(problem: Any, x: ArrayLike) -> Any:
    import numpy as np

    return problem.trajectory(np.asarray(x, dtype=float))


def _poly_batch(problem: Any, X: ArrayLike) -> Any:
    import numpy as np

    return problem.batch(np.atleast_2d(np.asarray(X, dtype=float)))


def _jl_batch(problem: Any, X: ArrayLike) -> Any:
    import numpy as np

    from planner.trajectory.jerk_limited import TrajectoryBatch

    A = np.atleast_2d(np.asarray(X, dtype=float))
    return TrajectoryBatch([problem.trajectory(x) for x in A])


@dataclass(frozen=True, eq=False)
class Family:
    """One trajectory family.

    Attributes
    ----------
    name: the name users type (``--family``, the task file's ``method``).
    key: the key of its entry in the comparison and report.json (``"poly"``, ...).
    plan_name: :attr:`planner.case.results.PlanResult.plan_name` when it planned.
    aliases: other accepted spellings.
    label: what reports call it.
    requires: the :class:`JointLimits` fields it needs (besides velocity).
    decision: what its decision vector is (for reports).
    planner: ``"module:function"`` of its planner (:meth:`plan` imports it on use): for a
        waypoint family the stage of :mod:`planner.case.stages` that :func:`plan_case` calls,
        ``(sc: planner.case.stages.StageContext) -> Plan | None`` (filling ``sc.result``); the
        Cartesian family's :func:`planner.cartesian.plan.plan_moves`.
    build_problem: ``(waypoints, limits, box, objective, constraints) -> TimingProblem``;
        ``None``: no timing problem to search, so no Pareto front (:attr:`has_pareto`).
    build_trajectory: ``(problem, x (dim,)) -> Trajectory`` (``None`` with no problem).
    build_batch: ``(problem, X (m, dim)) -> CandidateBatch`` (``None`` with no problem).
    task: the kind of task it plans (a key of :data:`TASK_KINDS`).
    """

    name: str
    key: str
    plan_name: str
    aliases: tuple[str, ...]
    label: str
    requires: tuple[str, ...]
    decision: str
    planner: str
    build_problem: Callable[..., Any] | None
    build_trajectory: Callable[[Any, ArrayLike], Any] | None
    build_batch: Callable[[Any, ArrayLike], Any] | None
    task: str = "waypoints"

    @property
    def has_pareto(self) -> bool:
        """True when ``planner pareto`` can search its front (it has a timing problem)."""
        return self.build_problem is not None

    @property
    def spellings(self) -> tuple[str, ...]:
        """The name and every alias."""
        return (self.name, self.key, self.plan_name, *self.aliases)

    def missing(self, limits: Any) -> list[str]:
        """The required limit kinds ``limits`` lacks (``[]``: the family can plan)."""
        return [k for k in self.requires if getattr(limits, k, None) is None]

    def available(self, limits: Any) -> bool:
        """True when ``limits`` has everything the family needs."""
        return not self.missing(limits)

    def problem(
        self, waypoints: Any, limits: Any, box: Any = None, objective: Any = "scaled",
        constraints: Any = (),
    ) -> Any:  # fmt: skip
        """The family's timing problem (a :class:`planner.timing.protocols.TimingProblem`)."""
        if self.build_problem is None:
            raise InputError(f"the {self.name} family has no timing problem to search")
        return self.build_problem(waypoints, limits, box, objective, tuple(constraints))

    def trajectory(self, problem: Any, x: ArrayLike) -> Any:
        """The trajectory of one decision vector of :meth:`problem`."""
        if self.build_trajectory is None:
            raise InputError(f"the {self.name} family has no decision vector")
        return self.build_trajectory(problem, x)

    def batch(self, problem: Any, X: ArrayLike) -> Any:
        """The :class:`planner.trajectory.protocols.CandidateBatch` of ``(m, dim)`` decisions."""
        if self.build_batch is None:
            raise InputError(f"the {self.name} family has no decision vector")
        return self.build_batch(problem, X)

    def plan(self, *args: Any, **kwargs: Any) -> Any:
        """Call the family's planner (:attr:`planner`): a waypoint family's stage takes the
        :class:`planner.case.stages.StageContext` of a :func:`planner.case.plan_case` call and
        returns the family's :class:`planner.case.results.Plan` (``None``: it was skipped, the
        notes say why); the Cartesian family's takes ``(task, robot, settings)``."""
        return _load(self.planner)(*args, **kwargs)

    def __repr__(self) -> str:
        return f"Family({self.name!r})"


POLYNOMIAL = Family(
    name="353",
    key="poly",
    plan_name="synchronized_coupled",
    aliases=("poly", "polynomial", "3-5-3"),
    label="polynomial 3-5-...-5-3",
    requires=(),
    decision="the segment durations",
    planner="planner.case.stages.polynomial:plan",
    build_problem=_poly_problem,
    build_trajectory=_poly_trajectory,
    build_batch=_poly_batch,
)

JERK_LIMITED = Family(
    name="jerk-limited",
    key="jerk_limited",
    plan_name="jerk_limited",
    aliases=("ruckig",),
    label="jerk-limited ruckig segments",
    requires=("acceleration", "jerk"),
    decision="the normalised knot states",
    planner="planner.case.stages.jerk_limited:plan",
    build_problem=_jl_problem,
    build_trajectory=_jl_trajectory,
    build_batch=_jl_batch,
)

CARTESIAN = Family(
    name="cartesian",
    key="cartesian",
    plan_name="cartesian",
    aliases=("moves",),
    label="Cartesian moves (TOPP-RA bound, jerk-limited path timing)",
    requires=(),
    decision="none (the path parameter's profile is computed, not searched)",
    planner="planner.cartesian.plan:plan_moves",
    build_problem=None,
    build_trajectory=None,
    build_batch=None,
    task="moves",
)

#: Every family, in the order the CLI lists them.
REGISTRY: tuple[Family, ...] = (POLYNOMIAL, JERK_LIMITED, CARTESIAN)
#: The families of a joint-space waypoint task (a task file's ``method``).
FAMILIES: tuple[Family, ...] = tuple(f for f in REGISTRY if f.task == "waypoints")
#: The names users type for a waypoint task.
FAMILY_NAMES: tuple[str, ...] = tuple(f.name for f in FAMILIES)
#: A waypoint task's ``method`` values: ``"auto"`` and every waypoint family's name.
METHOD_CHOICES: tuple[str, ...] = ("auto", *FAMILY_NAMES)
#: ``planner plan --family`` / ``planner batch --family``: ``"auto"`` and every family.
PLAN_CHOICES: tuple[str, ...] = ("auto", *(f.name for f in REGISTRY))
#: ``planner pareto --family``: ``"auto"`` and every family with a Pareto adapter.
PARETO_CHOICES: tuple[str, ...] = ("auto", *(f.name for f in REGISTRY if f.has_pareto))

_BY_SPELLING: dict[str, Family] = {s: f for f in REGISTRY for s in f.spellings}


def family(name: str | Family) -> Family:
    """The family called ``name`` (any spelling); :class:`InputError` naming the valid ones."""
    if isinstance(name, Family):
        return name
    f = _BY_SPELLING.get(name) if isinstance(name, str) else None
    if f is None:
        valid = ", ".join(f.name for f in REGISTRY)
        raise InputError(f"unknown trajectory family {name!r}; valid: {valid}")
    return f


def families_for(task: str) -> tuple[Family, ...]:
    """The families that plan a task of kind ``task`` (a key of :data:`TASK_KINDS`)."""
    return tuple(f for f in REGISTRY if f.task == task)


def family_for_task(method: str | Family | None, task: str, limits: Any = None,
                    what: str = "--family") -> Family:  # fmt: skip
    """The family that plans a task of kind ``task`` (``"waypoints"`` or ``"moves"``).

    ``method`` ``None`` / ``"auto"``: a moves task is the Cartesian family, a waypoint task is
    resolved from ``limits`` (:func:`resolve_family`). A named family that plans another kind
    of task raises :class:`InputError` in one line naming the value (``what``), the task kind
    and the families that do plan it."""
    if method is None or method == "auto":
        if task == "waypoints":
            return resolve_family(None, limits)
        (only,) = families_for(task)
        return only
    f = family(method)
    if f.task != task:
        names = ", ".join(["auto", *(g.name for g in families_for(task))])
        raise InputError(
            f"{what} {method} plans {TASK_KINDS[f.task]}, but this is {TASK_KINDS[task]}; "
            f"expected {what} {names}"
        )
    return f


def family_of_plan(plan_name: str) -> Family:
    """The family of a :attr:`PlanResult.plan_name` (any spelling works too)."""
    return family(plan_name)


def resolve_family(method: str | Family | None, limits: Any) -> Family:
    """The family that plans: ``"auto"`` (or ``None``) is the jerk-limited family when
    ``limits`` has acceleration and jerk limits, else the polynomial one; any other value is
    looked up by :func:`family` (no check that ``limits`` suffices: :meth:`Family.missing`).
    This is for a joint-space waypoint task: a family of another task kind (``cartesian``)
    raises :class:`InputError` (:func:`family_for_task`)."""
    if method is None or method == "auto":
        return JERK_LIMITED if JERK_LIMITED.available(limits) else POLYNOMIAL
    return family_for_task(method, "waypoints", limits, what="family")
