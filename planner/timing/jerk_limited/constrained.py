"""Extra constraints (clearance, torque) on the jerk-limited plan: verify the plan, else search
with them in the problem (lazily, on the broken segments, for the clearance)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.constraints import Constraint
from planner.constraints.limits import JointLimits
from planner.optimize.nelder_mead import boxed_nelder_mead as _nelder_mead
from planner.timing.jerk_limited.problem import (
    KnotStateProblem,
    _Arr,
)
from planner.timing.jerk_limited.starts import _optimizer_box
from planner.trajectory.jerk_limited import (
    JerkLimitedTrajectory,
    SegmentRefused,
    TrajectoryBatch,
)

__all__ = [
    "ConstrainedResult",
    "DEFAULT_CONSTRAINED_FES",
    "LAZY_PAD_M",
    "LAZY_ROUNDS",
    "respect_constraints",
]

#: Default budget (constrained chains) of the constrained search of :func:`plan_jerk_limited`.
DEFAULT_CONSTRAINED_FES = 400


@dataclass(frozen=True, eq=False)
class ConstrainedResult:
    """Result of :func:`respect_constraints`: ``x (dim,)`` and ``total_s`` of the best plan that
    satisfies the constraints, or the least violating ``x`` with ``total_s = inf``;
    ``violation`` its summed relative violation (0 when feasible); ``stage`` what found it
    (``"verified"``: the unconstrained plan already satisfied them, ``"constrained:line"``,
    ``"constrained:optimizer"``, ``"constrained:polish"``, ``"constrained:start"``); ``nfev``
    constrained chains evaluated; ``binding`` what the least violating candidate breaks;
    ``note`` one sentence for the report."""

    x: _Arr
    total_s: float
    violation: float
    stage: str
    nfev: int
    binding: tuple[str, ...]
    note: str


#: Clearance (m) the lazy rounds ask beyond the margin on their active segments (the search
#: then ends inside the margin, and the full check passes).
LAZY_PAD_M = 2e-3
#: Most lazy rounds of :func:`respect_constraints`.
LAZY_ROUNDS = 3


def respect_constraints(
    problem: KnotStateProblem,
    limits: JointLimits,
    constraints: Sequence[Constraint],
    x_best: _Arr,
    starts: _Arr,
    algorithm: str = "tfho",
    max_fes: int = DEFAULT_CONSTRAINED_FES,
    pop_size: int = 20,
    seed: int = 0,
    scale: _Arr | None = None,
    progress=None,
    **options,
) -> ConstrainedResult:
    """Make the jerk-limited plan ``x_best`` satisfy extra ``constraints``, lazily for the
    constraints that can be restricted to segments (the clearance,
    :meth:`planner.constraints.clearance.ClearanceLimit.restricted`): the search
    (:func:`_respect_constraints`) sees them only on the segments where a check with the FULL
    constraints found them broken (asking :data:`LAZY_PAD_M` more clearance there), its result
    is checked with the full constraints, and the segments that check finds broken are added
    (at most :data:`LAZY_ROUNDS` rounds). Other constraints (torque) are searched in full.
    ``progress("clearance", 1)`` after every round.
    """
    full = list(constraints)
    lazy = [i for i, c in enumerate(full) if hasattr(c, "restricted")]
    if not lazy:
        return _respect_constraints(problem, limits, full, x_best, starts, algorithm, max_fes,
                                    pop_size, seed, scale, **options)  # fmt: skip
    cp = KnotStateProblem(problem.waypoints, limits, constraints=full)
    cp.chain = problem.chain
    x = np.asarray(x_best, dtype=float)
    tot, viol, _ = cp.evaluate(x[None])
    if viol[0] <= 0.0:
        return ConstrainedResult(
            x.copy(), float(tot[0]), 0.0, "verified", 1, (),
            "The jerk-limited plan satisfies the extra constraints "
            f"({', '.join(c.kind for c in full)}) as planned.",
        )  # fmt: skip
    from planner.timing.lazy import violated_pieces

    active: dict[int, set[int]] = {i: set() for i in lazy}
    # the pad never asks more than half the waypoints' own clearance (no timing moves them)
    W = np.asarray(problem.waypoints, dtype=float)
    pads = {
        i: float(min(LAZY_PAD_M, 0.5 * max(float(np.min(
            full[i].checker.min_distance(W).clearance)), 0.0)))
        for i in lazy
    }  # fmt: skip
    nfev = 0
    res = None
    for r in range(LAZY_ROUNDS):
        batch = TrajectoryBatch([cp.trajectory(x)])
        grew = False
        for i in lazy:
            new = set(violated_pieces(full[i], batch)) - active[i]
            grew |= bool(new)
            active[i] |= new
        if not grew and res is not None:
            break
        cons = [
            c.restricted(sorted(active[i]), pad=pads[i]) if i in active else c
            for i, c in enumerate(full)
        ]
        # later rounds start from the last round's result (it breaks only the new segments)
        x0 = x_best if r == 0 else x
        res = _respect_constraints(problem, limits, cons, x0, starts, algorithm, max_fes,
                                   pop_size, seed, scale, **options)  # fmt: skip
        nfev += res.nfev
        if progress:
            progress("clearance", 1)
        tot, viol, _ = cp.evaluate(res.x[None])
        if not math.isfinite(res.total_s) and not viol[0] <= 0.0:
            break
        segs = sorted({p + 1 for i in lazy for p in active[i]})
        if viol[0] <= 0.0:
            return ConstrainedResult(
                res.x.copy(), float(tot[0]), 0.0, res.stage, nfev, (),
                res.note[:-1] + f"; lazily: {r + 1} round(s), clearance searched on segment(s) "
                f"{', '.join(map(str, segs))}, the result checked on all).",
            )  # fmt: skip
        x = res.x
    assert res is not None
    if math.isfinite(res.total_s):  # the rounds did not converge: not certified
        batch = TrajectoryBatch([cp.trajectory(res.x)])
        return ConstrainedResult(
            res.x.copy(), math.inf, float(cp.violation(res.x[None])[0]), "infeasible", nfev,
            tuple(cp.constraints.binding(batch, 0)),
            f"The lazy constrained search did not converge in {LAZY_ROUNDS} rounds.",
        )  # fmt: skip
    return res


def _restore(
    cp: KnotStateProblem, constraints: Sequence[Constraint], x: _Arr, max_fev: int
) -> _Arr | None:
    """A knot-state vector near ``x`` that keeps ``constraints`` (or the least violating found):
    Nelder-Mead on the states of the inner knots at the ends of the segments where a
    constraint with per-segment slacks is broken (all knots if none says where)."""
    traj = cp.trajectory(x)
    batch = TrajectoryBatch([traj])
    n, k = cp.n_joints, cp.n_waypoints - 2
    pieces: set[int] = set()
    for c in constraints:
        ev = getattr(c, "evaluate", None)
        if ev is None:
            continue
        if not hasattr(c, "restricted"):
            continue
        from planner.timing.lazy import violated_pieces

        pieces |= set(violated_pieces(c, batch, near=0.0))
    knots = sorted({kk for p in pieces for kk in (p - 1, p) if 0 <= kk < k}) or list(range(k))
    h = cp.dim // 2
    y = cp.from_admissible(x)
    # one knot at a time (2 n states: a small Nelder-Mead), nearest the violation first,
    # until a feasible point is found or the budget is spent
    per = max(max_fev // (2 * len(knots)), 4 * n)
    spent = 0
    while spent < max_fev:
        for kk in knots:
            idx = np.array([base + kk * n + j for base in (0, h) for j in range(n)])
            y0 = y.copy()

            def f(z: _Arr, idx=idx, y0=y0) -> float:
                yy = y0.copy()
                yy[idx] = z
                return float(cp(cp.to_admissible(yy)[None])[0])

            zb, fb, used = _nelder_mead(f, y0[idx], np.full(idx.size, 0.15), per)
            spent += max(int(used), 1)
            y[idx] = zb
            if fb < cp.upper_bound:  # feasible (the penalised value is above every total)
                return cp.to_admissible(y)
            if spent >= max_fev:
                break
    # Nelder-Mead approaches the boundary from outside: step on along the way it came
    ys = cp.from_admissible(x)
    for lam in (1.1, 1.25, 1.5, 2.0, 3.0):
        yl = np.clip(ys + lam * (y - ys), -1.0, 1.0)
        if float(cp(cp.to_admissible(yl)[None])[0]) < cp.upper_bound:
            return cp.to_admissible(yl)
    return cp.to_admissible(y)


def _respect_constraints(
    problem: KnotStateProblem,
    limits: JointLimits,
    constraints: Sequence[Constraint],
    x_best: _Arr,
    starts: _Arr,
    algorithm: str = "tfho",
    max_fes: int = DEFAULT_CONSTRAINED_FES,
    pop_size: int = 20,
    seed: int = 0,
    scale: _Arr | None = None,
    **options,
) -> ConstrainedResult:
    """Make the jerk-limited plan ``x_best`` satisfy extra ``constraints``.

    1. ``x_best`` (the unconstrained plan) is checked with the constraints: if it satisfies
       them it is returned (``stage="verified"``).
    2. Else, on the segment from ``x_best`` to every start in ``starts (s, dim)`` that
       satisfies them, a bisection finds the feasible point nearest ``x_best`` (the
       admissible knot states form a convex set, so the segment stays admissible).
    3. The optimizer (``algorithm``, ``max_fes / 2`` constrained chains) on the problem WITH the
       constraints, in the hull of those points and ``x_best`` widened by 0.1 x ``scale``.
    4. Nelder-Mead in the admissible parametrisation (every point brake-free) on the
       constrained, penalised value from the best feasible point, with what is left of
       ``max_fes``: every accepted point is checked with the constraints.

    Returns a :class:`ConstrainedResult` (``total_s = inf`` when nothing satisfies them).
    """
    from planner.optimize import minimize

    cp = KnotStateProblem(problem.waypoints, limits, constraints=constraints)
    cp.chain = problem.chain
    dim = cp.dim
    x_best = np.asarray(x_best, dtype=float)
    tot, viol, _ = cp.evaluate(x_best[None])
    if viol[0] <= 0.0:
        return ConstrainedResult(
            x_best.copy(), float(tot[0]), 0.0, "verified", 1, (),
            "The jerk-limited plan satisfies the extra constraints "
            f"({', '.join(c.kind for c in constraints)}) as planned.",
        )  # fmt: skip
    nfev0 = cp.nfev
    pool: list[tuple[float, float, _Arr, str]] = [(math.inf, float(viol[0]), x_best, "start")]

    def add(X: _Arr, stage: str) -> None:
        t, v, _ = cp.evaluate(X)
        for i in range(X.shape[0]):
            f = float(t[i]) if v[i] <= 0.0 and math.isfinite(t[i]) else math.inf
            pool.append((f, float(v[i]), X[i].copy(), stage))

    S = np.asarray(starts, dtype=float).reshape(-1, dim)
    if S.size:
        add(S, "constrained:start")
    feasible = [p[2] for p in pool if math.isfinite(p[0])]
    if not feasible and dim and max_fes > 0:
        # 1b. no feasible start: restore feasibility on the knots next to the segments the
        # constraints break (Nelder-Mead in the admissible parametrisation on those knots'
        # states only; the penalised value grades the violation down to feasibility)
        xr = _restore(cp, constraints, x_best, max(max_fes, 4 * dim))
        if xr is not None:
            add(xr[None], "constrained:restore")
            feasible = [p[2] for p in pool if math.isfinite(p[0])]
    # 2. the feasible point nearest the fast plan, on the way to each feasible start
    for xs in feasible[:4]:
        _line_search(cp, x_best, xs, pool)
    if dim and max_fes > 0:
        feas_pts = [p[2] for p in pool if math.isfinite(p[0])] or [x_best]
        sc = np.ones(dim) if scale is None else np.asarray(scale, dtype=float)
        box = _optimizer_box(cp, np.array(feas_pts + [x_best]), sc, 0.1)
        sub = KnotStateProblem(cp.waypoints, limits, box=box, constraints=constraints)
        sub.chain = cp.chain
        res = minimize(sub, sub.bounds, algorithm=algorithm, pop_size=min(pop_size, 12),
                       max_fes=max(max_fes // 2, 12), seed=seed, **options)  # fmt: skip
        cp.nfev += sub.nfev
        add(np.asarray(res.x, dtype=float)[None], "constrained:optimizer")
    # 4. the polish that sees the constraints (from the least violating point when nothing
    # feasible was found yet: the penalised value grades the violation down to feasibility)
    best = min(pool, key=lambda p: (p[0], p[1]))
    left = max_fes - (cp.nfev - nfev0)
    if dim and left > 2 * dim + 2 and math.isfinite(best[1]):
        y0 = cp.from_admissible(best[2])
        sc = np.ones(dim) if scale is None else np.asarray(scale, dtype=float)

        def f(y: _Arr) -> float:
            return float(cp(cp.to_admissible(y)[None])[0])

        yb, fb, _ = _nelder_mead(f, y0, 0.05 * np.maximum(np.abs(y0), sc), left)
        xb = cp.to_admissible(yb)
        add(xb[None], "constrained:polish")
    best = min(pool, key=lambda p: (p[0], p[1]))
    nfev = cp.nfev - nfev0
    kinds = ", ".join(sorted({c.kind for c in constraints}))
    if math.isfinite(best[0]):
        return ConstrainedResult(
            best[2].copy(), best[0], 0.0, best[3], nfev, (),
            f"The fastest jerk-limited plan broke the {kinds} constraint; the search went on "
            f"with it in the problem ({nfev} constrained chains, found by {best[3]}).",
        )  # fmt: skip
    return _least_violating(cp, pool, nfev, kinds)


def _line_search(
    cp: KnotStateProblem, x_best: _Arr, xs: _Arr, pool: list[tuple[float, float, _Arr, str]]
) -> None:
    """Bisection on ``x(lam) = x_best + lam (xs - x_best)`` (feasible at ``lam = 1``) for the
    feasible point nearest ``x_best``; every feasible point met joins ``pool``."""
    lo, hi = 0.0, 1.0
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        xm = x_best + mid * (xs - x_best)
        t, v, _ = cp.evaluate(xm[None])
        if v[0] <= 0.0:
            hi = mid
            pool.append((float(t[0]), 0.0, xm, "constrained:line"))
        else:
            lo = mid


def _least_violating(
    cp: KnotStateProblem, pool: list[tuple[float, float, _Arr, str]], nfev: int, kinds: str
) -> ConstrainedResult:
    """The infeasible result: the least violating point of ``pool`` and what it breaks."""
    least = min(pool, key=lambda p: p[1])
    xl = least[2]
    V, A = cp.decode(xl)
    try:
        batch = TrajectoryBatch(
            [JerkLimitedTrajectory(cp.waypoints, V, A, cp.vmax, cp.amax, cp.jmax)]
        )
        binding = cp.constraints.binding(batch, 0)
    except (SegmentRefused, ValueError):  # pragma: no cover - refused chain (InputError)
        binding = []
    return ConstrainedResult(
        xl.copy(), math.inf, float(least[1]), "infeasible", nfev, tuple(binding),
        f"No jerk-limited plan found satisfies the {kinds} constraint ({nfev} constrained "
        f"chains); least violating: {'; '.join(binding) or 'n/a'}.",
    )  # fmt: skip
