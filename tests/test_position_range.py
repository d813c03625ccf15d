"""The exact position range of ruckig segments (the jerk-limited planner's range check, made
per joint and in plain floats for speed): against ruckig's own ``at_time`` on a dense grid and
against the numpy closed forms of ``phase_extrema``."""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, Ruckig, Trajectory

from planner.trajectory.jerk_limited import (
    SegmentChain,
    _phase_table,
    phase_extrema,
    profile_position_range,
)


def _segment(rng: np.random.Generator, n: int = 3):
    vmax, amax, jmax = np.full(n, 1.5), np.full(n, 3.0), np.full(n, 20.0)
    inp, out = InputParameter(n), Trajectory(n)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = vmax.tolist(), amax.tolist(), \
        jmax.tolist()
    # admissible states (|a| <= amax, |v| + a^2 / (2 jmax) <= vmax): no brake pre-profile
    a0, a1 = rng.uniform(-0.8, 0.8, (2, n)) * amax
    v0 = rng.uniform(-0.7, 0.7, n) * (vmax - a0**2 / (2 * jmax))
    v1 = rng.uniform(-0.7, 0.7, n) * (vmax - a1**2 / (2 * jmax))
    inp.current_position, inp.target_position = rng.uniform(-1, 1, (2, n)).tolist()
    inp.current_velocity, inp.current_acceleration = v0.tolist(), a0.tolist()
    inp.target_velocity, inp.target_acceleration = v1.tolist(), a1.tolist()
    Ruckig(n).calculate(inp, out)
    return out


def test_profile_range_matches_dense_ruckig_sampling_and_the_numpy_closed_forms():
    rng = np.random.default_rng(7)
    for _ in range(25):
        seg = _segment(rng)
        lo, hi = profile_position_range(seg)
        t = np.append(np.linspace(0.0, seg.duration, 4001), seg.duration)
        q = np.array([seg.at_time(x)[0] for x in t])
        step = seg.duration / 4000
        gap = 3.0 * step**2 / 8 + 1e-12  # a sampled extremum misses by <= amax dt^2 / 8
        assert np.all(lo <= q.min(axis=0) + 1e-12) and np.all(hi >= q.max(axis=0) - 1e-12)
        assert np.all(q.min(axis=0) - lo <= gap) and np.all(hi - q.max(axis=0) <= gap)
        # the numpy closed forms (used for the trajectory's peaks) give the same numbers
        rows = [_phase_table(p, 0.0) for p in seg.profiles[0]]
        S = np.array([r[0] for r in rows])
        P0, V0, A0, J = (np.array([r[i] for r in rows]) for i in (1, 2, 3, 4))
        ends = np.concatenate([S[:, 1:], np.full((S.shape[0], 1), seg.duration)], axis=1)
        qmin, qmax, _, _, _ = phase_extrema(P0, V0, A0, J, np.maximum(ends - S, 0.0))
        np.testing.assert_allclose(lo, qmin.min(axis=1), rtol=0, atol=1e-14)
        np.testing.assert_allclose(hi, qmax.max(axis=1), rtol=0, atol=1e-14)
        # a subset of joints gives those joints' values
        sub_lo, sub_hi = profile_position_range(seg, [2, 0])
        np.testing.assert_array_equal(sub_lo, lo[[2, 0]])
        np.testing.assert_array_equal(sub_hi, hi[[2, 0]])


def test_segment_range_is_exact_only_where_the_bound_leaves_the_range():
    W = np.array([[0.0, 0.0], [1.0, 0.2], [0.0, 0.4]])
    chain = SegmentChain(W, [1.0, 1.0], [2.0, 2.0], [10.0, 10.0])
    d = chain.segment(0, [0.0, 0.0], [0.0, 0.0], [0.5, 0.1], [0.0, 0.0])
    exact_lo, exact_hi = profile_position_range(chain.ruckig_trajectory)
    # joint 1 range tight (its bound leaves it), joint 2 wide (its bound is inside)
    lower, upper = np.array([-0.01, -10.0]), np.array([1.01, 10.0])
    lo, hi = chain.segment_range(0, d, lower, upper)
    assert lo[0] == exact_lo[0] and hi[0] == exact_hi[0]
    half = 0.5 * 1.0 * d
    assert lo[1] == min(0.0, 0.1 - half) and hi[1] == max(0.2, 0.1 + half)
    assert lo[1] <= exact_lo[1] and hi[1] >= exact_hi[1]  # a true bound, inside the range
