"""The comparison suite: every method of the comparison on a set of tasks, in parallel.

For each task (:class:`planner.case.tasks.TaskRef`) a worker runs :func:`planner.case.plan_case`
with no ablation and TOPP-RA on, which plans the 3-5-...-5-3 family, the jerk-limited family
(ruckig segments through searched knot states), ruckig stopping at every waypoint, and TOPP-RA
on the plan's own path and on a cubic spline, all under the same limits (a case without
acceleration or jerk limits, like the paper's, gets the 3-5-3 plan's own per-joint peaks for the
jerk-limited methods: :func:`planner.case.stages.jerk_limited.jerk_limits`). The worker returns a
:class:`TaskComparison` (the :class:`planner.case.results.ComparisonEntry` list and the
timings); :func:`run_suite` gathers them into a :class:`SuiteResult`, which
:mod:`planner.report.compare` writes as results.md, results.json and a figure.

The default suite (:func:`default_tasks`, 10 tasks): the paper's case (``@paper``), the
IRB 2600 with its datasheet speeds and the documented acceleration/jerk assumptions
(``@datasheet``), UR5 and Panda with 3, 6 and 10 waypoints and the IRB 2600 (ABB convention)
with 6 and 10 (``robots/tasks/``).

Targets of the jerk-limited planner (:func:`check_targets`): on every task no slower than ruckig
stopping at every waypoint and at most :data:`POLY_RATIO_TARGET` x the 3-5-...-5-3 plan; the
paper's case at most :data:`PAPER_TOTAL_TARGET_S` found in at most 1 s; N = 10 in at most 5 s.

Every task is planned with the suite's seed: results depend on the task and the settings only,
so ``n_jobs`` and a Dask cluster give the same numbers (compute times aside).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from planner._io import robots_dir
from planner.case.results import ComparisonEntry
from planner.case.settings import DEFAULTS, PlanSettings
from planner.case.tasks import TaskRef, task_ref
from planner.errors import InputError

__all__ = [
    "DEFAULT_TASK_FILES",
    "METHOD_KEYS",
    "METHOD_NAMES",
    "PAPER_TOTAL_TARGET_S",
    "POLY_RATIO_TARGET",
    "SuiteFailure",
    "SuiteResult",
    "SuiteSettings",
    "TargetCheck",
    "TaskComparison",
    "check_targets",
    "compare_task",
    "default_tasks",
    "run_suite",
]

#: Task files of the default suite (``robots/tasks/``), after ``@paper`` and ``@datasheet``.
DEFAULT_TASK_FILES = (
    "ur5_3", "ur5_6", "ur5_10", "panda_3", "panda_6", "panda_10", "irb2600_6", "irb2600_10",
)  # fmt: skip
#: The methods of the comparison, in table order (keys of ComparisonEntry).
METHOD_KEYS = ("jerk_limited", "poly", "ruckig_stop", "toppra_same_path", "toppra_spline")
#: Short method names for tables.
METHOD_NAMES = {
    "jerk_limited": "jerk-limited (ours)",
    "poly": "3-5-...-5-3 (ours)",
    "ruckig_stop": "ruckig, stop at waypoints",
    "toppra_same_path": "TOPP-RA, same path",
    "toppra_spline": "TOPP-RA, cubic spline",
}
#: Targets of the jerk-limited planner (issue 11).
POLY_RATIO_TARGET = 0.7
PAPER_TOTAL_TARGET_S = 6.40
PAPER_TIME_TARGET_S = 1.0
N10_TIME_TARGET_S = 5.0


def default_tasks() -> list[TaskRef]:
    """The default suite: ``@paper``, ``@datasheet`` and :data:`DEFAULT_TASK_FILES`."""
    folder = robots_dir() / "tasks"
    refs = [task_ref("@paper"), task_ref("@datasheet")]
    refs += [task_ref(str(folder / f"{name}.toml")) for name in DEFAULT_TASK_FILES]
    return refs


@dataclass(frozen=True)
class SuiteSettings:
    """How every task is planned (:func:`planner.case.plan_case` arguments; no ablation, TOPP-RA
    on): ``algorithm``, ``max_fes`` and ``pop_size`` of the 3-5-3 timing optimisations, ``seed``
    (every task's), ``objective``."""

    algorithm: str = DEFAULTS.algorithm
    max_fes: int = DEFAULTS.max_fes
    pop_size: int = DEFAULTS.pop_size
    seed: int = DEFAULTS.seed
    objective: str = DEFAULTS.objective

    def plan_settings(self) -> PlanSettings:
        """The :class:`PlanSettings` every task is planned with (no ablation, one process,
        TOPP-RA and the jerk-limited family on)."""
        return PlanSettings.from_kwargs(
            algorithm=self.algorithm, max_fes=self.max_fes, pop_size=self.pop_size, runs=0,
            seed=self.seed, objective=self.objective, n_jobs=1, toppra=True, jerk_limited=True,
        )  # fmt: skip

    def validate(self) -> None:
        """Raise :class:`InputError` for a bad setting."""
        self.plan_settings().validate()


@dataclass(frozen=True)
class TaskComparison:
    """Every method on one task.

    ``task`` (name), ``source`` (file or built-in, as given), ``robot``, ``n_points`` (N),
    ``n_joints`` (n), ``limits_source`` (where the jerk-limited methods' acceleration and jerk
    limits come from), ``entries`` (one :class:`ComparisonEntry` per method that ran, in
    :data:`METHOD_KEYS` order), ``plan_wall_s`` / ``plan_cpu_s`` (the whole ``plan_case``),
    ``jerk_limited_wall_s`` / ``jerk_limited_cpu_s`` (the jerk-limited planner alone),
    ``jerk_limited_stage`` (what found its plan), ``poly_planned_by``, ``notes``.
    """

    task: str
    source: str
    robot: str
    n_points: int
    n_joints: int
    limits_source: str
    entries: tuple[ComparisonEntry, ...]
    plan_wall_s: float
    plan_cpu_s: float
    jerk_limited_wall_s: float | None
    jerk_limited_cpu_s: float | None
    jerk_limited_stage: str | None
    poly_planned_by: str | None
    notes: tuple[str, ...] = ()

    def entry(self, key: str) -> ComparisonEntry | None:
        """The entry of method ``key`` (``None`` if it did not run)."""
        return next((e for e in self.entries if e.key == key), None)

    def ratio(self, key: str) -> float | None:
        """Duration of method ``key`` over the jerk-limited plan's (``None`` if either is
        missing)."""
        e, jl = self.entry(key), self.entry("jerk_limited")
        if e is None or jl is None or jl.total_s <= 0:
            return None
        return float(e.total_s / jl.total_s)


@dataclass(frozen=True)
class TargetCheck:
    """The jerk-limited planner's targets on one task.

    ``vs_stop`` (jerk-limited <= ruckig stopping at every waypoint), ``poly_ratio`` (its
    duration over the 3-5-...-5-3 plan's) and ``vs_poly`` (``poly_ratio <=``
    :data:`POLY_RATIO_TARGET`); ``total_target_s`` (the paper's case only) and ``total_ok``;
    ``time_target_s`` (paper's case: 1 s, N = 10: 5 s, else ``None``), ``time_ok_wall`` and
    ``time_ok_cpu`` (the planner's wall and CPU time against it).
    """

    task: str
    vs_stop: bool | None
    poly_ratio: float | None
    vs_poly: bool | None
    total_target_s: float | None = None
    total_ok: bool | None = None
    time_target_s: float | None = None
    time_ok_wall: bool | None = None
    time_ok_cpu: bool | None = None

    @property
    def met(self) -> bool:
        """Every target that applies holds (times judged on CPU time: the machine is shared)."""
        flags = (self.vs_stop, self.vs_poly, self.total_ok, self.time_ok_cpu)
        return all(f is not False for f in flags) and self.vs_stop is not None


def check_targets(tc: TaskComparison) -> TargetCheck:
    """The targets of the module docstring on one task (independent of how it was run)."""
    jl, stop = tc.entry("jerk_limited"), tc.entry("ruckig_stop")
    vs_stop = None if jl is None or stop is None else bool(jl.total_s <= stop.total_s + 1e-9)
    pr = tc.ratio("poly")
    poly_ratio = None if pr is None else 1.0 / pr
    vs_poly = None if poly_ratio is None else bool(poly_ratio <= POLY_RATIO_TARGET)
    total_target = total_ok = time_target = ok_wall = ok_cpu = None
    if tc.source == "@paper":
        total_target, time_target = PAPER_TOTAL_TARGET_S, PAPER_TIME_TARGET_S
        total_ok = None if jl is None else bool(jl.total_s <= total_target)
    elif tc.n_points == 10:
        time_target = N10_TIME_TARGET_S
    if time_target is not None:
        if tc.jerk_limited_wall_s is not None:
            ok_wall = bool(tc.jerk_limited_wall_s <= time_target)
        if tc.jerk_limited_cpu_s is not None:
            ok_cpu = bool(tc.jerk_limited_cpu_s <= time_target)
    return TargetCheck(
        task=tc.task, vs_stop=vs_stop, poly_ratio=poly_ratio, vs_poly=vs_poly,
        total_target_s=total_target, total_ok=total_ok, time_target_s=time_target,
        time_ok_wall=ok_wall, time_ok_cpu=ok_cpu,
    )  # fmt: skip


@dataclass(frozen=True)
class _Job:
    ref: TaskRef
    settings: SuiteSettings


def compare_task(job: _Job) -> TaskComparison:
    """Plan one task with every method (runs in a worker); raises what planning raises."""
    from planner.case import plan_case

    ref, s = job.ref, job.settings
    case = ref.load_case()
    w0, c0 = time.perf_counter(), time.process_time()
    res = plan_case(case, s.plan_settings())
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    order = {k: i for i, k in enumerate(METHOD_KEYS)}
    entries = tuple(sorted(res.comparison, key=lambda e: order.get(e.key, len(order))))
    jl = res.jerk_limited
    notes = list(res.notes)
    if res.toppra is not None:
        notes += list(res.toppra.notes)
    return TaskComparison(
        task=ref.name,
        source=ref.display,
        robot=str(case.robot_name),
        n_points=case.n_points,
        n_joints=case.n,
        limits_source=res.jerk_limits_source,
        entries=entries,
        plan_wall_s=wall,
        plan_cpu_s=cpu,
        jerk_limited_wall_s=None if jl is None else float(res.timings.get("jerk_limited", 0.0)),
        jerk_limited_cpu_s=None if jl is None else float(jl.cpu_s),
        jerk_limited_stage=None if jl is None else str(jl.stage),
        poly_planned_by=res.coupled.planned_by,
        notes=tuple(notes),
    )


@dataclass(frozen=True)
class SuiteFailure:
    """A task that could not be compared: ``task``, ``source``, ``error`` (one line)."""

    task: str
    source: str
    error: str


@dataclass(frozen=True)
class SuiteResult:
    """The suite: ``tasks`` (compared, in task order), ``failures``, ``settings``, ``layout``
    (``"1 process"``, ``"N processes"``, ``"dask <address>"``), ``wall_s`` of the whole run,
    ``cpu_s`` summed over the tasks' workers, ``load_average`` at the start and the end
    (1-minute, or ``None``), ``machine`` (CPU model, CPUs)."""

    tasks: tuple[TaskComparison, ...]
    failures: tuple[SuiteFailure, ...]
    settings: SuiteSettings
    layout: str
    wall_s: float
    cpu_s: float
    load_average: tuple[float | None, float | None] = (None, None)
    machine: dict[str, str | int] = field(default_factory=dict)

    @property
    def targets(self) -> tuple[TargetCheck, ...]:
        """:func:`check_targets` of every task."""
        return tuple(check_targets(t) for t in self.tasks)


def _load() -> float | None:
    import os

    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):  # pragma: no cover - not Unix
        return None


