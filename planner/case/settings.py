"""How a case is planned: :class:`PlanSettings`, one frozen object with its defaults in one place.

:func:`planner.case.plan_case`, the batch (:class:`planner.case.batch.BatchSettings`), the
comparison suite (:class:`planner.case.compare.SuiteSettings`) and the CLI share these
settings; they read their defaults from here instead of repeating them::

    from planner.case import plan_case
    from planner.case.settings import PlanSettings

    res = plan_case(case, PlanSettings(max_fes=600, runs=0, n_jobs=1))
    res = plan_case(case, max_fes=600, runs=0, n_jobs=1)      # the same (keywords map onto it)

``settings.replace(**changes)`` gives a changed copy (validated). The progress callback is not
a setting (it is an argument of :func:`plan_case`): settings are plain, picklable data.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from planner.errors import InputError

__all__ = ["PlanSettings", "DEFAULTS"]


@dataclass(frozen=True)
class PlanSettings:
    """Everything :func:`planner.case.plan_case` takes besides the case.

    Attributes
    ----------
    algorithm: optimizer registry name (``"tfho"``, ``"fho"``, ``"pso"``...).
    max_fes, pop_size: budget and population of every optimisation (evaluations, individuals).
    runs: ablation runs per algorithm (0 skips the ablation).
    seed: master seed; every optimisation gets its own child seed.
    objective: ``"scaled"`` or ``"penalty"`` (see :mod:`planner.objectives`).
    n_jobs: processes for the ablation; 1 runs it in this process.
    toppra: run the TOPP-RA comparison.
    defer_ablation: return while the ablation still runs (see :func:`plan_case`).
    ablation_objective: objective of the ablation (``"penalty"``: the paper's Table 9 setting).
    method: the plan's family (a name or alias of :mod:`planner.families`, or
        ``"auto"``); ``None``: the case's own ``method``.
    jerk_limited: also plan the jerk-limited family and ruckig stopping at every waypoint.
    per_joint: run every joint's own problem (``None``: for the paper's case only).
    dynamics: torques and energy of every plan (``None``: when the robot has inertias).
    closed_loop: closed-loop simulation of the plans (``None``: see :mod:`planner.case.dynamics`).
    closed_loop_model_error: the controller's masses and inertias x (1 + e), in (-1, 10].
    """

    algorithm: str = "tfho"
    max_fes: int = 15000
    pop_size: int = 30
    runs: int = 30
    seed: int = 0
    objective: str = "scaled"
    n_jobs: int = 2
    toppra: bool = True
    defer_ablation: bool = False
    ablation_objective: str = "penalty"
    method: str | None = None
    jerk_limited: bool = True
    per_joint: bool | None = None
    dynamics: bool | None = None
    closed_loop: bool | None = None
    closed_loop_model_error: float = 0.0

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The names of the settings, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_kwargs(cls, base: PlanSettings | None = None, **kwargs: Any) -> PlanSettings:
        """``base`` (default: the defaults) with ``kwargs`` applied; an unknown keyword raises
        :class:`InputError` naming it and the valid ones."""
        unknown = sorted(set(kwargs) - set(cls.field_names()))
        if unknown:
            raise InputError(
                f"unknown plan setting {unknown[0]!r}; valid: {', '.join(cls.field_names())}"
            )
        return dataclasses.replace(base if base is not None else cls(), **kwargs)

    def replace(self, **changes: Any) -> PlanSettings:
        """A copy with ``changes`` (validated)."""
        out = PlanSettings.from_kwargs(self, **changes)
        out.validate()
        return out

    def validate(self) -> None:
        """Raise :class:`InputError` (one line naming the bad value and what was expected)."""
        from planner.families import METHOD_CHOICES, family
        from planner.objectives import OBJECTIVES
        from planner.optimize import ALGORITHMS

        if self.algorithm not in ALGORITHMS:
            raise InputError(
                f"unknown algorithm {self.algorithm!r}; valid: {', '.join(ALGORITHMS)}"
            )
        for label, value in (
            ("objective", self.objective),
            ("ablation_objective", self.ablation_objective),
        ):
            if value not in OBJECTIVES:
                raise InputError(f"{label} must be one of {OBJECTIVES}, got {value!r}")
        for name, value, low in (
            ("max_fes", self.max_fes, 1),
            ("pop_size", self.pop_size, 3),
            ("runs", self.runs, 0),
            ("n_jobs", self.n_jobs, 1),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
        e = self.closed_loop_model_error
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (-1 < e <= 10):
            raise InputError(f"closed_loop_model_error must be a number in (-1, 10], got {e!r}")
        if self.method is not None and self.method != "auto":
            try:
                family(self.method)
            except InputError:
                raise InputError(
                    f"method must be one of {', '.join(METHOD_CHOICES)}, got {self.method!r}"
                ) from None


#: The default settings (what every caller's defaults are read from).
DEFAULTS = PlanSettings()
