"""Joint torque limit ``|tau_j(t)| <= limit_j`` (N m), for both trajectory families.

The torque of a sampled state is inverse dynamics, ``tau = RNEA(q, qd, qdd)`` (Pinocchio, the
same model as :meth:`planner.kinematics.robot.Robot.inverse_dynamics`; no friction), and
``g(q)`` is its gravity part. The constraint asks, at every instant, for

    |tau_j(t)| <= limit_j   and   |g_j(q(t))| <= limit_j      (the robot can HOLD every point)

The second condition makes the feasible set closed under slowing down: under a uniform time
scaling ``t -> k t`` the torque is ``tau_k = g + (tau - g) / k^2`` (inertial and Coriolis terms
are quadratic in the velocities), a convex combination of ``tau`` and ``g`` for ``k >= 1``. The
smallest factor per sample is therefore closed form (:func:`planner.kinematics.dynamics.
min_time_scale_for_torque`), and it is ``inf`` where gravity alone exceeds the limit: no
slowing down helps there, and a robot stopped there (an emergency stop) could not hold itself.

Sampling and what it can miss
-----------------------------
A batch is read through ``batch.piece_samples(k)`` (``k = samples_per_piece``, default
:data:`DEFAULT_SAMPLES_PER_PIECE`, equally spaced in each piece's local time, ends included).
At every sample the torque, gravity and their time derivatives are computed (two batched RNEA
calls and two gravity calls: :func:`planner.kinematics.dynamics.torque_rates`). On each
interval between two samples ``tau`` and ``g`` are then interpolated by cubic Hermite
polynomials (values and slopes at both ends) at ``upsample - 1`` interior points (default
:data:`UPSAMPLE` = 4). The peak (and the closed-form factor) is the maximum over the samples and
the interpolated points, so the refinement never lowers what the samples show. Between samples
``h`` apart, plain sampling can miss up to ``h^2/8 max|tau''|`` at a smooth maximum; the Hermite
points are off by at most ``h^4/384 max|tau''''|``. The torque of a plan is only ``C^0`` at
knots (the jerk jumps there), so the worst misses sit just after knots; docs/dynamics.md
measures them against a dense sampling.

The returned plan is re-checked by :meth:`TorqueLimit.check` on an INDEPENDENT dense sampling
(``trajectory.sample(dt)``, default 1 ms, knots included, RNEA per sample): it reports the peak,
the closed-form factor the plan would need, and the bound ``h^2/8 |tau''|`` of what that dense
sampling can miss around each sample (``tau''`` from second differences of the samples).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints.base import Constraint, _fmt, as_joint_array
from planner.errors import InfeasibleError, InputError
from planner.kinematics.dynamics import min_time_scale_for_torque, torque_rates

__all__ = [
    "DEFAULT_SAMPLES_PER_PIECE",
    "DENSE_DT",
    "UPSAMPLE",
    "TorqueCheck",
    "TorqueEvaluation",
    "TorqueLimit",
]

_Arr = NDArray[np.float64]

#: Samples per piece of the torque constraint in a search (ends included).
DEFAULT_SAMPLES_PER_PIECE = 16
#: Hermite refinement: each interval between samples is split in this many parts.
UPSAMPLE = 4
#: Step (s) of the independent dense re-check of a returned plan.
DENSE_DT = 1e-3
#: Relative tolerance of :attr:`TorqueCheck.feasible` (rounding).
CHECK_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class TorqueEvaluation:
    """Torques of a batch at the samples and the Hermite points, per piece.

    ``tau``, ``g``: ``(m, P, S, n)`` (N m), ``S = k + (k - 1)(upsample - 1)`` points per piece
    (the ``k`` samples first, then the interpolated points).
    """

    tau: _Arr
    g: _Arr

    def piece_peak(self) -> _Arr:
        """``(m, P, n)`` max of ``|tau|`` and ``|g|`` per piece (N m)."""
        return np.maximum(np.abs(self.tau).max(axis=2), np.abs(self.g).max(axis=2))

    def peak(self) -> _Arr:
        """``(m, n)`` max of ``|tau|`` and ``|g|`` over the motion (N m)."""
        return self.piece_peak().max(axis=1)


@dataclass(frozen=True, eq=False)
class TorqueCheck:
    """A trajectory's torques checked on a dense sampling (:meth:`TorqueLimit.check`).

    Attributes
    ----------
    dt: largest sample step (s). samples: number of samples (knots included).
    limit: ``(n,)`` N m. peak: ``(n,)`` max ``|tau|`` (N m). gravity_peak: ``(n,)`` max
        ``|g(q)|`` (N m). ratio: ``(n,)`` max(peak, gravity_peak) / limit.
    max_ratio: the largest ratio; joint: its 1-based joint; time_s: when.
    miss_bound: ``(n,)`` N m, the largest ``h^2/8 |tau''|`` over the sample intervals: what
        the sampling can miss at a smooth maximum (``tau''`` from second differences of the
        samples, of ``g`` too, near each interval; across a knot, where ``tau'`` jumps, that
        overestimates ``tau''``: conservative there).
    bounded_max_ratio: max over joints and samples of ``(|tau| + the sample's local miss) /
        limit``.
    scale_needed: smallest uniform slow-down factor with every sample within the limits
        (closed form; ``< 1``: the plan could be faster; ``inf``: gravity exceeds a limit).
    certified_scale: the same with every limit lowered, sample by sample, by the local miss:
        slowed by it, even what the sampling can miss stays within the limits (an upper
        estimate: the miss shrinks as the motion slows down).
    feasible: ``max_ratio <= 1`` (every sample within the limits, to 1e-9).
    certified: ``bounded_max_ratio <= 1`` (also what the sampling can miss).
    """

    dt: float
    samples: int
    limit: _Arr
    peak: _Arr
    gravity_peak: _Arr
    ratio: _Arr
    max_ratio: float
    joint: int
    time_s: float
    miss_bound: _Arr
    bounded_max_ratio: float
    scale_needed: float
    certified_scale: float
    feasible: bool
    certified: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (SI units in the key names)."""

        def fin(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "sample_step_s": self.dt,
            "samples": self.samples,
            "torque_limits_Nm": self.limit.tolist(),
            "peak_torque_Nm": self.peak.tolist(),
            "peak_gravity_torque_Nm": self.gravity_peak.tolist(),
            "ratio": self.ratio.tolist(),
            "max_ratio": self.max_ratio,
            "binding_joint": self.joint,
            "binding_time_s": self.time_s,
            "miss_bound_Nm": self.miss_bound.tolist(),
            "bounded_max_ratio": self.bounded_max_ratio,
            "scale_needed": fin(self.scale_needed),
            "certified_scale": fin(self.certified_scale),
            "feasible": self.feasible,
            "certified": self.certified,
        }


def _hermite(y: _Arr, dy: _Arr, h: _Arr, s: _Arr) -> _Arr:
    """Cubic Hermite values on every interval at fractions ``s`` ``(r,)``.

    ``y``, ``dy``: ``(m, P, k, n)`` values and time derivatives at the samples; ``h``:
    ``(m, P, k-1)`` interval lengths (s). Returns ``(m, P, (k-1) r, n)``.
    """
    ss = s[None, None, None, :, None]
    hh = h[:, :, :, None, None]
    y0, y1 = y[:, :, :-1, None, :], y[:, :, 1:, None, :]
    m0, m1 = dy[:, :, :-1, None, :] * hh, dy[:, :, 1:, None, :] * hh
    s2, s3 = ss * ss, ss * ss * ss
    out = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + ss) * m0 + (3 * s2 - 2 * s3) * y1
    out = out + (s3 - s2) * m1
    m, P, K, r, n = out.shape
    return out.reshape(m, P, K * r, n)


