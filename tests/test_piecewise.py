"""The N-waypoint polynomial family (planner.trajectory.piecewise) against independent numbers.

* N = 4 is the paper's 3-5-3: coefficients, the linear system, evaluation and peaks equal
  :mod:`planner.trajectory.poly353` (a separate closed form).
* The banded solve equals the dense linear system for random N = 2..30.
* The family is the minimum-integrated-squared-jerk interpolant of its shape: a KKT system of
  that quadratic program, built here from its own Gram matrices, has the same solution.
* The defining conditions hold (hypothesis): waypoints hit, rest at the ends, C2 everywhere,
  C4 at the knots joining two quintics, checked with numpy's own polynomial evaluation.
* Bad input raises InputError with a message naming the value and the expectation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as npoly

from planner.errors import InputError
from planner.trajectory import piecewise as pw
from planner.trajectory import poly353
from planner.trajectory.samples import PieceSamples, Samples

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)


def _normalised(c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Coefficients in normalised time ``s = tau / h``: ``b_k = c_k h^k`` (same shape)."""
    return c * np.asarray(d)[..., None] ** np.arange(6)


def _rel_diff(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> float:
    """Largest difference of two coefficient arrays ``(..., P, 6)`` in normalised time,
    relative to the largest normalised coefficient of each piece."""
    na, nb = _normalised(a, d), _normalised(b, d)
    scale = np.maximum(np.abs(na).max(axis=-1, keepdims=True), 1e-300)
    return float((np.abs(na - nb) / scale).max())


# ======================================================================= family names, degrees
def test_family_names_and_degrees():
    assert [pw.family_name(n) for n in range(2, 8)] == [
        "quintic",
        "4-4",
        "3-5-3",
        "3-5-5-3",
        "3-5x3-3",
        "3-5x4-3",
    ]
    assert pw.piece_degrees(2) == (5,)
    assert pw.piece_degrees(3) == (4, 4)
    assert pw.piece_degrees(4) == (3, 5, 3)
    assert pw.piece_degrees(9) == (3, 5, 5, 5, 5, 5, 5, 3)
    for bad in (1, 0, 2.5, True):
        with pytest.raises(InputError, match=r"integer >= 2"):
            pw.piece_degrees(bad)


def test_unknown_count_is_8_plus_6_times_quintics():
    rng = np.random.default_rng(0)
    for n_w in range(2, 12):
        a, b = pw.linear_system(rng.normal(size=n_w), rng.uniform(0.5, 2.0, n_w - 1))
        expect = {2: 6, 3: 10}.get(n_w, 8 + 6 * (n_w - 3))
        assert a.shape == (expect, expect) and b.shape == (expect,)
        assert np.linalg.matrix_rank(a) == expect


# ======================================================================= N = 4 is the 3-5-3
def test_n4_coefficients_equal_poly353():
    rng = np.random.default_rng(1)
    x = rng.uniform(-3, 3, (6, 4))
    d = rng.uniform(0.05, 5.0, (200, 1, 3))
    ours = pw.coefficients(x, d)
    ref = poly353.coefficients(x, d)
    assert ours.shape == ref.shape == (200, 6, 3, 6)
    assert _rel_diff(ours, ref, np.broadcast_to(d, (200, 6, 3))) < 1e-12
    dj = rng.uniform(0.05, 5.0, (50, 6, 3))  # per joint
    assert _rel_diff(pw.coefficients(x, dj), poly353.coefficients(x, dj), dj) < 1e-12


def test_n4_linear_system_is_the_papers():
    rng = np.random.default_rng(2)
    for _ in range(5):
        x, d = rng.uniform(-2, 2, 4), rng.uniform(0.1, 4, 3)
        a, b = pw.linear_system(x, d)
        a353, b353 = poly353.linear_system_353(x, d)
        np.testing.assert_array_equal(a, a353)
        np.testing.assert_array_equal(b, b353)


def test_n4_trajectory_equals_trajectory353():
    rng = np.random.default_rng(3)
    w = rng.uniform(-2, 2, (4, 3))
    for d in (rng.uniform(0.2, 3, 3), rng.uniform(0.2, 3, (3, 3))):
        ours, ref = pw.PolyTrajectory(w, d), poly353.Trajectory353(w, d)
        t = np.concatenate(
            [rng.uniform(-0.5, ref.duration + 0.5, 300), np.unique(ref.knots.ravel())]
        )
        for order in range(4):
            a, b = ours.evaluate(t, order), ref.evaluate(t, order)
            scale = np.abs(b).max()
            assert np.abs(a - b).max() <= 1e-12 * scale, order
        pa, pb = ours.peaks(), ref.peaks()
        for f in ("q_min", "q_max", "qd", "qdd", "qddd"):
            va, vb = getattr(pa, f), getattr(pb, f)
            assert va.shape == (3,)
            np.testing.assert_allclose(va, vb, rtol=1e-12, atol=1e-12 * np.abs(vb).max())
        np.testing.assert_allclose(ours.knots, ref.knots, rtol=1e-15)
        assert ours.duration == pytest.approx(ref.duration, rel=1e-15)
        tt = np.linspace(0, ref.duration, 101)
        np.testing.assert_allclose(ours.to_ppoly()(tt), ref.to_ppoly()(tt), rtol=1e-12, atol=1e-12)


# ======================================================================= banded == dense
def test_banded_solution_equals_dense_system():
    rng = np.random.default_rng(4)
    for n_w in range(2, 31):
        for _ in range(3 if n_w <= 12 else 1):  # the dense 170 x 170 solve is the slow part
            x = rng.uniform(-3, 3, n_w)
            d = rng.uniform(0.05, 5.0, n_w - 1)
            dense = pw.solve_linear(x, d)
            banded = pw.coefficients(x, d)
            assert banded.shape == (n_w - 1, 6)
            assert _rel_diff(banded, dense, d) < 1e-10, n_w


def test_batched_shapes_equal_one_by_one():
    """x (n, N) with durations (m, 1, N-1), (m, n, N-1), (N-1,) and an extra leading axis."""
    rng = np.random.default_rng(5)
    for n_w in (2, 3, 4, 5, 8):
        x = rng.uniform(-2, 2, (3, n_w))
        for dshape in ((4, 1, n_w - 1), (4, 3, n_w - 1), (n_w - 1,), (2, 4, 1, n_w - 1)):
            d = rng.uniform(0.1, 3, dshape)
            c = pw.coefficients(x, d)
            full = np.broadcast_shapes(x.shape[:-1], d.shape[:-1])
            assert c.shape == (*full, n_w - 1, 6)
            xb = np.broadcast_to(x, (*full, n_w))
            db = np.broadcast_to(d, (*full, n_w - 1))
            for idx in np.ndindex(*full):
                assert _rel_diff(c[idx], pw.solve_linear(xb[idx], db[idx]), db[idx]) < 1e-10


def test_bad_duration_in_hot_path_spoils_only_its_candidate():
    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (2, 9))
    d = rng.uniform(0.5, 2, (5, 1, 8))
    d[2, 0, 4] = np.nan
    d[3, 0, 1] = -1.0
    c = pw.coefficients(x, d)
    ok = [0, 1, 4]
    assert np.isfinite(c[ok]).all()
    assert not np.isfinite(c[2]).all() and not np.isfinite(c[3]).all()
    clean = pw.coefficients(x, d[ok])
    np.testing.assert_array_equal(c[ok], clean)


