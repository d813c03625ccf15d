"""Torques, energy and closed-loop tracking of every plan of a planning run.

Energy and torque figures (:func:`motion_dynamics`), for every motion of the comparison that has
a trajectory -- the polynomial plan, the jerk-limited plan, ruckig stopping at every waypoint,
TOPP-RA on the plan's path (kinematic limits, and torque limits when there are any) and on a
cubic spline -- sampled every :data:`ENERGY_DT` (TOPP-RA: its own samples):

* joint torques by RNEA (:func:`planner.kinematics.dynamics.joint_torques`);
* mechanical energy ``sum_j integral |tau_j qd_j| dt`` (J; braking counts as spent, no
  regeneration) and the thermal proxy ``sum_j integral tau_j^2 dt`` (N^2 m^2 s, proportional to
  the copper losses of motors with equal torque constants and resistances), trapezoid rule;
* peak ``|tau| / limit`` (the plan's torque limits when active, else the robot's effort
  limits) and peak ``|dtau/dt|`` between samples (N m/s; for TOPP-RA, whose acceleration jumps
  at every grid point, this grows as the sample step shrinks: read it as "jumps").

The closed loop (:func:`simulate_closed_loop`): the polynomial plan, the jerk-limited plan and
TOPP-RA's retimings of the same path are simulated under the SAME controller
(:func:`planner.simulate.simulate`: computed torque, ``wn`` = 40 rad/s, ``zeta`` = 1, RK4 at
1 kHz, torques saturated at the robot's effort limits when it has them, optionally a model
error), and the tracking error, tool error, peak torque, peak ``|dtau/dt|`` of the applied
torque, settling and saturation are compared. By default it runs when the robot has inertias
and the simulated motions together last at most :data:`CLOSED_LOOP_AUTO_MAX_S` (it costs
about 0.1-0.2 s of CPU per simulated second, docs/dynamics.md).

A robot without inertias gets no figures: the report says so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.case.progress import start_phase, step
from planner.errors import PlannerError

__all__ = [
    "CLOSED_LOOP_AUTO_MAX_S",
    "CLOSED_LOOP_SETTINGS",
    "ENERGY_DT",
    "ClosedLoopEntry",
    "ClosedLoopReport",
    "DynamicsReport",
    "MotionDynamics",
    "dynamics_report",
    "motion_dynamics",
    "simulate_closed_loop",
]

_Arr = NDArray[np.float64]

#: Sample step (s) of the energy figures of trajectories (TOPP-RA: its own samples).
ENERGY_DT = 1e-3
#: The closed loop runs by default when the simulated motions last at most this long (s).
CLOSED_LOOP_AUTO_MAX_S = 40.0
#: The controller and integration of the closed-loop section (see planner.simulate.simulate).
CLOSED_LOOP_SETTINGS = {
    "dt": 1e-3,
    "method": "rk4",
    "natural_frequency": 40.0,
    "damping": 1.0,
    "hold": 0.5,  # = planner.simulate.simulate.DEFAULT_HOLD (`planner simulate --hold`)
    "settle_tol": 1e-4,
}
#: Motions simulated in the closed loop (keys of the comparison), in this order.
CLOSED_LOOP_KEYS = ("poly", "jerk_limited", "toppra_same_path", "toppra_torque")


@dataclass(frozen=True, eq=False)
class MotionDynamics:
    """Torque and energy figures of one motion (SI units).

    ``key``, ``label`` as in the comparison; ``duration_s``; ``mechanical_energy_J``;
    ``thermal_proxy_N2m2s``; ``peak_torque`` ``(n,)`` N m; ``torque_ratio`` ``(n,)``
    peak / limit (``None`` without limits); ``peak_torque_rate`` ``(n,)`` N m/s;
    ``rms_torque`` ``(n,)`` N m; ``sample_step_s``; ``t`` ``(T,)`` s and ``tau`` ``(T, n)``
    N m for the figure (not in report.json).
    """

    key: str
    label: str
    duration_s: float
    mechanical_energy_J: float
    thermal_proxy_N2m2s: float
    peak_torque: _Arr
    torque_ratio: _Arr | None
    peak_torque_rate: _Arr
    rms_torque: _Arr
    sample_step_s: float
    t: _Arr
    tau: _Arr

    @property
    def max_torque_ratio(self) -> float | None:
        """Largest peak / limit over the joints."""
        return None if self.torque_ratio is None else float(np.max(self.torque_ratio))

    @property
    def binding_joint(self) -> int | None:
        """1-based joint of :attr:`max_torque_ratio`."""
        return None if self.torque_ratio is None else int(np.argmax(self.torque_ratio)) + 1

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (no time series)."""
        return {
            "method": self.key,
            "label": self.label,
            "duration_s": self.duration_s,
            "mechanical_energy_J": self.mechanical_energy_J,
            "thermal_proxy_N2m2s": self.thermal_proxy_N2m2s,
            "peak_torque_Nm": self.peak_torque.tolist(),
            "torque_ratio": None if self.torque_ratio is None else self.torque_ratio.tolist(),
            "max_torque_ratio": self.max_torque_ratio,
            "binding_joint": self.binding_joint,
            "peak_torque_rate_Nm_s": self.peak_torque_rate.tolist(),
            "max_torque_rate_Nm_s": float(np.max(self.peak_torque_rate)),
            "rms_torque_Nm": self.rms_torque.tolist(),
            "sample_step_s": self.sample_step_s,
        }