def _local_miss(t: _Arr, tau: _Arr, g: _Arr) -> _Arr:
    """``(T, n)`` N m: per sample, ``h^2/8 |y''|`` of its two intervals (``h`` the interval,
    ``|y''|`` the larger second divided difference of ``tau`` and ``g`` at the interval's end
    samples): a smooth maximum between two samples exceeds the larger of them by at most that."""
    T, n = tau.shape
    out = np.zeros((T, n))
    if T < 3:
        return out
    h = np.diff(t)
    ok = (h[:-1] > 0) & (h[1:] > 0)
    hp = np.where(h > 0, h, 1.0)[:, None]
    c = np.zeros((T, n))
    for y in (tau, g):
        d1 = np.diff(y, axis=0) / hp
        d2 = 2.0 * (d1[1:] - d1[:-1]) / np.where(ok, h[:-1] + h[1:], 1.0)[:, None]
        c[1:-1] = np.maximum(c[1:-1], np.where(ok[:, None], np.abs(d2), 0.0))
    c[0], c[-1] = c[1], c[-2]
    m = (h * h / 8.0)[:, None] * np.maximum(c[:-1], c[1:])  # per interval
    out[:-1] = m
    out[1:] = np.maximum(out[1:], m)
    return out


class TorqueLimit(Constraint):
    """``|tau_j| <= limit_j`` and ``|g_j(q)| <= limit_j`` along the motion (module docstring).

    Parameters
    ----------
    robot: a :class:`planner.kinematics.robot.Robot` with inertias (its model gives the
        torques; load it with a payload for a loaded robot).
    limit: symmetric torque limits (N m, N for prismatic joints), scalar or ``(n,)``, > 0;
        ``inf`` for an unlimited joint.
    samples_per_piece: ``k`` samples per piece (>= 2, ends included).
    upsample: Hermite points per interval + 1 (1: samples only).
    source: where the limits come from, for reports (e.g. ``"the task file"``).

    Time-scalable: :meth:`min_scale` is the closed form of the module docstring.
    """

    kind: ClassVar[str] = "torque"
    unit: ClassVar[str] = "N m"
    time_scalable: ClassVar[bool] = True
    needs: ClassVar[frozenset[str]] = frozenset()

    def __init__(
        self,
        robot: Any,
        limit: ArrayLike,
        samples_per_piece: int = DEFAULT_SAMPLES_PER_PIECE,
        upsample: int = UPSAMPLE,
        source: str = "",
    ) -> None:
        if not hasattr(robot, "require_inertias"):
            raise InputError(f"robot must be a planner Robot, got {type(robot).__name__}")
        robot.require_inertias("a torque limit")
        for label, v, lo in (
            ("samples_per_piece", samples_per_piece, 2),
            ("upsample", upsample, 1),
        ):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise InputError(f"{label} must be an integer >= {lo}, got {v!r}")
        self.robot = robot
        self.limit = as_joint_array(limit, int(robot.nq), "torque", positive=True)
        self.samples_per_piece = int(samples_per_piece)
        self.upsample = int(upsample)
        self.source = str(source)
        self._cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @property
    def n(self) -> int:
        return int(self.limit.shape[0])

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_cache", None)  # per-batch results: not picklable, not worth sending
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._cache = weakref.WeakKeyDictionary()

    def with_samples(self, samples_per_piece: int) -> TorqueLimit:
        """The same limit evaluated with another number of samples per piece."""
        return TorqueLimit(self.robot, self.limit, samples_per_piece, self.upsample, self.source)

    # ---- evaluation ---------------------------------------------------------------------------
    def evaluate(self, batch: Any) -> TorqueEvaluation:
        """Torques of ``batch`` at the samples and the Hermite points (cached per batch)."""
        try:
            hit = self._cache.get(batch)
        except TypeError:  # a batch that cannot be weakly referenced
            hit = None
        if hit is not None:
            return hit
        ps = batch.piece_samples(self.samples_per_piece)
        tau, g, dtau, dg = torque_rates(self.robot, ps.q, ps.qd, ps.qdd, ps.qddd)
        if self.upsample > 1:
            s = np.arange(1, self.upsample) / self.upsample
            h = np.diff(ps.t, axis=2)
            tau = np.concatenate([tau, _hermite(tau, dtau, h, s)], axis=2)
            g = np.concatenate([g, _hermite(g, dg, h, s)], axis=2)
        ev = TorqueEvaluation(tau=tau, g=g)
        try:
            self._cache[batch] = ev
        except TypeError:
            pass
        return ev

    def ratio(self, batch: Any) -> _Arr:
        """``(m, n)`` max(|tau|, |g|) / limit."""
        return self.evaluate(batch).peak() / self.limit

    def excess(self, batch: Any) -> _Arr:
        """``(m, n)`` N m above the limit (0 inside)."""
        return np.maximum(self.evaluate(batch).peak() - self.limit, 0.0)

    def violation(self, batch: Any) -> _Arr:
        """``(m,)`` summed relative excess over the joints."""
        ex = np.maximum(self.evaluate(batch).peak() - self.limit, 0.0) / self.limit
        return ex.sum(axis=1)

    def min_scale(self, batch: Any) -> _Arr:
        """``(m,)`` smallest uniform slow-down factor within the limits (closed form per point;
        ``inf`` where gravity alone exceeds a limit)."""
        ev = self.evaluate(batch)
        m = ev.tau.shape[0]
        k = min_time_scale_for_torque(ev.tau, ev.g, self.limit)  # (m, P, S)
        return k.reshape(m, -1).max(axis=1)

    def slacks(self, batch: Any) -> _Arr:
        """``(m, P n)`` per piece and joint ``1 - max(|tau|, |g|) / limit``."""
        pk = self.evaluate(batch).piece_peak()  # (m, P, n)
        sl = 1.0 - pk / self.limit
        sl = np.where(np.isfinite(self.limit), sl, 1.0)
        return sl.reshape(sl.shape[0], -1)

    def describe(self) -> str:
        return (
            f"torque <= {_fmt(self.limit, self.unit)} ({self.samples_per_piece} samples per "
            f"piece + Hermite x{self.upsample})"
        )

    def subset(self, joints: Sequence[int] | NDArray[np.int_]) -> Constraint:
        raise InputError(
            "a torque limit couples all joints (the torque of one joint depends on the motion of "
            "every joint): it has no per-joint subset"
        )

    # ---- checks of one trajectory -------------------------------------------------------------
    def check_waypoints(self, waypoints: ArrayLike) -> None:
        """Raise :class:`InfeasibleError` when gravity alone exceeds a limit at a waypoint.

        The robot is at rest at the first and last waypoint, and the constraint asks every
        point of the path to be holdable at rest (module docstring), so no timing helps; the
        message names the joint, the waypoint and the torque needed.
        """
        W = np.atleast_2d(np.asarray(waypoints, dtype=float))
        if W.ndim != 2 or W.shape[1] != self.n:
            raise InputError(f"waypoints must have shape (N, {self.n}), got {W.shape}")
        g = np.abs(np.asarray(self.robot.gravity(W), dtype=float)).reshape(W.shape)
        over = g / self.limit
        if np.any(over > 1.0):
            i, j = np.unravel_index(int(np.argmax(over)), over.shape)
            raise InfeasibleError(
                f"torque limit of joint {j + 1} ({self.limit[j]:.6g} N m) is below the gravity "
                f"torque {g[i, j]:.6g} N m it needs to hold waypoint {i + 1} at rest: no timing "
                f"can satisfy it (every point of the path must be holdable; raise the limit of "
                f"joint {j + 1} above {g[i, j]:.6g} N m or move waypoint {i + 1})",
                min_violation=float(over[i, j] - 1.0),
                binding=[f"joint {j + 1} torque (gravity {over[i, j]:.4f} x limit at waypoint "
                         f"{i + 1})"],
            )  # fmt: skip

    def check(self, trajectory: Any, dt: float = DENSE_DT) -> TorqueCheck:
        """Check ``trajectory`` densely, independently of the search's sampling.

        ``trajectory.sample(dt)`` (knots included), RNEA per sample
        (:meth:`Robot.inverse_dynamics`, ``pinocchio.rnea``), gravity per sample; see
        :class:`TorqueCheck` for what is returned.
        """
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite step > 0 s, got {dt!r}")
        from planner.trajectory.samples import capped_step

        t, q, qd, qdd, _ = trajectory.sample(capped_step(float(trajectory.duration), dt))
        tau = np.asarray(self.robot.inverse_dynamics(q, qd, qdd), dtype=float)
        g = np.asarray(self.robot.gravity(q), dtype=float)
        peak = np.abs(tau).max(axis=0)
        gpeak = np.abs(g).max(axis=0)
        ratio = np.maximum(peak, gpeak) / self.limit
        j = int(np.argmax(ratio))
        i = int(np.argmax(np.maximum(np.abs(tau[:, j]), np.abs(g[:, j]))))
        h = np.diff(t)
        h_max = float(h.max()) if h.size else 0.0
        level = np.maximum(np.abs(tau), np.abs(g))  # (T, n)
        miss_s = _local_miss(t, tau, g)  # (T, n) what each sample's neighbourhood can hide
        miss = miss_s.max(axis=0)
        fin = np.isfinite(self.limit)
        with np.errstate(invalid="ignore"):
            bounded = float(np.max(np.where(fin, (level + miss_s).max(axis=0) / self.limit, 0.0)))
        k = float(np.max(min_time_scale_for_torque(tau, g, self.limit)))
        lowered = self.limit[None, :] - miss_s
        kc = (
            float(np.max(min_time_scale_for_torque(tau, g, lowered)))
            if np.all(lowered > 0)
            else math.inf
        )
        return TorqueCheck(
            dt=h_max,
            samples=int(t.size),
            limit=self.limit.copy(),
            peak=peak,
            gravity_peak=gpeak,
            ratio=ratio,
            max_ratio=float(ratio[j]),
            joint=j + 1,
            time_s=float(t[i]),
            miss_bound=miss,
            bounded_max_ratio=bounded,
            scale_needed=k,
            certified_scale=kc,
            feasible=bool(ratio[j] <= 1.0 + CHECK_TOLERANCE),
            certified=bool(bounded <= 1.0 + CHECK_TOLERANCE),
        )