def run_suite(
    refs: Sequence[TaskRef] | None = None,
    settings: SuiteSettings | None = None,
    *,
    n_jobs: int = 1,
    dask_scheduler: str | None = None,
    progress: bool = False,
) -> SuiteResult:
    """Compare every method on every task (default :func:`default_tasks`), ``n_jobs`` local
    processes (-1: all cores) or on the Dask cluster at ``dask_scheduler``. A task that fails is
    a :class:`SuiteFailure`; the others are compared regardless."""
    from planner._machine import cpu_model, nproc
    from planner.parallel import available_cpus, run_items

    refs = default_tasks() if refs is None else list(refs)
    if not refs:
        raise InputError("the suite needs at least one task")
    names = [r.name for r in refs]
    if len(set(names)) != len(names):
        raise InputError("two tasks of the suite share a name: " + ", ".join(names))
    settings = settings or SuiteSettings()
    settings.validate()
    load0 = _load()
    t0 = time.perf_counter()
    outs = run_items(
        compare_task,
        [_Job(r, settings) for r in refs],
        keys=names,
        n_jobs=n_jobs,
        dask_scheduler=dask_scheduler,
        progress=progress,
        desc="suite tasks",
        # the longest tasks first (more waypoints, more joints), so no core idles at the end
        order=sorted(range(len(refs)), key=lambda i: -_cost(refs[i])),
    )
    wall = time.perf_counter() - t0
    if dask_scheduler:
        layout = f"dask {dask_scheduler}"
    else:
        jobs = available_cpus() if n_jobs == -1 else n_jobs
        jobs = min(jobs, len(refs))
        layout = f"{jobs} process{'es' if jobs > 1 else ''}"
    tasks = tuple(o.value for o in outs if o.ok)
    failures = tuple(
        SuiteFailure(task=refs[o.index].name, source=refs[o.index].display, error=str(o.error))
        for o in outs
        if not o.ok
    )
    return SuiteResult(
        tasks=tasks,
        failures=failures,
        settings=settings,
        layout=layout,
        wall_s=wall,
        cpu_s=float(sum(o.cpu_s for o in outs)),
        load_average=(load0, _load()),
        machine={"cpu": cpu_model(), "cpus": nproc()},
    )


def _cost(ref: TaskRef) -> float:
    """Rough relative cost of a task, from its file size (more waypoints, more bytes)."""
    try:
        return float(len(ref.source_bytes()))
    except OSError:
        return 0.0
