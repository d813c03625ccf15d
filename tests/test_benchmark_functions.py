"""Tests of planner.benchmarks.functions: optima, regression points, independent formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize as sp_minimize

from planner.benchmarks import FUNCTIONS, SHIFTED, get
from planner.errors import InputError

BOXES = {"F1": 100, "F2": 100, "F3": 100, "F4": 30, "F5": 50, "F6": 600, "F7": 5.12, "F8": 50,
         "F9": 65.536}


def _u(x, a, k, m):
    return k * (x - a) ** m if x > a else (k * (-x - a) ** m if x < -a else 0.0)


def ref(name, x):
    """Scalar textbook formulas (loops), independent of the vectorised code."""
    n = len(x)
    if name == "F1":
        return sum(v * v for v in x)
    if name == "F2":
        return sum(sum(x[: i + 1]) ** 2 for i in range(n))
    if name == "F3":
        return max(abs(v) for v in x)
    if name == "F4":
        return sum(100 * (x[i + 1] - x[i] ** 2) ** 2 + (x[i] - 1) ** 2 for i in range(n - 1))
    if name == "F5":
        y = [1 + (v + 1) / 4 for v in x]
        s = 10 * math.sin(math.pi * y[0]) ** 2
        s += sum((y[i] - 1) ** 2 * (1 + 10 * math.sin(math.pi * y[i + 1]) ** 2)
                 for i in range(n - 1))
        s += (y[-1] - 1) ** 2
        return math.pi / n * s + sum(_u(v, 10, 100, 4) for v in x)
    if name == "F6":
        return (sum(v * v for v in x) / 4000
                - math.prod(math.cos(v / math.sqrt(i + 1)) for i, v in enumerate(x)) + 1)
    if name == "F7":
        return sum(v * v - 10 * math.cos(2 * math.pi * v) + 10 for v in x)
    if name == "F8":
        s = math.sin(3 * math.pi * x[0]) ** 2
        s += sum((x[i] - 1) ** 2 * (1 + math.sin(3 * math.pi * x[i + 1]) ** 2)
                 for i in range(n - 1))
        s += (x[-1] - 1) ** 2 * (1 + math.sin(2 * math.pi * x[-1]) ** 2)
        return 0.1 * s + sum(_u(v, 5, 100, 4) for v in x)
    if name == "F9":
        a = [-32, -16, 0, 16, 32]
        s = 1 / 500
        for j in range(25):
            a1, a2 = a[j % 5], a[j // 5]
            s += 1 / (j + 1 + (x[0] - a1) ** 6 + (x[1] - a2) ** 6)
        return 1 / s
    raise KeyError(name)


def test_table2_boxes_and_dimensions():
    assert list(FUNCTIONS) == [f"F{i}" for i in range(1, 10)]
    for name, b in FUNCTIONS.items():
        assert b.upper == BOXES[name] and b.lower == -BOXES[name]
        assert b.dim == (2 if name == "F9" else 30)
        assert b.bounds.shape == (b.dim, 2)


@pytest.mark.parametrize("name", list(FUNCTIONS) + list(SHIFTED))
def test_value_at_optimum(name):
    b = get(name)
    assert b(b.x_opt[None])[0] == pytest.approx(b.f_opt, abs=1e-12)
    assert np.all(b.x_opt >= b.lower) and np.all(b.x_opt <= b.upper)
    # nearby points are worse
    rng = np.random.default_rng(0)
    near = b.x_opt + 1e-3 * rng.standard_normal((20, b.dim))
    assert np.all(b(near) > b.f_opt)


@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_vectorised_matches_scalar_formulas(name):
    b = FUNCTIONS[name]
    rng = np.random.default_rng(1)
    X = rng.uniform(b.lower, b.upper, (7, b.dim))
    X[0] = 0.0
    X[1] = b.upper  # penalty terms active for F5/F8
    got = b(X)
    assert got.shape == (7,)
    want = np.array([ref(name, list(x)) for x in X])
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    assert b(X[2])[0] == pytest.approx(want[2], rel=1e-12)  # a 1-D point works too


def test_regression_points_reference_md():
    z30 = np.zeros((1, 30))
    assert FUNCTIONS["F5"](z30)[0] == pytest.approx(1.6689710972195777, rel=1e-12)
    assert FUNCTIONS["F8"](z30)[0] == pytest.approx(3.0, rel=1e-14)
    assert FUNCTIONS["F9"](np.array([[-32.0, -32.0]]))[0] == pytest.approx(0.9980038388,
                                                                          abs=1e-10)
    assert FUNCTIONS["F4"](z30)[0] == 29.0
    ones = np.ones((1, 30))
    assert FUNCTIONS["F2"](ones)[0] == 30 * 31 * 61 / 6  # sum of k^2
    assert FUNCTIONS["F7"](0.5 * ones)[0] == pytest.approx(30 * 20.25)
    assert FUNCTIONS["F3"](np.arange(30.0)[None] - 40)[0] == 40.0
    # F5 at x = -1 and F8 at x = 1: exact optima
    assert FUNCTIONS["F5"](-ones)[0] == pytest.approx(0.0, abs=1e-30)
    assert FUNCTIONS["F8"](ones)[0] == pytest.approx(0.0, abs=1e-30)


def test_f9_minimum_by_local_polish():
    f9 = FUNCTIONS["F9"]
    res = sp_minimize(lambda x: f9(x[None])[0], [-32.0, -32.0], method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-14})
    assert res.fun == pytest.approx(0.998003837794, abs=1e-11)
    assert np.allclose(res.x, f9.x_opt, atol=1e-4)


def test_shifted_variants_move_the_optimum_off_the_origin():
    assert set(SHIFTED) == {f"F{i}s" for i in range(1, 9)}
    for name, s in SHIFTED.items():
        base = FUNCTIONS[name[:-1]]
        assert np.min(np.abs(s.x_opt - base.x_opt)) > 0.1 * (base.upper - base.lower) * 0.2
        assert s(np.zeros((1, s.dim)))[0] > base(np.zeros((1, s.dim)))[0]
        # the same function, translated
        X = np.random.default_rng(2).uniform(-1, 1, (3, s.dim))
        assert np.allclose(s(s.x_opt + X), base(base.x_opt + X))


def test_unknown_function_name():
    with pytest.raises(InputError, match="unknown benchmark function 'F10'"):
        get("F10")
