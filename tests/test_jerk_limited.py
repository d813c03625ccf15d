"""The jerk-limited via-point family (ruckig segments) and its knot-state search.

Every check compares against numbers the planner did not produce: fresh ruckig calls sampled
with ruckig's own ``at_time`` at 1 ms, ruckig's profiles and position extrema, closed forms of
rest-to-rest motions, and ruckig's brake decision.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

from planner.baseline.ruckig_stop import ruckig_stop
from planner.case import load_paper_case
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.optimize import ALGORITHMS, minimize
from planner.timing import CoupledTimingProblem, reference_optimum
from planner.timing.knot_states import (
    KnotStateProblem,
    plan_jerk_limited,
    project_states,
    spline_states,
)
from planner.trajectory.jerk_limited import JerkLimitedTrajectory, knot_violation
from planner.trajectory.poly353 import Trajectory353

REL = 1e-9


# --------------------------------------------------------------------------------------------
# Independent tools: fresh ruckig calls
# --------------------------------------------------------------------------------------------


def _fresh_segment(w0, v0, a0, w1, v1, a1, vmax, amax, jmax) -> Trajectory:
    n = len(w0)
    otg, inp, out = Ruckig(n), InputParameter(n), Trajectory(n)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        list(map(float, w0)), list(map(float, v0)), list(map(float, a0)))
    inp.target_position, inp.target_velocity, inp.target_acceleration = (
        list(map(float, w1)), list(map(float, v1)), list(map(float, a1)))
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
        list(map(float, vmax)), list(map(float, amax)), list(map(float, jmax)))
    otg.calculate(inp, out)
    return out


def _independent_check(traj: JerkLimitedTrajectory, lim: JointLimits) -> None:
    """Rebuild every segment with a fresh ruckig call and check it densely (1 ms) and on its
    profiles: limits within 1e-9 relative, waypoints hit, acceleration continuous."""
    W, V, A = traj.waypoints, traj.velocities, traj.accelerations
    vmax, amax, jmax = lim.velocity, lim.acceleration, lim.jerk
    n = W.shape[1]
    prev_end = None
    for k in range(W.shape[0] - 1):
        seg = _fresh_segment(W[k], V[k], A[k], W[k + 1], V[k + 1], A[k + 1], vmax, amax, jmax)
        assert seg.duration == pytest.approx(traj.segment_durations[k], rel=1e-12, abs=1e-12)
        ts = np.append(np.arange(0.0, seg.duration, 1e-3), seg.duration)
        st = np.array([np.concatenate(seg.at_time(t)) for t in ts])  # (T, 3n)
        q, qd, qdd = st[:, :n], st[:, n : 2 * n], st[:, 2 * n :]
        assert np.all(np.abs(qd) <= vmax * (1 + REL))
        assert np.all(np.abs(qdd) <= amax * (1 + REL))
        if len(ts) > 2:
            fd = np.abs(np.diff(qdd, axis=0)) / np.diff(ts)[:, None]
            assert np.all(fd <= jmax * (1 + REL) + 1e-12)
        for j, prof in enumerate(seg.profiles[0]):
            assert prof.brake.duration == 0.0
            t, jj, a, v = (np.array(x) for x in (prof.t, prof.j, prof.a, prof.v))
            assert np.all(np.abs(jj[t > 0]) <= jmax[j] * (1 + REL))
            assert np.all(np.abs(a) <= amax[j] * (1 + REL))
            assert np.all(np.abs(v) <= vmax[j] * (1 + REL))
            # velocity extremum inside a phase where the acceleration crosses zero
            cross = (a[:-1] * a[1:] < 0) & (jj != 0)
            vz = v[:-1][cross] - a[:-1][cross] ** 2 / (2 * jj[cross])
            assert np.all(np.abs(vz) <= vmax[j] * (1 + REL))
        # waypoints hit at the knots; acceleration continuous across them
        np.testing.assert_allclose(q[0], W[k], atol=1e-12)
        end = seg.at_time(seg.duration)
        np.testing.assert_allclose(end[0], W[k + 1], atol=1e-8)
        if prev_end is not None:
            np.testing.assert_allclose(qd[0], prev_end[1], atol=1e-9 * vmax.max())
            np.testing.assert_allclose(qdd[0], prev_end[2], atol=1e-9 * amax.max())
        prev_end = end
    # the planner's own evaluation agrees with ruckig at the knots
    np.testing.assert_allclose(traj.evaluate(traj.knots, 0), W, atol=1e-8)


def _stop_total_fresh(W, lim) -> float:
    z = np.zeros(W.shape[1])
    return sum(
        _fresh_segment(W[k], z, z, W[k + 1], z, z, lim.velocity, lim.acceleration,
                       lim.jerk).duration
        for k in range(W.shape[0] - 1)
    )


# --------------------------------------------------------------------------------------------
# The paper's case
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper():
    """Paper case, velocity 80 deg/s, acceleration and jerk limits = the 3-5-3 plan's peaks."""
    case = load_paper_case()
    W = case.waypoints
    ref = reference_optimum(CoupledTimingProblem(W, case.limits))
    pk = Trajectory353(W, ref.durations).peaks()
    # a joint that does not move has zero peaks; 1 rad/s^2 and 1 rad/s^3 are harmless there
    acc = np.where(pk.qdd > 0, pk.qdd, 1.0)
    jerk = np.where(pk.qddd > 0, pk.qddd, 1.0)
    lim = JointLimits(velocity=case.limits.velocity, acceleration=acc, jerk=jerk)
    plan = plan_jerk_limited(W, lim, seed=0)
    return W, lim, plan, ref