@dataclass(frozen=True, eq=False)
class ClosedLoopEntry:
    """One motion tracked in closed loop (SI units).

    ``rms_error_rad`` / ``max_error_rad``: over all joints and samples of the reference;
    ``tool_rms_error_m`` / ``tool_max_error_m``: tool position error by FK;
    ``peak_torque_ratio``: applied peak / effort limit (``None`` without limits);
    ``peak_torque_rate``: largest ``|dtau/dt|`` of the applied torque (N m/s);
    ``settling_time_s`` after the reference ends (``None``: not within the hold);
    ``saturation_time_s``; ``t`` ``(K,)``, ``error`` ``(K,)`` max joint error (rad) and
    ``torque_rate`` ``(K,)`` max applied ``|dtau/dt|`` (N m/s) over time, for the figure.
    """

    key: str
    label: str
    duration_s: float
    rms_error_rad: float
    max_error_rad: float
    tool_rms_error_m: float
    tool_max_error_m: float
    peak_torque_ratio: float | None
    peak_torque_rate: float
    settling_time_s: float | None
    saturation_time_s: float
    t: _Arr
    error: _Arr
    torque_rate: _Arr

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (no time series)."""
        return {
            "method": self.key,
            "label": self.label,
            "duration_s": self.duration_s,
            "rms_error_rad": self.rms_error_rad,
            "max_error_rad": self.max_error_rad,
            "tool_rms_error_m": self.tool_rms_error_m,
            "tool_max_error_m": self.tool_max_error_m,
            "peak_torque_ratio": self.peak_torque_ratio,
            "peak_torque_rate_Nm_s": self.peak_torque_rate,
            "settling_time_s": self.settling_time_s,
            "saturation_time_s": self.saturation_time_s,
        }


@dataclass(frozen=True, eq=False)
class ClosedLoopReport:
    """The closed-loop section: ``entries`` (one per motion), the shared ``settings`` (dt,
    method, natural_frequency, damping, hold, settle_tol, model_error, saturate,
    effort_limits_Nm), ``compute_s`` and ``notes``."""

    entries: tuple[ClosedLoopEntry, ...]
    settings: dict[str, Any]
    compute_s: float
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "settings": dict(self.settings),
            "entries": [e.to_dict() for e in self.entries],
            "compute_s": self.compute_s,
            "notes": list(self.notes),
        }


@dataclass(frozen=True, eq=False)
class DynamicsReport:
    """Torques, energy and closed loop of the plans of one run.

    ``available``: False when not computed (``reason`` says why: no inertias, turned off);
    ``limit_kind``: what the torque ratios divide by (``"torque limits"``, ``"effort limits"``
    or ``None``); ``limits`` ``(n,)`` N m or ``None``; ``motions``; ``closed_loop`` (``None``
    when it did not run, ``closed_loop_reason`` says why); ``compute_s``.
    """

    available: bool
    reason: str = ""
    limit_kind: str | None = None
    limits: _Arr | None = None
    motions: tuple[MotionDynamics, ...] = ()
    closed_loop: ClosedLoopReport | None = None
    closed_loop_reason: str = ""
    compute_s: float = 0.0

    def motion(self, key: str) -> MotionDynamics | None:
        """The motion with that comparison key, or ``None``."""
        return next((m for m in self.motions if m.key == key), None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (report.json ``dynamics``)."""
        return {
            "available": self.available,
            "reason": self.reason,
            "limit_kind": self.limit_kind,
            "limits_Nm": None if self.limits is None else [
                float(v) if np.isfinite(v) else None for v in self.limits
            ],
            "energy_sample_step_s": ENERGY_DT,
            "motions": [m.to_dict() for m in self.motions],
            "closed_loop": None if self.closed_loop is None else self.closed_loop.to_dict(),
            "closed_loop_reason": self.closed_loop_reason,
            "compute_s": self.compute_s,
        }


