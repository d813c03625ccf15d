"""Plan a case: the pipeline as library functions, each stage a call into its own package.

Stages (each timed, see :attr:`PlanResult.timings`):

1. **reference** -- feasibility first: :func:`planner.timing.reference_optimum` of the coupled
   duration problem (all joints share the N-1 durations) and of every joint's own problem.
2. **per_joint** -- every joint's time-optimal durations with the chosen optimizer (the
   paper's Table 10), each with its gap to the reference.
3. **synchronize** -- the paper's max-per-segment synchronisation (re-checked for every joint)
   and the coupled problem: the optimizer's best timing, polished locally, or the reference's
   where that is shorter (the report says which planned).
4. **manual** -- the hand-picked baseline (the paper's 4 s per segment; a task file's only when
   it gives ``[search] manual_durations_s``).
5. **ablation** -- FHO, Tent-FHO, TFHO on one joint (:mod:`planner.case.ablation`).
6. **toppra** -- TOPP-RA retiming of the plan's own path and of a cubic spline (optional; a
   path TOPP-RA cannot retime is skipped with a note, never fails the plan).
7. **sample** -- the plan sampled at <= 10 ms with the knots, the tool path by FK.

Objective (``objective=``): ``"scaled"`` (default) or ``"penalty"`` (the paper's procedure as
written): see :mod:`planner.objectives`. Both have the same minimiser; with the scaled form every
optimizer reaches the reference optimum. The ablation (Table 9) keeps the paper's penalty form by
default (``ablation_objective=``), where the optimizers really differ.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from planner._machine import planning_call
from planner.case.ablation import AblationRunner
from planner.case.hooks import HookContext, PlanConstraint, case_hooks
from planner.case.paper import solve_ik_chain
from planner.case.progress import start_phase, step
from planner.case.results import (
    Case,
    ClearanceCheck,
    ClearanceReport,
    ComparisonEntry,
    IKSummary,
    PerJointResult,
    PlanResult,
    PlanSamples,
    TimingCheck,
    ToppraComparison,
)
from planner.case.settings import DEFAULTS, PlanSettings
from planner.case.waypoints import METHODS, WaypointSpec
from planner.constraints import Constraint
from planner.constraints.limits import JointLimits
from planner.errors import InfeasibleError, InputError, PlannerError
from planner.families import JERK_LIMITED, POLYNOMIAL, family, family_of_plan, resolve_family
from planner.objectives import OBJECTIVES
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import default_box, poly_trajectory
from planner.timing.reference import polish_timing
from planner.trajectory.piecewise import family_name

__all__ = [
    "CLEARANCE_OPTIMIZER_FES",
    "CLEARANCE_REFERENCE",
    "closest_approach",
    "closest_approach_at",
    "METHODS",
    "OBJECTIVES",
    "SAMPLE_DT",
    "case_constraints",
    "case_from_spec",
    "check_timing",
    "plan_case",
]

#: Sample step of the written trajectory (s); the knots are added.
SAMPLE_DT = 0.01
#: Totals closer than this (s) are the same for the report's words ("shorter" only beyond it).
TIE_TOL_S = 1e-6

Progress = Callable[[str, int], Any]

#: Settings of the reference solver on the coupled problem WITH the clearance constraint (each
#: evaluation samples the arm against the obstacles, ~1000 x the cost of the kinematic limits):
#: fewer Sobol starts, generations and pattern-search iterations than the kinematic default.
CLEARANCE_REFERENCE: dict[str, int] = {
    "n_sobol": 64,
    "de_maxiter": 20,
    "n_local": 2,
    "local_iter": 30,
}
#: Optimizer evaluations of the coupled problem when the clearance constraint is active (each
#: one samples the arm against the obstacles; the reference solver's optimum bounds the plan).
CLEARANCE_OPTIMIZER_FES = 1500
#: Looseness (m) of the certified re-check of the plan (the comparison's motions: 10 mm).
PLAN_CLEARANCE_TOL = 0.002
OTHER_CLEARANCE_TOL = 0.01


# ------------------------------------------------------------------------------------------
# Cases from a task file
# ------------------------------------------------------------------------------------------
def case_from_spec(robot: Any, spec: WaypointSpec, robot_name: str | None = None) -> Case:
    """A planning case for any robot from a parsed waypoint (task) file.

    Joint waypoints are checked against the robot's joint count and position limits; Cartesian
    ones are solved by DLS IK (the first from ``spec.seed`` or the middle of the joint range,
    the next ones from the previous solution, so one arm configuration is kept).

    Raises :class:`planner.errors.IKError` for an unreachable Cartesian waypoint and
    :class:`InputError` for joint waypoints of the wrong size or outside the robot's range.
    """
    t0 = time.perf_counter()
    nq = int(robot.nq)
    notes: list[str] = []
    ik = None
    targets = None
    lo, up = np.asarray(robot.lower, dtype=float), np.asarray(robot.upper, dtype=float)
    if spec.kind == "joint":
        W = np.asarray(spec.joints, dtype=float)
        if W.shape[1] != nq:
            raise InputError(
                f"{spec.source}: [waypoints] has {W.shape[1]} joint values per row; robot "
                f"{robot.name} has {nq} joints"
            )
        bad = np.argwhere((W < lo - 1e-9) | (W > up + 1e-9))
        if bad.size:
            r, j = (int(v) for v in bad[0])
            raise InputError(
                f"{spec.source}: waypoint {r + 1} joint {j + 1} = {W[r, j]:.6g} rad is outside "
                f"the robot's range [{lo[j]:.6g}, {up[j]:.6g}] rad"
            )
    else:
        seed = spec.seed
        if seed is not None and seed.shape != (nq,):
            raise InputError(
                f"{spec.source}: [waypoints] seed has {seed.shape[0]} values; robot {robot.name} "
                f"has {nq} joints"
            )
        if seed is None:
            # the documented default: the middle of each joint's range (inside +-pi)
            seed = np.clip(0.5 * (np.maximum(lo, -np.pi) + np.minimum(up, np.pi)), lo, up)
        n_pts = spec.positions.shape[0]
        if spec.rotations is not None:
            T = np.tile(np.eye(4), (n_pts, 1, 1))
            T[:, :3, :3] = spec.rotations
            T[:, :3, 3] = spec.positions
            tg = list(T)
            position_only = False
        else:
            tg = list(spec.positions)
            position_only = True
            notes.append("Cartesian waypoints without orientations: position-only IK.")
        seeds: list[np.ndarray | None] = [seed] + [None] * (n_pts - 1)
        W, results = solve_ik_chain(robot, tg, seeds, position_only)
        fk = np.array([robot.fk(q) for q in W])
        ik = IKSummary(
            method="DLS (Pinocchio), chained from the previous waypoint",
            max_position_error_m=float(
                np.linalg.norm(fk[:, :3, 3] - spec.positions, axis=1).max()
            ),
            max_orientation_error_rad=float(max(r.orientation_error for r in results)),
        )
        targets = np.asarray(spec.positions, dtype=float)
    lim_arr = spec.limit_arrays(nq)
    velocity, clip_note = clip_to_robot_velocity(robot, lim_arr["velocity"], spec.source)
    if clip_note is not None:
        notes.append(clip_note)
    limits = JointLimits(
        lower=lo,
        upper=up,
        velocity=velocity,
        acceleration=lim_arr["acceleration"],
        jerk=lim_arr["jerk"],
        n=nq,
    )
    checker = _waypoint_checker(robot, spec, W)
    n_seg = W.shape[0] - 1
    if spec.upper is None:
        bounds = default_box(W, limits, spec.lower)
    else:
        bounds = np.tile([spec.lower, spec.upper], (n_seg, 1))
    # the hand-picked baseline is the paper's study; a task file has one only when it gives it
    manual = (
        None if spec.manual_durations is None else np.asarray(spec.manual_durations, dtype=float)
    )
    torque, torque_source = _spec_torque(robot, spec)
    case = Case(
        name=spec.name or robot.name,
        robot=robot,
        robot_name=robot_name or robot.name,
        limits_preset="file",
        waypoints=W,
        limits=limits,
        bounds=bounds,
        manual=manual,
        ik=ik,
        targets=targets,
        notes=notes,
        method=spec.method,
        source=spec.source,
        torque_limits=torque,
        torque_source=torque_source,
        obstacles=tuple(spec.obstacles),
        clearance=spec.clearance,
        checker=checker,
        constraint_specs=dict(spec.constraint_specs),
    )
    for hook in case_hooks(case):
        hook.check_case(spec)
    if torque is not None:
        from planner.case.torque import check_torque_waypoints

        check_torque_waypoints(case)
    case.timings["ik"] = time.perf_counter() - t0
    return case


#: The start of the note :func:`clip_to_robot_velocity` writes (the CLI also prints it).
VELOCITY_CLIP_NOTE = "The task's velocity limit is above the robot's own"


def clip_to_robot_velocity(
    robot: Any, velocity: np.ndarray, source: str = "the task"
) -> tuple[np.ndarray, str | None]:
    """The task's velocity limits ``(nq,)`` rad/s, clipped to the robot's own (its URDF / DH
    ``velocity``; a joint without one, 0 or not finite, keeps the task's value), and the note
    naming every clipped joint with both values (``None`` when nothing is clipped). A plan then
    keeps both limits: the task's where it is lower, the robot's where it is."""
    v = np.asarray(velocity, dtype=float)
    urdf_v = np.asarray(getattr(robot, "velocity_limits", np.full(v.shape, np.inf)), dtype=float)
    known = np.isfinite(urdf_v) & (urdf_v > 0)
    over = np.flatnonzero(known & (v > urdf_v * (1 + 1e-9)))
    if not over.size:
        return v, None
    names = list(getattr(robot, "joint_names", [])) or [f"q{j + 1}" for j in range(v.size)]
    out = v.copy()
    out[over] = urdf_v[over]
    note = (
        f"{VELOCITY_CLIP_NOTE} for joint(s) "
        + ", ".join(
            f"{j + 1} {names[j]} ({v[j]:.6g} rad/s in {source} > {urdf_v[j]:.6g} rad/s of "
            f"{getattr(robot, 'name', 'the robot')})"
            for j in over
        )
        + ": the plan uses the robot's limit there (a motion within both)."
    )
    return out, note


def _spec_torque(robot: Any, spec: WaypointSpec) -> tuple[np.ndarray | None, str]:
    """The task file's torque limits (``[limits] torque_nm`` / ``torque = "robot"``)."""
    if spec.torque is None:
        return None, ""
    from planner.case.torque import resolve_torque_limits

    value = spec.torque if isinstance(spec.torque, str) else spec.torque_array(int(robot.nq))
    where = "[limits] torque_nm of the task file"
    if isinstance(value, str):
        where = '[limits] torque = "robot" of the task file'
    return resolve_torque_limits(robot, value, where)


def _waypoint_checker(robot: Any, spec: WaypointSpec, W: np.ndarray) -> Any:
    """The collision checker of the task's ``[[obstacles]]`` and ``[clearance]`` (``None``
    without), with every waypoint checked against it (:class:`planner.errors.CollisionError`
    naming the waypoint and the obstacle or links)."""
    if spec.clearance is None:
        return None
    from planner.kinematics.collision import check_waypoints_clear

    try:
        checker = spec.clearance.checker(robot, spec.obstacles)
        check_waypoints_clear(checker, W)
    except InputError as exc:
        raise type(exc)(f"{spec.source}: {exc}") from None
    return checker


def case_constraints(case: Case, pareto: bool = False) -> list[Constraint]:
    """The constraints of ``case`` beyond its joint limits, for the timing problems of both
    families: every active constraint hook's (:mod:`planner.case.hooks`: the certified
    clearance when the case has obstacles or a ``[clearance]`` table, ...); ``pareto``: only
    the hooks that join the Pareto problem."""
    return [
        c for h in case_hooks(case) if h.in_pareto or not pareto for c in h.constraints()
    ]


# ------------------------------------------------------------------------------------------
# Helpers
# ------------------------------------------------------------------------------------------
def _child_seed(*entropy: int) -> int:
    return int(np.random.SeedSequence(list(entropy)).generate_state(1)[0])


def check_timing(
    case: Case,
    durations: np.ndarray,
    reference: Any = None,
    **extra: Any,
) -> TimingCheck:
    """A shared timing ``(N-1,)`` checked for every joint of ``case`` (the box is not part of
    ``feasible``); ``reference`` (a :class:`planner.timing.ReferenceResult`) adds its total."""
    d = np.asarray(durations, dtype=float)
    rep = DurationProblem(
        case.waypoints, case.limits, case.bounds, constraints=case_constraints(case)
    ).report(d[None, :], include_box=False)
    pk = rep.peaks
    return TimingCheck(
        durations=d.copy(),
        total_s=float(d.sum()),
        feasible=bool(rep.feasible[0]),
        peak_velocity=None if pk.qd is None else pk.qd[0].copy(),
        peak_acceleration=None if pk.qdd is None else pk.qdd[0].copy(),
        peak_jerk=None if pk.qddd is None else pk.qddd[0].copy(),
        binding=tuple(rep.binding[0]),
        reference_total_s=None if reference is None else float(reference.total_s),
        reference_durations=None if reference is None else reference.durations.copy(),
        **extra,
    )


def _optimize(
    problem: DurationProblem,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    seed: int,
    **options: Any,
) -> tuple[np.ndarray, Any]:
    """Minimise one duration problem; return ``(durations (N-1,), OptimizeResult)``."""
    from planner.optimize import minimize

    res = minimize(
        problem,
        problem.bounds,
        algorithm=algorithm,
        pop_size=pop_size,
        max_fes=max_fes,
        seed=seed,
        **options,
    )
    return problem.decode(res.x), res


def _full_check(case: Case, extra: list[Constraint]) -> Callable[[np.ndarray], bool] | None:
    """``check(durations) -> bool``: a timing keeps the case's extra constraints on EVERY
    piece (the lazy search sees only its active pieces); ``None`` without extra constraints."""
    if not extra:
        return None
    problem = DurationProblem(case.waypoints, case.limits, case.bounds, constraints=extra)
    return lambda d: _feasible(problem, np.asarray(d, dtype=float))


def _feasible(problem: DurationProblem, d: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(d)) and problem.is_feasible(d[None, :])[0])


