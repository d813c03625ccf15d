"""3-5-3 polynomials: conditions, closed form vs the 14 x 14 system, evaluation, PPoly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError
from planner.trajectory.poly353 import (
    Trajectory353,
    coefficients,
    linear_system_353,
    solve_353_linear,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)
times = st.floats(0.1, 4.0, allow_nan=False)
waypoints4 = st.tuples(angles, angles, angles, angles)
durations3 = st.tuples(times, times, times)


def _poly(c: np.ndarray, tau: float, order: int) -> float:
    p = np.polynomial.Polynomial(c)
    return float(p.deriv(order)(tau)) if order else float(p(tau))


@settings(max_examples=150, deadline=None)
@given(waypoints4, durations3)
def test_boundary_and_continuity_conditions(w, t):
    c = coefficients(np.array(w), np.array(t))  # (3, 6)
    t1, t2, t3 = t
    scale = 1.0 + max(abs(v) for v in w)
    tol = 1e-9 * scale
    # rest at both ends, waypoints hit
    assert _poly(c[0], 0.0, 0) == pytest.approx(w[0], abs=tol)
    assert abs(_poly(c[0], 0.0, 1)) < tol and abs(_poly(c[0], 0.0, 2)) < tol
    assert _poly(c[0], t1, 0) == pytest.approx(w[1], abs=tol)
    assert _poly(c[1], 0.0, 0) == pytest.approx(w[1], abs=tol)
    assert _poly(c[1], t2, 0) == pytest.approx(w[2], abs=tol)
    assert _poly(c[2], 0.0, 0) == pytest.approx(w[2], abs=tol)
    assert _poly(c[2], t3, 0) == pytest.approx(w[3], abs=tol)
    for order in (1, 2):
        sc = tol * (1.0 / min(t)) ** order * 10
        assert abs(_poly(c[2], t3, order)) < sc
        # velocity and acceleration continuous at the inner knots
        assert _poly(c[0], t1, order) == pytest.approx(_poly(c[1], 0.0, order), abs=sc)
        assert _poly(c[1], t2, order) == pytest.approx(_poly(c[2], 0.0, order), abs=sc)


@settings(max_examples=150, deadline=None)
@given(waypoints4, durations3)
def test_closed_form_equals_linear_system(w, t):
    closed = coefficients(np.array(w), np.array(t))
    ref = solve_353_linear(w, t)
    scale = np.maximum(1.0, np.abs(ref))
    assert np.all(np.abs(closed - ref) <= 1e-9 * scale)


def test_closed_form_first_and_last_cubic():
    w = np.array([0.3, -0.2, 1.1, 0.4])
    t = np.array([0.7, 1.3, 2.1])
    c = coefficients(w, t)
    tau = np.linspace(0, t[0], 7)
    q = np.polynomial.Polynomial(c[0])(tau)
    np.testing.assert_allclose(q, w[0] + (w[1] - w[0]) * (tau / t[0]) ** 3, atol=1e-14)
    tau = np.linspace(0, t[2], 7)
    q = np.polynomial.Polynomial(c[2])(tau)
    np.testing.assert_allclose(q, w[3] - (w[3] - w[2]) * ((t[2] - tau) / t[2]) ** 3, atol=1e-14)


def test_linear_system_is_14_by_14_and_regular():
    a, th = linear_system_353([0.0, 1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert a.shape == (14, 14) and th.shape == (14,)
    assert np.linalg.matrix_rank(a) == 14


def test_batched_coefficients_broadcast():
    rng = np.random.default_rng(3)
    w = rng.uniform(-2, 2, (5, 4))  # 5 joints
    t = rng.uniform(0.1, 4, (7, 1, 3))  # 7 shared triples
    c = coefficients(w, t)
    assert c.shape == (7, 5, 3, 6)
    for i in (0, 6):
        for j in (0, 4):
            np.testing.assert_allclose(
                c[i, j], solve_353_linear(w[j], t[i, 0]), rtol=1e-9, atol=1e-9
            )


def test_jerk_at_boundaries_is_not_zero():
    w = np.array([0.0, 0.5, 1.0, 2.0])
    t = np.array([1.0, 2.0, 0.5])
    tr = Trajectory353(w, t)
    jerk = tr.evaluate([0.0], order=3)[0, 0]
    assert jerk == pytest.approx(6 * (w[1] - w[0]) / t[0] ** 3)
    jerk_end = tr.evaluate([t.sum()], order=3)[0, 0]
    assert jerk_end == pytest.approx(6 * (w[3] - w[2]) / t[2] ** 3)


def test_evaluate_shapes_and_hold():
    w = np.array([[0.0, 1.0], [0.5, 0.0], [1.0, -1.0], [2.0, 0.5]])
    tr = Trajectory353(w, [1.0, 1.5, 2.0])
    assert tr.duration == pytest.approx(4.5)
    np.testing.assert_allclose(tr.knots, [0.0, 1.0, 2.5, 4.5])
    q = tr.evaluate([-1.0, 0.0, 1.0, 2.5, 4.5, 10.0])
    assert q.shape == (6, 2)
    np.testing.assert_allclose(q[0], w[0])
    np.testing.assert_allclose(q[1:5], w, atol=1e-12)
    np.testing.assert_allclose(q[5], w[3])
    for order in (1, 2, 3):
        d = tr.evaluate([-1.0, 10.0], order)
        np.testing.assert_array_equal(d, 0.0)
    with pytest.raises(InputError, match="order"):
        tr.evaluate([0.0], order=4)


def test_sample_contains_knots_and_respects_step():
    w = np.array([0.1, 0.9, -0.4, 0.3])
    tr = Trajectory353(w, [0.33, 1.07, 0.91])
    times, q, qd, qdd, qddd = tr.sample(dt=0.05)
    assert times[0] == 0.0 and times[-1] == pytest.approx(tr.duration)
    assert np.all(np.diff(times) > 0) and np.all(np.diff(times) <= 0.05 + 1e-12)
    for k in tr.knots:
        assert np.min(np.abs(times - k)) < 1e-12
    assert q.shape == qd.shape == qdd.shape == qddd.shape == (len(times), 1)
    with pytest.raises(InputError, match="dt"):
        tr.sample(dt=0.0)


def test_per_joint_durations():
    w = np.array([[0.0, 1.0], [0.5, 0.0], [1.0, -1.0], [2.0, 0.5]])
    d = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 0.5]])
    tr = Trajectory353(w, d)
    assert not tr.shared
    assert tr.duration == pytest.approx(3.5)
    np.testing.assert_allclose(tr.joint_durations, [3.0, 3.5])
    assert tr.knots.shape == (2, 4)
    np.testing.assert_allclose(tr.durations, d)
    # joint 0 holds its end value after t = 3
    q = tr.evaluate([3.2, 3.5])
    np.testing.assert_allclose(q[:, 0], w[3, 0])
    np.testing.assert_allclose(q[1, 1], w[3, 1], atol=1e-12)
    # each joint matches its own single-joint trajectory
    for j in range(2):
        single = Trajectory353(w[:, j], d[j])
        ts = np.linspace(0, d[j].sum(), 57)
        np.testing.assert_allclose(tr.evaluate(ts, 1)[:, j], single.evaluate(ts, 1)[:, 0])


@pytest.mark.parametrize("per_joint", [False, True])
def test_to_ppoly_matches_evaluate(per_joint):
    rng = np.random.default_rng(7)
    w = rng.uniform(-2, 2, (4, 3))
    d = rng.uniform(0.2, 3, (3, 3)) if per_joint else rng.uniform(0.2, 3, 3)
    tr = Trajectory353(w, d)
    pp = tr.to_ppoly()
    ts = np.linspace(0, tr.duration, 501)
    for order in range(3):
        ref = tr.evaluate(ts, order)
        got = pp.derivative(order)(ts) if order else pp(ts)
        np.testing.assert_allclose(got, ref, atol=1e-9 * (1 + np.abs(ref).max()))
    if not per_joint:
        np.testing.assert_allclose(pp.x, tr.knots)


def test_bad_inputs_name_the_value():
    w = [0.0, 1.0, 2.0, 3.0]
    with pytest.raises(InputError, match=r"-1\.0"):
        Trajectory353(w, [1.0, -1.0, 1.0])
    with pytest.raises(InputError, match="0.0"):
        Trajectory353(w, [1.0, 0.0, 1.0])
    with pytest.raises(InputError, match="nan"):
        Trajectory353(w, [1.0, np.nan, 1.0])
    with pytest.raises(InputError, match="inf"):
        Trajectory353(w, [1.0, np.inf, 1.0])
    with pytest.raises(InputError, match=r"\(3, 2\)"):
        Trajectory353(np.zeros((3, 2)), [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"\(4, 2, 2\)"):
        Trajectory353(np.zeros((4, 2, 2)), [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="nan"):
        Trajectory353([0.0, np.nan, 1.0, 2.0], [1.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r"\(2, 3\)"):
        Trajectory353(np.zeros((4, 3)), np.ones((2, 3)))
    with pytest.raises(InputError, match="shape"):
        solve_353_linear(np.zeros((4, 2)), [1.0, 1.0, 1.0])


def test_trajectory_peaks_bound_the_samples():
    rng = np.random.default_rng(9)
    w = rng.uniform(-2, 2, (4, 3))
    tr = Trajectory353(w, rng.uniform(0.3, 3, (3, 3)))
    pk = tr.peaks()
    times, q, qd, qdd, _ = tr.sample(dt=tr.duration / 5000)
    assert pk.qd.shape == (3,)
    assert np.all(pk.q_min <= q.min(axis=0) + 1e-12) and np.all(pk.q_max >= q.max(axis=0) - 1e-12)
    assert np.all(pk.qd >= np.abs(qd).max(axis=0) - 1e-12)
    assert np.all(pk.qdd >= np.abs(qdd).max(axis=0) - 1e-12)
    np.testing.assert_allclose(pk.qd, np.abs(qd).max(axis=0), rtol=1e-3)
