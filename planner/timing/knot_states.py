"""The jerk-limited family's timing problem: search the knot states, ruckig does the rest.

Decision vector (``dim = 2 (N - 2) n``): the inner knots' velocities and accelerations
normalised by the limits, ``x = [V / vmax (N-2, n) row-major, A / amax (N-2, n) row-major]``,
bounds ``[-1, 1]`` (or a smaller ``box``). Value: the total duration of the chain of ruckig
segments (:class:`planner.trajectory.jerk_limited.JerkLimitedTrajectory`), or, when the
candidate is infeasible, a graded penalty::

    f(x) = total(x)                                     feasible
    f(x) = T_bound + P0 + P1 * min(v(x), 1e6)           otherwise

``v(x)`` is the summed relative violation: knot states that cannot be passed within the limits
(ruckig would need a brake pre-profile, during which a limit is exceeded, or refuses the target;
:func:`planner.trajectory.jerk_limited.knot_violation`), position-range excess over the range
width (checked exactly on the profiles' position extrema), distance outside the box over its
width, and for rows ruckig refuses although their states are admissible ``1 + mean |x|`` (so that
the penalty decreases toward the rest states, which are always admissible). Such rows are never
planned silently. ``T_bound`` (:attr:`KnotStateProblem.upper_bound`) is a proven upper bound of
every feasible total: per segment and joint, braking from any admissible state takes at most
``2 amax / jmax + vmax / amax`` and covers at most ``vmax`` times that, a rest-to-rest move of
``D`` takes at most ``D / vmax + 2 (vmax / amax + amax / jmax)``, and every joint can then wait
at rest, so every joint can finish the segment in any time above the sum; ruckig's synchronised
time is at most the largest such sum. Infeasible values are therefore worse than any feasible
one, and they decrease as the candidate approaches the feasible set.

:func:`plan_jerk_limited` seeds, searches and polishes this problem (see docs/jerk-limited.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ruckig import InputParameter, Ruckig, RuckigError
from ruckig import Trajectory as RuckigTrajectory

from planner.constraints import Constraint, ConstraintSet
from planner.constraints.limits import JointLimits
from planner.errors import InfeasibleError, InputError
from planner.optimize.nelder_mead import boxed_nelder_mead as _nelder_mead
from planner.trajectory.jerk_limited import (
    JerkLimitedBatch,
    JerkLimitedTrajectory,
    SegmentChain,
    SegmentRefused,
    TrajectoryBatch,
    validate_jerk_limits,
)

__all__ = [
    "KnotStateProblem",
    "JerkLimitedPlan",
    "StartPoint",
    "SeedRun",
    "plan_jerk_limited",
    "project_states",
    "START_NAMES",
    "ConstrainedResult",
    "respect_constraints",
    "DEFAULT_CONSTRAINED_FES",
    "default_starts",
    "DEFAULT_MAX_FES",
    "DEFAULT_POLISH_FES",
    "DEFAULT_POLISH_EACH",
    "knot_states_of",
    "spline_states",
]

_Arr = NDArray[np.float64]

#: Relative safety margin kept from the knot-state boundary by projections and the polish, so
#: that last-bit rounding can never make ruckig add a brake pre-profile.
MARGIN = 1e-9
#: Objective value of rows with NaN or inf entries.
INVALID_VALUE = 1e12
_VIOLATION_CAP = 1e6

#: Default evaluation budget of the optimizer stage of :func:`plan_jerk_limited`.
DEFAULT_MAX_FES = 600
#: Default budget of the polish stage, in ruckig segment calls (one chain = N - 1 calls).
DEFAULT_POLISH_FES = 3000
#: Default polish budget per candidate in the polish's first phase (segment calls).
DEFAULT_POLISH_EACH = 1000
#: Default budget (constrained chains) of the constrained search of :func:`plan_jerk_limited`.
DEFAULT_CONSTRAINED_FES = 400
#: Named start states of :func:`plan_jerk_limited`.
START_NAMES = ("poly353", "spline", "chord", "zero")


def default_starts(n_waypoints: int) -> tuple[str, ...]:
    """The default start names, in polish priority: N = 4 ``poly353`` first (on the paper's
    case the 3-5-3 states polish best, the spline start sits in a poorer basin), otherwise
    ``spline`` first (measured on the comparison suite's tasks with N = 3, 6, 10: never
    worse, 0.1-0.7 % shorter on 14 of 18 runs than with poly353 first)."""
    if n_waypoints == 4:
        return START_NAMES
    return ("spline", "poly353", "chord", "zero")


def _limits_of(limits: JointLimits, n: int) -> tuple[_Arr, _Arr, _Arr]:
    if not isinstance(limits, JointLimits):
        raise InputError(f"limits must be a JointLimits, got {type(limits).__name__}")
    if limits.n != n:
        raise InputError(f"limits are for {limits.n} joints but waypoints have {n} joints")
    return validate_jerk_limits(limits.velocity, limits.acceleration, limits.jerk, n)


def project_states(
    V: ArrayLike, A: ArrayLike, vmax: _Arr, amax: _Arr, jmax: _Arr, margin: float = MARGIN
) -> tuple[_Arr, _Arr]:
    """Nearest-by-shrinking admissible knot states: ``(..., n)`` -> ``(..., n)``.

    Accelerations are clipped to ``(1 - margin)`` of what the limits allow
    (``min(amax, sqrt(2 jmax vmax))``), then velocities shrunk so that ``|v| + a^2/(2 jmax)
    <= (1 - margin) vmax``. Admissible states (with the margin) are returned unchanged.
    """
    V = np.asarray(V, dtype=float)
    A = np.asarray(A, dtype=float)
    acap = (1.0 - margin) * np.minimum(amax, np.sqrt(2.0 * jmax * vmax))
    A2 = np.clip(A, -acap, acap)
    vcap = np.maximum((1.0 - margin) * vmax - A2 * A2 / (2.0 * jmax), 0.0)
    V2 = np.clip(V, -vcap, vcap)
    return V2, A2


class KnotStateProblem:
    """Minimum total time of the jerk-limited family over the inner knot states.

    Parameters
    ----------
    waypoints: ``(N, n)`` joint waypoints (rad), ``N >= 2``.
    limits: :class:`JointLimits` with finite, positive ``velocity``, ``acceleration`` and
        ``jerk`` (InputError otherwise); ``lower`` / ``upper`` (rad) are checked exactly on
        every candidate and penalised.
    box: ``None`` (bounds ``[-1, 1]`` on every normalised coordinate) or a ``(dim, 2)`` array
        of (lower, upper) inside ``[-1, 1]``: a sub-box, e.g. around a good start.
    penalty_base, penalty_scale: ``P0``, ``P1`` of the penalty (see the module docstring).
    constraints: extra :class:`planner.constraints.Constraint` objects (torque, clearance, ...),
        checked on the candidates that pass the kinematic checks, through a
        :class:`planner.trajectory.jerk_limited.TrajectoryBatch` of their built trajectories
        (costly: one trajectory per candidate); their violation joins the penalty.

    Callable: ``problem(X (m, dim)) -> (m,)`` values (finite always). ``nfev`` counts rows.
    """

    def __init__(
        self,
        waypoints: ArrayLike,
        limits: JointLimits,
        box: ArrayLike | None = None,
        penalty_base: float = 1e3,
        penalty_scale: float = 1e3,
        constraints: Sequence[Constraint] = (),
    ) -> None:
        w = np.asarray(waypoints, dtype=float)
        if w.ndim != 2 or w.shape[0] < 2:
            raise InputError(
                f"waypoints must have shape (N, n) with N >= 2 points (rad), got shape {w.shape}"
            )
        N, n = w.shape
        vmax, amax, jmax = _limits_of(limits, n)
        self.chain = SegmentChain(w, vmax, amax, jmax)
        self.waypoints = self.chain.waypoints
        self.limits = limits
        self.vmax, self.amax, self.jmax = vmax, amax, jmax
        self.n_joints = n
        self.n_waypoints = N
        dim = 2 * (N - 2) * n
        self._dim = dim
        if box is None:
            b = np.tile([-1.0, 1.0], (dim, 1))
        else:
            b = np.asarray(box, dtype=float)
            if b.shape != (dim, 2):
                raise InputError(f"box must be None or a ({dim}, 2) array, got shape {b.shape}")
            if (
                not np.all(np.isfinite(b))
                or np.any(b[:, 0] >= b[:, 1])
                or np.any(b[:, 0] < -1.0)
                or np.any(b[:, 1] > 1.0)
            ):
                raise InputError(
                    "box rows must satisfy -1 <= lower < upper <= 1 (normalised knot states)"
                )
            b = b.copy()
        self.bounds = b
        self._width = b[:, 1] - b[:, 0]
        for name, value in (("penalty_base", penalty_base), ("penalty_scale", penalty_scale)):
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be finite and > 0, got {value!r}")
        self.penalty_base = float(penalty_base)
        self.penalty_scale = float(penalty_scale)
        lo = limits.lower if limits.lower is not None else np.full(n, -np.inf)
        up = limits.upper if limits.upper is not None else np.full(n, np.inf)
        self.lower, self.upper = lo, up
        self.has_position = bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(up)))
        span = up - lo
        self._span = np.where(np.isfinite(span) & (span > 0), span, 1.0)
        self.upper_bound = self._bound()
        self.nfev = 0
        self.constraints = ConstraintSet(constraints)

    # ---- shape ----------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of decision variables ``2 (N - 2) n``."""
        return self._dim

    def _bound(self) -> float:
        """Proven upper bound of every feasible total (s), see the module docstring."""
        v, a, j = self.vmax, self.amax, self.jmax
        c = v / a + a / j
        t_stop = a / j + c
        dq = np.abs(np.diff(self.waypoints, axis=0))  # (N-1, n)
        per = 4.0 * t_stop + dq / v + 2.0 * c
        return float(per.max(axis=1).sum()) if per.size else 0.0

    def decode(self, x: ArrayLike) -> tuple[_Arr, _Arr]:
        """``x (dim,)`` -> ``(knot_velocities (N-2, n) rad/s, knot_accelerations (N-2, n)
        rad/s^2)``."""
        xa = np.asarray(x, dtype=float).reshape(-1)
        if xa.shape != (self._dim,):
            raise InputError(f"x must have {self._dim} entries, got shape {np.shape(x)}")
        h = self._dim // 2
        shape = (self.n_waypoints - 2, self.n_joints)
        return xa[:h].reshape(shape) * self.vmax, xa[h:].reshape(shape) * self.amax

    def encode(self, knot_velocities: ArrayLike, knot_accelerations: ArrayLike) -> _Arr:
        """Inverse of :meth:`decode`: ``(N-2, n)`` states -> ``x (dim,)``."""
        shape = (self.n_waypoints - 2, self.n_joints)
        V = np.asarray(knot_velocities, dtype=float).reshape(shape)
        A = np.asarray(knot_accelerations, dtype=float).reshape(shape)
        return np.concatenate([(V / self.vmax).ravel(), (A / self.amax).ravel()])

    def _rows(self, X: ArrayLike) -> tuple[_Arr, NDArray[np.bool_]]:
        a = np.asarray(X, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != self._dim:
            raise InputError(
                f"knot-state candidates must have shape (m, {self._dim}), got {a.shape}"
            )
        ok = np.all(np.isfinite(a), axis=1)
        if not ok.all():
            a = np.where(ok[:, None], a, 0.0)
        return a, ok

    # ---- evaluation -----------------------------------------------------------------------
    def evaluate(self, X: ArrayLike) -> tuple[_Arr, _Arr, JerkLimitedBatch]:
        """``(totals (m,) s (NaN where infeasible), violation (m,), batch)`` of ``(m, dim)``."""
        a, ok = self._rows(X)
        m = a.shape[0]
        h = self._dim // 2
        shape = (m, self.n_waypoints - 2, self.n_joints)
        V = a[:, :h].reshape(shape) * self.vmax
        A = a[:, h:].reshape(shape) * self.amax
        batch = self.chain.batch(
            V, A, position_range=(self.lower, self.upper) if self.has_position else None
        )
        self.nfev += m
        viol = batch.knot_violation.copy()
        if batch.refused.any():
            grade = 1.0 + np.abs(a).mean(axis=1) if self._dim else np.ones(m)
            viol = np.where(batch.refused, viol + grade, viol)
        if self.has_position and batch.q_min is not None:
            ex = np.maximum(self.lower - batch.q_min, 0.0) + np.maximum(
                batch.q_max - self.upper, 0.0
            )
            pv = np.where(np.isfinite(ex), ex, 0.0) / self._span
            viol = viol + pv.sum(axis=1)
        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        out = np.maximum(lb - a, 0.0) + np.maximum(a - ub, 0.0)
        if out.any():
            viol = viol + (out / self._width).sum(axis=1)
        viol = np.where(ok, viol, np.inf)
        if len(self.constraints):
            rows = np.nonzero(viol <= 0.0)[0]
            if rows.size:
                trajs = [
                    JerkLimitedTrajectory(self.waypoints, V[i], A[i], self.vmax, self.amax,
                                          self.jmax)
                    for i in rows
                ]  # fmt: skip
                viol[rows] += self.constraints.violation(TrajectoryBatch(trajs))
        totals = np.where(viol <= 0.0, batch.totals, np.nan)
        return totals, viol, batch

    def __call__(self, X: ArrayLike) -> _Arr:
        """Penalised objective: ``(m, dim)`` -> ``(m,)`` (s; see the module docstring)."""
        totals, viol, _ = self.evaluate(X)
        pen = self.upper_bound + self.penalty_base + self.penalty_scale * np.minimum(
            viol, _VIOLATION_CAP
        )
        f = np.where(viol <= 0.0, totals, pen)
        return np.where(np.isfinite(viol), f, INVALID_VALUE)

    def violation(self, X: ArrayLike) -> _Arr:
        """``(m,)`` summed relative violation; 0 iff feasible, inf for non-finite rows."""
        return self.evaluate(X)[1]

    def is_feasible(self, X: ArrayLike) -> NDArray[np.bool_]:
        """``(m,)`` True where the chain is built, admissible, inside the box and the range."""
        return self.violation(X) <= 0.0

    def totals(self, X: ArrayLike) -> _Arr:
        """``(m,)`` total times (s), NaN where infeasible."""
        return self.evaluate(X)[0]

    def trajectory(self, x: ArrayLike) -> JerkLimitedTrajectory:
        """The :class:`JerkLimitedTrajectory` of one candidate ``x (dim,)``."""
        V, A = self.decode(x)
        return JerkLimitedTrajectory(self.waypoints, V, A, self.vmax, self.amax, self.jmax)

    # ---- the admissible reparametrisation used by the polish -----------------------------
    def _reparam(self) -> tuple[_Arr, _Arr]:
        """``r = amax^2 / (2 jmax vmax)`` and the acceleration cap ``wcap`` (normalised)."""
        r = self.amax**2 / (2.0 * self.jmax * self.vmax)
        wcap = np.minimum(1.0, np.sqrt((1.0 - MARGIN) / r))
        return r, wcap

    def to_admissible(self, y: ArrayLike) -> _Arr:
        """Map ``y in [-1, 1]^dim`` onto admissible normalised states ``x`` (smooth, onto).

        ``w = y_w wcap``, ``u = y_u (1 - margin - r w^2)``: every ``y`` in the box gives knot
        states that ruckig passes without a brake (the polish searches in ``y``).
        """
        y = np.clip(np.asarray(y, dtype=float), -1.0, 1.0)
        h = self._dim // 2
        r, wcap = self._reparam()
        k = self.n_waypoints - 2
        yu = y[..., :h].reshape(*y.shape[:-1], k, self.n_joints)
        yw = y[..., h:].reshape(*y.shape[:-1], k, self.n_joints)
        w = yw * wcap
        u = yu * np.maximum(1.0 - MARGIN - r * w * w, 0.0)
        return np.concatenate(
            [u.reshape(*y.shape[:-1], h), w.reshape(*y.shape[:-1], h)], axis=-1
        )

    def from_admissible(self, x: ArrayLike) -> _Arr:
        """Inverse of :meth:`to_admissible` for admissible ``x`` (others are projected)."""
        V, A = self.decode(x)
        V, A = project_states(V, A, self.vmax, self.amax, self.jmax)
        u, w = V / self.vmax, A / self.amax
        r, wcap = self._reparam()
        den = 1.0 - MARGIN - r * w * w
        with np.errstate(divide="ignore", invalid="ignore"):
            yu = np.where(den > 0, u / den, 0.0)
        yw = w / wcap
        return np.clip(np.concatenate([yu.ravel(), yw.ravel()]), -1.0, 1.0)

    def __repr__(self) -> str:
        return (
            f"KnotStateProblem(N={self.n_waypoints}, n={self.n_joints}, dim={self._dim}, "
            f"upper_bound={self.upper_bound:.6g} s)"
        )


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StartPoint:
    """One start state of the search: ``name``, ``x (dim,)``, ``total_s`` (NaN if infeasible)."""

    name: str
    x: _Arr
    total_s: float


@dataclass(frozen=True, eq=False)
class SeedRun:
    """One optimizer + polish run: RNG ``seed``, best ``total_s`` and the ``stage`` that found
    it, evaluations ``nfev`` (chains) and ``segments`` (ruckig calls), ``compute_s`` (wall)."""

    seed: int
    total_s: float
    optimizer_total_s: float
    stage: str
    nfev: int
    segments: int
    compute_s: float


@dataclass(frozen=True, eq=False)
class JerkLimitedPlan:
    """Result of :func:`plan_jerk_limited` (SI units).

    Attributes
    ----------
    trajectory: the best :class:`JerkLimitedTrajectory`. total_s: its duration (s).
    x: ``(dim,)`` its normalised decision vector. knot_velocities, knot_accelerations:
        ``(N-2, n)`` (rad/s, rad/s^2). segment_durations: ``(N-1,)`` s.
    stop_total_s: ruckig stopping at every waypoint (zero knot states), for comparison.
    starts: the start states tried and their totals. runs: one :class:`SeedRun` per RNG seed.
    stage: what found the best (``"start:<name>"``, ``"optimizer"`` or ``"polish"``).
    best_seed: the RNG seed of the best run. algorithm: optimizer name. nfev: chains evaluated
    (all stages). segments: synchronised ruckig segment calls; joint_calls: single-joint
    ruckig calls of the sweeps. compute_s, cpu_s: wall and CPU time (s).
    """

    trajectory: JerkLimitedTrajectory
    total_s: float
    x: _Arr
    knot_velocities: _Arr
    knot_accelerations: _Arr
    segment_durations: _Arr
    stop_total_s: float
    starts: tuple[StartPoint, ...]
    runs: tuple[SeedRun, ...]
    stage: str
    best_seed: int
    algorithm: str
    nfev: int
    segments: int
    joint_calls: int
    compute_s: float
    cpu_s: float
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        """Plain JSON-ready summary (no arrays of samples)."""
        return {
            "total_s": self.total_s,
            "stop_total_s": self.stop_total_s,
            "segment_durations_s": self.segment_durations.tolist(),
            "knot_velocities_rad_s": self.knot_velocities.tolist(),
            "knot_accelerations_rad_s2": self.knot_accelerations.tolist(),
            "stage": self.stage,
            "best_seed": self.best_seed,
            "algorithm": self.algorithm,
            "starts": [{"name": s.name, "total_s": s.total_s} for s in self.starts],
            "runs": [
                {
                    "seed": r.seed,
                    "total_s": r.total_s,
                    "optimizer_total_s": r.optimizer_total_s,
                    "stage": r.stage,
                    "nfev": r.nfev,
                    "segments": r.segments,
                    "compute_s": r.compute_s,
                }
                for r in self.runs
            ],
            "nfev": self.nfev,
            "segments": self.segments,
            "joint_calls": self.joint_calls,
            "compute_s": self.compute_s,
            "cpu_s": self.cpu_s,
            "notes": list(self.notes),
        }


# --------------------------------------------------------------------------------------------
# Start states
# --------------------------------------------------------------------------------------------


def _stop_durations(problem: KnotStateProblem) -> _Arr:
    k = problem.n_waypoints - 2
    z = np.zeros((k, problem.n_joints))
    try:
        return np.asarray(problem.chain.durations(z, z), dtype=float)
    except SegmentRefused as exc:  # rest to rest: only absurd limits or waypoints get here
        raise InputError(
            f"ruckig refused to move from waypoint {exc.segment + 1} to {exc.segment + 2} at "
            f"rest under the limits (velocity {problem.vmax.tolist()}, acceleration "
            f"{problem.amax.tolist()}, jerk {problem.jmax.tolist()}): {exc.reason}"
        ) from None


def _dwell_mask(w: _Arr) -> NDArray[np.bool_]:
    """``(N-2,)`` True at the inner knots next to a dwell (two equal consecutive waypoints);
    the starts keep rest there."""
    same = np.all(np.diff(w, axis=0) == 0.0, axis=1)  # (N-1,) segment is a dwell
    inner = np.zeros(w.shape[0] - 2, dtype=bool)
    for i in range(1, w.shape[0] - 1):
        inner[i - 1] = same[i - 1] or same[i]
    return inner


def _start_poly353(problem: KnotStateProblem) -> tuple[_Arr, _Arr] | None:
    """Knot states of a time-optimal shared-duration polynomial plan (3-5-...-5-3, or 4-4 for
    N = 3) under the same limits: the reference solver's deterministic starts and a short
    pattern search (no global stage, no polish: a start needs no more)."""
    if problem.n_waypoints < 3:
        return None
    from planner.timing import DurationProblem, reference_optimum
    from planner.timing.problem import poly_trajectory

    dp = DurationProblem(problem.waypoints, problem.limits, box=None, objective="scaled")
    ref = reference_optimum(
        dp, n_sobol=0, global_search=False, polish=False, n_local=1, local_iter=80
    )
    if not ref.feasible:
        return None
    tr = poly_trajectory(problem.waypoints, ref.durations)
    k = tr.knots
    return tr.evaluate(k, 1)[1:-1], tr.evaluate(k, 2)[1:-1]


def knot_states_of(problem: KnotStateProblem, trajectory) -> _Arr:
    """The start ``x (dim,)`` made of another trajectory's states at its inner knots.

    ``trajectory``: any trajectory through ``problem.waypoints`` (the trajectory contract:
    ``knots (N,)``, ``evaluate(t, order)``), e.g. the time-optimal 3-5-...-5-3 plan a caller
    already has (then ``starts=(("poly353", x), ...)`` replaces the ``"poly353"`` start's own
    timing search). Rest is kept next to dwells; the states are projected onto the admissible
    set (:func:`project_states`) and normalised (:meth:`KnotStateProblem.encode`).
    """
    kn = np.asarray(trajectory.knots, dtype=float)
    if kn.shape != (problem.n_waypoints,):
        raise InputError(
            f"the trajectory has {kn.size} knots; the problem has {problem.n_waypoints} waypoints"
        )
    V = np.asarray(trajectory.evaluate(kn, 1), dtype=float)[1:-1]
    A = np.asarray(trajectory.evaluate(kn, 2), dtype=float)[1:-1]
    dwell = _dwell_mask(problem.waypoints)
    V = np.where(dwell[:, None], 0.0, V)
    A = np.where(dwell[:, None], 0.0, A)
    V, A = project_states(V, A, problem.vmax, problem.amax, problem.jmax)
    return problem.encode(V, A)


def spline_states(waypoints: _Arr, knot_times: _Arr) -> tuple[_Arr, _Arr]:
    """Inner knot velocities and accelerations of the clamped C2 cubic spline.

    ``waypoints (N, n)`` rad, ``knot_times (N,)`` s strictly increasing; zero velocity at both
    ends (clamped). Returns ``(V (N-2, n), A (N-2, n))``: the slopes solve the usual tridiagonal
    system ``h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1} = 3 (h_i d_{i-1} + h_{i-1}
    d_i)`` (``h`` the knot spacings, ``d`` the chord slopes); the acceleration at knot ``i`` is
    ``(6 d_i - 4 m_i - 2 m_{i+1}) / h_i``. Same values as ``scipy.interpolate.CubicSpline(...,
    bc_type="clamped")``, ~10x cheaper.
    """
    from scipy.linalg import solve_banded

    w = np.asarray(waypoints, dtype=float)
    tk = np.asarray(knot_times, dtype=float)
    N = w.shape[0]
    h = np.diff(tk)
    dl = np.diff(w, axis=0) / h[:, None]
    hm, hp = h[:-1], h[1:]
    ab = np.zeros((3, N - 2))
    ab[1] = 2.0 * (hm + hp)
    ab[0, 1:] = hm[:-1]
    ab[2, :-1] = hp[1:]
    rhs = 3.0 * (hp[:, None] * dl[:-1] + hm[:, None] * dl[1:])
    m = solve_banded((1, 1), ab, rhs)
    M = np.concatenate([m, np.zeros((1, w.shape[1]))])
    acc = (6.0 * dl[1:] - 4.0 * M[:-1] - 2.0 * M[1:]) / hp[:, None]
    return m, acc


#: Time factors of the spline start's first scan (times the stop plan's segment durations).
SPLINE_ALPHAS = (0.4, 0.5, 0.6, 0.7, 0.8, 1.0)


def _start_spline(
    problem: KnotStateProblem, d_stop: _Arr, dwell: NDArray[np.bool_], budget: int
) -> tuple[_Arr, float]:
    """The clamped-spline start with its segment times searched.

    The spline through the waypoints is timed by ``alpha`` x the stop plan's segment durations
    (a scan over :data:`SPLINE_ALPHAS`), then per-segment factors are refined by Nelder-Mead
    on their logarithms (``budget`` chains); its knot states, projected onto the admissible
    set, are the start. Returns ``(x (dim,), total_s)``.
    """
    w = problem.waypoints
    floor = 1e-6 * max(float(d_stop.sum()), 1e-3)
    base = np.maximum(d_stop, floor)

    def knot_states(logf: _Arr) -> tuple[_Arr, _Arr]:
        d = base * np.exp(logf)
        V, A = spline_states(w, np.concatenate([[0.0], np.cumsum(d)]))
        V = np.where(dwell[:, None], 0.0, V)
        A = np.where(dwell[:, None], 0.0, A)
        return project_states(V, A, problem.vmax, problem.amax, problem.jmax)

    def states(logf: _Arr) -> _Arr:
        return problem.encode(*knot_states(logf))

    def total(logf: _Arr) -> float:
        if problem.has_position:
            t = problem.totals(states(logf)[None])[0]
            return float(t) if math.isfinite(t) else math.inf
        try:  # admissible by construction: the plain chain is the total
            return float(sum(problem.chain.durations(*knot_states(logf))))
        except SegmentRefused:
            return math.inf

    nseg = problem.n_waypoints - 1
    scan = [(total(np.full(nseg, math.log(a))), a) for a in SPLINE_ALPHAS]
    f0, a0 = min(scan)
    z0 = np.full(nseg, math.log(a0))
    if budget > 0 and math.isfinite(f0):
        z, f, _ = _nelder_mead(total, z0, np.full(nseg, 0.1), budget, lo=-4.0, hi=2.0)
        if f < f0:
            z0, f0 = z, f
    return states(z0), f0


def _start_chord(problem: KnotStateProblem, d_stop: _Arr) -> tuple[_Arr, _Arr]:
    """Velocity along the chord of the neighbours over the stop plan's time, zero acceleration;
    zero where the joint reverses direction at the knot."""
    w = problem.waypoints
    span = (d_stop[1:] + d_stop[:-1])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        V = np.where(span > 0, (w[2:] - w[:-2]) / span, 0.0)
    same_sign = np.sign(w[2:] - w[1:-1]) * np.sign(w[1:-1] - w[:-2]) > 0
    V = np.where(same_sign, V, 0.0)
    return V, np.zeros_like(V)


def _starts(
    problem: KnotStateProblem, names, spline_fes: int = 0
) -> tuple[list[StartPoint], _Arr]:
    d_stop = _stop_durations(problem)
    dwell = _dwell_mask(problem.waypoints)
    out: list[tuple[str, _Arr]] = []
    for item in names:
        if problem.dim == 0:  # N = 2: nothing to choose, rest-to-rest
            out = [("zero", np.zeros(0))]
            break
        if not isinstance(item, str):
            label = "given"
            if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
                label, item = item  # a named array: ("poly353", x)
            x = np.asarray(item, dtype=float).reshape(-1)
            if x.shape != (problem.dim,):
                raise InputError(
                    f"a start given as an array must have {problem.dim} entries (normalised "
                    f"knot states), got shape {np.shape(item)}"
                )
            out.append((label, x))
            continue
        if item not in START_NAMES:
            raise InputError(f"unknown start {item!r}; expected one of {START_NAMES} or arrays")
        if item == "zero":
            out.append(("zero", np.zeros(problem.dim)))
            continue
        if item == "poly353":
            st = _start_poly353(problem)
            cands = [] if st is None else [("poly353", st)]
        elif item == "spline":
            x, _ = _start_spline(problem, d_stop, dwell, spline_fes)
            out.append(("spline", x))
            continue
        else:
            cands = [("chord", _start_chord(problem, d_stop))]
        for name, (V, A) in cands:
            V = np.where(dwell[:, None], 0.0, V)
            A = np.where(dwell[:, None], 0.0, A)
            V, A = project_states(V, A, problem.vmax, problem.amax, problem.jmax)
            out.append((name, problem.encode(V, A)))
    if not out:
        raise InputError("starts must name at least one start state")
    X = np.array([x for _, x in out]).reshape(len(out), problem.dim)
    totals = problem.totals(X)
    pts = [StartPoint(name, x, float(t)) for (name, x), t in zip(out, totals, strict=True)]
    return pts, d_stop


def _scales(problem: KnotStateProblem, X: _Arr, d_stop: _Arr) -> _Arr:
    """Per-coordinate scale ``(dim,)`` of the normalised states (velocity: a characteristic
    velocity of the joint over vmax; acceleration: 1)."""
    k, n = problem.n_waypoints - 2, problem.n_joints
    h = problem.dim // 2
    if k == 0:
        return np.zeros(0)
    dq = np.abs(np.diff(problem.waypoints, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        chord = np.where(d_stop[:, None] > 0, dq / d_stop[:, None], 0.0).max(axis=0)
    seen = np.abs(X[:, :h]).reshape(X.shape[0], k, n).max(axis=(0, 1)) * problem.vmax
    vchar = np.maximum(2.0 * chord, seen)
    su = np.clip(vchar / problem.vmax, 1e-6, 1.0)
    return np.concatenate([np.tile(su, k), np.ones(h)])


# --------------------------------------------------------------------------------------------
# Polish: block Nelder-Mead in the admissible parametrisation
# --------------------------------------------------------------------------------------------


class _Local:
    """The current chain in the admissible parametrisation ``y`` and its segment times.

    ``seg`` holds the time of every segment (position-range excess added as a penalty); a
    block of consecutive inner knots is re-evaluated on the segments it touches only.
    """

    def __init__(self, problem: KnotStateProblem, y: _Arr) -> None:
        self.p = problem
        self.k = problem.n_waypoints - 2
        self.n = problem.n_joints
        self.r, self.wcap = problem._reparam()
        self.y = np.clip(y, -1.0, 1.0).copy()
        x = problem.to_admissible(self.y)
        V, A = problem.decode(x)
        self.V, self.A = problem.chain.states(V, A)
        seg = self._segments(0, problem.n_waypoints - 1, self.V, self.A)
        self.seg = seg

    def _segments(self, s0: int, s1: int, V: list, A: list) -> list[float]:
        """Times of segments ``s0 .. s1 - 1`` for the full state lists ``V``, ``A``."""
        p = self.p
        chain = p.chain
        out = []
        for s in range(s0, s1):
            try:
                d = chain.segment(s, V[s], A[s], V[s + 1], A[s + 1])
            except SegmentRefused:
                return [math.inf] * (s1 - s0)
            if p.has_position:
                lo, hi = chain.segment_range(s, d, p.lower, p.upper)
                ex = np.maximum(p.lower - lo, 0.0) + np.maximum(hi - p.upper, 0.0)
                if np.any(ex > 0):
                    d = d + p.upper_bound + 1e3 * float((ex / p._span).sum())
            out.append(d)
        return out

    @property
    def total(self) -> float:
        return float(sum(self.seg))

    @property
    def x(self) -> _Arr:
        return self.p.to_admissible(self.y)

    def block(self, knots: range) -> tuple[_Arr, _Arr, object]:
        """Start ``yb``, per-coordinate scale index and the cost function of a block of
        consecutive inner knots (0-based); ``yb`` = the block's velocities then accelerations.
        """
        n, h = self.n, self.k * self.n
        i0, i1 = knots[0], knots[-1] + 1
        iu = np.arange(i0 * n, i1 * n)
        idx = np.concatenate([iu, h + iu])
        nb = iu.size
        vm = np.tile(self.p.vmax, i1 - i0)
        am = np.tile(self.p.amax, i1 - i0)
        r = np.tile(self.r, i1 - i0)
        wc = np.tile(self.wcap, i1 - i0)
        V, A = list(self.V), list(self.A)
        s0, s1 = i0, i1 + 1  # segments touching full knots i0 + 1 .. i1
        margin = 1.0 - MARGIN

        def cost(yb: _Arr) -> tuple[float, list, list, list]:
            w = yb[nb:] * wc
            u = yb[:nb] * np.maximum(margin - r * w * w, 0.0)
            vv = (u * vm).tolist()
            aa = (w * am).tolist()
            for b in range(i1 - i0):
                V[i0 + 1 + b] = vv[b * n : (b + 1) * n]
                A[i0 + 1 + b] = aa[b * n : (b + 1) * n]
            seg = self._segments(s0, s1, V, A)
            return float(sum(seg)), seg, V[i0 + 1 : i1 + 1], A[i0 + 1 : i1 + 1]

        return self.y[idx].copy(), idx, cost

    def accept(self, knots: range, idx: _Arr, yb: _Arr, seg: list, vb: list, ab: list) -> None:
        i0, i1 = knots[0], knots[-1] + 1
        self.y[idx] = yb
        self.V[i0 + 1 : i1 + 1] = vb
        self.A[i0 + 1 : i1 + 1] = ab
        self.seg[i0 : i1 + 1] = seg


def _polish(
    problem: KnotStateProblem, x: _Arr, scale: _Arr, budget: int, step: float = 0.2
) -> tuple[_Arr, float]:
    """Block Nelder-Mead on the segments touched by up to two consecutive inner knots at a
    time, in the admissible parametrisation (every point is brake-free), restarted with
    smaller simplices while the budget (ruckig segment calls) lasts. Returns the best
    admissible ``x`` and its total (s)."""
    k = problem.n_waypoints - 2
    if k == 0:
        return x, float(problem.totals(x[None])[0])
    loc = _Local(problem, problem.from_admissible(x))
    blocks = [range(0, k)] if k <= 2 else [range(i, i + 2) for i in range(k - 1)]
    calls0 = problem.chain.calls
    rel = step
    while rel > 1e-6:
        spent = problem.chain.calls - calls0
        if spent >= budget:
            break
        before = loc.total
        per_round = (budget - spent) if len(blocks) == 1 else max(1, (budget - spent) // 3)
        for bi, knots in enumerate(blocks):
            left = budget - (problem.chain.calls - calls0)
            if left <= 0:
                break
            nseg = len(knots) + 1
            yb, idx, cost = loc.block(knots)
            stp = rel * np.maximum(np.abs(yb), scale[idx])
            base = float(sum(loc.seg[knots[0] : knots[-1] + 2]))
            found: dict = {}

            def f(z, cost=cost, found=found):
                c, seg, vb, ab = cost(z)
                if c < found.get("c", math.inf):
                    found.update(c=c, z=z.copy(), seg=seg, vb=[list(v) for v in vb],
                                 ab=[list(a) for a in ab])
                return c

            fev = max(2 * yb.size + 2, per_round // (nseg * (len(blocks) - bi)) if
                      len(blocks) > 1 else left // nseg)
            _nelder_mead(f, yb, stp, fev)
            if found.get("c", math.inf) < base:
                loc.accept(knots, idx, found["z"], found["seg"], found["vb"], found["ab"])
        gain = before - loc.total
        rel *= 0.5 if gain < 1e-9 * max(before, 1.0) else 0.7
    return loc.x, loc.total


# --------------------------------------------------------------------------------------------
# The planner
# --------------------------------------------------------------------------------------------


class _JointSweep:
    """Per-joint moves: one joint's knot states searched with the others fixed.

    With the other joints fixed, segment ``k`` cannot end before ``M_k``, the largest of their
    own minimum times (ruckig's ``independent_min_durations``), so joint ``j`` alone sees
    ``g_j(s_j) = sum_k max(T_jk(s_j), M_k)``, computed with single-joint ruckig calls (~3x
    cheaper than a synchronised n-joint segment). A sweep samples ``g_j`` around the current
    states (seeded Gaussian steps of three sizes), runs Nelder-Mead from the best sample and
    keeps the move when the true synchronised chain total decreases (blocked intervals of the
    synchronisation are therefore accounted for). It moves a joint from one basin to another
    (e.g. the sign of a knot acceleration), which the joint-coupled Nelder-Mead rarely does.
    """

    def __init__(self, problem: KnotStateProblem, scale: _Arr) -> None:
        self.p = problem
        self.k = problem.n_waypoints - 2
        self.n = problem.n_joints
        self.r, self.wcap = problem._reparam()
        self.scale = scale
        self.calls = 0
        self._solvers = []
        for j in range(self.n):
            otg, inp, out = Ruckig(1), InputParameter(1), RuckigTrajectory(1)
            inp.max_velocity = [float(problem.vmax[j])]
            inp.max_acceleration = [float(problem.amax[j])]
            inp.max_jerk = [float(problem.jmax[j])]
            self._solvers.append((otg, inp, out))
        self._w = [[[float(q)] for q in problem.waypoints[:, j]] for j in range(self.n)]

    def _index(self, j: int) -> _Arr:
        h = self.k * self.n
        ks = np.arange(self.k) * self.n + j
        return np.concatenate([ks, h + ks])

    def _times(self, j: int, yj: _Arr) -> list[float] | None:
        k = self.k
        wc, r = float(self.wcap[j]), float(self.r[j])
        vm, am = float(self.p.vmax[j]), float(self.p.amax[j])
        V, A = [0.0], [0.0]
        for i in range(k):
            w = min(max(float(yj[k + i]), -1.0), 1.0) * wc
            u = min(max(float(yj[i]), -1.0), 1.0) * max(1.0 - MARGIN - r * w * w, 0.0)
            V.append(u * vm)
            A.append(w * am)
        V.append(0.0)
        A.append(0.0)
        otg, inp, out = self._solvers[j]
        pos = self._w[j]
        res = []
        for q in range(k + 1):
            inp.current_position = pos[q]
            inp.target_position = pos[q + 1]
            inp.current_velocity = [V[q]]
            inp.current_acceleration = [A[q]]
            inp.target_velocity = [V[q + 1]]
            inp.target_acceleration = [A[q + 1]]
            self.calls += 1
            try:
                otg.calculate(inp, out)
            except (RuckigError, ValueError):
                return None
            res.append(out.duration)
        return res

    def _chain(self, y: _Arr) -> tuple[float, _Arr]:
        """True total and the ``(N-1, n)`` independent minimum times of the chain at ``y``."""
        p = self.p
        V, A = p.decode(p.to_admissible(y))
        Vl, Al = p.chain.states(V, A)
        total = 0.0
        T = np.zeros((p.n_waypoints - 1, self.n))
        for q in range(p.n_waypoints - 1):
            try:
                total += p.chain.segment(q, Vl[q], Al[q], Vl[q + 1], Al[q + 1])
            except SegmentRefused:
                return math.inf, T
            T[q] = p.chain.ruckig_trajectory.independent_min_durations
        if p.has_position:
            total = float(p.totals(p.to_admissible(y)[None])[0])
            total = total if math.isfinite(total) else math.inf
        return total, T

    def sweep(self, y: _Arr, rng: np.random.Generator, samples: int = 48, nm_fev: int = 120):
        """One pass over the joints from ``y``; returns ``(y, total_s)``."""
        k = self.k
        cur, T = self._chain(y)
        if not math.isfinite(cur):
            return y, cur
        for j in range(self.n):
            M = np.delete(T, j, axis=1).max(axis=1) if self.n > 1 else np.zeros(k + 1)
            Ml = M.tolist()
            idx = self._index(j)

            def g(yj, j=j, Ml=Ml):
                t = self._times(j, yj)
                if t is None:
                    return math.inf
                return sum(max(a, b) for a, b in zip(t, Ml, strict=True))

            y0 = y[idx].copy()
            g0 = g(y0)
            sj = np.concatenate([np.full(k, self.scale[j]), np.ones(k)])
            sizes = (0.1, 0.5, 2.0)
            best_c, best_v = y0, g0
            for m in range(samples):
                c = np.clip(y0 + rng.standard_normal(2 * k) * sj * sizes[m % 3], -1.0, 1.0)
                v = g(c)
                if v < best_v:
                    best_c, best_v = c, v
            zb, fb, _ = _nelder_mead(g, best_c, 0.05 * np.maximum(np.abs(best_c), sj), nm_fev)
            if fb >= g0 - 1e-12:
                continue
            yn = y.copy()
            yn[idx] = np.clip(zb, -1.0, 1.0)
            tn, Tn = self._chain(yn)
            if tn < cur:
                y, cur, T = yn, tn, Tn
        return y, cur


def _race(
    problem: KnotStateProblem,
    cands: list[tuple[float, _Arr, str]],
    scale: _Arr,
    budget: int,
    first: int,
) -> tuple[float, _Arr, str]:
    """Successive halving of polishes: every candidate ``(total_s, x, origin)`` is polished
    with ``first`` segment calls, the better half continues with twice as many, and so on;
    the last one gets what is left of ``budget``. Returns the best ``(total_s, x, stage)``.
    """
    live = [c for c in cands if math.isfinite(c[0])]
    if not live:
        return min(cands, key=lambda c: c[0])
    calls0 = problem.chain.calls
    each = max(int(first), 1)
    while True:
        spent = problem.chain.calls - calls0
        left = budget - spent
        if left <= 0:
            break
        final = len(live) == 1
        per = left if final else min(each, left // len(live))
        if per <= 0:
            break
        nxt = []
        for f, x, origin in live:
            px, _ = _polish(problem, x, scale, per)
            pf = float(problem.totals(px[None])[0])
            if math.isfinite(pf) and pf < f:
                tag = origin if origin.startswith("polish:") else f"polish:{origin}"
                nxt.append((pf, px, tag))
            else:
                nxt.append((f, x, origin))
        nxt.sort(key=lambda c: c[0])
        live = nxt[: max(1, (len(nxt) + 1) // 2)]
        if final:
            break
        each *= 2
    return live[0]


def _optimizer_box(
    problem: KnotStateProblem, X: _Arr, scale: _Arr, radius: float
) -> _Arr:
    """``(dim, 2)`` box: the hull of the start states ``X (k, dim)``, widened by ``radius`` x
    the per-coordinate scale, inside ``[-1, 1]``."""
    half = radius * scale
    lo = np.maximum(X.min(axis=0) - half, -1.0)
    hi = np.minimum(X.max(axis=0) + half, 1.0)
    hi = np.maximum(hi, np.minimum(lo + 1e-9, 1.0))
    lo = np.minimum(lo, hi - 1e-9)
    return np.stack([lo, hi], axis=1)


def plan_jerk_limited(
    waypoints: ArrayLike,
    limits: JointLimits,
    algorithm: str = "tfho",
    max_fes: int = DEFAULT_MAX_FES,
    seed: int = 0,
    seeds: list[int] | tuple[int, ...] | None = None,
    polish: bool = True,
    pop_size: int = 20,
    starts=None,
    box_radius: float = 0.05,
    polish_fes: int = DEFAULT_POLISH_FES,
    polish_each: int = DEFAULT_POLISH_EACH,
    polish_starts: int = 2,
    spline_fes: int | None = None,
    sweeps: int = 4,
    constraints: Sequence[Constraint] = (),
    constrained_fes: int = DEFAULT_CONSTRAINED_FES,
    progress=None,
    **options,
) -> JerkLimitedPlan:
    """Plan the jerk-limited via-point trajectory of minimum total time.

    Stages (docs/jerk-limited.md has the measurements behind the defaults):

    1. start states (``starts``, default :func:`default_starts`): names from
       :data:`START_NAMES` — ``"poly353"`` (the knot states of the time-optimal
       shared-duration 3-5-...-5-3 plan under the same limits),
       ``"spline"`` (a clamped cubic spline through the waypoints with its segment times
       searched), ``"chord"`` (velocity along the neighbours' chord, zero acceleration),
       ``"zero"`` (stop at every waypoint) — and/or ``(dim,)`` arrays of normalised states
       (or ``(name, array)`` pairs, e.g. :func:`knot_states_of` a plan the caller has);
    2. the optimizer (:func:`planner.optimize.minimize`, ``algorithm``, ``pop_size``,
       ``max_fes`` chains, ``**options``) on a :class:`KnotStateProblem` whose box is the hull
       of the feasible starts widened by ``box_radius`` x a per-coordinate scale
       (``max_fes = 0`` skips it);
    3. the polish (``polish``): block Nelder-Mead in the admissible parametrisation from the
       optimizer's result and the best ``polish_starts - 1`` starts, ``polish_each`` ruckig
       segment calls each, then the best one continues until ``polish_fes`` calls in all are
       spent.

    4. extra ``constraints`` (clearance, torque, ...; see :func:`respect_constraints`): the
       best plan of stages 1-3 is checked against them; if it breaks one, the search goes on
       with them in the problem (``constrained_fes`` evaluations of constrained chains): the
       feasible point nearest to it on the way to each feasible start, the optimizer around
       them, and a Nelder-Mead polish that sees the constraints. The plan returned satisfies
       every constraint, or :class:`InfeasibleError` names what the least violating candidate
       breaks (for clearance: the closest approach found).

    ``seed`` is the optimizer's RNG seed; ``seeds`` runs stages 2-3 once per seed and keeps
    the best (the starts' polishes are shared). Deterministic per seed. Raises
    :class:`InputError` for bad input (limits missing, ...) and :class:`InfeasibleError` when
    no feasible plan was found (e.g. a position range that every candidate leaves).
    """
    from planner.optimize import minimize

    t0 = time.perf_counter()
    c0 = time.process_time()
    problem = KnotStateProblem(waypoints, limits)
    for name, value in (("max_fes", max_fes), ("polish_fes", polish_fes),
                        ("polish_each", polish_each)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
            raise InputError(f"{name} must be an integer >= 0, got {value!r}")
    if not isinstance(polish_starts, (int, np.integer)) or polish_starts < 1:
        raise InputError(f"polish_starts must be an integer >= 1, got {polish_starts!r}")
    if not (isinstance(box_radius, (int, float)) and 0 < box_radius <= 2):
        raise InputError(f"box_radius must be in (0, 2], got {box_radius!r}")
    if spline_fes is None:
        spline_fes = 40 * problem.n_waypoints
    if starts is None:
        starts = default_starts(problem.n_waypoints)
    run_seeds = [int(seed)] if seeds is None else [int(s) for s in seeds]
    if not run_seeds:
        raise InputError("seeds must hold at least one integer seed")
    if isinstance(starts, str):
        starts = (starts,)
    pts, d_stop = _starts(problem, list(starts), spline_fes)
    stop_total = float(d_stop.sum())
    dim = problem.dim
    X = np.array([p.x for p in pts]).reshape(len(pts), dim)
    feas = np.array([math.isfinite(p.total_s) for p in pts])
    notes: list[str] = []
    if not feas.any():
        notes.append("no start state was feasible (position range?); the search starts from "
                     "the least violating one")
    ranked = sorted(
        (i for i in range(len(pts)) if feas[i]), key=lambda i: (pts[i].total_s, i)
    )
    # polished in the order given: a start's value predicts its polished value poorly
    # (docs/jerk-limited.md), so the priority of the named starts decides
    in_order = [i for i in range(len(pts)) if feas[i]]
    scale = _scales(problem, X[feas] if feas.any() else X, d_stop)
    best_f, best_x, best_stage, best_seed = math.inf, X[0], "none", run_seeds[0]
    if ranked:
        i = ranked[0]
        best_f, best_x, best_stage = pts[i].total_s, pts[i].x, f"start:{pts[i].name}"
    do_polish = polish and dim > 0 and polish_fes > 0
    runs: list[SeedRun] = []
    joint_calls = 0
    box = _optimizer_box(problem, X[feas] if feas.any() else X, scale, box_radius) if dim else None
    for s in run_seeds:
        r0 = time.perf_counter()
        calls0 = problem.chain.calls
        nfev0 = problem.nfev
        cands = [(pts[i].total_s, pts[i].x, f"start:{pts[i].name}") for i in in_order]
        opt_f = math.nan
        if dim > 0 and max_fes > 0:
            sub = KnotStateProblem(problem.waypoints, limits, box=box)
            sub.chain = problem.chain
            res = minimize(sub, sub.bounds, algorithm=algorithm, pop_size=pop_size,
                           max_fes=max_fes, seed=s, **options)
            problem.nfev += sub.nfev
            opt_f = float(problem.totals(res.x[None])[0])
            if math.isfinite(opt_f):
                cands.insert(0, (opt_f, res.x.copy(), "optimizer"))
        if not cands:
            cands.append((math.inf, X[0], "none"))
        if do_polish:
            racers = cands[:polish_starts]
            tail = polish_fes // 3 if sweeps > 0 else 0
            cur_f, cur_x, stage = _race(problem, racers, scale, polish_fes - tail, polish_each)
            if sweeps > 0 and math.isfinite(cur_f):
                rng = np.random.default_rng(s)
                js = _JointSweep(problem, scale)
                y = problem.from_admissible(cur_x)
                for _rep in range(sweeps):
                    y, _ = js.sweep(y, rng)
                    px, _ = _polish(problem, problem.to_admissible(y), scale, tail // sweeps)
                    y = problem.from_admissible(px)
                px = problem.to_admissible(y)
                pf = float(problem.totals(px[None])[0])
                if math.isfinite(pf) and pf < cur_f:
                    origin = stage.split("polish:", 1)[-1]
                    cur_f, cur_x, stage = pf, px, f"polish:{origin}"
                joint_calls += js.calls
            for c in cands:
                if c[0] < cur_f:
                    cur_f, cur_x, stage = c
        else:
            cur_f, cur_x, stage = min(cands, key=lambda c: c[0])
        runs.append(
            SeedRun(
                seed=s,
                total_s=float(cur_f),
                optimizer_total_s=opt_f,
                stage=stage,
                nfev=problem.nfev - nfev0,
                segments=problem.chain.calls - calls0,
                compute_s=time.perf_counter() - r0,
            )
        )
        if cur_f < best_f:
            best_f, best_x, best_stage, best_seed = cur_f, cur_x, stage, s
    if constraints and math.isfinite(best_f):
        kept = respect_constraints(
            problem, limits, constraints, best_x, X[feas] if feas.any() else X,
            algorithm=algorithm, max_fes=constrained_fes, pop_size=pop_size, seed=run_seeds[0],
            scale=scale, progress=progress, **options,
        )  # fmt: skip
        if not math.isfinite(kept.total_s):
            err = InfeasibleError(
                "no jerk-limited plan satisfies the constraints"
                + (f"; binding: {', '.join(kept.binding)}" if kept.binding else "")
                + f"; smallest relative violation {kept.violation:.4g}"
            )
            err.min_violation = kept.violation
            err.least_violating = kept.x.copy()
            err.binding = list(kept.binding)
            raise err
        best_f, best_x = kept.total_s, kept.x
        best_stage = best_stage if kept.stage == "verified" else kept.stage
        notes.append(kept.note)
    if not math.isfinite(best_f):
        v = float(problem.violation(best_x[None])[0])
        err = InfeasibleError(
            f"no feasible jerk-limited plan found: smallest relative violation {v:.6g} "
            f"(position range or knot states)"
        )
        err.min_violation = v
        err.least_violating = best_x.copy()
        err.binding = []
        raise err
    traj = problem.trajectory(best_x)
    V, A = problem.decode(best_x)
    return JerkLimitedPlan(
        trajectory=traj,
        total_s=float(traj.duration),
        x=best_x.copy(),
        knot_velocities=V,
        knot_accelerations=A,
        segment_durations=traj.segment_durations,
        stop_total_s=stop_total,
        starts=tuple(pts),
        runs=tuple(runs),
        stage=best_stage,
        best_seed=best_seed,
        algorithm=algorithm,
        nfev=problem.nfev,
        segments=problem.chain.calls,
        joint_calls=joint_calls,
        compute_s=time.perf_counter() - t0,
        cpu_s=time.process_time() - c0,
        notes=tuple(notes),
    )


# --------------------------------------------------------------------------------------------
# Extra constraints (clearance, torque): verify, else search with them
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ConstrainedResult:
    """Result of :func:`respect_constraints`: ``x (dim,)`` and ``total_s`` of the best plan that
    satisfies the constraints, or the least violating ``x`` with ``total_s = inf``;
    ``violation`` its summed relative violation (0 when feasible); ``stage`` what found it
    (``"verified"``: the unconstrained plan already satisfied them, ``"constrained:line"``,
    ``"constrained:optimizer"``, ``"constrained:polish"``, ``"constrained:start"``); ``nfev``
    constrained chains evaluated; ``binding`` what the least violating candidate breaks;
    ``note`` one sentence for the report."""

    x: _Arr
    total_s: float
    violation: float
    stage: str
    nfev: int
    binding: tuple[str, ...]
    note: str


#: Clearance (m) the lazy rounds ask beyond the margin on their active segments (the search
#: then ends inside the margin, and the full check passes).
LAZY_PAD_M = 2e-3
#: Most lazy rounds of :func:`respect_constraints`.
LAZY_ROUNDS = 3


def respect_constraints(
    problem: KnotStateProblem,
    limits: JointLimits,
    constraints: Sequence[Constraint],
    x_best: _Arr,
    starts: _Arr,
    algorithm: str = "tfho",
    max_fes: int = DEFAULT_CONSTRAINED_FES,
    pop_size: int = 20,
    seed: int = 0,
    scale: _Arr | None = None,
    progress=None,
    **options,
) -> ConstrainedResult:
    """Make the jerk-limited plan ``x_best`` satisfy extra ``constraints``, lazily for the
    constraints that can be restricted to segments (the clearance,
    :meth:`planner.constraints.clearance.ClearanceLimit.restricted`): the search
    (:func:`_respect_constraints`) sees them only on the segments where a check with the FULL
    constraints found them broken (asking :data:`LAZY_PAD_M` more clearance there), its result
    is checked with the full constraints, and the segments that check finds broken are added
    (at most :data:`LAZY_ROUNDS` rounds). Other constraints (torque) are searched in full.
    ``progress("clearance", 1)`` after every round.
    """
    full = list(constraints)
    lazy = [i for i, c in enumerate(full) if hasattr(c, "restricted")]
    if not lazy:
        return _respect_constraints(problem, limits, full, x_best, starts, algorithm, max_fes,
                                    pop_size, seed, scale, **options)  # fmt: skip
    cp = KnotStateProblem(problem.waypoints, limits, constraints=full)
    cp.chain = problem.chain
    x = np.asarray(x_best, dtype=float)
    tot, viol, _ = cp.evaluate(x[None])
    if viol[0] <= 0.0:
        return ConstrainedResult(
            x.copy(), float(tot[0]), 0.0, "verified", 1, (),
            "The jerk-limited plan satisfies the extra constraints "
            f"({', '.join(c.kind for c in full)}) as planned.",
        )  # fmt: skip
    from planner.timing.lazy import violated_pieces

    active: dict[int, set[int]] = {i: set() for i in lazy}
    # the pad never asks more than half the waypoints' own clearance (no timing moves them)
    W = np.asarray(problem.waypoints, dtype=float)
    pads = {
        i: float(min(LAZY_PAD_M, 0.5 * max(float(np.min(
            full[i].checker.min_distance(W).clearance)), 0.0)))
        for i in lazy
    }  # fmt: skip
    nfev = 0
    res = None
    for r in range(LAZY_ROUNDS):
        batch = TrajectoryBatch([cp.trajectory(x)])
        grew = False
        for i in lazy:
            new = set(violated_pieces(full[i], batch)) - active[i]
            grew |= bool(new)
            active[i] |= new
        if not grew and res is not None:
            break
        cons = [
            c.restricted(sorted(active[i]), pad=pads[i]) if i in active else c
            for i, c in enumerate(full)
        ]
        # later rounds start from the last round's result (it breaks only the new segments)
        x0 = x_best if r == 0 else x
        res = _respect_constraints(problem, limits, cons, x0, starts, algorithm, max_fes,
                                   pop_size, seed, scale, **options)  # fmt: skip
        nfev += res.nfev
        if progress:
            progress("clearance", 1)
        tot, viol, _ = cp.evaluate(res.x[None])
        if not math.isfinite(res.total_s) and not viol[0] <= 0.0:
            break
        segs = sorted({p + 1 for i in lazy for p in active[i]})
        if viol[0] <= 0.0:
            return ConstrainedResult(
                res.x.copy(), float(tot[0]), 0.0, res.stage, nfev, (),
                res.note[:-1] + f"; lazily: {r + 1} round(s), clearance searched on segment(s) "
                f"{', '.join(map(str, segs))}, the result checked on all).",
            )  # fmt: skip
        x = res.x
    assert res is not None
    if math.isfinite(res.total_s):  # the rounds did not converge: not certified
        batch = TrajectoryBatch([cp.trajectory(res.x)])
        return ConstrainedResult(
            res.x.copy(), math.inf, float(cp.violation(res.x[None])[0]), "infeasible", nfev,
            tuple(cp.constraints.binding(batch, 0)),
            f"The lazy constrained search did not converge in {LAZY_ROUNDS} rounds.",
        )  # fmt: skip
    return res


def _restore(
    cp: KnotStateProblem, constraints: Sequence[Constraint], x: _Arr, max_fev: int
) -> _Arr | None:
    """A knot-state vector near ``x`` that keeps ``constraints`` (or the least violating found):
    Nelder-Mead on the states of the inner knots at the ends of the segments where a
    constraint with per-segment slacks is broken (all knots if none says where)."""
    traj = cp.trajectory(x)
    batch = TrajectoryBatch([traj])
    n, k = cp.n_joints, cp.n_waypoints - 2
    pieces: set[int] = set()
    for c in constraints:
        ev = getattr(c, "evaluate", None)
        if ev is None:
            continue
        if not hasattr(c, "restricted"):
            continue
        from planner.timing.lazy import violated_pieces

        pieces |= set(violated_pieces(c, batch, near=0.0))
    knots = sorted({kk for p in pieces for kk in (p - 1, p) if 0 <= kk < k}) or list(range(k))
    h = cp.dim // 2
    y = cp.from_admissible(x)
    # one knot at a time (2 n states: a small Nelder-Mead), nearest the violation first,
    # until a feasible point is found or the budget is spent
    per = max(max_fev // (2 * len(knots)), 4 * n)
    spent = 0
    while spent < max_fev:
        for kk in knots:
            idx = np.array([base + kk * n + j for base in (0, h) for j in range(n)])
            y0 = y.copy()

            def f(z: _Arr, idx=idx, y0=y0) -> float:
                yy = y0.copy()
                yy[idx] = z
                return float(cp(cp.to_admissible(yy)[None])[0])

            zb, fb, used = _nelder_mead(f, y0[idx], np.full(idx.size, 0.15), per)
            spent += max(int(used), 1)
            y[idx] = zb
            if fb < cp.upper_bound:  # feasible (the penalised value is above every total)
                return cp.to_admissible(y)
            if spent >= max_fev:
                break
    # Nelder-Mead approaches the boundary from outside: step on along the way it came
    ys = cp.from_admissible(x)
    for lam in (1.1, 1.25, 1.5, 2.0, 3.0):
        yl = np.clip(ys + lam * (y - ys), -1.0, 1.0)
        if float(cp(cp.to_admissible(yl)[None])[0]) < cp.upper_bound:
            return cp.to_admissible(yl)
    return cp.to_admissible(y)


def _respect_constraints(
    problem: KnotStateProblem,
    limits: JointLimits,
    constraints: Sequence[Constraint],
    x_best: _Arr,
    starts: _Arr,
    algorithm: str = "tfho",
    max_fes: int = DEFAULT_CONSTRAINED_FES,
    pop_size: int = 20,
    seed: int = 0,
    scale: _Arr | None = None,
    **options,
) -> ConstrainedResult:
    """Make the jerk-limited plan ``x_best`` satisfy extra ``constraints``.

    1. ``x_best`` (the unconstrained plan) is checked with the constraints: if it satisfies
       them it is returned (``stage="verified"``).
    2. Else, on the segment from ``x_best`` to every start in ``starts (s, dim)`` that
       satisfies them, a bisection finds the feasible point nearest ``x_best`` (the
       admissible knot states form a convex set, so the segment stays admissible).
    3. The optimizer (``algorithm``, ``max_fes / 2`` constrained chains) on the problem WITH the
       constraints, in the hull of those points and ``x_best`` widened by 0.1 x ``scale``.
    4. Nelder-Mead in the admissible parametrisation (every point brake-free) on the
       constrained, penalised value from the best feasible point, with what is left of
       ``max_fes``: every accepted point is checked with the constraints.

    Returns a :class:`ConstrainedResult` (``total_s = inf`` when nothing satisfies them).
    """
    from planner.optimize import minimize

    cp = KnotStateProblem(problem.waypoints, limits, constraints=constraints)
    cp.chain = problem.chain
    dim = cp.dim
    x_best = np.asarray(x_best, dtype=float)
    tot, viol, _ = cp.evaluate(x_best[None])
    if viol[0] <= 0.0:
        return ConstrainedResult(
            x_best.copy(), float(tot[0]), 0.0, "verified", 1, (),
            "The jerk-limited plan satisfies the extra constraints "
            f"({', '.join(c.kind for c in constraints)}) as planned.",
        )  # fmt: skip
    nfev0 = cp.nfev
    pool: list[tuple[float, float, _Arr, str]] = [(math.inf, float(viol[0]), x_best, "start")]

    def add(X: _Arr, stage: str) -> None:
        t, v, _ = cp.evaluate(X)
        for i in range(X.shape[0]):
            f = float(t[i]) if v[i] <= 0.0 and math.isfinite(t[i]) else math.inf
            pool.append((f, float(v[i]), X[i].copy(), stage))

    S = np.asarray(starts, dtype=float).reshape(-1, dim)
    if S.size:
        add(S, "constrained:start")
    feasible = [p[2] for p in pool if math.isfinite(p[0])]
    if not feasible and dim and max_fes > 0:
        # 1b. no feasible start: restore feasibility on the knots next to the segments the
        # constraints break (Nelder-Mead in the admissible parametrisation on those knots'
        # states only; the penalised value grades the violation down to feasibility)
        xr = _restore(cp, constraints, x_best, max(max_fes, 4 * dim))
        if xr is not None:
            add(xr[None], "constrained:restore")
            feasible = [p[2] for p in pool if math.isfinite(p[0])]
    # 2. the feasible point nearest the fast plan, on the way to each feasible start
    for xs in feasible[:4]:
        lo, hi = 0.0, 1.0  # x(lam) = x_best + lam (xs - x_best); feasible at lam = 1
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            xm = x_best + mid * (xs - x_best)
            t, v, _ = cp.evaluate(xm[None])
            if v[0] <= 0.0:
                hi = mid
                pool.append((float(t[0]), 0.0, xm, "constrained:line"))
            else:
                lo = mid
    if dim and max_fes > 0:
        feas_pts = [p[2] for p in pool if math.isfinite(p[0])] or [x_best]
        sc = np.ones(dim) if scale is None else np.asarray(scale, dtype=float)
        box = _optimizer_box(cp, np.array(feas_pts + [x_best]), sc, 0.1)
        sub = KnotStateProblem(cp.waypoints, limits, box=box, constraints=constraints)
        sub.chain = cp.chain
        res = minimize(sub, sub.bounds, algorithm=algorithm, pop_size=min(pop_size, 12),
                       max_fes=max(max_fes // 2, 12), seed=seed, **options)  # fmt: skip
        cp.nfev += sub.nfev
        add(np.asarray(res.x, dtype=float)[None], "constrained:optimizer")
    # 4. the polish that sees the constraints (from the least violating point when nothing
    # feasible was found yet: the penalised value grades the violation down to feasibility)
    best = min(pool, key=lambda p: (p[0], p[1]))
    left = max_fes - (cp.nfev - nfev0)
    if dim and left > 2 * dim + 2 and math.isfinite(best[1]):
        y0 = cp.from_admissible(best[2])
        sc = np.ones(dim) if scale is None else np.asarray(scale, dtype=float)

        def f(y: _Arr) -> float:
            return float(cp(cp.to_admissible(y)[None])[0])

        yb, fb, _ = _nelder_mead(f, y0, 0.05 * np.maximum(np.abs(y0), sc), left)
        xb = cp.to_admissible(yb)
        add(xb[None], "constrained:polish")
    best = min(pool, key=lambda p: (p[0], p[1]))
    nfev = cp.nfev - nfev0
    kinds = ", ".join(sorted({c.kind for c in constraints}))
    if math.isfinite(best[0]):
        return ConstrainedResult(
            best[2].copy(), best[0], 0.0, best[3], nfev, (),
            f"The fastest jerk-limited plan broke the {kinds} constraint; the search went on "
            f"with it in the problem ({nfev} constrained chains, found by {best[3]}).",
        )  # fmt: skip
    least = min(pool, key=lambda p: p[1])
    xl = least[2]
    V, A = cp.decode(xl)
    try:
        batch = TrajectoryBatch(
            [JerkLimitedTrajectory(cp.waypoints, V, A, cp.vmax, cp.amax, cp.jmax)]
        )
        binding = cp.constraints.binding(batch, 0)
    except (RuckigError, SegmentRefused, ValueError):  # pragma: no cover - refused chain
        binding = []
    return ConstrainedResult(
        xl.copy(), math.inf, float(least[1]), "infeasible", nfev, tuple(binding),
        f"No jerk-limited plan found satisfies the {kinds} constraint ({nfev} constrained "
        f"chains); least violating: {'; '.join(binding) or 'n/a'}.",
    )  # fmt: skip
