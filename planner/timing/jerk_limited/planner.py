"""plan_jerk_limited: the stages of the jerk-limited search (starts, optimizer, polish race and
sweeps, extra constraints) and its result (docs/jerk-limited.md)."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from planner.constraints import Constraint
from planner.constraints.limits import JointLimits
from planner.errors import InfeasibleError, InputError
from planner.timing.jerk_limited.constrained import (
    DEFAULT_CONSTRAINED_FES,
    ConstrainedResult,
    respect_constraints,
)
from planner.timing.jerk_limited.polish import _polish, _race
from planner.timing.jerk_limited.problem import KnotStateProblem, _Arr
from planner.timing.jerk_limited.results import JerkLimitedPlan, SeedRun, StartPoint
from planner.timing.jerk_limited.starts import (
    _optimizer_box,
    _scales,
    _starts,
    default_starts,
)
from planner.timing.jerk_limited.sweep import _JointSweep

__all__ = ["DEFAULT_MAX_FES", "DEFAULT_POLISH_EACH", "DEFAULT_POLISH_FES", "plan_jerk_limited"]

#: Default evaluation budget of the optimizer stage of :func:`plan_jerk_limited`.
DEFAULT_MAX_FES = 600
#: Default budget of the polish stage, in ruckig segment calls (one chain = N - 1 calls).
DEFAULT_POLISH_FES = 3000
#: Default polish budget per candidate in the polish's first phase (segment calls).
DEFAULT_POLISH_EACH = 1000


def plan_jerk_limited(
    waypoints: ArrayLike,
    limits: JointLimits,
    algorithm: str = "tfho",
    max_fes: int = DEFAULT_MAX_FES,
    seed: int = 0,
    seeds: list[int] | tuple[int, ...] | None = None,
    polish: bool = True,
    pop_size: int = 20,
    starts=None,
    box_radius: float = 0.05,
    polish_fes: int = DEFAULT_POLISH_FES,
    polish_each: int = DEFAULT_POLISH_EACH,
    polish_starts: int = 2,
    spline_fes: int | None = None,
    sweeps: int = 4,
    constraints: Sequence[Constraint] = (),
    constrained_fes: int = DEFAULT_CONSTRAINED_FES,
    progress=None,
    **options,
) -> JerkLimitedPlan:
    """Plan the jerk-limited via-point trajectory of minimum total time.

    Stages (docs/jerk-limited.md has the measurements behind the defaults):

    1. start states (``starts``, default :func:`default_starts`): names from
       :data:`START_NAMES` — ``"poly353"`` (the knot states of the time-optimal
       shared-duration 3-5-...-5-3 plan under the same limits),
       ``"spline"`` (a clamped cubic spline through the waypoints with its segment times
       searched), ``"chord"`` (velocity along the neighbours' chord, zero acceleration),
       ``"zero"`` (stop at every waypoint) — and/or ``(dim,)`` arrays of normalised states
       (or ``(name, array)`` pairs, e.g. :func:`knot_states_of` a plan the caller has);
    2. the optimizer (:func:`planner.optimize.minimize`, ``algorithm``, ``pop_size``,
       ``max_fes`` chains, ``**options``) on a :class:`KnotStateProblem` whose box is the hull
       of the feasible starts widened by ``box_radius`` x a per-coordinate scale
       (``max_fes = 0`` skips it);
    3. the polish (``polish``): block Nelder-Mead in the admissible parametrisation from the
       optimizer's result and the best ``polish_starts - 1`` starts, ``polish_each`` ruckig
       segment calls each, then the best one continues until ``polish_fes`` calls in all are
       spent.

    4. extra ``constraints`` (clearance, torque, ...; see :func:`respect_constraints`): the
       best plan of stages 1-3 is checked against them; if it breaks one, the search goes on
       with them in the problem (``constrained_fes`` evaluations of constrained chains): the
       feasible point nearest to it on the way to each feasible start, the optimizer around
       them, and a Nelder-Mead polish that sees the constraints. The plan returned satisfies
       every constraint, or :class:`InfeasibleError` names what the least violating candidate
       breaks (for clearance: the closest approach found).

    ``seed`` is the optimizer's RNG seed; ``seeds`` runs stages 2-3 once per seed and keeps
    the best (the starts' polishes are shared). Deterministic per seed. Raises
    :class:`InputError` for bad input (limits missing, ...) and :class:`InfeasibleError` when
    no feasible plan was found (e.g. a position range that every candidate leaves).
    """
    t0 = time.perf_counter()
    c0 = time.process_time()
    problem = KnotStateProblem(waypoints, limits)
    _check_budgets(max_fes, polish_fes, polish_each, polish_starts, box_radius)
    if spline_fes is None:
        spline_fes = 40 * problem.n_waypoints
    if starts is None:
        starts = default_starts(problem.n_waypoints)
    run_seeds = [int(seed)] if seeds is None else [int(s) for s in seeds]
    if not run_seeds:
        raise InputError("seeds must hold at least one integer seed")
    if isinstance(starts, str):
        starts = (starts,)
    pts, d_stop, X, X0, in_order, best, notes = _start_stage(problem, list(starts), spline_fes)
    dim = problem.dim
    scale = _scales(problem, X0, d_stop)
    best_f, best_x, best_stage = best
    best_seed = run_seeds[0]
    do_polish = polish and dim > 0 and polish_fes > 0
    runs: list[SeedRun] = []
    joint_calls = 0
    box = _optimizer_box(problem, X0, scale, box_radius) if dim else None
    for s in run_seeds:
        cands = [(pts[i].total_s, pts[i].x, f"start:{pts[i].name}") for i in in_order]
        run, cur_x, calls = _run_seed(
            problem, limits, s, cands, X[0], box, scale, algorithm=algorithm,
            pop_size=pop_size, max_fes=max_fes, do_polish=do_polish,
            polish_starts=polish_starts, polish_fes=polish_fes, polish_each=polish_each,
            sweeps=sweeps, options=options,
        )  # fmt: skip
        runs.append(run)
        joint_calls += calls
        if run.total_s < best_f:
            best_f, best_x, best_stage, best_seed = run.total_s, cur_x, run.stage, s
    if constraints and math.isfinite(best_f):
        kept = _constrained_stage(
            problem, limits, constraints, best_x, X0, scale, algorithm, constrained_fes,
            pop_size, run_seeds[0], progress, options,
        )  # fmt: skip
        best_f, best_x = kept.total_s, kept.x
        best_stage = best_stage if kept.stage == "verified" else kept.stage
        notes.append(kept.note)
    if not math.isfinite(best_f):
        raise _infeasible(problem, best_x)
    traj = problem.trajectory(best_x)
    V, A = problem.decode(best_x)
    return JerkLimitedPlan(
        trajectory=traj,
        total_s=float(traj.duration),
        x=best_x.copy(),
        knot_velocities=V,
        knot_accelerations=A,
        segment_durations=traj.segment_durations,
        stop_total_s=float(d_stop.sum()),
        starts=tuple(pts),
        runs=tuple(runs),
        stage=best_stage,
        best_seed=best_seed,
        algorithm=algorithm,
        nfev=problem.nfev,
        segments=problem.chain.calls,
        joint_calls=joint_calls,
        compute_s=time.perf_counter() - t0,
        cpu_s=time.process_time() - c0,
        notes=tuple(notes),
    )


def _start_stage(
    problem: KnotStateProblem, starts: list, spline_fes: int
) -> tuple[list[StartPoint], _Arr, _Arr, _Arr, list[int], tuple[float, _Arr, str], list[str]]:
    """Stage 1: the start states. Returns the starts, the stop plan's segment durations
    ``d_stop (N-1,)``, their vectors ``X (s, dim)``, the feasible ones ``X0`` (all when none
    is), the feasible starts' indices in the order given, the best start ``(total_s, x,
    stage)`` (inf, ``X[0]``, "none" when none is feasible) and the notes."""
    pts, d_stop = _starts(problem, starts, spline_fes)
    X = np.array([p.x for p in pts]).reshape(len(pts), problem.dim)
    feas = np.array([math.isfinite(p.total_s) for p in pts])
    X0 = X[feas] if feas.any() else X
    notes: list[str] = []
    if not feas.any():
        notes.append("no start state was feasible (position range?); the search starts from "
                     "the least violating one")
    ranked = sorted(
        (i for i in range(len(pts)) if feas[i]), key=lambda i: (pts[i].total_s, i)
    )
    # polished in the order given: a start's value predicts its polished value poorly
    # (docs/jerk-limited.md), so the priority of the named starts decides
    in_order = [i for i in range(len(pts)) if feas[i]]
    best: tuple[float, _Arr, str] = (math.inf, X[0], "none")
    if ranked:
        i = ranked[0]
        best = (pts[i].total_s, pts[i].x, f"start:{pts[i].name}")
    return pts, d_stop, X, X0, in_order, best, notes


def _run_seed(
    problem: KnotStateProblem,
    limits: JointLimits,
    seed: int,
    cands: list[tuple[float, _Arr, str]],
    fallback_x: _Arr,
    box: _Arr | None,
    scale: _Arr,
    *,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    do_polish: bool,
    polish_starts: int,
    polish_fes: int,
    polish_each: int,
    sweeps: int,
    options: dict,
) -> tuple[SeedRun, _Arr, int]:
    """Stages 2-3 for one RNG ``seed`` from the candidates ``cands`` (the feasible starts):
    the optimizer, then the polish. Returns the run, its best ``x`` and the sweeps'
    single-joint ruckig calls."""
    r0 = time.perf_counter()
    calls0 = problem.chain.calls
    nfev0 = problem.nfev
    opt_f = math.nan
    joint_calls = 0
    if problem.dim > 0 and max_fes > 0:
        opt_f, opt_x = _optimizer_stage(
            problem, limits, box, seed, algorithm, pop_size, max_fes, options
        )
        if math.isfinite(opt_f):
            cands.insert(0, (opt_f, opt_x, "optimizer"))
    if not cands:
        cands.append((math.inf, fallback_x, "none"))
    if do_polish:
        cur_f, cur_x, stage, joint_calls = _polish_stage(
            problem, cands, scale, seed, polish_starts, polish_fes, polish_each, sweeps
        )
    else:
        cur_f, cur_x, stage = min(cands, key=lambda c: c[0])
    run = SeedRun(
        seed=seed,
        total_s=float(cur_f),
        optimizer_total_s=opt_f,
        stage=stage,
        nfev=problem.nfev - nfev0,
        segments=problem.chain.calls - calls0,
        compute_s=time.perf_counter() - r0,
    )
    return run, cur_x, joint_calls


def _check_budgets(
    max_fes: int, polish_fes: int, polish_each: int, polish_starts: int, box_radius: float
) -> None:
    """InputError for a negative or non-integer budget, ``polish_starts < 1`` or a
    ``box_radius`` outside (0, 2]."""
    for name, value in (("max_fes", max_fes), ("polish_fes", polish_fes),
                        ("polish_each", polish_each)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
            raise InputError(f"{name} must be an integer >= 0, got {value!r}")
    if not isinstance(polish_starts, (int, np.integer)) or polish_starts < 1:
        raise InputError(f"polish_starts must be an integer >= 1, got {polish_starts!r}")
    if not (isinstance(box_radius, (int, float)) and 0 < box_radius <= 2):
        raise InputError(f"box_radius must be in (0, 2], got {box_radius!r}")


def _optimizer_stage(
    problem: KnotStateProblem,
    limits: JointLimits,
    box: _Arr | None,
    seed: int,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    options: dict,
) -> tuple[float, _Arr]:
    """Stage 2: the optimizer on the problem restricted to ``box`` (sharing ``problem``'s
    ruckig chain and counting its evaluations there). Returns ``(total_s, x)`` of its result
    (``total_s`` inf when infeasible)."""
    from planner.optimize import minimize

    sub = KnotStateProblem(problem.waypoints, limits, box=box)
    sub.chain = problem.chain
    res = minimize(sub, sub.bounds, algorithm=algorithm, pop_size=pop_size,
                   max_fes=max_fes, seed=seed, **options)  # fmt: skip
    problem.nfev += sub.nfev
    return float(problem.totals(res.x[None])[0]), res.x.copy()


def _polish_stage(
    problem: KnotStateProblem,
    cands: list[tuple[float, _Arr, str]],
    scale: _Arr,
    seed: int,
    polish_starts: int,
    polish_fes: int,
    polish_each: int,
    sweeps: int,
) -> tuple[float, _Arr, str, int]:
    """Stage 3: the race of polishes over the first ``polish_starts`` candidates, then
    ``sweeps`` per-joint sweeps (each followed by a short polish) on a third of the budget.
    Returns the best ``(total_s, x, stage)`` over the result and ``cands``, and the sweeps'
    single-joint ruckig calls."""
    racers = cands[:polish_starts]
    tail = polish_fes // 3 if sweeps > 0 else 0
    cur_f, cur_x, stage = _race(problem, racers, scale, polish_fes - tail, polish_each)
    joint_calls = 0
    if sweeps > 0 and math.isfinite(cur_f):
        rng = np.random.default_rng(seed)
        js = _JointSweep(problem, scale)
        y = problem.from_admissible(cur_x)
        for _rep in range(sweeps):
            y, _ = js.sweep(y, rng)
            px, _ = _polish(problem, problem.to_admissible(y), scale, tail // sweeps)
            y = problem.from_admissible(px)
        px = problem.to_admissible(y)
        pf = float(problem.totals(px[None])[0])
        if math.isfinite(pf) and pf < cur_f:
            origin = stage.split("polish:", 1)[-1]
            cur_f, cur_x, stage = pf, px, f"polish:{origin}"
        joint_calls += js.calls
    for c in cands:
        if c[0] < cur_f:
            cur_f, cur_x, stage = c
    return cur_f, cur_x, stage, joint_calls


def _constrained_stage(
    problem: KnotStateProblem,
    limits: JointLimits,
    constraints: Sequence[Constraint],
    best_x: _Arr,
    starts: _Arr,
    scale: _Arr,
    algorithm: str,
    max_fes: int,
    pop_size: int,
    seed: int,
    progress,
    options: dict,
) -> ConstrainedResult:
    """Stage 4: :func:`respect_constraints` on the best plan; raises :class:`InfeasibleError`
    naming what the least violating candidate breaks when nothing satisfies them."""
    kept = respect_constraints(
        problem, limits, constraints, best_x, starts,
        algorithm=algorithm, max_fes=max_fes, pop_size=pop_size, seed=seed,
        scale=scale, progress=progress, **options,
    )  # fmt: skip
    if not math.isfinite(kept.total_s):
        err = InfeasibleError(
            "no jerk-limited plan satisfies the constraints"
            + (f"; binding: {', '.join(kept.binding)}" if kept.binding else "")
            + f"; smallest relative violation {kept.violation:.4g}"
        )
        err.min_violation = kept.violation
        err.least_violating = kept.x.copy()
        err.binding = list(kept.binding)
        raise err
    return kept


def _infeasible(problem: KnotStateProblem, best_x: _Arr) -> InfeasibleError:
    """The error for a search that found no feasible plan (position range or knot states)."""
    v = float(problem.violation(best_x[None])[0])
    err = InfeasibleError(
        f"no feasible jerk-limited plan found: smallest relative violation {v:.6g} "
        f"(position range or knot states)"
    )
    err.min_violation = v
    err.least_violating = best_x.copy()
    err.binding = []
    return err
