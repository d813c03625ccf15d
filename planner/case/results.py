"""Typed results of a planning run (SI units). JSON is made from them only in
:mod:`planner.report.json`.

* :class:`Case` -- one planning case: robot, ``(N, n)`` joint waypoints, limits, duration box.
* :class:`IKSummary` -- how the Cartesian waypoints were solved.
* :class:`TimingCheck` -- one shared timing checked for every joint (max-synchronised, coupled,
  manual), with its gap to the reference solver where known.
* :class:`PerJointResult` -- every joint's own optimum (the paper's Table 10).
* :class:`AblationResult` -- the optimizer ablation (the paper's Table 9, Figure 8).
* :class:`ComparisonEntry` -- one method of the comparison (3-5-3, jerk-limited, TOPP-RA,
  ruckig stopping at every waypoint).
* :class:`ClearanceCheck`, :class:`ClearanceReport` -- the certified clearance of the plan and
  of the other methods, when the task has obstacles or a ``[clearance]`` table.
* :class:`PlanResult` -- all of it, plus the planned trajectory and its samples.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.constraints.limits import JointLimits

__all__ = [
    "AblationResult",
    "AblationRow",
    "Case",
    "ClearanceCheck",
    "ClearanceReport",
    "ComparisonEntry",
    "IKSummary",
    "PaperReference",
    "PerJointResult",
    "Plan",
    "PlanResult",
    "PlanSamples",
    "TimingCheck",
    "ToppraComparison",
]

_Arr = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PaperReference:
    """The paper's numbers for the IRB 2600 case (paper joint convention, SI units), read from
    ``robots/irb2600/paper_case.toml``.

    ``table9`` row name -> (mean, std, best) (s); ``table9_tfho_claim`` the paper's TFHO mean and
    std (s) that a reproduction is measured against.
    """

    table7_m: _Arr  # (4, 3)
    table8_rad: _Arr  # (4, 6)
    table9: dict[str, dict[str, float]]  # name -> {mean, std, best} (s)
    table10_s: _Arr  # (6, 3)
    total_s: float
    manual_total_s: float
    reduction_percent: float


@dataclass(frozen=True, eq=False)
class IKSummary:
    """How the joint waypoints were obtained (``None`` fields: not applicable)."""

    method: str
    max_position_error_m: float | None = None
    max_orientation_error_rad: float | None = None
    max_deviation_from_table8_rad: float | None = None
    max_deviation_from_table7_m: float | None = None
    opw_max_difference_rad: float | None = None
    opw_solutions_per_point: tuple[int, ...] | None = None
    max_mapped_tool_position_difference_m: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form; optional fields appear only when set."""
        d: dict[str, Any] = {
            "method": self.method,
            "max_position_error_m": self.max_position_error_m,
            "max_orientation_error_rad": self.max_orientation_error_rad,
            "max_deviation_from_table8_rad": self.max_deviation_from_table8_rad,
        }
        for key in (
            "max_deviation_from_table7_m",
            "opw_max_difference_rad",
            "max_mapped_tool_position_difference_m",
        ):
            v = getattr(self, key)
            if v is not None:
                d[key] = v
        if self.opw_solutions_per_point is not None:
            d["opw_solutions_per_point"] = list(self.opw_solutions_per_point)
        return d


