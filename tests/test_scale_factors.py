"""The one-pass slow-down factor of the N-waypoint family (``scale_factors``, the scaled
objective's hot path) against independent numbers.

* Equals (to rounding, 1e-12 relative: Bernstein vs Hermite arithmetic) the per-limit reduction
  ``max_f (max_j peak_f / limit_f)^(1/order)`` of the exact peaks :func:`compute_peaks` gives
  (a second path: its own pruning per joint), for random N = 5..14, joint counts, unlimited
  joints and NaN candidates.
* Checked by a dense sampler: the scaled timing ``k d`` is within every limit and touches one
  of them (1e-4), on 4,000 samples per piece.
* The position range it returns decides the joint-range check exactly as the exact extrema do.
* The eigenvalue-free quintic range (:func:`_range_bracketed`) equals the companion-matrix one
  and a dense sampler, also for double roots of ``p'``.
* :class:`ConstraintSet` gives the same factors through the fused path (``PolyBatch``) and
  through the per-limit path (a batch without ``max_scale``).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from planner.constraints import ConstraintSet, PeaksBatch
from planner.constraints.limits import JointLimits
from planner.trajectory import peaks as pk
from planner.trajectory import piecewise as pw
from planner.trajectory.batch import PolyBatch

ORDER = {"qd": 1, "qdd": 2, "qddd": 3}


def _case(rng: np.random.Generator, n_w: int, n: int):
    steps = rng.uniform(0.1, 1.0, (n_w - 1, n)) * rng.choice([-1.0, 1.0], (n_w - 1, n))
    w = np.vstack([np.zeros(n), np.cumsum(steps, axis=0)])
    w -= w.mean(axis=0)
    lim = {
        "qd": rng.uniform(1.0, 3.0, n),
        "qdd": rng.uniform(3.0, 12.0, n),
        "qddd": rng.uniform(30.0, 150.0, n),
    }
    return w, lim


def _per_limit(w, d, lim) -> np.ndarray:
    peaks = pw.compute_peaks(w, d, tuple(lim), validate=False)
    k = np.zeros(d.shape[0])
    for f, limit in lim.items():
        r = (getattr(peaks, f) / limit).max(axis=1)
        k = np.maximum(k, r if ORDER[f] == 1 else (np.sqrt(r) if ORDER[f] == 2 else np.cbrt(r)))
    return k


@pytest.mark.parametrize("n_w", [5, 6, 8, 10, 14])
def test_factor_equals_the_per_limit_reduction_of_exact_peaks(n_w):
    rng = np.random.default_rng(n_w)
    for n, m in ((1, 300), (3, 40), (6, 120)):
        w, lim = _case(rng, n_w, n)
        d = rng.uniform(0.1, 3.0, (m, n_w - 1))
        for keys in (("qd",), ("qdd", "qddd"), ("qd", "qdd", "qddd")):
            sub = {f: lim[f] for f in keys}
            k, peaks = pw.scale_factors(w, d, sub)
            assert peaks is None
            np.testing.assert_allclose(k, _per_limit(w, d, sub), rtol=1e-12, atol=0)


def test_unlimited_joints_and_nan_candidates():
    rng = np.random.default_rng(1)
    w, lim = _case(rng, 7, 4)
    lim["qd"][1] = np.inf
    lim["qdd"][:] = np.inf  # a limit with no finite entry is skipped
    d = rng.uniform(0.2, 2.0, (50, 6))
    d[7, 3] = np.nan
    k, _ = pw.scale_factors(w, d, lim)
    assert np.isnan(k[7]) and np.isfinite(np.delete(k, 7)).all()
    ref = _per_limit(w, np.delete(d, 7, axis=0), {"qd": lim["qd"], "qddd": lim["qddd"]})
    np.testing.assert_allclose(np.delete(k, 7), ref, rtol=1e-12, atol=0)


def test_scaled_timing_meets_the_limits_under_a_dense_sampler():
    rng = np.random.default_rng(2)
    w, lim = _case(rng, 9, 3)
    d = rng.uniform(0.2, 2.0, (12, 8))
    k, _ = pw.scale_factors(w, d, lim)
    for i in range(d.shape[0]):
        s = pw.sample_pieces(w, d[i] * k[i], 4000)
        ratio = max(
            float((np.abs(s.qd[0]) / lim["qd"]).max()),
            float((np.abs(s.qdd[0]) / lim["qdd"]).max()),
            float((np.abs(s.qddd[0]) / lim["qddd"]).max()),
        )
        assert 1.0 - 1e-4 <= ratio <= 1.0 + 1e-9, (i, ratio)


def test_position_range_decides_the_joint_range_check_exactly():
    rng = np.random.default_rng(3)
    for n_w in (5, 8, 12):
        w, lim = _case(rng, n_w, 6)
        span = np.abs(w).max(axis=0)
        # ranges just around the waypoints: many pieces leave them, many do not
        bounds = (-span * rng.uniform(1.0, 1.15, 6), span * rng.uniform(1.0, 1.15, 6))
        d = rng.uniform(0.1, 3.0, (200, n_w - 1))
        _, got = pw.scale_factors(w, d, lim, bounds)
        exact = pw.compute_peaks(w, d, ("q",), validate=False)  # no bounds: every root
        s = pw.sample_pieces(w, d[:5], 2000)
        assert (got.q_min[:5] <= s.q.min(axis=(1, 2)) + 1e-12).all()
        assert (got.q_max[:5] >= s.q.max(axis=(1, 2)) - 1e-12).all()
        lo_out = exact.q_min < bounds[0]
        hi_out = exact.q_max > bounds[1]
        assert lo_out.any() and (~lo_out).any()
        np.testing.assert_array_equal(got.q_min < bounds[0], lo_out)
        np.testing.assert_array_equal(got.q_max > bounds[1], hi_out)
        # where the range is left, the extreme is exact (to rounding)
        np.testing.assert_allclose(got.q_min[lo_out], exact.q_min[lo_out], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.q_max[hi_out], exact.q_max[hi_out], rtol=0, atol=1e-12)


def test_bracketed_quintic_range_equals_eigenvalues_and_dense_sampling():
    rng = np.random.default_rng(4)
    s = np.linspace(0.0, 1.0, 20001)[:, None]
    for trial in range(12):
        k = 500
        b = rng.normal(size=(6, k)) * rng.choice([1.0, 1e-3, 1e3], size=(6, k))
        if trial % 3 == 0:
            # p' = 5 (s - r)^2 (s - u)(s - v): a double root of p' inside [0, 1]
            r, u, v = rng.uniform(0, 1, (3, k))
            for i in range(k):
                co = 5.0 * npoly.polyfromroots([r[i], r[i], u[i], v[i]])  # ascending, degree 4
                b[1:, i] = co / np.arange(1, 6)
        crit = pk._cubic_candidates(20 * b[5], 12 * b[4], 6 * b[3], 2 * b[2], newton=False)
        lo1, hi1 = pk._range_exact(list(b), crit)
        lo2, hi2 = pk._range_bracketed(list(b), crit)
        scale = np.abs(b).sum(axis=0)
        assert (np.abs(lo1 - lo2) / scale).max() < 1e-14
        assert (np.abs(hi1 - hi2) / scale).max() < 1e-14
        vals = b[0] + s * (b[1] + s * (b[2] + s * (b[3] + s * (b[4] + s * b[5]))))
        assert (lo2 <= vals.min(axis=0) + 1e-13 * scale).all()
        assert (hi2 >= vals.max(axis=0) - 1e-13 * scale).all()
        # the sampler's extreme is within its grid's reach of the exact one
        assert (lo2 >= vals.min(axis=0) - 1e-6 * scale).all()


def test_constraint_set_fused_and_per_limit_paths_agree():
    rng = np.random.default_rng(5)
    w, lim = _case(rng, 10, 6)
    limits = JointLimits(
        lower=np.abs(w).max(axis=0) * -1.3,
        upper=np.abs(w).max(axis=0) * 1.3,
        velocity=lim["qd"],
        acceleration=lim["qdd"],
        jerk=lim["qddd"],
    )
    cs = ConstraintSet(limits.constraints())
    d = rng.uniform(0.1, 3.0, (150, 9))
    fused = PolyBatch(w, d)
    k = cs.min_scale(fused)
    fixed = cs.fixed_violation(fused)
    full = pw.compute_peaks(w, d, ("q", "qd", "qdd", "qddd"), validate=False)
    plain = PeaksBatch(full)  # no max_scale: the per-limit path
    np.testing.assert_allclose(k, cs.min_scale(plain), rtol=1e-12, atol=0)
    np.testing.assert_allclose(fixed, cs.fixed_violation(plain), rtol=1e-12, atol=1e-15)
    assert (fixed > 0).any() and (fixed == 0).any()
