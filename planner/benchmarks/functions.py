"""The nine benchmark functions of the paper's Table 2, vectorised, and shifted variants.

Table 2's F1..F9 are Mirjalili's (GWO/WOA papers) F1, F3, F4, F5, F12, F11, F9, F13, F14:

======  ==========================  ====================  ===  =============================
name    function                    box                   dim  optimum
======  ==========================  ====================  ===  =============================
F1      sphere                      [-100, 100]           30   0 at 0
F2      Schwefel 1.2                [-100, 100]           30   0 at 0
F3      Schwefel 2.21, max |x_i|    [-100, 100]           30   0 at 0
F4      Rosenbrock                  [-30, 30]             30   0 at 1
F5      penalized 1                 [-50, 50]             30   0 at -1
F6      Griewank                    [-600, 600]           30   0 at 0
F7      Rastrigin                   [-5.12, 5.12]         30   0 at 0
F8      penalized 2                 [-50, 50]             30   0 at 1
F9      Shekel's foxholes           [-65.536, 65.536]     2    0.998003837794 at ~(-32, -32)
======  ==========================  ====================  ===  =============================

Each function maps an ``(m, d)`` array to ``(m,)`` values. :data:`SHIFTED` ("F1s" ... "F8s")
moves the optimum off the origin (and off the point x = 1 / x = -1 of F4, F5, F8) by a fixed
vector inside the box, ``f_s(x) = f(x - shift + x_opt)``, to expose search biases toward the
origin (the MATLAB FHO's ``GB`` bug). F9 is not shifted (its optimum is already off-centre).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Func = Callable[[np.ndarray], np.ndarray]


def _x(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    return X[None, :] if X.ndim == 1 else X


def _sin2(theta: np.ndarray) -> np.ndarray:
    """``sin(theta)^2`` as ``t^2 / (1 + t^2)`` with ``t = tan(theta)`` (in place on
    ``theta``): the same values to within an ulp or two, several times faster than ``sin``
    (numpy's float64 ``tan`` is vectorised, its ``sin`` and ``cos`` are not)."""
    t = np.tan(theta, out=theta)
    t *= t
    d = t + 1.0
    t /= d
    return t


def _cos(theta: np.ndarray) -> np.ndarray:
    """``cos(theta)`` as ``(1 - t^2) / (1 + t^2)`` with ``t = tan(theta / 2)`` (in place on
    ``theta``; see :func:`_sin2`)."""
    theta *= 0.5
    t = np.tan(theta, out=theta)
    t *= t
    d = t + 1.0
    np.subtract(1.0, t, out=t)
    t /= d
    return t


def sphere(X: np.ndarray) -> np.ndarray:
    """F1: ``sum x_i^2``."""
    X = _x(X)
    return np.einsum("ij,ij->i", X, X)


def schwefel_1_2(X: np.ndarray) -> np.ndarray:
    """F2: ``sum_i (sum_{j<=i} x_j)^2``."""
    c = np.cumsum(_x(X), axis=1)
    return np.einsum("ij,ij->i", c, c)


def schwefel_2_21(X: np.ndarray) -> np.ndarray:
    """F3: ``max_i |x_i|``."""
    return np.abs(_x(X)).max(axis=1)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    """F4: ``sum_{i<n} 100 (x_{i+1} - x_i^2)^2 + (x_i - 1)^2``."""
    X = _x(X)
    a, b = X[:, :-1], X[:, 1:]
    return (100.0 * (b - a * a) ** 2 + (a - 1.0) ** 2).sum(axis=1)


def _u(X: np.ndarray, a: float, k: float, m: float) -> np.ndarray:
    """Penalty ``u(x, a, k, m)`` summed over the coordinates (``m = 4``: two squarings)."""
    t = np.maximum(np.abs(X) - a, 0.0)
    if m == 4:
        t = t * t
        return k * np.einsum("ij,ij->i", t, t)
    return k * (t**m).sum(axis=1)


def penalized_1(X: np.ndarray) -> np.ndarray:
    """F5: ``pi/n [10 sin^2(pi y_1) + sum (y_i - 1)^2 (1 + 10 sin^2(pi y_{i+1})) + (y_n - 1)^2]
    + sum u(x_i, 10, 100, 4)`` with ``y = 1 + (x + 1) / 4``."""
    X = _x(X)
    n = X.shape[1]
    y = 1.0 + (X + 1.0) / 4.0
    sy = _sin2(np.pi * y)
    ym = y - 1.0
    ym *= ym
    s = 10.0 * sy[:, 0] + np.einsum("ij,ij->i", ym[:, :-1], 1.0 + 10.0 * sy[:, 1:]) + ym[:, -1]
    return np.pi / n * s + _u(X, 10.0, 100.0, 4.0)


def griewank(X: np.ndarray) -> np.ndarray:
    """F6: ``sum x_i^2 / 4000 - prod cos(x_i / sqrt(i)) + 1``."""
    X = _x(X)
    i = np.sqrt(np.arange(1, X.shape[1] + 1))
    return np.einsum("ij,ij->i", X, X) / 4000.0 - _cos(X / i).prod(axis=1) + 1.0


def rastrigin(X: np.ndarray) -> np.ndarray:
    """F7: ``sum x_i^2 - 10 cos(2 pi x_i) + 10``."""
    X = _x(X)
    c = _cos((2.0 * np.pi) * X)
    c *= -10.0
    c += X * X
    c += 10.0
    return c.sum(axis=1)


def penalized_2(X: np.ndarray) -> np.ndarray:
    """F8: ``0.1 [sin^2(3 pi x_1) + sum (x_i - 1)^2 (1 + sin^2(3 pi x_{i+1}))
    + (x_n - 1)^2 (1 + sin^2(2 pi x_n))] + sum u(x_i, 5, 100, 4)``."""
    X = _x(X)
    s3 = _sin2((3.0 * np.pi) * X)
    xm = X - 1.0
    xm *= xm
    s = s3[:, 0] + np.einsum("ij,ij->i", xm[:, :-1], 1.0 + s3[:, 1:])
    s = s + xm[:, -1] * (1.0 + _sin2((2.0 * np.pi) * X[:, -1]))
    return 0.1 * s + _u(X, 5.0, 100.0, 4.0)


_FOX = np.array([-32.0, -16.0, 0.0, 16.0, 32.0])
#: Shekel foxholes centres, shape (2, 25): a_1j = v[(j-1) mod 5], a_2j = v[floor((j-1)/5)].
FOXHOLES = np.stack([np.tile(_FOX, 5), np.repeat(_FOX, 5)])
_J = np.arange(1.0, 26.0)


def foxholes(X: np.ndarray) -> np.ndarray:
    """F9: ``(1/500 + sum_j 1 / (j + sum_i (x_i - a_ij)^6))^-1`` (2-D)."""
    X = _x(X)
    if X.shape[1] != 2:
        diff = X[:, :, None] - FOXHOLES[None, :, :]  # (m, d, 25)
        d2 = diff * diff
        s = (d2 * d2 * d2).sum(axis=1) + _J
        return 1.0 / (1.0 / 500.0 + (1.0 / s).sum(axis=1))
    dx = X[:, :1] - FOXHOLES[0]  # (m, 25)
    dy = X[:, 1:2] - FOXHOLES[1]
    dx *= dx
    dy *= dy
    s = dx * dx
    s *= dx
    dx = dy * dy
    dx *= dy
    s += dx
    s += _J
    np.reciprocal(s, out=s)
    return 1.0 / (1.0 / 500.0 + s.sum(axis=1))


@dataclass(frozen=True)
class Benchmark:
    """A benchmark function with its box, dimension and optimum.

    Attributes:
        name: "F1" .. "F9" (or "F1s" .. for shifted variants).
        func: ``(m, dim) -> (m,)``.
        lower, upper: the box, the same in every coordinate.
        dim: dimension used in the study.
        f_opt: optimum value. x_opt: ``(dim,)`` optimum location.
        label: short description.
    """

    name: str
    func: Func
    lower: float
    upper: float
    dim: int
    f_opt: float
    x_opt: np.ndarray
    label: str

    @property
    def bounds(self) -> np.ndarray:
        """``(dim, 2)`` bounds array for :func:`planner.optimize.minimize`."""
        return np.tile([self.lower, self.upper], (self.dim, 1))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.func(X)


#: Location of the F9 minimum (found by a local polish from (-32, -32)).
F9_XOPT = np.array([-31.97833, -31.97833])
F9_FOPT = 0.998003837794449


def _b(name, func, lo, hi, dim, x0, label, f_opt=0.0):
    x_opt = np.full(dim, float(x0)) if np.ndim(x0) == 0 else np.asarray(x0, dtype=float)
    return Benchmark(name, func, lo, hi, dim, f_opt, x_opt, label)


#: The nine functions of Table 2.
FUNCTIONS: dict[str, Benchmark] = {
    b.name: b
    for b in (
        _b("F1", sphere, -100.0, 100.0, 30, 0.0, "sphere"),
        _b("F2", schwefel_1_2, -100.0, 100.0, 30, 0.0, "Schwefel 1.2"),
        _b("F3", schwefel_2_21, -100.0, 100.0, 30, 0.0, "Schwefel 2.21 (max |x_i|)"),
        _b("F4", rosenbrock, -30.0, 30.0, 30, 1.0, "Rosenbrock"),
        _b("F5", penalized_1, -50.0, 50.0, 30, -1.0, "penalized 1"),
        _b("F6", griewank, -600.0, 600.0, 30, 0.0, "Griewank"),
        _b("F7", rastrigin, -5.12, 5.12, 30, 0.0, "Rastrigin"),
        _b("F8", penalized_2, -50.0, 50.0, 30, 1.0, "penalized 2"),
        _b("F9", foxholes, -65.536, 65.536, 2, F9_XOPT, "Shekel's foxholes", F9_FOPT),
    )
}


def _shift_vector(b: Benchmark, rng: np.random.Generator) -> np.ndarray:
    """A fixed optimum location for the shifted variant: 20-40 % of the half-range from the
    centre, random signs."""
    half = 0.5 * (b.upper - b.lower)
    mag = rng.uniform(0.2, 0.4, size=b.dim) * half
    sign = rng.choice([-1.0, 1.0], size=b.dim)
    return sign * mag


def _shifted(b: Benchmark, new_opt: np.ndarray) -> Benchmark:
    delta = b.x_opt - new_opt  # f_s(x) = f(x + delta): f_s(new_opt) = f(x_opt)

    def func(X: np.ndarray, _f=b.func, _d=delta) -> np.ndarray:
        return _f(_x(X) + _d)

    return Benchmark(
        b.name + "s", func, b.lower, b.upper, b.dim, b.f_opt, new_opt, b.label + " (shifted)"
    )


_SHIFT_RNG = np.random.default_rng(20261213)
#: Shifted variants "F1s" .. "F8s": the same function with its optimum moved to a fixed
#: point inside the box (seeded, so every run uses the same shift).
SHIFTED: dict[str, Benchmark] = {
    name + "s": _shifted(b, _shift_vector(b, _SHIFT_RNG))
    for name, b in FUNCTIONS.items()
    if name != "F9"
}


def get(name: str) -> Benchmark:
    """Look up a function in :data:`FUNCTIONS` or :data:`SHIFTED`."""
    from planner.errors import InputError

    if name in FUNCTIONS:
        return FUNCTIONS[name]
    if name in SHIFTED:
        return SHIFTED[name]
    raise InputError(
        f"unknown benchmark function {name!r}; expected one of "
        f"{sorted(FUNCTIONS) + sorted(SHIFTED)}"
    )


__all__ = ["Benchmark", "FUNCTIONS", "SHIFTED", "FOXHOLES", "get"] + [
    "sphere", "schwefel_1_2", "schwefel_2_21", "rosenbrock", "penalized_1", "griewank",
    "rastrigin", "penalized_2", "foxholes",
]
