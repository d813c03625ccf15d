"""Joint limits of a robot (:class:`JointLimits`) and their exact check on polynomial plans.

:class:`JointLimits` holds the per-joint ranges and velocity, acceleration and jerk limits (each
optional) and builds the matching constraint objects (:meth:`JointLimits.constraints`: one
:class:`planner.constraints.Constraint` per limited quantity). :func:`check_feasibility` checks a
batch of timings of the polynomial family exactly: the peaks come from the roots of the next
derivative on every piece (:mod:`planner.trajectory.peaks`), nothing is sampled, and the
violations are the constraints' own (one place for "peak vs limit").

Eq. 9 of the paper writes the position limit as ``|theta| <= S``; it is read as the range check
``lower <= q <= upper`` (what a joint's axis range means).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints.acceleration import AccelerationLimit
from planner.constraints.base import Constraint, ConstraintSet, FeasibilityReport
from planner.constraints.jerk import JerkLimit
from planner.constraints.position import PositionLimit
from planner.constraints.velocity import VelocityLimit
from planner.errors import InputError
from planner.trajectory.peaks import Peaks

__all__ = ["FeasibilityReport", "JointLimits", "Peaks", "check_feasibility"]

_Arr = NDArray[np.float64]


def _as_limit(value, n: int | None, name: str, positive: bool) -> _Arr | None:
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        if n is None:
            a = a.reshape(1)
        else:
            a = np.full(n, float(a))
    if a.ndim != 1:
        raise InputError(f"{name} must be a scalar or a (n,) array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(f"{name} must have {n} entries (one per joint), got {a.shape[0]}")
    if np.any(np.isnan(a)):
        raise InputError(f"{name} must not contain NaN, got {a.tolist()}")
    if positive and np.any(a <= 0):
        bad = a[a <= 0][0]
        raise InputError(f"{name} limits must be > 0 (use inf for no limit), got {bad!r}")
    return a.copy()


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Per-joint limits, each optional (``None`` = not limited).

    Attributes (all ``(n,)`` arrays or ``None``): ``lower``, ``upper`` position range (rad,
    ``-inf`` / ``inf`` allowed per joint), ``velocity`` (rad/s), ``acceleration`` (rad/s^2),
    ``jerk`` (rad/s^3), the latter three > 0 (``inf`` = unlimited joint). ``n`` is the number of
    joints; it is inferred from the arrays when not given. Scalars are broadcast to ``n``.
    """

    lower: _Arr | None = None
    upper: _Arr | None = None
    velocity: _Arr | None = None
    acceleration: _Arr | None = None
    jerk: _Arr | None = None
    n: int | None = field(default=None)

    def __post_init__(self) -> None:
        n = self.n
        if n is not None and (
            isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1
        ):
            raise InputError(f"n (number of joints) must be a positive integer, got {n!r}")
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            v = getattr(self, name)
            if n is None and v is not None and np.ndim(v) == 1:
                n = len(v)
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            a = _as_limit(getattr(self, name), n, name, positive=name not in ("lower", "upper"))
            if a is not None and n is None:
                n = a.shape[0]
            object.__setattr__(self, name, a)
        if n is None:
            raise InputError("JointLimits needs n (number of joints) when every limit is None")
        if int(n) != n or n < 1:
            raise InputError(f"n (number of joints) must be a positive integer, got {n!r}")
        object.__setattr__(self, "n", int(n))
        lo, up = self.lower, self.upper
        if lo is not None and up is not None and np.any(lo > up):
            j = int(np.argmax(lo > up))
            raise InputError(
                f"lower must be <= upper, got lower={lo[j]!r} > upper={up[j]!r} for joint {j}"
            )

    # ---- constructors ---------------------------------------------------------------------
    @classmethod
    def uniform(
        cls,
        n: int,
        velocity: float | None = None,
        acceleration: float | None = None,
        jerk: float | None = None,
        lower: float | None = None,
        upper: float | None = None,
    ) -> JointLimits:
        """The same limits on all ``n`` joints (SI units: rad, rad/s, rad/s^2, rad/s^3)."""
        return cls(
            lower=lower, upper=upper, velocity=velocity, acceleration=acceleration, jerk=jerk, n=n
        )

    @classmethod
    def from_robot(cls, robot) -> JointLimits:
        """Limits of a robot object (duck-typed).

        Uses ``robot.lower``, ``robot.upper`` (rad), ``robot.velocity_limits`` (rad/s),
        ``robot.acceleration_limits``, ``robot.jerk_limits`` (each may be missing or ``None``).
        """
        get = lambda name: getattr(robot, name, None)  # noqa: E731
        n = getattr(robot, "nq", None)
        return cls(
            lower=get("lower"),
            upper=get("upper"),
            velocity=get("velocity_limits"),
            acceleration=get("acceleration_limits"),
            jerk=get("jerk_limits"),
            n=n,
        )

    def subset(self, joints) -> JointLimits:
        """Limits of the selected joints (an index, a list of indices or a boolean mask)."""
        idx = np.atleast_1d(np.arange(self.n)[joints])
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        return JointLimits(
            lower=pick(self.lower),
            upper=pick(self.upper),
            velocity=pick(self.velocity),
            acceleration=pick(self.acceleration),
            jerk=pick(self.jerk),
            n=len(idx),
        )

    @property
    def has_position(self) -> bool:
        """True when any finite position bound is set."""
        return any(a is not None and np.any(np.isfinite(a)) for a in (self.lower, self.upper))

    def constraints(self) -> list[Constraint]:
        """The constraint objects of these limits, in the order their violations are summed:
        velocity, acceleration, jerk, position (the joint ranges, when any bound is finite)."""
        out: list[Constraint] = []
        if self.velocity is not None:
            out.append(VelocityLimit(self.velocity))
        if self.acceleration is not None:
            out.append(AccelerationLimit(self.acceleration))
        if self.jerk is not None:
            out.append(JerkLimit(self.jerk))
        if self.has_position:
            lo = self.lower if self.lower is not None else np.full(self.n, -np.inf)
            up = self.upper if self.upper is not None else np.full(self.n, np.inf)
            out.append(PositionLimit(lo, up))
        return out

    @property
    def limited(self) -> tuple[str, ...]:
        """The quantities that have a limit, in the order ``q``, ``qd``, ``qdd``, ``qddd``."""
        flags = (
            self.has_position,
            self.velocity is not None,
            self.acceleration is not None,
            self.jerk is not None,
        )
        return tuple(w for w, f in zip(("q", "qd", "qdd", "qddd"), flags, strict=True) if f)


