"""Exact peaks and feasibility checks against dense sampling and independent root finders."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from planner.constraints.limits import JointLimits, check_feasibility
from planner.errors import InputError
from planner.trajectory.peaks import _cubic_candidates
from planner.trajectory.piecewise import compute_peaks, sample_pieces
from planner.trajectory.poly353 import Trajectory353

NAMES = ("q", "qd", "qdd", "qddd")


def _refined_sample_peak(poly: np.polynomial.Polynomial, length: float, sign: float):
    """Max of sign * poly on [0, length]: 10,000 samples, then a bounded scalar refinement of
    the best sample (an independent check of the closed-form roots). Returns both."""
    ts = np.linspace(0.0, length, 10_000)
    v = sign * poly(ts)
    i = int(np.argmax(v))
    sampled = float(v[i])
    lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
    res = minimize_scalar(
        lambda t: -sign * poly(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-13}
    )
    return sampled, max(sampled, -float(res.fun))


def _check_against_sampling(w, t):
    tr = Trajectory353(w, t)
    coef = tr.coefficients[0]  # (3, 6) local-time pieces of the only joint
    pk = compute_peaks(w, np.asarray(t)[None], per_piece=True)
    for piece in range(3):
        poly = np.polynomial.Polynomial(coef[piece])
        length = float(np.asarray(t)[piece])
        scale = max(1.0, np.abs(poly(np.linspace(0, length, 11))).max())
        # position: exact max and min
        for sign, exact in ((1.0, pk.q_max[0, 0, piece]), (-1.0, -pk.q_min[0, 0, piece])):
            sampled, refined = _refined_sample_peak(poly, length, sign)
            assert exact >= sampled - 1e-12 * scale
            assert abs(exact - refined) <= 1e-9 * scale
        # |qd|, |qdd|, |qddd|: the larger of the two signed maxima
        for order, name in ((1, "qd"), (2, "qdd"), (3, "qddd")):
            exact = getattr(pk, name)[0, 0, piece]
            d = poly.deriv(order)
            res = [_refined_sample_peak(d, length, s) for s in (1.0, -1.0)]
            sampled = max(r[0] for r in res)
            refined = max(r[1] for r in res)
            sc = max(1.0, exact)
            assert exact >= sampled - 1e-12 * sc
            assert abs(exact - refined) <= 1e-9 * sc


@pytest.mark.parametrize("seed", range(8))
def test_exact_peaks_match_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    w = rng.uniform(-np.pi, np.pi, 4)
    t = rng.uniform(0.1, 4.0, 3)
    _check_against_sampling(w, t)


def test_exact_peaks_degenerate_cases():
    # b5 = 0 (the velocity's critical-point cubic is really a quadratic): D = 2 (d1 + d3)
    _check_against_sampling(np.array([0.0, 0.1, 0.7, 0.9]), np.array([1.0, 1.0, 1.0]))
    # symmetric motion, overshooting quintic, tiny and long segments
    _check_against_sampling(np.array([0.0, 1.0, 1.0, 0.0]), np.array([0.1, 4.0, 0.1]))
    _check_against_sampling(np.array([-1.0, 1.0, -1.0, 1.0]), np.array([4.0, 0.1, 4.0]))
    # no motion at all
    pk = compute_peaks(np.full(4, 0.3), np.array([[1.0, 2.0, 3.0]]))
    for name in ("qd", "qdd", "qddd"):
        assert getattr(pk, name)[0, 0] == 0.0
    assert pk.q_min[0, 0] == pytest.approx(0.3) and pk.q_max[0, 0] == pytest.approx(0.3)


def test_cubic_candidates_against_numpy_roots():
    rng = np.random.default_rng(11)
    coef = rng.normal(size=(4, 3000))
    coef[0, :800] *= 1e-5  # nearly quadratic
    coef[0, 800:900] = 0.0  # exactly quadratic
    s = _cubic_candidates(*coef)
    assert s.shape == (3, 3000) and np.all((s >= 0) & (s <= 1))
    for i in range(3000):
        roots = np.roots(coef[:, i])
        real = roots[np.abs(roots.imag) < 1e-9].real
        for r in real[(real >= 1e-9) & (real <= 1 - 1e-9)]:
            assert np.min(np.abs(s[:, i] - r)) < 1e-8


def test_cubic_candidates_few_nearly_quadratic_entries():
    # a handful of nearly quadratic cubics take the scalar path
    rng = np.random.default_rng(2)
    for trial in range(200):
        coef = rng.normal(size=(4, 3))
        coef[0] *= 10 ** rng.uniform(-12, -2.1, 3)
        if trial % 7 == 0:
            coef[0, 0] = 0.0
        s = _cubic_candidates(*coef)
        for i in range(3):
            roots = np.roots(coef[:, i])
            real = roots[np.abs(roots.imag) < 1e-9].real
            for r in real[(real > 1e-9) & (real < 1 - 1e-9)]:
                assert np.min(np.abs(s[:, i] - r)) < 1e-8


def test_peaks_vectorised_over_batch_and_joints():
    rng = np.random.default_rng(5)
    w = rng.uniform(-2, 2, (4, 3))
    t = rng.uniform(0.1, 4, (50, 3))
    pk = compute_peaks(w, t)
    assert pk.qd.shape == (50, 3)
    for i in (0, 17, 49):
        for j in range(3):
            one = compute_peaks(w[:, j], t[i])
            for name in ("q_min", "q_max", "qd", "qdd", "qddd"):
                assert getattr(pk, name)[i, j] == pytest.approx(getattr(one, name)[0, 0])
    # per-joint durations (m, n, 3)
    tj = rng.uniform(0.1, 4, (10, 3, 3))
    pkj = compute_peaks(w, tj)
    one = compute_peaks(w[:, 1], tj[4, 1])
    assert pkj.qd[4, 1] == pytest.approx(one.qd[0, 0])


def test_check_feasibility_excess_and_flags():
    w = np.array([[0.0, 0.0], [0.5, 0.1], [1.5, 0.2], [2.0, 0.3]])
    lim = JointLimits(velocity=[1.0, 1.0], acceleration=[2.0, 2.0], jerk=[10.0, 10.0])
    t = np.array([[0.5, 0.5, 0.5], [2.0, 2.0, 2.0], [4.0, 4.0, 4.0]])
    rep = check_feasibility(w, t, lim)
    pk = compute_peaks(w, t)
    np.testing.assert_allclose(rep.excess_velocity, np.maximum(pk.qd - 1.0, 0.0))
    np.testing.assert_allclose(rep.excess_acceleration, np.maximum(pk.qdd - 2.0, 0.0))
    np.testing.assert_allclose(rep.excess_jerk, np.maximum(pk.qddd - 10.0, 0.0))
    np.testing.assert_array_equal(rep.excess_position, 0.0)
    ok = (pk.qd <= 1.0).all(1) & (pk.qdd <= 2.0).all(1) & (pk.qddd <= 10.0).all(1)
    np.testing.assert_array_equal(rep.feasible, ok)
    assert not rep.feasible[0] and rep.feasible[2]
    assert rep.violation[0] > 0 and rep.violation[2] == 0


def test_position_range_check_is_exact():
    # the quintic overshoots x2 = 1.0: its exact maximum decides the check
    w = np.array([0.0, 0.9, 1.0, 0.0])
    t = np.array([0.3, 2.0, 0.3])
    tr = Trajectory353(w, t)
    ts = np.linspace(0, tr.duration, 200_001)
    qmax = tr.evaluate(ts)[:, 0].max()
    assert qmax > 1.0
    lim_hi = JointLimits(lower=[-1.0], upper=[qmax + 1e-6])
    lim_lo = JointLimits(lower=[-1.0], upper=[qmax - 1e-6])
    assert check_feasibility(w, t[None], lim_hi).feasible[0]
    rep = check_feasibility(w, t[None], lim_lo)
    assert not rep.feasible[0]
    assert rep.excess_position[0, 0] == pytest.approx(1e-6, abs=1e-9)
    # generous limits: the Bernstein hull already proves the check
    assert check_feasibility(w, t[None], JointLimits(lower=[-50.0], upper=[50.0])).feasible[0]


def test_joint_limits_validation():
    with pytest.raises(InputError, match=r"-1\.0"):
        JointLimits(velocity=[1.0, -1.0])
    with pytest.raises(InputError, match="0.0"):
        JointLimits(acceleration=[0.0])
    with pytest.raises(InputError, match="NaN"):
        JointLimits(jerk=[np.nan])
    with pytest.raises(InputError, match="3 entries"):
        JointLimits(velocity=[1.0, 1.0, 1.0], acceleration=[1.0, 2.0])
    with pytest.raises(InputError, match="lower"):
        JointLimits(lower=[1.0], upper=[0.0])
    with pytest.raises(InputError, match="n"):
        JointLimits()
    lim = JointLimits.uniform(3, velocity=2.0, acceleration=5.0)
    np.testing.assert_array_equal(lim.velocity, [2.0, 2.0, 2.0])
    assert lim.jerk is None and lim.n == 3
    sub = lim.subset([0, 2])
    assert sub.n == 2 and sub.acceleration.tolist() == [5.0, 5.0]
    assert lim.subset(1).n == 1
    robot = SimpleNamespace(
        nq=2,
        lower=np.array([-1.0, -2.0]),
        upper=np.array([1.0, 2.0]),
        velocity_limits=np.array([3.0, 4.0]),
        acceleration_limits=None,
        jerk_limits=None,
    )
    rl = JointLimits.from_robot(robot)
    assert rl.n == 2 and rl.velocity.tolist() == [3.0, 4.0] and rl.acceleration is None
    with pytest.raises(InputError, match="joints"):
        check_feasibility(np.zeros((4, 3)), np.ones((1, 3)), rl)


def test_position_excess_in_a_mixed_batch_is_exact():
    # hull-decided and exactly-computed candidates in one batch agree with the exact peaks
    rng = np.random.default_rng(4)
    w = np.array([[-0.2, 1.0], [0.2, 0.5], [1.8, -0.5], [2.6, 0.0]])
    t = rng.uniform(0.1, 4.0, (500, 3))
    lim = JointLimits(lower=[-np.pi, -1.0], upper=[np.pi, 1.5])
    rep = check_feasibility(w, t, lim)
    pk = compute_peaks(w, t, which=("q",))
    exact = np.maximum(np.maximum(lim.lower - pk.q_min, pk.q_max - lim.upper), 0.0)
    np.testing.assert_allclose(rep.excess_position, exact, rtol=1e-12, atol=1e-12)
    assert 0 < rep.feasible.sum() < len(t)


def test_report_peaks_are_computed_when_read_and_agree_with_dense_sampling():
    # a velocity limit alone: the check computes velocity peaks alone; the report still gives
    # every peak when asked, equal to a dense sampling of the closed-form trajectory
    rng = np.random.default_rng(11)
    w = np.array([[0.0, 0.3], [0.6, -0.2], [1.4, 0.5], [1.0, 0.1]])
    d = rng.uniform(0.3, 3.0, (20, 3))
    rep = check_feasibility(w, d, JointLimits(velocity=[1.2, 0.9]))
    assert rep.peaks._batch._which == frozenset({"qd"})
    assert rep.peaks.q_min is None and rep.peaks.q_max is None
    for i in (0, 7, 19):
        s = sample_pieces(w, d[i], 20001)  # every piece, both ends included
        for name, got in (("qd", rep.peaks.qd), ("qdd", rep.peaks.qdd), ("qddd", rep.peaks.qddd)):
            dense = np.abs(getattr(s, name)[0]).max(axis=(0, 1))
            assert (got[i] >= dense - 1e-9).all() and (got[i] <= dense * (1 + 1e-6) + 1e-9).all()
    assert rep.peaks._batch._which == frozenset({"qd", "qdd", "qddd"})
    one = rep.peaks.squeeze_batch()
    assert one.qd.shape == (2,) and one.q_min is None
    ranged = check_feasibility(w, d, JointLimits(lower=[-2, -2], upper=[2, 2], velocity=1.0))
    assert ranged.peaks.q_min.shape == (20, 2) and (ranged.peaks.q_min <= 0.0).all()
