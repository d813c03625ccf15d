"""Stage 6 of :func:`planner.case.plan_case`: every constraint hook's report.

The hooks' other stages run inside the ones they belong to (:mod:`planner.case.hooks`): their
constraints and :meth:`~planner.case.hooks.PlanConstraint.setup` in the reference stage,
:meth:`~planner.case.hooks.PlanConstraint.finish_polynomial` in the polynomial family's
synchronisation, :meth:`~planner.case.hooks.PlanConstraint.after_jerk_limited` between the
jerk-limited family and the choice of the family that plans. This one calls
:meth:`~planner.case.hooks.PlanConstraint.finish` (in ``finish_order``) and stores what it
returns in ``result.constraint_reports[key]``.
"""

from __future__ import annotations

from planner.case.stages.context import StageContext

__all__ = ["after_jerk_limited", "finish_hooks"]


def after_jerk_limited(sc: StageContext) -> None:
    """Every hook's :meth:`~planner.case.hooks.PlanConstraint.after_jerk_limited`."""
    for h in sc.hooks:
        h.after_jerk_limited(sc.res, sc.hook_ctx)


def finish_hooks(sc: StageContext) -> None:
    """Every hook's :meth:`~planner.case.hooks.PlanConstraint.finish`, its report stored."""
    res = sc.res
    for h in sorted(sc.hooks, key=lambda h: h.finish_order):
        report = h.finish(res, sc.hook_ctx)
        if report is not None:
            res.constraint_reports[h.key] = report
