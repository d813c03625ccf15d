"""The clearance constraint's stages (wrapped by :mod:`planner.case.hooks.clearance`): the lazy
reference of the coupled problem with the certified clearance, the closest approach in the
jerk-limited family's infeasibility, and the certified re-check of the plan and of the other
motions of the comparison (:class:`planner.case.results.ClearanceReport`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planner.case.results import Case, ClearanceCheck, ClearanceReport, PlanResult
from planner.case.stages.context import Progress
from planner.constraints import Constraint
from planner.constraints.limits import JointLimits
from planner.errors import InfeasibleError, PlannerError
from planner.families import JERK_LIMITED, POLYNOMIAL, family_of_plan
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import poly_trajectory

__all__ = [
    "CLEARANCE_OPTIMIZER_FES",
    "CLEARANCE_REFERENCE",
    "OTHER_CLEARANCE_TOL",
    "PLAN_CLEARANCE_TOL",
    "clearance_report",
    "closest_approach",
    "closest_approach_at",
    "constrained_reference",
    "with_closest",
]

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


def constrained_reference(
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
    (:mod:`planner.case.stages.polynomial`). Raises :class:`InfeasibleError` naming the
    closest approach found when no timing keeps it, unless ``allow_infeasible`` (the
    jerk-limited family plans, and may bend around it): then the kinematic optimum stays the
    polynomial entry of the comparison, marked infeasible.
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
            f"; piece {lazy.fixed_piece + 1} is a straight line in joint space for every timing"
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


def clearance_report(res: PlanResult, clr: Any, unconstrained: Any) -> ClearanceReport:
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


def with_closest(exc: InfeasibleError, case: Case, limits: JointLimits) -> InfeasibleError:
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
