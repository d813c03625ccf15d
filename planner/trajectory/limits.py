"""Joint limits and exact limit checks of 3-5-3 trajectories (paper Eq. 9).

Peaks are exact: on every piece the extreme values of ``q``, ``qd``, ``qdd`` and ``qddd`` are
taken over the piece's end points and the real roots (inside the piece) of the next derivative,
found in closed form and vectorised over a batch of duration triples and over joints; nothing is
sampled.

* The cubics are simple: ``q1 = x0 + d1 (tau/t1)^3`` is monotone, ``|qd|`` and ``|qdd|`` peak at
  the inner knot (``3|d1|/t1``, ``6|d1|/t1^2``) and the jerk is constant ``6|d1|/t1^3``; the
  last cubic is the mirror image.
* The quintic (normalised time ``s in [0, 1]``): ``|qddd|`` peaks at the vertex of a quadratic,
  ``|qdd|`` at the roots of the quadratic ``qddd`` (stable quadratic formula), ``|qd|`` at the
  roots of the cubic ``qdd`` (Cardano / trigonometric closed form, three Newton polishing steps,
  plus the roots of ``qddd`` as extra candidates so that close root pairs cannot be lost), and
  ``q`` at the roots of the quartic ``qd``: a Bernstein-hull bound first, and only for the
  candidates whose hull leaves the position range, the companion-matrix roots polished by
  Newton steps. Closed-form cubics were measured ~20x faster than ``numpy.linalg.eigvals`` on a
  batch of 3 x 3 companion matrices (see ``scripts/bench_trajectory.py``).

The peak kernels themselves (the root helpers, the tuned 3-5-3 kernel and the general kernel of
any polynomial pieces) live in :mod:`planner.trajectory.peaks`; :class:`Peaks` is re-exported.

Eq. 9 writes the position limit as ``|theta| <= S``; here it is read as the range check
``lower <= q <= upper`` (what a joint's axis range means); the peaks ``q_min``, ``q_max`` are
exact.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

# the root helpers and the 3-5-3 peak kernel live in peaks.py; re-exported here for the
# modules that import them from limits (timing.py, scripts/bench_trajectory.py)
from planner.trajectory.peaks import (
    _KB,  # noqa: F401
    Peaks,
    _cubic_candidates,  # noqa: F401
    _quadratic_candidates,  # noqa: F401
    _quintic_range,  # noqa: F401
)
from planner.trajectory.peaks import _peaks_353_block as _peaks  # noqa: F401
from planner.trajectory.peaks import peaks_353 as _peaks_batched
from planner.trajectory.poly353 import validate_durations, validate_waypoints

__all__ = [
    "JointLimits",
    "Peaks",
    "FeasibilityReport",
    "compute_peaks",
    "check_feasibility",
]

_Arr = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# Limits
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Peaks
# --------------------------------------------------------------------------------------------


def _prepare(waypoints: ArrayLike, durations: ArrayLike, validate: bool):
    """Waypoints -> ``(n, 4)``; durations -> ``(m, 1, 3)`` (shared) or ``(m, n, 3)``."""
    if validate:
        w = validate_waypoints(waypoints)
        t = validate_durations(durations)
    else:
        w = np.asarray(waypoints, dtype=float)
        t = np.asarray(durations, dtype=float)
    x = w[:, None] if w.ndim == 1 else w
    x = x.T  # (n, 4)
    n = x.shape[0]
    if t.ndim == 1:
        t = t[None, None, :]
    elif t.ndim == 2:
        t = t[:, None, :]
    elif t.ndim == 3:
        if t.shape[1] not in (1, n):
            raise InputError(
                f"per-joint durations must have shape (m, {n}, 3), got shape {t.shape}"
            )
    else:
        raise InputError(f"durations must have shape (3,), (m, 3) or (m, n, 3), got {t.shape}")
    return x, t


def compute_peaks(
    waypoints: ArrayLike,
    durations: ArrayLike,
    which: tuple[str, ...] = ("q", "qd", "qdd", "qddd"),
    per_piece: bool = False,
    validate: bool = True,
) -> Peaks:
    """Exact peaks for a batch of duration triples.

    Parameters
    ----------
    waypoints:
        ``(4,)`` or ``(4, n)`` (rad).
    durations:
        ``(3,)``, ``(m, 3)`` (one triple per candidate, shared by all joints) or ``(m, n, 3)``
        (s).
    which:
        subset of ``("q", "qd", "qdd", "qddd")`` to compute (others come back None).
    per_piece:
        return ``(m, n, 3)`` arrays, one value per piece, instead of ``(m, n)``.
    validate:
        check the inputs (set False on a hot path whose inputs are known to be good).
    """
    x, t = _prepare(waypoints, durations, validate)
    return _peaks_batched(x, t, set(which), per_piece)


# --------------------------------------------------------------------------------------------
# Feasibility
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FeasibilityReport:
    """Result of :func:`check_feasibility` for ``m`` candidates and ``n`` joints.

    Attributes
    ----------
    feasible: ``(m,)`` bool, every limit of every joint satisfied.
    excess_position: ``(m, n)`` rad outside ``[lower, upper]`` (0 when inside or no limit).
    excess_velocity, excess_acceleration, excess_jerk: ``(m, n)`` peak minus limit in rad/s,
        rad/s^2, rad/s^3 (0 when within the limit or no limit).
    violation: ``(m,)`` sum over joints and limits of the RELATIVE excess (excess / limit;
        position excess / (upper - lower), or / 1 rad when the range is open); 0 iff feasible.
    peaks: the exact :class:`Peaks` (``(m, n)``) of the limited quantities. For speed,
        ``q_min`` / ``q_max`` of a quintic whose Bernstein hull already lies inside the range
        are that hull (a bound); wherever the range check could fail they are exact, so
        ``excess_position`` is always exact.
    """

    feasible: NDArray[np.bool_]
    excess_position: _Arr
    excess_velocity: _Arr
    excess_acceleration: _Arr
    excess_jerk: _Arr
    violation: _Arr
    peaks: Peaks


def check_feasibility(
    waypoints: ArrayLike,
    durations: ArrayLike,
    limits: JointLimits,
    validate: bool = True,
) -> FeasibilityReport:
    """Check every limit exactly for a batch of duration triples.

    Parameters
    ----------
    waypoints: ``(4,)`` or ``(4, n)`` (rad).
    durations: ``(m, 3)`` triples shared by all joints, ``(m, n, 3)`` per joint, or ``(3,)``
        (s).
    limits: :class:`JointLimits` of the ``n`` joints.
    validate: check the inputs (the timing problems pass False on their hot path).
    """
    x, t = _prepare(waypoints, durations, validate)
    n = x.shape[0]
    if limits.n != n:
        raise InputError(f"limits are for {limits.n} joints but waypoints have {n} joints")
    which = list(limits.limited)
    lo = limits.lower if limits.lower is not None else np.full(n, -np.inf)
    up = limits.upper if limits.upper is not None else np.full(n, np.inf)
    pk = _peaks_batched(x, t, set(which), False, (lo, up))
    m = t.shape[0]
    zeros = np.zeros((m, n))
    viol = np.zeros(m)

    def exceed(peak, lim):
        ex = np.maximum(peak - lim, 0.0)
        with np.errstate(invalid="ignore"):
            rel = np.where(np.isfinite(lim), ex / lim, 0.0)
        return ex, rel.sum(axis=1)

    ev = ea = ej = ep = zeros
    if pk.qd is not None:
        ev, r = exceed(pk.qd, limits.velocity)
        viol = viol + r
    if pk.qdd is not None:
        ea, r = exceed(pk.qdd, limits.acceleration)
        viol = viol + r
    if pk.qddd is not None:
        ej, r = exceed(pk.qddd, limits.jerk)
        viol = viol + r
    if pk.q_min is not None:
        ep = np.maximum(np.maximum(lo - pk.q_min, pk.q_max - up), 0.0)
        span = up - lo
        span = np.where(np.isfinite(span) & (span > 0), span, 1.0)
        viol = viol + (ep / span).sum(axis=1)
    viol = np.where(np.isnan(viol), np.inf, viol)
    return FeasibilityReport(
        feasible=viol <= 0.0,
        excess_position=ep,
        excess_velocity=ev,
        excess_acceleration=ea,
        excess_jerk=ej,
        violation=viol,
        peaks=pk,
    )