@dataclass(eq=False)
class Case:
    """One planning case.

    Attributes
    ----------
    name: case label. robot: the :class:`planner.Robot` the waypoints belong to.
    robot_name: its name. limits_preset: ``"paper"``, ``"datasheet"`` or ``"file"``.
    waypoints: ``(N, n)`` rad, rows are points. limits: :class:`JointLimits` of the n joints.
    bounds: ``(N-1, 2)`` duration box (s). manual: ``(N-1,)`` s, the hand-picked baseline
    (the paper's; ``None`` for a task file without ``[search] manual_durations_s``).
    ik: :class:`IKSummary` or ``None`` for joint-space input.
    targets: ``(N, 3)`` target tool positions (m) when Cartesian, else ``None``.
    paper: the paper's numbers (IRB 2600 case only).
    notes: sentences the report must carry (assumed limits, mappings, fall-backs).
    ablation_joint: 0-based joint of the ablation (joint 1 in the paper).
    timings: seconds spent building the case (``"ik"``).
    waypoints_paper_convention: ``(N, n)`` the same points in the paper's joint convention
        (datasheet preset only).
    method: the trajectory family asked for (``"auto"``, ``"353"``, ``"jerk-limited"``).
    torque_limits: ``(n,)`` N m when the plan must keep torque limits, else ``None``;
        torque_source says where they come from (:mod:`planner.case.torque`).
    obstacles: fixed obstacles (:class:`planner.kinematics.collision.Obstacle`) of the task.
    clearance: its :class:`planner.case.obstacles.ClearanceSpec` (margin, self-collision), or
        ``None``: no clearance check.
    checker: the :class:`planner.kinematics.collision.CollisionChecker` of both (``None``
        without); the waypoints are checked against it when the case is made.
    route: the :class:`planner.route.RouteResult` when OMPL added via points (then
        ``waypoints`` holds the user's waypoints and the via points, ``route.is_via`` says
        which), else ``None``.
    constraint_specs: hook key -> configuration of the constraint hooks
        (:mod:`planner.case.hooks`) the case uses beyond torque and clearance (e.g.
        ``"tcp_speed"``); set from the task file, or by hand before planning.
    """

    name: str
    robot: Any
    robot_name: str
    limits_preset: str
    waypoints: _Arr
    limits: JointLimits
    bounds: _Arr
    manual: _Arr | None
    ik: IKSummary | None = None
    targets: _Arr | None = None
    paper: PaperReference | None = None
    notes: list[str] = field(default_factory=list)
    ablation_joint: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    waypoints_paper_convention: _Arr | None = None
    method: str = "auto"
    source: str = ""
    torque_limits: _Arr | None = None
    torque_source: str = ""
    obstacles: tuple = ()
    clearance: Any = None
    checker: Any = None
    route: Any = None
    constraint_specs: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.waypoints.shape[1])

    @property
    def n_points(self) -> int:
        """Number of waypoints N."""
        return int(self.waypoints.shape[0])

    @property
    def lower(self) -> float:
        """Smallest lower bound of the box (s)."""
        return float(self.bounds[:, 0].min())

    @property
    def upper(self) -> float:
        """Largest upper bound of the box (s)."""
        return float(self.bounds[:, 1].max())


@dataclass(frozen=True, eq=False)
class TimingCheck:
    """A shared timing checked for every joint.

    ``durations`` ``(N-1,)`` s, ``total_s``, ``feasible`` (every limit of every joint),
    ``peak_velocity`` / ``peak_acceleration`` / ``peak_jerk`` ``(n,)`` exact peaks, ``binding``
    the joint limits at their limit. For the coupled plan also: ``reference_total_s`` and
    ``reference_durations`` of the reference solver, ``planned_by`` (which stage gave the
    timing: the optimizer, its local polish, or the reference solver) and ``note``.
    """

    durations: _Arr
    total_s: float
    feasible: bool
    peak_velocity: _Arr | None = None
    peak_acceleration: _Arr | None = None
    peak_jerk: _Arr | None = None
    binding: tuple[str, ...] = ()
    reference_total_s: float | None = None
    reference_durations: _Arr | None = None
    optimizer_total_s: float | None = None
    planned_by: str | None = None
    note: str | None = None

    @property
    def gap_to_reference_s(self) -> float | None:
        """``total_s - reference_total_s`` (s) when the reference is known."""
        if self.reference_total_s is None:
            return None
        return float(self.total_s - self.reference_total_s)


@dataclass(frozen=True, eq=False)
class PerJointResult:
    """Every joint's own time-optimal timing: ``durations`` ``(n, N-1)`` s (the optimizer's),
    ``reference_totals`` ``(n,)`` and ``reference_durations`` ``(n, N-1)`` of the reference
    solver, ``fallback`` the joints where the optimizer found nothing feasible (the reference's
    timing is used)."""

    durations: _Arr
    reference_totals: _Arr
    reference_durations: _Arr
    fallback: tuple[int, ...] = ()

    @property
    def totals(self) -> _Arr:
        """``(n,)`` total per joint (s)."""
        return self.durations.sum(axis=1)


@dataclass(frozen=True, eq=False)
class AblationRow:
    """One algorithm of the ablation over its runs (s): ``best``, ``mean``, ``std`` of the
    feasible runs (``None`` if none), ``values`` per run (NaN when infeasible),
    ``evaluations_to_optimum`` (median evaluations until within the tolerance of the
    reference optimum; ``None`` if fewer than half the runs get there)."""

    algorithm: str
    options: dict[str, Any]
    best: float | None
    mean: float | None
    std: float | None
    infeasible_runs: int
    values: tuple[float, ...]
    evaluations_to_optimum: float | None = None


