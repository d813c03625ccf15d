"""The fewest via points that keep the margin under the trajectory families' curves.

OMPL's simplified path is a polyline whose edges are certified; the planned trajectory is not
that polyline: the 3-5-...-5-3 polynomials and the jerk-limited ruckig segments pass through
the via points but bend between them. So the via points are chosen against the curves:

1. start from the interior vertices of the simplified path (the fewest a polyline needs);
2. plan the timing through the user's waypoints plus these via points with every family
   (:func:`family_curves`: the kinematic optimum of the polynomial family, the jerk-limited
   plan) and check each curve with the checker's certified ``clearance_of``;
3. where a curve breaks the margin inside the routed segment, add back the path point half way
   (in path length) between the two chosen points around the violation, and check again;
4. then try to drop each via point in turn and keep the drop when every curve stays clear.

The user's waypoints are never moved; the curves pass through the via points without stopping.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import PlannerError

__all__ = [
    "CURVE_TOL",
    "CurveCheck",
    "MAX_ADDED",
    "Curves",
    "choose_vias",
    "family_curves",
    "insert_vias",
]

_Arr = NDArray[np.float64]

#: A function from waypoints ``(N, n)`` to ``[(family name, trajectory), ...]``.
Curves = Callable[[_Arr], Sequence[tuple[str, Any]]]
#: Looseness (m) of the certified check of the curves.
CURVE_TOL = 0.002
#: Most path points added back to one segment.
MAX_ADDED = 6


@dataclass(frozen=True, eq=False)
class CurveCheck:
    """One family's curve through a via set: its certified clearance.

    Attributes:
        family: the family's name; duration_s: the curve's duration (s);
        clearance_lower_bound: certified lower bound of ``distance - required`` (m);
        min_distance: the closest sampled distance (m); time_s: when (s);
        clear: ``clearance_lower_bound >= 0``.
    """

    family: str
    duration_s: float
    clearance_lower_bound: float
    min_distance: float
    time_s: float
    clear: bool


def insert_vias(waypoints: ArrayLike, segment: int, vias: ArrayLike) -> _Arr:
    """``waypoints (N, n)`` with ``vias (V, n)`` inserted between waypoint ``segment`` and
    ``segment + 1`` (0-based)."""
    W = np.asarray(waypoints, dtype=float)
    V = np.asarray(vias, dtype=float).reshape(-1, W.shape[1])
    return np.vstack([W[: segment + 1], V, W[segment + 1 :]])


def family_curves(limits: Any, families: Sequence[str] = ("353", "jerk-limited")) -> Curves:
    """The curves the families would plan through a waypoint set, cheaply: the polynomial
    family's kinematic reference optimum (fewer differential-evolution generations and local
    iterations than a plan) and the jerk-limited plan with a small budget. ``"jerk-limited"``
    is left out when ``limits`` has no acceleration or jerk limits."""
    from planner.timing import DurationProblem, reference_optimum
    from planner.timing.knot_states import plan_jerk_limited
    from planner.timing.problem import default_box, poly_trajectory

    has_aj = limits.acceleration is not None and limits.jerk is not None

    def curves(W: _Arr) -> list[tuple[str, Any]]:
        out: list[tuple[str, Any]] = []
        if "353" in families:
            problem = DurationProblem(W, limits, default_box(W, limits, 0.1))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # scipy's Sobol balance note
                ref = reference_optimum(problem, de_maxiter=20, n_local=1, local_iter=50)
            if ref.feasible:
                out.append(("353", poly_trajectory(W, ref.durations)))
        if "jerk-limited" in families and has_aj:
            try:
                jl = plan_jerk_limited(W, limits, max_fes=300, polish_fes=300, sweeps=1)
                out.append(("jerk-limited", jl.trajectory))
            except PlannerError:
                pass
        return out

    return curves


def check_curves(checker: Any, curves: Curves, W: _Arr) -> tuple[list[CurveCheck], list[Any]]:
    """Each family's curve through ``W`` and its certified clearance (:data:`CURVE_TOL`)."""
    checks, trajs = [], []
    for name, traj in curves(W):
        r = checker.clearance_of(traj, tol=CURVE_TOL)
        checks.append(
            CurveCheck(name, float(traj.duration), float(r.clearance_lower_bound),
                       float(r.min_distance), float(r.time), bool(r.clear))
        )  # fmt: skip
        trajs.append(traj)
    return checks, trajs


