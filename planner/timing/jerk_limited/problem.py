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

:func:`planner.timing.jerk_limited.plan_jerk_limited` seeds, searches and polishes this problem
(see docs/jerk-limited.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints import Constraint, ConstraintSet
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.trajectory.jerk_limited import (
    JerkLimitedBatch,
    JerkLimitedTrajectory,
    SegmentChain,
    TrajectoryBatch,
    validate_jerk_limits,
)

__all__ = ["KnotStateProblem", "MARGIN", "INVALID_VALUE", "project_states"]

_Arr = NDArray[np.float64]

#: Relative safety margin kept from the knot-state boundary by projections and the polish, so
#: that last-bit rounding can never make ruckig add a brake pre-profile.
MARGIN = 1e-9
#: Objective value of rows with NaN or inf entries.
INVALID_VALUE = 1e12
_VIOLATION_CAP = 1e6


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
