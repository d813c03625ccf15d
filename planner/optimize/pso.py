"""Particle swarm optimisation (the usual global-best PSO).

``v <- w v + c1 r1 (p_best - x) + c2 r2 (g_best - x)``, ``|v_j| <= vmax_frac (ub_j - lb_j)``,
``x <- clip(x + v)``; ``r1, r2 ~ U(0, 1)`` per particle and dimension; inertia decreasing
linearly over the budget from ``w_max`` to ``w_min``; personal bests are updated greedily.
``N`` evaluations per generation; initial velocities zero.
"""

from __future__ import annotations

import numpy as np

from planner.optimize.base import Problem, check_number, initial_population, register

_DEFAULTS = {"w_max": 0.9, "w_min": 0.4, "c1": 2.0, "c2": 2.0, "vmax_frac": 0.2,
             "init": "random"}


@register("pso", _DEFAULTS, "particle swarm optimisation, inertia 0.9 -> 0.4")
def run_pso(
    problem: Problem,
    rng: np.random.Generator,
    w_max: float = 0.9,
    w_min: float = 0.4,
    c1: float = 2.0,
    c2: float = 2.0,
    vmax_frac: float = 0.2,
    init: str = "random",
) -> None:
    """PSO main loop."""
    for name, val in (("w_max", w_max), ("w_min", w_min), ("c1", c1), ("c2", c2)):
        check_number(name, val, 0.0)
    vmax = check_number("vmax_frac", vmax_frac, 1e-12) * problem.span
    X = problem.clip(initial_population(problem, rng, init))
    f = problem.evaluate(X)
    problem.end_iteration(initial=True)
    V = np.zeros_like(X)
    P, pf = X.copy(), f.copy()
    lo, hi = -vmax, vmax
    while problem.running():
        w = w_max - (w_max - w_min) * problem.progress()
        g = P[int(pf.argmin())]
        r = rng.random((2,) + X.shape)
        V *= w
        a = r[0]
        a *= c1
        d = P - X
        a *= d
        V += a
        b = r[1]
        b *= c2
        np.subtract(g, X, out=d)
        b *= d
        V += b
        np.maximum(V, lo, out=V)
        np.minimum(V, hi, out=V)
        X = problem.clip(X + V)
        f = problem.evaluate(X)
        np.copyto(P, X, where=(f < pf)[:, None])  # greedy personal bests
        np.minimum(pf, f, out=pf)
        problem.end_iteration()
