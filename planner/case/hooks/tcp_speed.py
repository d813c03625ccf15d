"""The TCP speed hook: ``[limits] tcp_speed_m_s`` (optional ``tcp_frame``, default the robot's
tool frame) keeps the tool's speed below a limit, for both families, in the Pareto front and in
every batch task (:class:`planner.constraints.tcp_speed.TcpSpeedLimit`).

Task file::

    [limits]
    velocity_rad_s = 3.15
    tcp_speed_m_s = 0.5          # the tool frame's origin never faster than 0.5 m/s
    tcp_frame = "tool0"          # optional (default: the robot's tool frame)

How each family honours it:

* polynomial: the coupled duration problem carries the constraint, so its reference solve and
  the optimizer trade the segment durations against each other (the scaled objective slows down
  only where the tool is fast); the plan is then re-checked on a dense 1 ms grid with Hermite
  refinement and, should that show an excess the search's samples missed, slowed down by it.
* jerk-limited: the knot-state search carries the constraint (lower knot velocities where the
  tool is fast); when no knot states keep it (the tool is too fast inside a segment: ruckig's
  time-optimal profile drives the joints at their acceleration and jerk limits) the plan is
  searched without it, and then the segments where the tool is too fast are slowed down on
  their own (``JerkLimitedTrajectory(segment_scale=...)``: segment ``s`` under the limits
  ``/ k_s, / k_s^2, / k_s^3``) and the knot states beside them lowered, the factors grown by
  each segment's excess round by round on the dense check until every segment keeps the limit;
  a uniform slow-down only when that is not shorter. Ruckig stopping at every waypoint is
  slowed down onto it uniformly (the baseline).

The report's "TCP speed" section and report.json's ``constraints.tcp_speed`` give the limit, the
plan's dense peak, every method's peak, and what the limit cost: the kinematic optimum, and
that optimum slowed down uniformly onto the limit (the naive alternative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

from planner.case.hooks import HookContext, PlanConstraint
from planner.errors import FileFormatError, InputError

__all__ = ["TcpSpeedHook", "TcpSpeedReport", "TcpSpeedSpec"]

#: Relative margin added to a slow-down factor after the dense check (rounding).
_MARGIN = 1e-9
#: Rounds of the jerk-limited family's segment stretching (:meth:`TcpSpeedHook._stretched`).
STRETCH_ROUNDS = 12
#: Samples per segment of its per-segment peaks (plus the Hermite points).
STRETCH_SAMPLES = 48


@dataclass(frozen=True)
class TcpSpeedSpec:
    """The task file's TCP speed limit: ``limit_m_s`` (m/s), ``frame`` (``None``: the robot's
    tool frame)."""

    limit_m_s: float
    frame: str | None = None


@dataclass(frozen=True, eq=False)
class TcpSpeedReport:
    """The TCP speed of the plans (SI units).

    ``limit`` m/s, ``frame``; ``plan`` the dense check of the returned plan
    (:class:`planner.constraints.tcp_speed.TcpSpeedCheck`); ``methods`` ``(key, label,
    check)`` of the other motions of the comparison; ``unconstrained_total_s`` and
    ``unconstrained`` the polynomial kinematic optimum and its check; ``uniform_total_s`` that
    optimum slowed down uniformly onto the limit; ``factors`` family name -> uniform slow-down
    applied after the search (1: none); ``constraint`` the constraint's description;
    ``stretch`` ``(searched, uniformly slowed, stretched)`` totals (s) of the jerk-limited plan
    when its segments were stretched onto the limit (else ``None``).
    """

    limit: float
    frame: str
    plan: Any
    methods: tuple[tuple[str, str, Any], ...]
    unconstrained_total_s: float
    unconstrained: Any
    uniform_total_s: float
    factors: dict[str, float]
    constraint: str
    stretch: tuple[float, float, float] | None = None


class TcpSpeedHook(PlanConstraint):
    """``[limits] tcp_speed_m_s`` / ``tcp_frame`` (module docstring)."""

    key: ClassVar[str] = "tcp_speed"
    title: ClassVar[str] = "TCP speed"
    order: ClassVar[int] = 30
    finish_order: ClassVar[int] = 40
    limit_keys: ClassVar[frozenset[str]] = frozenset({"tcp_speed_m_s", "tcp_frame"})
    in_pareto: ClassVar[bool] = True
    slow_down_repairs: ClassVar[bool] = True

    def __init__(self, case: Any, spec: TcpSpeedSpec | None = None) -> None:
        super().__init__(case, spec)
        #: family name -> uniform slow-down applied after the search's dense re-check
        self.factors: dict[str, float] = {}
        #: jerk-limited: (searched total, uniformly slowed total, stretched total) s, if done
        self.stretched: tuple[float, float, float] | None = None

    @classmethod
    def parse_limits(cls, source: str, table: dict[str, Any]) -> TcpSpeedSpec:
        if "tcp_speed_m_s" not in table:
            raise FileFormatError(
                f"{source}: [limits] tcp_frame: given without tcp_speed_m_s (the TCP speed "
                "limit in m/s)"
            )
        v = table["tcp_speed_m_s"]
        bad = isinstance(v, bool) or not isinstance(v, (int, float))
        if bad or not (math.isfinite(v) and v > 0):
            raise FileFormatError(
                f"{source}: [limits] tcp_speed_m_s: expected a finite number > 0 (m/s), got {v!r}"
            )
        frame = table.get("tcp_frame")
        if frame is not None and (not isinstance(frame, str) or not frame):
            raise FileFormatError(
                f"{source}: [limits] tcp_frame: expected a frame name (string), got {frame!r}"
            )
        return TcpSpeedSpec(float(v), frame)

    def check_case(self, spec: Any = None) -> None:
        """The frame must exist; a default duration box (no ``[search] upper_s``) whose
        slowest timing breaks the limit is widened until that timing keeps it (x 1.1), with a
        note (a box the file sets is kept: its infeasibility is then reported)."""
        try:
            lim = self.constraints()[0]
        except InputError as exc:
            raise InputError(f"{self.case.source or 'task'}: [limits] {exc}") from None
        if spec is None or getattr(spec, "upper", None) is not None:
            return
        from planner.timing.problem import poly_trajectory

        case = self.case
        up = case.bounds[:, 1]
        ratio = lim.check(poly_trajectory(case.waypoints, up)).ratio
        if ratio > 1.0:
            b = case.bounds.copy()
            b[:, 1] = up * ratio * 1.1
            case.bounds = b
            case.notes.append(
                f"The default duration box (up to {up.max():.4g} s per segment) was widened to "
                f"{b[:, 1].max():.4g} s: its slowest timing moved the tool at {ratio:.3f} x the "
                "TCP speed limit."
            )

    def constraints(self) -> list[Any]:
        if not hasattr(self, "_limit"):
            from planner.constraints.tcp_speed import TcpSpeedLimit

            self._limit = TcpSpeedLimit(self.case.robot, self.spec.limit_m_s, self.spec.frame)
        return [self._limit]

    def inactive_note(self) -> str:
        return (
            f"The kinematically fastest timing keeps the TCP speed limit "
            f"({self.spec.limit_m_s:.4g} m/s): it is inactive for the polynomial family."
        )

    def active_note(self, unconstrained_s: float, total_s: float) -> str:
        return (
            f"The kinematically fastest timing ({unconstrained_s:.4f} s) breaks the TCP speed "
            f"limit ({self.spec.limit_m_s:.4g} m/s); with it the reference optimum is "
            f"{total_s:.4f} s."
        )

    # ---- the dense re-check and its slow-down ---------------------------------------------
    def _factor(self, traj: Any) -> float:
        c = self.constraints()[0].check(traj)
        return 1.0 if c.feasible else c.ratio * (1.0 + _MARGIN)

    def finish_polynomial(self, problem: Any, durations: Any, planned_by: str) -> tuple:
        from planner.timing.problem import poly_trajectory

        k = self._factor(poly_trajectory(self.case.waypoints, durations))
        self.factors["353"] = k
        if k != 1.0:
            durations = durations * k
            planned_by += f" + slowed {k:.6f} x after the dense TCP speed check"
        return durations, planned_by

    def _stretched(self, traj: Any) -> Any:
        """``traj`` (a :class:`JerkLimitedTrajectory`) with the segments where the tool is too
        fast slowed down on their own (``segment_scale``: segment ``s`` planned under the
        limits ``/ k_s, / k_s^2, / k_s^3``) and the knot states beside them lowered (velocities
        ``/ k``, accelerations ``/ k^2``, ``k`` the larger neighbour's factor: admissible
        under both), the factors grown by each segment's excess round by round until the dense
        check passes; ``None`` when that does not converge in :data:`STRETCH_ROUNDS` rounds."""
        import numpy as np

        from planner.constraints.tcp_speed import TcpSpeedLimit
        from planner.trajectory.jerk_limited import JerkLimitedTrajectory, TrajectoryBatch

        lim = self.constraints()[0]
        fine = TcpSpeedLimit(lim.robot, lim.limit, lim.frame, samples_per_piece=STRETCH_SAMPLES)
        W = traj.waypoints
        vmax, amax, jmax = traj.limits
        kv0, ka0 = traj.knot_velocities, traj.knot_accelerations
        ks = np.ones(traj.n_waypoints - 1)
        cur = traj
        for _ in range(STRETCH_ROUNDS):
            if lim.check(cur).feasible:
                return cur
            r = fine.piece_speeds(TrajectoryBatch([cur]))[0].max(axis=1) / lim.limit  # (P,)
            ks = np.where(r > 1.0, ks * r * (1.0 + 1e-6), ks)
            if not np.any(r > 1.0):  # only the dense check sees it: the worst segment a bit
                ks[int(np.argmax(r))] *= 1.0 + 1e-4
            kbar = np.maximum(ks[:-1], ks[1:])  # (N-2,) the inner knots
            try:
                cur = JerkLimitedTrajectory(
                    W, kv0 / kbar[:, None], ka0 / kbar[:, None] ** 2, vmax, amax, jmax,
                    segment_scale=ks,
                )  # fmt: skip
            except InputError:
                return None
        return cur if lim.check(cur).feasible else None

    def after_jerk_limited(self, res: Any, ctx: HookContext) -> None:
        import numpy as np

        from planner.trajectory.scaled import TimeScaledTrajectory

        if res.jerk_limited is not None:
            plan = res.jerk_limited
            k = self._factor(plan.trajectory)
            self.factors["jerk-limited"] = 1.0
            if k != 1.0:
                from planner.trajectory.jerk_limited import JerkLimitedTrajectory

                uniform = plan.trajectory.duration * k
                st = None  # a trajectory slowed down before (torque) is slowed down further
                if isinstance(plan.trajectory, JerkLimitedTrajectory):
                    st = self._stretched(plan.trajectory)
                if st is not None and st.duration < uniform:
                    vmax, amax, _ = st.limits
                    x = np.concatenate([(st.knot_velocities / vmax).ravel(),
                                        (st.knot_accelerations / amax).ravel()])  # fmt: skip
                    res.jerk_limited = replace(
                        plan, trajectory=st, total_s=float(st.duration), x=x,
                        segment_durations=st.segment_durations,
                        knot_velocities=st.knot_velocities,
                        knot_accelerations=st.knot_accelerations,
                        notes=tuple(plan.notes) + (
                            "segments slowed down on their own where the tool was too fast (TCP "
                            "speed limit): "
                            f"{st.duration:.4f} s instead of {uniform:.4f} s slowed down "
                            "uniformly",
                        ),
                    )  # fmt: skip
                    self.stretched = (float(plan.trajectory.duration), uniform, st.duration)
                else:
                    self.factors["jerk-limited"] = k
                    traj = TimeScaledTrajectory(plan.trajectory, k)
                    res.jerk_limited = replace(
                        plan, trajectory=traj, total_s=float(traj.duration),
                        segment_durations=np.asarray(traj.segment_durations),
                        knot_velocities=plan.knot_velocities / k,
                        knot_accelerations=plan.knot_accelerations / k**2,
                        notes=tuple(plan.notes) + (
                            f"slowed down uniformly by {k:.6f} onto the TCP speed limit",
                        ),
                    )  # fmt: skip
        if res.ruckig_stop is not None:
            stop = res.ruckig_stop
            k = self._factor(stop.trajectory)
            if k != 1.0:
                traj = TimeScaledTrajectory(stop.trajectory, k)
                res.ruckig_stop = replace(
                    stop, trajectory=traj, total_s=float(traj.duration),
                    segment_durations=np.asarray(traj.segment_durations),
                )  # fmt: skip

    def finish(self, res: Any, ctx: HookContext) -> TcpSpeedReport:
        from planner.families import family_of_plan
        from planner.timing.problem import poly_trajectory

        lim = self.constraints()[0]
        plan = lim.check(res.trajectory)
        plan_key = family_of_plan(res.plan_name).key
        labels = {e.key: e.label for e in res.comparison}
        motions = [("poly", res.poly_trajectory)]
        if res.jerk_limited is not None:
            motions.append(("jerk_limited", res.jerk_limited.trajectory))
        if res.ruckig_stop is not None:
            motions.append(("ruckig_stop", res.ruckig_stop.trajectory))
        methods = tuple(
            (key, labels.get(key, key), lim.check(tr)) for key, tr in motions if key != plan_key
        )
        un = ctx.unconstrained
        un_check = lim.check(poly_trajectory(self.case.waypoints, un.durations))
        return TcpSpeedReport(
            limit=lim.limit, frame=lim.frame, plan=plan, methods=methods,
            unconstrained_total_s=float(un.total_s), unconstrained=un_check,
            uniform_total_s=float(un.total_s) * max(un_check.ratio, 1.0),
            factors=dict(self.factors), constraint=lim.describe(), stretch=self.stretched,
        )  # fmt: skip

    # ---- outputs --------------------------------------------------------------------------
    def report_md(self, res: Any, report: TcpSpeedReport) -> list[str]:
        r = report
        p = r.plan
        L = [
            "", "## TCP speed", "",
            f"Limit: the origin of `{r.frame}` at most **{r.limit:.4g} m/s** "
            f"(`[limits] tcp_speed_m_s`; constraint: {r.constraint}).",
            "",
            f"The plan ({res.plan_total_s:.4f} s): peak **{p.peak:.4f} m/s** at t = "
            f"{p.time_s:.3f} s ({p.ratio:.4f} x limit, dense {p.dt * 1e3:.3g} ms grid with "
            f"Hermite refinement, {p.samples} samples), mean {p.mean_speed:.4f} m/s.",
            "",
            f"What the limit costs the polynomial family: its kinematically fastest timing "
            f"takes {r.unconstrained_total_s:.4f} s with a TCP peak of "
            f"{r.unconstrained.peak:.4f} m/s; slowed down uniformly onto the limit it would take "
            f"{r.uniform_total_s:.4f} s ({r.uniform_total_s / r.unconstrained_total_s:.3f} x); "
            f"with the limit in its search it takes {res.poly_trajectory.duration:.4f} s "
            f"({res.poly_trajectory.duration / r.unconstrained_total_s:.3f} x).",
        ]  # fmt: skip
        if r.methods:
            L += ["", "| method | peak TCP speed (m/s) | x limit |", "|---|---|---|"]
            L += [f"| {label} | {c.peak:.4f} | {c.ratio:.4f} |" for _, label, c in r.methods]
        if r.stretch is not None:
            a, u, st = r.stretch
            L += ["", f"Jerk-limited family: its searched plan ({a:.4f} s) is too fast for the "
                  f"tool; slowed down uniformly it would take {u:.4f} s ({u / a:.3f} x), with "
                  f"the segments where the tool is fast slowed down on their own and the knot "
                  f"states beside them lowered it takes {st:.4f} s ({st / a:.3f} x)."]  # fmt: skip
        slowed = {f: k for f, k in r.factors.items() if k != 1.0}
        if slowed:
            L += ["", "Slowed down uniformly after the search (dense check): " + ", ".join(
                f"{f} x {k:.6f}" for f, k in slowed.items()) + "."]  # fmt: skip
        return L

    def report_json(self, res: Any, report: TcpSpeedReport) -> dict[str, Any]:
        r = report
        return {
            "limit_m_s": r.limit,
            "frame": r.frame,
            "constraint": r.constraint,
            "plan": r.plan.to_dict(),
            "methods": {key: c.to_dict() for key, _, c in r.methods},
            "unconstrained_total_s": r.unconstrained_total_s,
            "unconstrained_peak_m_s": r.unconstrained.peak,
            "uniform_slow_down_total_s": r.uniform_total_s,
            "slow_down_factors": dict(r.factors),
            "jerk_limited_stretch_s": None if r.stretch is None else {
                "searched": r.stretch[0], "uniform": r.stretch[1], "stretched": r.stretch[2],
            },
        }

    def legend(self, res: Any, report: TcpSpeedReport) -> list[str]:
        p = report.plan
        return [
            f"TCP speed ({report.frame}) <= {report.limit:.4g} m/s: plan peak {p.peak:.3f} m/s "
            f"at t = {p.time_s:.2f} s"
        ]
