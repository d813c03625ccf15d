"""Tests of planner.benchmarks.statistics: Wilcoxon as the paper, AUC definitions, summary."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from planner.benchmarks.statistics import (
    auc_log,
    auc_raw,
    summarize,
    wilcoxon,
    wilcoxon_z_from_w,
)


def _pair_with_w(w_plus_ranks):
    """a, b of 30 pairs whose |differences| have ranks 1..30 and d > 0 exactly on the given
    ranks."""
    ranks = np.arange(1, 31)
    sign = np.where(np.isin(ranks, w_plus_ranks), 1.0, -1.0)
    b = np.linspace(10.0, 20.0, 30)
    a = b + sign * ranks * 0.01
    return a, b


def test_wilcoxon_w137_gives_paper_z_and_p():
    # Table 5, TFHO vs FHO: Z = -1.964, p = 4.95e-2 <-> W = 137 for n = 30.
    a, b = _pair_with_w([30, 29, 28, 27, 23])  # W+ = 137, W- = 465 - 137 = 328
    r = wilcoxon(a, b)
    assert r.w == 137 and r.n == 30
    assert r.z == pytest.approx(-1.964, abs=5e-4)
    assert r.p == pytest.approx(0.0495, abs=5e-5)
    assert r.z == pytest.approx(wilcoxon_z_from_w(137, 30), rel=1e-12)
    # symmetric in direction: W = min(W+, W-), Z <= 0
    r2 = wilcoxon(b, a)
    assert r2.w == 137 and r2.z == pytest.approx(r.z) and r2.p == pytest.approx(r.p)


def test_wilcoxon_other_table5_rows():
    # Z = -4.103 -> p = 4.07e-5; Z = -2.705 -> p = 6.83e-3 (two-sided normal)
    for z, p in ((-4.103, 4.072e-5), (-2.705, 6.836e-3), (-3.918, 8.919e-5)):
        assert 2 * stats.norm.cdf(z) == pytest.approx(p, rel=2e-3)


def test_wilcoxon_matches_scipy_and_drops_zeros():
    rng = np.random.default_rng(0)
    a = rng.normal(size=30)
    b = a + rng.normal(0.5, 1.0, size=30)
    b[:3] = a[:3]  # three zero differences dropped
    r = wilcoxon(a, b)
    s = stats.wilcoxon(a, b, method="approx", correction=False)
    assert r.n == 27 and r.w == s.statistic and r.p == pytest.approx(s.pvalue)
    d = (a - b)[3:]
    rk = stats.rankdata(np.abs(d))
    assert r.w == min(rk[d > 0].sum(), rk[d < 0].sum())
    assert r.z == pytest.approx(wilcoxon_z_from_w(r.w, 27))
    same = wilcoxon(a, a)
    assert same.p == 1.0 and same.n == 0


def test_auc_raw_trapezoid_over_generations():
    assert auc_raw(np.array([4.0, 2.0, 2.0, 0.0])) == pytest.approx(3 + 2 + 1)
    assert auc_raw(np.full(501, 7.0)) == pytest.approx(3500.0)


def test_auc_log_step_function_over_budget_fraction():
    # constant error 1e-3 over the whole budget -> -3
    assert auc_log(np.array([0.1, 0.5, 1.0]), np.full(3, 1e-3)) == pytest.approx(-3.0)
    # error 1 until half the budget, then 1e-6: area 0 * 0.5 + (-6) * 0.5 = -3
    assert auc_log(np.array([0.002, 0.5]), np.array([1.0, 1e-6])) == pytest.approx(-3.0)
    # exact optimum -> the floor -100; f_opt is subtracted
    assert auc_log(np.array([0.0, 1.0]), np.array([0.998, 0.998]), f_opt=0.998) == -100.0


def test_summary_uses_sample_std():
    s = summarize(np.array([1.0, 2.0, 3.0, 4.0]))
    assert (s.best, s.mean) == (1.0, 2.5)
    assert s.std == pytest.approx(np.std([1, 2, 3, 4], ddof=1))
