"""Population initialisers and the uniformity measure of the paper (Section 3.2, Eqs. 16-18).

- ``random``: ``X = lb + U(0, 1) (ub - lb)`` (FHO's STEP 1).
- ``tent`` (default of TFHO): the tent map with mu = 0.7,
  ``h_{n+1} = h_n / 0.7`` for ``0 < h_n <= 0.7`` and ``(1 - h_n) / 0.3`` for ``0.7 < h_n <= 1``
  (Eq. 17 with its typo ``x (1 - x) / 0.3`` corrected), one sequence per dimension running down
  the individuals, each started from its own random seed in (0, 1); a seed or an iterate that hits
  0, 0.7 or 1 (where the map collapses onto 0) is re-drawn. ``X = lb + h (ub - lb)`` (Eq. 18).
- ``tent-literal``: Eq. 17 exactly as printed (second branch ``x (1 - x) / 0.3``) from the stated
  seed 0.7 in every dimension. It collapses: 0.7 -> 1 -> 0 -> 0 ..., so all individuals but the
  first two sit on the lower bound. Kept only to show why the default differs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.distance import pdist, squareform

Initialiser = Callable[[int, np.ndarray, np.ndarray, np.random.Generator], np.ndarray]

_MU = 0.7


def random_init(n: int, lb: np.ndarray, ub: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uniform random ``(n, dim)`` positions in the box ``[lb, ub]``."""
    return lb + rng.random((n, lb.shape[0])) * (ub - lb)


def _bad(h: np.ndarray) -> np.ndarray:
    return (h <= 0.0) | (h >= 1.0) | (h == _MU)


def tent_sequence(n: int, dim: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, dim)`` tent-map values in the open interval (0, 1), one sequence per column.

    Row 0 is each column's random seed; row ``i + 1`` is the map applied to row ``i``. Any value
    that reaches 0, 0.7 or 1 (or leaves (0, 1) by rounding) is re-drawn uniformly.
    """
    h = np.empty((n, dim))
    x = rng.random(dim)
    while np.any(_bad(x)):
        m = _bad(x)
        x[m] = rng.random(int(m.sum()))
    h[0] = x
    for i in range(1, n):
        x = np.where(x <= _MU, x / _MU, (1.0 - x) / (1.0 - _MU))
        m = _bad(x)
        while np.any(m):
            x[m] = rng.random(int(m.sum()))
            m = _bad(x)
        h[i] = x
    return h


def tent_init(n: int, lb: np.ndarray, ub: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Tent-chaotic ``(n, dim)`` positions (Eq. 18 with random seeds per dimension)."""
    return lb + tent_sequence(n, lb.shape[0], rng) * (ub - lb)


def tent_literal_init(
    n: int, lb: np.ndarray, ub: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Eq. 17 as printed from seed 0.7 (collapses onto the lower bound; for comparison only)."""
    dim = lb.shape[0]
    h = np.empty((n, dim))
    x = np.full(dim, _MU)
    for i in range(n):
        h[i] = x
        x = np.where(x <= _MU, x / _MU, x * (1.0 - x) / (1.0 - _MU))
    return lb + h * (ub - lb)


#: name -> initialiser ``(n, lb, ub, rng) -> (n, dim)``.
INITIALISERS: dict[str, Initialiser] = {
    "random": random_init,
    "tent": tent_init,
    "tent-literal": tent_literal_init,
}


def pairwise_cv(X: np.ndarray) -> float:
    """Coefficient of variation of all pairwise Euclidean distances (Eq. 16): std / mean.

    Args:
        X: ``(n, dim)`` points, ``n >= 2``.

    Returns:
        ``std(d) / mean(d)`` over the ``n (n - 1) / 2`` distances (population std, ddof = 0).
    """
    d = pdist(np.asarray(X, dtype=float))
    mean = d.mean()
    return float(d.std() / mean) if mean > 0 else float("nan")


def nearest_neighbour_cv(X: np.ndarray, ddof: int = 1) -> float:
    """Coefficient of variation of nearest-neighbour distances: ``std(ddof) / mean`` of each
    point's distance to its closest other point.

    Not what Eq. 16 says ("pairwise"), but the reading that reproduces the paper's numbers for
    random points (0.4039 +- 0.0321 at n = 150, d = 3: both the mean and the run-to-run spread;
    MATLAB's ``std`` is ``ddof = 1``). All pairwise distances give 0.376 +- 0.004 there.

    Args:
        X: ``(n, dim)`` points, ``n >= 2``.
        ddof: delta degrees of freedom of the standard deviation.
    """
    D = squareform(pdist(np.asarray(X, dtype=float)))
    np.fill_diagonal(D, np.inf)
    d = D.min(axis=1)
    mean = d.mean()
    return float(d.std(ddof=ddof) / mean) if mean > 0 else float("nan")


__all__ = [
    "INITIALISERS",
    "nearest_neighbour_cv",
    "pairwise_cv",
    "random_init",
    "tent_init",
    "tent_literal_init",
    "tent_sequence",
]
