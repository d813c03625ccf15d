"""Joint torques, energy and the torque law of uniform time scaling, on sampled trajectories.

Everything here works on sampled values whose LAST axis is the joint axis: a trajectory is
``(T, n)``, a batch of candidates ``(m, T, n)`` or ``(m, P, k, n)`` (pieces before samples).

The time-scaling law: slowing a trajectory down uniformly (``t -> k t``, ``k > 0``) keeps the
positions, divides velocities by ``k`` and accelerations by ``k^2``; the inertial and the
Coriolis/centrifugal torques are both quadratic in (qd, qdd), so

    tau_k(q) = g(q) + (tau(q) - g(q)) / k^2

where ``g`` is the gravity torque, which does not change. :func:`min_time_scale_for_torque`
solves ``|tau_k| <= limit`` for the smallest ``k`` in closed form.

Batches: :func:`joint_torques` and :func:`gravity_torques` evaluate all samples in one call of
Pinocchio's C++ batch RNEA (``pinocchio.rneaInParallel`` with ONE thread: no Python loop per
sample, the same numbers as ``pinocchio.rnea``); :func:`torque_rates` gives ``dtau/dt`` and
``dg/dt`` of sampled trajectories (a directional difference of RNEA along the motion).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = [
    "EnergyMetrics",
    "energy_metrics",
    "gravity_torques",
    "joint_torques",
    "mechanical_energy",
    "min_time_scale_for_torque",
    "peak_torque_rate",
    "scaled_torque",
    "thermal_proxy",
    "torque_rates",
    "RATE_STEP",
]

#: Time step (s) of the directional difference in :func:`torque_rates`.
RATE_STEP = 1e-6
#: Fewest samples for which the C++ batch call is used (below: ``pinocchio.rnea`` per sample).
_BATCH_MIN = 4
_LOCAL = threading.local()


def _joint_array(x: ArrayLike, n: int | None, name: str) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or (n is not None and a.shape[-1] != n):
        want = f"(..., {n})" if n is not None else "(..., n)"
        raise InputError(f"{name} must have shape {want} (joints last), got {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{name} contains NaN or infinite values")
    return a


def _pool(model: Any) -> Any:
    """A one-model ``pinocchio.ModelPool`` of ``model``, cached per thread (a pool's data must
    not be shared between threads)."""
    import pinocchio as pin

    cache = getattr(_LOCAL, "pools", None)
    if cache is None:
        cache = _LOCAL.pools = {}
    hit = cache.get(id(model))
    if hit is None or hit[0] is not model:
        if len(cache) >= 8:
            cache.clear()
        hit = (model, pin.ModelPool(model, 1))
        cache[id(model)] = hit
    return hit[1]


def _rnea_rows(robot: Any, Q: NDArray, V: NDArray | None, A: NDArray | None) -> NDArray:
    """RNEA of ``(m, n)`` rows (``V``, ``A`` None: gravity only), one C++ call."""
    import pinocchio as pin

    m, n = Q.shape
    if V is None:
        V = A = np.zeros((m, n))
    if m < _BATCH_MIN:
        data = robot.model.createData()
        out = np.empty((m, n))
        for k in range(m):
            out[k] = pin.rnea(robot.model, data, Q[k], V[k], A[k])
        return out
    res = pin.rneaInParallel(
        1, _pool(robot.model), np.ascontiguousarray(Q.T), np.ascontiguousarray(V.T),
        np.ascontiguousarray(A.T),
    )  # fmt: skip
    return np.asarray(res).T


def joint_torques(robot: Any, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
    """Inverse dynamics (RNEA) of sampled states: ``(..., n)`` each -> torques ``(..., n)`` N m.

    All samples go through one call of Pinocchio's C++ batch RNEA (one thread); the numbers are
    those of ``pinocchio.rnea`` (:meth:`Robot.inverse_dynamics`).

    Args:
        robot: a :class:`planner.kinematics.robot.Robot` with inertias.
        q, qd, qdd: rad, rad/s, rad/s^2, the same shape ``(..., n)``.

    Raises:
        InputError: shapes differ or are not ``(..., robot.nq)``, NaN, or a robot without
            inertias (the message names the links).
    """
    n = robot.nq
    Q, V, A = (_joint_array(x, n, nm) for x, nm in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    if not Q.shape == V.shape == A.shape:
        raise InputError(
            f"q, qd, qdd must have the same shape, got {Q.shape}, {V.shape}, {A.shape}"
        )
    robot.require_inertias("inverse dynamics")
    lead = Q.shape[:-1]
    tau = _rnea_rows(robot, Q.reshape(-1, n), V.reshape(-1, n), A.reshape(-1, n))
    return tau.reshape(*lead, n)


def gravity_torques(robot: Any, q: ArrayLike) -> NDArray[np.float64]:
    """Gravity torques ``g(q)`` (N m) of sampled positions ``(..., n)`` -> ``(..., n)``."""
    n = robot.nq
    Q = _joint_array(q, n, "q")
    robot.require_inertias("gravity torques")
    return _rnea_rows(robot, Q.reshape(-1, n), None, None).reshape(Q.shape)


def torque_rates(
    robot: Any,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    qddd: ArrayLike,
    step: float = RATE_STEP,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Torques, gravity torques and their time derivatives along sampled motions.

    ``dtau/dt`` is the derivative of ``RNEA(q(t), qd(t), qdd(t))`` along the motion, i.e. the
    directional derivative of RNEA along ``(qd, qdd, qddd)``, taken as a forward difference of
    time step ``step`` (s): ``(RNEA(q + h qd, qd + h qdd, qdd + h qddd) - RNEA(q, qd, qdd)) / h``
    (error ``O(h)``: about ``h/2 |d^2 tau/dt^2|``); ``dg/dt`` likewise for ``g(q)``.

    Args:
        robot: a Robot with inertias.
        q, qd, qdd, qddd: ``(..., n)`` rad, rad/s, rad/s^2, rad/s^3 (the same shape).
        step: difference step (s), > 0.

    Returns:
        ``(tau, g, dtau_dt, dg_dt)``, each ``(..., n)`` (N m, N m, N m/s, N m/s).
    """
    n = robot.nq
    arrs = [_joint_array(x, n, nm) for x, nm in ((q, "q"), (qd, "qd"), (qdd, "qdd"),
                                                 (qddd, "qddd"))]  # fmt: skip
    if len({a.shape for a in arrs}) != 1:
        shapes = [a.shape for a in arrs]
        raise InputError(f"q, qd, qdd, qddd must have the same shape, got {shapes}")
    if not (np.isfinite(step) and step > 0):
        raise InputError(f"step must be a finite time > 0 s, got {step!r}")
    robot.require_inertias("torque rates")
    shape = arrs[0].shape
    Q, V, A, J = (a.reshape(-1, n) for a in arrs)
    h = float(step)
    Q1 = Q + h * V
    tau = _rnea_rows(robot, Q, V, A)
    tau1 = _rnea_rows(robot, Q1, V + h * A, A + h * J)
    g = _rnea_rows(robot, Q, None, None)
    g1 = _rnea_rows(robot, Q1, None, None)
    return (
        tau.reshape(shape),
        g.reshape(shape),
        ((tau1 - tau) / h).reshape(shape),
        ((g1 - g) / h).reshape(shape),
    )