def test_band_fallback_isolates_a_non_positive_definite_system():
    """If the stacked banded Cholesky fails, each candidate is solved alone: NaN for the one
    whose matrix is not positive definite, the dense solution for the others."""
    rng = np.random.default_rng(12)
    size, r_n = 6, 2
    mats = []
    for b in range(3):
        m = rng.normal(size=(size, size))
        m = m @ m.T + size * np.eye(size)
        m[np.abs(np.subtract.outer(range(size), range(size))) > 3] = 0.0  # keep it banded
        m += (2 * size) * np.eye(size)  # still positive definite after the truncation
        if b == 1:
            m[0, 0] = -1.0  # indefinite
        mats.append(m)
    band = np.zeros((4, 3 * size))
    for b, m in enumerate(mats):
        for r in range(4):
            for j in range(size - r):
                band[r, b * size + j] = m[j + r, j]
    vec = rng.normal(size=(3 * size, r_n))
    with pytest.raises(np.linalg.LinAlgError):
        from scipy.linalg import solveh_banded

        solveh_banded(band, vec, lower=True)
    out = pw._solve_one_by_one(band, vec, 3)
    assert np.isnan(out[size : 2 * size]).all()
    for b in (0, 2):
        sl = slice(b * size, (b + 1) * size)
        np.testing.assert_allclose(out[sl], np.linalg.solve(mats[b], vec[sl]), rtol=1e-12)