@dataclass(frozen=True, eq=False)
class AblationResult:
    """The optimizer ablation on one joint (Table 9, Figure 8).

    ``rows`` name -> :class:`AblationRow` (empty when skipped), ``curves`` name -> per run
    ``(nfev (k,), best-so-far (k,))``, ``reference_optimum_s`` the joint's reference optimum,
    ``joint`` 1-based.
    """

    runs: int
    max_fes: int
    pop_size: int
    joint: int
    objective: str
    rows: dict[str, AblationRow]
    curves: dict[str, list[tuple[_Arr, _Arr]]]
    reference_optimum_s: float | None
    reach_tolerance_s: float
    wall_s: float = 0.0


@dataclass(frozen=True, eq=False)
class ToppraComparison:
    """TOPP-RA retimings of the plan's own path and of a cubic spline through the waypoints,
    and the limits they used (``acceleration_source`` says where the acceleration limits came
    from)."""

    same_path: Any | None
    spline_path: Any | None
    velocity_limits: _Arr
    acceleration_limits: _Arr
    acceleration_source: str
    plan_peak_velocity: _Arr
    plan_peak_acceleration: _Arr
    plan_peak_jerk: _Arr
    notes: tuple[str, ...] = ()
    same_path_compute_s: float = 0.0
    spline_compute_s: float = 0.0


@dataclass(frozen=True, eq=False)
class ComparisonEntry:
    """One method of the comparison, on the same waypoints and limits.

    ``key`` (``"poly"``, ``"jerk_limited"``, ``"ruckig_stop"``, ``"toppra_same_path"``,
    ``"toppra_spline"``, ...), ``label``, ``total_s``, peak ratios to the limits (max over
    joints; ``None`` where the limit is not given), ``max_acceleration_jump`` (rad/s^2; 0 for a
    motion with continuous acceleration), ``jerk_bounded``, ``compute_s``, ``feasible`` and a
    ``note``.
    """

    key: str
    label: str
    total_s: float
    velocity_ratio: float | None
    acceleration_ratio: float | None
    jerk_ratio: float | None
    max_acceleration_jump: float
    jerk_bounded: bool
    compute_s: float
    feasible: bool = True
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "method": self.key,
            "label": self.label,
            "total_s": self.total_s,
            "peak_velocity_ratio": self.velocity_ratio,
            "peak_acceleration_ratio": self.acceleration_ratio,
            "peak_jerk_ratio": self.jerk_ratio,
            "max_acceleration_jump_rad_s2": self.max_acceleration_jump,
            "jerk_bounded": self.jerk_bounded,
            "compute_s": self.compute_s,
            "feasible": self.feasible,
            "note": self.note,
        }


@dataclass(frozen=True, eq=False)
class ClearanceCheck:
    """The clearance of one motion of the comparison.

    ``key`` and ``label`` as in :class:`ComparisonEntry`; ``result`` the checker's
    :class:`planner.kinematics.collision.ClearanceResult` (closest pair, its time, the closest
    points, the lower bound); ``certified``: the bound uses the trajectory's exact peak speeds
    and accelerations (True), or only speeds and accelerations taken from samples (TOPP-RA's
    retimings, False); ``compute_s`` wall time (s).
    """

    key: str
    label: str
    result: Any
    certified: bool
    compute_s: float

    @property
    def keeps_margin(self) -> bool:
        """True when the bound proves every instant clear (margin kept, no self contact)."""
        return bool(self.result.clear)


@dataclass(frozen=True, eq=False)
class ClearanceReport:
    """Clearance of a case with obstacles (SI units).

    ``margin`` (m) robot-obstacle pairs keep; ``obstacles``; ``self_collision``; ``n_pairs`` and
    ``n_self_pairs`` checked pairs; ``constraint`` the constraint's one-line description;
    ``plan`` the certified check of the returned plan (``result.clear`` is True: a plan either
    keeps the margin or is not returned); ``methods`` the other motions of the comparison;
    ``unconstrained_total_s`` and ``unconstrained`` the polynomial family's optimum without the
    clearance constraint and its clearance (what the obstacle costs, and whether the
    constraint was active); ``constraint_s`` wall time (s) of the constrained searches;
    ``notes`` sentences for the report.
    """

    margin: float
    obstacles: tuple
    self_collision: bool
    n_pairs: int
    n_self_pairs: int
    constraint: str
    plan: ClearanceCheck
    methods: tuple[ClearanceCheck, ...] = ()
    unconstrained_total_s: float | None = None
    unconstrained: Any = None
    constraint_s: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def active(self) -> bool:
        """True when the unconstrained optimum breaks the margin (the constraint shaped the
        polynomial plan)."""
        return self.unconstrained is not None and not bool(self.unconstrained.clear)


