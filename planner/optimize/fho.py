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
    dist: np.ndarray, u: np.ndarray, hn: int
) -> tuple[np.ndarray, np.ndarray]:
    """Territories from the ``(hn, m)`` hawk-to-prey distances (only the order of each row
    matters) and ``hn`` uniform numbers: ``(owner, sizes)``, the territory of each prey
    (``(m,)`` int, hawk order) and the sizes (one per hawk that got a territory)."""
    m = dist.shape[1]
    owner = np.full(m, hn, dtype=np.intp)  # hn: not taken yet
    order = np.argsort(dist, axis=1, kind="stable")
    sizes: list[int] = []
    n_rem = m
    for i in range(hn):
        if n_rem < hn or n_rem == 0:
            break
        oi = order[i]
        if sizes:
            oi = oi[owner[oi] == hn]
        alfa = 1 + int(u[i] * n_rem)  # U{1, ..., n_rem}: the alfa nearest remaining prey
        owner[oi[:alfa]] = i
        sizes.append(alfa)
        n_rem -= alfa
    if n_rem:  # leftovers join the last territory
        if sizes:
            np.minimum(owner, len(sizes) - 1, out=owner)
            sizes[-1] += n_rem
        else:
            owner[:] = 0
            sizes.append(n_rem)
    return owner, np.asarray(sizes, dtype=float)


def fho_children(
    X: np.ndarray,
    problem: Problem,
    rng: np.random.Generator,
    variant: str,
    extra: int = 0,
    clip: bool = True,
) -> np.ndarray:
    """One FHO generation of children from the population ``X`` (``(N, dim)``, best first).

    Returns the clipped ``(M, dim)`` children (hawk moves first, then inside/outside prey
    moves). With ``extra > 0`` the returned array has ``extra`` more rows at the end,
    uninitialised, for the caller to fill (TFHO's mutants) without a concatenation.
    ``clip=False`` leaves the clipping to the caller.
    """
    n, d = X.shape
    u = rng.random(7 * n + 1)  # one draw for all the scalars of this generation
    hn = min(1 + int(u[0] * math.ceil(n / 5)), n - 1)  # U{1, ..., ceil(N/5)}
    m = n - hn
    hawks = X[:hn]
    prey = X[hn:]
    # Squared distances minus the (per-row constant) |h|^2, from every hawk to all of X.
    if variant == "matlab":
        dist = np.abs(prey[:, 0] - hawks[:, :1])  # (hn, m), first coordinate only
    else:
        dall = hawks @ X.T  # (hn, n): |x|^2 - 2 h.x
        dall *= -2.0
        dall += np.einsum("ij,ij->i", X, X)
        dist = dall[:, hn:]
    owner, sizes = _territories(dist, u[1 : hn + 1], hn)
    nt = sizes.size
    r = u[hn + 1 : hn + 1 + 6 * (m + hn)].reshape(m + hn, 6)
    nh = nt if variant == "matlab" else hn  # MATLAB: hawks without a territory do not move
    C = np.empty((nh + 2 * m + extra, d))
    H, Ins, Out = C[:nh], C[nh : nh + m], C[nh + m : nh + 2 * m]

    # Hawk moves (Eq. 11).
    if variant == "matlab":
        gb = problem.best_f if math.isfinite(problem.best_f) else 0.0
        near = (r[:nt, 2] * hn).astype(np.intp)  # a random hawk, possibly itself
        np.multiply(r[:nt, 1:2], hawks.take(near, axis=0), out=H)
        np.subtract(hawks[:nt], H, out=H)
        H += r[:nt, :1] * gb
    else:
        if hn > 1:
            dall.reshape(-1)[: hn * (n + 1) : n + 1] = np.inf  # a hawk is not its own nearest
            near = dall[:, :hn].argmin(axis=1)
        else:
            near = np.zeros(1, dtype=np.intp)
        np.multiply(r[:hn, 1:2], hawks.take(near, axis=0), out=H)
        np.subtract(hawks, H, out=H)
        H += r[:hn, :1] * problem.best_x

    # Prey moves (Eqs. 12-15).
    if nt == 1:
        sp_own = (np.add.reduce(prey, axis=0) * (1.0 / m))[None, :]
        h_own = hawks[:1]
    else:
        onehot = (owner == np.arange(nt)[:, None]).astype(float)  # (nt, m)
        sp_l = (onehot @ prey) / sizes[:, None]
        h_own = hawks.take(owner, axis=0)
        sp_own = sp_l.take(owner, axis=0)
    sp = np.add.reduce(X if variant == "matlab" else prey, axis=0)
    sp *= 1.0 / (n if variant == "matlab" else m)
    rp = r[hn:]
    alter = (rp[:, 4] * hn).astype(np.intp)
    np.multiply(rp[:, :1], h_own, out=Ins)
    Ins -= rp[:, 1:2] * sp_own
    Ins += prey
    np.multiply(rp[:, 2:3], hawks.take(alter, axis=0), out=Out)
    Out -= rp[:, 3:4] * sp
    Out += prey
    if clip:
        problem.clip(C[: nh + 2 * m])
    return C


def select_best(C: np.ndarray, fc: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The best ``n`` rows of ``C`` by ``fc`` (stable), sorted best first."""
    order = np.argsort(fc, kind="stable")[:n]
    return C.take(order, axis=0), fc.take(order)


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