# ======================================================================= minimum jerk (KKT)
def _kkt_min_jerk(x: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Minimise sum_p int_0^{d_p} q_p'''(tau)^2 dtau over the coefficients of the pieces of
    degrees (3, 5, ..., 5, 3) subject to: both ends of each piece on its waypoints, rest at
    both ends, velocity and acceleration continuous at the inner knots. KKT system solved
    densely; returns (P, 6)."""
    n_p = len(d)
    degs = [3] + [5] * (n_p - 2) + [3]
    offs = np.concatenate([[0], np.cumsum([g + 1 for g in degs])])
    size = int(offs[-1])
    gram = np.zeros((size, size))
    for p, (g, h) in enumerate(zip(degs, d, strict=True)):
        for k in range(3, g + 1):
            for m in range(3, g + 1):
                fk = k * (k - 1) * (k - 2)
                fm = m * (m - 1) * (m - 2)
                e = k + m - 5
                gram[offs[p] + k, offs[p] + m] = fk * fm * h**e / e

    def mono(p: int, tau: float, r: int) -> np.ndarray:
        row = np.zeros(size)
        for k in range(r, degs[p] + 1):
            row[offs[p] + k] = math.factorial(k) / math.factorial(k - r) * tau ** (k - r)
        return row

    rows, rhs = [], []
    for p in range(n_p):
        rows += [mono(p, 0.0, 0), mono(p, d[p], 0)]
        rhs += [x[p], x[p + 1]]
    for r in (1, 2):
        rows += [mono(0, 0.0, r), mono(n_p - 1, d[-1], r)]
        rhs += [0.0, 0.0]
        for p in range(n_p - 1):
            rows.append(mono(p, d[p], r) - mono(p + 1, 0.0, r))
            rhs.append(0.0)
    e = np.array(rows)
    kkt = np.block([[2.0 * gram, e.T], [e, np.zeros((len(rows), len(rows)))]])
    sol = np.linalg.solve(kkt, np.concatenate([np.zeros(size), rhs]))
    out = np.zeros((n_p, 6))
    for p, g in enumerate(degs):
        out[p, : g + 1] = sol[offs[p] : offs[p] + g + 1]
    return out


def test_family_is_the_minimum_jerk_interpolant():
    rng = np.random.default_rng(7)
    for n_w in range(5, 13):
        for _ in range(2):
            x = rng.uniform(-1, 1, n_w)
            d = rng.uniform(0.5, 2.0, n_w - 1)
            qp = _kkt_min_jerk(x, d)
            assert _rel_diff(pw.coefficients(x, d), qp, d) < 1e-8, n_w


def test_minimum_jerk_value_is_below_perturbed_states():
    """A direct check of optimality: perturbing one inner knot state (re-solving nothing else)
    can only increase the integrated squared jerk, computed by numpy's polyint."""
    rng = np.random.default_rng(8)
    x = rng.uniform(-1, 1, 8)
    d = rng.uniform(0.5, 2.0, 7)
    c = pw.coefficients(x, d)

    def cost(coef):
        tot = 0.0
        for p in range(len(d)):
            j = npoly.polyder(coef[p], 3)
            tot += npoly.polyval(d[p], npoly.polyint(npoly.polymul(j, j)))
        return tot

    base = cost(c)
    for knot in (2, 3, 4, 5):
        for dv, da in ((1e-3, 0.0), (0.0, 1e-3), (-2e-3, 1e-3)):
            cc = c.copy()
            # re-build the two quintics around the knot with a perturbed state
            for p, side in ((knot - 1, 1), (knot, 0)):
                h = d[p]
                st0 = [npoly.polyval(0.0, npoly.polyder(c[p], r)) for r in range(3)]
                st1 = [npoly.polyval(h, npoly.polyder(c[p], r)) for r in range(3)]
                (st1 if side == 1 else st0)[1] += dv
                (st1 if side == 1 else st0)[2] += da
                a = np.array(
                    [pw._monomial_row(5, 0.0, r) for r in range(3)]
                    + [pw._monomial_row(5, h, r) for r in range(3)]
                )
                cc[p] = np.linalg.solve(a, np.array(st0 + st1))
            assert cost(cc) > base


# ======================================================================= conditions (hypothesis)
_value = st.one_of(st.sampled_from([0.0, 0.5, -1.0]), st.floats(-3.0, 3.0, allow_nan=False))
_duration = st.one_of(st.sampled_from([1e-3, 1e-2, 50.0]), st.floats(0.05, 5.0, allow_nan=False))


@st.composite
def _problem(draw):
    n_w = draw(st.integers(2, 12))
    n = draw(st.integers(1, 2))
    w = np.array([[draw(_value) for _ in range(n)] for _ in range(n_w)])
    d = np.array([draw(_duration) for _ in range(n_w - 1)])
    return w, d


@settings(max_examples=60, **SETTINGS)
@given(_problem())
def test_defining_conditions_hold(problem):
    w, d = problem
    n_w, n = w.shape
    c = pw.coefficients(w.T, d)  # (n, P, 6)
    degs = pw.piece_degrees(n_w)
    for j in range(n):
        b = _normalised(c[j], d)  # normalised coefficients: scale of each piece's values
        size = np.abs(b).max(axis=1) + np.abs(w[:, j]).max() + 1e-300  # (P,)

        def val(p, tau, r, jj=j):
            return (
                npoly.polyval(tau, npoly.polyder(c[jj, p], r))
                if r
                else npoly.polyval(tau, c[jj, p])
            )

        for p, g in enumerate(degs):
            assert np.all(c[j, p, g + 1 :] == 0.0)
            # waypoints hit at both ends of every piece
            assert abs(val(p, 0.0, 0) - w[p, j]) <= 1e-12 * size[p]
            assert abs(val(p, d[p], 0) - w[p + 1, j]) <= 1e-11 * size[p]
        # rest at both ends
        for r in (1, 2):
            assert abs(val(0, 0.0, r)) <= 1e-12 * size[0] / d[0] ** r
            assert abs(val(len(d) - 1, d[-1], r)) <= 1e-10 * size[-1] / d[-1] ** r
        # continuity: C2 at every inner knot, C4 where two quintics meet
        for p in range(len(d) - 1):
            orders = (1, 2, 3, 4) if degs[p] == degs[p + 1] == 5 else (1, 2)
            for r in orders:
                left, right = val(p, d[p], r), val(p + 1, 0.0, r)
                scale = max(size[p] / d[p] ** r, size[p + 1] / d[p + 1] ** r)
                assert abs(left - right) <= 1e-9 * scale, (p, r, left, right)


def test_degenerate_motions():
    # a joint that does not move: every coefficient but the constant is exactly 0
    for n_w in (2, 3, 4, 7):
        c = pw.coefficients(np.full(n_w, 0.7), np.linspace(0.5, 2, n_w - 1))
        assert np.all(c[:, 1:] == 0.0) and np.all(c[:, 0] == 0.7)
    # a dwell (equal consecutive waypoints) still meets every condition to the dense oracle
    x = np.array([0.0, 1.0, 1.0, 1.0, -0.5, -0.5, 2.0])
    d = np.array([1.0, 0.3, 2.0, 1.0, 0.7, 1.5])
    assert _rel_diff(pw.coefficients(x, d), pw.solve_linear(x, d), d) < 1e-10


# ======================================================================= PolyTrajectory
def test_poly_trajectory_basics():
    rng = np.random.default_rng(9)
    w = rng.uniform(-1, 1, (7, 3))
    d = rng.uniform(0.3, 2.0, 6)
    tr = pw.PolyTrajectory(w, d)
    assert (tr.n_joints, tr.n_waypoints, tr.family) == (3, 7, "3-5x4-3")
    assert tr.shared and tr.durations.shape == (6,) and tr.coefficients.shape == (3, 6, 6)
    np.testing.assert_allclose(tr.knots, np.concatenate([[0], np.cumsum(d)]), rtol=1e-15)
    assert tr.duration == pytest.approx(d.sum(), rel=1e-15)
    np.testing.assert_allclose(tr.evaluate(tr.knots), w, atol=1e-12)
    # outside: hold the end values, zero derivatives
    np.testing.assert_array_equal(tr.evaluate([-1.0, tr.duration + 1.0]), w[[0, -1]])
    for order in (1, 2, 3):
        assert np.all(tr.evaluate([-1.0, tr.duration + 1.0], order) == 0.0)
    # the PPoly in global time is the same function, with the same derivatives
    pp = tr.to_ppoly()
    t = rng.uniform(0, tr.duration, 200)
    for order in range(4):
        np.testing.assert_allclose(
            pp.derivative(order)(t) if order else pp(t), tr.evaluate(t, order), atol=1e-10
        )
    assert "3-5x4-3" in repr(tr) and "shared" in repr(tr)


def test_poly_trajectory_per_joint_durations():
    rng = np.random.default_rng(10)
    w = rng.uniform(-1, 1, (5, 2))
    d = rng.uniform(0.3, 2.0, (2, 4))
    tr = pw.PolyTrajectory(w, d)
    assert not tr.shared and tr.knots.shape == (2, 5) and tr.durations.shape == (2, 4)
    np.testing.assert_allclose(tr.joint_durations, d.sum(axis=1))
    for j in range(2):
        one = pw.PolyTrajectory(w[:, j : j + 1], d[j])
        t = np.linspace(0, one.duration, 50)
        np.testing.assert_allclose(tr.evaluate(t)[:, j], one.evaluate(t)[:, 0], atol=1e-14)
    # the joint that finishes first holds its final value until the end
    early = int(np.argmin(tr.joint_durations))
    t = np.linspace(tr.joint_durations[early], tr.duration, 20)
    np.testing.assert_allclose(tr.evaluate(t)[:, early], w[-1, early], atol=1e-12)
    pp = tr.to_ppoly()
    t = rng.uniform(0, tr.duration, 200)
    np.testing.assert_allclose(pp(t), tr.evaluate(t), atol=1e-10)
    np.testing.assert_allclose(pp.derivative()(t), tr.evaluate(t, 1), atol=1e-10)
    pk = tr.peaks()
    assert pk.qd.shape == (2,)


def test_sample_grid_contains_every_knot():
    w = np.array([[0.0], [1.0], [0.5], [2.0], [1.0]])
    tr = pw.PolyTrajectory(w, [0.5, 1.25, 0.3, 2.0])
    s = tr.sample(0.1)
    assert isinstance(s, Samples)
    t, q, qd, qdd, qddd = s
    assert np.all(np.isin(tr.knots, t))
    assert np.diff(t).max() <= 0.1 + 1e-12 and np.all(np.diff(t) > 0)
    assert q.shape == qd.shape == qdd.shape == qddd.shape == (t.size, 1)
    np.testing.assert_allclose(q, tr.evaluate(t))
    with pytest.raises(InputError, match="at most 10,000,000"):
        tr.sample(1e-7)
    for bad in (0.0, -0.1, float("nan"), True):
        with pytest.raises(InputError, match="dt must be"):
            tr.sample(bad)


def test_sample_pieces_matches_evaluate():
    rng = np.random.default_rng(11)
    w = rng.uniform(-1, 1, (6, 2))
    d = rng.uniform(0.3, 2.0, (3, 5))
    ps = pw.sample_pieces(w, d, 7)
    assert isinstance(ps, PieceSamples)
    assert ps.t.shape == (3, 5, 7) and ps.q.shape == ps.qddd.shape == (3, 5, 7, 2)
    for i in range(3):
        tr = pw.PolyTrajectory(w, d[i])
        np.testing.assert_allclose(ps.t[i, :, 0], tr.knots[:-1], rtol=1e-15)
        np.testing.assert_allclose(ps.t[i, :, -1], tr.knots[1:], rtol=1e-14)
        # interior points of each piece (the jerk jumps at knots, so avoid the ends there)
        tt = ps.t[i, :, 1:-1].ravel()
        for order, arr in enumerate((ps.q, ps.qd, ps.qdd, ps.qddd)):
            np.testing.assert_allclose(
                arr[i, :, 1:-1].reshape(-1, 2), tr.evaluate(tt, order), rtol=1e-12, atol=1e-12
            )
    one = pw.sample_pieces(w, d[0], 3)
    assert one.t.shape == (1, 5, 3)


# ======================================================================= bad input
@pytest.mark.parametrize(
    ("waypoints", "pattern"),
    [
        ([[0.0, 1.0]], r"at least 2 rows \(points.*got 1"),
        ([[0.0, 1.0], [2.0]], r"row 1 has 1 values, expected 2 \(one per joint"),
        ([[0.0, 1.0], 2.0], r"row 1 has a single value, expected 2"),
        ([[[0.0]], [[1.0]]], r"2-D array \(N points x n joints.*got shape \(2, 1, 1\)"),
        ([[0.0], [np.nan]], r"finite.*nan at row 1 \(point\), column 0"),
        ([[0.0], [np.inf]], r"finite.*inf at row 1"),
        (np.zeros((3, 0)), r"at least 1 column"),
        ("abc", r"\(N, n\) array of numbers"),
    ],
)
def test_bad_waypoints(waypoints, pattern):
    with pytest.raises(InputError, match=pattern):
        pw.validate_waypoints(waypoints)
    with pytest.raises(InputError, match=pattern):
        pw.PolyTrajectory(waypoints, [1.0])


@pytest.mark.parametrize(
    ("durations", "pattern"),
    [
        (
            [1.0, 2.0],
            r"must have 3 entries on its last axis \(one per segment between 4 "
            r"waypoints, s\), got 2 entries",
        ),
        ([1.0, 2.0, 3.0, 4.0], r"3 entries.*got 4 entries"),
        ([1.0, 0.0, 2.0], r"finite and > 0 s, got 0\.0 \(segment 2 of 3\)"),
        ([1.0, 2.0, -1.0], r"got -1\.0 \(segment 3 of 3\)"),
        ([np.nan, 1.0, 1.0], r"got nan \(segment 1 of 3\)"),
        ([1.0, np.inf, 1.0], r"got inf \(segment 2"),
        ("x", r"array of numbers \(s\) with 3 entries"),
    ],
)
def test_bad_durations(durations, pattern):
    w = np.zeros((4, 2))
    with pytest.raises(InputError, match=pattern):
        pw.validate_durations(durations, 3)
    with pytest.raises(InputError, match=pattern):
        pw.PolyTrajectory(w, durations)
    with pytest.raises(InputError, match=pattern):
        pw.compute_peaks(w, durations)


def test_other_bad_input():
    w = np.zeros((4, 2))
    with pytest.raises(InputError, match=r"shape \(3,\) \(shared\) or \(2, 3\) \(per joint"):
        pw.PolyTrajectory(w, np.ones((3, 3)))
    with pytest.raises(InputError, match=r"\(3,\), \(m, 3\) or \(m, 2, 3\)"):
        pw.compute_peaks(w, np.ones((2, 5, 3)))
    with pytest.raises(InputError, match=r"among \('q', 'qd', 'qdd', 'qddd'\), got 'vel'"):
        pw.compute_peaks(w, np.ones(3), which=("qd", "vel"))
    with pytest.raises(InputError, match=r"k must be an integer >= 2"):
        pw.sample_pieces(w, np.ones(3), 1)
    with pytest.raises(InputError, match=r"order must be 0, 1, 2 or 3, got 4"):
        pw.PolyTrajectory(w, np.ones(3)).evaluate([0.0], 4)
    with pytest.raises(InputError, match=r"x must have shape \(N,\)"):
        pw.linear_system(np.zeros((4, 2)), np.ones(3))
    with pytest.raises(InputError, match=r"N >= 2 and durations \(\.\.\., N-1\)"):
        pw.coefficients(np.zeros(4), np.ones(4))
    # InputError is a ValueError
    with pytest.raises(ValueError):
        pw.validate_waypoints([[1.0]])