@dataclass(frozen=True, eq=False)
class PlanSamples:
    """The plan sampled with its knots: ``t`` ``(T,)`` s, ``q``, ``qd``, ``qdd``, ``qddd``
    ``(T, n)``, tool positions ``ee`` ``(T, 3)`` m and at the waypoints ``ee_knots`` ``(N, 3)``."""

    t: _Arr
    q: _Arr
    qd: _Arr
    qdd: _Arr
    qddd: _Arr
    ee: _Arr
    ee_knots: _Arr

    @property
    def step_s(self) -> float:
        """Largest sample step (s)."""
        return float(np.max(np.diff(self.t))) if self.t.size > 1 else 0.0


@dataclass(frozen=True, eq=False)
class Plan:
    """One family's plan of a case: ``family`` (its :attr:`planner.families.Family.name`),
    ``trajectory`` (a :class:`planner.trajectory.protocols.Trajectory`), ``total_s`` (s),
    ``feasible`` (every limit of the case holds) and ``detail`` (the family's own record: the
    polynomial family's :class:`TimingCheck`, the jerk-limited family's
    :class:`planner.timing.knot_states.JerkLimitedPlan`)."""

    family: str
    trajectory: Any
    total_s: float
    feasible: bool
    detail: Any = None

    @property
    def segment_durations(self) -> _Arr:
        """``(N-1,)`` segment durations (s)."""
        return np.asarray(self.trajectory.segment_durations, dtype=float)


