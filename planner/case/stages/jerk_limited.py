"""Stage 4 of :func:`planner.case.plan_case`: the jerk-limited family (ruckig segments, knot
states searched: :func:`planner.timing.knot_states.plan_jerk_limited`).

:func:`plan` is :attr:`planner.families.JERK_LIMITED`'s planner: it runs when that family is
asked for (or chosen by ``auto``) and when the comparison wants it (``settings.jerk_limited``),
with the constraint hooks' constraints, under :func:`jerk_limits`.
"""

from __future__ import annotations

import time

import numpy as np

from planner.case.progress import start_phase, step
from planner.case.results import Plan, PlanResult
from planner.case.stages.context import StageContext, child_seed
from planner.constraints.limits import JointLimits
from planner.errors import InfeasibleError, PlannerError
from planner.families import JERK_LIMITED

__all__ = ["jerk_limited_starts", "jerk_limits", "plan"]


def plan(sc: StageContext) -> Plan | None:
    """Plan the jerk-limited family into ``sc.result`` (``jerk_limited``, ``jerk_limits``,
    ``jerk_limits_source``; the first step of the ``"jerk_limited"`` progress phase, timing
    ``jerk_limited``) and return its :class:`Plan` (``None``: skipped with a note).

    When no knot states satisfy every hook's constraints, the search is retried without the
    hooks a uniform slow-down repairs (:attr:`PlanConstraint.slow_down_repairs`). Raises the
    family's :class:`InfeasibleError` (explained by the hooks) when it was asked for by name,
    or by ``auto`` with no feasible polynomial plan to fall back on."""
    from planner.timing.knot_states import plan_jerk_limited

    res, case, s, hooks, progress = sc.res, sc.case, sc.settings, sc.hooks, sc.progress
    t0 = time.perf_counter()
    start_phase(progress, "jerk_limited", 2)
    jl_lim, source = jerk_limits(res)
    res.jerk_limits, res.jerk_limits_source = jl_lim, source
    extra = [c for h in hooks for c in h.constraints()]
    # the hooks a uniform slow-down repairs (after_jerk_limited) may be left to it when no
    # knot states satisfy them: the search is retried without them
    firm = [c for h in hooks if not h.slow_down_repairs for c in h.constraints()]
    try:
        try:
            res.jerk_limited = plan_jerk_limited(
                case.waypoints, jl_lim, algorithm=s.algorithm, seed=child_seed(s.seed, 3),
                constraints=extra,
                starts=jerk_limited_starts(res, jl_lim), progress=progress,
            )  # fmt: skip
        except InfeasibleError:
            if len(firm) == len(extra):
                raise
            res.jerk_limited = plan_jerk_limited(
                case.waypoints, jl_lim, algorithm=s.algorithm, seed=child_seed(s.seed, 3),
                constraints=firm, starts=jerk_limited_starts(res, jl_lim),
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
        if sc.method == JERK_LIMITED.name or (sc.want_jl and not (extra and res.coupled.feasible)):
            raise exc from None
        res.notes.append(f"The jerk-limited plan was skipped: {exc}")
    res.timings["jerk_limited"] = time.perf_counter() - t0
    step(progress, "jerk_limited")
    return res.plans.get(JERK_LIMITED.name)


def jerk_limits(res: PlanResult) -> tuple[JointLimits, str]:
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


def jerk_limited_starts(res: PlanResult, jl_lim: JointLimits) -> tuple:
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
