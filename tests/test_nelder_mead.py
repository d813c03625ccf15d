"""planner.optimize.nelder_mead: the boxed Nelder-Mead of the jerk-limited family's polish."""

import numpy as np

from planner.optimize.nelder_mead import boxed_nelder_mead


def test_finds_the_minimum_of_a_quadratic_and_respects_the_box():
    c = np.array([0.3, -0.2, 0.5])
    f = lambda x: float(np.sum((x - c) ** 2 * np.array([1.0, 4.0, 9.0])))  # noqa: E731
    x, fx, nfev = boxed_nelder_mead(f, np.zeros(3), np.full(3, 0.1), 2000)
    np.testing.assert_allclose(x, c, atol=1e-5)
    assert fx < 1e-9 and nfev <= 2000
    # the unconstrained minimum (2, 2) is outside [-1, 1]^2: the box corner is the answer
    g = lambda x: float(np.sum((x - 2.0) ** 2))  # noqa: E731
    x, fx, _ = boxed_nelder_mead(g, np.zeros(2), np.full(2, 0.2), 2000)
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-6)
    assert fx == float(np.sum((x - 2.0) ** 2))


def test_is_deterministic_and_keeps_its_budget():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4))
    f = lambda x: float(np.sum((A @ x) ** 2) + np.sum(np.abs(x)))  # noqa: E731
    a = boxed_nelder_mead(f, np.full(4, 0.5), np.full(4, 0.1), 60)
    b = boxed_nelder_mead(f, np.full(4, 0.5), np.full(4, 0.1), 60)
    assert a[2] == b[2] and a[1] == b[1]
    np.testing.assert_array_equal(a[0], b[0])
    assert a[2] <= 60 + 4  # a shrink step may finish after the budget is reached
    assert a[1] <= f(np.full(4, 0.5))
