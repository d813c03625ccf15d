"""The time-optimal timing problem of the paper (Section 2.3, Eqs. 8-9) as vectorised objectives.

Decision variables: the three segment durations ``(t1, t2, t3)`` (s) inside a box (default
``[0.1, 4]`` s each). An objective takes an ``(m, 3)`` array and returns ``m`` values, so any
optimizer of :mod:`planner.optimize` can minimise it.

Penalty (the paper's "large penalty", Section 4.2 step 4, made graded)::

    f(t) = t1 + t2 + t3                                   if every limit holds and t is in the box
    f(t) = t1 + t2 + t3 + P0 + P1 * min(v(t), 1e6)        otherwise

with ``P0 = 1e3`` and ``P1 = 1e3`` by default, and ``v(t)`` the summed RELATIVE violation:
over joints and limits, ``excess / limit`` (position excess over the range width), plus the
relative distance outside the box. Any infeasible value is > 1000 s, far above any feasible
total (at most 12 s in the default box), yet it decreases smoothly as the candidate approaches
the feasible set, so a search that starts in an infeasible region can climb out. Rows with NaN,
inf or non-positive durations get the finite value ``1e12`` (never NaN).

Two synchronisations of the joints:

* :func:`synchronize_max` — the paper's: per segment the maximum of the per-joint optima. Not
  guaranteed feasible (a longer segment can raise another joint's quintic peak); it is
  re-checked for every joint and reported.
* :class:`CoupledTimingProblem` — one shared ``(t1, t2, t3)`` under all joints' limits at once.
  Its optimum is feasible by construction and never slower than a feasible max-synchronised
  result (which is one of its candidates): the default plan.

:func:`reference_optimum` is a deterministic global solver for these small 3-D problems (dense
grid, vectorised pattern search from the best distinct cells, SLSQP polish with a feasibility
back-off), used to report every metaheuristic's gap to the optimum. If no timing in the box is
feasible it says so (``feasible=False``, the smallest violation found) and its ``durations`` are
NaN: an infeasible timing is never returned as a plan; :func:`solve_or_raise` raises
:class:`planner.errors.InfeasibleError` instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize as _sp_minimize

from planner.errors import InfeasibleError, InputError
from planner.trajectory.limits import (
    FeasibilityReport,
    JointLimits,
    _cubic_candidates,
    _peaks,
    _peaks_batched,
    _quadratic_candidates,
    check_feasibility,
)
from planner.trajectory.poly353 import (
    quintic_normalized,
    validate_durations,
    validate_waypoints,
)

__all__ = [
    "JointTimingProblem",
    "CoupledTimingProblem",
    "SyncResult",
    "ReferenceResult",
    "synchronize_max",
    "reference_optimum",
    "solve_or_raise",
    "manual_baseline",
    "per_joint_optima",
    "DEFAULT_BOX",
    "INVALID_VALUE",
]

_Arr = NDArray[np.float64]

#: Default box of every segment duration (s), paper Section 4.2.
DEFAULT_BOX = (0.1, 4.0)
#: Objective value of rows with NaN / inf / non-positive durations.
INVALID_VALUE = 1e12
_VIOLATION_CAP = 1e6


def _validate_box(box) -> _Arr:
    b = np.asarray(box, dtype=float)
    if b.shape == (2,):
        b = np.tile(b, (3, 1))
    if b.shape != (3, 2):
        raise InputError(f"box must be (lower, upper) or a (3, 2) array (s), got shape {b.shape}")
    if not np.all(np.isfinite(b)) or np.any(b[:, 0] <= 0) or np.any(b[:, 0] >= b[:, 1]):
        raise InputError(f"box must satisfy 0 < lower < upper < inf (s), got {b.tolist()}")
    return b


class _TimingProblem:
    """Shared machinery of the per-joint and the coupled problems."""

    def __init__(
        self,
        waypoints: _Arr,
        limits: JointLimits,
        box,
        penalty_base: float,
        penalty_scale: float,
    ) -> None:
        if not isinstance(limits, JointLimits):
            raise InputError(f"limits must be a JointLimits, got {type(limits).__name__}")
        n = waypoints.shape[1]
        if limits.n != n:
            raise InputError(f"limits are for {limits.n} joints but waypoints have {n} joints")
        if not (math.isfinite(penalty_base) and penalty_base > 0):
            raise InputError(f"penalty_base must be finite and > 0, got {penalty_base!r}")
        if not (math.isfinite(penalty_scale) and penalty_scale > 0):
            raise InputError(f"penalty_scale must be finite and > 0, got {penalty_scale!r}")
        self.waypoints = waypoints  # (4, n)
        self.limits = limits
        #: ``(3, 2)`` array of (lower, upper) bounds of (t1, t2, t3) in s.
        self.bounds = _validate_box(box)
        self.penalty_base = float(penalty_base)
        self.penalty_scale = float(penalty_scale)
        self._x = waypoints.T.copy()  # (n, 4)
        self._which = set(limits.limited)
        lo = limits.lower if limits.lower is not None else np.full(n, -np.inf)
        up = limits.upper if limits.upper is not None else np.full(n, np.inf)
        self._pos = (lo, up)
        span = up - lo
        self._span = np.where(np.isfinite(span) & (span > 0), span, 1.0)
        self._safe = self.bounds.mean(axis=1)
        self._width = self.bounds[:, 1] - self.bounds[:, 0]

    @property
    def dim(self) -> int:
        """Number of decision variables (3)."""
        return 3

    @property
    def n_joints(self) -> int:
        """Number of joints the problem covers."""
        return self._x.shape[0]

    # ---- core -------------------------------------------------------------------------------
    def _limit_violation(self, t: _Arr) -> _Arr:
        """Summed relative limit violation ``(m,)`` for valid ``(m, 3)`` durations."""
        lim = self.limits
        pk = _peaks_batched(self._x, t[:, None, :], self._which, False, self._pos)
        v = np.zeros(t.shape[0])
        if pk.qd is not None:
            v = v + (np.maximum(pk.qd - lim.velocity, 0.0) / lim.velocity).sum(axis=1)
        if pk.qdd is not None:
            v = v + (np.maximum(pk.qdd - lim.acceleration, 0.0) / lim.acceleration).sum(axis=1)
        if pk.qddd is not None:
            v = v + (np.maximum(pk.qddd - lim.jerk, 0.0) / lim.jerk).sum(axis=1)
        if pk.q_min is not None:
            lo, up = self._pos
            ex = np.maximum(np.maximum(lo - pk.q_min, pk.q_max - up), 0.0)
            v = v + (ex / self._span).sum(axis=1)
        return v

    def _split(self, x: ArrayLike) -> tuple[_Arr, NDArray[np.bool_], bool]:
        """Candidates as ``(m, 3)``; invalid rows (NaN, inf, <= 0) replaced by the box centre."""
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != 3:
            raise InputError(
                f"timing candidates must have shape (m, 3) (t1, t2, t3 in s), got {a.shape}"
            )
        good = (a > 0) & (a < np.inf)  # False for NaN too
        if good.all():
            return a, good[:, 0], True
        ok = good.all(axis=1)
        return np.where(ok[:, None], a, self._safe), ok, False

    def _violation(self, t: _Arr) -> _Arr:
        v = self._limit_violation(t)
        lb, ub = self.bounds[:, 0], self.bounds[:, 1]
        if not ((t >= lb) & (t <= ub)).all():
            v = v + ((np.maximum(lb - t, 0.0) + np.maximum(t - ub, 0.0)) / self._width).sum(1)
        return v

    def violation(self, x: ArrayLike) -> _Arr:
        """``(m,)`` summed relative violation (limits + box) of ``(m, 3)`` candidates; 0 iff
        feasible; inf for invalid rows."""
        t, ok, all_ok = self._split(x)
        v = self._violation(t)
        return v if all_ok else np.where(ok, v, np.inf)

    def __call__(self, x: ArrayLike) -> _Arr:
        """Penalised objective: ``(m, 3)`` durations (s) -> ``(m,)`` values (see module doc)."""
        t, ok, all_ok = self._split(x)
        v = self._violation(t)
        total = t.sum(axis=1)
        pen = (self.penalty_base + total) + self.penalty_scale * np.minimum(v, _VIOLATION_CAP)
        f = np.where(v > 0.0, pen, total)
        return f if all_ok else np.where(ok, f, INVALID_VALUE)

    def is_feasible(self, x: ArrayLike) -> NDArray[np.bool_]:
        """``(m,)`` True where the candidate is inside the box and satisfies every limit."""
        return self.violation(x) <= 0.0

    def report(self, durations: ArrayLike) -> FeasibilityReport:
        """Full :class:`FeasibilityReport` (per joint and limit) of ``(m, 3)`` durations."""
        d = validate_durations(durations)
        d = d[None, :] if d.ndim == 1 else d
        return check_feasibility(self.waypoints, d, self.limits)


class JointTimingProblem(_TimingProblem):
    """Per-joint time-optimal problem (Eq. 8 for one joint) under that joint's limits (Eq. 9).

    Parameters
    ----------
    waypoints_j: ``(4,)`` the joint's values at the four points (rad).
    limits: :class:`JointLimits` of that one joint (``n == 1``).
    box: ``(lower, upper)`` of every duration, or a ``(3, 2)`` array (s).
    penalty_base, penalty_scale: ``P0``, ``P1`` of the penalty (see the module docstring).

    Calling it on ``(m, 3)`` durations returns ``(m,)`` penalised totals; ``bounds`` is the
    ``(3, 2)`` box.
    """

    def __init__(
        self,
        waypoints_j: ArrayLike,
        limits: JointLimits,
        box=DEFAULT_BOX,
        penalty_base: float = 1e3,
        penalty_scale: float = 1e3,
    ) -> None:
        w = validate_waypoints(waypoints_j, "waypoints_j")
        if w.ndim == 2:
            if w.shape[1] != 1:
                raise InputError(
                    f"waypoints_j must have shape (4,) for one joint, got shape {w.shape}"
                )
            w = w[:, 0]
        super().__init__(w[:, None], limits, box, penalty_base, penalty_scale)

    @classmethod
    def for_joint(
        cls, waypoints: ArrayLike, limits: JointLimits, joint: int, box=DEFAULT_BOX, **kw
    ) -> JointTimingProblem:
        """The problem of joint ``joint`` of ``(4, n)`` waypoints and n-joint ``limits``."""
        w = validate_waypoints(waypoints)
        if w.ndim != 2 or not (0 <= joint < w.shape[1]):
            raise InputError(f"joint index {joint!r} out of range for waypoints {w.shape}")
        return cls(w[:, joint], limits.subset(joint), box, **kw)

    def __repr__(self) -> str:
        w = self.waypoints[:, 0].tolist()
        return f"JointTimingProblem(waypoints={w}, box={self.bounds[0].tolist()})"


class CoupledTimingProblem(_TimingProblem):
    """One shared ``(t1, t2, t3)`` for all joints under all joints' limits.

    Parameters: ``waypoints`` ``(4, n)`` (rad), ``limits`` of the n joints, ``box`` and penalty
    as for :class:`JointTimingProblem`.
    """

    def __init__(
        self,
        waypoints: ArrayLike,
        limits: JointLimits,
        box=DEFAULT_BOX,
        penalty_base: float = 1e3,
        penalty_scale: float = 1e3,
    ) -> None:
        w = validate_waypoints(waypoints)
        if w.ndim == 1:
            w = w[:, None]
        super().__init__(w, limits, box, penalty_base, penalty_scale)

    def __repr__(self) -> str:
        return f"CoupledTimingProblem(n={self.n_joints}, box={self.bounds[0].tolist()})"


# --------------------------------------------------------------------------------------------
# Synchronisation and baseline
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SyncResult:
    """A shared timing checked for every joint.

    ``durations`` ``(3,)`` (s), ``total_s``, ``feasible`` (all joints, all limits) and the full
    per-joint :class:`FeasibilityReport` (batch of one).
    """

    durations: _Arr
    total_s: float
    feasible: bool
    report: FeasibilityReport


def _checked(durations: _Arr, waypoints: _Arr, limits: JointLimits) -> SyncResult:
    rep = check_feasibility(waypoints, durations[None, :], limits)
    return SyncResult(
        durations=durations.copy(),
        total_s=float(durations.sum()),
        feasible=bool(rep.feasible[0]),
        report=rep,
    )


def synchronize_max(
    per_joint_durations: ArrayLike, waypoints: ArrayLike, limits: JointLimits
) -> SyncResult:
    """The paper's synchronisation: per segment the maximum over the joints' optima.

    Parameters: ``per_joint_durations`` ``(n, 3)`` (s), ``waypoints`` ``(4, n)`` (rad),
    ``limits`` of the n joints. The result is re-checked for EVERY joint: ``feasible`` says
    whether it satisfies all limits, ``report`` has each joint's excesses.
    """
    d = validate_durations(per_joint_durations, "per_joint_durations")
    w = validate_waypoints(waypoints)
    w = w[:, None] if w.ndim == 1 else w
    if d.ndim != 2 or d.shape[0] != w.shape[1]:
        raise InputError(
            f"per_joint_durations must have shape ({w.shape[1]}, 3), got shape {d.shape}"
        )
    return _checked(d.max(axis=0), w, limits)


def manual_baseline(
    waypoints: ArrayLike, limits: JointLimits, durations: ArrayLike = (4.0, 4.0, 4.0)
) -> SyncResult:
    """The paper's manual timing (Figure 2): ``t = (4, 4, 4)`` s, 12 s in all, checked."""
    d = validate_durations(durations).reshape(-1)
    if d.shape != (3,):
        raise InputError(f"durations must have shape (3,), got {np.shape(durations)}")
    w = validate_waypoints(waypoints)
    w = w[:, None] if w.ndim == 1 else w
    return _checked(d, w, limits)