# ------------------------------------------------------------------------------------------
# The pipeline
# ------------------------------------------------------------------------------------------
@planning_call
def plan_case(
    case: Case,
    settings: PlanSettings | None = None,
    *,
    progress: Progress | None = None,
    **legacy: Any,
) -> PlanResult:
    """Run the stages of the module docstring on ``case``.

    Parameters
    ----------
    case: from :func:`planner.case.load_paper_case` or :func:`case_from_spec`.
    settings: a :class:`planner.case.settings.PlanSettings` (default: its defaults); every
        field of it can also be given as a keyword (``plan_case(case, max_fes=600)``), applied
        on top of ``settings``. The fields (see :class:`PlanSettings` for all):
        ``algorithm``, ``max_fes``, ``pop_size``, ``runs`` (ablation runs, 0 skips it),
        ``seed``, ``objective`` (``"scaled"`` / ``"penalty"``), ``n_jobs`` (ablation
        processes), ``toppra``, ``defer_ablation`` (return while the ablation still runs;
        :meth:`PlanResult.finish_ablation` waits for it, :meth:`PlanResult.close` drops it),
        ``ablation_objective``, ``method`` (a family of :mod:`planner.families`:
        ``"353"``, ``"jerk-limited"``, or ``"auto"``: jerk-limited when the case has
        acceleration and jerk limits; default ``case.method``), ``jerk_limited`` (also plan the
        jerk-limited family and ruckig stopping at every waypoint for the comparison),
        ``per_joint`` (the paper's Table 10 and max-synchronisation; default: the paper's case
        only), ``dynamics``, ``closed_loop``, ``closed_loop_model_error``. Also ``route``:
        ``"auto"`` (default: when the clearance proves a segment blocked, OMPL adds via points
        and the case is planned through them, :mod:`planner.case.routing`) or ``"off"``, and
        ``route_settings`` (a :class:`planner.route.RouteSettings`).
    progress: ``callback(phase, steps_done)`` for progress bars.

    With ``case.torque_limits`` the plans keep those torque limits (:mod:`planner.case.torque`);
    every constraint hook of :mod:`planner.case.constraint_hooks` active on the case is planned
    with too. Runs with one BLAS thread (:func:`planner._machine.one_blas_thread`: faster for
    its small linear algebra, and the same sums as a batch worker's), after
    :func:`planner._machine.keep_freed_memory` (glibc keeps freed memory for the next call).

    Raises
    ------
    InfeasibleError: no timing in the box satisfies the limits (the message names the binding
        joint limits).
    InputError: a bad setting (one line naming it).
    """
    route = legacy.pop("route", "auto")
    route_settings = legacy.pop("route_settings", None)
    if isinstance(settings, str):  # the old positional ``algorithm``
        legacy = {"algorithm": settings, **legacy}
        settings = None
    if settings is not None and not isinstance(settings, PlanSettings):
        raise InputError(f"settings must be a PlanSettings, got {type(settings).__name__}")
    s = PlanSettings.from_kwargs(settings, **legacy) if legacy else (settings or DEFAULTS)
    s.validate()
    if route != "off":  # plan_routed checks the value (planner.case.routing)
        from planner.case.routing import plan_routed

        return plan_routed(
            lambda c: _plan(c, s, progress), case, route, route_settings, s.method, progress
        )
    return _plan(case, s, progress)


