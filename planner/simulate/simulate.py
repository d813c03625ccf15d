"""Closed-loop simulation of a joint trajectory: computed-torque control on Pinocchio dynamics.

The plant is the robot's rigid-body model, integrated at a fixed step (1 kHz by default) with
the torque held constant over each step (zero-order hold, as a digital drive applies it):

* ``"rk4"`` (default): classical Runge-Kutta on ``(q, qd)`` with ``qdd = ABA(q, qd, tau)``,
  four ABA calls per step, error O(dt^4);
* ``"euler"``: semi-implicit (symplectic) Euler, ``qd += dt ABA(q, qd, tau)``, ``q += dt qd``,
  one ABA call, error O(dt). docs/dynamics.md measures the difference.

The controller (also at every step) is computed torque, i.e. RNEA feed-forward of the
reference acceleration plus PD on the error, through the controller's own model:

    tau = RNEA_model(q_m, qd_m, qdd_ref + Kd (qd_ref - qd_m) + Kp (q_ref - q_m))

with ``Kp = wn^2``, ``Kd = 2 zeta wn`` (natural frequency ``wn`` rad/s, damping ``zeta``): with
an exact model the error obeys ``e'' + 2 zeta wn e' + wn^2 e = 0`` on every joint. ``q_m``,
``qd_m`` are the measurements (true state + seeded Gaussian noise). The torque is saturated at
the effort limits.

Zero-order-hold compensation (default on): a torque held over ``[t_k, t_k + dt)`` acts like
the continuous law at the middle of the step, so the controller evaluates RNEA at the
half-step prediction ``(q_m + dt/2 qd_m, qd_m + dt/2 a_cmd)`` with the reference acceleration
at ``t_k + dt/2`` (the PD error stays the one measured at ``t_k``). On the paper's IRB 2600 case
at 1 kHz this takes the perfect-model tracking error from 2.7e-6 rad to 3.6e-8 rad
(docs/dynamics.md). The controller's model may differ from the plant's: ``model_error = e``
scales every link mass and inertia tensor by ``1 + e``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError
from planner.kinematics.dynamics import EnergyMetrics, energy_metrics
from planner.simulate.reference import as_reference

__all__ = [
    "DEFAULT_DAMPING",
    "DEFAULT_NATURAL_FREQUENCY",
    "METHODS",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSettings",
    "passive_motion",
    "scaled_model",
    "simulate",
    "step_euler",
    "step_rk4",
]

#: Integration methods.
METHODS = ("rk4", "euler")
#: Default closed-loop natural frequency (rad/s): about 6.4 Hz.
DEFAULT_NATURAL_FREQUENCY = 40.0
#: Default damping ratio (critically damped).
DEFAULT_DAMPING = 1.0
#: Time simulated after the reference ends (s), holding its end point: the CLI's default and
#: the closed loop of a plan's report (planner.case.dynamics.CLOSED_LOOP_SETTINGS).
DEFAULT_HOLD = 0.5
#: Largest number of steps of one simulation.
MAX_STEPS = 5_000_000


@dataclass(frozen=True)
class SimulationSettings:
    """How a simulation was run (SI units).

    Attributes:
        robot: robot name.
        dt: step of integration and control (s).
        method: ``"rk4"`` or ``"euler"``.
        natural_frequency: ``wn`` (rad/s); ``Kp = wn^2`` (1/s^2), ``Kd = 2 zeta wn`` (1/s).
        damping: ``zeta``.
        model_error: the controller's link masses and inertias are the plant's x (1 + e).
        noise: standard deviation of the position measurement noise (rad).
        velocity_noise: standard deviation of the velocity measurement noise (rad/s).
        seed: seed of the noise.
        saturate: torques clipped at the effort limits.
        hold: time simulated after the reference ends, holding its end point (s).
        settle_tol: error bound of the settling time (rad, max over joints).
        payload_kg: payload the plant carries (kg).
        duration: duration of the reference (s).
        zoh_compensation: the control law was evaluated at the half-step prediction.
    """

    robot: str
    dt: float
    method: str
    natural_frequency: float
    damping: float
    model_error: float
    noise: float
    velocity_noise: float
    seed: int
    saturate: bool
    hold: float
    settle_tol: float
    payload_kg: float
    duration: float
    zoh_compensation: bool


@dataclass(frozen=True)
class SimulationMetrics:
    """What the simulation measured; per-joint arrays are ``(n,)``.

    Attributes:
        rms_error: RMS joint tracking error ``q_ref - q`` over the reference (rad).
        max_error: largest ``|q_ref - q|`` over the reference (rad).
        rms_error_all: RMS over all joints and samples (rad).
        max_error_all: largest error of any joint (rad).
        tool_rms_error, tool_max_error: distance between the tool positions of ``q`` and
            ``q_ref`` by FK (m), over the reference.
        final_error: ``q_ref - q`` at the end of the hold (rad).
        settling_time: time after the reference's end until the error (max over joints) stays
            below ``settle_tol`` (s); 0 if it never exceeds it; ``None`` if it does not settle
            within the hold.
        peak_torque: largest applied ``|tau|`` (N m).
        peak_torque_rate: largest ``|dtau/dt|`` of the applied torque between steps (N m/s).
        torque_ratio: ``peak_torque / effort limit`` per joint (``None`` without limits).
        saturation_time: time during which at least one joint was saturated (s).
        saturation_time_per_joint: the same per joint (s).
        energy: energy figures of the applied torques along the simulated motion.
    """

    rms_error: NDArray[np.float64]
    max_error: NDArray[np.float64]
    rms_error_all: float
    max_error_all: float
    tool_rms_error: float
    tool_max_error: float
    final_error: NDArray[np.float64]
    settling_time: float | None
    peak_torque: NDArray[np.float64]
    peak_torque_rate: NDArray[np.float64]
    torque_ratio: NDArray[np.float64] | None
    saturation_time: float
    saturation_time_per_joint: NDArray[np.float64]
    energy: EnergyMetrics

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (units in the key names)."""

        def arr(x: NDArray[np.float64] | None) -> list[float] | None:
            return None if x is None else [float(v) for v in x]

        return {
            "rms_error_rad": arr(self.rms_error),
            "max_error_rad": arr(self.max_error),
            "rms_error_all_rad": self.rms_error_all,
            "max_error_all_rad": self.max_error_all,
            "tool_rms_error_m": self.tool_rms_error,
            "tool_max_error_m": self.tool_max_error,
            "final_error_rad": arr(self.final_error),
            "settling_time_s": self.settling_time,
            "peak_torque_Nm": arr(self.peak_torque),
            "peak_torque_rate_Nm_s": arr(self.peak_torque_rate),
            "torque_ratio": arr(self.torque_ratio),
            "saturation_time_s": self.saturation_time,
            "saturation_time_per_joint_s": arr(self.saturation_time_per_joint),
            "energy": self.energy.to_dict(),
        }