def test_paper_plan_feasible_independent(paper):
    W, lim, plan, _ = paper
    traj = plan.trajectory
    assert traj.n_waypoints == 4 and traj.n_joints == 6
    assert np.all(traj.brake_durations == 0.0)
    _independent_check(traj, lim)
    assert plan.total_s == pytest.approx(traj.duration)
    assert plan.total_s == pytest.approx(float(np.sum(plan.segment_durations)), rel=1e-12)


def test_paper_plan_beats_stop_and_353(paper):
    W, lim, plan, ref = paper
    stop = _stop_total_fresh(W, lim)
    assert plan.stop_total_s == pytest.approx(stop, rel=1e-12)
    assert plan.total_s <= stop
    # the 3-5-3 knot states chained with ruckig (an independent ruckig chain)
    tr = Trajectory353(W, ref.durations)
    kv, ka = tr.evaluate(tr.knots, 1), tr.evaluate(tr.knots, 2)
    t353 = sum(
        _fresh_segment(W[k], kv[k], ka[k], W[k + 1], kv[k + 1], ka[k + 1], lim.velocity,
                       lim.acceleration, lim.jerk).duration
        for k in range(3)
    )
    assert plan.total_s < t353 < ref.total_s
    assert plan.total_s <= 6.40  # the target of scripts/bench_jerk_limited.py


def test_paper_plan_deterministic(paper):
    W, lim, plan, _ = paper
    again = plan_jerk_limited(W, lim, seed=0)
    assert again.x.tobytes() == plan.x.tobytes()
    assert again.total_s == plan.total_s
    assert [r.total_s for r in again.runs] == [r.total_s for r in plan.runs]