def _plan(case: Case, s: PlanSettings, progress: Progress | None) -> PlanResult:
    """:func:`plan_case` with validated settings."""
    algorithm, max_fes, pop_size, runs, seed = s.algorithm, s.max_fes, s.pop_size, s.runs, s.seed
    objective, n_jobs, toppra, jerk_limited = s.objective, s.n_jobs, s.toppra, s.jerk_limited
    method = case.method if s.method is None else s.method
    try:
        method = "auto" if method == "auto" else family(method).name
    except InputError:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}") from None
    lim = case.limits
    has_aj = JERK_LIMITED.available(lim)
    if method == JERK_LIMITED.name and not has_aj:
        missing = JERK_LIMITED.missing(lim)
        raise InputError(
            f"the jerk-limited planner needs acceleration and jerk limits per joint; "
            f"{' and '.join(missing)} not given (add [limits] acceleration_deg_s2 / jerk_deg_s3 "
            "or _rad_s2 / _rad_s3 to the task file, or use --family 353)"
        )
    timings = dict(case.timings)
    notes: list[str] = []
    W, lim, box = case.waypoints, case.limits, case.bounds
    n = case.n

    do_per_joint = (case.paper is not None) if s.per_joint is None else bool(s.per_joint)
    wanted = set(range(n)) if do_per_joint else ({case.ablation_joint} if runs > 0 else set())

    # ---- feasibility first: the reference optimum of the coupled problem -------------------
    t0 = time.perf_counter()
    start_phase(progress, "reference", 1 + len(wanted))
    kinematic_problem = DurationProblem(W, lim, box, objective=objective)
    coupled_ref = reference_optimum(kinematic_problem)
    if not coupled_ref.feasible:
        raise InfeasibleError.from_search(
            f"no timing in the box [{case.lower:g}, {case.upper:g}] s satisfies the limits for "
            "all joints",
            coupled_ref.min_violation,
            coupled_ref.least_violating,
            list(coupled_ref.binding),
        )
    coupled_problem, unconstrained = kinematic_problem, coupled_ref
    hooks = case_hooks(case)
    want_jl = resolve_family(method, lim) is JERK_LIMITED
    ctx = HookContext(settings=s, timings=timings, notes=notes, unconstrained=unconstrained,
                      allow_infeasible=want_jl, progress=progress)  # fmt: skip
    extra = [c for h in hooks for c in h.constraints()]
    if extra:
        own = next((h for h in hooks if h.has_reference_stage), None)
        if own is not None:  # clearance: its lazy reference, with every hook's constraint
            coupled_problem, coupled_ref = own.reference(
                coupled_ref, ctx, extra, allow_infeasible=want_jl, progress=progress
            )
        else:
            coupled_problem, coupled_ref = _hooks_reference(
                case, extra, objective, coupled_ref, timings, notes, want_jl, hooks
            )
    for h in hooks:
        coupled_problem, coupled_ref = h.setup(coupled_problem, coupled_ref, ctx, extra)
    step(progress, "reference")
    # the ablation depends on nothing but the case: start it now, it overlaps the other phases
    runner = AblationRunner(case, s.ablation_objective, runs, pop_size, max_fes, seed, n_jobs)
    if runner.jobs:
        start_phase(progress, "ablation", len(runner.jobs))
    runner.start(progress)
    try:
        joint_problems = [kinematic_problem.joint_problem(j) for j in range(n)]
        refs: dict[int, Any] = {}
        for j in sorted(wanted):
            refs[j] = reference_optimum(joint_problems[j])
            step(progress, "reference")
    except BaseException:
        runner.close()
        raise
    r_ab = refs.get(case.ablation_joint)
    runner.reference_optimum_s = (
        float(r_ab.total_s) if r_ab is not None and r_ab.feasible else None
    )
    timings["reference"] = time.perf_counter() - t0
    ok = False
    try:
        res = _plan_phases(
            case, algorithm, max_fes, pop_size, seed, objective, progress, toppra, timings,
            notes, coupled_problem, coupled_ref, joint_problems, refs, runner, do_per_joint,
            hooks, full_check=_full_check(case, extra),
        )  # fmt: skip
        res.settings = s
        _jerk_limited_phase(
            res, method, has_aj, jerk_limited, algorithm, seed, progress, hooks, ctx
        )
        for h in sorted(hooks, key=lambda h: h.finish_order):
            report = h.finish(res, ctx)
            if report is not None:
                res.constraint_reports[h.key] = report
        _dynamics_phase(res, s.dynamics, s.closed_loop, s.closed_loop_model_error, progress)
        _sample_step_note(res)
        res.pending_ablation = runner
        if not s.defer_ablation:
            res.finish_ablation(progress)
        ok = True
        return res
    finally:
        if not ok:
            runner.close()


