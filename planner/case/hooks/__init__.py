"""Constraint hooks: one file per constraint kind of the planning pipeline.

A :class:`PlanConstraint` is everything a constraint kind needs from the pipeline, in one
object: its task-file entry (``[limits]`` keys it parses), the
:class:`planner.constraints.Constraint` objects it adds to the timing problems of BOTH
families (:func:`planner.case.plan.case_constraints`), its part of the reference solve, its
final check of the plans, its report section, its report.json entry and its line in the
animation's legend. :func:`planner.case.plan_case`, the batch (through ``plan_case``), the
Pareto search (hooks with :attr:`PlanConstraint.in_pareto`), the report and the animation
call every hook active on a case; none of them names a kind.

A new kind is one module in this package defining one subclass (found by
:func:`hook_classes`, ordered by :attr:`PlanConstraint.order`), plus, when its limit is new,
its :class:`planner.constraints.Constraint` in ``planner/constraints/``. Implementations:

* ``clearance`` (:mod:`planner.case.hooks.clearance`): the certified distance to obstacles,
  wrapping :func:`planner.case.stages.clearance.constrained_reference` /
  ``clearance_report``;
* ``torque`` (:mod:`planner.case.hooks.torque`): joint torques, wrapping
  :func:`planner.case.torque.torque_setup` / ``finish_torque``;
* ``tcp_speed`` (:mod:`planner.case.hooks.tcp_speed`): the speed of the tool frame.

Stages, in the order :func:`plan_case` calls them (every method has a do-nothing default):

1. :meth:`PlanConstraint.constraints` -- joined to the coupled polynomial problem (its
   reference optimum is solved with them) and to the jerk-limited knot-state search;
2. :meth:`PlanConstraint.setup` -- replace the coupled problem and its reference (torque);
3. :meth:`PlanConstraint.finish_polynomial` -- the final timing of the polynomial plan;
4. :meth:`PlanConstraint.after_jerk_limited` -- the jerk-limited and stop-at-every-waypoint
   plans, before the family that plans is chosen;
5. :meth:`PlanConstraint.finish` -- the typed report object, stored in
   ``PlanResult.constraint_reports[key]``; :meth:`report_md`, :meth:`report_json`,
   :meth:`legend` render it.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from typing import Any, ClassVar

__all__ = [
    "HookContext",
    "PlanConstraint",
    "case_hooks",
    "hook_classes",
    "legend_lines",
    "limit_keys",
    "parse_limits",
    "reported",
]


@dataclass(eq=False)
class HookContext:
    """What the hooks of one :func:`plan_case` call share: ``settings`` (a
    :class:`planner.case.settings.PlanSettings`), ``timings`` and ``notes`` of the plan (they
    become ``PlanResult.timings`` / ``notes``), ``unconstrained`` (the kinematic reference
    optimum of the coupled problem, a :class:`planner.timing.ReferenceResult`),
    ``allow_infeasible`` (the jerk-limited family plans: a polynomial timing that no search
    makes keep a hook's limit is a comparison row marked infeasible, not an error)."""

    settings: Any
    timings: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    unconstrained: Any = None
    allow_infeasible: bool = False
    progress: Any = None


class PlanConstraint:
    """One constraint kind of the pipeline, bound to one case (see the module docstring).

    Class attributes: :attr:`key` (report.json's ``constraints`` key, the kind's name),
    :attr:`title` (report section), :attr:`order` (position among the hooks), :attr:`limit_keys`
    (``[limits]`` keys of the task file it owns), :attr:`in_pareto` (its constraints join the
    Pareto problem). Instances: made by :meth:`for_case`, used for one plan.
    """

    key: ClassVar[str] = ""
    title: ClassVar[str] = ""
    order: ClassVar[int] = 100
    limit_keys: ClassVar[frozenset[str]] = frozenset()
    in_pareto: ClassVar[bool] = False
    #: position of :meth:`finish` among the hooks (default: :attr:`order`)
    finish_order: ClassVar[int] = 100
    #: a uniform slow-down repairs the constraints (:meth:`after_jerk_limited` does it): when
    #: no jerk-limited knot states satisfy them, that family is searched without them
    slow_down_repairs: ClassVar[bool] = False

    def __init__(self, case: Any, spec: Any = None) -> None:
        self.case = case
        self.spec = spec

    # ---- the task file ------------------------------------------------------------------
    @classmethod
    def parse_limits(cls, source: str, table: dict[str, Any]) -> Any:
        """The hook's configuration from its :attr:`limit_keys` in the task file's ``[limits]``
        (only called when one is present; ``source`` for messages); raises
        :class:`planner.errors.FileFormatError` naming the key."""
        return None

    @classmethod
    def for_case(cls, case: Any) -> PlanConstraint | None:
        """The hook bound to ``case``, or ``None`` when the case does not use it (default:
        bound when the case has this hook's task-file configuration)."""
        spec = getattr(case, "constraint_specs", {}).get(cls.key)
        return None if spec is None else cls(case, spec)

    def check_case(self, spec: Any = None) -> None:
        """Checks when the case is made from the task file ``spec`` (a
        :class:`planner.case.waypoints.WaypointSpec`; e.g. the waypoints against the limit, or
        a default duration box too small for it); raise :class:`planner.errors.InputError` /
        ``InfeasibleError``."""

    # ---- planning -----------------------------------------------------------------------
    def constraints(self) -> list[Any]:
        """The :class:`planner.constraints.Constraint` objects both families' timing problems
        carry (the same objects for every call)."""
        return []

    def inactive_note(self) -> str:
        """The note when the kinematic optimum already satisfies :meth:`constraints`."""
        kinds = ", ".join(c.kind for c in self.constraints())
        return f"The kinematically fastest timing keeps the {kinds} limit: it is inactive."

    def active_note(self, unconstrained_s: float, total_s: float) -> str:
        """The note when the reference with the constraints is slower than without."""
        kinds = ", ".join(c.kind for c in self.constraints())
        return (
            f"The kinematically fastest timing ({unconstrained_s:.4f} s) breaks the {kinds} "
            f"limit; with it the reference optimum is {total_s:.4f} s."
        )

    #: the hook solves the coupled reference itself (:meth:`reference`), with every hook's
    #: constraints (the first such hook does; the others use the generic stage)
    has_reference_stage: ClassVar[bool] = False

    def reference(
        self, unconstrained: Any, ctx: HookContext, extra: list, allow_infeasible: bool,
        progress: Any = None,
    ) -> tuple:  # fmt: skip
        """``(problem, reference)`` of the coupled polynomial problem with ``extra`` (only when
        :attr:`has_reference_stage`)."""
        raise NotImplementedError(f"{type(self).__name__} has no reference stage of its own")

    @property
    def reference_budget(self) -> dict[str, int]:
        """Settings of :func:`planner.timing.reference_optimum` on the coupled problem with
        :meth:`constraints` (the smallest of every active hook's is used; ``{}``: default)."""
        return {}

    def infeasible(self, ref: Any, unconstrained: Any) -> tuple[Any, str]:
        """``(InfeasibleError, note)`` when no polynomial timing satisfies :meth:`constraints`
        (the note when the jerk-limited family may still plan)."""
        from planner.errors import InfeasibleError

        case = self.case
        kinds = ", ".join(c.kind for c in self.constraints())
        err = InfeasibleError.from_search(
            f"no timing in the box [{case.lower:g}, {case.upper:g}] s keeps the {kinds} limit "
            f"(the joint limits alone allow {unconstrained.total_s:.4f} s)",
            ref.min_violation,
            ref.least_violating,
            list(ref.binding),
        )
        note = (
            f"No polynomial timing keeps the {kinds} limit; its entry in the comparison is the "
            "kinematically fastest timing (infeasible), the jerk-limited family plans."
        )
        return err, note

    def explain_jerk_limited(self, exc: Any, limits: Any) -> Any:
        """The jerk-limited family's :class:`InfeasibleError` ``exc``, with what this hook
        knows added (default: unchanged)."""
        return exc

    def setup(self, problem: Any, reference: Any, ctx: HookContext, extra: list) -> tuple:
        """``(problem, reference)`` of the coupled polynomial problem after this hook (default:
        unchanged). ``extra``: every hook's :meth:`constraints`."""
        return problem, reference

    def finish_polynomial(self, problem: Any, durations: Any, planned_by: str) -> tuple:
        """``(durations (N-1,), planned_by)``: the polynomial plan's final timing."""
        return durations, planned_by

    def after_jerk_limited(self, res: Any, ctx: HookContext) -> None:
        """Adjust ``res.jerk_limited`` / ``res.ruckig_stop`` (before the family is chosen)."""

    def finish(self, res: Any, ctx: HookContext) -> Any:
        """The typed report object of this hook (``None``: nothing to report)."""
        return None

    # ---- outputs ------------------------------------------------------------------------
    def report_md(self, res: Any, report: Any) -> list[str]:
        """report.md lines of its section (``[]``: none, or the section lives elsewhere)."""
        return []

    def report_json(self, res: Any, report: Any) -> Any:
        """report.json's ``constraints[key]`` (``None``: no entry)."""
        return None

    def legend(self, res: Any, report: Any) -> list[str]:
        """Lines of the animation's legend."""
        return []

    def __repr__(self) -> str:
        return f"{type(self).__name__}(key={self.key!r})"


_CLASSES: tuple[type[PlanConstraint], ...] | None = None


def hook_classes() -> tuple[type[PlanConstraint], ...]:
    """Every :class:`PlanConstraint` subclass of the modules in this package, by
    :attr:`PlanConstraint.order` (imported once)."""
    global _CLASSES
    if _CLASSES is None:
        found: list[type[PlanConstraint]] = []
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
            mod = importlib.import_module(f"{__name__}.{info.name}")
            for obj in vars(mod).values():
                if (
                    isinstance(obj, type)
                    and issubclass(obj, PlanConstraint)
                    and obj is not PlanConstraint
                    and obj.__module__ == mod.__name__
                    and obj.key
                ):
                    found.append(obj)
        keys = [c.key for c in found]
        dup = {k for k in keys if keys.count(k) > 1}
        if dup:  # pragma: no cover - a programming error
            raise RuntimeError(f"two constraint hooks share the key {sorted(dup)[0]!r}")
        _CLASSES = tuple(sorted(found, key=lambda c: (c.order, c.key)))
    return _CLASSES


def limit_keys() -> frozenset[str]:
    """Every ``[limits]`` key a hook owns."""
    return frozenset().union(*(c.limit_keys for c in hook_classes()))


def parse_limits(source: str, table: dict[str, Any]) -> dict[str, Any]:
    """``{hook key: configuration}`` of the hooks whose ``[limits]`` keys ``table`` has."""
    out: dict[str, Any] = {}
    for cls in hook_classes():
        if cls.limit_keys & set(table):
            spec = cls.parse_limits(source, table)
            if spec is not None:
                out[cls.key] = spec
    return out


def case_hooks(case: Any) -> list[PlanConstraint]:
    """The hooks active on ``case``, bound to it, in order."""
    out = []
    for cls in hook_classes():
        h = cls.for_case(case)
        if h is not None:
            out.append(h)
    return out


def reported(res: Any) -> list[tuple[PlanConstraint, Any]]:
    """``(hook, report)`` of every hook that reported on the plan ``res``
    (``res.constraint_reports``), in hook order: what the report, report.json and the
    animation's legend render."""
    out = []
    reports = getattr(res, "constraint_reports", {}) or {}
    for cls in hook_classes():
        if cls.key in reports:
            spec = getattr(res.case, "constraint_specs", {}).get(cls.key)
            out.append((cls(res.case, spec), reports[cls.key]))
    return out


def legend_lines(res: Any) -> list[str]:
    """The animation's legend lines of every hook that reported on ``res``."""
    return [line for h, r in reported(res) for line in h.legend(res, r)]
