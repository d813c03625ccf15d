"""Joint-space path search with OMPL 2 (``ompl`` from PyPI): no home-made RRT.

* The state space is ``R^n`` in *time-scaled* joint coordinates ``u_j = q_j / v_j`` (s; ``v_j``
  the joint's velocity limit), so OMPL's Euclidean distance and path length are what the
  joints would need at full speed: a path short in this metric is a fast path, and a fast
  wrist does not look like a long detour. The bounds are the hull of start and goal widened
  by :data:`PAD_RAD` (clipped to the joint range) first, and the whole joint range if nothing
  is found there in half the time budget.
* The state validity checker is the project's :class:`planner.kinematics.collision.
  CollisionChecker` with the task's margin (:class:`planner.route.motion.MotionChecker`).
* The motion validator is the certified step of :mod:`planner.route.motion` (the lever-arm
  bound), installed with ``SpaceInformation.setMotionValidator``: no fixed resolution.
* Planners (:data:`PLANNERS`): ``"rrtconnect"`` (default, stops at the first solution),
  ``"bitstar"`` and ``"rrtstar"`` (asymptotically optimal in path length; they run
  :data:`AO_ITERATIONS` iterations, or until the time budget, whichever comes first).
* The path is shortened by OMPL's ``PathSimplifier``: vertex reduction and shortcuts
  (``reduceVertices``, ``partialShortcutPath``, ``ropeShortcutPath``, ``collapseCloseVertices``)
  with fixed step counts, repeated while they shorten it; no B-spline smoothing (it adds
  vertices; the trajectory families smooth the path themselves).
* Seeded: ``ompl.util.RNG.setSeed(seed)`` before any OMPL object of the search is made (every
  OMPL random generator is seeded from it), so the same seed gives the same path, bit for bit,
  as long as the time budget is not what stops the search.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError, PlannerError
from planner.route.motion import MotionChecker

__all__ = [
    "AO_ITERATIONS",
    "PAD_RAD",
    "PLANNERS",
    "NoPathError",
    "SearchResult",
    "search_path",
]

_Arr = NDArray[np.float64]

#: Planner names -> OMPL class names.
PLANNERS: dict[str, str] = {
    "rrtconnect": "RRTConnect",
    "bitstar": "BITstar",
    "rrtstar": "RRTstar",
}
#: Iterations of the asymptotically optimal planners (a deterministic stop; the budget caps).
AO_ITERATIONS = {"bitstar": 200, "rrtstar": 300}
#: First search box: the hull of start and goal widened by this much per joint (rad).
PAD_RAD = np.radians(60.0)
#: Rounds of the shortcut passes (each with the step counts below) while the path shortens.
SIMPLIFY_ROUNDS = 3
_SHORTCUT_STEPS = 30


class NoPathError(PlannerError):
    """OMPL found no path within its time budget (or the goal is not reachable)."""


@dataclass(frozen=True, eq=False)
class SearchResult:
    """A collision-free joint path found by OMPL.

    Attributes:
        path: ``(K, n)`` rad, the simplified path (start and goal included); every edge is a
            certified straight joint motion.
        raw_path: ``(K0, n)`` rad, the planner's path before simplification.
        planner: the OMPL planner's name (``"RRTConnect"``, ``"BITstar"``, ``"RRTstar"``).
        solve_s: OMPL's solve time (s), both boxes; simplify_s: the simplification (s).
        n_states: configurations the checker evaluated (validity and motions).
        full_range: True when the search needed the whole joint range.
        seed: the OMPL seed.
    """

    path: _Arr
    raw_path: _Arr
    planner: str
    solve_s: float
    simplify_s: float
    n_states: int
    full_range: bool
    seed: int


def _ompl():  # imported here: the rest of the package imports without it
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


def search_path(
    motion: MotionChecker,
    start: ArrayLike,
    goal: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    velocity: ArrayLike | None = None,
    planner: str = "rrtconnect",
    time_budget_s: float = 10.0,
    seed: int = 0,
    simplify: bool = True,
) -> SearchResult:
    """A certified collision-free joint path from ``start`` to ``goal`` (module docstring).

    Args:
        motion: the validity / motion checker (the task's checker and margin).
        start, goal: ``(n,)`` rad, both valid.
        lower, upper: ``(n,)`` joint range (rad).
        velocity: ``(n,)`` rad/s, the scale of the metric (default 1 per joint).
        planner: a key of :data:`PLANNERS`.
        time_budget_s: OMPL's budget (s, > 0) for the whole search.
        seed: OMPL's seed (>= 1; 0 is mapped to 1, OMPL refuses 0).

    Raises:
        InputError: bad planner name, budget or shapes; an invalid start or goal.
        NoPathError: nothing found within the budget.
    """
    if planner not in PLANNERS:
        raise InputError(f"planner = {planner!r}; expected one of {', '.join(PLANNERS)}")
    if not (isinstance(time_budget_s, (int, float)) and np.isfinite(time_budget_s)
            and time_budget_s > 0):  # fmt: skip
        raise InputError(f"time budget = {time_budget_s!r}; expected a number of seconds > 0")
    n = motion.nq
    a = np.asarray(start, dtype=float).reshape(n)
    b = np.asarray(goal, dtype=float).reshape(n)
    lo = np.asarray(lower, dtype=float).reshape(n)
    up = np.asarray(upper, dtype=float).reshape(n)
    v = np.ones(n) if velocity is None else np.asarray(velocity, dtype=float).reshape(n)
    v = np.where(np.isfinite(v) & (v > 0), v, 1.0)
    c = motion.clearance(np.stack([a, b]))
    for label, q, ci in (("start", a, c[0]), ("goal", b, c[1])):
        if ci < 0:
            raise InputError(
                f"the route's {label} {np.round(np.degrees(q), 3).tolist()} deg is not valid "
                f"(clearance {ci * 1e3:.1f} mm below the margin)"
            )
    n0 = motion.n_states
    t_start = time.perf_counter()
    pad_lo = np.maximum(np.minimum(a, b) - PAD_RAD, lo)
    pad_hi = np.minimum(np.maximum(a, b) + PAD_RAD, up)
    boxes = [(pad_lo, pad_hi, False)]
    if np.any(pad_lo > lo) or np.any(pad_hi < up):
        boxes.append((lo, up, True))
    solve_s = 0.0
    last: Exception | None = None
    for k, (blo, bhi, full) in enumerate(boxes):
        budget = time_budget_s - (time.perf_counter() - t_start)
        if k == 0 and len(boxes) > 1:
            budget = time_budget_s / 2.0
        if budget <= 0:
            break
        try:
            raw, path, s_s, simp_s, name = _solve(
                motion, a, b, blo, bhi, v, planner, budget, seed + k, simplify
            )
        except NoPathError as exc:
            last = exc
            solve_s += float(getattr(exc, "solve_s", 0.0))
            continue
        return SearchResult(
            path=path,
            raw_path=raw,
            planner=name,
            solve_s=solve_s + s_s,
            simplify_s=simp_s,
            n_states=motion.n_states - n0,
            full_range=full,
            seed=int(seed),
        )
    err = NoPathError(
        f"OMPL ({PLANNERS[planner]}) found no collision-free path within {time_budget_s:g} s"
    )
    err.solve_s = solve_s  # type: ignore[attr-defined]
    raise err from last


def _solve(
    motion: MotionChecker,
    a: _Arr,
    b: _Arr,
    lo: _Arr,
    up: _Arr,
    v: _Arr,
    planner: str,
    budget: float,
    seed: int,
    simplify: bool,
) -> tuple[_Arr, _Arr, float, float, str]:
    """One OMPL search in the box ``[lo, up]``: ``(raw, simplified, solve_s, simplify_s,
    planner name)``."""
    ob, og, ou = _ompl()
    n = a.size
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)  # OMPL's own console messages (the seed's note included)
    try:
        ou.RNG.setSeed(max(int(seed) % (2**31 - 1), 1))
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for j in range(n):
            bounds.setLow(j, float(lo[j] / v[j]))
            bounds.setHigh(j, float(up[j] / v[j]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)

        def q_of(s: object) -> _Arr:
            return np.fromiter((s[j] for j in range(n)), float, n) * v  # type: ignore[index]

        def valid(s: object) -> bool:
            return motion.is_valid(q_of(s))

        class _Certified(ob.MotionValidator):  # type: ignore[misc, name-defined]
            def checkMotion(self, s1: object, s2: object) -> bool:  # noqa: N802 (OMPL's name)
                return motion.check_motion(q_of(s1), q_of(s2)).valid

        si.setStateValidityChecker(valid)
        validator = _Certified(si)
        si.setMotionValidator(validator)
        si.setup()
        ss = og.SimpleSetup(si)
        s0, s1 = si.allocState(), si.allocState()
        for j in range(n):
            s0[j] = float(a[j] / v[j])
            s1[j] = float(b[j] / v[j])
        ss.setStartAndGoalStates(s0, s1)
        cls = getattr(og, PLANNERS[planner])
        pl = cls(si)
        ss.setPlanner(pl)
        t0 = time.perf_counter()
        if planner == "rrtconnect":
            ptc = ob.timedPlannerTerminationCondition(float(budget))
        else:
            ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))

            iterations = AO_ITERATIONS[planner]

            def done() -> bool:
                if time.perf_counter() - t0 > budget:
                    return True
                return bool(pl.numIterations() >= iterations)

            ptc = ob.PlannerTerminationCondition(done)
        status = ss.solve(ptc)
        solve_s = time.perf_counter() - t0
        if not ss.haveExactSolutionPath():
            err = NoPathError(f"OMPL: {status}")
            err.solve_s = solve_s  # type: ignore[attr-defined]
            raise err
        path = ss.getSolutionPath()
        raw = np.array([q_of(s) for s in path.getStates()])
        t1 = time.perf_counter()
        if simplify:
            ps = og.PathSimplifier(si)
            length = path.length()
            for _ in range(SIMPLIFY_ROUNDS):
                ps.reduceVertices(path, _SHORTCUT_STEPS, _SHORTCUT_STEPS // 2)
                ps.partialShortcutPath(path, _SHORTCUT_STEPS, _SHORTCUT_STEPS // 2)
                ps.ropeShortcutPath(path)
                ps.collapseCloseVertices(path)
                ps.reduceVertices(path, _SHORTCUT_STEPS, _SHORTCUT_STEPS // 2)
                new = path.length()
                if new >= length * (1 - 1e-6):
                    break
                length = new
        simp_s = time.perf_counter() - t1
        P = np.array([q_of(s) for s in path.getStates()])
        P[0], P[-1] = a, b  # exact ends (the states were divided by v and multiplied back)
        raw[0], raw[-1] = a, b
        name = str(pl.getName())
        return raw, P, solve_s, simp_s, name
    finally:
        ou.setLogLevel(level)
