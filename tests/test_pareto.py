"""Tests of planner.optimize.pareto (minimize_pareto, weighted_sum_front, utilities) and of
planner.report.pareto_figures, against fronts known in closed form.

Independent numbers used here: the hypervolumes of the ZDT1, ZDT2, "bent" and DTLZ2 fronts
computed by hand below (integrals of the fronts), a brute-force O(m^2) dominance check, a
Monte-Carlo estimate of hypervolumes, the analytic knee of a convex front and the tangent
point that bounds what a weighted sum can reach on the bent front.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymoo.problems import get_problem
from scipy.optimize import brentq

from planner.errors import InputError, OptimizerError
from planner.optimize import (
    ParetoResult,
    default_ref_point,
    hypervolume,
    knee_index,
    minimize_pareto,
    non_dominated,
    simplex_lattice,
    weighted_sum_front,
)
from planner.report.pareto_figures import plot_front

REF2 = np.array([1.1, 1.1])
REF3 = np.array([1.1, 1.1, 1.1])


# -- closed forms --------------------------------------------------------------------------
def hv_curve(integral_h: float, r: np.ndarray) -> float:
    """Hypervolume of the continuous front f2 = h(f1), f1 in [0, 1], h(0) <= r2, h(1) = 0.

    Dominated area up to r: int_0^1 (r2 - h) df + (r1 - 1) * r2.
    """
    return r[1] - integral_h + (r[0] - 1.0) * r[1]


HV_ZDT1 = hv_curve(1.0 - 2.0 / 3.0, REF2)  # h = 1 - sqrt(f): int h = 1/3
HV_ZDT2 = hv_curve(1.0 - 1.0 / 3.0, REF2)  # h = 1 - f^2: int h = 2/3
HV_BENT = hv_curve(0.5, REF2)  # h = 1 - f - A sin(2 pi f): int h = 1/2
#: DTLZ2: the front is the unit sphere in the positive octant; a point y >= 0 is dominated by
#: it iff |y| >= 1, so the hypervolume is the box minus an eighth of the unit ball.
HV_DTLZ2 = 1.1**3 - math.pi / 6.0

BENT_A = 0.15


def bent_h(f):
    return 1.0 - f - BENT_A * np.sin(2.0 * np.pi * f)


def bent(X: np.ndarray) -> np.ndarray:
    """Analytic 2-objective problem: front f2 = h(f1), convex for f1 < 0.5, concave after.

    h' = -1 - 0.3 pi cos(2 pi f) < 0 (monotone: the whole curve is Pareto optimal),
    h'' = 0.6 pi^2 sin(2 pi f): > 0 on (0, 0.5), < 0 on (0.5, 1). Optimum at x_i = 0.5, i >= 2.
    """
    g = 1.0 + 9.0 / (X.shape[1] - 1) * ((X[:, 1:] - 0.5) ** 2).sum(axis=1)
    return np.column_stack([X[:, 0], g * bent_h(X[:, 0])])


def bent_tangent() -> float:
    """f1 of the point where the line from (1, 0) touches the convex part of the bent front.

    A weighted sum minimiser lies on the convex hull of the front: f1 <= t or f1 = 1.
    """
    dh = lambda f: -1.0 - 2.0 * np.pi * BENT_A * np.cos(2.0 * np.pi * f)  # noqa: E731
    return brentq(lambda f: bent_h(f) + dh(f) * (1.0 - f), 1e-3, 0.5)


def brute_non_dominated(F: np.ndarray) -> np.ndarray:
    """The definition, row by row: i is dominated iff some j is <= everywhere, < somewhere."""
    out = np.ones(F.shape[0], dtype=bool)
    for i in range(F.shape[0]):
        out[i] = not np.any(np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1))
    return out


def monte_carlo_hv(F: np.ndarray, ref: np.ndarray, n: int, seed: int) -> tuple[float, float]:
    """Hypervolume estimate by uniform sampling of [min F, ref]; returns (estimate, std error)."""
    rng = np.random.default_rng(seed)
    lo = F.min(axis=0)
    vol = float(np.prod(ref - lo))
    hits = 0
    for _ in range(n // 20000):
        Y = lo + rng.random((20000, F.shape[1])) * (ref - lo)
        dom = np.zeros(Y.shape[0], dtype=bool)
        for f in F:
            dom |= np.all(f <= Y, axis=1)
        hits += int(dom.sum())
    p = hits / n
    return vol * p, vol * math.sqrt(p * (1 - p) / n)


def pymoo_problem(name: str, n_var: int):
    p = get_problem(name, n_var=n_var)
    return p.evaluate, np.column_stack([p.xl, p.xu])


def assert_valid_front(res: ParetoResult, dim: int, k: int) -> None:
    assert res.X.shape == (res.n_points, dim) and res.F.shape == (res.n_points, k)
    assert res.n_points > 0
    assert np.all(brute_non_dominated(res.F))
    assert np.all(np.diff(res.F[:, 0]) >= 0)
    assert not res.F.flags.writeable and not res.X.flags.writeable
    assert res.n_gen == len(res.history.nfev) == len(res.history.hypervolume)
    assert np.all(np.diff(res.history.nfev) > 0) and res.history.nfev[-1] == res.nfev
    assert res.history.hypervolume[-1] == pytest.approx(res.hypervolume, rel=1e-12)


# -- utilities -----------------------------------------------------------------------------
def test_hypervolume_staircase_by_hand():
    F = np.array([[0.0, 2.0], [1.0, 1.0], [2.0, 0.0], [1.5, 1.5]])  # last one dominated
    # columns of the staircase up to (3, 3): 1 * 1 + 1 * 2 + 1 * 3
    assert hypervolume(F, [3.0, 3.0]) == pytest.approx(6.0, abs=1e-12)
    # a point outside the reference box contributes nothing
    assert hypervolume(np.vstack([F, [4.0, -1.0]]), [3.0, 3.0]) == pytest.approx(6.0)


def test_hypervolume_of_dense_true_fronts_matches_closed_forms():
    f = np.linspace(0.0, 1.0, 20001)
    assert hypervolume(np.c_[f, 1 - np.sqrt(f)], REF2) == pytest.approx(HV_ZDT1, rel=2e-4)
    assert hypervolume(np.c_[f, 1 - f**2], REF2) == pytest.approx(HV_ZDT2, rel=2e-4)
    assert hypervolume(np.c_[f, bent_h(f)], REF2) == pytest.approx(HV_BENT, rel=2e-4)
    # DTLZ2: lattices of the sphere octant; the loss is O(1/H) (1.2 % at H = 80), so the
    # Richardson extrapolation 2 hv(2H) - hv(H) must reach the closed form
    hv = {}
    for H in (80, 160):
        W = simplex_lattice(3, H)
        hv[H] = hypervolume(W / np.linalg.norm(W, axis=1, keepdims=True), REF3)
    assert hv[80] < hv[160] < HV_DTLZ2
    assert (HV_DTLZ2 - hv[80]) / (HV_DTLZ2 - hv[160]) == pytest.approx(2.0, abs=0.1)
    assert 2 * hv[160] - hv[80] == pytest.approx(HV_DTLZ2, rel=5e-4)


def test_hypervolume_3d_against_monte_carlo():
    rng = np.random.default_rng(7)
    F = rng.random((40, 3))
    F = F[non_dominated(F)]
    est, se = monte_carlo_hv(F, REF3, 200_000, seed=3)
    assert abs(hypervolume(F, REF3) - est) < 4 * se


@pytest.mark.parametrize("k", [2, 3, 4])
@pytest.mark.parametrize("m", [1, 7, 300, 600])
def test_non_dominated_matches_brute_force(k, m):
    rng = np.random.default_rng(m * 10 + k)
    F = rng.integers(0, 6, size=(m, k)).astype(float)  # many ties and duplicates
    F[: m // 3] = rng.random((m // 3, k)) * 5.0
    assert np.array_equal(non_dominated(F), brute_non_dominated(F))


def test_non_dominated_keeps_duplicates_and_negative_zero():
    F = np.array([[0.0, 1.0], [-0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    assert non_dominated(F).tolist() == [True, True, True, False]


def test_knee_of_convex_front_is_analytic():
    # normalised front f2 = 1 - sqrt(f1): argmin f + 1 - sqrt(f) at f = 1/4
    f = np.linspace(0.0, 1.0, 4001)
    i = knee_index(np.c_[f, 1 - np.sqrt(f)])
    assert f[i] == pytest.approx(0.25, abs=1e-3)
    # three objectives, front sum_j sqrt(f_j) = 1: argmin sum f_j at f_j = 1/9
    W = simplex_lattice(3, 60)
    F = W**2
    q = F[knee_index(F)]
    assert q == pytest.approx(np.full(3, 1 / 9), abs=5e-3)


def test_knee_of_concave_front_is_an_extreme():
    f = np.linspace(0.0, 1.0, 101)
    assert knee_index(np.c_[f, 1 - f**2]) in (0, 100)


def test_default_ref_point_rule():
    F = np.array([[0.0, 2.0], [1.0, 1.0], [4.0, 0.0]])
    assert default_ref_point(F) == pytest.approx([4.4, 2.2])
    assert default_ref_point([[3.0, -5.0]]) == pytest.approx([3.3, -4.5])


def test_simplex_lattice():
    W = simplex_lattice(3, 5)
    assert W.shape == (math.comb(7, 2), 3)
    assert np.allclose(W.sum(axis=1), 1.0) and np.all(W >= 0)
    assert np.allclose(W[:3], np.eye(3))
    assert np.allclose(np.round(W * 5), W * 5)
    assert len({tuple(w) for w in np.round(W * 5).astype(int)}) == W.shape[0]


# -- minimize_pareto on known fronts --------------------------------------------------------
@pytest.mark.parametrize(
    "name, h, true_hv",
    [("zdt1", lambda f: 1 - np.sqrt(f), HV_ZDT1), ("zdt2", lambda f: 1 - f**2, HV_ZDT2)],
)
def test_nsga2_on_zdt_within_one_percent(name, h, true_hv):
    func, bounds = pymoo_problem(name, n_var=5)
    res = minimize_pareto(func, bounds, pop_size=200, max_fes=10_000, seed=1, ref_point=REF2)
    assert res.algorithm == "nsga2" and res.nfev == 10_000 and res.ref_point_given
    assert_valid_front(res, 5, 2)
    assert res.hypervolume == pytest.approx(true_hv, rel=0.01)
    assert res.hypervolume <= true_hv  # a finite set never beats the true front
    # no point below the true front (the front is a lower bound of the objective space)
    assert np.all(res.F[:, 1] >= h(res.F[:, 0]) - 1e-12)


def test_bent_front_nsga2_finds_the_concave_part_weighted_sum_cannot():
    bounds = np.array([[0.0, 1.0]] * 5)
    t = bent_tangent()
    res = minimize_pareto(bent, bounds, pop_size=200, max_fes=10_000, seed=0, ref_point=REF2)
    assert_valid_front(res, 5, 2)
    assert res.hypervolume == pytest.approx(HV_BENT, rel=0.01)
    concave = (res.F[:, 0] > t + 0.05) & (res.F[:, 0] < 0.95)
    assert concave.mean() > 0.3
    for alg in ("tfho", "pso"):
        ws = weighted_sum_front(bent, bounds, alg, max_fes=10_000, seed=0, ref_point=REF2,
                                pop_size=20)
        assert ws.nfev == 10_000 and ws.weights.shape == (21, 2)
        f1 = ws.F[:, 0]
        # every weighted-sum optimum is on the convex hull: the convex part or the end point
        assert np.all((f1 <= t + 0.03) | (f1 >= 0.97)), f1
        assert ws.hypervolume < 0.85 * res.hypervolume


def test_nsga3_on_dtlz2():
    func, bounds = pymoo_problem("dtlz2", n_var=7)
    res = minimize_pareto(func, bounds, max_fes=8000, seed=0, ref_point=REF3)
    assert res.algorithm == "nsga3" and res.pop_size == 100
    assert_valid_front(res, 7, 3)
    assert np.all(np.linalg.norm(res.F, axis=1) >= 1 - 1e-9)  # on or above the sphere
    assert np.median(np.linalg.norm(res.F, axis=1)) < 1.01
    # the best NSGA-III can do is its 91 reference directions projected on the sphere
    W = simplex_lattice(3, 12)
    ideal_set = hypervolume(W / np.linalg.norm(W, axis=1, keepdims=True), REF3)
    assert ideal_set / HV_DTLZ2 == pytest.approx(0.9225, abs=1e-3)
    assert res.hypervolume >= 0.99 * ideal_set
    assert res.hypervolume < HV_DTLZ2
    est, se = monte_carlo_hv(res.F, REF3, 100_000, seed=5)
    assert abs(res.hypervolume - est) < 4 * se


def test_single_vector_callable_and_sequence_give_the_same_run():
    func, bounds = pymoo_problem("zdt1", n_var=4)
    seq = [lambda X: func(X)[:, 0], lambda X: func(X)[:, 1]]
    a = minimize_pareto(func, bounds, pop_size=20, max_fes=400, seed=3)
    b = minimize_pareto(seq, bounds, pop_size=20, max_fes=400, seed=3)
    assert a.F.tobytes() == b.F.tobytes() and a.X.tobytes() == b.X.tobytes()


def test_deterministic_per_seed():
    func, bounds = pymoo_problem("zdt1", n_var=4)
    runs = [minimize_pareto(func, bounds, pop_size=20, max_fes=500, seed=s) for s in (4, 4, 5)]
    a, b, c = runs
    for field in ("X", "F", "ref_point"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes()
    assert a.history.hypervolume.tobytes() == b.history.hypervolume.tobytes()
    assert a.hypervolume == b.hypervolume
    assert a.F.tobytes() != c.F.tobytes()
    w1, w2 = (weighted_sum_front(func, bounds, "pso", n_weights=5, max_fes=500, seed=2,
                                 pop_size=10) for _ in range(2))
    assert w1.F.tobytes() == w2.F.tobytes() and w1.X.tobytes() == w2.X.tobytes()


def test_budget_exact_and_whole_population_per_call():
    func, bounds = pymoo_problem("zdt1", n_var=4)
    calls = []

    def counted(X):
        calls.append(X.shape[0])
        return func(X)

    res = minimize_pareto(counted, bounds, pop_size=20, max_fes=1030, seed=0)
    assert sum(calls) == res.nfev == 1030  # the last batch is cut to fit
    assert calls[0] == 20 and calls[-1] == 10 and len(calls) == res.n_gen
    calls.clear()
    ws = weighted_sum_front(counted, bounds, "tfho", n_weights=7, max_fes=1001, seed=0,
                            pop_size=10)
    assert sum(calls) == ws.nfev == 1001  # one probe at the box centre + 1000 over 7 runs
    assert max(calls) > 1


def test_constraint_keeps_only_feasible_points():
    func, bounds = pymoo_problem("zdt1", n_var=4)

    def viol(X):
        return 0.3 - X[:, 0]  # feasible iff x1 >= 0.3

    res = minimize_pareto(func, bounds, pop_size=40, max_fes=2000, seed=0, constraint=viol)
    assert res.success and np.all(res.X[:, 0] >= 0.3) and np.all(res.F[:, 0] >= 0.3)
    ws = weighted_sum_front(func, bounds, "pso", n_weights=5, max_fes=1000, seed=0,
                            constraint=viol, pop_size=10, points="all")
    assert np.all(ws.X[:, 0] >= 0.3)


def test_nan_objective_allowed_only_where_infeasible():
    func, bounds = pymoo_problem("zdt1", n_var=3)

    def holey(X):
        F = func(X)
        F[X[:, 0] < 0.2, 1] = np.nan
        return F

    res = minimize_pareto(holey, bounds, pop_size=20, max_fes=400, seed=0,
                          constraint=lambda X: 0.2 - X[:, 0])
    assert res.success and np.all(np.isfinite(res.F))
    with pytest.raises(OptimizerError, match=r"objective 2 returned nan at row \d+"):
        minimize_pareto(holey, bounds, pop_size=20, max_fes=400, seed=0)


def test_infeasible_everywhere_gives_an_empty_front():
    func, bounds = pymoo_problem("zdt1", n_var=3)
    res = minimize_pareto(func, bounds, pop_size=20, max_fes=200, seed=0,
                          constraint=lambda X: 1.0 + X[:, 0])
    assert not res.success and res.n_points == 0 and res.hypervolume == 0.0
    assert "no feasible point" in res.message and "least violation 1" in res.message
    with pytest.raises(InputError, match="empty"):
        res.knee()


def test_result_knee_and_dict():
    func, bounds = pymoo_problem("zdt1", n_var=3)
    res = minimize_pareto(func, bounds, pop_size=20, max_fes=600, seed=0)
    assert not res.ref_point_given
    assert res.ref_point == pytest.approx(default_ref_point(res.F))
    d = res.to_dict()
    assert d["knee"] == res.knee() and len(d["F"]) == res.n_points
    assert d["hypervolume"] == res.hypervolume and d["algorithm"] == "nsga2"


def test_other_pymoo_methods_run():
    func, bounds = pymoo_problem("zdt1", n_var=3)
    s = minimize_pareto(func, bounds, "smsemoa", pop_size=20, max_fes=400, seed=0)
    n = minimize_pareto(func, bounds, "nsga3", pop_size=20, max_fes=400, seed=0,
                        n_partitions=10)
    assert s.algorithm == "smsemoa" and n.algorithm == "nsga3"
    assert s.nfev == n.nfev == 400 and np.all(non_dominated(s.F)) and np.all(non_dominated(n.F))


def test_weighted_sum_on_convex_front_reaches_it():
    func, bounds = pymoo_problem("zdt1", n_var=3)
    ws = weighted_sum_front(func, bounds, "tfho", n_weights=11, max_fes=11 * 600, seed=0,
                            ref_point=REF2, pop_size=20)
    assert ws.algorithm == "weighted-sum/tfho" and ws.weights.shape == (11, 2)
    assert np.allclose(ws.weights[:2], np.eye(2))
    assert len(ws.history.nfev) == 11 and ws.history.nfev[-1] == ws.nfev
    assert ws.n_points >= 8  # distinct optima along a convex front
    assert np.all(ws.F[:, 1] >= 1 - np.sqrt(ws.F[:, 0]) - 1e-12)
    assert np.all(ws.F[:, 1] <= 1 - np.sqrt(ws.F[:, 0]) + 0.05)  # near the true front
    box = weighted_sum_front(func, bounds, "tfho", n_weights=11, max_fes=6600, seed=0,
                             normalise=[[0, 0], [1, 1]], pop_size=20)
    assert box.n_points >= 8


def test_weighted_sum_three_objectives_uses_a_lattice():
    func, bounds = pymoo_problem("dtlz2", n_var=5)
    ws = weighted_sum_front(func, bounds, "pso", n_weights=12, max_fes=1200, seed=0,
                            pop_size=10)
    assert ws.weights.shape == (10, 3)  # the largest lattice with <= 12 points: H = 3
    assert np.allclose(ws.weights.sum(axis=1), 1.0)


# -- bad input -----------------------------------------------------------------------------
def test_bad_input():
    func, bounds = pymoo_problem("zdt1", n_var=3)
    f1 = lambda X: X[:, 0]  # noqa: E731
    with pytest.raises(InputError, match=r"use planner.optimize.minimize\(\)"):
        minimize_pareto([f1], bounds)
    with pytest.raises(OptimizerError, match=r"minimize\(\)"):
        minimize_pareto(lambda X: X[:, :1], bounds, pop_size=10, max_fes=100)
    with pytest.raises(OptimizerError, match=r"returned shape \(10,\) for 10 points"):
        minimize_pareto(f1, bounds, pop_size=10, max_fes=100)
    with pytest.raises(OptimizerError, match=r"objectives\[1\] returned shape \(9,\)"):
        minimize_pareto([f1, lambda X: X[1:, 0]], bounds, pop_size=10, max_fes=100)
    with pytest.raises(InputError, match="not callable"):
        minimize_pareto([f1, 3], bounds)
    with pytest.raises(OptimizerError, match="bounds row 0"):
        minimize_pareto(func, [[1, 0], [0, 1]])
    with pytest.raises(OptimizerError, match=r"shape \(dim, 2\)"):
        minimize_pareto(func, [0, 1])
    with pytest.raises(OptimizerError, match="single-objective method"):
        minimize_pareto(func, bounds, "tfho")
    with pytest.raises(OptimizerError, match="smaller than pop_size"):
        minimize_pareto(func, bounds, pop_size=50, max_fes=40)
    with pytest.raises(OptimizerError, match="NSGA-III option"):
        minimize_pareto(func, bounds, "nsga2", n_partitions=4)
    with pytest.raises(OptimizerError, match="more than pop_size"):
        minimize_pareto(func, bounds, "nsga3", pop_size=10, max_fes=100, n_partitions=20)
    with pytest.raises(OptimizerError, match="seed"):
        minimize_pareto(func, bounds, seed=-1)
    with pytest.raises(InputError, match=r"ref_point must have shape \(2,\)"):
        minimize_pareto(func, bounds, ref_point=[1, 1, 1])
    with pytest.raises(InputError, match="dominated by no front point"):
        minimize_pareto(func, bounds, pop_size=10, max_fes=100, ref_point=[0.5, -1.0])
    with pytest.raises(InputError, match="dominated by no front point"):
        hypervolume([[1.0, 2.0], [2.0, 1.0]], [1.5, 1.5])
    # strict=False: a fixed reference point for comparisons, 0 when the front misses it
    assert hypervolume([[1.0, 2.0], [2.0, 1.0]], [1.5, 1.5], strict=False) == 0.0
    lax = minimize_pareto(func, bounds, pop_size=10, max_fes=100, ref_point=[0.5, -1.0],
                          strict=False)
    assert lax.hypervolume == 0.0 and lax.ref_point_given and lax.n_points > 0
    with pytest.raises(InputError, match="must be finite"):
        non_dominated([[0.0, np.nan]])


def test_weighted_sum_bad_input():
    func, bounds = pymoo_problem("zdt1", n_var=3)
    with pytest.raises(OptimizerError, match="minimize_pareto"):
        weighted_sum_front(func, bounds, "nsga2")
    with pytest.raises(OptimizerError, match="fewer than pop_size=30"):
        weighted_sum_front(func, bounds, n_weights=21, max_fes=500)
    with pytest.raises(OptimizerError, match="fewer than the 3 objectives"):
        weighted_sum_front(get_problem("dtlz2", n_var=4).evaluate, bounds[:1].repeat(4, 0),
                           n_weights=2, max_fes=600, pop_size=10)
    with pytest.raises(OptimizerError, match="normalise='max'"):
        weighted_sum_front(func, bounds, normalise="max")
    with pytest.raises(InputError, match=r"\[ideal, nadir\]"):
        weighted_sum_front(func, bounds, normalise=[[1, 1], [0, 0]], max_fes=2000,
                           n_weights=3, pop_size=10)
    with pytest.raises(OptimizerError, match="points='some'"):
        weighted_sum_front(func, bounds, points="some")
    with pytest.raises(OptimizerError, match=r"objective 1 returned inf at row"):
        weighted_sum_front([lambda X: np.full(len(X), np.inf), lambda X: X[:, 0]], bounds,
                           n_weights=3, max_fes=300, pop_size=10)
    with pytest.raises(OptimizerError, match="unknown option"):
        weighted_sum_front(func, bounds, "pso", n_weights=3, max_fes=300, pop_size=10,
                           bogus=1)


# -- figures -------------------------------------------------------------------------------
def test_plot_front_2d_and_3d(tmp_path):
    func, bounds = pymoo_problem("zdt2", n_var=3)
    res = minimize_pareto(func, bounds, pop_size=20, max_fes=400, seed=0)
    ws = weighted_sum_front(func, bounds, "pso", n_weights=5, max_fes=400, seed=0,
                            pop_size=10)
    f = np.linspace(0, 1, 50)
    p = plot_front(res, tmp_path / "a" / "front.png", ["time (s)", "energy (J)"],
                   others=[("ws", ws)], true_front=np.c_[f, 1 - f**2])
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    func3, bounds3 = pymoo_problem("dtlz2", n_var=4)
    res3 = minimize_pareto(func3, bounds3, pop_size=20, max_fes=200, seed=0)
    p3 = plot_front(res3, tmp_path / "front3.png", knee=False)
    assert p3.read_bytes()[:4] == b"\x89PNG"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a", "front3.png"]  # no temp left
    with pytest.raises(InputError, match="labels has 2 entries"):
        plot_front(res3, tmp_path / "x.png", ["a", "b"])