def _times(t: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Validate sample times ``(T,)`` or ``(..., T)`` against values ``(..., T, n)``."""
    tt = np.asarray(t, dtype=float)
    if len(shape) < 2:
        raise InputError(f"sampled values must have shape (..., T, n), got {shape}")
    T = shape[-2]
    if tt.shape[-1:] != (T,) or tt.ndim > len(shape) - 1:
        raise InputError(
            f"t must have shape ({T},) or (..., {T}) for values {shape}, got {tt.shape}"
        )
    if T < 2:
        raise InputError(f"need at least 2 samples, got {T}")
    if not np.isfinite(tt).all() or np.any(np.diff(tt, axis=-1) <= 0):
        raise InputError("t must be finite and strictly increasing (s)")
    return tt


def _integrate(t: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Trapezoid integral over the sample axis of ``y (..., T, n)`` -> ``(..., n)``."""
    dt = np.diff(t, axis=-1)[..., :, None]  # (..., T-1, 1)
    return np.sum(0.5 * (y[..., 1:, :] + y[..., :-1, :]) * dt, axis=-2)


def mechanical_energy(
    t: ArrayLike, tau: ArrayLike, qd: ArrayLike, per_joint: bool = False
) -> NDArray[np.float64]:
    """Mechanical energy ``sum_j integral |tau_j qd_j| dt`` (J), trapezoid rule.

    Args:
        t: sample times (s), ``(T,)`` or ``(..., T)``.
        tau: torques (N m), ``(..., T, n)``.
        qd: joint velocities (rad/s), same shape as ``tau``.
        per_joint: return ``(..., n)`` instead of the sum over joints ``(...)``.

    The absolute value counts braking work as spent too (no regeneration).
    """
    tau_a = _joint_array(tau, None, "tau")
    qd_a = _joint_array(qd, tau_a.shape[-1], "qd")
    if qd_a.shape != tau_a.shape:
        raise InputError(f"tau and qd must have the same shape, got {tau_a.shape}, {qd_a.shape}")
    e = _integrate(_times(t, tau_a.shape), np.abs(tau_a * qd_a))
    return e if per_joint else e.sum(axis=-1)


def thermal_proxy(t: ArrayLike, tau: ArrayLike, per_joint: bool = False) -> NDArray[np.float64]:
    """Thermal proxy ``sum_j integral tau_j^2 dt`` (N^2 m^2 s), trapezoid rule.

    Proportional to the copper losses of motors with equal torque constants and winding
    resistances (``R I^2``, ``I = tau / k_t``). ``t`` ``(T,)`` or ``(..., T)``; ``tau``
    ``(..., T, n)``; returns ``(...)`` or ``(..., n)`` with ``per_joint``.
    """
    tau_a = _joint_array(tau, None, "tau")
    e = _integrate(_times(t, tau_a.shape), tau_a * tau_a)
    return e if per_joint else e.sum(axis=-1)


def peak_torque_rate(t: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
    """Largest ``|dtau/dt|`` (N m/s) by finite differences between samples: ``(..., n)``."""
    tau_a = _joint_array(tau, None, "tau")
    tt = _times(t, tau_a.shape)
    rate = np.abs(np.diff(tau_a, axis=-2)) / np.diff(tt, axis=-1)[..., :, None]
    return rate.max(axis=-2)


@dataclass(frozen=True)
class EnergyMetrics:
    """Energy figures of one sampled trajectory of n joints.

    Attributes:
        duration: s.
        mechanical_energy: ``sum_j integral |tau_j qd_j| dt`` (J).
        thermal_proxy: ``sum_j integral tau_j^2 dt`` (N^2 m^2 s).
        mechanical_energy_per_joint: J, ``(n,)``.
        thermal_proxy_per_joint: N^2 m^2 s, ``(n,)``.
        peak_torque: ``max |tau_j|`` (N m), ``(n,)``.
        peak_torque_rate: ``max |dtau_j/dt|`` (N m/s) between samples, ``(n,)``.
        rms_torque: ``sqrt(integral tau_j^2 dt / duration)`` (N m), ``(n,)``.
    """

    duration: float
    mechanical_energy: float
    thermal_proxy: float
    mechanical_energy_per_joint: NDArray[np.float64]
    thermal_proxy_per_joint: NDArray[np.float64]
    peak_torque: NDArray[np.float64]
    peak_torque_rate: NDArray[np.float64]
    rms_torque: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (SI units in the key names)."""
        return {
            "duration_s": self.duration,
            "mechanical_energy_J": self.mechanical_energy,
            "thermal_proxy_N2m2s": self.thermal_proxy,
            "mechanical_energy_per_joint_J": self.mechanical_energy_per_joint.tolist(),
            "thermal_proxy_per_joint_N2m2s": self.thermal_proxy_per_joint.tolist(),
            "peak_torque_Nm": self.peak_torque.tolist(),
            "peak_torque_rate_Nm_s": self.peak_torque_rate.tolist(),
            "rms_torque_Nm": self.rms_torque.tolist(),
        }


def energy_metrics(t: ArrayLike, tau: ArrayLike, qd: ArrayLike) -> EnergyMetrics:
    """Energy figures of one sampled trajectory.

    Args:
        t: sample times (s), ``(T,)``, strictly increasing (include the knots and both ends for
            exact peaks).
        tau: joint torques (N m), ``(T, n)`` (e.g. :func:`joint_torques`).
        qd: joint velocities (rad/s), ``(T, n)``.

    Returns:
        :class:`EnergyMetrics`.
    """
    tau_a = _joint_array(tau, None, "tau")
    if tau_a.ndim != 2:
        raise InputError(f"tau must have shape (T, n) for one trajectory, got {tau_a.shape}")
    tt = _times(t, tau_a.shape)
    e = mechanical_energy(tt, tau_a, qd, per_joint=True)
    th = thermal_proxy(tt, tau_a, per_joint=True)
    duration = float(tt[-1] - tt[0])
    return EnergyMetrics(
        duration=duration,
        mechanical_energy=float(e.sum()),
        thermal_proxy=float(th.sum()),
        mechanical_energy_per_joint=e,
        thermal_proxy_per_joint=th,
        peak_torque=np.abs(tau_a).max(axis=0),
        peak_torque_rate=peak_torque_rate(tt, tau_a),
        rms_torque=np.sqrt(th / duration),
    )


# ------------------------------------------------------------------ time scaling
def _lead_broadcast(k: ArrayLike, ndim: int) -> NDArray[np.float64]:
    """``k (...)`` -> ``k (..., 1, ..., 1)`` so that it broadcasts from the LEFT over values."""
    ka = np.asarray(k, dtype=float)
    if ka.ndim >= ndim:
        raise InputError(f"the scale has {ka.ndim} axes; expected fewer than the values' {ndim}")
    return ka.reshape(ka.shape + (1,) * (ndim - ka.ndim))


def scaled_torque(tau: ArrayLike, g: ArrayLike, k: ArrayLike) -> NDArray[np.float64]:
    """Torque of the uniformly time-scaled motion ``t -> k t``: ``g + (tau - g) / k^2`` (N m).

    Args:
        tau: torques of the original motion (N m), ``(..., n)``.
        g: gravity torques at the same samples (N m), the same shape.
        k: time scale(s) > 0: a scalar, or one per candidate broadcast from the LEFT (a batch
            ``(m,)`` against values ``(m, P, k, n)``).
    """
    tau_a = _joint_array(tau, None, "tau")
    g_a = _joint_array(g, tau_a.shape[-1], "g")
    ka = _lead_broadcast(k, tau_a.ndim)
    if not np.all(np.isfinite(ka) & (ka > 0)):
        raise InputError(f"time scales must be finite and > 0, got {np.asarray(k).ravel()[:5]}")
    return g_a + (tau_a - g_a) / (ka * ka)


def min_time_scale_for_torque(
    tau: ArrayLike, g: ArrayLike, limit: ArrayLike, per_joint: bool = False
) -> NDArray[np.float64]:
    """Smallest time scale ``k >= 0`` with ``|g + (tau - g) / k^2| <= limit`` (closed form).

    With ``d = tau - g`` and ``|g| <= limit``: ``k = sqrt(d / (limit - g))`` for ``d > 0``,
    ``sqrt(-d / (limit + g))`` for ``d < 0``, and 0 for ``d = 0``; then every ``k' >= k``
    satisfies the limit too (``k < 1``: the motion could be sped up). Where gravity alone
    exceeds the limit (``|g| > limit``) no slowing down helps: ``inf``.

    Args:
        tau: torques of the motion (N m), ``(..., n)``.
        g: gravity torques at the same samples (N m), the same shape.
        limit: symmetric torque limits (N m), ``(n,)`` or broadcastable; ``inf`` = unlimited.
        per_joint: return ``(..., n)``; by default the max over joints ``(...)``.

    Returns:
        ``k`` per sample (and joint): take the max over the sample axes for a whole motion.
    """
    tau_a = _joint_array(tau, None, "tau")
    g_a = _joint_array(g, tau_a.shape[-1], "g")
    if g_a.shape != tau_a.shape:
        raise InputError(f"tau and g must have the same shape, got {tau_a.shape}, {g_a.shape}")
    lim = np.asarray(limit, dtype=float)
    if np.isnan(lim).any() or np.any(lim <= 0):
        raise InputError(f"torque limits must be > 0 (N m), got {np.ravel(lim).tolist()}")
    d = tau_a - g_a
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(d > 0, lim - g_a, lim + g_a)  # distance to the limit d pushes towards
        k2 = np.where(d == 0, 0.0, np.abs(d) / room)
        k2 = np.where(room <= 0, np.where(d == 0, 0.0, np.inf), k2)
        k2 = np.where(np.isinf(lim), 0.0, k2)
    k = np.sqrt(k2)
    k = np.where(np.abs(g_a) > lim, np.inf, k)
    return k if per_joint else k.max(axis=-1)
