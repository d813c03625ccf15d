"""Stage 1 of :func:`planner.case.plan_case`: feasibility first.

The reference optimum (:func:`planner.timing.reference_optimum`) of the coupled duration
problem (all joints share the N-1 durations), then with the constraint hooks' constraints
(the clearance hook's lazy stage, :mod:`planner.case.stages.clearance`, or the generic one
here), the hooks' :meth:`~planner.case.hooks.PlanConstraint.setup`, and every wanted joint's
own problem (the paper's Table 10 and the ablation's optimum).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planner.case.hooks import PlanConstraint
from planner.case.progress import step
from planner.case.results import Case
from planner.case.stages.context import StageContext
from planner.constraints import Constraint
from planner.errors import InfeasibleError
from planner.timing import DurationProblem, reference_optimum

__all__ = ["coupled_reference", "hooks_reference", "joint_references"]


def coupled_reference(sc: StageContext) -> None:
    """Fill ``sc.kinematic_problem``, ``sc.coupled_problem`` and ``sc.coupled_ref`` (and
    ``sc.hook_ctx.unconstrained``); one step of the ``"reference"`` progress phase.

    Raises :class:`InfeasibleError` naming the binding joint limits when no timing in the box
    satisfies the joint limits, or a hook's when none satisfies its constraints (unless the
    jerk-limited family plans: it may still find one)."""
    case, s = sc.case, sc.settings
    kinematic_problem = DurationProblem(
        case.waypoints, case.limits, case.bounds, objective=s.objective
    )
    coupled_ref = reference_optimum(kinematic_problem)
    if not coupled_ref.feasible:
        raise InfeasibleError.from_search(
            f"no timing in the box [{case.lower:g}, {case.upper:g}] s satisfies the limits for "
            "all joints",
            coupled_ref.min_violation,
            coupled_ref.least_violating,
            list(coupled_ref.binding),
        )
    sc.kinematic_problem = kinematic_problem
    coupled_problem, unconstrained = kinematic_problem, coupled_ref
    sc.hook_ctx.unconstrained = unconstrained
    hooks, extra = sc.hooks, sc.extra
    if extra:
        own = next((h for h in hooks if h.has_reference_stage), None)
        if own is not None:  # clearance: its lazy reference, with every hook's constraint
            coupled_problem, coupled_ref = own.reference(
                coupled_ref, sc.hook_ctx, extra, allow_infeasible=sc.want_jl,
                progress=sc.progress,
            )  # fmt: skip
        else:
            coupled_problem, coupled_ref = hooks_reference(
                case, extra, s.objective, coupled_ref, sc.timings, sc.notes, sc.want_jl, hooks
            )
    for h in hooks:
        coupled_problem, coupled_ref = h.setup(coupled_problem, coupled_ref, sc.hook_ctx, extra)
    sc.coupled_problem, sc.coupled_ref = coupled_problem, coupled_ref
    step(sc.progress, "reference")


def joint_references(sc: StageContext) -> None:
    """Fill ``sc.joint_problems`` (every joint's own problem) and ``sc.refs`` (the reference
    optimum of every joint in ``sc.wanted``), one ``"reference"`` progress step each; give the
    ablation runner its joint's optimum."""
    assert sc.kinematic_problem is not None
    sc.joint_problems = [sc.kinematic_problem.joint_problem(j) for j in range(sc.case.n)]
    for j in sorted(sc.wanted):
        sc.refs[j] = reference_optimum(sc.joint_problems[j])
        step(sc.progress, "reference")
    r_ab = sc.refs.get(sc.case.ablation_joint)
    sc.runner.reference_optimum_s = (
        float(r_ab.total_s) if r_ab is not None and r_ab.feasible else None
    )


def hooks_reference(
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
    :func:`planner.case.stages.clearance.constrained_reference`, lazy).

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