def _plan_phases(
    case: Case,
    algorithm: str,
    max_fes: int,
    pop_size: int,
    seed: int,
    objective: str,
    progress: Progress | None,
    toppra: bool,
    timings: dict[str, float],
    notes: list[str],
    coupled_problem: DurationProblem,
    coupled_ref: Any,
    joint_problems: list[DurationProblem],
    refs: dict[int, Any],
    runner: AblationRunner,
    do_per_joint: bool,
    hooks: list[PlanConstraint] = (),  # type: ignore[assignment]
    full_check: Any = None,
) -> PlanResult:
    W = case.waypoints
    n = case.n

    # ---- per joint --------------------------------------------------------------------------
    t0 = time.perf_counter()
    per_d = np.zeros((n, W.shape[0] - 1))
    fallback = []
    if do_per_joint:
        start_phase(progress, "per_joint", n)
    for j in range(n) if do_per_joint else ():
        d, _ = _optimize(
            joint_problems[j], algorithm, pop_size, max_fes, _child_seed(seed, 1, j)
        )
        if not _feasible(joint_problems[j], d):
            notes.append(
                f"Joint {j + 1}: {algorithm} found no feasible timing; the reference optimum "
                "is used for it."
            )
            fallback.append(j)
            d = refs[j].durations.copy()
        per_d[j] = d
        step(progress, "per_joint")
    per_joint = (
        PerJointResult(
            durations=per_d,
            reference_totals=np.array([refs[j].total_s for j in range(n)]),
            reference_durations=np.array([refs[j].durations for j in range(n)]),
            fallback=tuple(fallback),
        )
        if do_per_joint
        else None
    )
    timings["per_joint"] = time.perf_counter() - t0

    # ---- synchronisation ------------------------------------------------------------------
    t0 = time.perf_counter()
    start_phase(progress, "synchronize", 1)
    sync_max = check_timing(case, per_d.max(axis=0)) if do_per_joint else None
    fes = max_fes
    if full_check is not None and coupled_problem.constraints.get("clearance") is not None:
        # the clearance is in the search: every candidate samples the arm (a bounded budget)
        fes = min(max_fes, CLEARANCE_OPTIMIZER_FES)
        if fes < max_fes:
            notes.append(
                f"With the clearance constraint active the optimizer ran {fes} evaluations "
                f"(CLEARANCE_OPTIMIZER_FES) instead of {max_fes}: each one samples the arm "
                "against the obstacles; the reference solver's optimum bounds the plan."
            )
    dc, _ = _optimize(coupled_problem, algorithm, pop_size, fes, _child_seed(seed, 2))
    opt_total = float(np.sum(dc))
    note = None
    if not _feasible(coupled_problem, dc) or (
        full_check is not None and not full_check(dc)
    ):
        note = f"{algorithm} found no feasible shared timing; the plan uses the reference optimum."
        planned_by = "reference solver"
        dc = coupled_ref.durations.copy()
    else:
        dp, _ = polish_timing(coupled_problem, dc)
        planned_by = algorithm
        if dp.sum() < dc.sum() and (full_check is None or full_check(dp)):
            dc, planned_by = dp, f"{algorithm} + local polish (SLSQP)"
        if coupled_ref.total_s < dc.sum():
            gain = float(dc.sum() - coupled_ref.total_s)
            planned_by = (
                f"reference solver ({gain:.2g} s shorter)"
                if gain > TIE_TOL_S
                else "reference solver (the same total as the optimizer's within 1e-6 s)"
            )
            dc = coupled_ref.durations.copy()
    for h in hooks:
        dc, planned_by = h.finish_polynomial(coupled_problem, dc, planned_by)
    if note:
        notes.append(note)
    coupled = check_timing(
        case, dc, coupled_ref, optimizer_total_s=opt_total, planned_by=planned_by, note=note
    )
    timings["synchronize"] = time.perf_counter() - t0
    step(progress, "synchronize")

    # ---- manual baseline ------------------------------------------------------------------
    manual = None if case.manual is None else check_timing(case, case.manual)

    # ---- the plan, sampled ----------------------------------------------------------------
    t0 = time.perf_counter()
    traj = poly_trajectory(W, dc)
    samples = _samples(case, traj)
    timings["sample"] = time.perf_counter() - t0

    # ---- TOPP-RA ------------------------------------------------------------------------------
    t0 = time.perf_counter()
    toppra_out = _toppra(case, traj, progress) if toppra else None
    timings["toppra"] = time.perf_counter() - t0

    res = PlanResult(
        case=case,
        algorithm=algorithm,
        objective=objective,
        seed=int(seed),
        max_fes=int(max_fes),
        pop_size=int(pop_size),
        per_joint=per_joint,
        sync_max=sync_max,
        coupled=coupled,
        manual=manual,
        ablation=runner.empty(),
        toppra=toppra_out,
        trajectory=traj,
        samples=samples,
        timings=timings,
        notes=notes,
        poly_trajectory=traj,
    )
    return res


def _sample_step_note(res: PlanResult) -> None:
    """Add :func:`sample_step_note` to the plan's notes (when there is one)."""
    note = sample_step_note(res)
    if note is not None:
        res.notes.append(note)


