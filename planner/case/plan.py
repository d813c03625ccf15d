"""Plan a case: the pipeline as library functions, each stage a call into its own package.

Stages (each timed, see :attr:`PlanResult.timings`):

1. **reference** -- feasibility first: :func:`planner.timing.reference_optimum` of the coupled
   duration problem (all joints share the N-1 durations) and of every joint's own problem.
2. **per_joint** -- every joint's time-optimal durations with the chosen optimizer (the
   paper's Table 10), each with its gap to the reference.
3. **synchronize** -- the paper's max-per-segment synchronisation (re-checked for every joint)
   and the coupled problem: the optimizer's best timing, polished locally, or the reference's
   where that is shorter (the report says which planned).
4. **manual** -- the hand-picked baseline (4 s per segment by default).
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

from planner.case.ablation import AblationRunner
from planner.case.paper import solve_ik_chain
from planner.case.results import (
    Case,
    ComparisonEntry,
    IKSummary,
    PerJointResult,
    PlanResult,
    PlanSamples,
    TimingCheck,
    ToppraComparison,
)
from planner.case.waypoints import METHODS, WaypointSpec
from planner.constraints.limits import JointLimits
from planner.errors import InfeasibleError, InputError, PlannerError
from planner.objectives import OBJECTIVES
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import default_box, poly_trajectory
from planner.timing.reference import polish_timing
from planner.trajectory.piecewise import family_name

__all__ = ["METHODS", "OBJECTIVES", "SAMPLE_DT", "case_from_spec", "check_timing", "plan_case"]

#: Sample step of the written trajectory (s); the knots are added.
SAMPLE_DT = 0.01

Progress = Callable[[str, int], Any]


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
    limits = JointLimits(
        lower=lo,
        upper=up,
        velocity=lim_arr["velocity"],
        acceleration=lim_arr["acceleration"],
        jerk=lim_arr["jerk"],
        n=nq,
    )
    urdf_v = np.asarray(getattr(robot, "velocity_limits", np.full(nq, np.inf)), dtype=float)
    over = np.nonzero((urdf_v > 0) & (limits.velocity > urdf_v * (1 + 1e-9)))[0]
    if over.size:
        notes.append(
            "The velocity limit of joint(s) "
            + ", ".join(
                f"{j + 1} ({limits.velocity[j]:.4g} rad/s > the robot's {urdf_v[j]:.4g})"
                for j in over
            )
            + " exceeds the robot's own limit from its model; the file's value is used."
        )
    n_seg = W.shape[0] - 1
    if spec.upper is None:
        bounds = default_box(W, limits, spec.lower)
    else:
        bounds = np.tile([spec.lower, spec.upper], (n_seg, 1))
    manual = (
        np.full(n_seg, 4.0)
        if spec.manual_durations is None
        else np.asarray(spec.manual_durations, dtype=float)
    )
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
    )
    case.timings["ik"] = time.perf_counter() - t0
    return case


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
    rep = DurationProblem(case.waypoints, case.limits, case.bounds).report(
        d[None, :], include_box=False
    )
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


def _feasible(problem: DurationProblem, d: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(d)) and problem.is_feasible(d[None, :])[0])


# ------------------------------------------------------------------------------------------
# The pipeline
# ------------------------------------------------------------------------------------------
def plan_case(
    case: Case,
    algorithm: str = "tfho",
    max_fes: int = 15000,
    pop_size: int = 30,
    runs: int = 30,
    seed: int = 0,
    objective: str = "scaled",
    n_jobs: int = 2,
    progress: Progress | None = None,
    toppra: bool = True,
    defer_ablation: bool = False,
    ablation_objective: str = "penalty",
    method: str | None = None,
    jerk_limited: bool = True,
) -> PlanResult:
    """Run the stages of the module docstring on ``case``.

    Parameters
    ----------
    case: from :func:`planner.case.load_paper_case` or :func:`case_from_spec`.
    algorithm: optimizer registry name (``"tfho"``, ``"fho"``, ``"pso"``...).
    max_fes, pop_size: budget and population of every optimisation (evaluations, individuals).
    runs: ablation runs per algorithm (0 skips the ablation).
    seed: master seed; every optimisation gets its own child seed.
    objective: ``"scaled"`` or ``"penalty"`` (see :mod:`planner.objectives`).
    n_jobs: processes for the ablation; 1 runs it in this process.
    progress: ``callback(phase, steps_done)`` for progress bars.
    toppra: run the TOPP-RA comparison.
    defer_ablation: return while the ablation still runs in its worker processes;
        :meth:`PlanResult.finish_ablation` waits for it (:func:`planner.report.write_outputs`
        does). Call :meth:`PlanResult.close` if the result is abandoned.
    ablation_objective: objective of the ablation (``"penalty"``: the paper's Table 9 setting).
    method: the plan's family: ``"353"`` (the polynomial 3-5-...-5-3 family), ``"jerk-limited"``
        (ruckig segments through searched knot states; needs acceleration and jerk limits) or
        ``"auto"`` (jerk-limited when the case has acceleration and jerk limits, else 353);
        default ``case.method``.
    jerk_limited: also plan the jerk-limited family and ruckig stopping at every waypoint for
        the comparison (with the polynomial plan's own peak accelerations and jerks as limits
        when the case has none).

    Raises
    ------
    InfeasibleError: no timing in the box satisfies the limits (the message names the binding
        joint limits).
    """
    from planner.optimize import ALGORITHMS

    if algorithm not in ALGORITHMS:
        raise InputError(f"unknown algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
    for label, value in (("objective", objective), ("ablation_objective", ablation_objective)):
        if value not in OBJECTIVES:
            raise InputError(f"{label} must be one of {OBJECTIVES}, got {value!r}")
    method = case.method if method is None else method
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    lim = case.limits
    has_aj = lim.acceleration is not None and lim.jerk is not None
    if method == "jerk-limited" and not has_aj:
        given = (("acceleration", lim.acceleration), ("jerk", lim.jerk))
        missing = [k for k, v in given if v is None]
        raise InputError(
            f"the jerk-limited planner needs acceleration and jerk limits per joint; "
            f"{' and '.join(missing)} not given (add [limits] acceleration_deg_s2 / jerk_deg_s3 "
            "or _rad_s2 / _rad_s3 to the task file, or use --method 353)"
        )
    timings = dict(case.timings)
    notes: list[str] = []
    W, lim, box = case.waypoints, case.limits, case.bounds
    n = case.n

    # ---- feasibility first: the reference optimum of the coupled problem -------------------
    t0 = time.perf_counter()
    coupled_problem = DurationProblem(W, lim, box, objective=objective)
    coupled_ref = reference_optimum(coupled_problem)
    if not coupled_ref.feasible:
        raise InfeasibleError.from_search(
            f"no timing in the box [{case.lower:g}, {case.upper:g}] s satisfies the limits for "
            "all joints",
            coupled_ref.min_violation,
            coupled_ref.least_violating,
            list(coupled_ref.binding),
        )
    # the ablation depends on nothing but the case: start it now, it overlaps the other phases
    runner = AblationRunner(case, ablation_objective, runs, pop_size, max_fes, seed, n_jobs)
    runner.start()
    try:
        joint_problems = [coupled_problem.joint_problem(j) for j in range(n)]
        refs = []
        for j in range(n):
            refs.append(reference_optimum(joint_problems[j]))
            if progress:
                progress("reference", 1)
    except BaseException:
        runner.close()
        raise
    r_ab = refs[case.ablation_joint]
    runner.reference_optimum_s = float(r_ab.total_s) if r_ab.feasible else None
    timings["reference"] = time.perf_counter() - t0
    ok = False
    try:
        res = _plan_phases(
            case, algorithm, max_fes, pop_size, seed, objective, progress, toppra, timings,
            notes, coupled_problem, coupled_ref, joint_problems, refs, runner,
        )  # fmt: skip
        _jerk_limited_phase(res, method, has_aj, jerk_limited, algorithm, seed, progress)
        res.pending_ablation = runner
        if not defer_ablation:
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
    refs: list[Any],
    runner: AblationRunner,
) -> PlanResult:
    W = case.waypoints
    n = case.n

    # ---- per joint --------------------------------------------------------------------------
    t0 = time.perf_counter()
    per_d = np.zeros((n, W.shape[0] - 1))
    fallback = []
    for j in range(n):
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
        if progress:
            progress("per_joint", 1)
    per_joint = PerJointResult(
        durations=per_d,
        reference_totals=np.array([r.total_s for r in refs]),
        reference_durations=np.array([r.durations for r in refs]),
        fallback=tuple(fallback),
    )
    timings["per_joint"] = time.perf_counter() - t0

    # ---- synchronisation ------------------------------------------------------------------
    t0 = time.perf_counter()
    sync_max = check_timing(case, per_d.max(axis=0))
    dc, _ = _optimize(coupled_problem, algorithm, pop_size, max_fes, _child_seed(seed, 2))
    opt_total = float(np.sum(dc))
    note = None
    if not _feasible(coupled_problem, dc):
        note = f"{algorithm} found no feasible shared timing; the plan uses the reference optimum."
        planned_by = "reference solver"
        dc = coupled_ref.durations.copy()
    else:
        dp, _ = polish_timing(coupled_problem, dc)
        planned_by = algorithm
        if dp.sum() < dc.sum():
            dc, planned_by = dp, f"{algorithm} + local polish (SLSQP)"
        if coupled_ref.total_s < dc.sum():
            dc, planned_by = coupled_ref.durations.copy(), "reference solver (shorter)"
    if note:
        notes.append(note)
    coupled = check_timing(
        case, dc, coupled_ref, optimizer_total_s=opt_total, planned_by=planned_by, note=note
    )
    timings["synchronize"] = time.perf_counter() - t0

    # ---- manual baseline ------------------------------------------------------------------
    manual = check_timing(case, case.manual)

    # ---- the plan, sampled ----------------------------------------------------------------
    t0 = time.perf_counter()
    traj = poly_trajectory(W, dc)
    samples = _samples(case, traj)
    timings["sample"] = time.perf_counter() - t0

    # ---- TOPP-RA ------------------------------------------------------------------------------
    t0 = time.perf_counter()
    toppra_out = _toppra(case, traj) if toppra else None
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


def _samples(case: Case, traj: Any) -> PlanSamples:
    t, q, qd, qdd, qddd = traj.sample(SAMPLE_DT)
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
) -> None:
    """Plan the jerk-limited family and the stop-at-every-waypoint baseline, choose the plan,
    fill the comparison."""
    case = res.case
    want_jl = method == "jerk-limited" or (method == "auto" and has_aj)
    if enabled or want_jl:
        from planner.baseline.ruckig_stop import ruckig_stop
        from planner.timing.knot_states import plan_jerk_limited

        t0 = time.perf_counter()
        jl_lim, source = _jerk_limits(res)
        res.jerk_limits, res.jerk_limits_source = jl_lim, source
        try:
            res.jerk_limited = plan_jerk_limited(
                case.waypoints, jl_lim, algorithm=algorithm, seed=_child_seed(seed, 3),
                starts=_jerk_limited_starts(res, jl_lim),
            )  # fmt: skip
        except PlannerError as exc:
            if want_jl:
                raise
            res.notes.append(f"The jerk-limited plan was skipped: {exc}")
        res.timings["jerk_limited"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            res.ruckig_stop = ruckig_stop(case.waypoints, jl_lim)
        except PlannerError as exc:
            res.notes.append(f"ruckig stopping at every waypoint was skipped: {exc}")
        res.timings["ruckig_stop"] = time.perf_counter() - t0
        if progress:
            progress("jerk_limited", 1)
    if want_jl and res.jerk_limited is not None:
        res.trajectory = res.jerk_limited.trajectory
        res.samples = _samples(case, res.trajectory)
        res.plan_name = "jerk_limited"
        res.method_reason = (
            "--method jerk-limited"
            if method == "jerk-limited"
            else "auto: the case gives acceleration and jerk limits, so the jerk-limited family "
            "(bounded jerk, continuous acceleration, shorter) plans"
        )
    else:
        res.method_reason = (
            "--method 353"
            if method == "353"
            else "auto: the case gives no acceleration and jerk limits (the jerk-limited family "
            "needs both), so the polynomial family plans"
        )
    res.comparison = _comparison(res, res.timings)


def _toppra(case: Case, traj: Any) -> ToppraComparison:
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
    try:
        same = retime_ppoly(traj.to_ppoly(), vel, acc)
    except PlannerError as exc:
        tnotes.append(f"TOPP-RA could not retime the plan's own path: {exc}")
    t1 = time.perf_counter()
    try:
        spline = retime_spline(case.waypoints, vel, acc)
    except PlannerError as exc:
        tnotes.append(f"TOPP-RA could not retime a cubic spline through the waypoints: {exc}")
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
