"""Joint synchronisation and the manual baseline.

* :func:`synchronize_max` -- the paper's: per segment the maximum of the per-joint optima. Not
  guaranteed feasible (a longer segment can raise another joint's quintic peak); it is
  re-checked for every joint and reported.
* The coupled problem (:class:`planner.timing.CoupledTimingProblem`, one shared timing under all
  joints' limits) is feasible by construction and never slower than a feasible max-synchronised
  result (which is one of its candidates): the default plan.
* :func:`manual_baseline` -- a hand-picked timing (the paper's ``(4, 4, 4)`` s, Figure 2; 4 s
  per segment for any N), checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.timing.problem import (
    DEFAULT_BOX,
    CoupledTimingProblem,
    FeasibilityReport,
    JointTimingProblem,
    validate_waypoints,
)

__all__ = ["SyncResult", "check_timing", "manual_baseline", "per_joint_optima", "synchronize_max"]

_Arr = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SyncResult:
    """A shared timing checked for every joint.

    ``durations`` ``(N-1,)`` (s), ``total_s``, ``feasible`` (all joints, all limits; the box is
    not part of it) and the per-joint :class:`FeasibilityReport` (batch of one).
    """

    durations: _Arr
    total_s: float
    feasible: bool
    report: FeasibilityReport


def _durations(d: ArrayLike, n_seg: int, name: str) -> _Arr:
    a = np.asarray(d, dtype=float).reshape(-1)
    if a.shape != (n_seg,):
        raise InputError(
            f"{name} must have {n_seg} values (one per segment, s), got {np.shape(d)}"
        )
    if not np.all(np.isfinite(a) & (a > 0)):
        raise InputError(f"{name} must be finite and > 0 s, got {a.tolist()}")
    return a


def check_timing(waypoints: ArrayLike, limits: JointLimits, durations: ArrayLike) -> SyncResult:
    """Check one shared timing ``(N-1,)`` (s) against every joint's limits (no box)."""
    w = validate_waypoints(waypoints)
    d = _durations(durations, w.shape[0] - 1, "durations")
    rep = CoupledTimingProblem(w, limits).report(d[None, :], include_box=False)
    return SyncResult(d.copy(), float(d.sum()), bool(rep.feasible[0]), rep)


def synchronize_max(
    per_joint_durations: ArrayLike, waypoints: ArrayLike, limits: JointLimits
) -> SyncResult:
    """The paper's synchronisation: per segment the maximum over the joints' optima.

    ``per_joint_durations`` ``(n, N-1)`` (s), ``waypoints`` ``(N, n)`` (rad), ``limits`` of the
    n joints. Re-checked for EVERY joint: ``feasible`` says whether all limits hold.
    """
    w = validate_waypoints(waypoints)
    d = np.asarray(per_joint_durations, dtype=float)
    if d.shape != (w.shape[1], w.shape[0] - 1):
        raise InputError(
            f"per_joint_durations must have shape ({w.shape[1]}, {w.shape[0] - 1}) (joints x "
            f"segments, s), got shape {d.shape}"
        )
    return check_timing(w, limits, d.max(axis=0))


def manual_baseline(
    waypoints: ArrayLike, limits: JointLimits, durations: ArrayLike | None = None
) -> SyncResult:
    """A hand-picked timing, checked: ``durations`` ``(N-1,)`` s (default 4 s per segment: the
    paper's ``(4, 4, 4)``, 12 s, Figure 2)."""
    w = validate_waypoints(waypoints)
    n_seg = w.shape[0] - 1
    d = np.full(n_seg, 4.0) if durations is None else durations
    return check_timing(w, limits, _durations(d, n_seg, "manual durations"))


def per_joint_optima(
    waypoints: ArrayLike, limits: JointLimits, box: ArrayLike = DEFAULT_BOX, **kw
) -> list:
    """:func:`planner.timing.reference_optimum` of every joint's :class:`JointTimingProblem`
    (list of n :class:`planner.timing.ReferenceResult`)."""
    from planner.timing.reference import reference_optimum

    w = validate_waypoints(waypoints)
    return [
        reference_optimum(JointTimingProblem.for_joint(w, limits, j, box), **kw)
        for j in range(w.shape[1])
    ]
