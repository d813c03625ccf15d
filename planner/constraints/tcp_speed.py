"""Tool (TCP) speed limit ``|v_tcp(t)| <= limit`` (m/s), for both trajectory families.

``v_tcp`` is the linear velocity of the origin of a frame of the robot (default its tool frame)
in the world axes: ``v = J_lin(q) qd`` (Pinocchio, ``LOCAL_WORLD_ALIGNED``), and its time
derivative the classical acceleration of that point, ``a = J_lin(q) qdd + dJ_lin/dt qd``.

Sampling and refinement: a batch is read through ``batch.piece_samples(k)`` (``k`` samples per
piece, ends included, both families' batches offer it). At every sample ``v`` and ``a`` are
computed (``pinocchio.forwardKinematics(q, qd, qdd)``, ``getFrameVelocity``,
``getFrameClassicalAcceleration``); on each interval between samples the three components of
``v`` are interpolated by cubic Hermite polynomials (values and slopes at both ends) at
``upsample - 1`` interior points, and the speed is the norm there. The peak is the maximum over
samples and interpolated points (the refinement never lowers what the samples show; it is off by
``O(h^4 |v''''|)`` at a smooth maximum, where plain samples miss ``O(h^2 |v''|)``).

Time scaling: under ``t -> k t`` the path is the same and ``v -> v / k`` at every point (the
Hermite points too: slopes scale by ``1/k^2``, intervals by ``k``), so the smallest uniform
slow-down is ``peak / limit`` in closed form (:meth:`TcpSpeedLimit.min_scale`). A timing
problem that minimises the scaled time (:class:`planner.objectives.ScaledTime`) therefore trades
the segment durations against each other: it slows down the segments where the tool is fast,
not the whole motion.

:meth:`TcpSpeedLimit.check` re-checks one trajectory on an independent dense grid
(``trajectory.sample(dt)``, default 1 ms, knots included) with the same Hermite refinement of
every interval, and gives the factor a plan would need.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from planner.constraints.base import Constraint
from planner.errors import InputError

__all__ = [
    "DEFAULT_SAMPLES_PER_PIECE",
    "TcpSpeedCheck",
    "TcpSpeedLimit",
    "tcp_velocity",
]

_Arr = NDArray[np.float64]

#: Samples per piece in a search (ends included).
DEFAULT_SAMPLES_PER_PIECE = 12
#: Hermite refinement: each interval between samples is split in this many parts.
UPSAMPLE = 4
#: Step (s) of the dense re-check of a returned plan.
DENSE_DT = 1e-3
#: Relative tolerance of :attr:`TcpSpeedCheck.feasible` (rounding).
CHECK_TOLERANCE = 1e-9


def tcp_velocity(
    robot: Any, frame_id: int, q: _Arr, qd: _Arr, qdd: _Arr | None = None
) -> tuple[_Arr, _Arr | None]:
    """Linear velocity ``(..., 3)`` m/s of frame ``frame_id``'s origin in the world axes at the
    states ``q``, ``qd`` ``(..., n)`` and, with ``qdd``, its time derivative ``(..., 3)`` m/s^2
    (the classical acceleration of that point)."""
    import pinocchio as pin

    model, data = robot.model, robot.data
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    shape = q.shape[:-1]
    Q = np.ascontiguousarray(q.reshape(-1, q.shape[-1]), dtype=float)
    V = np.ascontiguousarray(qd.reshape(-1, q.shape[-1]), dtype=float)
    v = np.empty((Q.shape[0], 3))
    if qdd is None:
        for i in range(Q.shape[0]):
            pin.forwardKinematics(model, data, Q[i], V[i])
            v[i] = pin.getFrameVelocity(model, data, frame_id, lwa).linear
        return v.reshape(*shape, 3), None
    A = np.ascontiguousarray(qdd.reshape(-1, q.shape[-1]), dtype=float)
    a = np.empty((Q.shape[0], 3))
    for i in range(Q.shape[0]):
        pin.forwardKinematics(model, data, Q[i], V[i], A[i])
        v[i] = pin.getFrameVelocity(model, data, frame_id, lwa).linear
        a[i] = pin.getFrameClassicalAcceleration(model, data, frame_id, lwa).linear
    return v.reshape(*shape, 3), a.reshape(*shape, 3)


def _hermite_speed(v: _Arr, a: _Arr, h: _Arr, upsample: int) -> _Arr:
    """Speeds at ``upsample - 1`` Hermite points of every interval: ``v``, ``a`` ``(..., k, 3)``
    at the samples, ``h`` ``(..., k-1)`` interval lengths (s). Returns ``(..., (k-1)(u-1))``."""
    s = np.arange(1, upsample) / upsample  # (r,)
    ss = s[:, None]
    h00, h10 = 2 * ss**3 - 3 * ss**2 + 1, ss**3 - 2 * ss**2 + ss
    h01, h11 = 3 * ss**2 - 2 * ss**3, ss**3 - ss**2
    hh = h[..., None, None]  # (..., k-1, 1, 1)
    v0, v1 = v[..., :-1, None, :], v[..., 1:, None, :]
    m0, m1 = a[..., :-1, None, :] * hh, a[..., 1:, None, :] * hh
    out = h00 * v0 + h10 * m0 + h01 * v1 + h11 * m1  # (..., k-1, r, 3)
    sp = np.linalg.norm(out, axis=-1)
    return sp.reshape(*sp.shape[:-2], -1)


@dataclass(frozen=True, eq=False)
class TcpSpeedCheck:
    """One trajectory's TCP speed on a dense grid (:meth:`TcpSpeedLimit.check`).

    ``frame``, ``limit`` (m/s), ``dt`` largest step (s), ``samples``, ``peak`` m/s (samples and
    Hermite points), ``time_s`` when, ``ratio`` ``peak / limit``, ``scale_needed`` the smallest
    uniform slow-down within the limit (``ratio``; < 1: the plan could be faster there),
    ``feasible`` (``ratio <= 1`` to 1e-9), ``mean_speed`` m/s (time average of the samples).
    """

    frame: str
    limit: float
    dt: float
    samples: int
    peak: float
    time_s: float
    ratio: float
    scale_needed: float
    feasible: bool
    mean_speed: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (SI units in the key names)."""
        return {
            "frame": self.frame,
            "limit_m_s": self.limit,
            "sample_step_s": self.dt,
            "samples": self.samples,
            "peak_m_s": self.peak,
            "peak_time_s": self.time_s,
            "ratio": self.ratio,
            "mean_m_s": self.mean_speed,
            "feasible": self.feasible,
        }


