"""TOPP-RA reference (planner.baseline.toppra): closed forms, limits, path fidelity."""

import math

import numpy as np
import pytest
from scipy.interpolate import PPoly

from planner.baseline import (
    LIMIT_TOLERANCE,
    PPolyPath,
    Straightened353Path,
    retime_path,
    retime_ppoly,
    retime_spline,
)
from planner.errors import InputError
from planner.trajectory.poly353 import Trajectory353

# Table 8 of the paper (rad) and the max-synchronised durations of Table 10 (s)
TABLE8 = np.array(
    [
        [-0.1974, 2.6103, -1.4271, -0.0014, -0.1634, 1.2424],
        [0.2113, 2.7113, -1.4272, -0.0608, -0.1603, 1.8252],
        [1.7682, 3.6742, -1.4272, -0.0764, -0.1623, 0.5747],
        [2.6180, 3.8563, -1.4272, -0.0005, -0.1668, 1.5479],
    ]
)
DURATIONS = np.array([2.6945, 3.7020, 3.4843])
VMAX = math.radians(80.0)


def _plan():
    traj = Trajectory353(TABLE8, DURATIONS)
    t = np.linspace(0.0, traj.duration, 200001)
    return traj, np.abs(traj.evaluate(t, 2)).max(axis=0)


def test_straight_line_matches_bang_coast_bang_closed_form():
    # q(s) = s * d on s in [0, 1]: a straight joint-space line, constant tangent
    d = np.array([1.0, -0.5])
    c = np.zeros((2, 1, 2))
    c[0, 0] = d  # slope
    path = PPolyPath(PPoly(c, [0.0, 1.0]))
    v, a = np.array([0.5, 10.0]), np.array([2.0, 10.0])
    res = retime_path(path, v, a, n_grid=2000)
    # joint 1 binds: distance 1 rad, v = 0.5, a = 2 -> T = D/v + v/a = 2.25 s
    assert res.duration == pytest.approx(2.25, rel=2e-3)
    assert res.peak_velocity[0] == pytest.approx(0.5, rel=1e-3)
    assert res.peak_acceleration[0] == pytest.approx(2.0, rel=1e-2)
    # short move: never reaches v -> T = 2 sqrt(D/a)
    res2 = retime_path(path, np.array([5.0, 5.0]), np.array([2.0, 10.0]), n_grid=2000)
    assert res2.duration == pytest.approx(2.0 * math.sqrt(1.0 / 2.0), rel=2e-3)


def test_same_path_is_no_slower_than_the_plan_and_respects_limits():
    traj, amax = _plan()
    res = retime_ppoly(traj.to_ppoly(), VMAX, amax)
    # the plan itself is feasible for these limits, so the time-optimal retiming is faster
    assert res.duration <= traj.duration + 1e-6
    assert res.velocity_ratio <= 1 + LIMIT_TOLERANCE
    assert res.acceleration_ratio <= 1 + LIMIT_TOLERANCE
    assert np.all(np.abs(res.qd) <= VMAX * (1 + LIMIT_TOLERANCE))
    # starts and ends at rest on the first and last waypoints
    np.testing.assert_allclose(res.q[0], TABLE8[0], atol=1e-9)
    np.testing.assert_allclose(res.q[-1], TABLE8[3], atol=1e-9)
    assert np.max(np.abs(res.qd[0])) < 1e-9 and np.max(np.abs(res.qd[-1])) < 1e-9


def test_same_path_stays_on_the_planned_geometric_path():
    traj, amax = _plan()
    pp = traj.to_ppoly()
    path = Straightened353Path(pp)
    np.testing.assert_allclose(path(path.knots), TABLE8, atol=1e-12)
    res = retime_ppoly(pp, VMAX, amax)
    # every via point is passed (closest sample within one sample step of motion)
    for k in (1, 2):
        dist = np.linalg.norm(res.q - TABLE8[k], axis=1).min()
        assert dist < VMAX * 0.002 * math.sqrt(6)
    # the straightened path is the same curve: the plan's samples in segment 1 lie on it
    t = np.linspace(0.0, DURATIONS[0], 11)
    q = pp(t)
    lam = (q - TABLE8[0]) @ (TABLE8[1] - TABLE8[0]) / np.sum((TABLE8[1] - TABLE8[0]) ** 2)
    np.testing.assert_allclose(path(lam * DURATIONS[0] / 3.0), q, atol=1e-12)


def test_spline_path_passes_through_waypoints_within_limits():
    _, amax = _plan()
    res = retime_spline(TABLE8, VMAX, amax)
    assert res.velocity_ratio <= 1 + LIMIT_TOLERANCE
    assert res.acceleration_ratio <= 1 + LIMIT_TOLERANCE
    np.testing.assert_allclose(res.q[0], TABLE8[0], atol=1e-9)
    np.testing.assert_allclose(res.q[-1], TABLE8[3], atol=1e-9)
    for k in (1, 2):
        assert np.linalg.norm(res.q - TABLE8[k], axis=1).min() < 0.01
    s = res.summary()
    assert set(s) >= {"duration_s", "peak_velocity_rad_s", "peak_acceleration_rad_s2"}
    assert len(s["peak_jerk_rad_s3"]) == 6


def test_bad_limits_are_rejected_with_the_values():
    traj, _ = _plan()
    with pytest.raises(InputError, match="acceleration"):
        retime_ppoly(traj.to_ppoly(), VMAX, np.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0]))
    with pytest.raises(InputError, match="velocity"):
        retime_spline(TABLE8, -1.0, 1.0)