def test_peaks_exact_against_ruckig(paper):
    W, lim, plan, _ = paper
    traj = plan.trajectory
    pk = traj.peaks()
    sp = traj.segment_peaks()
    assert sp.qd.shape == (3, 6)
    np.testing.assert_array_equal(sp.qd.max(axis=0), pk.qd)
    V, A = traj.velocities, traj.accelerations
    lo, hi = np.full(6, np.inf), np.full(6, -np.inf)
    r_lo, r_hi = np.full(6, np.inf), np.full(6, -np.inf)
    acc = np.zeros(6)
    jerk = np.zeros(6)
    for k in range(3):
        seg = _fresh_segment(W[k], V[k], A[k], W[k + 1], V[k + 1], A[k + 1], lim.velocity,
                             lim.acceleration, lim.jerk)
        ts = np.append(np.arange(0.0, seg.duration, 1e-4), seg.duration)
        q = np.array([seg.at_time(t)[0] for t in ts])
        lo, hi = np.minimum(lo, q.min(axis=0)), np.maximum(hi, q.max(axis=0))
        ext = seg.position_extrema
        r_lo = np.minimum(r_lo, [e.min for e in ext])
        r_hi = np.maximum(r_hi, [e.max for e in ext])
        for j, prof in enumerate(seg.profiles[0]):
            acc[j] = max(acc[j], np.abs(prof.a).max())
            jerk[j] = max(jerk[j], np.abs(np.array(prof.j)[np.array(prof.t) > 0]).max())
    # exact extrema: never inside the sampled range, and close to it (0.1 ms grid: the
    # sampled extremum misses by at most amax dt^2 / 8)
    assert np.all(pk.q_min <= lo + 1e-15) and np.all(pk.q_max >= hi - 1e-15)
    gap = lim.acceleration * 1e-8 / 8 + 1e-12
    assert np.all(lo - pk.q_min <= gap) and np.all(pk.q_max - hi <= gap)
    # ruckig 0.19's position_extrema skips extrema inside zero-jerk phases: ours contain its
    assert np.all(pk.q_min <= r_lo + 1e-15) and np.all(pk.q_max >= r_hi - 1e-15)
    np.testing.assert_allclose(pk.qdd, acc, rtol=1e-12)
    np.testing.assert_allclose(pk.qddd, jerk, rtol=1e-12)
    # velocity: dense sampling from below, never above the exact peak
    s = traj.sample(1e-3)
    assert np.all(np.abs(s.qd).max(axis=0) <= pk.qd * (1 + 1e-12))
    assert np.all(np.abs(s.qd).max(axis=0) >= pk.qd - lim.acceleration * 1e-3)
    assert set(traj.knots) <= set(s.t)


# --------------------------------------------------------------------------------------------
# Stop-at-every-waypoint baseline
# --------------------------------------------------------------------------------------------


def test_ruckig_stop_equals_independent_calls():
    W = np.array([[0.0, 0.3, -0.2], [0.8, -0.4, 0.1], [1.5, 0.2, 0.9], [0.4, 0.2, -0.3]])
    lim = JointLimits.uniform(3, velocity=1.2, acceleration=3.0, jerk=20.0)
    res = ruckig_stop(W, lim)
    assert res.total_s == pytest.approx(_stop_total_fresh(W, lim), rel=1e-12)
    assert np.all(res.trajectory.velocities == 0.0)


def test_ruckig_stop_closed_form_single_joint():
    # rest-to-rest with the velocity and acceleration limits reached: T = D/v + v/a + a/j
    v, a, j = 1.0, 2.0, 10.0
    W = np.array([[0.0], [2.0], [5.0], [4.0]])
    lim = JointLimits.uniform(1, velocity=v, acceleration=a, jerk=j)
    res = ruckig_stop(W, lim)
    expect = [d / v + v / a + a / j for d in (2.0, 3.0)]
    # D = 1: cruise still reached (D >= v (v/a + a/j) = 0.7)
    expect.append(1.0 / v + v / a + a / j)
    np.testing.assert_allclose(res.segment_durations, expect, rtol=1e-9)


# --------------------------------------------------------------------------------------------
# Knot states: admissibility, the problem, the search
# --------------------------------------------------------------------------------------------