# ------------------------------------------------------------------------------------------
def motion_dynamics(
    robot: Any,
    key: str,
    label: str,
    t: _Arr,
    q: _Arr,
    qd: _Arr,
    qdd: _Arr,
    limits: _Arr | None,
) -> MotionDynamics:
    """Torque and energy figures of one sampled motion: ``t (T,)`` s, ``q``, ``qd``, ``qdd``
    ``(T, n)`` (rad, rad/s, rad/s^2); ``limits`` ``(n,)`` N m for the ratios (or ``None``)."""
    from planner.kinematics.dynamics import energy_metrics, joint_torques

    tau = joint_torques(robot, q, qd, qdd)
    em = energy_metrics(t, tau, qd)
    ratio = None
    if limits is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(limits), em.peak_torque / limits, 0.0)
    return MotionDynamics(
        key=key,
        label=label,
        duration_s=em.duration,
        mechanical_energy_J=em.mechanical_energy,
        thermal_proxy_N2m2s=em.thermal_proxy,
        peak_torque=em.peak_torque,
        torque_ratio=ratio,
        peak_torque_rate=em.peak_torque_rate,
        rms_torque=em.rms_torque,
        sample_step_s=float(np.max(np.diff(t))),
        t=np.asarray(t, dtype=float),
        tau=tau,
    )


def _motions(res: Any) -> list[tuple[str, str, Any]]:
    """``(key, label, trajectory-or-sampled-result)`` of every motion with a trajectory."""
    labels = {c.key: c.label for c in res.comparison}
    out: list[tuple[str, str, Any]] = [("poly", labels.get("poly", "polynomial plan"),
                                        res.poly_trajectory)]  # fmt: skip
    if res.jerk_limited is not None:
        out.append(("jerk_limited", labels.get("jerk_limited", "jerk-limited plan"),
                    res.jerk_limited.trajectory))  # fmt: skip
    if res.ruckig_stop is not None:
        out.append(("ruckig_stop", labels.get("ruckig_stop", "ruckig, stopping at every waypoint"),
                    res.ruckig_stop.trajectory))  # fmt: skip
    tp = res.toppra
    if tp is not None:
        for key, r in (("toppra_same_path", tp.same_path), ("toppra_spline", tp.spline_path)):
            if r is not None:
                out.append((key, labels.get(key, key), r))
    torque = getattr(res, "torque", None)
    if torque is not None and torque.toppra is not None:
        out.append(("toppra_torque", labels.get("toppra_torque", "TOPP-RA, torque limits"),
                    torque.toppra))  # fmt: skip
    return out


def _sampled(motion: Any) -> tuple[_Arr, _Arr, _Arr, _Arr]:
    if hasattr(motion, "times"):  # a TOPP-RA result: its own samples
        return motion.times, motion.q, motion.qd, motion.qdd
    from planner.trajectory.samples import capped_step

    t, q, qd, qdd, _ = motion.sample(capped_step(float(motion.duration), ENERGY_DT))
    return t, q, qd, qdd


