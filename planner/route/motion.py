"""Certified straight-line motions in joint space, for the route search.

A configuration is *valid* when the project's :class:`planner.kinematics.collision.
CollisionChecker` finds every checked pair at least its required distance apart (the task's
margin for robot-obstacle pairs, 0 for self pairs): ``clearance(q) >= 0``.

A straight joint motion ``q(s) = q_a + s (q_b - q_a)``, ``s in [0, 1]``, is certified with the
checker's lever arms (docs/collisions.md, "The certified sampling bound"): every point of a
geometry moves at most ``sum_j |dq_j| L_j`` when the joints move by ``dq``, so a pair's distance
changes at most by ``sweep = max_p sum_j |q_b - q_a|_j W[p, j]`` (m) over the whole motion, and

    clearance(q(s)) >= max(c_a - s sweep, c_b - (1 - s) sweep) >= (c_a + c_b - sweep) / 2.

The motion is safe when ``c_a + c_b >= sweep`` (a step whose swept-distance bound is below the
clearance at its ends); else it is bisected (all failing halves of one round in one batched
:meth:`CollisionChecker.min_distance` call) until every piece is certified, a sample is
invalid, or a piece's sweep falls below :data:`MIN_SWEEP_M` without being certified (then the
motion is refused: it grazes the margin). No fixed resolution is involved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = ["MIN_SWEEP_M", "MotionCheck", "MotionChecker"]

_Arr = NDArray[np.float64]

#: A piece whose swept-distance bound is below this (m) and still not certified is refused.
MIN_SWEEP_M = 1e-5
#: Most configurations one motion check may evaluate before it refuses the motion.
MAX_CHECKS = 20000


@dataclass(frozen=True, eq=False)
class MotionCheck:
    """The result of one certified straight-line check.

    Attributes:
        valid: the motion keeps ``clearance >= 0`` at every point (certified), or not.
        lower_bound: certified lower bound (m) of the clearance over the motion when ``valid``;
            else the smallest sampled clearance (< 0 if a sample is invalid).
        n_checks: configurations evaluated.
        worst_s: path parameter in [0, 1] of the smallest sampled clearance.
    """

    valid: bool
    lower_bound: float
    n_checks: int
    worst_s: float


class MotionChecker:
    """State validity and certified straight-line motions for one collision checker.

    Args:
        checker: a :class:`planner.kinematics.collision.CollisionChecker` (its ``margin`` is
            the task's margin; ``required`` holds it per pair).
        buffer: extra distance (m, >= 0) asked beyond the required one: a state is valid when
            ``clearance >= buffer``; every clearance this object returns has it subtracted.

    Attributes:
        n_states: configurations evaluated so far (a counter for the reports).
    """

    def __init__(self, checker: object, buffer: float = 0.0) -> None:
        if not (np.isfinite(buffer) and buffer >= 0):
            raise InputError(f"buffer = {buffer!r}; expected a distance >= 0 m")
        self.checker = checker
        self.buffer = float(buffer)
        self.nq = int(checker.nq)  # type: ignore[attr-defined]
        self.n_states = 0

    # ---- states --------------------------------------------------------------------------
    def clearance(self, Q: ArrayLike) -> _Arr:
        """``(T,)`` smallest ``distance - required - buffer`` (m) at the configurations
        ``Q (T, nq)`` (exact coal values where anything is close, capsule lower bounds far
        away)."""
        Qa = np.atleast_2d(np.asarray(Q, dtype=float))
        if Qa.shape[1] != self.nq:
            raise InputError(f"Q must have shape (T, {self.nq}), got {np.shape(Q)}")
        self.n_states += Qa.shape[0]
        c = np.asarray(self.checker.min_distance(Qa).clearance, dtype=float)  # type: ignore[attr-defined]
        return c - self.buffer

    def is_valid(self, q: ArrayLike) -> bool:
        """``clearance(q) >= 0``: the margin (and the buffer) kept, no self contact."""
        return bool(self.clearance(q)[0] >= 0.0)

    def sweep(self, dq: ArrayLike) -> _Arr:
        """``(...,)`` bound (m) on how far any pair's distance changes over a straight joint
        step ``dq (..., nq)``: ``max_p sum_j |dq_j| W[p, j]``."""
        S = self.checker.point_speed_bounds(np.abs(np.asarray(dq, dtype=float)))  # type: ignore[attr-defined]
        return np.asarray(S, dtype=float).max(axis=-1)

    # ---- motions -------------------------------------------------------------------------
    def check_motion(
        self,
        qa: ArrayLike,
        qb: ArrayLike,
        ca: float | None = None,
        cb: float | None = None,
        certify: bool = False,
    ) -> MotionCheck:
        """Certify the straight joint motion ``qa -> qb`` (module docstring).

        Args:
            qa, qb: ``(nq,)`` end configurations (rad).
            ca, cb: their clearances if known (m).
            certify: also return the certified lower bound over the motion (keeps bisecting
                pieces whose bound is below half the end clearance, to within 1 mm); without
                it the check stops as soon as every piece is proven safe.
        """
        a = np.asarray(qa, dtype=float).reshape(self.nq)
        b = np.asarray(qb, dtype=float).reshape(self.nq)
        n = 0
        if ca is None or cb is None:
            c = self.clearance(np.stack([a, b]))
            n += 2
            ca, cb = float(c[0]), float(c[1])
        worst, worst_s = min((ca, 0.0), (cb, 1.0))
        if worst < 0.0:
            return MotionCheck(False, worst, n, worst_s)
        # pieces as arrays: parameters s0 < s1 and the clearances there
        s0, s1 = np.array([0.0]), np.array([1.0])
        c0, c1 = np.array([ca]), np.array([cb])
        full = self.sweep(b - a)
        bounds: list[float] = []
        while s0.size:
            sw = full * (s1 - s0)
            lb = (c0 + c1 - sw) / 2.0
            lb = np.minimum(lb, np.minimum(c0, c1))
            ok = lb >= 0.0
            if certify:  # refine until the bound is within 1 mm of the ends' clearance
                ok &= (sw <= 2e-3) | (lb >= np.minimum(c0, c1) - 1e-3)
            bounds.extend(lb[ok].tolist())
            todo = ~ok
            if not todo.any():
                break
            if np.any(sw[todo] < MIN_SWEEP_M) and not certify:
                return MotionCheck(False, float(min(c0.min(), c1.min())), n, worst_s)
            if certify:
                tiny = todo & (sw < MIN_SWEEP_M)
                if tiny.any():
                    if np.any(lb[tiny] < 0.0):
                        return MotionCheck(False, float(lb[tiny].min()), n, worst_s)
                    bounds.extend(lb[tiny].tolist())
                    todo &= ~tiny
            if n > MAX_CHECKS:
                return MotionCheck(False, float(min(c0.min(), c1.min())), n, worst_s)
            s0, s1, c0, c1 = s0[todo], s1[todo], c0[todo], c1[todo]
            sm = (s0 + s1) / 2.0
            cm = self.clearance(a[None, :] + sm[:, None] * (b - a)[None, :])
            n += sm.size
            k = int(np.argmin(cm))
            if cm[k] < worst:
                worst, worst_s = float(cm[k]), float(sm[k])
            if cm[k] < 0.0:
                return MotionCheck(False, float(cm[k]), n, float(sm[k]))
            s0, s1 = np.concatenate([s0, sm]), np.concatenate([sm, s1])
            c0, c1 = np.concatenate([c0, cm]), np.concatenate([cm, c1])
        return MotionCheck(True, float(min(bounds)) if bounds else worst, n, worst_s)

    def path_valid(self, P: ArrayLike) -> bool:
        """Every edge of the polyline ``P (K, nq)`` is a certified motion."""
        Pa = np.asarray(P, dtype=float)
        c = self.clearance(Pa)
        return all(
            self.check_motion(Pa[i], Pa[i + 1], c[i], c[i + 1]).valid
            for i in range(Pa.shape[0] - 1)
        )