def test_knot_violation_matches_ruckig_brake():
    rng = np.random.default_rng(3)
    vmax, amax, jmax = 1.0, 2.0, 5.0
    otg, inp, out = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
    inp.current_position, inp.target_position = [0.0], [3.0]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    checked = 0
    for _ in range(400):
        v, a = rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0)
        g = abs(v) + a * a / (2 * jmax) - vmax
        if abs(g) < 1e-6:
            continue
        viol = knot_violation(np.array([v]), np.array([a]), np.array([vmax]),
                              np.array([amax]), np.array([jmax]))[0]
        # leaving the state with the acceleration pointing along v is what ruckig brakes for;
        # the mirrored state (-v, a) tests the other half of the symmetric condition
        for vv in (v, -v) if a * v >= 0 else (-v, v):
            inp.current_velocity, inp.current_acceleration = [vv], [a]
            otg.calculate(inp, out)
            if a * vv > 0:
                assert (out.profiles[0][0].brake.duration > 0) == (viol > 0)
                checked += 1
    assert checked > 100


def test_problem_contract_and_all_algorithms():
    W = np.array([[0.0, 0.0], [0.6, -0.3], [1.2, 0.4]])
    lim = JointLimits.uniform(2, velocity=1.0, acceleration=2.0, jerk=10.0)
    p = KnotStateProblem(W, lim)
    assert p.dim == 4 and p.bounds.shape == (4, 2)
    assert np.all(p.bounds == [-1.0, 1.0])
    X = np.random.default_rng(0).uniform(-1, 1, (50, 4))
    f = p(X)
    assert f.shape == (50,) and np.all(np.isfinite(f))
    feas = p.is_feasible(X)
    assert feas.any() and (~feas).any()
    assert np.all(f[~feas] > p.upper_bound)
    assert np.all(f[feas] <= p.upper_bound)
    assert p(np.full((1, 4), np.nan))[0] > p.upper_bound
    x = X[np.argmax(feas)]
    V, A = p.decode(x)
    np.testing.assert_allclose(p.encode(V, A), x)
    assert p.trajectory(x).duration == pytest.approx(f[np.argmax(feas)], rel=1e-12)
    for name in sorted(ALGORITHMS):
        res = minimize(p, p.bounds, algorithm=name, pop_size=10, max_fes=60, seed=1)
        assert np.isfinite(res.fun) and res.x.shape == (4,)


def test_penalty_graded_toward_feasible():
    W = np.array([[0.0], [1.0], [2.0]])
    lim = JointLimits.uniform(1, velocity=1.0, acceleration=2.0, jerk=10.0)
    p = KnotStateProblem(W, lim)
    # u = 1 with w = 0.9 needs a brake: |v| + a^2/(2j) = 1 + 0.162 > vmax
    vals = [p(np.array([[1.0 * s, 0.9 * s]]))[0] for s in (1.0, 0.98, 0.96, 0.94)]
    assert vals[0] > vals[1] > vals[2] > vals[3] > p.upper_bound
    assert p(np.array([[0.5, 0.0]]))[0] < p.upper_bound


def test_position_range_penalised_exactly():
    # one joint passing a waypoint at speed overshoots the last waypoint's value
    W = np.array([[0.0], [1.0], [1.05]])
    lim0 = JointLimits.uniform(1, velocity=1.0, acceleration=2.0, jerk=10.0)
    x = np.array([0.9, 0.0])
    traj = KnotStateProblem(W, lim0).trajectory(x)
    seg = _fresh_segment(W[1], [0.9], [0.0], W[2], [0.0], [0.0], [1.0], [2.0], [10.0])
    ts = np.append(np.arange(0.0, seg.duration, 1e-4), seg.duration)
    q_max = max(seg.at_time(t)[0][0] for t in ts)  # within 2 * 1e-8 / 8 of the true maximum
    assert q_max > 1.05 + 1e-3 and traj.peaks().q_max[0] == pytest.approx(q_max, abs=3e-9)
    lim = JointLimits(lower=-1.0, upper=1.1, velocity=1.0, acceleration=2.0, jerk=10.0, n=1)
    p = KnotStateProblem(W, lim)
    v = p.violation(x[None])[0]
    assert v == pytest.approx((q_max - 1.1) / 2.1, abs=2e-9)
    assert p(x[None])[0] > p.upper_bound
    plan = plan_jerk_limited(W, lim, max_fes=60, polish_fes=600)
    assert plan.trajectory.peaks().q_max[0] <= 1.1 + 1e-12