def sample_step_note(res: PlanResult) -> str | None:
    """The note saying that the plan is sampled coarser than :data:`SAMPLE_DT` (a motion over
    ``MAX_OUTPUT_SAMPLES x SAMPLE_DT``), or ``None``."""
    from planner.trajectory.samples import MAX_OUTPUT_SAMPLES, MAX_STEP_SAMPLES, capped_step

    duration = float(res.trajectory.duration)
    step = capped_step(duration, SAMPLE_DT, MAX_OUTPUT_SAMPLES)
    if step <= SAMPLE_DT:
        return None
    return (
        f"The plan lasts {duration:.6g} s: trajectory.csv, the figures and the animation sample "
        f"it every {step:.4g} s instead of {SAMPLE_DT * 1e3:g} ms (at most "
        f"{MAX_OUTPUT_SAMPLES:,} samples, step = max({SAMPLE_DT:g} s, duration / "
        f"{MAX_OUTPUT_SAMPLES - 1:,}), knots included); energy, torques and TOPP-RA are sampled "
        f"at most {MAX_STEP_SAMPLES:,} times per motion by the same rule. The limit checks "
        "are exact (roots of the pieces), whatever the step."
    )


def _samples(case: Case, traj: Any) -> PlanSamples:
    """The plan sampled every :data:`SAMPLE_DT`, or coarser for a motion over
    ``MAX_OUTPUT_SAMPLES x SAMPLE_DT`` (:func:`planner.trajectory.samples.capped_step`)."""
    from planner.trajectory.samples import MAX_OUTPUT_SAMPLES, capped_step

    t, q, qd, qdd, qddd = traj.sample(capped_step(traj.duration, SAMPLE_DT, MAX_OUTPUT_SAMPLES))
    return PlanSamples(
        t=t,
        q=q,
        qd=qd,
        qdd=qdd,
        qddd=qddd,
        ee=case.robot.fk_batch(q)[:, :3, 3],
        ee_knots=case.robot.fk_batch(case.waypoints)[:, :3, 3],
    )


def _jerk_limits(res: PlanResult) -> tuple[JointLimits, str]:
    """The limits of the jerk-limited plan: the case's own when it has acceleration and jerk
    limits, else the polynomial plan's own peak accelerations and jerks per joint (a joint that
    does not move gets 1 rad/s^2 and 1 rad/s^3: harmless, it stays at rest)."""
    lim = res.case.limits
    if lim.acceleration is not None and lim.jerk is not None:
        return lim, "the case's acceleration and jerk limits"
    pk = res.poly_trajectory.peaks()
    acc = np.where(pk.qdd > 1e-12, pk.qdd, 1.0) if lim.acceleration is None else lim.acceleration
    jerk = np.where(pk.qddd > 1e-12, pk.qddd, 1.0) if lim.jerk is None else lim.jerk
    jl = JointLimits(
        lower=lim.lower, upper=lim.upper, velocity=lim.velocity, acceleration=acc, jerk=jerk,
        n=lim.n,
    )  # fmt: skip
    return jl, (
        "the polynomial plan's own peak acceleration and jerk per joint (the case gives "
        f"{'no acceleration' if lim.acceleration is None else 'an acceleration'} and "
        f"{'no jerk' if lim.jerk is None else 'a jerk'} limit), velocity limits as above"
    )


def _jerk_limited_starts(res: PlanResult, jl_lim: JointLimits) -> tuple:
    """The jerk-limited planner's starts: its defaults, with (N = 4) the ``"poly353"`` start
    taken from the 3-5-3 plan already made (the time-optimal shared-duration plan under these
    limits: the case's own, or its peaks), which saves that start's timing search (0.3 s; the
    same totals on the paper's case and the datasheet preset). For other N the planner's own
    coarse start is kept: the finer plan as a start changed the suite's results by up to 0.2 %
    (either way: a different start of a stochastic search)."""
    from planner.timing.knot_states import KnotStateProblem, default_starts, knot_states_of

    names = default_starts(res.case.n_points)
    if res.case.n_points != 4 or not res.coupled.feasible:
        return names
    x = knot_states_of(KnotStateProblem(res.case.waypoints, jl_lim), res.poly_trajectory)
    return tuple(("poly353", x) if s == "poly353" else s for s in names)


def _jerk_limited_phase(
    res: PlanResult,
    method: str,
    has_aj: bool,
    enabled: bool,
    algorithm: str,
    seed: int,
    progress: Progress | None,
    hooks: list[PlanConstraint] = (),  # type: ignore[assignment]
    ctx: HookContext | None = None,
) -> None:
    """Plan the jerk-limited family and the stop-at-every-waypoint baseline (slowed down onto
    the torque limits when there are any), choose the plan, fill the comparison."""
    case = res.case
    want_jl = resolve_family(method, case.limits) is JERK_LIMITED
    if enabled or want_jl:
        from planner.baseline.ruckig_stop import ruckig_stop
        from planner.timing.knot_states import plan_jerk_limited

        t0 = time.perf_counter()
        start_phase(progress, "jerk_limited", 2)
        jl_lim, source = _jerk_limits(res)
        res.jerk_limits, res.jerk_limits_source = jl_lim, source
        extra = [c for h in hooks for c in h.constraints()]
        # the hooks a uniform slow-down repairs (after_jerk_limited) may be left to it when no
        # knot states satisfy them: the search is retried without them
        firm = [c for h in hooks if not h.slow_down_repairs for c in h.constraints()]
        try:
            try:
                res.jerk_limited = plan_jerk_limited(
                    case.waypoints, jl_lim, algorithm=algorithm, seed=_child_seed(seed, 3),
                    constraints=extra,
                    starts=_jerk_limited_starts(res, jl_lim), progress=progress,
                )  # fmt: skip
            except InfeasibleError:
                if len(firm) == len(extra):
                    raise
                res.jerk_limited = plan_jerk_limited(
                    case.waypoints, jl_lim, algorithm=algorithm, seed=_child_seed(seed, 3),
                    constraints=firm, starts=_jerk_limited_starts(res, jl_lim),
                    progress=progress,
                )  # fmt: skip
                kinds = sorted({h.key for h in hooks if h.slow_down_repairs and h.constraints()})
                res.notes.append(
                    "No jerk-limited knot states keep the "
                    + ", ".join(kinds)
                    + " limit inside the segments; the jerk-limited plan was searched without "
                    "it and then slowed down onto it."
                )
        except PlannerError as exc:
            if extra and isinstance(exc, InfeasibleError):
                for h in hooks:
                    exc = h.explain_jerk_limited(exc, jl_lim)
            if method == JERK_LIMITED.name or (want_jl and not (extra and res.coupled.feasible)):
                raise exc from None
            res.notes.append(f"The jerk-limited plan was skipped: {exc}")
        res.timings["jerk_limited"] = time.perf_counter() - t0
        step(progress, "jerk_limited")
        t0 = time.perf_counter()
        try:
            route = getattr(case, "route", None)  # stop at the user's waypoints only
            stops = None if route is None else ~route.is_via
            res.ruckig_stop = ruckig_stop(case.waypoints, jl_lim, stops, _child_seed(seed, 3))
            if stops is not None:
                res.notes.append(
                    "ruckig stopping at every waypoint rests at the user's waypoints only: it "
                    "passes OMPL's via points with the jerk-limited planner's knot states of "
                    "each stretch between two user waypoints (rest to rest)."
                )
        except PlannerError as exc:
            res.notes.append(f"ruckig stopping at every waypoint was skipped: {exc}")
        res.timings["ruckig_stop"] = time.perf_counter() - t0
        step(progress, "jerk_limited")
    for h in hooks:
        h.after_jerk_limited(res, ctx)
    if want_jl and res.jerk_limited is None:
        res.method_reason = (
            "auto: the case gives acceleration and jerk limits, but no jerk-limited plan keeps "
            "the clearance (see the notes), so the polynomial family plans"
        )
    elif want_jl and res.jerk_limited is not None:
        res.trajectory = res.jerk_limited.trajectory
        res.samples = _samples(case, res.trajectory)
        res.plan_name = JERK_LIMITED.plan_name
        res.method_reason = (
            "--family jerk-limited"
            if method == JERK_LIMITED.name
            else "auto: the case gives acceleration and jerk limits, so the jerk-limited family "
            "(bounded jerk, continuous acceleration, shorter) plans"
        )
    else:
        res.method_reason = (
            "--family 353"
            if method == POLYNOMIAL.name
            else "auto: the case gives no acceleration and jerk limits (the jerk-limited family "
            "needs both), so the polynomial family plans"
        )
    res.comparison = _comparison(res, res.timings)


