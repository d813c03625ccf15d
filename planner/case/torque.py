"""Torque limits in planning: where they come from, how each family keeps them, the dense
re-check of the returned plan and TOPP-RA's torque-limited retiming of the same path.

Where the limits come from (what a user gets)
---------------------------------------------
* ``[limits] torque_nm = 100.0`` (uniform) or a list per joint in the task file: those limits
  (N m), always active;
* ``[limits] torque = "robot"``: the robot's effort limits (URDF ``<limit effort>``, DH
  ``effort``; the IRB 2600 values are ESTIMATES);
* neither: no torque limit, the plan is kinematic as before (the report still shows every
  plan's peak torque against the robot's effort limits). ``planner plan --torque-limits
  robot`` asks for the robot's effort limits anyway (e.g. for the paper's case), ``--torque-limits
  off`` ignores the file's (:func:`apply_torque_mode`).

The polynomial family (:func:`torque_setup`, :meth:`TorqueContext.finish`)
------------------------------------------------------------------------------
The coupled duration problem gets a :class:`planner.constraints.torque.TorqueLimit` in
``constraints=``. First the kinematic optimum is checked densely: when it keeps the torque
limits it is also the torque-limited optimum (a constraint it satisfies cannot make the optimum
shorter) and the search stays kinematic. Otherwise the reference solver runs on the torque
problem (:data:`SEARCH_SAMPLES` samples per piece, a reduced budget :data:`REFERENCE_BUDGET`; the
kinematic optimum slowed onto the torque limits is kept when it is shorter), the optimizer as
usual, and
the best timing is polished (SLSQP) on the same problem sampled at :data:`FINE_SAMPLES` per
piece. The returned plan is re-checked on an independent 1 ms sampling; if that shows an
excess (what the sampling missed), the plan is slowed down by the closed-form factor.

The jerk-limited family (:meth:`TorqueContext.slow_segments`)
--------------------------------------------------------------
The jerk-limited plan (and ruckig stopping at every waypoint) is planned kinematically, then
slowed down onto the torque limits PER SEGMENT (:mod:`planner.timing.torque_segments`: every
ruckig segment re-planned with its own slowed limits ``v / k_s``, ``a / k_s^2``, ``j / k_s^3``,
the knot states slowed by the larger neighbour's factor; rounds of the closed-form factor per
segment until the dense check certifies it), or uniformly (the closed-form torque factor of its
dense samples: velocities scale by ``1/k``, accelerations ``1/k^2``, jerks ``1/k^3``) when
that is shorter. Both stay within the kinematic limits. ``scripts/bench_torque.py`` measures
both against TOPP-RA on the same path.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.case.progress import step
from planner.constraints.torque import DENSE_DT, TorqueCheck, TorqueLimit
from planner.errors import InfeasibleError, InputError, PlannerError

__all__ = [
    "FINE_SAMPLES",
    "REFERENCE_BUDGET",
    "SEARCH_SAMPLES",
    "TORQUE_MODES",
    "SlowedPlan",
    "TorqueContext",
    "TorquePlan",
    "apply_torque_mode",
    "check_torque_waypoints",
    "finish_torque",
    "resolve_torque_limits",
    "slow_down_onto",
    "torque_setup",
]

_Arr = NDArray[np.float64]

#: ``--torque-limits`` choices: the task file's, the robot's effort limits, none.
TORQUE_MODES = ("file", "robot", "off")
#: Samples per piece of the torque constraint in the search (plus the Hermite points).
SEARCH_SAMPLES = 8
#: Samples per piece of the final polish (plus the Hermite points).
FINE_SAMPLES = 48
#: Budget of the reference solver on the torque problem (docs/dynamics.md measures it).
REFERENCE_BUDGET = {"n_sobol": 64, "de_maxiter": 40, "local_iter": 60}
#: Relative margin added to a closed-form slow-down factor (rounding).
_MARGIN = 1e-9
#: Slow-down the dense check may ask of the search's timing before the search is re-run with
#: denser samples (lazy sampling of the torque constraint).
MISS_TOLERANCE = 0.01
#: Most samples per piece of that re-run.
MAX_SEARCH_SAMPLES = 32


# ------------------------------------------------------------------------------------------
# Where the limits come from
# ------------------------------------------------------------------------------------------
def _robot_effort(robot: Any, where: str) -> _Arr:
    eff = getattr(robot, "effort_limits", None)
    if eff is None:
        raise InputError(
            f"{where}: robot {robot.name!r} has no effort limits in its model (URDF <limit "
            "effort>, DH effort); give the torque limits as [limits] torque_nm"
        )
    return np.asarray(eff, dtype=float)


def resolve_torque_limits(
    robot: Any, value: Any, where: str = "the task file"
) -> tuple[_Arr | None, str]:
    """``(limits (n,) N m | None, source)`` from a task file's value: ``None`` (no limit), a
    number or ``(n,)`` array (N m), or ``"robot"`` (the robot's effort limits).

    Raises :class:`InputError` when the robot has no inertias (the message names the links) or
    no effort limits for ``"robot"``, or for a wrong length.
    """
    if value is None:
        return None, ""
    robot.require_inertias("torque limits")
    n = int(robot.nq)
    if isinstance(value, str):
        if value != "robot":
            raise InputError(
                f"{where}: torque limits must be numbers (N m) or 'robot', got {value!r}"
            )
        name = str(robot.name)
        est = ", ESTIMATED values (docs/dynamics.md)" if "irb2600" in name else ""
        return _robot_effort(robot, where), f"the robot's effort limits{est}"
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or not np.all(arr > 0):
        raise InputError(
            f"{where}: torque limits must be {n} values > 0 (N m) or one number, got "
            f"{np.ravel(arr).tolist()}"
        )
    return arr, where


def check_torque_waypoints(case: Any) -> None:
    """Raise :class:`InfeasibleError` (naming the joint and the waypoint) when gravity alone
    exceeds a torque limit of ``case`` at one of its waypoints; no-op without torque limits."""
    if case.torque_limits is not None:
        TorqueLimit(case.robot, case.torque_limits).check_waypoints(case.waypoints)


def apply_torque_mode(case: Any, mode: str) -> None:
    """Apply ``planner plan --torque-limits MODE`` to ``case`` (in place): ``"file"`` keeps the
    task file's limits, ``"robot"`` uses the robot's effort limits, ``"off"`` drops them.
    Then checks gravity at the waypoints (:func:`check_torque_waypoints`)."""
    if mode not in TORQUE_MODES:
        raise InputError(f"--torque-limits must be one of {', '.join(TORQUE_MODES)}, got {mode!r}")
    if mode == "off":
        case.torque_limits, case.torque_source = None, ""
    elif mode == "robot":
        lim, src = resolve_torque_limits(case.robot, "robot", "--torque-limits robot")
        case.torque_limits, case.torque_source = lim, src + "; --torque-limits robot"
    check_torque_waypoints(case)


# ------------------------------------------------------------------------------------------
# Typed results
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SlowedPlan:
    """A plan of the jerk-limited family slowed down onto the torque limits.

    ``kinematic_total_s`` before, ``total_s`` after (s), ``factor`` the uniform slow-down
    (1: the kinematic plan already kept the limits), ``check`` the dense check of the result.
    """

    kinematic_total_s: float
    total_s: float
    factor: float
    check: TorqueCheck
    method: str = "uniform"
    segment_factors: tuple[float, ...] = ()
    uniform_total_s: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        out = {
            "kinematic_total_s": self.kinematic_total_s,
            "total_s": self.total_s,
            "factor": self.factor,
            "check": self.check.to_dict(),
        }
        if self.method != "uniform":
            out.update(method=self.method, segment_factors=list(self.segment_factors),
                       uniform_total_s=self.uniform_total_s)  # fmt: skip
        return out


@dataclass(frozen=True, eq=False)
class TorquePlan:
    """How the plan keeps its torque limits (SI units).

    Attributes
    ----------
    limits: ``(n,)`` N m. source: where they come from.
    binds: whether they bind at the kinematic optimum (else the search stayed kinematic).
    kinematic_total_s: the kinematic optimum of the polynomial family (s).
    kinematic_check: its dense torque check.
    total_s: the returned polynomial plan (s); planned_by: the stage that gave it.
    check: the dense check of the returned polynomial plan (report.json ``torque/check``).
    fix_factor: slow-down applied after the dense check (1: none was needed).
    search_samples, fine_samples, upsample: the constraint's sampling in the search / polish.
    jerk_limited, ruckig_stop: :class:`SlowedPlan` (or ``None``).
    toppra: TOPP-RA's torque-limited retiming of the plan's path (``ToppraTorqueResult``).
    toppra_compute_s: its wall time. compute_s: wall time of the torque stages.
    notes: sentences for the report.
    """

    limits: _Arr
    source: str
    binds: bool
    kinematic_total_s: float
    kinematic_check: TorqueCheck
    total_s: float
    planned_by: str
    check: TorqueCheck
    fix_factor: float
    search_samples: int
    fine_samples: int
    upsample: int
    jerk_limited: SlowedPlan | None = None
    ruckig_stop: SlowedPlan | None = None
    toppra: Any = None
    toppra_compute_s: float = 0.0
    compute_s: float = 0.0
    notes: tuple[str, ...] = ()
    polynomial_feasible: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (report.json ``torque``)."""
        tp = self.toppra
        return {
            "limits_Nm": self.limits.tolist(),
            "source": self.source,
            "binds": self.binds,
            "kinematic_total_s": self.kinematic_total_s,
            "kinematic_check": self.kinematic_check.to_dict(),
            "total_s": self.total_s,
            "planned_by": self.planned_by,
            "check": self.check.to_dict(),
            "fix_factor": self.fix_factor,
            "search_samples_per_piece": self.search_samples,
            "fine_samples_per_piece": self.fine_samples,
            "hermite_upsample": self.upsample,
            "jerk_limited": None if self.jerk_limited is None else self.jerk_limited.to_dict(),
            "ruckig_stop": None if self.ruckig_stop is None else self.ruckig_stop.to_dict(),
            "toppra_same_path": None if tp is None else tp.summary(),
            "compute_s": self.compute_s,
            "notes": list(self.notes),
            "polynomial_feasible": self.polynomial_feasible,
        }


# ------------------------------------------------------------------------------------------
# The stages
# ------------------------------------------------------------------------------------------
@dataclass(eq=False)
class TorqueContext:
    """What the torque stages of :func:`planner.case.plan_case` share (mutable while planning;
    :meth:`result` freezes it into a :class:`TorquePlan`)."""

    case: Any
    limit: TorqueLimit
    fine: TorqueLimit
    binds: bool
    kinematic_total_s: float
    kinematic_check: TorqueCheck
    check: TorqueCheck | None = None
    total_s: float = math.nan
    planned_by: str = ""
    fix_factor: float = 1.0
    jerk_limited: SlowedPlan | None = None
    ruckig_stop: SlowedPlan | None = None
    toppra: Any = None
    toppra_compute_s: float = 0.0
    compute_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: why no polynomial timing keeps the limits ("" when one does): the polynomial plan is then
    #: the kinematic optimum, a comparison row marked infeasible (the jerk-limited family plans)
    polynomial_infeasible: str = ""
    #: ``progress(phase, steps)`` callback of the plan (:mod:`planner.case.progress`)
    progress: Any = None

    def _traj(self, durations: _Arr) -> Any:
        from planner.timing.problem import poly_trajectory

        return poly_trajectory(self.case.waypoints, durations)

    def finish(self, problem: Any, durations: _Arr, planned_by: str) -> tuple[_Arr, str]:
        """The final timing of the polynomial plan: polished on the finely sampled torque
        problem (when the limits bind), re-checked densely, slowed down if that shows an
        excess. Returns ``(durations (N-1,), planned_by)``."""
        from planner.timing import DurationProblem
        from planner.timing.reference import polish_timing

        t0 = time.perf_counter()
        d = np.asarray(durations, dtype=float).copy()
        case = self.case
        if self.polynomial_infeasible:  # the kinematic optimum, reported as infeasible
            self.check = self.limit.check(self._traj(d), DENSE_DT)
            self.total_s = float(d.sum())
            self.planned_by = (
                planned_by + " (kinematic: no polynomial timing keeps the torque limits)"
            )
            self.compute_s += time.perf_counter() - t0
            return d, self.planned_by
        if self.binds:
            fine = DurationProblem(
                case.waypoints, case.limits, case.bounds, objective="scaled",
                constraints=[self.fine],
            )  # fmt: skip
            d_fine = fine.decode(d)
            if np.all(np.isfinite(d_fine)) and fine.is_feasible(d_fine[None, :])[0]:
                d, _ = polish_timing(fine, d_fine)
                planned_by += (
                    f" + SLSQP polish with the torque limit at {self.fine.samples_per_piece} "
                    "samples per piece"
                )
            step(self.progress, "torque")
        check, k = _certify(self.limit, lambda f: self._traj(d * f), "the polynomial plan")
        if k != 1.0:
            d = d * k
            self.fix_factor *= k
            self.notes.append(
                f"The dense torque check ({check.dt * 1e3:.3g} ms) with its bound on what it can "
                f"miss found less margin than the search's sampling; the plan was slowed down by "
                f"{k:.9f}."
            )
            planned_by += f" + slowed {k:.6f} x after the dense torque check"
        self.check, self.total_s, self.planned_by = check, float(d.sum()), planned_by
        self.compute_s += time.perf_counter() - t0
        return d, planned_by

    def slow_down(self, traj: Any) -> tuple[Any, SlowedPlan]:
        """:func:`slow_down_onto` with this context's limit (its time is counted)."""
        t0 = time.perf_counter()
        out = slow_down_onto(self.limit, traj)
        self.compute_s += time.perf_counter() - t0
        step(self.progress, "torque")
        return out

    def slow_segments(self, traj: Any, toppra_states: bool = True) -> tuple[Any, SlowedPlan]:
        """``traj`` slowed down onto the torque limits per segment
        (:func:`planner.timing.torque_segments.slow_segments`) when that is shorter than the
        uniform slow-down (:meth:`slow_down`, kept otherwise and for other families). With
        ``toppra_states`` it also starts from the knot states of TOPP-RA's torque-limited
        parametrisation of the same path (:func:`planner.timing.torque_segments.
        toppra_knot_states`) and keeps the shorter (not for ruckig stopping at every waypoint,
        whose knot states are rest by definition)."""
        from planner.timing.torque_segments import slow_segments, toppra_knot_states
        from planner.trajectory.jerk_limited import JerkLimitedTrajectory

        out, sp = self.slow_down(traj)
        if sp.factor == 1.0 or not isinstance(traj, JerkLimitedTrajectory):
            return out, sp
        t0 = time.perf_counter()
        try:
            seg = slow_segments(
                self.limit, traj, on_round=lambda: step(self.progress, "torque")
            )
        except (InfeasibleError, InputError) as exc:  # the uniform one stands
            self.notes.append(f"The per-segment torque slow-down failed ({exc}); uniform kept.")
            seg = None
        method = "per segment"
        # the knot states of TOPP-RA's torque-limited parametrisation of the same path, then the
        # same per-segment slow-down (docs/dynamics.md: shorter on two of three ur5_6 cases)
        try:
            if not toppra_states:
                raise InputError("not asked")
            V, A, _ = toppra_knot_states(self.case.robot, self.limit.limit, traj)
            step(self.progress, "torque")
            alt = slow_segments(
                self.limit, JerkLimitedTrajectory(traj.waypoints, V, A, *traj.limits),
                on_round=lambda: step(self.progress, "torque"),
            )  # fmt: skip
        except (PlannerError, InputError) as exc:
            if toppra_states:
                self.notes.append(f"The slow-down from TOPP-RA's knot states failed ({exc}).")
            alt = None
        if alt is not None and (seg is None or alt.total_s < seg.total_s):
            seg, method = alt, "per segment, TOPP-RA knot states"
        self.compute_s += time.perf_counter() - t0
        if seg is None or seg.total_s >= sp.total_s:
            return out, sp
        return seg.trajectory, SlowedPlan(
            float(traj.duration), seg.total_s, seg.total_s / float(traj.duration), seg.check,
            method=method, segment_factors=tuple(float(f) for f in seg.factors),
            uniform_total_s=sp.total_s,
        )  # fmt: skip

    def slow_jerk_limited(self, res: Any) -> None:
        """Slow ``res.jerk_limited`` and ``res.ruckig_stop`` down onto the torque limits: per
        segment (each ruckig segment with its own slowed limits) where that is shorter than
        the uniform slow-down."""
        if res.jerk_limited is not None:
            plan = res.jerk_limited
            traj, sp = self.slow_segments(plan.trajectory)
            k = sp.factor
            if sp.method != "uniform":
                res.jerk_limited = replace(
                    plan,
                    trajectory=traj,
                    total_s=float(traj.duration),
                    segment_durations=np.asarray(traj.segment_durations),
                    knot_velocities=np.asarray(traj.knot_velocities),
                    knot_accelerations=np.asarray(traj.knot_accelerations),
                    notes=tuple(plan.notes) + (
                        f"slowed down onto the torque limits ({sp.method}; factors "
                        + ", ".join(f"{f:.4f}" for f in sp.segment_factors)
                        + f"; uniformly it would take {sp.uniform_total_s:.4f} s)",
                    ),
                )
            elif k != 1.0:
                res.jerk_limited = replace(
                    plan,
                    trajectory=traj,
                    total_s=float(traj.duration),
                    segment_durations=np.asarray(traj.segment_durations),
                    knot_velocities=plan.knot_velocities / k,
                    knot_accelerations=plan.knot_accelerations / k**2,
                    notes=tuple(plan.notes) + (
                        f"slowed down uniformly by {k:.6f} onto the torque limits",
                    ),
                )
            self.jerk_limited = sp
        if res.ruckig_stop is not None:
            stop = res.ruckig_stop
            traj, sp = self.slow_segments(stop.trajectory, toppra_states=False)
            if sp.factor != 1.0:
                res.ruckig_stop = replace(
                    stop, trajectory=traj, total_s=float(traj.duration),
                    segment_durations=np.asarray(traj.segment_durations),
                )  # fmt: skip
            self.ruckig_stop = sp

    def retime_toppra(self, traj: Any) -> None:
        """TOPP-RA of the plan's path under the same velocity (and acceleration) limits and the
        torque limits (``JointTorqueConstraint`` with Pinocchio RNEA); a failure is a note."""
        from planner.baseline import retime_ppoly_torque

        t0 = time.perf_counter()
        lim = self.case.limits
        acc = lim.acceleration
        if acc is not None and not np.all(np.isfinite(acc)):
            acc = None
        try:
            self.toppra = retime_ppoly_torque(
                traj.to_ppoly(), self.case.robot, self.limit.limit, lim.velocity, acc
            )
        except PlannerError as exc:
            self.notes.append(f"TOPP-RA could not retime the path under the torque limits: {exc}")
        self.toppra_compute_s = time.perf_counter() - t0

    def result(self) -> TorquePlan:
        """The frozen :class:`TorquePlan`."""
        assert self.check is not None, "finish() was not called"
        return TorquePlan(
            limits=self.limit.limit.copy(),
            source=self.limit.source,
            binds=self.binds,
            kinematic_total_s=self.kinematic_total_s,
            kinematic_check=self.kinematic_check,
            total_s=self.total_s,
            planned_by=self.planned_by,
            check=self.check,
            fix_factor=self.fix_factor,
            search_samples=self.limit.samples_per_piece,
            fine_samples=self.fine.samples_per_piece,
            upsample=self.limit.upsample,
            jerk_limited=self.jerk_limited,
            ruckig_stop=self.ruckig_stop,
            toppra=self.toppra,
            toppra_compute_s=self.toppra_compute_s,
            compute_s=self.compute_s,
            notes=tuple(self.notes),
            polynomial_feasible=not self.polynomial_infeasible,
        )


def slow_down_onto(limit: TorqueLimit, traj: Any) -> tuple[Any, SlowedPlan]:
    """``traj`` (any family) slowed down uniformly onto the torque ``limit``: the smallest
    factor whose result passes the dense check with its miss bound (unchanged, factor 1, when
    ``traj`` already does). Returns ``(trajectory, SlowedPlan)``; the slowed trajectory is a
    :class:`planner.trajectory.scaled.TimeScaledTrajectory` (within every kinematic limit the
    original kept). Raises :class:`InfeasibleError` where gravity alone exceeds a limit."""
    from planner.trajectory.scaled import TimeScaledTrajectory

    total0 = float(traj.duration)
    check, factor = _certify(
        limit,
        lambda f: traj if f == 1.0 else TimeScaledTrajectory(traj, f),
        "the trajectory",
    )
    out = traj if factor == 1.0 else TimeScaledTrajectory(traj, factor)
    return out, SlowedPlan(total0, float(out.duration), float(factor), check)


def _scaled_onto(problem: Any, durations: _Arr) -> _Arr | None:
    """``durations`` at their smallest uniform scaling feasible for ``problem`` (or ``None``)."""
    from planner.objectives import ScaledTime

    d = ScaledTime().decode(problem, problem.batch(np.asarray(durations, dtype=float)[None, :]))[0]
    if np.all(np.isfinite(d)) and problem.is_feasible(d[None, :])[0]:
        return d
    return None


def _certify(limit: TorqueLimit, build: Any, what: str) -> tuple[TorqueCheck, float]:
    """The smallest tried slow-down ``f >= 1`` with ``build(f)`` passing the dense check with its
    miss bound (``TorqueCheck.certified``): ``(check, f)``. Raises :class:`InfeasibleError` when
    gravity alone exceeds a limit on the path or no factor passes."""
    f = 1.0
    check = limit.check(build(f), DENSE_DT)
    for _ in range(6):
        if check.certified:
            return check, f
        k = check.certified_scale if math.isfinite(check.certified_scale) else check.scale_needed
        if not math.isfinite(k):
            raise InfeasibleError(
                f"{what}'s path needs more than the torque limit of joint {check.joint} to hold "
                f"it against gravity (t = {check.time_s:.4g} s): no slowing down helps",
                binding=[f"joint {check.joint} torque"],
            )
        f *= max(k, 1.0 + 1e-9) * (1.0 + _MARGIN)
        check = limit.check(build(f), DENSE_DT)
    if check.feasible:
        return check, f
    raise InfeasibleError(
        f"{what} keeps failing the dense torque check (joint {check.joint}, "
        f"{check.max_ratio:.6f} x limit)",
        binding=[f"joint {check.joint} torque ({check.max_ratio:.4f} x limit)"],
    )


def torque_setup(
    case: Any, kin_problem: Any, kin_ref: Any, objective: str, extra: Any = (),
    allow_infeasible: bool = False,
    progress: Any = None,
) -> tuple[TorqueContext, Any, Any]:
    """The torque-limited coupled problem of ``case`` (polynomial family) and its reference.

    ``progress``: the plan's callback (:mod:`planner.case.progress`), one step of the phase
    ``"torque"`` per stage (dense check, each reference solve).
    ``kin_problem``, ``kin_ref``: the coupled problem without torque limits (kinematic, plus
    the case's ``extra`` constraints such as the clearance) and its reference optimum.
    Returns ``(context, problem, reference)``: when the kinematic optimum keeps the torque
    limits (dense check) they are ``kin_problem`` and ``kin_ref`` (the search stays kinematic);
    otherwise a :class:`planner.timing.DurationProblem` with the :class:`TorqueLimit` in
    ``constraints=`` and its reference optimum (:data:`REFERENCE_BUDGET`).

    Raises :class:`InfeasibleError` when gravity alone exceeds a limit at a waypoint (the
    message names the joint and the waypoint) or when no timing in the box keeps the limits;
    with ``allow_infeasible`` (the jerk-limited family plans) the latter is not an error: the
    context's ``polynomial_infeasible`` says why and ``(kin_problem, kin_ref)`` are returned
    (the polynomial entry of the comparison is the kinematic optimum, marked infeasible).
    """
    from planner.timing import DurationProblem, reference_optimum
    from planner.timing.problem import poly_trajectory

    t0 = time.perf_counter()
    W = case.waypoints
    limit = TorqueLimit(case.robot, case.torque_limits, SEARCH_SAMPLES, source=case.torque_source)
    limit.check_waypoints(W)
    kin_check = limit.check(poly_trajectory(W, kin_ref.durations), DENSE_DT)
    ctx = TorqueContext(
        case=case, limit=limit, fine=limit.with_samples(FINE_SAMPLES),
        binds=not kin_check.certified, kinematic_total_s=float(kin_ref.total_s),
        kinematic_check=kin_check, progress=progress,
    )  # fmt: skip
    step(progress, "torque")
    if kin_check.certified:
        ctx.notes.append(
            f"The torque limits do not bind at the kinematic optimum (peak "
            f"{kin_check.max_ratio:.3f} x limit, joint {kin_check.joint}): it is the "
            "torque-limited optimum too, so the timing search stayed kinematic."
        )
        ctx.compute_s = time.perf_counter() - t0
        return ctx, kin_problem, kin_ref
    problem = DurationProblem(
        W, case.limits, case.bounds, objective=objective, constraints=[*extra, limit]
    )
    with warnings.catch_warnings():  # a small Sobol fill of the DE population: harmless
        warnings.filterwarnings("ignore", message="The balance properties of Sobol")
        ref = reference_optimum(problem, **REFERENCE_BUDGET)
    step(progress, "torque")
    # the kinematic optimum slowed onto the torque limits is a feasible timing too
    slowed = _scaled_onto(problem, kin_ref.durations)
    if slowed is not None and (not ref.feasible or slowed.sum() < ref.total_s):
        ref = replace(
            ref, durations=slowed, total_s=float(slowed.sum()), feasible=True, min_violation=0.0,
            least_violating=slowed.copy(),
            method=ref.method + "; the kinematic optimum slowed onto the torque limits was shorter",
        )  # fmt: skip
    if ref.feasible:
        ref, problem, limit = _denser_if_missed(case, objective, extra, limit, problem, ref, ctx)
        ctx.limit = limit
    if not ref.feasible:
        why = ""
        lv = ref.least_violating
        if lv is not None and np.all(np.isfinite(lv)):
            c = limit.check(poly_trajectory(W, lv), DENSE_DT)
            over = np.nonzero(c.gravity_peak > limit.limit)[0]
            if over.size:
                j = int(over[0])
                why = (
                    f" (along the closest path gravity alone needs {c.gravity_peak[j]:.4g} N m at "
                    f"joint {j + 1}: no slowing down helps there)"
                )
        err = InfeasibleError.from_search(
            f"no timing in the box [{case.lower:g}, {case.upper:g}] s keeps the torque limits "
            f"({limit.describe()}) and the kinematic limits{why}",
            ref.min_violation,
            ref.least_violating,
            list(ref.binding),
        )
        if not allow_infeasible:
            raise err
        ctx.polynomial_infeasible = (
            f"No polynomial timing keeps the torque limits ({str(err).split('; binding')[0]}); "
            "its entry in the comparison is the kinematically fastest timing (infeasible), the "
            "jerk-limited family plans."
        )
        ctx.compute_s = time.perf_counter() - t0
        return ctx, kin_problem, kin_ref
    ctx.compute_s = time.perf_counter() - t0
    return ctx, problem, ref


def _certified_total(limit: TorqueLimit, W: _Arr, d: _Arr) -> float:
    """Total (s) of the timing ``d`` after the uniform slow-down the dense check asks."""
    from planner.timing.problem import poly_trajectory

    try:
        _, k = _certify(limit, lambda f: poly_trajectory(W, d * f), "the timing")
    except InfeasibleError:
        return math.inf
    return float(k * np.sum(d))


def _denser_if_missed(
    case: Any, objective: str, extra: Any, limit: TorqueLimit, problem: Any, ref: Any,
    ctx: TorqueContext,
) -> tuple[Any, Any, TorqueLimit]:
    """Lazy sampling of the torque constraint: when the dense check of the reference's timing
    needs more than :data:`MISS_TOLERANCE` of slow-down (the search's samples missed a peak, e.g.
    where gravity leaves little room), the reference solver runs again with twice the samples per
    piece (up to :data:`MAX_SEARCH_SAMPLES`); the timing with the shortest certified total wins.
    Returns ``(reference, problem, limit)`` of the winner."""
    from planner.timing import DurationProblem, reference_optimum

    W = case.waypoints
    best = (_certified_total(limit, W, ref.durations), ref, problem, limit)
    samples = limit.samples_per_piece
    while best[0] > (1.0 + MISS_TOLERANCE) * best[1].total_s and samples < MAX_SEARCH_SAMPLES:
        samples = min(2 * samples, MAX_SEARCH_SAMPLES)
        lim2 = limit.with_samples(samples)
        p2 = DurationProblem(W, case.limits, case.bounds, objective=objective,
                             constraints=[*extra, lim2])  # fmt: skip
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="The balance properties of Sobol")
            r2 = reference_optimum(p2, **REFERENCE_BUDGET)
        step(ctx.progress, "torque")
        if not r2.feasible:
            break
        tot = _certified_total(lim2, W, r2.durations)
        ctx.notes.append(
            f"The dense torque check of the search's timing ({best[1].total_s:.4f} s) asked a "
            f"slow-down to {best[0]:.4f} s (the {best[3].samples_per_piece} samples per piece "
            f"missed a peak); with {samples} samples per piece the reference solver found "
            f"{r2.total_s:.4f} s ({tot:.4f} s after the dense check)."
        )
        if tot < best[0]:
            best = (tot, r2, p2, lim2)
    return best[1], best[2], best[3]


