"""Route blocked segments: OMPL finds via points, the families time the new waypoint set.

:func:`route_waypoints` takes the user's waypoints and the segments to route, and returns the
waypoints with the added via points (:class:`RouteResult`): for each segment,
:func:`planner.route.search.search_path` (OMPL, certified motions, first with a clearance
buffer of :attr:`RouteSettings.buffer_m` beyond the margin so that the curves have room to bend,
then without), then :func:`planner.route.via.choose_vias` (the fewest via points that keep the
margin under both families' curves). :func:`blocked_segments` names the segments whose
straight joint line breaks the margin (certified check): the 3-5-...-5-3 family's end pieces
are straight in joint space for every timing, so for them this proves the segment blocked.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError
from planner.route.motion import MotionCheck, MotionChecker
from planner.route.search import PLANNERS, NoPathError, SearchResult, search_path
from planner.route.via import CurveCheck, Curves, choose_vias

__all__ = [
    "DEFAULT_BUDGET_S",
    "RouteError",
    "RouteResult",
    "RouteSettings",
    "SegmentRoute",
    "blocked_segments",
    "route_waypoints",
    "straight_clearance",
]

_Arr = NDArray[np.float64]

#: Default OMPL time budget per blocked segment (s).
DEFAULT_BUDGET_S = 10.0


class RouteError(NoPathError):
    """OMPL found no path in a segment; ``segment`` is its 0-based index."""

    def __init__(self, message: str, segment: int) -> None:
        super().__init__(message)
        self.segment = segment


@dataclass(frozen=True)
class RouteSettings:
    """How blocked segments are routed.

    Attributes:
        planner: a key of :data:`planner.route.search.PLANNERS` (``"rrtconnect"`` default,
            ``"bitstar"`` or ``"rrtstar"``: asymptotically optimal).
        time_budget_s: OMPL's budget per segment (s).
        seed: OMPL's seed (the same seed gives the same via points).
        buffer_m: extra clearance (m) asked of the path first (then 0 if nothing is found).
        verify: choose the via points against the families' curves (else the simplified
            path's vertices as they are).
    """

    planner: str = "rrtconnect"
    time_budget_s: float = DEFAULT_BUDGET_S
    seed: int = 1
    buffer_m: float = 0.01
    verify: bool = True

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise InputError(
                f"route planner {self.planner!r}; expected one of {', '.join(PLANNERS)}"
            )
        b = self.time_budget_s
        if isinstance(b, bool) or not isinstance(b, (int, float)) or not (0 < b < 1e6):
            raise InputError(f"route time budget {b!r}; expected a number of seconds > 0")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"route seed {self.seed!r}; expected an integer >= 0")
        if not (np.isfinite(self.buffer_m) and self.buffer_m >= 0):
            raise InputError(f"route buffer {self.buffer_m!r}; expected a distance >= 0 m")


@dataclass(frozen=True, eq=False)
class SegmentRoute:
    """The via points added to one segment.

    Attributes:
        segment: 0-based segment (between user waypoints ``segment`` and ``segment + 1``).
        vias: ``(V, n)`` rad, the added via points in order.
        path: ``(K, n)`` rad, OMPL's simplified path (the user's two waypoints at its ends).
        planner: the OMPL planner's name; solve_s, simplify_s: OMPL's times (s);
        choose_s: the via point choice with its curve checks (s); curve_evaluations: how many
        waypoint sets were timed; n_states: configurations checked by the search;
        buffer_m: the clearance buffer the path was found with; full_range: the search needed
        the whole joint range.
        straight: the certified check of the straight joint line (``lower_bound`` < 0: the
            margin is broken, by the smallest sampled amount when not valid).
        curves: the final curve checks (family, duration, certified clearance).
    """

    segment: int
    vias: _Arr
    path: _Arr
    planner: str
    solve_s: float
    simplify_s: float
    choose_s: float
    curve_evaluations: int
    n_states: int
    buffer_m: float
    full_range: bool
    straight: MotionCheck
    curves: tuple[CurveCheck, ...] = ()

    @property
    def route_s(self) -> float:
        """Total routing time of the segment (s)."""
        return self.solve_s + self.simplify_s + self.choose_s


@dataclass(frozen=True, eq=False)
class RouteResult:
    """The user's waypoints with the added via points.

    Attributes:
        waypoints: ``(N', n)`` rad, every point the trajectory passes, in order.
        is_via: ``(N',)`` True for an added via point (a pass-through), False for a user
            waypoint.
        user_waypoints: ``(N, n)`` rad.
        segments: one :class:`SegmentRoute` per routed segment.
        settings: the :class:`RouteSettings` used.
        seconds: wall time of the whole routing (s).
    """

    waypoints: _Arr
    is_via: NDArray[np.bool_]
    user_waypoints: _Arr
    segments: tuple[SegmentRoute, ...]
    settings: RouteSettings
    seconds: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def user_index(self) -> NDArray[np.intp]:
        """``(N,)`` index of each user waypoint in :attr:`waypoints`."""
        return np.flatnonzero(~self.is_via)

    @property
    def n_added(self) -> int:
        """Number of added via points."""
        return int(np.count_nonzero(self.is_via))


def straight_clearance(
    checker: object, qa: ArrayLike, qb: ArrayLike, samples: int = 401
) -> MotionCheck:
    """Certified check of the straight joint line ``qa -> qb`` with the task's margin; when it
    is not clear, ``lower_bound`` is the smallest clearance of ``samples`` evenly spaced
    configurations (the depth of the violation, m) and ``worst_s`` where it is."""
    m = MotionChecker(checker)
    r = m.check_motion(qa, qb, certify=True)
    if r.valid:
        return r
    a, b = np.asarray(qa, dtype=float), np.asarray(qb, dtype=float)
    s = np.linspace(0.0, 1.0, samples)
    c = m.clearance(a[None, :] + s[:, None] * (b - a)[None, :])
    k = int(np.argmin(c))
    return MotionCheck(False, float(min(c[k], r.lower_bound)), r.n_checks + samples, float(s[k]))


def blocked_segments(checker: object, waypoints: ArrayLike) -> list[int]:
    """0-based segments whose straight joint line breaks the margin (certified check)."""
    W = np.asarray(waypoints, dtype=float)
    m = MotionChecker(checker)
    c = m.clearance(W)
    return [i for i in range(W.shape[0] - 1) if not m.check_motion(W[i], W[i + 1], c[i],
                                                                     c[i + 1]).valid]  # fmt: skip


def route_waypoints(
    checker: object,
    waypoints: ArrayLike,
    segments: list[int],
    lower: ArrayLike,
    upper: ArrayLike,
    velocity: ArrayLike | None = None,
    settings: RouteSettings | None = None,
    curves: Curves | None = None,
    labels: list[str] | None = None,
) -> RouteResult:
    """Route ``segments`` (0-based) of ``waypoints (N, n)`` (module docstring).

    Args:
        checker: the task's :class:`planner.kinematics.collision.CollisionChecker`.
        lower, upper, velocity: joint range (rad) and velocity limits (rad/s, the metric).
        settings: :class:`RouteSettings` (default: RRT-Connect, 10 s per segment, seed 1).
        curves: waypoints -> the families' curves (:func:`planner.route.via.family_curves`);
            ``None`` skips the curve check.
        labels: names of the segments for messages (default ``"segment k (waypoint k ->
            k+1)"``, 1-based).

    Raises:
        RouteError: OMPL found nothing in a segment within the budget (the message names it).
    """
    s = settings or RouteSettings()
    W = np.asarray(waypoints, dtype=float)
    t0 = time.perf_counter()
    out: list[SegmentRoute] = []
    found_by: dict[int, tuple[SearchResult, float, MotionCheck]] = {}
    for seg in sorted(set(int(k) for k in segments)):
        if not (0 <= seg < W.shape[0] - 1):
            raise InputError(f"segment {seg}; expected 0..{W.shape[0] - 2}")
        label = (
            labels[seg]
            if labels is not None
            else f"segment {seg + 1} (waypoint {seg + 1} -> {seg + 2})"
        )
        straight = straight_clearance(checker, W[seg], W[seg + 1])
        found: SearchResult | None = None
        buffer = s.buffer_m
        spent = 0.0
        for buf in (s.buffer_m, 0.0) if s.buffer_m > 0 else (0.0,):
            budget = s.time_budget_s - spent
            if budget <= 0:
                break
            if buf > 0 and s.buffer_m > 0:
                budget = s.time_budget_s / 2.0
            motion = MotionChecker(checker, buffer=buf)
            try:
                if not (motion.is_valid(W[seg]) and motion.is_valid(W[seg + 1])):
                    continue  # a waypoint inside the buffer: search without it
                found = search_path(
                    motion, W[seg], W[seg + 1], lower, upper, velocity, s.planner,
                    budget, s.seed + 1000 * seg,
                )  # fmt: skip
                buffer = buf
                break
            except NoPathError as exc:
                spent += float(getattr(exc, "solve_s", budget))
        if found is None:
            raise RouteError(
                f"{label}: no collision-free route found (OMPL {PLANNERS[s.planner]}, "
                f"{s.time_budget_s:g} s budget; the straight line comes "
                f"{-straight.lower_bound * 1e3:.1f} mm inside the margin)",
                seg,
            )
        found_by[seg] = (found, buffer, straight)
    # every path's vertices first, then the via points of each segment against the curves
    # through all of them (the other segments keep their current via points)
    vias_by: dict[int, _Arr] = {k: f.path[1:-1].copy() for k, (f, _, _) in found_by.items()}

    def assemble(skip: int | None = None) -> tuple[_Arr, NDArray[np.bool_], int]:
        rows, flags, at = [W[0]], [False], 0
        for i in range(1, W.shape[0]):
            if i - 1 == skip:
                at = len(rows) - 1
            elif i - 1 in vias_by:
                rows.extend(vias_by[i - 1])
                flags.extend([True] * len(vias_by[i - 1]))
            rows.append(W[i])
            flags.append(False)
        return np.array(rows), np.array(flags, dtype=bool), at

    for seg, (found, buffer, straight) in found_by.items():
        t1 = time.perf_counter()
        Wo, _, at = assemble(skip=seg)
        vias, checks, evals = choose_vias(checker, Wo, at, found.path,
                                          curves if s.verify else None)  # fmt: skip
        vias_by[seg] = vias
        out.append(
            SegmentRoute(
                segment=seg, vias=vias, path=found.path, planner=found.planner,
                solve_s=found.solve_s, simplify_s=found.simplify_s,
                choose_s=time.perf_counter() - t1, curve_evaluations=evals,
                n_states=found.n_states, buffer_m=buffer, full_range=found.full_range,
                straight=straight, curves=tuple(checks),
            )
        )  # fmt: skip
    Wn, via, _ = assemble()
    return RouteResult(
        waypoints=Wn,
        is_via=via,
        user_waypoints=W.copy(),
        segments=tuple(out),
        settings=s,
        seconds=time.perf_counter() - t0,
    )
