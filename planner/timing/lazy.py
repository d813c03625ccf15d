"""Lazy constraint generation for costly, non-scalable constraints (the certified clearance).

A search that asks the full clearance of every candidate pays coal on every piece of every
candidate. Trajectory optimizers do it lazily instead, and so does this module:

1. plan without the constraint (the caller has that plan);
2. check the plan with the FULL constraint;
3. if it breaks it, add the pieces where it does to the *active set* and plan again with the
   constraint restricted to those pieces (:meth:`ClearanceLimit.restricted`: every other
   piece counts as clear, so a candidate costs only its active pieces);
4. repeat from 2 (a few rounds: the closest approach rarely moves to a new piece).

Every round's problem is a relaxation of the full one, so a round that finds nothing feasible
proves (up to the search) that nothing is, and a result that passes the full check is the
constrained optimum (up to the search). What the rounds did is returned (:class:`LazyResult`)
for the report.

Two shortcuts:

* a violation witnessed on a piece whose PATH does not depend on the timing (the 3-5-...-5-3
  end pieces are straight lines in joint space for every timing, ``x0 + (x1 - x0) (t / d)^3``;
  checked numerically on the candidate) cannot be removed by any timing: infeasible at once,
  no search;
* the path cache of the constraint (a uniform time scaling leaves the path, and so the
  clearance, unchanged).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.trajectory.batch import PolyBatch

__all__ = ["LazyResult", "fixed_path_pieces", "lazy_duration_optimum", "violated_pieces"]

_Arr = NDArray[np.float64]

#: Most re-planning rounds of the lazy loop.
MAX_ROUNDS = 4


@dataclass(frozen=True, eq=False)
class LazyResult:
    """What :func:`lazy_duration_optimum` found.

    ``problem``: the duration problem with the constraint restricted to ``pieces`` (the active
    set of the last round; the optimizer searches it, its result must pass ``full_check``);
    ``reference``: the best timing found (a :class:`planner.timing.ReferenceResult`; certified
    against the FULL constraint when ``feasible``); ``rounds``: re-planning rounds run;
    ``history``: one line per round; ``fixed_piece``: the piece (index) whose timing-invariant
    path breaks the constraint, when that proved infeasibility; ``compute_s``.
    """

    problem: Any
    reference: Any
    feasible: bool
    pieces: tuple[int, ...]
    rounds: int
    history: tuple[str, ...]
    fixed_piece: int | None
    compute_s: float


def fixed_path_pieces(waypoints: _Arr) -> tuple[int, ...]:
    """Pieces of the polynomial family whose path does not depend on the timing: the two end
    pieces of a 3-5-...-5-3 trajectory (N >= 4) and the one quintic (N = 2), straight lines
    in joint space between their waypoints."""
    N = int(np.asarray(waypoints).shape[0])
    if N == 2:
        return (0,)
    if N >= 4:
        return (0, N - 2)
    return ()


def _on_chord(waypoints: _Arr, durations: _Arr, piece: int, k: int = 17) -> bool:
    """Whether piece ``piece`` of the polynomial timing ``durations`` lies on the straight
    line between its two waypoints (numerically, 1e-9 of the chord)."""
    S = PolyBatch(waypoints, np.asarray(durations, dtype=float)[None, :]).piece_samples(k)
    q = np.asarray(S.q, dtype=float)[0, piece]  # (k, n)
    a, b = waypoints[piece], waypoints[piece + 1]
    e = b - a
    L = float(np.linalg.norm(e))
    if L == 0.0:
        return bool(np.all(np.abs(q - a) <= 1e-9))
    s = (q - a) @ e / L**2
    off = q - a - s[:, None] * e
    return bool(np.all(np.linalg.norm(off, axis=1) <= 1e-9 * max(L, 1.0)))


#: Pieces whose smallest sampled clearance is within this (m) join the active set with the
#: violated ones (a re-plan that bends one piece away tends to bring its neighbours closer).
NEAR_M = 0.01


def violated_pieces(limit: Any, batch: Any, row: int = 0, near: float = NEAR_M) -> list[int]:
    """Pieces of candidate ``row`` that break ``limit`` (a sample there does, or, without a
    witnessed violation, the certified bound is below 0), plus those whose smallest sample
    is within ``near`` (m) of the margin."""
    ev = limit.evaluate(batch)
    bad = ev.piece_sample[row] < near
    if not bool(ev.witnessed[row]):
        bad |= ev.piece_bound[row] < 0.0
    return [int(p) for p in np.flatnonzero(bad)]


def lazy_duration_optimum(
    waypoints: _Arr,
    limits: Any,
    box: Any,
    objective: Any,
    limit: Any,
    start: Any,
    solve: Callable[..., Any],
    extra: tuple = (),
    max_rounds: int = MAX_ROUNDS,
    progress: Callable[[str, int], Any] | None = None,
    **budget: Any,
) -> LazyResult:
    """The coupled duration problem with the clearance ``limit`` (a
    :class:`planner.constraints.clearance.ClearanceLimit`) solved lazily (module docstring).

    ``start``: the optimum without it (a ``ReferenceResult``); ``solve(problem, **budget)``
    the solver of every round (the reference solver); ``extra``: other constraints kept in
    every round's problem. ``progress("clearance", 1)`` after every round.
    """
    from planner.timing import DurationProblem

    t0 = time.perf_counter()
    W = np.asarray(waypoints, dtype=float)
    active: set[int] = set()
    history: list[str] = []
    ref = start
    x = np.asarray(start.durations, dtype=float)

    def problem_of(pieces: set[int]) -> Any:
        cons = [*extra, limit.restricted(sorted(pieces))] if pieces else list(extra)
        return DurationProblem(W, limits, box, objective=objective, constraints=cons)

    fixed = set(fixed_path_pieces(W))
    for r in range(max_rounds + 1):
        batch = PolyBatch(W, x[None, :])
        ev = limit.evaluate(batch)
        if bool(ev.certified[0]):
            history.append(f"round {r}: {float(x.sum()):.4f} s certified clear "
                           f"(active pieces {sorted(active) or 'none'})")  # fmt: skip
            return LazyResult(problem_of(active), ref, True, tuple(sorted(active)), r,
                              tuple(history), None, time.perf_counter() - t0)  # fmt: skip
        bad = violated_pieces(limit, batch)
        # a witnessed violation on a piece whose path no timing changes: infeasible
        if bool(ev.witnessed[0]):
            for p in bad:
                if p in fixed and _on_chord(W, x, p) and float(
                    limit.restricted([p]).evaluate(batch).closest_sample[0]
                ) < 0.0:
                    history.append(f"round {r}: piece {p + 1} (a straight line in joint space "
                                   "for every timing) breaks the margin: no timing helps")
                    return LazyResult(problem_of(active | {p}), ref, False,
                                      tuple(sorted(active | {p})), r, tuple(history), p,
                                      time.perf_counter() - t0)  # fmt: skip
        new = [p for p in bad if p not in active]
        history.append(f"round {r}: {float(x.sum()):.4f} s breaks the clearance on piece(s) "
                       f"{', '.join(str(p + 1) for p in bad)}")  # fmt: skip
        if not new or r == max_rounds:
            break
        active |= set(new)
        problem = problem_of(active)
        ref = solve(problem, **budget)
        if progress:
            progress("clearance", 1)
        if not ref.feasible:
            history.append(f"round {r + 1}: no timing keeps the margin on piece(s) "
                           f"{', '.join(str(p + 1) for p in sorted(active))}")  # fmt: skip
            return LazyResult(problem, ref, False, tuple(sorted(active)), r + 1,
                              tuple(history), None, time.perf_counter() - t0)  # fmt: skip
        x = np.asarray(ref.durations, dtype=float)
        if not math.isfinite(float(x.sum())):  # pragma: no cover - feasible means finite
            break
    return LazyResult(problem_of(active), ref, False, tuple(sorted(active)), len(history),
                      tuple(history), None, time.perf_counter() - t0)  # fmt: skip