def _peak_ratio(peaks: Any, limit: Any) -> float | None:
    if peaks is None or limit is None:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.isfinite(limit), np.asarray(peaks) / limit, 0.0)
    return float(np.nanmax(r))


def finish_torque(res: Any, ctx: TorqueContext, toppra: bool = True) -> None:
    """The last torque stage of :func:`planner.case.plan_case`: TOPP-RA's torque-limited
    retiming of the plan's path (``toppra``), its entry in ``res.comparison``, notes on the
    slowed jerk-limited entries, and ``res.torque`` (a :class:`TorquePlan`)."""
    from planner.case.results import ComparisonEntry

    if toppra:
        ctx.retime_toppra(res.poly_trajectory)
        step(ctx.progress, "torque")
        res.timings["toppra_torque"] = ctx.toppra_compute_s
    slowed = {"jerk_limited": ctx.jerk_limited, "ruckig_stop": ctx.ruckig_stop}
    out = []
    for entry in res.comparison:
        if entry.key == "poly" and ctx.polynomial_infeasible:
            note = "breaks the torque limits: no polynomial timing keeps them"
            entry = replace(entry, feasible=False,
                            note=f"{entry.note}; {note}" if entry.note else note)  # fmt: skip
        sp = slowed.get(entry.key)
        if sp is not None and sp.method != "uniform":
            note = (
                f"slowed down per segment onto the torque limits ({sp.kinematic_total_s:.4f} s "
                f"-> {sp.total_s:.4f} s; uniformly: {sp.uniform_total_s:.4f} s)"
            )
            entry = replace(entry, total_s=float(sp.total_s),
                            note=f"{entry.note}; {note}" if entry.note else note)  # fmt: skip
        elif sp is not None and sp.factor != 1.0:
            note = f"slowed down uniformly by {sp.factor:.4f} onto the torque limits"
            entry = replace(entry, note=f"{entry.note}; {note}" if entry.note else note)
        out.append(entry)
    tp = ctx.toppra
    if tp is not None:
        lim = res.jerk_limits if res.jerk_limits is not None else res.case.limits
        out.append(
            ComparisonEntry(
                key="toppra_torque",
                label="TOPP-RA, same path, torque limits",
                total_s=float(tp.duration),
                velocity_ratio=_peak_ratio(tp.peak_velocity, lim.velocity),
                acceleration_ratio=_peak_ratio(tp.peak_acceleration, lim.acceleration),
                jerk_ratio=_peak_ratio(tp.peak_jerk, lim.jerk),
                max_acceleration_jump=float(tp.max_acceleration_jump),
                jerk_bounded=False,
                compute_s=float(ctx.toppra_compute_s),
                note=f"torque limits ({ctx.limit.source}); sampled torque "
                f"{tp.torque_ratio:.4f} x limit",
            )
        )
    res.comparison = out
    res.torque = ctx.result()
