"""The clearance hook: the certified distance between the arm and the task's obstacles (and
itself), for both families (:class:`planner.constraints.clearance.ClearanceLimit`).

It wraps the clearance stages of :mod:`planner.case.stages.clearance` for a case with
``[[obstacles]]`` or ``[clearance]`` (the lazy reference
:func:`~planner.case.stages.clearance.constrained_reference`, the closest approach in the
jerk-limited family's infeasibility, :func:`~planner.case.stages.clearance.clearance_report`);
its report
section stays ``section_clearance`` of :mod:`planner.report.markdown` and report.json's
``clearance`` entry (unchanged).
"""

from __future__ import annotations

from typing import Any, ClassVar

from planner.case.hooks import HookContext, PlanConstraint

__all__ = ["ClearanceHook"]


class ClearanceHook(PlanConstraint):
    """Certified clearance against ``case.checker`` (active when the case has one)."""

    key: ClassVar[str] = "clearance"
    title: ClassVar[str] = "Clearance"
    order: ClassVar[int] = 10
    finish_order: ClassVar[int] = 30  # after the torque hook's (its comparison entries)

    @classmethod
    def for_case(cls, case: Any) -> ClearanceHook | None:
        return None if getattr(case, "checker", None) is None else cls(case)

    def constraints(self) -> list[Any]:
        if not hasattr(self, "_limit"):
            from planner.constraints.clearance import ClearanceLimit

            self._limit = ClearanceLimit(self.case.checker)
        return [self._limit]

    #: its own reference stage: lazy constraint generation (planner.timing.lazy)
    has_reference_stage: ClassVar[bool] = True

    def reference(
        self, unconstrained: Any, ctx: HookContext, extra: list, allow_infeasible: bool,
        progress: Any = None,
    ) -> tuple:  # fmt: skip
        """:func:`planner.case.stages.clearance.constrained_reference` (lazy clearance, with
        the other hooks' constraints in ``extra`` after the clearance)."""
        from planner.case.stages.clearance import constrained_reference

        assert extra and extra[0] is self.constraints()[0], "the clearance comes first"
        return constrained_reference(
            self.case, extra, ctx.settings.objective, unconstrained, ctx.timings, ctx.notes,
            allow_infeasible=allow_infeasible, progress=progress,
        )  # fmt: skip

    def explain_jerk_limited(self, exc: Any, limits: Any) -> Any:
        """The jerk-limited family's infeasibility with its closest approach."""
        from planner.case.stages.clearance import with_closest

        if getattr(exc, "least_violating", None) is None:
            return exc
        return with_closest(exc, self.case, limits)

    def finish(self, res: Any, ctx: HookContext) -> Any:
        from planner.case.stages.clearance import clearance_report

        res.clearance = clearance_report(res, self.constraints()[0], ctx.unconstrained)
        return res.clearance

    def legend(self, res: Any, report: Any) -> list[str]:
        r = report.plan.result
        return [
            f"clearance: closest {r.pair[0]} - {r.pair[1]} at {r.min_distance * 1e3:.1f} mm "
            f"(margin {report.margin * 1e3:.4g} mm, certified >= {r.lower_bound * 1e3:.1f} mm)"
        ]