def _dynamics_phase(
    res: PlanResult,
    dynamics: bool | None,
    closed_loop: bool | None,
    model_error: float,
    progress: Progress | None = None,
) -> None:
    """Torques, energy and (optionally) closed-loop tracking of every plan
    (:mod:`planner.case.dynamics`); skipped for a robot without inertias (the report says so)."""
    from planner.case.dynamics import dynamics_report

    t0 = time.perf_counter()
    res.dynamics = dynamics_report(res, dynamics, closed_loop, model_error, progress=progress)
    res.timings["dynamics"] = time.perf_counter() - t0


def _with_closest(exc: InfeasibleError, case: Case, limits: JointLimits) -> InfeasibleError:
    """The jerk-limited family's infeasibility with its least violating candidate's closest
    approach (certified check) in the message."""
    from planner.timing.knot_states import KnotStateProblem

    try:
        traj = KnotStateProblem(case.waypoints, limits).trajectory(exc.least_violating)
        text, seg, t_c = closest_approach_at(case.checker, traj)
    except PlannerError:  # pragma: no cover - the candidate cannot be rebuilt
        return exc
    out = InfeasibleError(
        f"no jerk-limited plan keeps the clearance margin; {text}; smallest relative violation "
        f"{float(exc.min_violation or 0.0):.4g}",
        exc.min_violation,
        exc.least_violating,
        [text],
        segment=seg,
        time_s=t_c,
    )
    return out


def _toppra(case: Case, traj: Any, progress: Progress | None = None) -> ToppraComparison:
    """TOPP-RA on the plan's path and on a cubic spline through the waypoints; a path TOPP-RA
    cannot retime is skipped with a note."""
    from planner.baseline import retime_ppoly, retime_spline

    lim = case.limits
    pk = traj.peaks()
    vel = np.asarray(lim.velocity, dtype=float)
    if lim.acceleration is not None and np.all(np.isfinite(lim.acceleration)):
        acc = np.asarray(lim.acceleration, dtype=float)
        source = "the robot's acceleration limits"
    else:
        acc = np.asarray(pk.qdd, dtype=float).copy()
        source = "the peak acceleration of each joint in the 3-5-3 plan (no acceleration limit)"
    # a joint that does not move has a zero peak: give it a harmless positive limit
    acc = np.where(acc > 1e-12, acc, 1.0)
    tnotes: list[str] = []
    same = spline = None
    t0 = time.perf_counter()
    start_phase(progress, "toppra", 2)
    try:
        same = retime_ppoly(traj.to_ppoly(), vel, acc)
    except PlannerError as exc:
        tnotes.append(f"TOPP-RA could not retime the plan's own path: {exc}")
    step(progress, "toppra")
    t1 = time.perf_counter()
    try:
        spline = retime_spline(case.waypoints, vel, acc)
    except PlannerError as exc:
        tnotes.append(f"TOPP-RA could not retime a cubic spline through the waypoints: {exc}")
    step(progress, "toppra")
    t2 = time.perf_counter()
    return ToppraComparison(
        same_path=same,
        spline_path=spline,
        velocity_limits=vel,
        acceleration_limits=acc,
        acceleration_source=source,
        plan_peak_velocity=np.asarray(pk.qd),
        plan_peak_acceleration=np.asarray(pk.qdd),
        plan_peak_jerk=np.asarray(pk.qddd),
        notes=tuple(tnotes),
        same_path_compute_s=t1 - t0,
        spline_compute_s=t2 - t1,
    )


def _ratio(peaks: np.ndarray | None, limit: np.ndarray | None) -> float | None:
    if peaks is None or limit is None:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.isfinite(limit), np.asarray(peaks) / limit, 0.0)
    return float(np.nanmax(r))


def _comparison(res: PlanResult, timings: dict[str, float]) -> list[ComparisonEntry]:
    """The methods of the comparison on this case (those that ran), ratios to the limits of the
    comparison (the jerk-limited plan's when it ran, else the case's)."""
    lim = res.jerk_limits if res.jerk_limits is not None else res.case.limits
    pk = res.poly_trajectory.peaks()
    out = [
        ComparisonEntry(
            key="poly",
            label=f"{family_name(res.case.n_points)} plan (ours)",
            total_s=float(res.poly_trajectory.duration),
            velocity_ratio=_ratio(pk.qd, lim.velocity),
            acceleration_ratio=_ratio(pk.qdd, lim.acceleration),
            jerk_ratio=_ratio(pk.qddd, lim.jerk),
            max_acceleration_jump=0.0,
            jerk_bounded=True,
            compute_s=float(timings.get("synchronize", 0.0)),
            feasible=res.coupled.feasible,
        )
    ]
    for key, label, plan, compute in (
        ("jerk_limited", "jerk-limited plan (ours: ruckig segments, knot states searched)",
         res.jerk_limited, timings.get("jerk_limited", 0.0)),
        ("ruckig_stop", "ruckig, stopping at every waypoint", res.ruckig_stop,
         timings.get("ruckig_stop", 0.0)),
    ):  # fmt: skip
        if plan is None:
            continue
        jp = plan.trajectory.peaks()
        out.append(
            ComparisonEntry(
                key=key,
                label=label,
                total_s=float(plan.total_s),
                velocity_ratio=_ratio(jp.qd, lim.velocity),
                acceleration_ratio=_ratio(jp.qdd, lim.acceleration),
                jerk_ratio=_ratio(jp.qddd, lim.jerk),
                max_acceleration_jump=_acc_jump(plan.trajectory),
                jerk_bounded=True,
                compute_s=float(compute),
            )
        )
    tp = res.toppra
    if tp is not None:
        for key, label, r, cs in (
            ("toppra_same_path", "TOPP-RA, same path", tp.same_path, tp.same_path_compute_s),
            (
                "toppra_spline",
                "TOPP-RA, cubic spline (chord-length knots)",
                tp.spline_path,
                tp.spline_compute_s,
            ),
        ):
            if r is None:
                continue
            out.append(
                ComparisonEntry(
                    key=key,
                    label=label,
                    total_s=float(r.duration),
                    velocity_ratio=_ratio(r.peak_velocity, lim.velocity),
                    acceleration_ratio=_ratio(r.peak_acceleration, tp.acceleration_limits),
                    jerk_ratio=_ratio(r.peak_jerk, lim.jerk),
                    max_acceleration_jump=float(r.max_acceleration_jump),
                    jerk_bounded=False,
                    compute_s=float(cs),
                    note="acceleration limits: " + tp.acceleration_source,
                )
            )
    return out


