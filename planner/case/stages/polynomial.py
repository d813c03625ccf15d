"""Stage 2 of :func:`planner.case.plan_case`: the polynomial family (3-5-3, 3-5-...-5-3).

:func:`plan` is :attr:`planner.families.POLYNOMIAL`'s planner. Its steps:

* **per_joint** -- every joint's time-optimal durations with the chosen optimizer (the
  paper's Table 10), each with its gap to the reference (a joint the optimizer finds no
  feasible timing for gets its reference);
* **synchronize** -- the paper's max-per-segment synchronisation (re-checked for every joint)
  and the coupled problem: the optimizer's best timing, polished locally, or the reference's
  where that is shorter (``TimingCheck.planned_by`` says which planned); the hooks'
  :meth:`~planner.case.hooks.PlanConstraint.finish_polynomial` last;
* **sample** -- the plan sampled at <= 10 ms with the knots, the tool path by FK.
"""

from __future__ import annotations

import time

import numpy as np

from planner.case.progress import start_phase, step
from planner.case.results import PerJointResult, Plan, PlanResult, TimingCheck
from planner.case.stages.context import (
    TIE_TOL_S,
    StageContext,
    check_timing,
    child_seed,
    is_feasible,
    optimize,
    plan_samples,
)
from planner.families import POLYNOMIAL
from planner.timing.problem import poly_trajectory
from planner.timing.reference import polish_timing

__all__ = ["plan", "per_joint", "synchronize"]


def plan(sc: StageContext) -> Plan:
    """Plan the polynomial family on ``sc`` (after the reference stage): make
    ``sc.result``, the :class:`PlanResult` with this plan as its trajectory, and return the
    family's :class:`Plan`."""
    s = sc.settings
    per = per_joint(sc)
    sync_max, coupled = synchronize(sc, per)
    t0 = time.perf_counter()
    traj = poly_trajectory(sc.case.waypoints, coupled.durations)
    samples = plan_samples(sc.case, traj)
    sc.timings["sample"] = time.perf_counter() - t0
    sc.result = PlanResult(
        case=sc.case,
        algorithm=s.algorithm,
        objective=s.objective,
        seed=int(s.seed),
        max_fes=int(s.max_fes),
        pop_size=int(s.pop_size),
        per_joint=per,
        sync_max=sync_max,
        coupled=coupled,
        manual=None,
        ablation=sc.runner.empty(),
        toppra=None,
        trajectory=traj,
        samples=samples,
        timings=sc.timings,
        notes=sc.notes,
        poly_trajectory=traj,
    )
    return sc.result.plans[POLYNOMIAL.name]


def per_joint(sc: StageContext) -> PerJointResult | None:
    """Every joint's own optimum (``None`` unless ``sc.do_per_joint``); timing ``per_joint``."""
    case, s, progress = sc.case, sc.settings, sc.progress
    n = case.n
    t0 = time.perf_counter()
    per_d = np.zeros((n, case.waypoints.shape[0] - 1))
    fallback = []
    if sc.do_per_joint:
        start_phase(progress, "per_joint", n)
    for j in range(n) if sc.do_per_joint else ():
        problem = sc.joint_problems[j]
        d, _ = optimize(problem, s.algorithm, s.pop_size, s.max_fes, child_seed(s.seed, 1, j))
        if not is_feasible(problem, d):
            sc.notes.append(
                f"Joint {j + 1}: {s.algorithm} found no feasible timing; the reference optimum "
                "is used for it."
            )
            fallback.append(j)
            d = sc.refs[j].durations.copy()
        per_d[j] = d
        step(progress, "per_joint")
    refs = sc.refs
    out = (
        PerJointResult(
            durations=per_d,
            reference_totals=np.array([refs[j].total_s for j in range(n)]),
            reference_durations=np.array([refs[j].durations for j in range(n)]),
            fallback=tuple(fallback),
        )
        if sc.do_per_joint
        else None
    )
    sc.timings["per_joint"] = time.perf_counter() - t0
    return out


def synchronize(
    sc: StageContext, per: PerJointResult | None
) -> tuple[TimingCheck | None, TimingCheck]:
    """``(sync_max, coupled)``: the max-per-segment synchronisation of ``per`` (``None``
    without it) and the coupled timing that plans; timing ``synchronize``."""
    from planner.case.stages.clearance import CLEARANCE_OPTIMIZER_FES

    case, s, progress = sc.case, sc.settings, sc.progress
    algorithm, max_fes = s.algorithm, s.max_fes
    problem, ref, check = sc.coupled_problem, sc.coupled_ref, sc.full_check
    assert problem is not None
    t0 = time.perf_counter()
    start_phase(progress, "synchronize", 1)
    sync_max = check_timing(case, per.durations.max(axis=0)) if per is not None else None
    fes = max_fes
    if check is not None and problem.constraints.get("clearance") is not None:
        # the clearance is in the search: every candidate samples the arm (a bounded budget)
        fes = min(max_fes, CLEARANCE_OPTIMIZER_FES)
        if fes < max_fes:
            sc.notes.append(
                f"With the clearance constraint active the optimizer ran {fes} evaluations "
                f"(CLEARANCE_OPTIMIZER_FES) instead of {max_fes}: each one samples the arm "
                "against the obstacles; the reference solver's optimum bounds the plan."
            )
    dc, _ = optimize(problem, algorithm, s.pop_size, fes, child_seed(s.seed, 2))
    opt_total = float(np.sum(dc))
    note = None
    if not is_feasible(problem, dc) or (check is not None and not check(dc)):
        note = f"{algorithm} found no feasible shared timing; the plan uses the reference optimum."
        planned_by = "reference solver"
        dc = ref.durations.copy()
    else:
        dp, _ = polish_timing(problem, dc)
        planned_by = algorithm
        if dp.sum() < dc.sum() and (check is None or check(dp)):
            dc, planned_by = dp, f"{algorithm} + local polish (SLSQP)"
        if ref.total_s < dc.sum():
            gain = float(dc.sum() - ref.total_s)
            planned_by = (
                f"reference solver ({gain:.2g} s shorter)"
                if gain > TIE_TOL_S
                else "reference solver (the same total as the optimizer's within 1e-6 s)"
            )
            dc = ref.durations.copy()
    for h in sc.hooks:
        dc, planned_by = h.finish_polynomial(problem, dc, planned_by)
    if note:
        sc.notes.append(note)
    coupled = check_timing(
        case, dc, ref, optimizer_total_s=opt_total, planned_by=planned_by, note=note
    )
    sc.timings["synchronize"] = time.perf_counter() - t0
    step(progress, "synchronize")
    return sync_max, coupled
