"""Start states of the jerk-limited search: the 3-5-3 plan's knot states, a timed clamped
spline, the chord, rest; the per-coordinate scales and the optimizer's box around the starts."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from planner.errors import InputError
from planner.optimize.nelder_mead import boxed_nelder_mead as _nelder_mead
from planner.timing.jerk_limited.problem import (
    KnotStateProblem,
    _Arr,
    project_states,
)
from planner.timing.jerk_limited.results import StartPoint
from planner.trajectory.jerk_limited import SegmentRefused

__all__ = ["SPLINE_ALPHAS", "START_NAMES", "default_starts", "knot_states_of", "spline_states"]

#: Named start states of :func:`plan_jerk_limited`.
START_NAMES = ("poly353", "spline", "chord", "zero")


def default_starts(n_waypoints: int) -> tuple[str, ...]:
    """The default start names, in polish priority: N = 4 ``poly353`` first (on the paper's
    case the 3-5-3 states polish best, the spline start sits in a poorer basin), otherwise
    ``spline`` first (measured on the comparison suite's tasks with N = 3, 6, 10: never
    worse, 0.1-0.7 % shorter on 14 of 18 runs than with poly353 first)."""
    if n_waypoints == 4:
        return START_NAMES
    return ("spline", "poly353", "chord", "zero")


def _stop_durations(problem: KnotStateProblem) -> _Arr:
    k = problem.n_waypoints - 2
    z = np.zeros((k, problem.n_joints))
    try:
        return np.asarray(problem.chain.durations(z, z), dtype=float)
    except SegmentRefused as exc:  # rest to rest: only absurd limits or waypoints get here
        raise InputError(
            f"ruckig refused to move from waypoint {exc.segment + 1} to {exc.segment + 2} at "
            f"rest under the limits (velocity {problem.vmax.tolist()}, acceleration "
            f"{problem.amax.tolist()}, jerk {problem.jmax.tolist()}): {exc.reason}"
        ) from None


def _dwell_mask(w: _Arr) -> NDArray[np.bool_]:
    """``(N-2,)`` True at the inner knots next to a dwell (two equal consecutive waypoints);
    the starts keep rest there."""
    same = np.all(np.diff(w, axis=0) == 0.0, axis=1)  # (N-1,) segment is a dwell
    inner = np.zeros(w.shape[0] - 2, dtype=bool)
    for i in range(1, w.shape[0] - 1):
        inner[i - 1] = same[i - 1] or same[i]
    return inner


def _start_poly353(problem: KnotStateProblem) -> tuple[_Arr, _Arr] | None:
    """Knot states of a time-optimal shared-duration polynomial plan (3-5-...-5-3, or 4-4 for
    N = 3) under the same limits: the reference solver's deterministic starts and a short
    pattern search (no global stage, no polish: a start needs no more)."""
    if problem.n_waypoints < 3:
        return None
    from planner.timing import DurationProblem, reference_optimum
    from planner.timing.problem import poly_trajectory

    dp = DurationProblem(problem.waypoints, problem.limits, box=None, objective="scaled")
    ref = reference_optimum(
        dp, n_sobol=0, global_search=False, polish=False, n_local=1, local_iter=80
    )
    if not ref.feasible:
        return None
    tr = poly_trajectory(problem.waypoints, ref.durations)
    k = tr.knots
    return tr.evaluate(k, 1)[1:-1], tr.evaluate(k, 2)[1:-1]


def knot_states_of(problem: KnotStateProblem, trajectory) -> _Arr:
    """The start ``x (dim,)`` made of another trajectory's states at its inner knots.

    ``trajectory``: any trajectory through ``problem.waypoints`` (the trajectory contract:
    ``knots (N,)``, ``evaluate(t, order)``), e.g. the time-optimal 3-5-...-5-3 plan a caller
    already has (then ``starts=(("poly353", x), ...)`` replaces the ``"poly353"`` start's own
    timing search). Rest is kept next to dwells; the states are projected onto the admissible
    set (:func:`project_states`) and normalised (:meth:`KnotStateProblem.encode`).
    """
    kn = np.asarray(trajectory.knots, dtype=float)
    if kn.shape != (problem.n_waypoints,):
        raise InputError(
            f"the trajectory has {kn.size} knots; the problem has {problem.n_waypoints} waypoints"
        )
    V = np.asarray(trajectory.evaluate(kn, 1), dtype=float)[1:-1]
    A = np.asarray(trajectory.evaluate(kn, 2), dtype=float)[1:-1]
    dwell = _dwell_mask(problem.waypoints)
    V = np.where(dwell[:, None], 0.0, V)
    A = np.where(dwell[:, None], 0.0, A)
    V, A = project_states(V, A, problem.vmax, problem.amax, problem.jmax)
    return problem.encode(V, A)


def spline_states(waypoints: _Arr, knot_times: _Arr) -> tuple[_Arr, _Arr]:
    """Inner knot velocities and accelerations of the clamped C2 cubic spline.

    ``waypoints (N, n)`` rad, ``knot_times (N,)`` s strictly increasing; zero velocity at both
    ends (clamped). Returns ``(V (N-2, n), A (N-2, n))``: the slopes solve the usual tridiagonal
    system ``h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1} = 3 (h_i d_{i-1} + h_{i-1}
    d_i)`` (``h`` the knot spacings, ``d`` the chord slopes); the acceleration at knot ``i`` is
    ``(6 d_i - 4 m_i - 2 m_{i+1}) / h_i``. Same values as ``scipy.interpolate.CubicSpline(...,
    bc_type="clamped")``, ~10x cheaper.
    """
    from scipy.linalg import solve_banded

    w = np.asarray(waypoints, dtype=float)
    tk = np.asarray(knot_times, dtype=float)
    N = w.shape[0]
    h = np.diff(tk)
    dl = np.diff(w, axis=0) / h[:, None]
    hm, hp = h[:-1], h[1:]
    ab = np.zeros((3, N - 2))
    ab[1] = 2.0 * (hm + hp)
    ab[0, 1:] = hm[:-1]
    ab[2, :-1] = hp[1:]
    rhs = 3.0 * (hp[:, None] * dl[:-1] + hm[:, None] * dl[1:])
    m = solve_banded((1, 1), ab, rhs)
    M = np.concatenate([m, np.zeros((1, w.shape[1]))])
    acc = (6.0 * dl[1:] - 4.0 * M[:-1] - 2.0 * M[1:]) / hp[:, None]
    return m, acc


#: Time factors of the spline start's first scan (times the stop plan's segment durations).
SPLINE_ALPHAS = (0.4, 0.5, 0.6, 0.7, 0.8, 1.0)


def _start_spline(
    problem: KnotStateProblem, d_stop: _Arr, dwell: NDArray[np.bool_], budget: int
) -> tuple[_Arr, float]:
    """The clamped-spline start with its segment times searched.

    The spline through the waypoints is timed by ``alpha`` x the stop plan's segment durations
    (a scan over :data:`SPLINE_ALPHAS`), then per-segment factors are refined by Nelder-Mead
    on their logarithms (``budget`` chains); its knot states, projected onto the admissible
    set, are the start. Returns ``(x (dim,), total_s)``.
    """
    w = problem.waypoints
    floor = 1e-6 * max(float(d_stop.sum()), 1e-3)
    base = np.maximum(d_stop, floor)

    def knot_states(logf: _Arr) -> tuple[_Arr, _Arr]:
        d = base * np.exp(logf)
        V, A = spline_states(w, np.concatenate([[0.0], np.cumsum(d)]))
        V = np.where(dwell[:, None], 0.0, V)
        A = np.where(dwell[:, None], 0.0, A)
        return project_states(V, A, problem.vmax, problem.amax, problem.jmax)

    def states(logf: _Arr) -> _Arr:
        return problem.encode(*knot_states(logf))

    def total(logf: _Arr) -> float:
        if problem.has_position:
            t = problem.totals(states(logf)[None])[0]
            return float(t) if math.isfinite(t) else math.inf
        try:  # admissible by construction: the plain chain is the total
            return float(sum(problem.chain.durations(*knot_states(logf))))
        except SegmentRefused:
            return math.inf

    nseg = problem.n_waypoints - 1
    scan = [(total(np.full(nseg, math.log(a))), a) for a in SPLINE_ALPHAS]
    f0, a0 = min(scan)
    z0 = np.full(nseg, math.log(a0))
    if budget > 0 and math.isfinite(f0):
        z, f, _ = _nelder_mead(total, z0, np.full(nseg, 0.1), budget, lo=-4.0, hi=2.0)
        if f < f0:
            z0, f0 = z, f
    return states(z0), f0


def _start_chord(problem: KnotStateProblem, d_stop: _Arr) -> tuple[_Arr, _Arr]:
    """Velocity along the chord of the neighbours over the stop plan's time, zero acceleration;
    zero where the joint reverses direction at the knot."""
    w = problem.waypoints
    span = (d_stop[1:] + d_stop[:-1])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        V = np.where(span > 0, (w[2:] - w[:-2]) / span, 0.0)
    same_sign = np.sign(w[2:] - w[1:-1]) * np.sign(w[1:-1] - w[:-2]) > 0
    V = np.where(same_sign, V, 0.0)
    return V, np.zeros_like(V)


def _starts(
    problem: KnotStateProblem, names, spline_fes: int = 0
) -> tuple[list[StartPoint], _Arr]:
    d_stop = _stop_durations(problem)
    dwell = _dwell_mask(problem.waypoints)
    out: list[tuple[str, _Arr]] = []
    for item in names:
        if problem.dim == 0:  # N = 2: nothing to choose, rest-to-rest
            out = [("zero", np.zeros(0))]
            break
        if not isinstance(item, str):
            label = "given"
            if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
                label, item = item  # a named array: ("poly353", x)
            x = np.asarray(item, dtype=float).reshape(-1)
            if x.shape != (problem.dim,):
                raise InputError(
                    f"a start given as an array must have {problem.dim} entries (normalised "
                    f"knot states), got shape {np.shape(item)}"
                )
            out.append((label, x))
            continue
        if item not in START_NAMES:
            raise InputError(f"unknown start {item!r}; expected one of {START_NAMES} or arrays")
        if item == "zero":
            out.append(("zero", np.zeros(problem.dim)))
            continue
        if item == "poly353":
            st = _start_poly353(problem)
            cands = [] if st is None else [("poly353", st)]
        elif item == "spline":
            x, _ = _start_spline(problem, d_stop, dwell, spline_fes)
            out.append(("spline", x))
            continue
        else:
            cands = [("chord", _start_chord(problem, d_stop))]
        for name, (V, A) in cands:
            V = np.where(dwell[:, None], 0.0, V)
            A = np.where(dwell[:, None], 0.0, A)
            V, A = project_states(V, A, problem.vmax, problem.amax, problem.jmax)
            out.append((name, problem.encode(V, A)))
    if not out:
        raise InputError("starts must name at least one start state")
    X = np.array([x for _, x in out]).reshape(len(out), problem.dim)
    totals = problem.totals(X)
    pts = [StartPoint(name, x, float(t)) for (name, x), t in zip(out, totals, strict=True)]
    return pts, d_stop


def _scales(problem: KnotStateProblem, X: _Arr, d_stop: _Arr) -> _Arr:
    """Per-coordinate scale ``(dim,)`` of the normalised states (velocity: a characteristic
    velocity of the joint over vmax; acceleration: 1)."""
    k, n = problem.n_waypoints - 2, problem.n_joints
    h = problem.dim // 2
    if k == 0:
        return np.zeros(0)
    dq = np.abs(np.diff(problem.waypoints, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        chord = np.where(d_stop[:, None] > 0, dq / d_stop[:, None], 0.0).max(axis=0)
    seen = np.abs(X[:, :h]).reshape(X.shape[0], k, n).max(axis=(0, 1)) * problem.vmax
    vchar = np.maximum(2.0 * chord, seen)
    su = np.clip(vchar / problem.vmax, 1e-6, 1.0)
    return np.concatenate([np.tile(su, k), np.ones(h)])


def _optimizer_box(
    problem: KnotStateProblem, X: _Arr, scale: _Arr, radius: float
) -> _Arr:
    """``(dim, 2)`` box: the hull of the start states ``X (k, dim)``, widened by ``radius`` x
    the per-coordinate scale, inside ``[-1, 1]``."""
    half = radius * scale
    lo = np.maximum(X.min(axis=0) - half, -1.0)
    hi = np.minimum(X.max(axis=0) + half, 1.0)
    hi = np.maximum(hi, np.minimum(lo + 1e-9, 1.0))
    lo = np.minimum(lo, hi - 1e-9)
    return np.stack([lo, hi], axis=1)