# --------------------------------------------------------------------------------------------
# Reference (global) solver
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ReferenceResult:
    """Result of :func:`reference_optimum`.

    ``durations`` ``(3,)`` (s) and ``total_s`` of the best feasible timing, or NaN when nothing in
    the box is feasible (then ``feasible`` is False and ``durations`` must not be used);
    ``min_violation`` the smallest summed relative violation found (0 when feasible);
    ``least_violating`` ``(3,)`` the candidate with that violation (a diagnostic, not a plan);
    ``nfev`` the number of candidate evaluations.
    """

    durations: _Arr
    total_s: float
    feasible: bool
    min_violation: float
    least_violating: _Arr
    nfev: int


_OFFSETS = np.array(
    [
        (i, j, k)
        for i in (-1, 0, 1)
        for j in (-1, 0, 1)
        for k in (-1, 0, 1)
        if (i, j, k) != (0, 0, 0)
    ],
    dtype=float,
)


def _pick_seeds(pts: _Arr, f: _Arr, k: int, min_dist: float) -> _Arr:
    order = np.argsort(f, kind="stable")
    chosen: list[int] = []
    for i in order:
        if all(np.max(np.abs(pts[i] - pts[j])) >= min_dist for j in chosen):
            chosen.append(int(i))
            if len(chosen) == k:
                break
    return pts[chosen]


