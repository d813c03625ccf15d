"""Whale optimisation algorithm, as in Mirjalili's reference code (Mirjalili & Lewis 2016).

``a = 2 - 2 t``, ``a2 = -1 - t`` over the budget fraction ``t``; per whale scalars
``A = 2 a r1 - a``, ``C = 2 r2``, ``l = (a2 - 1) r + 1``, ``p ~ U(0, 1)``, ``b = 1``:

- ``p < 0.5`` and ``|A| >= 1``: ``X' = X_rand - A |C X_rand - X|`` with a random whale drawn per
  dimension (search for prey);
- ``p < 0.5`` and ``|A| < 1``: ``X' = X* - A |C X* - X|`` (encircling);
- ``p >= 0.5``: ``X' = |X* - X| e^{b l} cos(2 pi l) + X*`` (spiral).

Positions are clipped; the leader ``X*`` is updated from evaluations with a strict test; no
greedy selection; ``N`` evaluations per generation.
"""

from __future__ import annotations

import numpy as np

from planner.optimize.base import Problem, check_number, initial_population, register


@register("woa", {"b": 1.0, "init": "random"}, "whale optimisation algorithm (Mirjalili)")
def run_woa(
    problem: Problem, rng: np.random.Generator, b: float = 1.0, init: str = "random"
) -> None:
    """WOA main loop."""
    b = check_number("b", b)
    n, d = problem.pop_size, problem.dim
    X = problem.clip(initial_population(problem, rng, init))
    f = problem.evaluate(X)
    problem.end_iteration(initial=True)
    i = int(np.argmin(f))
    leader, lscore = X[i].copy(), float(f[i])
    cols = np.arange(d)
    while problem.running():
        t = problem.progress()
        a = 2.0 - 2.0 * t
        a2 = -1.0 - t
        u = rng.random(5 * n + n * d)  # one draw: 4 scalars per whale + random whale indices
        r = u[: 5 * n].reshape(5, n)
        A1 = 2.0 * a * r[0] - a
        A = A1[:, None]
        C = (2.0 * r[1])[:, None]
        ll = (a2 - 1.0) * r[2] + 1.0
        p = r[3]
        low = p < 0.5
        new = np.abs(leader - X)  # spiral for every whale, then the p < 0.5 rows replaced
        new *= (np.exp(b * ll) * np.cos(2.0 * np.pi * ll))[:, None]
        new += leader
        enc = np.nonzero(low)[0]
        if enc.size:
            search = np.abs(A1[enc]) >= 1.0
            rows = enc[search]  # search for prey: a random whale per dimension
            er = enc[~search]  # encircling
            if er.size:
                Ae = A[er]
                new[er] = leader - Ae * np.abs(C[er] * leader - X[er])
            if rows.size:
                pick = (u[5 * n : 5 * n + rows.size * d] * n).astype(np.intp)
                Xr = X[pick.reshape(rows.size, d), cols]
                new[rows] = Xr - A[rows] * np.abs(C[rows] * Xr - X[rows])
        X = problem.clip(new)
        f = problem.evaluate(X)
        i = int(f.argmin())
        if f[i] < lscore:
            leader, lscore = X[i].copy(), float(f[i])
        problem.end_iteration()
