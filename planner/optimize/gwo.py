"""Grey wolf optimiser, as in Mirjalili's reference code (Mirjalili et al. 2014).

``a = 2 - 2 t`` over the budget fraction ``t``; per wolf, dimension and leader
``k in (alpha, beta, delta)`` fresh ``r1, r2 ~ U(0, 1)``: ``A = 2 a r1 - a``, ``C = 2 r2``,
``D = |C X_k - X|``, ``X_k' = X_k - A D``; the new position is the mean of the three, clipped.
Leaders are updated from each evaluation in wolf order with the reference code's strict tests
(a new alpha does not demote the old one); no greedy selection; ``N`` evaluations per generation.
"""

from __future__ import annotations

import math

import numpy as np

from planner.optimize.base import Problem, initial_population, register


def _update_leaders(X: np.ndarray, f: np.ndarray, L: np.ndarray, s: list[float]) -> None:
    # The scores stay ordered (s0 <= s1 <= s2) and only decrease, so a wolf can change a leader
    # only if f < s2 before the loop: visit just those, in wolf order.
    for i in np.nonzero(f < s[2])[0].tolist():
        fi = float(f[i])
        if fi < s[0]:
            s[0] = fi
            L[0] = X[i]
        if s[0] < fi < s[1]:
            s[1] = fi
            L[1] = X[i]
        if fi > s[0] and fi > s[1] and fi < s[2]:
            s[2] = fi
            L[2] = X[i]


@register("gwo", {"init": "random"}, "grey wolf optimiser (Mirjalili)")
def run_gwo(problem: Problem, rng: np.random.Generator, init: str = "random") -> None:
    """GWO main loop."""
    X = problem.clip(initial_population(problem, rng, init))
    f = problem.evaluate(X)
    problem.end_iteration(initial=True)
    L = np.zeros((3, problem.dim))
    scores = [math.inf, math.inf, math.inf]
    _update_leaders(X, f, L, scores)
    n, d = X.shape
    while problem.running():
        a = 2.0 - 2.0 * problem.progress()
        r = rng.random((6, n, d))
        A = r[:3]  # A = 2 a r1 - a, per leader, wolf and dimension
        A *= 2.0 * a
        A -= a
        D = r[3:]  # D = |C X_k - X| with C = 2 r2
        np.multiply(D, 2.0 * L[:, None, :], out=D)
        D -= X
        np.abs(D, out=D)
        # mean over the leaders of X_k - A D
        S = np.einsum("kij,kij->ij", A, D)
        np.subtract(L.sum(axis=0), S, out=S)
        S *= 1.0 / 3.0
        X = problem.clip(S)
        f = problem.evaluate(X)
        _update_leaders(X, f, L, scores)
        problem.end_iteration()
