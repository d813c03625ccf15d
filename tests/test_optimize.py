"""Tests of planner.optimize: interface, budgets, bounds, determinism, FHO/TFHO details."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.errors import OptimizerError
from planner.optimize import ALGORITHMS, minimize, pairwise_cv
from planner.optimize.init import random_init, tent_init, tent_literal_init, tent_sequence
from planner.optimize.tfho import mantegna_sigma, round_half_away, schedule

ALL = ["fho", "tent-fho", "tfho", "pso", "gwo", "woa"]
VARIANTS = [("fho", {"variant": "matlab"}), ("tfho", {"variant": "matlab"}),
            ("tfho", {"steps": "absolute", "late_progress": "literal", "init": "random"})]


def sphere(X):
    return np.einsum("ij,ij->i", X, X)


class Recorder:
    """Objective that records every batch it is asked to evaluate."""

    def __init__(self, func=sphere):
        self.func = func
        self.batches: list[np.ndarray] = []

    def __call__(self, X):
        self.batches.append(X.copy())
        return self.func(X)

    @property
    def all(self):
        return np.concatenate(self.batches)


def test_registry_has_all_algorithms():
    assert set(ALL) <= set(ALGORITHMS)


@pytest.mark.parametrize("alg,opts", [(a, {}) for a in ALL] + VARIANTS)
def test_bounds_budget_determinism(alg, opts):
    # Asymmetric box with an optimum outside it (at the origin, left of the box in x0).
    bounds = np.array([[1.0, 3.0], [-2.0, 5.0], [-0.5, 0.25], [10.0, 11.0]])
    rec = Recorder()
    res = minimize(rec, bounds, alg, pop_size=12, max_fes=777, seed=3, **opts)
    X = rec.all
    assert X.shape[0] == res.nfev == 777  # exactly the budget, last batch cut
    assert np.all(X >= bounds[:, 0]) and np.all(X <= bounds[:, 1])
    assert np.all(res.x >= bounds[:, 0]) and np.all(res.x <= bounds[:, 1])
    assert res.fun == pytest.approx(float(sphere(res.x[None])[0]))
    assert res.fun == pytest.approx(float(sphere(X).min()))
    h = res.history
    assert h.nfev.shape == h.best.shape == (res.nit + 1,)
    assert np.all(np.diff(h.nfev) > 0) and h.nfev[-1] == res.nfev and h.nfev[0] == 12
    assert np.all(np.diff(h.best) <= 0) and h.best[-1] == res.fun
    again = minimize(sphere, bounds, alg, pop_size=12, max_fes=777, seed=3, **opts)
    assert np.array_equal(again.x, res.x) and again.fun == res.fun
    assert np.array_equal(again.history.best, res.history.best)
    other = minimize(sphere, bounds, alg, pop_size=12, max_fes=777, seed=4, **opts)
    assert not np.array_equal(other.x, res.x)
    assert res.algorithm == alg and res.success
    assert set(ALGORITHMS[alg].defaults) == set(res.options)


@pytest.mark.parametrize("alg", ALL)
def test_max_iter_only_and_both(alg):
    b = np.tile([-5.0, 5.0], (3, 1))
    res = minimize(sphere, b, alg, pop_size=10, max_iter=7, seed=0)
    assert res.nit == 7 and res.history.best.size == 8
    both = minimize(sphere, b, alg, pop_size=10, max_iter=1000, max_fes=200, seed=0)
    assert both.nfev == 200 and both.nit < 1000
    zero = minimize(sphere, b, alg, pop_size=10, max_iter=0, seed=0)
    assert zero.nit == 0 and zero.nfev == 10


@pytest.mark.parametrize("alg", ["pso", "gwo", "woa"])
def test_swarm_algorithms_spend_n_per_generation(alg):
    res = minimize(sphere, np.tile([-1.0, 1.0], (5, 1)), alg, pop_size=20, max_iter=10, seed=1)
    assert res.nfev == 20 * 11
    assert np.all(np.diff(res.history.nfev) == 20)


def test_fho_matlab_evaluations_per_iteration_49_to_59():
    b = np.tile([-100.0, 100.0], (30, 1))
    res = minimize(sphere, b, "fho", max_iter=200, seed=0, variant="matlab")
    per = np.diff(res.history.nfev)
    assert per.min() >= 49 and per.max() <= 59
    assert len(set(per.tolist())) > 3  # HN is re-drawn every iteration


def test_tfho_evaluations_per_generation():
    b = np.tile([-100.0, 100.0], (30, 1))
    res = minimize(sphere, b, "tfho", max_fes=15000, seed=0)
    per = np.diff(res.history.nfev)[:-1]  # last one may be cut
    # FHO children (49..59) + n_Levy (2..9) + 30 Gaussian + 30 Cauchy
    assert per.min() >= 49 + 2 + 60 and per.max() <= 59 + 9 + 60


def test_matlab_fho_reaches_paper_precision_on_f1():
    # The paper's FHO row (F1 mean ~7.6e-71) fits the MATLAB code at 500 iterations.
    b = np.tile([-100.0, 100.0], (30, 1))
    res = minimize(sphere, b, "fho", max_iter=500, seed=11, variant="matlab")
    assert res.fun < 1e-60
    assert 24_500 < res.nfev < 29_600


def test_fho_is_not_translation_invariant():
    # reference.md section 4: on a sphere shifted to +50 the MATLAB FHO stalls far from the
    # optimum although it reaches ~1e-40 on the plain sphere. FHO's moves are combinations
    # r_a A - r_b B of positions, so the paper variant stalls as well; TFHO's mutations help.
    b = np.tile([-100.0, 100.0], (30, 1))

    def shifted(X):
        return sphere(X - 50.0)

    kw = {"max_fes": 15000, "seed": 2}
    assert minimize(sphere, b, "fho", variant="matlab", **kw).fun < 1e-30
    mat = minimize(shifted, b, "fho", variant="matlab", **kw).fun
    pap = minimize(shifted, b, "fho", variant="paper", **kw).fun
    tf = minimize(shifted, b, "tfho", **kw).fun
    assert mat > 10.0 and pap > 10.0
    assert tf < pap


def test_nan_and_inf_values_are_worst_not_fatal():
    def nasty(X):
        f = sphere(X)
        f[X[:, 0] > 0] = np.nan
        f[X[:, 1] > 0] = np.inf
        return f

    for alg in ALL:
        res = minimize(nasty, np.tile([-1.0, 1.0], (3, 1)), alg, pop_size=10, max_fes=400,
                       seed=0)
        assert math.isfinite(res.fun) and res.x[0] <= 0 and res.x[1] <= 0


def test_all_nan_objective_reports_failure():
    res = minimize(lambda X: np.full(len(X), np.nan), [[0, 1]], "tfho", pop_size=5, max_fes=50)
    assert not res.success and "no finite" in res.message and res.nfev == 50


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"bounds": [[0, 1, 2]]}, "shape"),
        ({"bounds": [[1.0, 1.0]]}, "lower 1.0 must be < upper 1.0"),
        ({"bounds": [[0.0, np.inf]]}, "finite"),
        ({"bounds": "abc"}, "bounds"),
        ({"algorithm": "sa"}, "unknown algorithm 'sa'"),
        ({"algorithm": "tfho", "foo": 1}, r"unknown option\(s\) \['foo'\]"),
        ({"algorithm": "tfho", "steps": "huge"}, "steps='huge'"),
        ({"algorithm": "fho", "variant": "octave"}, "variant='octave'"),
        ({"algorithm": "fho", "init": "sobol"}, "init='sobol'"),
        ({"algorithm": "tfho", "theta": 1.5}, "theta=1.5"),
        ({"pop_size": 1}, "pop_size"),
        ({"pop_size": 2, "algorithm": "fho"}, "pop_size=2"),
        ({"max_fes": 0}, "max_fes"),
        ({"max_iter": -1}, "max_iter"),
        ({"max_fes": 2.5}, "max_fes"),
    ],
)
def test_invalid_settings_raise_optimizer_error(kwargs, match):
    args = {"bounds": [[0.0, 1.0]], "max_fes": 100}
    args.update(kwargs)
    with pytest.raises(OptimizerError, match=match):
        minimize(sphere, **args)


def test_bad_objective_output_shape():
    with pytest.raises(OptimizerError, match="expected"):
        minimize(lambda X: np.zeros((len(X), 2)), [[0, 1]], "pso", pop_size=4, max_fes=20)


# --- TFHO details --------------------------------------------------------------------------


def test_mantegna_sigma_eq20():
    assert mantegna_sigma(1.5) == pytest.approx(0.696574502557697, rel=1e-14)


def test_round_half_away_from_zero():
    assert [round_half_away(v) for v in (0.5, 1.5, 2.5, -2.5, 8.9, 0.49)] == [1, 2, 3, -3, 9, 0]


def test_schedule_phases():
    # early phase at FEs = 0: n_Levy = round(0.3 * 30) = 9, levy_scale = 0.15, s = 0.05
    assert schedule(0.0, 30) == (9, 0.15, 0.05, 0.05)
    n, ls, sg, sc = schedule(0.15, 30)  # p = 0.5: round(9 * 0.75) = round(6.75) = 7
    assert n == 7 and ls == pytest.approx(0.15 * math.exp(-1.5)) and sg == sc == 0.05
    # halves round away from zero: round(0.3 * 15) = round(4.5) = 5, round(0.05 * 10) = 1
    assert schedule(0.0, 15)[0] == 5 and schedule(0.0, 15, rounding="half-even")[0] == 4
    assert schedule(0.99, 10)[0] == 1 and schedule(0.99, 10, rounding="half-even")[0] == 0
    # late phase, default: s goes 0.10 -> 0.05; n_Levy = round(1.5) = 2; levy_scale 0.01
    assert schedule(0.3, 30) == (2, 0.01, pytest.approx(0.10), pytest.approx(0.10))
    assert schedule(1.0, 30)[2] == pytest.approx(0.05)
    # literal Eq. 24/26 with p = FEs/theta > 1: s falls to 0.10 (1 - 0.5/0.3) < 0
    assert schedule(1.0, 30, late_progress="literal")[2] == pytest.approx(0.10 * (1 - 0.5 / 0.3))


def test_tfho_mutations_can_be_switched_off():
    b = np.tile([-10.0, 10.0], (4, 1))
    res = minimize(sphere, b, "tfho", pop_size=10, max_iter=5, seed=0,
                   levy=False, gaussian=False, cauchy=False)
    ref = minimize(sphere, b, "tent-fho", pop_size=10, max_iter=5, seed=0)
    assert np.array_equal(res.history.nfev, ref.history.nfev)


# --- initialisers and CV -----------------------------------------------------------------


def test_tent_never_collapses_onto_a_bound():
    lb, ub = np.array([-3.0, 0.1, 5.0]), np.array([2.0, 4.0, 5.5])
    for seed in range(50):
        X = tent_init(200, lb, ub, np.random.default_rng(seed))
        assert np.all(X > lb) and np.all(X < ub)
        assert np.unique(X, axis=0).shape[0] == 200
    h = tent_sequence(20000, 2, np.random.default_rng(0))
    assert h.min() > 0 and h.max() < 1
    # invariant density of the tent map is uniform
    counts = np.histogram(h[:, 0], bins=10, range=(0, 1))[0]
    assert np.all(np.abs(counts - 2000) < 200)


def test_tent_literal_collapses_as_printed():
    X = tent_literal_init(6, np.zeros(2), np.ones(2), np.random.default_rng(0))
    assert np.allclose(X[0], 0.7) and np.allclose(X[1], 1.0) and np.all(X[2:] == 0.0)


def test_pairwise_cv_closed_form():
    # Three points of an equilateral triangle: all distances equal -> CV 0.
    X = np.array([[0, 0], [1, 0], [0.5, math.sqrt(3) / 2]])
    assert pairwise_cv(X) == pytest.approx(0.0, abs=1e-15)
    # Two distances 1 and one 2 (collinear 0, 1, 2): mean 4/3, std sqrt(2/9)
    assert pairwise_cv(np.array([[0.0], [1.0], [2.0]])) == pytest.approx(
        math.sqrt(2 / 9) / (4 / 3))


def _cv_means(repeats, seed=2026):
    rng = np.random.default_rng(seed)
    lb, ub = np.zeros(3), np.ones(3)
    r = [pairwise_cv(random_init(150, lb, ub, rng)) for _ in range(repeats)]
    t = [pairwise_cv(tent_init(150, lb, ub, rng)) for _ in range(repeats)]
    return np.mean(r), np.mean(t), np.std(r)


def test_cv_random_matches_theory_not_the_paper():
    # 150 uniform points in a cube: CV ~0.376 (0.3747 for infinitely many), spread ~0.005.
    # The paper prints 0.4039 +- 0.0321, which this setting cannot produce.
    r, t, sd = _cv_means(30)
    assert r == pytest.approx(0.3755, abs=0.004) and sd < 0.01
    # The default tent start is as uniform as random points (its invariant density is uniform):
    # over 30 repeats the two means differ by less than their noise.
    assert abs(t - r) < 0.005


@pytest.mark.xfail(strict=True, reason="the paper's claim CV(tent) < CV(random) (0.3846 vs "
                   "0.4039) does not hold for the tent map with random seeds: its points are "
                   "distributed like uniform random points; see docs/optimizers.md")
def test_paper_claim_cv_tent_lower_than_random():
    # 30 repeats are too few to tell the two apart (either order comes out, depending on the
    # seed); 400 repeats show the tent CV slightly ABOVE the random one (~0.378 vs ~0.376).
    r, t, _ = _cv_means(400)
    assert t < r


def test_history_best_at_evaluations():
    res = minimize(sphere, np.tile([-5.0, 5.0], (3, 1)), "gwo", pop_size=10, max_iter=6, seed=0)
    h = res.history
    assert h.best_at(h.nfev[3]) == h.best[3]
    assert h.best_at(h.nfev[3] + 5) == h.best[3]
    assert h.best_at(h.nfev[3] - 1) == h.best[2]
    assert np.isinf(h.best_at(5))


def test_tfho_with_only_max_iter_runs_the_late_phase():
    # With only max_iter, FEs/MaxFEs is the iteration fraction: the late phase (n_Levy = 2
    # for N = 30) starts after 30 % of the generations.
    b = np.tile([-100.0, 100.0], (5, 1))
    res = minimize(sphere, b, "tfho", max_iter=20, seed=0, gaussian=False, cauchy=False)
    assert res.nit == 20 and np.diff(res.history.nfev).size == 20
    from planner.optimize.base import Problem

    p = Problem(sphere, b[:, 0], b[:, 1], 30, None, 20)
    p.nfev, p.nit = 12345, 6
    assert p.progress() == pytest.approx(0.3)
    assert p.total_fes() == pytest.approx(12345 / 0.3)
    assert schedule(p.progress(), 30)[0] == 2


def test_nearest_neighbour_cv_reproduces_the_papers_random_cv():
    """The paper's Eq. 16 numbers fit the CV of nearest-neighbour distances (MATLAB std,
    ddof = 1), not of all pairwise distances: random points, n = 150, d = 3 give the paper's
    0.4039 +- 0.0321 in mean AND spread (all pairs: 0.376 +- 0.004)."""
    from planner.optimize import random_init, tent_init
    from planner.optimize.init import nearest_neighbour_cv, pairwise_cv

    rng = np.random.default_rng(7)
    lb, ub = np.zeros(3), np.ones(3)
    nn_r = [nearest_neighbour_cv(random_init(150, lb, ub, rng)) for _ in range(300)]
    nn_t = [nearest_neighbour_cv(tent_init(150, lb, ub, rng)) for _ in range(300)]
    allp = [pairwise_cv(random_init(150, lb, ub, rng)) for _ in range(30)]
    assert 0.39 < np.mean(nn_r) < 0.41 and 0.025 < np.std(nn_r, ddof=1) < 0.040
    assert 0.37 < np.mean(nn_t) < 0.42  # the paper: 0.3846 +- 0.0322
    assert 0.37 < np.mean(allp) < 0.385 and np.std(allp, ddof=1) < 0.01