def test_spline_states_match_scipy():
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(5)
    W = rng.normal(size=(6, 3))
    tk = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 2.0, 5))])
    cs = CubicSpline(tk, W, bc_type="clamped")
    V, A = spline_states(W, tk)
    np.testing.assert_allclose(V, cs(tk[1:-1], 1), atol=1e-12)
    np.testing.assert_allclose(A, cs(tk[1:-1], 2), atol=1e-12)


def test_project_states_admissible():
    vmax, amax, jmax = np.array([1.0, 2.0]), np.array([3.0, 1.0]), np.array([4.0, 50.0])
    rng = np.random.default_rng(2)
    V, A = rng.normal(size=(20, 2)) * 3, rng.normal(size=(20, 2)) * 3
    V2, A2 = project_states(V, A, vmax, amax, jmax)
    assert np.all(knot_violation(V2, A2, vmax, amax, jmax) == 0.0)
    ok = knot_violation(V, A, vmax, amax, jmax) == 0.0
    np.testing.assert_array_equal(V2[ok & (np.abs(V) < 0.5)], V[ok & (np.abs(V) < 0.5)])


def test_ur5_like_many_waypoints_plan_independent():
    W = np.radians([[0, -90, 90], [30, -70, 80], [60, -60, 60], [90, -80, 100], [60, -100, 110],
                    [20, -110, 120]])
    lim = JointLimits.uniform(3, velocity=3.15, acceleration=6.0, jerk=60.0)
    plan = plan_jerk_limited(W, lim, max_fes=200, polish_fes=1500, seed=3)
    _independent_check(plan.trajectory, lim)
    assert plan.total_s <= _stop_total_fresh(W, lim)


# --------------------------------------------------------------------------------------------
# Bad input and degenerate tasks
# --------------------------------------------------------------------------------------------


W3 = np.array([[0.0, 0.0], [0.5, 0.2], [1.0, -0.1]])


def test_missing_limits_message():
    with pytest.raises(InputError, match="needs acceleration and jerk limits"):
        plan_jerk_limited(W3, JointLimits.uniform(2, velocity=1.0))
    with pytest.raises(InputError, match="needs acceleration and jerk limits"):
        KnotStateProblem(W3, JointLimits.uniform(2, velocity=1.0, acceleration=2.0))
    with pytest.raises(InputError, match="needs acceleration and jerk limits"):
        ruckig_stop(W3, JointLimits.uniform(2, velocity=1.0, jerk=3.0))


@pytest.mark.parametrize(
    "acc, jerk", [(0.0, 5.0), (2.0, 0.0), (-1.0, 5.0), (2.0, -3.0), (math.inf, 5.0),
                  (2.0, math.inf), (math.nan, 5.0)]
)
def test_non_positive_limits(acc, jerk):
    with pytest.raises(InputError, match="jerk-limited planner needs acceleration and jerk"):
        JerkLimitedTrajectory(W3, None, None, 1.0, acc, jerk)
    if math.isfinite(acc) and math.isfinite(jerk):
        with pytest.raises(InputError):  # JointLimits itself rejects values <= 0
            JointLimits.uniform(2, velocity=1.0, acceleration=acc, jerk=jerk)


def test_hand_knot_states_outside_limits():
    with pytest.raises(InputError, match=r"inner waypoint 1, joint 2 exceeds the limits"):
        JerkLimitedTrajectory(W3, [[0.1, 1.01]], [[0.0, 0.0]], 1.0, 2.0, 5.0)
    # |v| < vmax but |v| + a^2 / (2 jmax) = 0.9 + 0.4 > vmax: ruckig would have to brake
    with pytest.raises(InputError, match=r"\|v\| \+ a\^2/\(2 jmax\)"):
        JerkLimitedTrajectory(W3, [[0.9, 0.0]], [[2.0, 0.0]], 1.0, 2.0, 5.0)
    with pytest.raises(InputError, match="exceeds the limits"):
        JerkLimitedTrajectory(W3, [[0.0, 0.0]], [[0.0, -2.5]], 1.0, 2.0, 5.0)
    with pytest.raises(InputError, match=r"shape \(1, 2\)"):
        JerkLimitedTrajectory(W3, [[0.0, 0.0], [0.0, 0.0]], None, 1.0, 2.0, 5.0)


