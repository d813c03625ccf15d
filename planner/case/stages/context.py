"""The context every stage of :func:`planner.case.plan_case` shares, and the helpers several
stages use (the timing check, the optimizer call, the plan's samples)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.case.hooks import HookContext, PlanConstraint, case_hooks
from planner.case.results import Case, PlanResult, PlanSamples, TimingCheck
from planner.case.settings import PlanSettings
from planner.constraints import Constraint
from planner.timing import DurationProblem

__all__ = [
    "SAMPLE_DT",
    "TIE_TOL_S",
    "Progress",
    "StageContext",
    "case_constraints",
    "check_timing",
    "child_seed",
    "full_check",
    "is_feasible",
    "optimize",
    "plan_samples",
    "sample_step_note",
]

#: Sample step of the written trajectory (s); the knots are added.
SAMPLE_DT = 0.01
#: Totals closer than this (s) are the same for the report's words ("shorter" only beyond it).
TIE_TOL_S = 1e-6

Progress = Callable[[str, int], Any]


@dataclass(eq=False)
class StageContext:
    """One :func:`planner.case.plan_case` call, as the stages see it.

    Set when it starts: ``case``, ``settings`` (validated), ``progress``, ``method`` (the
    family asked for: ``"auto"`` or a family's name), ``want_jl`` (the jerk-limited family is
    the one that plans when it can), ``has_aj`` (the case has acceleration and jerk limits),
    ``timings`` / ``notes`` (they become the :class:`PlanResult`'s), ``hooks`` (the constraint
    hooks active on the case), ``hook_ctx`` (what the hooks share), ``extra`` (every hook's
    constraints), ``do_per_joint`` and ``wanted`` (the joints whose own reference is solved).

    Filled by the reference stage: ``kinematic_problem`` (the coupled duration problem of the
    joint limits), ``coupled_problem`` / ``coupled_ref`` (the one the polynomial family
    searches and its reference optimum, with the hooks' constraints), ``joint_problems`` and
    ``refs`` (joint -> reference); ``runner`` the ablation; ``full_check`` (a timing keeps the
    hooks' constraints on every piece). ``result``: the :class:`PlanResult` once the
    polynomial stage made it.
    """

    case: Case
    settings: PlanSettings
    progress: Progress | None
    method: str
    want_jl: bool
    has_aj: bool
    timings: dict[str, float]
    notes: list[str]
    hooks: list[PlanConstraint]
    hook_ctx: HookContext
    extra: list[Constraint]
    do_per_joint: bool
    wanted: set[int]
    kinematic_problem: DurationProblem | None = None
    coupled_problem: DurationProblem | None = None
    coupled_ref: Any = None
    joint_problems: list[DurationProblem] = field(default_factory=list)
    refs: dict[int, Any] = field(default_factory=dict)
    runner: Any = None
    full_check: Callable[[np.ndarray], bool] | None = None
    result: PlanResult | None = None

    @property
    def res(self) -> PlanResult:
        """:attr:`result` (after the polynomial stage)."""
        assert self.result is not None, "the polynomial stage makes the result"
        return self.result


def child_seed(*entropy: int) -> int:
    """A seed derived from ``entropy`` (the same numbers -> the same seed)."""
    return int(np.random.SeedSequence(list(entropy)).generate_state(1)[0])


def case_constraints(case: Case, pareto: bool = False) -> list[Constraint]:
    """The constraints of ``case`` beyond its joint limits, for the timing problems of both
    families: every active constraint hook's (:mod:`planner.case.hooks`: the certified
    clearance when the case has obstacles or a ``[clearance]`` table, ...); ``pareto``: only
    the hooks that join the Pareto problem."""
    return [c for h in case_hooks(case) if h.in_pareto or not pareto for c in h.constraints()]


def check_timing(
    case: Case,
    durations: np.ndarray,
    reference: Any = None,
    **extra: Any,
) -> TimingCheck:
    """A shared timing ``(N-1,)`` checked for every joint of ``case`` (the box is not part of
    ``feasible``); ``reference`` (a :class:`planner.timing.ReferenceResult`) adds its total."""
    d = np.asarray(durations, dtype=float)
    rep = DurationProblem(
        case.waypoints, case.limits, case.bounds, constraints=case_constraints(case)
    ).report(d[None, :], include_box=False)
    pk = rep.peaks
    return TimingCheck(
        durations=d.copy(),
        total_s=float(d.sum()),
        feasible=bool(rep.feasible[0]),
        peak_velocity=None if pk.qd is None else pk.qd[0].copy(),
        peak_acceleration=None if pk.qdd is None else pk.qdd[0].copy(),
        peak_jerk=None if pk.qddd is None else pk.qddd[0].copy(),
        binding=tuple(rep.binding[0]),
        reference_total_s=None if reference is None else float(reference.total_s),
        reference_durations=None if reference is None else reference.durations.copy(),
        **extra,
    )


def optimize(
    problem: DurationProblem,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    seed: int,
    **options: Any,
) -> tuple[np.ndarray, Any]:
    """Minimise one duration problem; return ``(durations (N-1,), OptimizeResult)``."""
    from planner.optimize import minimize

    res = minimize(
        problem,
        problem.bounds,
        algorithm=algorithm,
        pop_size=pop_size,
        max_fes=max_fes,
        seed=seed,
        **options,
    )
    return problem.decode(res.x), res


def full_check(case: Case, extra: list[Constraint]) -> Callable[[np.ndarray], bool] | None:
    """``check(durations) -> bool``: a timing keeps the case's extra constraints on EVERY
    piece (the lazy search sees only its active pieces); ``None`` without extra constraints."""
    if not extra:
        return None
    problem = DurationProblem(case.waypoints, case.limits, case.bounds, constraints=extra)
    return lambda d: is_feasible(problem, np.asarray(d, dtype=float))


def is_feasible(problem: DurationProblem, d: np.ndarray) -> bool:
    """``d (N-1,)`` is finite and feasible for ``problem``."""
    return bool(np.all(np.isfinite(d)) and problem.is_feasible(d[None, :])[0])


def plan_samples(case: Case, traj: Any) -> PlanSamples:
    """The plan sampled every :data:`SAMPLE_DT`, or coarser for a motion over
    ``MAX_OUTPUT_SAMPLES x SAMPLE_DT`` (:func:`planner.trajectory.samples.capped_step`)."""
    from planner.trajectory.samples import MAX_OUTPUT_SAMPLES, capped_step

    t, q, qd, qdd, qddd = traj.sample(capped_step(traj.duration, SAMPLE_DT, MAX_OUTPUT_SAMPLES))
    return PlanSamples(
        t=t,
        q=q,
        qd=qd,
        qdd=qdd,
        qddd=qddd,
        ee=case.robot.fk_batch(q)[:, :3, 3],
        ee_knots=case.robot.fk_batch(case.waypoints)[:, :3, 3],
    )


def sample_step_note(res: PlanResult) -> str | None:
    """The note saying that the plan is sampled coarser than :data:`SAMPLE_DT` (a motion over
    ``MAX_OUTPUT_SAMPLES x SAMPLE_DT``), or ``None``."""
    from planner.trajectory.samples import MAX_OUTPUT_SAMPLES, MAX_STEP_SAMPLES, capped_step

    duration = float(res.trajectory.duration)
    step = capped_step(duration, SAMPLE_DT, MAX_OUTPUT_SAMPLES)
    if step <= SAMPLE_DT:
        return None
    return (
        f"The plan lasts {duration:.6g} s: trajectory.csv, the figures and the animation sample "
        f"it every {step:.4g} s instead of {SAMPLE_DT * 1e3:g} ms (at most "
        f"{MAX_OUTPUT_SAMPLES:,} samples, step = max({SAMPLE_DT:g} s, duration / "
        f"{MAX_OUTPUT_SAMPLES - 1:,}), knots included); energy, torques and TOPP-RA are sampled "
        f"at most {MAX_STEP_SAMPLES:,} times per motion by the same rule. The limit checks "
        "are exact (roots of the pieces), whatever the step."
    )