def _acc_jump(traj: Any) -> float:
    """Largest jump of joint acceleration at the knots (rad/s^2): left and right limits."""
    kn = np.asarray(traj.knots, dtype=float)
    if kn.size < 3:
        return 0.0
    eps = 1e-9 * max(float(kn[-1]), 1.0)
    inner = kn[1:-1]
    left = traj.evaluate(inner - eps, 2)
    right = traj.evaluate(inner + eps, 2)
    return float(np.max(np.abs(right - left))) if inner.size else 0.0


# ------------------------------------------------------------------------------------------
# Clearance
# ------------------------------------------------------------------------------------------
def _constrained_reference(
    case: Case,
    extra: list[Constraint],
    objective: str,
    unconstrained: Any,
    timings: dict[str, float],
    notes: list[str],
    allow_infeasible: bool = False,
    progress: Progress | None = None,
) -> tuple[DurationProblem, Any]:
    """The coupled problem with the clearance constraint and its reference optimum, found by
    lazy constraint generation (:func:`planner.timing.lazy.lazy_duration_optimum`).

    The constraint only removes timings, so when the kinematic optimum ``unconstrained``
    already keeps the margin (certified) it is the constrained optimum too; else the reference
    solver (:data:`CLEARANCE_REFERENCE`) re-plans with the clearance checked on the pieces
    where it broke, until the result keeps it everywhere (a few rounds). The problem returned
    is the one of the last round (the constraint on its active pieces: what the optimizer
    searches); every timing planned from it is checked with the full constraint
    (``_plan_phases``). Raises :class:`InfeasibleError` naming the closest approach found
    when no timing keeps it, unless ``allow_infeasible`` (the jerk-limited family plans, and
    may bend around it): then the kinematic optimum stays the polynomial entry of the
    comparison, marked infeasible.
    """
    from planner.timing.lazy import lazy_duration_optimum

    t0 = time.perf_counter()
    full = DurationProblem(
        case.waypoints, case.limits, case.bounds, objective=objective, constraints=extra
    )
    lazy = lazy_duration_optimum(
        case.waypoints, case.limits, case.bounds, objective, extra[0], unconstrained,
        reference_optimum, extra=tuple(extra[1:]), progress=progress, **CLEARANCE_REFERENCE,
    )  # fmt: skip
    ref = lazy.reference
    timings["clearance_reference"] = time.perf_counter() - t0
    if lazy.feasible and ref is unconstrained:
        notes.append(
            "The kinematically fastest timing keeps the clearance margin (certified): the "
            "clearance constraint is inactive."
        )
        return lazy.problem, unconstrained
    if not lazy.feasible and lazy.fixed_piece is None and ref.feasible:
        # the rounds did not converge: one bounded search with the full constraint
        ref = reference_optimum(full, **CLEARANCE_REFERENCE)
        timings["clearance_reference"] = time.perf_counter() - t0
        lazy_problem = full
        rounds = f"{lazy.rounds} lazy rounds did not converge; the full constraint was searched"
    else:
        lazy_problem = lazy.problem
        rounds = (
            f"lazy constraint generation: {lazy.rounds} round(s), clearance checked on "
            f"piece(s) {', '.join(str(p + 1) for p in lazy.pieces) or 'none'}"
        )
    feasible = ref.feasible and bool(full.is_feasible(ref.durations[None, :])[0])
    if not feasible:
        margin = float(case.checker.margin)
        least = ref.least_violating if lazy.fixed_piece is None else unconstrained.durations
        closest, seg, t_c = closest_approach_at(
            case.checker, poly_trajectory(case.waypoints, least)
        )
        binding = [closest] + [b for b in ref.binding if not b.startswith("clearance")]
        why = (
            f"; piece {lazy.fixed_piece + 1} is a straight line in joint space for every "
            "timing"
            if lazy.fixed_piece is not None
            else ""
        )
        if allow_infeasible:
            notes.append(
                f"No polynomial timing keeps the clearance margin ({closest}{why}; {rounds}); "
                "its entry in the comparison is the kinematically fastest timing (infeasible), "
                "the jerk-limited family plans."
            )
            return full, unconstrained
        min_v = ref.min_violation
        if lazy.fixed_piece is not None:
            min_v = float(full.violation(unconstrained.durations[None, :])[0])
        raise InfeasibleError.from_search(
            f"no timing in the box [{case.lower:g}, {case.upper:g}] s keeps the clearance "
            f"margin {margin * 1e3:.4g} mm (the joint limits alone allow "
            f"{unconstrained.total_s:.4f} s){why}",
            min_v,
            least,
            binding,
            segment=seg,
            time_s=t_c,
        )
    notes.append(
        f"The kinematically fastest timing ({unconstrained.total_s:.4f} s) breaks the clearance "
        f"margin; with the clearance constraint the reference optimum is {ref.total_s:.4f} s "
        f"({rounds})."
    )
    return lazy_problem, ref


def _hooks_reference(
    case: Case,
    extra: list[Constraint],
    objective: str,
    unconstrained: Any,
    timings: dict[str, float],
    notes: list[str],
    allow_infeasible: bool,
    hooks: list[PlanConstraint],
) -> tuple[DurationProblem, Any]:
    """The coupled problem with the hooks' constraints ``extra`` and its reference optimum, for
    hooks without a reference stage of their own (clearance has one:
    :func:`_constrained_reference`, lazy).

    The constraints only remove timings, so when the kinematic optimum ``unconstrained``
    already satisfies them it is the constrained optimum too; else the reference solver runs
    on the constrained problem (the smallest of the hooks' ``reference_budget``). Raises the
    first violated hook's :class:`InfeasibleError` when no timing satisfies them, unless
    ``allow_infeasible`` (the jerk-limited family plans): then the kinematic optimum stays the
    polynomial entry of the comparison, marked infeasible.
    """
    hooks = [h for h in hooks if h.constraints()]
    t0 = time.perf_counter()
    problem = DurationProblem(
        case.waypoints, case.limits, case.bounds, objective=objective, constraints=extra
    )

    def clock() -> None:
        for h in hooks:
            timings[f"{h.key}_reference"] = time.perf_counter() - t0

    if problem.is_feasible(unconstrained.durations[None, :])[0]:
        notes.extend(h.inactive_note() for h in hooks)
        clock()
        return problem, unconstrained
    budget: dict[str, int] = {}
    for h in hooks:
        for k, v in h.reference_budget.items():
            budget[k] = min(v, budget.get(k, v))
    ref = reference_optimum(problem, **budget)
    clock()
    if not ref.feasible:
        lv = ref.least_violating
        failing = [
            h for h in hooks
            if lv is not None and np.all(np.isfinite(lv))
            and not DurationProblem(
                case.waypoints, None, case.bounds, constraints=h.constraints()
            ).is_feasible(np.asarray(lv, dtype=float)[None, :])[0]
        ] or hooks  # fmt: skip
        err, note = failing[0].infeasible(ref, unconstrained)
        if allow_infeasible:
            notes.append(note)
            return problem, unconstrained
        raise err
    notes.extend(h.active_note(unconstrained.total_s, ref.total_s) for h in hooks)
    return problem, ref