def test_ruckig_refusal_is_a_clear_error():
    # joint 2 needs hours to pass its knot at 1 rad/s under a 1.4e-4 rad/s^2 limit; ruckig
    # cannot synchronise joint 1 to that and returns ErrorTrajectoryDuration
    with pytest.raises(InputError, match="ruckig refused segment 1 .*ErrorTrajectoryDuration"):
        JerkLimitedTrajectory([[0.0, 0.0], [1.0, 1e-4], [2.0, 2e-4]], [[0.5, 1.0]], [[0.0, 0.0]],
                              [1.0, 1.4], [1.0, 1.4e-4], [1.0, 5e-4])
    # the search treats such a row as infeasible (graded), never as a plan
    lim = JointLimits(velocity=[1.0, 1.4], acceleration=[1.0, 1.4e-4], jerk=[1.0, 5e-4])
    p = KnotStateProblem([[0.0, 0.0], [1.0, 1e-4], [2.0, 2e-4]], lim)
    x = p.encode([[0.5, 1.0]], [[0.0, 0.0]])
    assert p.violation(x[None])[0] > 1.0 and p(x[None])[0] > p.upper_bound


def test_dwell_plans():
    W = np.array([[0.0, 0.0], [0.5, 0.2], [0.5, 0.2], [1.0, -0.1]])
    traj = JerkLimitedTrajectory(W, np.zeros((2, 2)), np.zeros((2, 2)), 1.0, 2.0, 5.0)
    assert traj.segment_durations[1] == 0.0
    assert traj.knots[1] == traj.knots[2]
    s = traj.sample(0.01)
    assert np.all(np.isfinite(s.q)) and np.all(np.diff(s.t) > 0)
    np.testing.assert_allclose(traj.evaluate(traj.knots), W, atol=1e-8)
    lim = JointLimits.uniform(2, velocity=1.0, acceleration=2.0, jerk=5.0)
    plan = plan_jerk_limited(W, lim, max_fes=60, polish_fes=600)
    _independent_check(plan.trajectory, lim)
    assert plan.total_s <= traj.duration + 1e-12
    # two points, and two equal points
    assert plan_jerk_limited(W[:2], lim).total_s == pytest.approx(traj.segment_durations[0])
    assert plan_jerk_limited(W[1:3], lim).total_s == 0.0


def test_several_seeds_keep_the_best():
    W = np.array([[0.0, 0.0], [0.6, -0.3], [1.2, 0.4], [0.5, 0.9]])
    lim = JointLimits.uniform(2, velocity=1.0, acceleration=2.0, jerk=10.0)
    plan = plan_jerk_limited(W, lim, seeds=[0, 1, 2], max_fes=100, polish_fes=600)
    assert [r.seed for r in plan.runs] == [0, 1, 2]
    assert plan.total_s == pytest.approx(min(r.total_s for r in plan.runs))
    assert plan.best_seed in (0, 1, 2)
    single = plan_jerk_limited(W, lim, seed=plan.best_seed, max_fes=100, polish_fes=600)
    assert single.total_s == plan.total_s


def test_unreachable_range_is_infeasible():
    from planner.errors import InfeasibleError

    W = np.array([[0.0], [0.5], [1.0]])
    lim = JointLimits(lower=-1.0, upper=0.9, velocity=1.0, acceleration=2.0, jerk=10.0, n=1)
    with pytest.raises(InfeasibleError, match="no feasible jerk-limited plan") as info:
        plan_jerk_limited(W, lim, max_fes=40, polish_fes=200)
    assert info.value.min_violation > 0