def _arc(P: _Arr) -> _Arr:
    """``(K,)`` cumulative path length of a polyline (rad, Euclidean)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])


def _point_at(P: _Arr, arc: _Arr, s: float) -> _Arr:
    k = int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, P.shape[0] - 2))
    span = arc[k + 1] - arc[k]
    f = 0.0 if span <= 0 else (s - arc[k]) / span
    return P[k] + f * (P[k + 1] - P[k])


def _violation_gap(checker: Any, traj: Any, first: int, n_chosen: int) -> int | None:
    """Index g (0..n_chosen) of the gap between chosen points (0: the user's start and the
    first via) where ``traj`` comes closest inside the routed segment below the margin, or
    None when it keeps the margin there. ``first`` is the knot of the segment's start."""
    kn = np.asarray(traj.knots, dtype=float)
    t0, t1 = kn[first], kn[first + n_chosen + 1]
    t = np.linspace(t0, t1, 801)
    c = checker.min_distance(traj.evaluate(t, 0)).clearance
    # the certified check may fail between samples: look at the smallest sample there too
    k = int(np.argmin(c))
    if c[k] >= 0.0:
        r = checker.clearance_of(traj, tol=CURVE_TOL)
        lo, hi = r.lower_bound_interval
        if r.clear or hi < t0 or lo > t1:
            return None
        tk = 0.5 * (lo + hi)
    else:
        tk = t[k]
    g = int(np.searchsorted(kn[first : first + n_chosen + 2], tk, side="right") - 1)
    return int(np.clip(g, 0, n_chosen))


def choose_vias(
    checker: Any,
    waypoints: _Arr,
    segment: int,
    path: _Arr,
    curves: Curves | None,
    prune: bool = True,
) -> tuple[_Arr, list[CurveCheck], int]:
    """The fewest via points (module docstring) for ``segment`` from the certified ``path``.

    Returns ``(vias (V, n), the final curve checks, curve evaluations)``; with ``curves``
    ``None`` the path's interior vertices are returned unchecked. When no set of at most
    ``MAX_ADDED`` extra path points clears every curve, the last set tried is returned with
    its (failing) checks: the plan's own clearance constraint then decides.
    """
    P = np.asarray(path, dtype=float)
    arc = _arc(P)
    chosen = list(arc[1:-1])  # path-length positions of the via points
    if curves is None:
        return P[1:-1].copy(), [], 0

    def vias_of(pos: list[float]) -> _Arr:
        return np.array([_point_at(P, arc, s) for s in sorted(pos)]).reshape(-1, P.shape[1])

    evals = 0

    def evaluate(pos: list[float]) -> tuple[list[CurveCheck], list[Any]]:
        nonlocal evals
        evals += 1
        return check_curves(checker, curves, insert_vias(waypoints, segment, vias_of(pos)))

    checks, trajs = evaluate(chosen)
    added = 0
    while not all(c.clear for c in checks) and added < MAX_ADDED:
        gap = None
        for c, tr in zip(checks, trajs, strict=True):
            if not c.clear:
                gap = _violation_gap(checker, tr, segment, len(chosen))
                if gap is not None:
                    break
        if gap is None:  # the violation is outside the routed segment: nothing to add here
            break
        ends = [0.0, *sorted(chosen), float(arc[-1])]
        chosen.append(0.5 * (ends[gap] + ends[gap + 1]))
        added += 1
        checks, trajs = evaluate(chosen)
    if prune and all(c.clear for c in checks):
        k = 0
        while k < len(chosen) and len(chosen) > 1:
            trial = sorted(chosen)[:k] + sorted(chosen)[k + 1 :]
            tc, _ = evaluate(trial)
            if all(c.clear for c in tc) and len(tc) == len(checks):
                chosen, checks = trial, tc
            else:
                k += 1
    return vias_of(chosen), checks, evals
