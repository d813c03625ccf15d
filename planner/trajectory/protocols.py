"""The declared contracts of the trajectory layer (``typing.Protocol``, checked at run time).

* :class:`Trajectory` -- one motion through ``(N, n)`` waypoints: what reports, the dense
  checks (torque, clearance, TCP speed), the animation and trajectory.csv read. Claimed by
  :class:`planner.trajectory.poly353.Trajectory353`,
  :class:`planner.trajectory.piecewise.PolyTrajectory`,
  :class:`planner.trajectory.jerk_limited.JerkLimitedTrajectory` and
  :class:`planner.trajectory.scaled.TimeScaledTrajectory`.
* :class:`CandidateBatch` -- ``m`` candidates of one family, what a
  :class:`planner.constraints.Constraint` reads. Claimed by
  :class:`planner.trajectory.batch.PolyBatch` and
  :class:`planner.trajectory.jerk_limited.TrajectoryBatch`.

``tests/test_protocols.py`` checks every claiming class against these (attributes, shapes and
values against independent numbers). A new family's trajectory and batch type satisfy them and
nothing else changes.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["CandidateBatch", "Trajectory"]

_Arr = NDArray[np.float64]


@runtime_checkable
class Trajectory(Protocol):
    """A motion through ``(N, n)`` waypoints (SI units).

    ``waypoints (N, n)`` rad, ``n_joints``, ``n_waypoints``, ``duration`` s, ``knots (N,)`` s
    (waypoint i is hit at ``knots[i]``), ``segment_durations (N-1,)`` s (``diff(knots)``),
    ``evaluate(t (T,), order 0..3) -> (T, n)``, ``sample(dt) -> Samples(t, q, qd, qdd, qddd)``
    (every knot in the grid), ``peaks() -> Peaks`` (exact ``(n,)`` extrema).
    """

    @property
    def waypoints(self) -> _Arr: ...

    @property
    def n_joints(self) -> int: ...

    @property
    def n_waypoints(self) -> int: ...

    @property
    def duration(self) -> float: ...

    @property
    def knots(self) -> _Arr: ...

    @property
    def segment_durations(self) -> _Arr: ...

    def evaluate(self, t: ArrayLike, order: int = 0) -> _Arr: ...

    def sample(self, dt: float = 0.01) -> Any: ...

    def peaks(self) -> Any: ...


@runtime_checkable
class CandidateBatch(Protocol):
    """``m`` candidate trajectories of ``n`` joints and ``n_pieces`` pieces.

    ``totals (m,)`` s; ``valid (m,)`` bool; ``peaks(which, pos_bounds=None) -> Peaks`` of
    ``(m, n)`` arrays (exact); ``piece_samples(k) -> PieceSamples`` (``t (m, P, k)``, values
    ``(m, P, k, n)``, both piece ends included); ``piece_points(rows, pieces, u) -> (t (r,),
    q (r, n), qd (r, n))`` single points for adaptive refinement.
    """

    m: int
    n: int
    n_pieces: int

    @property
    def totals(self) -> _Arr: ...

    def peaks(self, which: frozenset[str], pos_bounds: Any = None) -> Any: ...

    def piece_samples(self, k: int) -> Any: ...

    def piece_points(self, rows: Any, pieces: Any, u: _Arr) -> tuple[_Arr, _Arr, _Arr]: ...