def _slacks(problem: _TimingProblem, t: _Arr) -> _Arr:
    """Signed relative slacks of every joint and limit, one entry per CANDIDATE peak (>= 0 ok).

    Each critical point of each piece is its own smooth constraint (a max over them would be
    non-smooth where two peaks are equal, which is typical at the optimum and stalls SLSQP).
    """
    lim = problem.limits
    x = problem._x
    t1, t2, t3 = (np.full(x.shape[0], float(v)) for v in t)
    b0, b1, b2, b3, b4, b5 = quintic_normalized(x, t1, t2, t3)
    ad1 = np.abs(x[:, 1] - x[:, 0])
    ad3 = np.abs(x[:, 3] - x[:, 2])
    h = t2
    out = []
    s_acc = _quadratic_candidates(60.0 * b5, 24.0 * b4, 6.0 * b3)
    if lim.velocity is not None:
        s = np.concatenate([_cubic_candidates(20.0 * b5, 12.0 * b4, 6.0 * b3, 2.0 * b2), s_acc])
        v = np.abs(b1 + (2.0 * b2 + (3.0 * b3 + (4.0 * b4 + 5.0 * b5 * s) * s) * s) * s) / h
        peaks = np.concatenate([(3.0 * ad1 / t1)[None], (3.0 * ad3 / t3)[None], v])
        out.append(((lim.velocity - peaks) / lim.velocity).ravel())
    if lim.acceleration is not None:
        s = s_acc
        a = np.abs(2.0 * b2 + (6.0 * b3 + (12.0 * b4 + 20.0 * b5 * s) * s) * s) / (h * h)
        peaks = np.concatenate([(6.0 * ad1 / t1**2)[None], (6.0 * ad3 / t3**2)[None], a])
        out.append(((lim.acceleration - peaks) / lim.acceleration).ravel())
    if lim.jerk is not None:
        pk = _peaks(x, t1[None], t2[None], t3[None], {"qddd"}, True)
        out.append(((lim.jerk - pk.qddd[0].T) / lim.jerk).ravel())
    if "q" in problem._which:
        pk = _peaks(x, t1[None], t2[None], t3[None], {"q"}, False)
        lo, up = problem._pos
        out.append(((pk.q_min[0] - lo) / problem._span).ravel())
        out.append(((up - pk.q_max[0]) / problem._span).ravel())
    sl = np.concatenate(out) if out else np.zeros(1)
    return np.where(np.isfinite(sl), sl, 1.0)