@dataclass(frozen=True)
class SimulationResult:
    """A simulated run: time series at every step and the metrics.

    Attributes:
        t: times (s), ``(K + 1,)`` (steps of ``dt`` from 0 to reference duration + hold).
        q_ref, qd_ref, qdd_ref: the reference (rad, rad/s, rad/s^2), ``(K + 1, n)``.
        q, qd: the plant's true state (rad, rad/s), ``(K + 1, n)``.
        tau: the applied (saturated) torque over ``[t_k, t_k + dt)`` (N m), ``(K + 1, n)``
            (the last row is what the controller commands at the final state).
        saturated: ``(K + 1, n)`` bool, the command was clipped.
        tool_error: tool position error by FK (m), ``(K + 1,)``.
        effort_limits: the limits used (N m), ``(n,)``, or ``None``.
        settings, metrics: see :class:`SimulationSettings`, :class:`SimulationMetrics`.
    """

    t: NDArray[np.float64]
    q_ref: NDArray[np.float64]
    qd_ref: NDArray[np.float64]
    qdd_ref: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    tau: NDArray[np.float64]
    saturated: NDArray[np.bool_]
    tool_error: NDArray[np.float64]
    effort_limits: NDArray[np.float64] | None
    settings: SimulationSettings
    metrics: SimulationMetrics

    @property
    def error(self) -> NDArray[np.float64]:
        """Joint tracking error ``q_ref - q`` (rad), ``(K + 1, n)``."""
        return self.q_ref - self.q

    def to_dict(self) -> dict[str, Any]:
        """Settings and metrics, JSON-ready (no time series)."""
        return {
            "settings": asdict(self.settings),
            "effort_limits_Nm": None
            if self.effort_limits is None
            else [float(v) if np.isfinite(v) else None for v in self.effort_limits],
            "metrics": self.metrics.to_dict(),
        }


