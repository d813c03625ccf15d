"""Fire Hawk Optimizer (Azizi, Talatahari, Gandomi 2023), two variants.

One generation (the population ``X`` sorted by fitness, best first):

1. Draw the number of hawks ``HN ~ U{1, ..., ceil(N/5)}``; the best ``HN`` are fire hawks
   ``FH``, the rest prey ``PR``.
2. Territories, best hawk first: hawk ``l`` takes ``alfa ~ U{1, ..., remaining}`` of its nearest
   remaining prey; stop when fewer than ``HN`` prey remain or none; leftovers join the last
   territory.
3. Hawk move (Eq. 11): ``FH_l' = FH_l + r1 GB - r2 FH_near``.
4. Each prey of territory ``l`` makes two children: inside (Eq. 12)
   ``PR' = PR + r3 FH_l - r4 SP_l`` with ``SP_l`` the mean of the territory's prey (Eq. 14), and
   outside (Eq. 13) ``PR'' = PR + r5 FH_alter - r6 SP`` with ``FH_alter`` a random hawk.
5. Clip, evaluate all children, keep the best ``N`` children (the parents are discarded); the
   best ever is tracked separately. ``r1 .. r6`` are scalars in U(0, 1) per move.

Variants (``variant=``):

- ``paper`` (default): Euclidean distances, ``GB`` = best position so far, ``FH_near`` = the
  nearest other hawk (the hawk itself when HN = 1), ``SP`` = mean of the prey (Eq. 15), every
  hawk moves.
- ``matlab``: the authors' MATLAB code: distances on the first coordinate only, ``GB`` = the best
  COST (a scalar broadcast over the coordinates, which pulls the search toward the origin),
  ``FH_near`` = a random hawk (possibly itself), ``SP`` = mean of the whole population; hawks
  without a territory are not moved (and so drop out of the next population).
"""

from __future__ import annotations

import math

import numpy as np

from planner.optimize.base import Problem, check_choice, initial_population, register

VARIANTS = ("paper", "matlab")


def _territories(
    hawks: np.ndarray, prey: np.ndarray, rng: np.random.Generator, variant: str
) -> list[np.ndarray]:
    """Prey index groups, one per hawk that got a territory (in hawk order)."""
    hn = hawks.shape[0]
    remaining = np.arange(prey.shape[0])
    groups: list[np.ndarray] = []
    for i in range(hn):
        n_rem = remaining.size
        if n_rem < hn or n_rem == 0:
            break
        if variant == "matlab":
            dist = np.abs(prey[remaining, 0] - hawks[i, 0])
        else:
            diff = prey[remaining] - hawks[i]
            dist = np.einsum("ij,ij->i", diff, diff)
        order = np.argsort(dist, kind="stable")
        alfa = int(rng.integers(1, n_rem + 1))
        groups.append(remaining[order[:alfa]])
        remaining = remaining[order[alfa:]]
    if remaining.size:
        if groups:
            groups[-1] = np.concatenate([groups[-1], remaining])
        else:
            groups.append(remaining)
    return groups


def fho_children(
    X: np.ndarray, problem: Problem, rng: np.random.Generator, variant: str
) -> np.ndarray:
    """One FHO generation of children from the population ``X`` (``(N, dim)``, best first).

    Returns the clipped ``(M, dim)`` children (hawk moves first, then inside/outside prey moves).
    """
    n = X.shape[0]
    hn = int(rng.integers(1, math.ceil(n / 5) + 1))
    hn = min(hn, n - 1)
    hawks = X[:hn]
    prey = X[hn:]
    groups = _territories(hawks, prey, rng, variant)
    nt = len(groups)

    # Hawk moves (Eq. 11).
    if variant == "matlab":
        movers = np.arange(nt)
        gb = problem.best_f if math.isfinite(problem.best_f) else 0.0
        near = rng.integers(0, hn, size=nt)
        r = rng.random((nt, 2))
        new_hawks = hawks[movers] + r[:, :1] * gb - r[:, 1:] * hawks[near]
    else:
        movers = np.arange(hn)
        if hn > 1:
            d = ((hawks[:, None, :] - hawks[None, :, :]) ** 2).sum(-1)
            np.fill_diagonal(d, np.inf)
            near = np.argmin(d, axis=1)
        else:
            near = np.zeros(1, dtype=int)
        r = rng.random((hn, 2))
        new_hawks = hawks + r[:, :1] * problem.best_x - r[:, 1:] * hawks[near]

    # Prey moves (Eqs. 12-15).
    idx = np.concatenate(groups)
    owner = np.repeat(np.arange(nt), [g.size for g in groups])
    sp_l = np.stack([prey[g].mean(axis=0) for g in groups])
    sp = X.mean(axis=0) if variant == "matlab" else prey.mean(axis=0)
    P = prey[idx]
    m = P.shape[0]
    r = rng.random((m, 4))
    alter = rng.integers(0, hn, size=m)
    inside = P + r[:, :1] * hawks[owner] - r[:, 1:2] * sp_l[owner]
    outside = P + r[:, 2:3] * hawks[alter] - r[:, 3:4] * sp
    children = np.concatenate([new_hawks, inside, outside])
    return problem.clip(children)


def select_best(C: np.ndarray, fc: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The best ``n`` rows of ``C`` by ``fc`` (stable), sorted best first."""
    order = np.argsort(fc, kind="stable")[:n]
    return C[order], fc[order]


def run_fho(
    problem: Problem, rng: np.random.Generator, variant: str = "paper", init: str = "random"
) -> None:
    """FHO main loop (see the module docstring)."""
    check_choice("variant", variant, VARIANTS)
    n = problem.pop_size
    if n < 3:
        from planner.errors import OptimizerError

        raise OptimizerError(f"pop_size={n} is too small for FHO; expected >= 3")
    X = problem.clip(initial_population(problem, rng, init))
    f = problem.evaluate(X)
    problem.end_iteration(initial=True)
    X, f = select_best(X, f, n)
    while problem.running():
        C = fho_children(X, problem, rng, variant)
        fc = problem.evaluate(C)
        X, f = select_best(C, fc, n)
        problem.end_iteration()


@register("fho", {"variant": "paper", "init": "random"}, "Fire Hawk Optimizer")
def _fho(problem: Problem, rng: np.random.Generator, **opts) -> None:
    run_fho(problem, rng, **opts)


@register("tent-fho", {"variant": "paper", "init": "tent"}, "FHO with a Tent-chaotic start only")
def _tent_fho(problem: Problem, rng: np.random.Generator, **opts) -> None:
    run_fho(problem, rng, **opts)
