"""The jerk-limited via-point family: ruckig segments between waypoint states.

A trajectory of ``n`` joints through ``N >= 2`` waypoints ``W`` (``(N, n)``, rad) is a chain of
``N - 1`` segments. Segment ``k`` is ruckig's time-optimal third-order (jerk-limited) motion
from the state ``(W[k], V[k], A[k])`` to ``(W[k + 1], V[k + 1], A[k + 1])`` with all joints
synchronised (ruckig's default ``Synchronization.Time``: every joint starts and ends the segment
together). The knot states ``V``, ``A`` (``(N, n)``) are rest (zero) at both ends; the inner
ones, ``(N - 2, n)``, are the family's free parameters (searched by
:mod:`planner.timing.knot_states`). ruckig's community version has no intermediate waypoints,
so via points are state-to-state calls chained here.

Every segment is made of constant-jerk phases; per joint ruckig reports them (``Profile``:
phase durations ``t``, jerks ``j`` and the position / velocity / acceleration ``p``, ``v``,
``a`` at the phase starts, plus an optional two-phase ``brake`` pre-profile and ``accel``
post-profile). This module keeps those phases as a table, so that evaluation is exact (a cubic
per phase) and the peaks are exact closed forms: acceleration extrema at phase ends, velocity
extrema at phase ends or where the acceleration crosses zero, position extrema at phase ends or
at the real roots of the velocity quadratic.

Knot state feasibility. A state ``(v, a)`` of one joint can be passed through within the
limits ``(vmax, amax, jmax)`` iff ``|a| <= amax`` and ``|v| + a^2 / (2 jmax) <= vmax``: leaving
it with acceleration ``a`` the velocity keeps moving by at least ``a^2 / (2 jmax)`` before the
acceleration can reach zero, and arriving at it the velocity was at least that far on the
other side. ruckig signals a violated start state with a brake pre-profile (during which a
limit is exceeded) and refuses a violated target state. :func:`knot_violation` is that test,
graded (relative excess), vectorised.

Units: rad, rad/s, rad/s^2, rad/s^3, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ruckig import InputParameter, Result, Ruckig, RuckigError
from ruckig import Trajectory as _RuckigTrajectory

from planner.errors import InputError
from planner.trajectory.peaks import Peaks
from planner.trajectory.samples import MAX_SAMPLES, PieceSamples, Samples, sample_times

__all__ = [
    "JerkLimitedTrajectory",
    "JerkLimitedBatch",
    "SegmentChain",
    "Samples",
    "SegmentRefused",
    "knot_violation",
    "phase_extrema",
    "profile_position_range",
    "validate_jerk_limits",
    "LIMITS_MESSAGE",
    "KNOT_TOLERANCE",
    "MAX_SAMPLES",
]

_Arr = NDArray[np.float64]

#: Relative tolerance of the knot-state check for states given by hand (rounding of a state
#: exactly on the boundary ``|v| + a^2/(2 jmax) = vmax``; ruckig itself uses ~2e-14 absolute).
KNOT_TOLERANCE = 1e-12
#: Phases per joint and segment in the phase table: 2 brake, 7 main, 2 accel (post) phases.
PHASES_PER_SEGMENT = 11

LIMITS_MESSAGE = (
    "the jerk-limited planner needs acceleration and jerk limits per joint; give [limits] "
    "acceleration_* and jerk_* (finite, > 0) in the task file, or JointLimits(acceleration=..., "
    "jerk=...)"
)

#: Meaning of ruckig's result codes (the Python binding turns unknown ones into ValueError).
_RESULT_CODES = {
    -1: "Error: ruckig found no trajectory",
    -100: "ErrorInvalidInput: the input is invalid",
    -101: (
        "ErrorTrajectoryDuration: the synchronised duration exceeds ruckig's numerical limits "
        "(a joint needs a very long motion, e.g. a large knot velocity under a tiny "
        "acceleration limit)"
    ),
    -102: "ErrorPositionalLimits: a position limit would be exceeded",
    -104: "ErrorZeroLimits: a limit is zero",
    -110: "ErrorExecutionTimeCalculation: no time-optimal profile was found",
    -111: "ErrorSynchronizationCalculation: the joints could not be synchronised",
}


class SegmentRefused(Exception):
    """ruckig refused one segment (internal signal; the public API raises InputError)."""

    def __init__(self, segment: int, reason: str) -> None:
        super().__init__(f"segment {segment}: {reason}")
        self.segment = segment
        self.reason = reason


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def validate_jerk_limits(
    velocity: ArrayLike | None,
    acceleration: ArrayLike | None,
    jerk: ArrayLike | None,
    n: int,
) -> tuple[_Arr, _Arr, _Arr]:
    """Velocity, acceleration and jerk limits as three finite, positive ``(n,)`` arrays.

    Scalars are broadcast. Raises :class:`InputError` naming the missing or bad limit.
    """
    out = []
    for name, value in (("velocity", velocity), ("acceleration", acceleration), ("jerk", jerk)):
        if value is None:
            if name == "velocity":
                raise InputError(
                    "the jerk-limited planner needs a velocity limit per joint; give [limits] "
                    "velocity_* (finite, > 0)"
                )
            raise InputError(f"{LIMITS_MESSAGE}; the {name} limit is missing")
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            a = np.full(n, float(a))
        if a.shape != (n,):
            raise InputError(
                f"{name} limits must be a scalar or ({n},) (one per joint), got shape {a.shape}"
            )
        bad = ~(np.isfinite(a) & (a > 0))
        if bad.any():
            j = int(np.argmax(bad))
            if name == "velocity":
                raise InputError(
                    f"velocity limit of joint {j + 1} must be finite and > 0 rad/s for the "
                    f"jerk-limited planner, got {a[j]!r}"
                )
            raise InputError(f"{LIMITS_MESSAGE}; got {name} limit {a[j]!r} for joint {j + 1}")
        out.append(a.copy())
    return out[0], out[1], out[2]


def _validate_waypoints(waypoints: ArrayLike) -> _Arr:
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] < 1:
        raise InputError(
            f"waypoints must have shape (N, n) with N >= 2 points and n >= 1 joints (rad), got "
            f"shape {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        i, j = np.argwhere(~np.isfinite(w))[0]
        raise InputError(f"waypoints must be finite, got {w[i, j]!r} at point {i}, joint {j + 1}")
    return w.copy()


def knot_violation(v: ArrayLike, a: ArrayLike, vmax: _Arr, amax: _Arr, jmax: _Arr) -> _Arr:
    """Relative excess of knot states over what the limits allow to pass through.

    ``v``, ``a``: ``(..., n)`` velocities (rad/s) and accelerations (rad/s^2); limits ``(n,)``.
    Returns ``(..., n)``: ``max(0, (|v| + a^2 / (2 jmax) - vmax) / vmax) + max(0, (|a| - amax)
    / amax)``, 0 exactly where ruckig can leave the state without a brake pre-profile and reach
    it as a target (see the module docstring).
    """
    v = np.asarray(v, dtype=float)
    a = np.asarray(a, dtype=float)
    gv = (np.abs(v) + a * a / (2.0 * jmax) - vmax) / vmax
    ga = (np.abs(a) - amax) / amax
    return np.maximum(gv, 0.0) + np.maximum(ga, 0.0)


# --------------------------------------------------------------------------------------------
# Reusable ruckig chain
# --------------------------------------------------------------------------------------------


class SegmentChain:
    """Reusable ruckig objects for chains of segments through fixed waypoints.

    Parameters
    ----------
    waypoints: ``(N, n)`` rad. velocity, acceleration, jerk: ``(n,)`` limits (finite, > 0).

    One ``Ruckig``, ``InputParameter`` and ``Trajectory`` are created once and reused by every
    call (creating them costs more than a small calculation). Not thread-safe.
    """

    def __init__(
        self, waypoints: ArrayLike, velocity: ArrayLike, acceleration: ArrayLike, jerk: ArrayLike
    ) -> None:
        w = _validate_waypoints(waypoints)
        n = w.shape[1]
        self.waypoints = w
        self.velocity, self.acceleration, self.jerk = validate_jerk_limits(
            velocity, acceleration, jerk, n
        )
        self.n = n
        self.n_waypoints = w.shape[0]
        self._rows = [row.tolist() for row in w]
        self._zero = [0.0] * n
        self._otg = Ruckig(n)
        self._inp = InputParameter(n)
        self._inp.max_velocity = self.velocity.tolist()
        self._inp.max_acceleration = self.acceleration.tolist()
        self._inp.max_jerk = self.jerk.tolist()
        self._out = _RuckigTrajectory(n)
        self.calls = 0

    @property
    def ruckig_trajectory(self) -> _RuckigTrajectory:
        """The ruckig ``Trajectory`` of the last successful :meth:`segment` call."""
        return self._out

    def segment(self, k: int, v0: list, a0: list, v1: list, a1: list) -> float:
        """Duration (s) of segment ``k`` from ``(W[k], v0, a0)`` to ``(W[k+1], v1, a1)``.

        States are plain lists of ``n`` floats (rad/s, rad/s^2). The ruckig trajectory stays in
        :attr:`ruckig_trajectory` until the next call. Raises :class:`SegmentRefused` when ruckig
        returns an error.
        """
        inp = self._inp
        inp.current_position = self._rows[k]
        inp.current_velocity = v0
        inp.current_acceleration = a0
        inp.target_position = self._rows[k + 1]
        inp.target_velocity = v1
        inp.target_acceleration = a1
        self.calls += 1
        try:
            res = self._otg.calculate(inp, self._out)
        except RuckigError as exc:
            raise SegmentRefused(k, " ".join(str(exc).split())) from None
        except ValueError as exc:  # a result code the binding does not know
            code = _code_of(exc)
            raise SegmentRefused(k, _RESULT_CODES.get(code, f"ruckig result {code}")) from None
        if res != Result.Working and res != Result.Finished:
            code = int(res.value) if hasattr(res, "value") else res
            raise SegmentRefused(k, _RESULT_CODES.get(code, f"ruckig result {res}"))
        return self._out.duration

    def states(self, V: ArrayLike, A: ArrayLike) -> tuple[list[list[float]], list[list[float]]]:
        """Inner knot states ``(N-2, n)`` -> full lists ``(N, n)`` with rest at both ends."""
        Vl = [self._zero, *np.asarray(V, dtype=float).reshape(-1, self.n).tolist(), self._zero]
        Al = [self._zero, *np.asarray(A, dtype=float).reshape(-1, self.n).tolist(), self._zero]
        return Vl, Al

    def durations(self, V: ArrayLike, A: ArrayLike) -> list[float]:
        """Segment durations ``(N-1,)`` (s) of one chain; raises :class:`SegmentRefused`."""
        Vl, Al = self.states(V, A)
        return [
            self.segment(k, Vl[k], Al[k], Vl[k + 1], Al[k + 1])
            for k in range(self.n_waypoints - 1)
        ]

    def segment_range(
        self, k: int, duration: float, lower: _Arr, upper: _Arr
    ) -> tuple[_Arr, _Arr]:
        """Position range ``(lo (n,), hi (n,))`` of the last computed segment ``k``.

        First the bound ``|q(t) - W[k]| <= vmax t`` and ``|q(t) - W[k+1]| <= vmax (T - t)``,
        i.e. ``q`` within ``(W[k] + W[k+1] -+ vmax T) / 2`` (and the waypoints); a joint whose
        bound already lies inside ``[lower, upper]`` keeps it (a bound that proves its range
        check passes), the others get the exact extrema from their profiles
        (:func:`profile_position_range`, only for those joints). Call right after
        :meth:`segment`.
        """
        w0, w1 = self.waypoints[k], self.waypoints[k + 1]
        half = 0.5 * self.velocity * duration
        mid = 0.5 * (w0 + w1)
        lo = np.minimum(np.minimum(w0, w1), mid - half)
        hi = np.maximum(np.maximum(w0, w1), mid + half)
        need = np.nonzero((lo < lower) | (hi > upper))[0]
        if need.size == 0:
            return lo, hi
        elo, ehi = profile_position_range(self._out, need)
        lo[need] = elo
        hi[need] = ehi
        return lo, hi

    def batch(
        self,
        V: ArrayLike,
        A: ArrayLike,
        position_range: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> JerkLimitedBatch:
        """Build ``m`` chains at once (the search's hot path).

        ``V``, ``A``: ``(m, N-2, n)`` inner knot velocities (rad/s) and accelerations (rad/s^2).
        Rows whose knot states violate the limits (:func:`knot_violation` > 0) are not sent to
        ruckig (``valid`` False, ``knot_violation`` > 0); rows ruckig refuses are ``valid``
        False with ``refused`` True. With ``position_range = (lower (n,), upper (n,))`` the
        per-joint position range over the chain is collected (:meth:`segment_range`: exact
        wherever the range check could fail, else a bound inside the range).
        """
        n, N = self.n, self.n_waypoints
        Va = np.asarray(V, dtype=float)
        Aa = np.asarray(A, dtype=float)
        if Va.ndim != 3 or Va.shape[1:] != (N - 2, n) or Aa.shape != Va.shape:
            raise InputError(
                f"batch knot states must have shape (m, {N - 2}, {n}), got {Va.shape} and "
                f"{Aa.shape}"
            )
        m = Va.shape[0]
        kv = knot_violation(Va, Aa, self.velocity, self.acceleration, self.jerk).sum(axis=(1, 2))
        kv = np.where(np.isfinite(kv), kv, np.inf)
        dur = np.full((m, N - 1), np.nan)
        refused = np.zeros(m, dtype=bool)
        q_min = q_max = None
        if position_range is not None:
            lower = np.broadcast_to(np.asarray(position_range[0], dtype=float), (n,))
            upper = np.broadcast_to(np.asarray(position_range[1], dtype=float), (n,))
            q_min = np.full((m, n), np.nan)
            q_max = np.full((m, n), np.nan)
        todo = np.nonzero(kv <= 0.0)[0]
        zero = self._zero
        for i in todo:
            Vl = [zero, *Va[i].tolist(), zero]
            Al = [zero, *Aa[i].tolist(), zero]
            row = dur[i]
            try:
                if position_range is not None:
                    lo = np.full(n, np.inf)
                    hi = np.full(n, -np.inf)
                    for k in range(N - 1):
                        d = self.segment(k, Vl[k], Al[k], Vl[k + 1], Al[k + 1])
                        row[k] = d
                        plo, phi = self.segment_range(k, d, lower, upper)
                        lo = np.minimum(lo, plo)
                        hi = np.maximum(hi, phi)
                    q_min[i] = lo
                    q_max[i] = hi
                else:
                    for k in range(N - 1):
                        row[k] = self.segment(k, Vl[k], Al[k], Vl[k + 1], Al[k + 1])
            except SegmentRefused:
                refused[i] = True
                row[:] = np.nan
        valid = (kv <= 0.0) & ~refused
        return JerkLimitedBatch(
            durations=dur,
            totals=dur.sum(axis=1),
            valid=valid,
            knot_violation=kv,
            refused=refused,
            q_min=q_min,
            q_max=q_max,
        )


def _code_of(exc: ValueError) -> int | None:
    """The integer of ``"-101 is not a valid Result"`` (None when absent)."""
    head = str(exc).split(" ", 1)[0]
    try:
        return int(head)
    except ValueError:
        return None


@dataclass(frozen=True, eq=False)
class JerkLimitedBatch:
    """``m`` jerk-limited chains built by :meth:`SegmentChain.batch`.

    Attributes
    ----------
    durations: ``(m, N-1)`` segment durations (s), NaN where the row is not valid.
    totals: ``(m,)`` total time (s), NaN where not valid.
    valid: ``(m,)`` True where every segment was built without a brake pre-profile.
    knot_violation: ``(m,)`` summed relative knot-state violation (0 where the states can be
        passed within the limits; see :func:`knot_violation`).
    refused: ``(m,)`` True where ruckig refused a segment although the states were admissible.
    q_min, q_max: ``(m, n)`` position range over the chain (rad), or None when not asked:
        exact wherever the range check could fail, else a bound that lies inside the range.
    """

    durations: _Arr
    totals: _Arr
    valid: NDArray[np.bool_]
    knot_violation: _Arr
    refused: NDArray[np.bool_]
    q_min: _Arr | None = None
    q_max: _Arr | None = None

    @property
    def m(self) -> int:
        """Number of candidates."""
        return int(self.totals.shape[0])

    @property
    def n_pieces(self) -> int:
        """Number of segments ``N - 1``."""
        return int(self.durations.shape[1])


# --------------------------------------------------------------------------------------------
# The trajectory
# --------------------------------------------------------------------------------------------


def _phase_table(prof, t_start: float) -> tuple[list, list, list, list, list]:
    """Start times, p0, v0, a0, jerk of the 11 phases of one joint's ruckig profile."""
    ts, ps, vs, as_, js = [], [], [], [], []
    t = t_start
    br = prof.brake
    main_t = list(prof.t)
    p, v, a, j = list(prof.p), list(prof.v), list(prof.a), list(prof.j)
    if br.duration > 0.0:
        bt, bj, ba, bv, bp = list(br.t), list(br.j), list(br.a), list(br.v), list(br.p)
        for i in range(2):
            ts.append(t)
            ps.append(bp[i])
            vs.append(bv[i])
            as_.append(ba[i])
            js.append(bj[i] if bt[i] > 0.0 else 0.0)
            t += bt[i]
    else:
        for _ in range(2):
            ts.append(t)
            ps.append(p[0])
            vs.append(v[0])
            as_.append(a[0])
            js.append(0.0)
    for i in range(7):
        ts.append(t)
        ps.append(p[i])
        vs.append(v[i])
        as_.append(a[i])
        js.append(j[i] if main_t[i] > 0.0 else 0.0)
        t += main_t[i]
    ac = prof.accel
    if ac.duration > 0.0:
        ct, cj, ca, cv, cp = list(ac.t), list(ac.j), list(ac.a), list(ac.v), list(ac.p)
        for i in range(2):
            ts.append(t)
            ps.append(cp[i])
            vs.append(cv[i])
            as_.append(ca[i])
            js.append(cj[i] if ct[i] > 0.0 else 0.0)
            t += ct[i]
    else:
        for _ in range(2):
            ts.append(t)
            ps.append(p[7])
            vs.append(v[7])
            as_.append(a[7])
            js.append(0.0)
    return ts, ps, vs, as_, js


def _as_states(value: ArrayLike | None, N: int, n: int, name: str) -> _Arr:
    if value is None:
        return np.zeros((max(N - 2, 0), n))
    a = np.asarray(value, dtype=float)
    if a.size == 0 and N == 2:
        return np.zeros((0, n))
    if a.shape != (N - 2, n):
        raise InputError(
            f"{name} must have shape ({N - 2}, {n}) (inner knots x joints), got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        i, j = np.argwhere(~np.isfinite(a))[0]
        raise InputError(f"{name} must be finite, got {a[i, j]!r} at inner knot {i + 1}, "
                         f"joint {j + 1}")
    return a.copy()


def phase_extrema(
    p0: _Arr, v0: _Arr, a0: _Arr, j: _Arr, dt: _Arr
) -> tuple[_Arr, _Arr, _Arr, _Arr, _Arr]:
    """Exact extrema of constant-jerk phases (closed forms, any common shape).

    Each phase starts at position ``p0``, velocity ``v0``, acceleration ``a0`` and lasts
    ``dt`` with jerk ``j``. Returns ``(q_min, q_max, |qd| max, |qdd| max, |qddd|)`` per phase:
    the acceleration is linear (extrema at the ends), the velocity quadratic (ends, and
    ``v0 - a0^2 / (2 j)`` where the acceleration crosses zero inside), the position cubic (ends
    and the real roots of the velocity inside, including the linear case ``j = 0`` that ruckig
    0.19's ``position_extrema`` misses). A zero-length phase has no jerk.
    """
    p1 = p0 + dt * (v0 + dt * (0.5 * a0 + dt * j / 6.0))
    v1 = v0 + dt * (a0 + 0.5 * dt * j)
    a1 = a0 + dt * j
    acc = np.maximum(np.abs(a0), np.abs(a1))
    vel = np.maximum(np.abs(v0), np.abs(v1))
    with np.errstate(divide="ignore", invalid="ignore"):
        tz = np.where(j != 0.0, -a0 / j, -1.0)  # acceleration zero inside the phase
    inside = (tz > 0.0) & (tz < dt)
    vz = v0 + tz * (a0 + 0.5 * tz * j)
    vel = np.where(inside, np.maximum(vel, np.abs(vz)), vel)
    # velocity roots: 0.5 j tau^2 + a0 tau + v0 = 0 (stable quadratic formula; linear if j = 0)
    qmin = np.minimum(p0, p1)
    qmax = np.maximum(p0, p1)
    qa, qb, qc = 0.5 * j, a0, v0
    disc = qb * qb - 4.0 * qa * qc
    sq = np.sqrt(np.maximum(disc, 0.0))
    qq = -0.5 * (qb + np.copysign(sq, qb))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(qa != 0.0, qq / qa, np.where(qb != 0.0, -qc / qb, -1.0))
        r2 = np.where(qq != 0.0, qc / qq, -1.0)
    for r in (r1, r2):
        ok = (disc >= 0.0) & np.isfinite(r) & (r > 0.0) & (r < dt)
        pr = p0 + r * (v0 + r * (0.5 * a0 + r * j / 6.0))
        qmin = np.where(ok, np.minimum(qmin, pr), qmin)
        qmax = np.where(ok, np.maximum(qmax, pr), qmax)
    jerk = np.where(dt > 0.0, np.abs(j), 0.0)
    return qmin, qmax, vel, acc, jerk


def _phases_position_range(
    ts: list, ps: list, vs: list, as_: list, js: list, duration: float
) -> tuple[float, float]:
    """Exact position range of one joint's phase table (:func:`_phase_table`), the same closed
    forms as :func:`phase_extrema` in plain floats (no numpy overhead for 11 phases)."""
    qmin = math.inf
    qmax = -math.inf
    last = len(ts) - 1
    for i in range(last + 1):
        end = ts[i + 1] if i < last else duration
        dt = end - ts[i]
        if dt < 0.0:
            dt = 0.0
        p0, v0, a0, j = ps[i], vs[i], as_[i], js[i]
        p1 = p0 + dt * (v0 + dt * (0.5 * a0 + dt * j / 6.0))
        lo, hi = (p0, p1) if p0 <= p1 else (p1, p0)
        qa = 0.5 * j
        disc = a0 * a0 - 4.0 * qa * v0
        if disc >= 0.0:
            qq = -0.5 * (a0 + math.copysign(math.sqrt(disc), a0))
            if qa != 0.0:
                r1 = qq / qa
            elif a0 != 0.0:
                r1 = -v0 / a0
            else:
                r1 = -1.0
            r2 = v0 / qq if qq != 0.0 else -1.0
            for r in (r1, r2):
                if 0.0 < r < dt:
                    pr = p0 + r * (v0 + r * (0.5 * a0 + r * j / 6.0))
                    if pr < lo:
                        lo = pr
                    if pr > hi:
                        hi = pr
        if lo < qmin:
            qmin = lo
        if hi > qmax:
            qmax = hi
    return qmin, qmax


def profile_position_range(
    trajectory: _RuckigTrajectory, joints: Sequence[int] | NDArray[np.intp] | None = None
) -> tuple[_Arr, _Arr]:
    """Exact ``(q_min, q_max)`` of one ruckig trajectory from its profiles: ``(n,)`` each, or
    ``(len(joints),)`` for the given joint indices only.

    The closed forms of :func:`phase_extrema` on the brake, main and accel phases (ruckig's own
    ``position_extrema`` misses extrema inside constant-acceleration phases).
    """
    profiles = trajectory.profiles[0]
    if joints is not None:
        profiles = [profiles[int(j)] for j in joints]
    duration = trajectory.duration
    lo, hi = [], []
    for pr in profiles:
        a, b = _phases_position_range(*_phase_table(pr, 0.0), duration)
        lo.append(a)
        hi.append(b)
    return np.array(lo), np.array(hi)


class JerkLimitedTrajectory:
    """A chain of ruckig segments through ``N`` waypoints (the jerk-limited family).

    Parameters
    ----------
    waypoints: ``(N, n)`` joint values (rad), ``N >= 2``.
    knot_velocities: ``(N-2, n)`` velocities at the inner waypoints (rad/s); None = zeros.
    knot_accelerations: ``(N-2, n)`` accelerations there (rad/s^2); None = zeros.
    velocity, acceleration, jerk: ``(n,)`` (or scalar) limits, finite and > 0 (rad/s,
        rad/s^2, rad/s^3).
    segment_scale: optional ``(N-1,)`` factors ``k_s >= 1``: segment ``s`` is planned with the
        limits ``velocity / k_s``, ``acceleration / k_s^2``, ``jerk / k_s^3`` (a segment slowed
        down on its own; the knot states must be admissible under both neighbours' limits).

    Rest at both ends. Segment ``k`` is ruckig's time-optimal synchronised motion between the
    states at waypoints ``k`` and ``k + 1``; waypoint ``i`` is hit at ``knots[i]``. Raises
    :class:`InputError` when a limit is missing or not positive, when a knot state cannot be
    passed within the limits (it would need a brake, see :func:`knot_violation`), or when
    ruckig refuses a segment. Two equal consecutive waypoints with zero states between them
    (a dwell) give a zero-length segment.
    """

    def __init__(
        self,
        waypoints: ArrayLike,
        knot_velocities: ArrayLike | None,
        knot_accelerations: ArrayLike | None,
        velocity: ArrayLike,
        acceleration: ArrayLike,
        jerk: ArrayLike,
        segment_scale: ArrayLike | None = None,
    ) -> None:
        w = _validate_waypoints(waypoints)
        N, n = w.shape
        vmax, amax, jmax = validate_jerk_limits(velocity, acceleration, jerk, n)
        kv = _as_states(knot_velocities, N, n, "knot_velocities")
        ka = _as_states(knot_accelerations, N, n, "knot_accelerations")
        if segment_scale is None:
            ks = np.ones(N - 1)
        else:
            ks = np.asarray(segment_scale, dtype=float).reshape(-1)
            if ks.shape != (N - 1,) or not np.all(np.isfinite(ks)) or np.any(ks < 1.0):
                raise InputError(
                    f"segment_scale must be {N - 1} finite factors >= 1, got {ks.tolist()}"
                )
        kk = np.maximum(ks[:-1], ks[1:]) if N > 2 else np.ones(0)  # the stricter neighbour
        self._check_states(kv, ka, vmax / kk[:, None], amax / kk[:, None] ** 2,
                           jmax / kk[:, None] ** 3)  # fmt: skip
        self._waypoints = w
        self._vmax, self._amax, self._jmax = vmax, amax, jmax
        self._kv, self._ka = kv, ka
        self._segment_scale = ks
        chain = SegmentChain(w, vmax, amax, jmax)
        chains = {1.0: chain}
        Vl, Al = chain.states(kv, ka)
        P = PHASES_PER_SEGMENT
        K = (N - 1) * P
        S = np.zeros((n, K))
        P0 = np.zeros((n, K))
        V0 = np.zeros((n, K))
        A0 = np.zeros((n, K))
        J = np.zeros((n, K))
        durs = np.zeros(N - 1)
        brake = np.zeros((N - 1, n))
        t0 = 0.0
        for k in range(N - 1):
            f = float(ks[k])
            if f not in chains:
                chains[f] = SegmentChain(w, vmax / f, amax / f**2, jmax / f**3)
            chain = chains[f]
            try:
                d = chain.segment(k, Vl[k], Al[k], Vl[k + 1], Al[k + 1])
            except SegmentRefused as exc:
                raise InputError(
                    f"ruckig refused segment {k + 1} (waypoint {k} -> {k + 1}) with these knot "
                    f"states and limits: {exc.reason}; try smaller knot velocities / "
                    f"accelerations or larger limits"
                ) from None
            durs[k] = d
            profs = chain.ruckig_trajectory.profiles[0]
            for j in range(n):
                pr = profs[j]
                brake[k, j] = pr.brake.duration
                ts, ps, vs, as_, js = _phase_table(pr, t0)
                sl = slice(k * P, (k + 1) * P)
                S[j, sl], P0[j, sl], V0[j, sl], A0[j, sl], J[j, sl] = ts, ps, vs, as_, js
            t0 += d
        self._durations = durs
        self._knots = np.concatenate([[0.0], np.cumsum(durs)])
        self._S, self._P0, self._V0, self._A0, self._J = S, P0, V0, A0, J
        ends = np.concatenate([S[:, 1:], np.full((n, 1), t0)], axis=1)
        # phase lengths; the phase table's start times are global, ends clipped to the segment
        self._dt = np.maximum(ends - S, 0.0)
        self._brake = brake

    @staticmethod
    def _check_states(kv: _Arr, ka: _Arr, vmax: _Arr, amax: _Arr, jmax: _Arr) -> None:
        """Limits ``(n,)`` or per knot ``(N-2, n)``."""
        if kv.size == 0:
            return
        vmax, amax, jmax = (np.broadcast_to(x, kv.shape) for x in (vmax, amax, jmax))
        over = knot_violation(kv, ka, vmax, amax, jmax)
        if np.any(over > KNOT_TOLERANCE):
            i, j = np.unravel_index(int(np.argmax(over)), over.shape)
            v, a = kv[i, j], ka[i, j]
            need = abs(v) + a * a / (2.0 * jmax[i, j])
            raise InputError(
                f"knot state at inner waypoint {i + 1}, joint {j + 1} exceeds the limits: "
                f"velocity {v:.6g} rad/s, acceleration {a:.6g} rad/s^2 need |v| + a^2/(2 jmax) "
                f"= {need:.6g} <= vmax = {vmax[i, j]:.6g} rad/s and |a| <= amax = "
                f"{amax[i, j]:.6g} rad/s^2 (jmax = {jmax[i, j]:.6g} rad/s^3)"
            )

    # ---- properties -----------------------------------------------------------------------
    @property
    def waypoints(self) -> _Arr:
        """``(N, n)`` waypoints (rad)."""
        return self._waypoints.copy()

    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return int(self._waypoints.shape[1])

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints ``N``."""
        return int(self._waypoints.shape[0])

    @property
    def duration(self) -> float:
        """Total time (s)."""
        return float(self._knots[-1])

    @property
    def segment_scale(self) -> _Arr:
        """``(N-1,)`` per-segment slow-down factors of the limits (1: the limits as given)."""
        return self._segment_scale.copy()

    @property
    def knots(self) -> _Arr:
        """``(N,)`` knot times (s): waypoint ``i`` is hit at ``knots[i]``."""
        return self._knots.copy()

    @property
    def segment_durations(self) -> _Arr:
        """``(N-1,)`` segment durations (s)."""
        return self._durations.copy()

    @property
    def knot_velocities(self) -> _Arr:
        """``(N-2, n)`` inner knot velocities (rad/s) as given."""
        return self._kv.copy()

    @property
    def knot_accelerations(self) -> _Arr:
        """``(N-2, n)`` inner knot accelerations (rad/s^2) as given."""
        return self._ka.copy()

    @property
    def velocities(self) -> _Arr:
        """``(N, n)`` knot velocities including the rest ends (rad/s)."""
        z = np.zeros((1, self.n_joints))
        return np.concatenate([z, self._kv, z])

    @property
    def accelerations(self) -> _Arr:
        """``(N, n)`` knot accelerations including the rest ends (rad/s^2)."""
        z = np.zeros((1, self.n_joints))
        return np.concatenate([z, self._ka, z])

    @property
    def limits(self) -> tuple[_Arr, _Arr, _Arr]:
        """``(velocity, acceleration, jerk)`` limits, each ``(n,)``."""
        return self._vmax.copy(), self._amax.copy(), self._jmax.copy()

    @property
    def brake_durations(self) -> _Arr:
        """``(N-1, n)`` durations of ruckig's brake pre-profiles (s); all 0 for valid states."""
        return self._brake.copy()

    # ---- evaluation -----------------------------------------------------------------------
    def evaluate(self, t: ArrayLike, order: int = 0) -> _Arr:
        """Joint values or derivatives at global times ``t`` (s): ``(T, n)``.

        ``order``: 0 position (rad), 1 velocity (rad/s), 2 acceleration (rad/s^2), 3 jerk
        (rad/s^3). Exact (a cubic per constant-jerk phase). Jerk is discontinuous at phase
        boundaries: the phase that starts there is used. Before 0 and after the end the robot
        is at rest at the first / last waypoint.
        """
        if order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1:
            raise InputError(f"t must be a 1-D array of times (s), got shape {tt.shape}")
        if not np.all(np.isfinite(tt)):
            raise InputError("t must be finite (s)")
        n = self.n_joints
        T = self.duration
        tc = np.clip(tt, 0.0, T)
        out = np.empty((tt.shape[0], n))
        for j in range(n):
            S = self._S[j]
            idx = np.clip(np.searchsorted(S, tc, side="right") - 1, 0, S.shape[0] - 1)
            tau = np.clip(tc - S[idx], 0.0, self._dt[j, idx])
            p0, v0, a0, jj = self._P0[j, idx], self._V0[j, idx], self._A0[j, idx], self._J[j, idx]
            if order == 0:
                val = p0 + tau * (v0 + tau * (0.5 * a0 + tau * jj / 6.0))
            elif order == 1:
                val = v0 + tau * (a0 + 0.5 * tau * jj)
            elif order == 2:
                val = a0 + tau * jj
            else:
                val = jj
            out[:, j] = val
        outside = (tt < 0.0) | (tt > T)
        if outside.any():
            if order == 0:
                out[tt < 0.0] = self._waypoints[0]
                out[tt > T] = self._waypoints[-1]
            else:
                out[outside] = 0.0
        if order == 3:
            out[tt >= T] = 0.0
        return out

    def sample(self, dt: float = 0.01) -> Samples:
        """Sample on a grid with step <= ``dt`` (s) that contains every knot.

        Returns :class:`Samples` ``(t (T,), q, qd, qdd, qddd (T, n))``. A zero-length segment
        (a dwell) contributes its knot once.
        """
        t = sample_times(self._knots, dt)
        return Samples(t, *(self.evaluate(t, o) for o in range(4)))

    def phase_table(self) -> tuple[_Arr, _Arr, _Arr, _Arr, _Arr, _Arr]:
        """The constant-jerk phases of every joint: ``(start, p0, v0, a0, jerk, length)``.

        Each is an ``(n, K)`` copy, ``K = 11 (N - 1)`` phases per joint in time order (the
        brake, main and accel phases of every segment; unused ones have length 0): phase ``i``
        of joint ``j`` starts at global time ``start[j, i]`` (s) at position ``p0`` (rad),
        velocity ``v0`` (rad/s), acceleration ``a0`` (rad/s^2) and lasts ``length`` (s) with
        constant ``jerk`` (rad/s^3). What exact integrals and batched evaluation read.
        """
        return (self._S.copy(), self._P0.copy(), self._V0.copy(), self._A0.copy(),
                self._J.copy(), self._dt.copy())  # fmt: skip

    # ---- peaks ----------------------------------------------------------------------------
    def _phase_extrema(self) -> tuple[_Arr, _Arr, _Arr, _Arr, _Arr]:
        """Per phase ``(n, K)``: position min / max, |velocity|, |acceleration|, |jerk| peaks."""
        return phase_extrema(self._P0, self._V0, self._A0, self._J, self._dt)

    def peaks(self) -> Peaks:
        """Exact per-joint peaks over the whole motion: ``Peaks`` of ``(n,)`` arrays.

        ``q_min``, ``q_max`` (rad, signed; ruckig may overshoot a waypoint between knots),
        ``qd`` (rad/s), ``qdd`` (rad/s^2), ``qddd`` (rad/s^3) as absolute values.
        """
        qmin, qmax, vel, acc, jerk = self._phase_extrema()
        return Peaks(qmin.min(1), qmax.max(1), vel.max(1), acc.max(1), jerk.max(1))

    def segment_peaks(self) -> Peaks:
        """Exact peaks per segment: ``Peaks`` of ``(N-1, n)`` arrays (see :meth:`peaks`)."""
        n, N = self.n_joints, self.n_waypoints
        shape = (n, N - 1, PHASES_PER_SEGMENT)
        qmin, qmax, vel, acc, jerk = (x.reshape(shape) for x in self._phase_extrema())
        return Peaks(
            qmin.min(2).T, qmax.max(2).T, vel.max(2).T, acc.max(2).T, jerk.max(2).T
        )

    def __repr__(self) -> str:
        return (
            f"JerkLimitedTrajectory(N={self.n_waypoints}, n={self.n_joints}, "
            f"duration={self.duration:.6g} s)"
        )


class TrajectoryBatch:
    """``m`` built trajectories of one family, as a batch for the constraints that sample
    (torque, clearance) or read exact peaks (:mod:`planner.constraints`).

    ``trajectories``: objects with ``segment_durations`` or ``knots``, ``evaluate(t, order)``
    and ``peaks()`` (e.g. :class:`JerkLimitedTrajectory`). Samples and peaks are computed on
    first use and cached.
    """

    def __init__(self, trajectories: list) -> None:
        self.trajectories = list(trajectories)
        self.m = len(self.trajectories)
        first = self.trajectories[0] if self.trajectories else None
        self.n = int(first.n_joints) if first is not None else 0
        self.durations = np.array(
            [np.diff(np.asarray(t.knots, dtype=float)) for t in self.trajectories]
        ).reshape(self.m, -1)
        self.n_pieces = int(self.durations.shape[1])
        self.valid = np.ones(self.m, dtype=bool)
        self._samples: dict[int, PieceSamples] = {}
        self._peaks: Peaks | None = None

    @property
    def totals(self) -> _Arr:
        """``(m,)`` total times (s)."""
        return self.durations.sum(axis=1)

    def piece_samples(self, k: int) -> PieceSamples:
        """``k`` samples per segment, both ends included: ``t (m, P, k)``, values
        ``(m, P, k, n)``."""
        if k not in self._samples:
            P, n = self.n_pieces, self.n
            s = np.linspace(0.0, 1.0, int(k))
            t = np.empty((self.m, P, k))
            vals = [np.empty((self.m, P, k, n)) for _ in range(4)]
            for i, tr in enumerate(self.trajectories):
                kn = np.asarray(tr.knots, dtype=float)
                ti = kn[:-1, None] + np.diff(kn)[:, None] * s[None, :]  # (P, k)
                t[i] = ti
                flat = ti.ravel()  # at a knot the next segment's jerk (q, qd, qdd continuous)
                for order in range(4):
                    vals[order][i] = tr.evaluate(flat, order).reshape(P, k, n)
            self._samples[k] = PieceSamples(t, *vals)
        return self._samples[k]

    def piece_points(
        self, rows: NDArray[np.intp], pieces: NDArray[np.intp], u: _Arr
    ) -> tuple[_Arr, _Arr, _Arr]:
        """Points of single segments: trajectory ``rows (r,)``, segment ``pieces (r,)`` at the
        fraction ``u (r,)`` in [0, 1] of its duration. Returns ``(t (r,) s, q (r, n) rad,
        qd (r, n) rad/s)``."""
        rows = np.asarray(rows, dtype=np.intp)
        pieces = np.asarray(pieces, dtype=np.intp)
        u = np.asarray(u, dtype=float)
        t = np.empty(rows.size)
        q = np.empty((rows.size, self.n))
        qd = np.empty((rows.size, self.n))
        for i in np.unique(rows):
            sel = np.flatnonzero(rows == i)
            kn = np.asarray(self.trajectories[int(i)].knots, dtype=float)
            ti = kn[pieces[sel]] + u[sel] * np.diff(kn)[pieces[sel]]
            t[sel] = ti
            q[sel] = self.trajectories[int(i)].evaluate(ti, 0)
            qd[sel] = self.trajectories[int(i)].evaluate(ti, 1)
        return t, q, qd

    def peaks(self, which: frozenset[str], pos_bounds=None) -> Peaks:
        """Exact per-joint peaks ``(m, n)`` of every trajectory."""
        if self._peaks is None:
            pk = [tr.peaks() for tr in self.trajectories]
            stack = lambda f: np.array([getattr(p, f) for p in pk])  # noqa: E731
            self._peaks = Peaks(stack("q_min"), stack("q_max"), stack("qd"), stack("qdd"),
                                stack("qddd"))  # fmt: skip
        return self._peaks
