"""The torque hook: joint torque limits (``[limits] torque_nm`` / ``torque = "robot"``, or the
CLI's ``--torque-limits``) for both families.

It wraps the torque stages of :mod:`planner.case.torque` (:func:`torque_setup`,
:meth:`TorqueContext.finish`, :meth:`TorqueContext.slow_jerk_limited`, :func:`finish_torque`)
without changing them; its report section stays ``section_torque`` of
:mod:`planner.report.markdown` and report.json's ``torque`` entry (``PlanResult.torque``).
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

from planner.case.hooks import HookContext, PlanConstraint

__all__ = ["TorqueHook"]


class TorqueHook(PlanConstraint):
    """Torque limits ``case.torque_limits`` (active when set)."""

    key: ClassVar[str] = "torque"
    title: ClassVar[str] = "Torque limits"
    order: ClassVar[int] = 20
    finish_order: ClassVar[int] = 20

    ctx: Any = None

    @classmethod
    def for_case(cls, case: Any) -> TorqueHook | None:
        return None if getattr(case, "torque_limits", None) is None else cls(case)

    def setup(self, problem: Any, reference: Any, ctx: HookContext, extra: list) -> tuple:
        from planner.case.torque import torque_setup

        t1 = time.perf_counter()
        self.ctx, problem, reference = torque_setup(
            self.case, problem, reference, ctx.settings.objective, extra=extra,
            allow_infeasible=ctx.allow_infeasible, progress=ctx.progress,
        )  # fmt: skip
        if self.ctx.polynomial_infeasible:
            ctx.notes.append(self.ctx.polynomial_infeasible)
        ctx.timings["torque_reference"] = time.perf_counter() - t1
        return problem, reference

    def finish_polynomial(self, problem: Any, durations: Any, planned_by: str) -> tuple:
        return self.ctx.finish(problem, durations, planned_by)

    def after_jerk_limited(self, res: Any, ctx: HookContext) -> None:
        t0 = time.perf_counter()
        self.ctx.progress = ctx.progress
        self.ctx.slow_jerk_limited(res)
        res.timings["torque_slow_down"] = time.perf_counter() - t0

    def finish(self, res: Any, ctx: HookContext) -> Any:
        from planner.case.torque import finish_torque

        self.ctx.progress = ctx.progress
        finish_torque(res, self.ctx, ctx.settings.toppra)
        return res.torque

    def legend(self, res: Any, report: Any) -> list[str]:
        c = report.check
        return [f"torque: peak {c.max_ratio:.3f} x limit (joint {c.joint}, t = {c.time_s:.3f} s)"]
