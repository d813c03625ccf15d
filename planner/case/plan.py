"""Plan a case: :func:`case_from_spec` (a case from a task file) and :func:`plan_case`, a short
orchestrator over the stages of :mod:`planner.case.stages`, one file each:

1. **reference** (:mod:`~planner.case.stages.reference`) -- feasibility first:
   :func:`planner.timing.reference_optimum` of the coupled duration problem (all joints share
   the N-1 durations; with the constraint hooks' constraints) and of every joint's own problem;
2. **polynomial** (:mod:`~planner.case.stages.polynomial`, the polynomial family's
   ``Family.planner``) -- per joint (the paper's Table 10), the paper's max-per-segment
   synchronisation and the coupled problem: the optimizer's best timing, polished locally, or
   the reference's where that is shorter (the report says which planned); sampled at <= 10 ms;
3. **baselines** (:mod:`~planner.case.stages.baselines`) -- the hand-picked timing (the paper's
   4 s per segment; a task file's only when it gives ``[search] manual_durations_s``), TOPP-RA
   on the plan's path and on a cubic spline (optional; a path TOPP-RA cannot retime is skipped
   with a note), ruckig stopping at every waypoint (with the jerk-limited family);
4. **jerk_limited** (:mod:`~planner.case.stages.jerk_limited`, the jerk-limited family's
   ``Family.planner``) -- when that family is asked for, chosen by ``auto``, or compared;
5. **choose** (:mod:`~planner.case.stages.choose`) -- the family that plans, the comparison;
6. **constraints** (:mod:`~planner.case.stages.constraints`) -- every hook's report;
7. **dynamics** (:mod:`~planner.case.stages.dynamics`) -- torques, energy, closed loop.

The ablation (FHO, Tent-FHO, TFHO on one joint, :mod:`planner.case.ablation`) starts after the
coupled reference and runs in worker processes beside the other stages; OMPL routing
(:mod:`planner.case.routing`) wraps the whole pipeline. Every stage is timed
(:attr:`PlanResult.timings`).

Objective (``objective=``): ``"scaled"`` (default) or ``"penalty"`` (the paper's procedure as
written): see :mod:`planner.objectives`. Both have the same minimiser; with the scaled form every
optimizer reaches the reference optimum. The ablation (Table 9) keeps the paper's penalty form by
default (``ablation_objective=``), where the optimizers really differ.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planner._machine import planning_call
from planner.case.ablation import AblationRunner
from planner.case.hooks import HookContext, case_hooks
from planner.case.paper import solve_ik_chain
from planner.case.progress import start_phase
from planner.case.results import Case, IKSummary, PlanResult
from planner.case.settings import DEFAULTS, PlanSettings
from planner.case.stages import baselines, choose, constraints, dynamics, reference
from planner.case.stages.clearance import (
    CLEARANCE_OPTIMIZER_FES,
    CLEARANCE_REFERENCE,
    closest_approach,
    closest_approach_at,
)
from planner.case.stages.context import (
    SAMPLE_DT,
    TIE_TOL_S,
    Progress,
    StageContext,
    case_constraints,
    check_timing,
    full_check,
    sample_step_note,
)
from planner.case.waypoints import METHODS, WaypointSpec
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.families import JERK_LIMITED, POLYNOMIAL, family, resolve_family
from planner.objectives import OBJECTIVES
from planner.timing.problem import default_box

__all__ = [
    "CLEARANCE_OPTIMIZER_FES",
    "CLEARANCE_REFERENCE",
    "closest_approach",
    "closest_approach_at",
    "METHODS",
    "OBJECTIVES",
    "SAMPLE_DT",
    "TIE_TOL_S",
    "case_constraints",
    "case_from_spec",
    "check_timing",
    "plan_case",
    "sample_step_note",
]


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
    """:func:`plan_case` with validated settings: the stages of the module docstring."""
    sc = _context(case, s, progress)
    t0 = time.perf_counter()
    start_phase(progress, "reference", 1 + len(sc.wanted))
    reference.coupled_reference(sc)
    # the ablation depends on nothing but the case: start it now, it overlaps the other stages
    sc.runner = runner = AblationRunner(
        case, s.ablation_objective, s.runs, s.pop_size, s.max_fes, s.seed, s.n_jobs
    )
    if runner.jobs:
        start_phase(progress, "ablation", len(runner.jobs))
    runner.start(progress)
    ok = False
    try:
        reference.joint_references(sc)
        sc.timings["reference"] = time.perf_counter() - t0
        sc.full_check = full_check(case, sc.extra)
        POLYNOMIAL.plan(sc)
        res = sc.res
        baselines.manual(sc)
        baselines.toppra(sc)
        res.settings = s
        if s.jerk_limited or sc.want_jl:
            JERK_LIMITED.plan(sc)
            baselines.ruckig_stop(sc)
        constraints.after_jerk_limited(sc)
        choose.choose_family(sc)
        constraints.finish_hooks(sc)
        dynamics.dynamics(sc)
        res.pending_ablation = runner
        if not s.defer_ablation:
            res.finish_ablation(progress)
        ok = True
        return res
    finally:
        if not ok:
            runner.close()


def _context(case: Case, s: PlanSettings, progress: Progress | None) -> StageContext:
    """The :class:`StageContext` of one call: the family asked for (checked against the case's
    limits), the hooks active on the case, the joints whose own reference is solved."""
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
    do_per_joint = (case.paper is not None) if s.per_joint is None else bool(s.per_joint)
    wanted = set(range(case.n)) if do_per_joint else (
        {case.ablation_joint} if s.runs > 0 else set()
    )
    hooks = case_hooks(case)
    want_jl = resolve_family(method, lim) is JERK_LIMITED
    hook_ctx = HookContext(
        settings=s, timings=timings, notes=notes, allow_infeasible=want_jl, progress=progress
    )
    return StageContext(
        case=case, settings=s, progress=progress, method=method, want_jl=want_jl,
        has_aj=has_aj, timings=timings, notes=notes, hooks=hooks, hook_ctx=hook_ctx,
        extra=[c for h in hooks for c in h.constraints()],
        do_per_joint=do_per_joint, wanted=wanted,
    )  # fmt: skip