def closest_approach(checker: Any, trajectory: Any, tol: float = PLAN_CLEARANCE_TOL) -> str:
    """One line naming the closest approach of ``trajectory`` (the checker's certified
    ``clearance_of``): ``"closest approach: link_6 - ball at 15.0 mm (t = 0.550 s), margin
    30 mm, certified >= 14.1 mm"``."""
    return closest_approach_at(checker, trajectory, tol)[0]


def closest_approach_at(
    checker: Any, trajectory: Any, tol: float = PLAN_CLEARANCE_TOL
) -> tuple[str, int | None, float]:
    """:func:`closest_approach` with where it is: ``(line, segment, time_s)``, ``segment`` the
    0-based segment of ``trajectory`` (its ``segment_durations``) holding the closest approach
    at ``time_s`` (s), or ``None`` when the motion is certified clear (the clearance is not what
    breaks). Callers use these numbers (:class:`InfeasibleError` ``segment`` / ``time_s``),
    never the line."""
    r = checker.clearance_of(trajectory, tol=tol)
    a, b = r.pair
    text = (
        f"closest approach: {a} - {b} at {r.min_distance * 1e3:.1f} mm (t = {r.time:.3f} s), "
        f"margin {r.margin * 1e3:.4g} mm, certified >= {r.lower_bound * 1e3:.1f} mm"
    )
    d = np.asarray(trajectory.segment_durations, dtype=float)
    d = d.reshape(-1, d.shape[-1])[0]  # per-joint durations: the first joint's segments
    knots = np.concatenate([[0.0], np.cumsum(d)])
    seg = int(np.clip(np.searchsorted(knots, float(r.time), side="right") - 1, 0, d.size - 1))
    return text, (None if r.clear else seg), float(r.time)


def _clearance_report(res: PlanResult, clr: Any, unconstrained: Any) -> ClearanceReport:
    """Re-check the returned plan with the checker's certified ``clearance_of`` (and, with a
    looser tolerance, the other motions of the comparison); raise :class:`InfeasibleError` if
    the plan cannot be certified (never expected: the constraint certifies it)."""
    case = res.case
    checker = case.checker
    t0 = time.perf_counter()
    plan_res = checker.clearance_of(res.trajectory, tol=PLAN_CLEARANCE_TOL)
    plan_key = family_of_plan(res.plan_name).key
    labels = {e.key: e.label for e in res.comparison}
    plan = ClearanceCheck(
        plan_key, labels.get(plan_key, res.plan_name), plan_res, True, time.perf_counter() - t0
    )
    if not plan_res.clear:
        raise InfeasibleError(
            f"the plan ({res.plan_total_s:.4f} s) could not be certified to keep the clearance: "
            f"{plan_res.summary()}",
            min_violation=float(max(-plan_res.clearance_lower_bound, 0.0) / clr.reference),
            least_violating=None,
            binding=[plan_res.summary()],
        )
    methods: list[ClearanceCheck] = []
    motions: list[tuple[str, Any, bool]] = []
    if plan_key != POLYNOMIAL.key:
        motions.append((POLYNOMIAL.key, res.poly_trajectory, True))
    if plan_key != JERK_LIMITED.key and res.jerk_limited is not None:
        motions.append((JERK_LIMITED.key, res.jerk_limited.trajectory, True))
    if res.ruckig_stop is not None:
        motions.append(("ruckig_stop", res.ruckig_stop.trajectory, True))
    if res.toppra is not None:
        motions.append(("toppra_same_path", res.toppra.same_path, False))
        motions.append(("toppra_spline", res.toppra.spline_path, False))
    for key, motion, exact in motions:
        if motion is None:
            continue
        t1 = time.perf_counter()
        try:
            if exact:
                r = checker.clearance_of(motion, tol=OTHER_CLEARANCE_TOL)
            else:
                keep = np.concatenate([[True], np.diff(np.asarray(motion.times)) > 0])
                r = checker.clearance_along(
                    np.asarray(motion.times)[keep], np.asarray(motion.q)[keep],
                    _sampled_speed_bounds(motion, keep), tol=OTHER_CLEARANCE_TOL,
                )  # fmt: skip
        except PlannerError as exc:  # a comparison motion that cannot be checked is noted
            res.notes.append(f"The clearance of {labels.get(key, key)} was not checked: {exc}")
            continue
        methods.append(ClearanceCheck(key, labels.get(key, key), r, exact,
                                      time.perf_counter() - t1))  # fmt: skip
    un_traj = poly_trajectory(case.waypoints, unconstrained.durations)
    un_res = checker.clearance_of(un_traj, tol=PLAN_CLEARANCE_TOL)
    constraint_s = float(res.timings.get("clearance_reference", 0.0))
    res.timings["clearance_check"] = time.perf_counter() - t0
    n_self = int(np.count_nonzero(checker.is_self))
    return ClearanceReport(
        margin=float(checker.margin),
        obstacles=tuple(case.obstacles),
        self_collision=bool(checker.self_collision),
        n_pairs=int(checker.n_pairs),
        n_self_pairs=n_self,
        constraint=clr.describe(),
        plan=plan,
        methods=tuple(methods),
        unconstrained_total_s=float(unconstrained.total_s),
        unconstrained=un_res,
        constraint_s=constraint_s,
    )


def _sampled_speed_bounds(motion: Any, keep: np.ndarray) -> np.ndarray:
    """``(T-1, n)`` joint speed bounds (rad/s) between the samples ``keep`` of a sampled motion
    (TOPP-RA): ``(|qd_a| + |qd_b| + A h) / 2`` with ``A`` the largest sampled |acceleration|
    of the joint (the samples' own values: not a proof between them)."""
    t = np.asarray(motion.times, dtype=float)[keep]
    qd = np.abs(np.asarray(motion.qd, dtype=float))[keep]
    A = np.abs(np.asarray(motion.qdd, dtype=float)).max(axis=0)
    h = np.diff(t)[:, None]
    return (qd[:-1] + qd[1:] + A[None, :] * h) / 2.0
