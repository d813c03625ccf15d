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
) -> tuple[np.ndarray, np.ndarray]:
    """Territories: ``(order, sizes)``, prey indices grouped by territory (hawk order) and the
    group sizes (one per hawk that got a territory)."""
    hn = hawks.shape[0]
    m = prey.shape[0]
    if variant == "matlab":
        dist = np.abs(prey[:, 0][None, :] - hawks[:, 0][:, None])  # (hn, m)
    else:
        dist = (prey * prey).sum(1)[None, :] - 2.0 * hawks @ prey.T  # + |h|^2 (constant)
    u = rng.random(hn)
    remaining = np.arange(m)
    parts: list[np.ndarray] = []
    sizes: list[int] = []
    for i in range(hn):
        n_rem = remaining.size
        if n_rem < hn or n_rem == 0:
            break
        order = np.argsort(dist[i, remaining], kind="stable")
        alfa = 1 + int(u[i] * n_rem)  # U{1, ..., n_rem}
        parts.append(remaining[order[:alfa]])
        sizes.append(alfa)
        remaining = remaining[order[alfa:]]
    if remaining.size:
        parts.append(remaining)
        if sizes:
            sizes[-1] += remaining.size
        else:
            sizes.append(remaining.size)
    return np.concatenate(parts), np.asarray(sizes)


def fho_children(
    X: np.ndarray, problem: Problem, rng: np.random.Generator, variant: str
) -> np.ndarray:
    """One FHO generation of children from the population ``X`` (``(N, dim)``, best first).

    Returns the clipped ``(M, dim)`` children (hawk moves first, then inside/outside prey moves).
    """
    n = X.shape[0]
    hn = min(1 + int(rng.random() * math.ceil(n / 5)), n - 1)  # U{1, ..., ceil(N/5)}
    hawks = X[:hn]
    prey = X[hn:]
    idx, sizes = _territories(hawks, prey, rng, variant)
    nt = sizes.size
    m = idx.size
    u = rng.random((m + hn, 6))  # one draw for all the scalars of this generation

    # Hawk moves (Eq. 11).
    if variant == "matlab":
        gb = problem.best_f if math.isfinite(problem.best_f) else 0.0
        near = (u[:nt, 2] * hn).astype(np.intp)  # a random hawk, possibly itself
        new_hawks = hawks[:nt] + u[:nt, :1] * gb - u[:nt, 1:2] * hawks[near]
    else:
        if hn > 1:
            d = ((hawks[:, None, :] - hawks[None, :, :]) ** 2).sum(-1)
            np.fill_diagonal(d, np.inf)
            near = np.argmin(d, axis=1)
        else:
            near = np.zeros(1, dtype=np.intp)
        new_hawks = hawks + u[:hn, :1] * problem.best_x - u[:hn, 1:2] * hawks[near]

    # Prey moves (Eqs. 12-15); the territories are contiguous blocks of P.
    P = prey[idx]
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    sp_l = np.add.reduceat(P, starts, axis=0) / sizes[:, None]
    owner = np.repeat(np.arange(nt), sizes)
    sp = X.mean(axis=0) if variant == "matlab" else prey.mean(axis=0)
    r = u[hn:]
    alter = (r[:, 4] * hn).astype(np.intp)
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