def reference_optimum(
    problem: _TimingProblem,
    grid: int = 24,
    n_seeds: int = 6,
    xtol: float = 1e-9,
    max_iter: int = 300,
    polish: bool = True,
) -> ReferenceResult:
    """Deterministic global minimum of a timing problem over its box.

    1. Evaluate a ``grid^3`` lattice over the box (vectorised exact checks).
    2. From the ``n_seeds`` best lattice points that are at least two cells apart, run a
       vectorised pattern search (26-point stencil, step halved on failure) on the penalised
       objective, so infeasible seeds move toward the feasible set.
    3. Polish the best feasible point with SLSQP on the smooth slacks; accept the polished point
       only if it is feasible (back off toward the pattern-search point otherwise) and better.

    Returns a :class:`ReferenceResult`; when no candidate is feasible, ``feasible`` is False,
    ``durations`` NaN and ``min_violation`` the smallest violation found.
    """
    if not isinstance(problem, _TimingProblem):
        raise InputError(f"problem must be a timing problem, got {type(problem).__name__}")
    if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)) or not 2 <= grid <= 100:
        raise InputError(
            f"grid must be an integer from 2 to 100 (lattice points per axis), got {grid!r}"
        )
    b = problem.bounds
    lb, ub = b[:, 0], b[:, 1]
    axes = [np.linspace(lb[i], ub[i], grid) for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    f = problem(pts)
    nfev = len(pts)
    cell = (ub - lb) / (grid - 1)
    seeds = _pick_seeds(pts, f, n_seeds, 2.0 * cell.max() - 1e-12)
    fs = problem(seeds)
    h = np.tile(cell, (len(seeds), 1))
    for _ in range(max_iter):
        active = h.max(axis=1) > xtol
        if not active.any():
            break
        cand = seeds[:, None, :] + h[:, None, :] * _OFFSETS[None, :, :]
        cand = np.clip(cand, lb, ub)
        fc = problem(cand.reshape(-1, 3)).reshape(len(seeds), -1)
        nfev += fc.size
        j = np.argmin(fc, axis=1)
        best = fc[np.arange(len(seeds)), j]
        improve = (best < fs) & active
        seeds = np.where(improve[:, None], cand[np.arange(len(seeds)), j], seeds)
        fs = np.where(improve, best, fs)
        h = np.where((~improve & active)[:, None], 0.5 * h, h)
    i = int(np.argmin(fs))
    x = seeds[i].copy()
    fx = float(fs[i])
    viol = problem.violation(x[None, :])[0]
    if viol > 0:
        v_all = problem.violation(seeds)
        k = int(np.argmin(v_all))
        return ReferenceResult(
            durations=np.full(3, np.nan),
            total_s=math.nan,
            feasible=False,
            min_violation=float(v_all[k]),
            least_violating=seeds[k].copy(),
            nfev=nfev,
        )
    x = _robust(problem, x)
    fx = float(problem(x[None, :])[0])
    if polish:
        x, fx, extra = _polish(problem, x, fx)
        nfev += extra
    return ReferenceResult(
        durations=x,
        total_s=float(x.sum()),
        feasible=True,
        min_violation=0.0,
        least_violating=x.copy(),
        nfev=nfev,
    )


def _polish(problem: _TimingProblem, x: _Arr, fx: float) -> tuple[_Arr, float, int]:
    """SLSQP on ``min sum(t)`` s.t. slacks >= 0 inside the box; keep only feasible gains."""
    nfev = 0
    try:
        res = _sp_minimize(
            lambda t: float(np.sum(t)),
            x,
            jac=lambda t: np.ones(3),
            method="SLSQP",
            bounds=[tuple(r) for r in problem.bounds],
            constraints=[{"type": "ineq", "fun": lambda t: _slacks(problem, np.asarray(t))}],
            options={"ftol": 1e-13, "maxiter": 200},
        )
        nfev += int(getattr(res, "nfev", 0)) * 4
        xs = np.clip(np.asarray(res.x, dtype=float), problem.bounds[:, 0], problem.bounds[:, 1])
    except (ValueError, ArithmeticError):  # pragma: no cover - SLSQP numerical failure
        return x, fx, nfev
    if not np.all(np.isfinite(xs)):
        return x, fx, nfev
    # back off along the segment x -> xs to the last feasible point (x itself is feasible)
    lam_lo, lam_hi = 0.0, 1.0
    for _ in range(13):  # resolution 16^-13 of the segment
        lams = np.linspace(lam_lo, lam_hi, 17)
        pts = x[None, :] + lams[:, None] * (xs - x)[None, :]
        ok = problem.is_feasible(pts)
        nfev += len(lams)
        if ok[-1]:
            lam_lo = lams[-1]
            break
        last = int(np.nonzero(ok)[0].max()) if ok.any() else 0
        lam_lo, lam_hi = lams[last], lams[min(last + 1, len(lams) - 1)]
    xb = _robust(problem, x + lam_lo * (xs - x))
    fb = float(problem(xb[None, :])[0])
    nfev += 2
    if problem.is_feasible(xb[None, :])[0] and fb < fx:
        return xb, fb, nfev
    return x, fx, nfev


_ROBUST = 1e-11


def _robust(problem: _TimingProblem, x: _Arr) -> _Arr:
    """Stretch ``x`` uniformly by ``1 + 1e-11`` (inside the box) when that stays feasible.

    Scaling all durations by ``alpha`` divides the velocity, acceleration and jerk peaks by
    ``alpha``, ``alpha^2``, ``alpha^3`` and leaves positions unchanged, so the stretched point
    keeps a relative margin of ~1e-11 on every active derivative limit: its feasibility no
    longer depends on last-bit rounding (which differs between batch sizes).
    """
    xr = np.minimum(x * (1.0 + _ROBUST), problem.bounds[:, 1])
    return xr if problem.is_feasible(xr[None, :])[0] else x


def solve_or_raise(problem: _TimingProblem, **kw) -> ReferenceResult:
    """:func:`reference_optimum`, raising :class:`planner.errors.InfeasibleError` when no timing
    in the box is feasible (the message gives the smallest violation and where it was found)."""
    res = reference_optimum(problem, **kw)
    if not res.feasible:
        raise InfeasibleError(
            f"no timing in the box {problem.bounds.tolist()} s satisfies the limits; smallest "
            f"relative violation {res.min_violation:.6g} at t = {res.least_violating.tolist()} s"
        )
    return res


def per_joint_optima(
    waypoints: ArrayLike, limits: JointLimits, box=DEFAULT_BOX, **kw
) -> list[ReferenceResult]:
    """:func:`reference_optimum` of every joint's :class:`JointTimingProblem` (list of n)."""
    w = validate_waypoints(waypoints)
    w = w[:, None] if w.ndim == 1 else w
    return [
        reference_optimum(JointTimingProblem.for_joint(w, limits, j, box), **kw)
        for j in range(w.shape[1])
    ]