class TcpSpeedLimit(Constraint):
    """``|v_tcp| <= limit`` along the motion (module docstring).

    Parameters
    ----------
    robot: a :class:`planner.kinematics.robot.Robot` (its ``model``, ``data``,
        ``tool_frame``).
    limit: the largest tool speed (m/s), finite and > 0.
    frame: the frame whose origin is limited (default: ``robot.tool_frame``); InputError
        naming the frames when the model has no such frame.
    samples_per_piece: ``k`` samples per piece (>= 2, ends included).
    upsample: Hermite points per interval + 1 (1: samples only).

    Couples all joints: :attr:`n` is the joint count, :meth:`ratio` and :meth:`excess` repeat
    the one value in every joint's column, :meth:`violation` counts it once.
    """

    kind: ClassVar[str] = "tcp_speed"
    unit: ClassVar[str] = "m/s"
    time_scalable: ClassVar[bool] = True
    needs: ClassVar[frozenset[str]] = frozenset()

    def __init__(
        self,
        robot: Any,
        limit: float,
        frame: str | None = None,
        samples_per_piece: int = DEFAULT_SAMPLES_PER_PIECE,
        upsample: int = UPSAMPLE,
    ) -> None:
        if not hasattr(robot, "model") or not hasattr(robot, "nq"):
            raise InputError(f"robot must be a planner Robot, got {type(robot).__name__}")
        if (
            isinstance(limit, bool)
            or not isinstance(limit, (int, float, np.floating))
            or not math.isfinite(limit)
            or limit <= 0
        ):
            raise InputError(f"TCP speed limit must be a finite number > 0 m/s, got {limit!r}")
        for label, v, lo in (
            ("samples_per_piece", samples_per_piece, 2),
            ("upsample", upsample, 1),
        ):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise InputError(f"{label} must be an integer >= {lo}, got {v!r}")
        name = str(frame if frame is not None else getattr(robot, "tool_frame", ""))
        if not robot.model.existFrame(name):
            frames = ", ".join(f.name for f in robot.model.frames)
            raise InputError(
                f"TCP frame {name!r} is not a frame of robot {getattr(robot, 'name', '?')!r}; "
                f"frames: {frames}"
            )
        self.robot = robot
        self.limit = float(limit)
        self.frame = name
        self.frame_id = int(robot.model.getFrameId(name))
        self.samples_per_piece = int(samples_per_piece)
        self.upsample = int(upsample)
        self._cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @property
    def n(self) -> int:
        return int(self.robot.nq)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_cache", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._cache = weakref.WeakKeyDictionary()

    # ---- evaluation ---------------------------------------------------------------------------
    def piece_speeds(self, batch: Any) -> _Arr:
        """``(m, P, S)`` m/s: the TCP speed at the ``k`` samples of every piece, then at the
        Hermite points (cached per batch)."""
        try:
            hit = self._cache.get(batch)
        except TypeError:
            hit = None
        if hit is not None:
            return hit
        ps = batch.piece_samples(self.samples_per_piece)
        v, a = tcp_velocity(self.robot, self.frame_id, ps.q, ps.qd, ps.qdd)  # (m, P, k, 3)
        speed = np.linalg.norm(v, axis=-1)
        if self.upsample > 1:
            speed = np.concatenate(
                [speed, _hermite_speed(v, a, np.diff(ps.t, axis=2), self.upsample)], axis=2
            )
        try:
            self._cache[batch] = speed
        except TypeError:
            pass
        return speed

    def peak(self, batch: Any) -> _Arr:
        """``(m,)`` largest TCP speed (m/s)."""
        return self.piece_speeds(batch).reshape(batch.m, -1).max(axis=1)

    def ratio(self, batch: Any) -> _Arr:
        r = self.peak(batch) / self.limit
        return np.repeat(r[:, None], self.n, axis=1)

    def excess(self, batch: Any) -> _Arr:
        e = np.maximum(self.peak(batch) - self.limit, 0.0)
        return np.repeat(e[:, None], self.n, axis=1)

    def violation(self, batch: Any) -> _Arr:
        return np.maximum(self.peak(batch) / self.limit - 1.0, 0.0)

    def min_scale(self, batch: Any) -> _Arr:
        """``(m,)`` ``peak / limit``: the speed scales by ``1/k`` under ``t -> k t``."""
        return self.peak(batch) / self.limit

    def slacks(self, batch: Any) -> _Arr:
        """``(m, P)`` per piece ``1 - peak / limit``."""
        return 1.0 - self.piece_speeds(batch).max(axis=2) / self.limit

    def binding_labels(self, batch: Any, row: int, tol: float = 1e-6) -> list[tuple[float, str]]:
        r = float(self.peak(batch)[row] / self.limit)
        if r < 1.0 - tol:
            return []
        return [(r, f"TCP speed of {self.frame} ({r:.4f} x limit)")]

    def describe(self) -> str:
        return (
            f"TCP speed of {self.frame} <= {self.limit:.4g} m/s ({self.samples_per_piece} "
            f"samples per piece + Hermite x{self.upsample})"
        )

    def subset(self, joints: Sequence[int] | NDArray[np.int_]) -> Constraint:
        raise InputError(
            "a TCP speed limit couples all joints (the tool's speed depends on every joint): it "
            "has no per-joint subset"
        )

    # ---- one trajectory -----------------------------------------------------------------------
    def check(self, trajectory: Any, dt: float = DENSE_DT) -> TcpSpeedCheck:
        """``trajectory``'s TCP speed on its own dense grid ``trajectory.sample(dt)`` (knots
        included), every interval Hermite-refined as in the search."""
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite step > 0 s, got {dt!r}")
        t, q, qd, qdd, _ = trajectory.sample(dt)
        v, a = tcp_velocity(self.robot, self.frame_id, q, qd, qdd)
        speed = np.linalg.norm(v, axis=-1)
        h = np.diff(t)
        keep = h > 0
        i = int(np.argmax(speed))
        peak, t_peak = float(speed[i]), float(t[i])
        if self.upsample > 1 and keep.any():
            idx = np.flatnonzero(keep)
            ref = _hermite_speed(
                np.stack([v[idx], v[idx + 1]], axis=1), np.stack([a[idx], a[idx + 1]], axis=1),
                h[idx][:, None], self.upsample,
            )  # (r, u-1)  # fmt: skip
            j = np.unravel_index(int(np.argmax(ref)), ref.shape)
            if ref[j] > peak:
                peak = float(ref[j])
                t_peak = float(t[idx[j[0]]] + h[idx[j[0]]] * (j[1] + 1) / self.upsample)
        mean = float(np.trapezoid(speed, t) / t[-1]) if t[-1] > 0 else 0.0
        ratio = peak / self.limit
        return TcpSpeedCheck(
            frame=self.frame, limit=self.limit, dt=float(h.max()) if h.size else 0.0,
            samples=int(t.size), peak=peak, time_s=t_peak, ratio=ratio, scale_needed=ratio,
            feasible=bool(ratio <= 1.0 + CHECK_TOLERANCE), mean_speed=mean,
        )  # fmt: skip