@dataclass(eq=False)
class PlanResult:
    """Everything the report, the figures and trajectory.csv are made of (SI units).

    ``trajectory`` is the PLAN (``plan_name`` says which family: ``"synchronized_coupled"``,
    the polynomial family, or ``"jerk_limited"``) and ``samples`` its samples;
    ``poly_trajectory`` is always the polynomial plan (the paper's form); ``jerk_limited`` the
    :class:`planner.timing.knot_states.JerkLimitedPlan` (or ``None``), ``ruckig_stop`` ruckig
    stopping at every waypoint, both under ``jerk_limits`` (``jerk_limits_source`` says where
    their acceleration and jerk limits came from); ``method_reason`` why the plan's family was
    chosen. ``torque``: the torque-limited planning (:class:`planner.case.torque.TorquePlan`,
    ``None`` without torque limits); ``dynamics``: torques, energy and closed-loop tracking of
    every plan (:class:`planner.case.dynamics.DynamicsReport`, ``None`` when not computed).

    :attr:`plans` (family name -> :class:`Plan`) is what is stored; ``coupled`` and
    ``poly_trajectory`` (the polynomial family's :class:`Plan`: its ``detail`` and
    ``trajectory``) and ``jerk_limited`` (the jerk-limited family's ``detail``) are
    constructor arguments and read/write views of it.
    """

    case: Case
    algorithm: str
    objective: str
    seed: int
    max_fes: int
    pop_size: int
    per_joint: PerJointResult | None
    sync_max: TimingCheck | None
    coupled: InitVar[TimingCheck]
    manual: TimingCheck | None
    ablation: AblationResult
    toppra: ToppraComparison | None
    trajectory: Any
    samples: PlanSamples
    timings: dict[str, float]
    plan_name: str = "synchronized_coupled"
    method_reason: str = ""
    comparison: list[ComparisonEntry] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    poly_trajectory: InitVar[Any] = None
    jerk_limited: InitVar[Any] = None
    ruckig_stop: Any = None
    jerk_limits: JointLimits | None = None
    jerk_limits_source: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    torque: Any = None
    dynamics: Any = None
    #: the certified clearance (a :class:`ClearanceReport`) when the case has obstacles
    clearance: ClearanceReport | None = None
    #: the settings it was planned with (:class:`planner.case.settings.PlanSettings`)
    settings: Any = None
    #: what each constraint hook reported (:mod:`planner.case.constraint_hooks`), by hook key
    constraint_reports: dict[str, Any] = field(default_factory=dict)
    #: the ablation still running (``plan_case(..., defer_ablation=True)``), else ``None``
    pending_ablation: Any = field(default=None, repr=False)

    #: every family's plan, by family name (``"353"``, ``"jerk-limited"``; a family that did
    #: not run is absent): the stored source of truth of :attr:`coupled`,
    #: :attr:`poly_trajectory` and :attr:`jerk_limited`, which read and write it
    plans: dict[str, Plan] = field(default_factory=dict)

    def __post_init__(self, coupled: TimingCheck, poly_trajectory: Any, jerk_limited: Any) -> None:
        if not self.plans:
            self._set_poly(poly_trajectory, coupled)
            self._set_jerk_limited(jerk_limited)

    def _set_poly(self, trajectory: Any, check: TimingCheck | None) -> None:
        from planner.families import POLYNOMIAL

        if trajectory is None and check is None:
            self.plans.pop(POLYNOMIAL.name, None)
            return
        total = float(trajectory.duration) if trajectory is not None else float(check.total_s)
        feasible = bool(check.feasible) if check is not None else True
        self.plans[POLYNOMIAL.name] = Plan(POLYNOMIAL.name, trajectory, total, feasible, check)

    def _set_jerk_limited(self, jl: Any) -> None:
        from planner.families import JERK_LIMITED

        if jl is None:
            self.plans.pop(JERK_LIMITED.name, None)
        else:
            self.plans[JERK_LIMITED.name] = Plan(
                JERK_LIMITED.name, jl.trajectory, float(jl.total_s), True, jl
            )

    @property
    def family(self) -> str:
        """The name of the family that planned (:attr:`plan_name` as a family name)."""
        from planner.families import family_of_plan

        return family_of_plan(self.plan_name).name

    @property
    def plan(self) -> Plan:
        """The plan returned (:attr:`trajectory`) as a :class:`Plan`."""
        return self.plans[self.family]

    @property
    def plan_total_s(self) -> float:
        """Duration of the planned trajectory (s)."""
        return float(self.trajectory.duration)

    def finish_ablation(self, progress: Any = None) -> AblationResult:
        """Wait for a deferred ablation and store it in :attr:`ablation` (no-op otherwise)."""
        runner, self.pending_ablation = self.pending_ablation, None
        if runner is not None:
            try:
                self.ablation = runner.collect(progress)
            finally:
                runner.close()
            if runner.jobs:
                self.timings["ablation"] = float(self.ablation.wall_s)
            if runner.stalled_runs:
                self.notes.append(
                    f"An ablation worker process died or stalled; {runner.stalled_runs} of its "
                    f"{len(runner.jobs)} runs were done in the planning process instead (same "
                    "seeds, same numbers)."
                )
        return self.ablation

    def close(self) -> None:
        """Stop a deferred ablation that will not be collected (errors, Ctrl-C)."""
        runner, self.pending_ablation = self.pending_ablation, None
        if runner is not None:
            runner.close()



def _view(name: str, attr: str, setter: Any, doc: str) -> property:
    """A read/write view of ``plans[name].<attr>`` (``None`` when the family is absent)."""

    def get(res: PlanResult) -> Any:
        p = res.plans.get(name)
        return None if p is None else getattr(p, attr)

    return property(get, setter, doc=doc)


def _poly(res: PlanResult, attr: str) -> Any:
    p = res.plans.get("353")
    return None if p is None else getattr(p, attr)


# views of PlanResult.plans (and constructor arguments: dataclass InitVars); "353" and
# "jerk-limited" are planner.families.POLYNOMIAL.name / JERK_LIMITED.name
PlanResult.coupled = _view(  # type: ignore[assignment]
    "353", "detail", lambda r, c: r._set_poly(_poly(r, "trajectory"), c),
    "The polynomial plan's :class:`TimingCheck`.",
)  # fmt: skip
PlanResult.poly_trajectory = _view(  # type: ignore[assignment]
    "353", "trajectory", lambda r, t: r._set_poly(t, _poly(r, "detail")),
    "The polynomial plan's trajectory.",
)  # fmt: skip
PlanResult.jerk_limited = _view(  # type: ignore[assignment]
    "jerk-limited", "detail", PlanResult._set_jerk_limited,
    "The jerk-limited family's :class:`planner.timing.jerk_limited.JerkLimitedPlan`.",
)  # fmt: skip


def finite_or_none(x: float | None) -> float | None:
    """``x`` as a float, ``None`` for ``None`` or non-finite values."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None