def simulate_closed_loop(
    res: Any,
    motions: list[tuple[str, str, Any]],
    model_error: float = 0.0,
    progress: Any = None,
) -> ClosedLoopReport:
    """Simulate the motions of :data:`CLOSED_LOOP_KEYS` under one controller
    (:data:`CLOSED_LOOP_SETTINGS`, saturation at the robot's effort limits when known)."""
    from planner.simulate import simulate

    t0 = time.perf_counter()
    robot = res.case.robot
    effort = robot.effort_limits
    entries = []
    notes = []
    by_key = {k: (label, m) for k, label, m in motions}
    for key in CLOSED_LOOP_KEYS:
        if key not in by_key:
            continue
        label, m = by_key[key]
        ref = (m.times, m.q, m.qd, m.qdd) if hasattr(m, "times") else m
        try:
            sim = simulate(robot, ref, model_error=model_error, saturate=effort is not None,
                           **CLOSED_LOOP_SETTINGS)  # fmt: skip
        except PlannerError as exc:
            notes.append(f"{label}: the simulation failed: {exc}")
            step(progress, "dynamics")
            continue
        step(progress, "dynamics")
        mt = sim.metrics
        rate = np.abs(np.diff(sim.tau, axis=0)).max(axis=1) / np.diff(sim.t)
        entries.append(
            ClosedLoopEntry(
                key=key,
                label=label,
                duration_s=float(sim.settings.duration),
                rms_error_rad=float(mt.rms_error_all),
                max_error_rad=float(mt.max_error_all),
                tool_rms_error_m=float(mt.tool_rms_error),
                tool_max_error_m=float(mt.tool_max_error),
                peak_torque_ratio=None if mt.torque_ratio is None else float(
                    np.max(mt.torque_ratio)
                ),
                peak_torque_rate=float(np.max(mt.peak_torque_rate)),
                settling_time_s=None if mt.settling_time is None else float(mt.settling_time),
                saturation_time_s=float(mt.saturation_time),
                t=sim.t[1:].copy(),
                error=np.abs(sim.error[1:]).max(axis=1),
                torque_rate=rate,
            )
        )
    settings = dict(CLOSED_LOOP_SETTINGS)
    settings.update(
        model_error=float(model_error),
        saturate=effort is not None,
        effort_limits_Nm=None if effort is None else [
            float(v) if np.isfinite(v) else None for v in effort
        ],
    )
    return ClosedLoopReport(tuple(entries), settings, time.perf_counter() - t0, tuple(notes))


def dynamics_report(
    res: Any,
    enabled: bool | None = None,
    closed_loop: bool | None = None,
    model_error: float = 0.0,
    progress: Any = None,
) -> DynamicsReport:
    """Torques and energy of every motion of ``res`` (a :class:`planner.case.PlanResult` with
    its comparison filled), and the closed loop; ``progress``: ``callback(phase, steps)``
    (phase ``"dynamics"``: one step per motion and per closed-loop simulation).

    ``enabled``: ``None`` = when the robot has inertias; ``closed_loop``: ``None`` = when the
    robot has inertias and the simulated motions last at most :data:`CLOSED_LOOP_AUTO_MAX_S`;
    ``model_error``: the controller's masses and inertias x (1 + e).
    """
    t0 = time.perf_counter()
    robot = res.case.robot
    has = bool(getattr(robot, "has_inertias", False))
    if enabled is False:
        return DynamicsReport(available=False, reason="turned off", closed_loop_reason="turned off")
    if not has:
        missing = robot.massless_links() if hasattr(robot, "massless_links") else []
        why = (
            f"robot {robot.name!r} has no inertial data (links without mass: "
            f"{', '.join(missing) or 'all'}), so torques, energy and the closed loop cannot be "
            "computed"
        )
        return DynamicsReport(available=False, reason=why, closed_loop_reason=why)
    tl = res.case.torque_limits
    if tl is not None:
        limits, kind = np.asarray(tl, dtype=float), "torque limits"
    elif robot.effort_limits is not None:
        limits, kind = np.asarray(robot.effort_limits, dtype=float), "effort limits"
    else:
        limits, kind = None, None
    motions = _motions(res)
    sim_s = sum(float(m.duration) + CLOSED_LOOP_SETTINGS["hold"]
                for k, _, m in motions if k in CLOSED_LOOP_KEYS)  # fmt: skip
    run = sim_s <= CLOSED_LOOP_AUTO_MAX_S if closed_loop is None else bool(closed_loop)
    n_sim = sum(1 for k, _, _ in motions if k in CLOSED_LOOP_KEYS) if run else 0
    start_phase(progress, "dynamics", len(motions) + n_sim)
    figures = []
    for key, label, m in motions:
        t, q, qd, qdd = _sampled(m)
        figures.append(motion_dynamics(robot, key, label, t, q, qd, qdd, limits))
        step(progress, "dynamics")
    cl, cl_reason = None, ""
    if closed_loop is None:
        run = sim_s <= CLOSED_LOOP_AUTO_MAX_S
        if not run:
            cl_reason = (
                f"skipped by default: the motions last {sim_s:.1f} s in all (more than "
                f"{CLOSED_LOOP_AUTO_MAX_S:g} s); `planner plan --closed-loop` runs it"
            )
    else:
        run = bool(closed_loop)
        cl_reason = "" if run else "turned off (--no-closed-loop)"
    if run:
        cl = simulate_closed_loop(res, motions, model_error, progress)
    return DynamicsReport(
        available=True,
        limit_kind=kind,
        limits=limits,
        motions=tuple(figures),
        closed_loop=cl,
        closed_loop_reason=cl_reason,
        compute_s=time.perf_counter() - t0,
    )