def scaled_model(model: Any, factor: float) -> Any:
    """A copy of a Pinocchio model with every body's mass and inertia tensor x ``factor``.

    The centres of mass stay where they are. ``factor`` > 0.
    """
    if not (math.isfinite(factor) and factor > 0):
        raise InputError(f"mass scale factor = {factor!r}; expected > 0 (model error > -1)")
    m = model.copy()
    for i in range(m.njoints):
        inert = m.inertias[i]
        m.inertias[i] = pin.Inertia(inert.mass * factor, inert.lever, inert.inertia * factor)
    return m


def step_rk4(
    model: Any,
    data: Any,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    tau: NDArray[np.float64],
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One classical Runge-Kutta step of ``q' = v``, ``v' = ABA(q, v, tau)``, tau held.

    Args:
        model, data: Pinocchio model and its data.
        q, v, tau: ``(nq,)`` rad, rad/s, N m.
        dt: step (s).

    Returns:
        ``(q, v)`` after ``dt``.
    """
    aba = pin.aba
    h2 = 0.5 * dt
    a1 = aba(model, data, q, v, tau)
    v2 = v + h2 * a1
    a2 = aba(model, data, q + h2 * v, v2, tau)
    v3 = v + h2 * a2
    a3 = aba(model, data, q + h2 * v2, v3, tau)
    v4 = v + dt * a3
    a4 = aba(model, data, q + dt * v3, v4, tau)
    h6 = dt / 6.0
    return q + h6 * (v + 2.0 * (v2 + v3) + v4), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)


def step_euler(
    model: Any,
    data: Any,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    tau: NDArray[np.float64],
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One semi-implicit (symplectic) Euler step: ``v += dt ABA(q, v, tau)``, ``q += dt v``."""
    v = v + dt * pin.aba(model, data, q, v, tau)
    return q + dt * v, v


STEPPERS = {"rk4": step_rk4, "euler": step_euler}


def passive_motion(
    robot: Any,
    q0: ArrayLike,
    qd0: ArrayLike | None = None,
    duration: float = 2.0,
    dt: float = 1e-3,
    method: str = "rk4",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The robot moving under gravity alone (zero joint torque, no damping, no joint limits).

    Returns ``(t (K+1,), q, qd (K+1, n))``; used to verify the integrators (total mechanical
    energy is conserved by the exact motion).
    """
    robot.require_inertias("a passive simulation")
    if method not in STEPPERS:
        raise InputError(f"method = {method!r}; expected one of {list(METHODS)}")
    dt = _number(dt, "dt", 0.0, 0.1, lo_open=True)
    duration = _number(duration, "duration", 0.0, 3600.0, lo_open=True)
    q = robot.check_q(q0).copy()
    v = np.zeros(robot.nq) if qd0 is None else robot.check_q(qd0).copy()
    steps = int(math.ceil(duration / dt - 1e-9))
    if steps > MAX_STEPS:
        raise InputError(f"{duration:g} s at dt = {dt:g} s is {steps} steps; at most {MAX_STEPS}")
    model, data = robot.model, robot.model.createData()
    tau = np.zeros(robot.nq)
    step = STEPPERS[method]
    Q = np.empty((steps + 1, robot.nq))
    V = np.empty((steps + 1, robot.nq))
    Q[0], V[0] = q, v
    for k in range(steps):
        q, v = step(model, data, q, v, tau, dt)
        Q[k + 1], V[k + 1] = q, v
    return np.arange(steps + 1) * dt, Q, V


def _number(value: Any, name: str, lo: float, hi: float = math.inf, lo_open: bool = False) -> float:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    inside = (x > lo if lo_open else x >= lo) and x <= hi
    if not (math.isfinite(x) and inside):
        rng = f"{'>' if lo_open else '>='} {lo:g}" + (f" and <= {hi:g}" if hi < math.inf else "")
        raise InputError(f"{name} = {value!r}; expected a finite number {rng}")
    return x


def _reference_arrays(
    traj: Any, t: NDArray[np.float64], n: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Reference at the step times; after its end it holds the end point (zero derivatives)."""
    T = float(traj.duration)
    tc = np.minimum(t, T)
    out = []
    for order in (0, 1, 2):
        v = np.asarray(traj.evaluate(tc, order), dtype=float).reshape(len(t), n)
        if order > 0:
            v[t > T] = 0.0
        if not np.isfinite(v).all():
            raise InputError(f"the reference gives NaN or infinite values (order {order})")
        out.append(np.ascontiguousarray(v))
    return out[0], out[1], out[2]


def simulate(
    robot: Any,
    reference: Any,
    *,
    dt: float = 1e-3,
    method: str = "rk4",
    natural_frequency: float = DEFAULT_NATURAL_FREQUENCY,
    damping: float = DEFAULT_DAMPING,
    model_error: float = 0.0,
    noise: float = 0.0,
    velocity_noise: float = 0.0,
    seed: int = 0,
    saturate: bool = True,
    effort_limits: ArrayLike | None = None,
    hold: float = 1.0,
    settle_tol: float = 1e-4,
    controller_robot: Any = None,
    zoh_compensation: bool = True,
) -> SimulationResult:
    """Simulate the robot tracking ``reference`` under computed-torque control.

    Args:
        robot: the plant, a :class:`planner.kinematics.robot.Robot` with inertias (load it
            with ``payload_kg`` for a payload).
        reference: a trajectory (``duration``, ``evaluate(t, order)``) or sampled arrays
            ``(t, q, qd, qdd[, qddd])`` (s, rad, rad/s, rad/s^2; see
            :class:`~planner.simulate.reference.SampledTrajectory`). The plant starts on it.
        dt: integration and control step (s), default 1 ms (1 kHz).
        method: ``"rk4"`` or ``"euler"`` (semi-implicit), see the module docstring.
        natural_frequency: closed-loop ``wn`` (rad/s).
        damping: closed-loop ``zeta``.
        model_error: ``e > -1``; the controller's masses and inertias are the plant's x (1 + e).
        noise: position measurement noise, standard deviation (rad).
        velocity_noise: velocity measurement noise, standard deviation (rad/s).
        seed: seed of the noise (same seed, same result).
        saturate: clip the torque at the effort limits.
        effort_limits: ``(n,)`` N m; default the robot's (none: no saturation).
        hold: time simulated after the reference ends (s), for the settling time.
        settle_tol: settling bound (rad).
        controller_robot: the controller's model before ``model_error`` (default: ``robot``),
            e.g. the robot without its payload.
        zoh_compensation: evaluate the control law at the half-step prediction (see the
            module docstring); False: at ``t_k`` (the textbook digital law).

    Returns:
        :class:`SimulationResult`.

    Raises:
        InputError: a bad value (named in the message), a robot without inertias, a reference
            of the wrong number of joints.
    """
    robot.require_inertias("a simulation")
    ctrl = controller_robot if controller_robot is not None else robot
    ctrl.require_inertias("the controller's model")
    if ctrl.nq != robot.nq:
        raise InputError(f"controller model has {ctrl.nq} joints, the robot {robot.nq}")
    n = robot.nq
    dt = _number(dt, "dt", 0.0, 0.1, lo_open=True)
    if method not in METHODS:
        raise InputError(f"method = {method!r}; expected one of {list(METHODS)}")
    wn = _number(natural_frequency, "natural_frequency", 0.0, 1.0 / dt, lo_open=True)
    zeta = _number(damping, "damping", 0.0, 100.0)
    e = _number(model_error, "model_error", -1.0, 10.0, lo_open=True)
    sigma = _number(noise, "noise", 0.0, 1.0)
    sigma_v = _number(velocity_noise, "velocity_noise", 0.0, 100.0)
    hold = _number(hold, "hold", 0.0, 3600.0)
    tol = _number(settle_tol, "settle_tol", 0.0, lo_open=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed = {seed!r}; expected an integer")
    if effort_limits is None:
        limits = robot.effort_limits
    else:
        limits = np.broadcast_to(np.asarray(effort_limits, dtype=float), (n,)).copy()
        if np.isnan(limits).any() or np.any(limits <= 0):
            raise InputError(f"effort limits must be > 0 (N m), got {limits.tolist()}")
    traj = as_reference(reference, n)
    duration = float(traj.duration)
    steps = int(math.ceil((duration + hold) / dt - 1e-9))
    if steps > MAX_STEPS:
        raise InputError(
            f"{duration + hold:g} s at dt = {dt:g} s is {steps} steps; at most {MAX_STEPS}"
        )
    t = np.arange(steps + 1) * dt
    q_ref, qd_ref, qdd_ref = _reference_arrays(traj, t, n)
    if zoh_compensation:
        qdd_ff = _reference_arrays(traj, t + 0.5 * dt, n)[2]
    else:
        qdd_ff = qdd_ref

    rng = np.random.default_rng(seed)
    noise_q = rng.normal(0.0, sigma, (steps + 1, n)) if sigma > 0 else None
    noise_v = rng.normal(0.0, sigma_v, (steps + 1, n)) if sigma_v > 0 else None

    plant, pdata = robot.model, robot.model.createData()
    cmodel = scaled_model(ctrl.model, 1.0 + e) if e != 0.0 else ctrl.model.copy()
    cdata = cmodel.createData()
    kp, kd = wn * wn, 2.0 * zeta * wn
    lo = -limits if (saturate and limits is not None) else None
    hi = limits if (saturate and limits is not None) else None

    Q = np.empty((steps + 1, n))
    V = np.empty((steps + 1, n))
    TAU = np.empty((steps + 1, n))
    SAT = np.zeros((steps + 1, n), dtype=bool)
    q = q_ref[0].copy()
    v = qd_ref[0].copy()
    rnea = pin.rnea
    h2 = 0.5 * dt
    step = STEPPERS[method]
    # a_cmd = qdd_ff + Kd (qd_ref - qd_m) + Kp (q_ref - q_m) = base - (Kd qd_m + Kp q_m)
    base = qdd_ff + kd * qd_ref + kp * q_ref
    for k in range(steps + 1):
        Q[k] = q
        V[k] = v
        qm = q if noise_q is None else q + noise_q[k]
        vm = v if noise_v is None else v + noise_v[k]
        a_cmd = base[k] - (kd * vm + kp * qm)
        if zoh_compensation:
            tau = rnea(cmodel, cdata, qm + h2 * vm, vm + h2 * a_cmd, a_cmd)
        else:
            tau = rnea(cmodel, cdata, qm, vm, a_cmd)
        if hi is not None:
            over = np.abs(tau) > hi
            if over.any():
                SAT[k] = over
                tau = np.minimum(np.maximum(tau, lo), hi)
        TAU[k] = tau
        if k == steps:
            break
        q, v = step(plant, pdata, q, v, tau, dt)
        if k % 128 == 0 and not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise InputError(
                f"the simulation diverged at t = {t[k + 1]:.4g} s (step dt = {dt:g} s too "
                f"large for wn = {wn:g} rad/s, or an unstable controller)"
            )
    if not (np.isfinite(Q).all() and np.isfinite(V).all()):
        raise InputError(
            f"the simulation diverged (step dt = {dt:g} s too large for wn = {wn:g} rad/s, or an "
            "unstable controller)"
        )

    settings = SimulationSettings(
        robot=str(robot.name),
        dt=dt,
        method=method,
        natural_frequency=wn,
        damping=zeta,
        model_error=e,
        noise=sigma,
        velocity_noise=sigma_v,
        seed=int(seed),
        saturate=bool(saturate),
        hold=hold,
        settle_tol=tol,
        payload_kg=float(getattr(robot, "payload_kg", 0.0)),
        duration=duration,
        zoh_compensation=bool(zoh_compensation),
    )
    tool_err = np.linalg.norm(robot.fk_batch(Q)[:, :3, 3] - robot.fk_batch(q_ref)[:, :3, 3], axis=1)
    metrics = _metrics(t, q_ref, Q, V, TAU, SAT, tool_err, limits, duration, tol, dt)
    return SimulationResult(
        t=t,
        q_ref=q_ref,
        qd_ref=qd_ref,
        qdd_ref=qdd_ref,
        q=Q,
        qd=V,
        tau=TAU,
        saturated=SAT,
        tool_error=tool_err,
        effort_limits=None if limits is None else np.asarray(limits, dtype=float),
        settings=settings,
        metrics=metrics,
    )


def _metrics(
    t: NDArray[np.float64],
    q_ref: NDArray[np.float64],
    q: NDArray[np.float64],
    qd: NDArray[np.float64],
    tau: NDArray[np.float64],
    sat: NDArray[np.bool_],
    tool_err: NDArray[np.float64],
    limits: NDArray[np.float64] | None,
    duration: float,
    tol: float,
    dt: float,
) -> SimulationMetrics:
    err = q_ref - q
    track = t <= duration + 1e-12
    e_tr = err[track]
    abs_err = np.abs(err).max(axis=1)
    after = np.flatnonzero(t > duration + 1e-12)
    settling: float | None
    if after.size == 0:
        settling = 0.0 if abs_err[-1] < tol else None
    else:
        above = after[abs_err[after] >= tol]
        if above.size == 0:
            settling = 0.0
        elif above[-1] == len(t) - 1:
            settling = None
        else:
            settling = float(t[above[-1] + 1] - duration)
    applied = tau[:-1]  # the last row is never applied
    sat_steps = sat[:-1]
    peak = np.abs(applied).max(axis=0)
    return SimulationMetrics(
        rms_error=np.sqrt(np.mean(e_tr**2, axis=0)),
        max_error=np.abs(e_tr).max(axis=0),
        rms_error_all=float(np.sqrt(np.mean(e_tr**2))),
        max_error_all=float(np.abs(e_tr).max()),
        tool_rms_error=float(np.sqrt(np.mean(tool_err[track] ** 2))),
        tool_max_error=float(tool_err[track].max()),
        final_error=err[-1].copy(),
        settling_time=settling,
        peak_torque=peak,
        peak_torque_rate=np.abs(np.diff(applied, axis=0)).max(axis=0) / dt
        if len(applied) > 1
        else np.zeros(q.shape[1]),
        torque_ratio=None if limits is None else peak / limits,
        saturation_time=float(np.count_nonzero(sat_steps.any(axis=1)) * dt),
        saturation_time_per_joint=sat_steps.sum(axis=0) * dt,
        energy=energy_metrics(t[:-1], applied, qd[:-1]) if len(applied) > 1 else _no_energy(q),
    )


def _no_energy(q: NDArray[np.float64]) -> EnergyMetrics:
    z = np.zeros(q.shape[1])
    return EnergyMetrics(0.0, 0.0, 0.0, z, z, z, z, z)