def check_feasibility(
    waypoints: ArrayLike,
    durations: ArrayLike,
    limits: JointLimits,
    validate: bool = True,
) -> FeasibilityReport:
    """Check every limit exactly for a batch of timings of the polynomial family.

    Parameters
    ----------
    waypoints: ``(N,)`` or ``(N, n)`` (rad).
    durations: ``(N-1,)``, ``(m, N-1)`` shared by all joints, or ``(m, n, N-1)`` per joint (s).
    limits: :class:`JointLimits` of the ``n`` joints.
    validate: check the inputs (set False on a hot path whose inputs are known to be good).
    """
    from planner.trajectory.piecewise import validate_durations, validate_waypoints

    w = np.asarray(waypoints, dtype=float)
    w = w[:, None] if w.ndim == 1 else w
    n = w.shape[1]
    if limits.n != n:
        raise InputError(f"limits are for {limits.n} joints but waypoints have {n} joints")
    cs = ConstraintSet(limits.constraints())
    d = durations
    if validate:  # once, up front: the batch below computes peaks on demand without checks
        d = validate_durations(durations, w.shape[0] - 1)
        w = validate_waypoints(w)
    return cs.report(_CheckBatch(w, np.asarray(d, dtype=float), cs.pos_bounds))


class _CheckBatch:
    """The batch :func:`check_feasibility` reports on: exact peaks of ``(m, N-1)`` shared or
    ``(m, n, N-1)`` per-joint durations, computed for the quantities asked for (the limited
    ones first; the others only if the report's peaks are read), cached."""

    def __init__(self, waypoints: _Arr, durations: _Arr, pos_bounds: Any) -> None:
        from planner.trajectory.piecewise import compute_peaks

        self._compute = compute_peaks
        self.waypoints, self.durations, self._pos = waypoints, durations, pos_bounds
        self.n = int(waypoints.shape[1])
        self.m = 1 if durations.ndim == 1 else int(durations.shape[0])
        self._peaks: Peaks | None = None
        self._which: frozenset[str] = frozenset()

    def peaks(self, which: frozenset[str], pos_bounds: Any = None) -> Peaks:
        if self._peaks is not None and which <= self._which:
            return self._peaks
        want = frozenset(which) | self._which
        self._peaks = self._compute(
            self.waypoints,
            self.durations,
            which=tuple(sorted(want)),
            validate=False,
            pos_bounds=self._pos,
        )
        self._which = want
        return self._peaks
