"""The duration problem of the polynomial family (paper Section 2.3, Eqs. 8-9, for any N).

Decision variables: the N-1 segment durations ``(d_1, ..., d_{N-1})`` (s) inside a box (default
``[0.1, 4]`` s each as in the paper; :func:`default_box` widens the upper bound with the joint
distance so that slow limits still find a plan). A problem takes an ``(m, N-1)`` array and
returns ``m`` finite values, so any optimizer of :mod:`planner.optimize` minimises it unchanged::

    problem = CoupledTimingProblem(W, limits)          # W (N, n); all joints share the timing
    best = minimize(problem, problem.bounds, algorithm="tfho", seed=0)
    durations = problem.decode(best.x)                 # (N-1,) s

What is minimised is an :class:`planner.objectives.Objective` (``"penalty"``: the paper's total
time plus a graded penalty, the default; ``"scaled"``: the candidate at its smallest feasible
uniform time scaling); what limits it is a :class:`planner.constraints.ConstraintSet` built from
:class:`JointLimits` (position, velocity, acceleration, jerk) plus any extra constraint (torque,
clearance). Rows with NaN, inf or non-positive durations get :data:`INVALID_VALUE` (never NaN).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints import Constraint, ConstraintSet, FeasibilityReport
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.objectives import Objective, make_objective
from planner.trajectory import piecewise
from planner.trajectory.batch import PolyBatch
from planner.trajectory.piecewise import validate_waypoints

__all__ = [
    "DEFAULT_BOX",
    "INVALID_VALUE",
    "CoupledTimingProblem",
    "DurationProblem",
    "FeasibilityReport",
    "JointTimingProblem",
    "default_box",
    "limit_constraints",
    "validate_waypoints",
]

_Arr = NDArray[np.float64]

#: Default box of every segment duration (s), paper Section 4.2.
DEFAULT_BOX = (0.1, 4.0)
#: Objective value of rows with NaN / inf / non-positive durations.
INVALID_VALUE = 1e12
#: Factor of :func:`default_box`: the upper bound is at least this many times the time a
#: segment needs at the limits when it starts and ends at rest.
BOX_GROWTH = 5.0


def limit_constraints(limits: JointLimits) -> list[Constraint]:
    """The kinematic constraints of ``limits`` (:meth:`JointLimits.constraints`)."""
    return limits.constraints()


def default_box(
    waypoints: ArrayLike, limits: JointLimits, lower: float = 0.1, upper: float = 4.0
) -> _Arr:
    """``(N-1, 2)`` duration box: ``[lower, max(upper, 5 t_i)]`` per segment, ``t_i`` the time
    segment i needs when it starts and ends at rest (the slowest joint: ``3|dx|/v``,
    ``sqrt(6|dx|/a)``, ``cbrt(6|dx|/j)``, the peaks of a rest-to-rest cubic), so that slow
    limits or long moves still have a feasible timing inside the box."""
    w = validate_waypoints(waypoints)
    dx = np.abs(np.diff(w, axis=0))  # (N-1, n)
    need = np.zeros(dx.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        for lim, f in (
            (limits.velocity, lambda d, v: 3.0 * d / v),
            (limits.acceleration, lambda d, a: np.sqrt(6.0 * d / a)),
            (limits.jerk, lambda d, j: np.cbrt(6.0 * d / j)),
        ):
            if lim is not None:
                t = np.where(np.isfinite(lim), f(dx, lim), 0.0)
                need = np.maximum(need, t.max(axis=1))
    up = np.maximum(upper, BOX_GROWTH * need)
    return np.column_stack([np.full(dx.shape[0], float(lower)), up])


def _validate_box(box: ArrayLike, n_seg: int) -> _Arr:
    b = np.asarray(box, dtype=float)
    if b.shape == (2,):
        b = np.tile(b, (n_seg, 1))
    if b.shape != (n_seg, 2):
        raise InputError(
            f"box must be (lower, upper) or a ({n_seg}, 2) array of per-segment bounds (s), "
            f"got shape {b.shape}"
        )
    if not np.all(np.isfinite(b)) or np.any(b[:, 0] <= 0) or np.any(b[:, 0] >= b[:, 1]):
        raise InputError(f"box must satisfy 0 < lower < upper < inf (s), got {b.tolist()}")
    return b


class DurationProblem:
    """The duration problem of the polynomial family through ``(N, n)`` waypoints.

    Parameters
    ----------
    waypoints: ``(N, n)`` joint values at the N points (rad), rows are points; ``(N,)`` for one
        joint.
    limits: :class:`JointLimits` of the n joints (or ``None`` when ``constraints`` says all).
    box: ``(lower, upper)`` of every duration, a ``(N-1, 2)`` array, or ``None`` for
        :func:`default_box` (``[0.1, max(4, 5 t_i)]`` s).
    objective: ``"penalty"`` (the paper's, default), ``"scaled"`` or an :class:`Objective`.
    constraints: extra :class:`Constraint` objects (torque, clearance, ...), evaluated after
        the kinematic ones.
    penalty_base, penalty_scale: of the penalty objective (see
        :mod:`planner.objectives.time_penalty`).

    ``dim = N - 1``; ``bounds`` is the ``(N-1, 2)`` box.
    """

    def __init__(
        self,
        waypoints: ArrayLike,
        limits: JointLimits | None = None,
        box: ArrayLike | None = DEFAULT_BOX,
        objective: str | Objective = "penalty",
        constraints: Sequence[Constraint] = (),
        penalty_base: float | None = None,
        penalty_scale: float = 1e3,
    ) -> None:
        w = validate_waypoints(waypoints)
        n = w.shape[1]
        if limits is not None and not isinstance(limits, JointLimits):
            raise InputError(f"limits must be a JointLimits, got {type(limits).__name__}")
        if limits is not None and limits.n != n:
            raise InputError(f"limits are for {limits.n} joints but waypoints have {n} joints")
        members = (limit_constraints(limits) if limits is not None else []) + list(constraints)
        self.waypoints = w
        self.limits = limits
        self.constraints = ConstraintSet(members)
        if len(self.constraints) and self.constraints.members[0].n != n:
            raise InputError(
                f"constraints are for {self.constraints.members[0].n} joints but waypoints "
                f"have {n} joints"
            )
        if box is None:
            if limits is None:
                raise InputError("box=None (the default box) needs limits")
            self.bounds = default_box(w, limits)
        else:
            self.bounds = _validate_box(box, w.shape[0] - 1)
        if isinstance(objective, str) and objective == "penalty":
            from planner.objectives import PenaltyTime

            self.objective: Objective = PenaltyTime(penalty_base, penalty_scale)
        else:
            self.objective = make_objective(objective)
        self._safe = self.bounds.mean(axis=1)
        self._width = self.bounds[:, 1] - self.bounds[:, 0]

    # ---- shape -----------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of decision variables (N - 1 segment durations)."""
        return int(self.waypoints.shape[0] - 1)

    @property
    def n_segments(self) -> int:
        """N - 1."""
        return self.dim

    @property
    def n_joints(self) -> int:
        """Number of joints the problem covers."""
        return int(self.waypoints.shape[1])

    # ---- core ------------------------------------------------------------------------------
    def _split(self, x: ArrayLike) -> tuple[_Arr, NDArray[np.bool_], bool]:
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != self.dim:
            raise InputError(
                f"timing candidates must have shape (m, {self.dim}) ({self.dim} segment "
                f"durations in s), got {a.shape}"
            )
        if a.size and a.min() > 0.0 and a.max() < np.inf:  # NaN fails both
            return a, np.ones(a.shape[0], dtype=bool), True
        ok = ((a > 0) & (a < np.inf)).all(axis=1)
        return np.where(ok[:, None], a, self._safe), ok, False

    def batch(self, durations: ArrayLike) -> PolyBatch:
        """A :class:`PolyBatch` of valid ``(m, N-1)`` durations (s)."""
        return PolyBatch(self.waypoints, np.atleast_2d(np.asarray(durations, dtype=float)))

    def box_violation(self, durations: _Arr) -> _Arr:
        """``(m,)`` relative distance of the durations outside the box (0 inside)."""
        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        if ((durations >= lb) & (durations <= ub)).all():
            return np.zeros(durations.shape[0])
        out = np.maximum(lb - durations, 0.0) + np.maximum(durations - ub, 0.0)
        return (out / self._width).sum(axis=1)

    def __call__(self, x: ArrayLike) -> _Arr:
        """``(m, N-1)`` durations (s) -> ``(m,)`` objective values."""
        d, ok, all_ok = self._split(x)
        f = self.objective.values(self, self.batch(d))
        return f if all_ok else np.where(ok, f, INVALID_VALUE)

    def decode_batch(self, x: ArrayLike) -> _Arr:
        """``(m, N-1)`` the durations each candidate stands for (s; scaled by the scaled
        objective)."""
        d, ok, all_ok = self._split(x)
        out = self.objective.decode(self, self.batch(d))
        return out if all_ok else np.where(ok[:, None], out, np.nan)

    def decode(self, x: ArrayLike) -> _Arr:
        """``(N-1,)`` the durations one candidate stands for (s)."""
        return self.decode_batch(np.asarray(x, dtype=float).reshape(1, -1))[0]

    def violation(self, x: ArrayLike) -> _Arr:
        """``(m,)`` summed relative violation (constraints + box) of ``(m, N-1)`` durations
        taken as they are (not decoded); 0 iff feasible; inf for invalid rows."""
        d, ok, all_ok = self._split(x)
        v = self.constraints.violation(self.batch(d)) + self.box_violation(d)
        return v if all_ok else np.where(ok, v, np.inf)

    def is_feasible(self, x: ArrayLike) -> NDArray[np.bool_]:
        """``(m,)`` True where the durations are in the box and satisfy every constraint."""
        return self.violation(x) <= 0.0

    def report(self, durations: ArrayLike, include_box: bool = True) -> FeasibilityReport:
        """Every constraint checked on ``(m, N-1)`` (or ``(N-1,)``) durations, per joint
        (``include_box=False``: the box is not part of ``feasible``)."""
        d = np.atleast_2d(np.asarray(durations, dtype=float))
        dd, ok, _ = self._split(d)
        if not ok.all():
            raise InputError(f"durations must be finite and > 0 s, got {d.tolist()}")
        return self.constraints.report(
            self.batch(dd), self.box_violation(dd) if include_box else 0.0
        )

    def trajectory(self, x: ArrayLike, decode: bool = True):
        """The trajectory of one candidate (decoded by the objective unless ``decode=False``)."""
        d = self.decode(x) if decode else np.asarray(x, dtype=float)
        return poly_trajectory(self.waypoints, d)

    def joint_problem(self, joint: int) -> DurationProblem:
        """The same problem for one joint only (its own constraints, the same box and
        objective)."""
        if not (isinstance(joint, (int, np.integer)) and 0 <= joint < self.n_joints):
            raise InputError(f"joint index {joint!r} out of range 0..{self.n_joints - 1}")
        p = object.__new__(DurationProblem)
        p.__dict__.update(self.__dict__)
        p.waypoints = self.waypoints[:, joint : joint + 1]
        p.limits = self.limits.subset(joint) if self.limits is not None else None
        p.constraints = self.constraints.subset([joint])
        return p

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(N={self.waypoints.shape[0]}, n={self.n_joints}, "
            f"objective={self.objective.name!r}, constraints={list(self.constraints.kinds)})"
        )


def poly_trajectory(waypoints: _Arr, durations: _Arr):
    """The polynomial-family trajectory through ``(N, n)`` waypoints with ``(N-1,)`` durations."""
    if waypoints.shape[0] == 4:  # the paper's closed form: the same numbers as round 1
        from planner.trajectory.poly353 import Trajectory353

        return Trajectory353(waypoints, durations)
    return piecewise.PolyTrajectory(waypoints, durations)


class CoupledTimingProblem(DurationProblem):
    """One shared timing for all joints under all joints' limits (the default plan).

    ``CoupledTimingProblem(waypoints (N, n), limits, box=(0.1, 4.0), **kw)``: see
    :class:`DurationProblem`.
    """


class JointTimingProblem(DurationProblem):
    """The per-joint problem (Eq. 8 for one joint) under that joint's limits (Eq. 9).

    ``JointTimingProblem(waypoints_j (N,), limits_1joint, box=(0.1, 4.0), **kw)``.
    """

    def __init__(self, waypoints_j: ArrayLike, limits: JointLimits, box=DEFAULT_BOX, **kw) -> None:
        w = np.asarray(waypoints_j, dtype=float)
        if w.ndim == 2:
            if w.shape[1] != 1:
                raise InputError(
                    f"waypoints_j must have shape (N,) for one joint, got shape {w.shape}"
                )
            w = w[:, 0]
        if w.ndim != 1:
            raise InputError(f"waypoints_j must have shape (N,) for one joint, got {w.shape}")
        super().__init__(w[:, None], limits, box, **kw)

    @classmethod
    def for_joint(  # type: ignore[override]
        cls, waypoints: ArrayLike, limits: JointLimits, joint: int, box=DEFAULT_BOX, **kw
    ) -> JointTimingProblem:
        """The problem of joint ``joint`` of ``(N, n)`` waypoints and n-joint ``limits``."""
        w = validate_waypoints(waypoints)
        if not (isinstance(joint, (int, np.integer)) and 0 <= joint < w.shape[1]):
            raise InputError(f"joint index {joint!r} out of range for waypoints {w.shape}")
        return cls(w[:, joint], limits.subset(joint), box, **kw)
