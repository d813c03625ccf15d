"""TFHO: FHO with a Tent-chaotic start and the two-phase Levy-Gaussian-Cauchy mutation
(the paper's Section 3.2 and Table 1), with the resolutions of ``paper-resolutions.md``.

Per generation, with ``frac = FEs / MaxFEs`` (the budget fraction spent, see
:meth:`planner.optimize.base.Problem.progress`), ``theta = 0.3`` (of the budget) and
``p = frac / 0.3`` in the early phase (``frac < 0.3``):

- the FHO children of :func:`planner.optimize.fho.fho_children`;
- ``n_Levy`` Levy mutants of copies of the ``n_Levy`` best individuals (Eqs. 19-22):
  ``x + alpha * levy_scale * u / |v|^(1/beta) * S`` with Mantegna's ``u ~ N(0, sigma^2)``,
  ``v ~ N(0, 1)``, sigma from Eq. 20 (0.6966 for beta = 1.5),
  ``n_Levy = round(0.3 N (1 - p^2))`` early, ``round(0.05 N)`` late (rounded half away from zero),
  ``levy_scale = 0.15 exp(-3 p)`` early, ``0.01`` late;
- ``N`` Gaussian mutants of the whole population, ``x + s_G N(0, 1) S`` (Eq. 23);
- ``N`` Cauchy mutants of the whole population, ``x + s_C C(0, 1) S`` (Eq. 25);
  ``s_G = s_C = 0.05`` early and ``0.10 (1 - 0.5 p)`` late (Eqs. 24, 26);
- everything clipped, evaluated, merged, and the best ``N`` kept. By default the pool is the
  children and mutants only (parents discarded, as in FHO); ``keep_parents=True`` adds the
  current population to the pool (the pseudocode's "Add N ... particles" read as adding them to
  the population): an elitist selection.

``S`` is the search range ``ub - lb`` (``steps="relative"``, default) or 1 (``"absolute"``).
Late-phase ``p``: ``(frac - 0.3) / 0.7`` (``late_progress="shifted"``, default; gives exactly the
text's 0.10 -> 0.05) or the literal ``frac / 0.3`` (``"literal"``; ``s`` then drops below zero).
"""

from __future__ import annotations

import math

import numpy as np

from planner.optimize.base import (
    Problem,
    check_choice,
    check_number,
    initial_population,
    register,
)
from planner.optimize.fho import VARIANTS, fho_children, select_best


def mantegna_sigma(beta: float) -> float:
    """Eq. 20: sigma of Mantegna's algorithm for a Levy-stable index ``beta`` (0 < beta <= 2)."""
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def levy_steps(shape: tuple[int, ...], beta: float, rng: np.random.Generator) -> np.ndarray:
    """Mantegna Levy steps ``u / |v|^(1/beta)`` (Eq. 19 with alpha = 1)."""
    u = rng.normal(0.0, mantegna_sigma(beta), size=shape)
    v = rng.normal(0.0, 1.0, size=shape)
    return u / np.abs(v) ** (1.0 / beta)


def round_half_away(x: float) -> int:
    """MATLAB ``round``: halves away from zero (``round_half_away(2.5) == 3``)."""
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


def schedule(
    frac: float, n: int, theta: float = 0.3, late_progress: str = "shifted",
    rounding: str = "half-away",
) -> tuple[int, float, float, float]:
    """The mutation schedule at budget fraction ``frac``: ``(n_Levy, levy_scale, s_G, s_C)``."""
    rnd = round_half_away if rounding == "half-away" else round
    if frac < theta:
        p = frac / theta
        return int(rnd(0.3 * n * (1.0 - p * p))), 0.15 * math.exp(-3.0 * p), 0.05, 0.05
    p = (frac - theta) / (1.0 - theta) if late_progress == "shifted" else frac / theta
    s = 0.10 * (1.0 - 0.5 * p)
    return int(rnd(0.05 * n)), 0.01, s, s


_DEFAULTS = {
    "variant": "paper",
    "init": "tent",
    "steps": "relative",
    "late_progress": "shifted",
    "rounding": "half-away",
    "theta": 0.3,
    "beta": 1.5,
    "levy_alpha": 1.0,
    "levy": True,
    "gaussian": True,
    "cauchy": True,
    "keep_parents": False,
}


@register("tfho", _DEFAULTS, "FHO + Tent start + two-phase Levy/Gaussian/Cauchy mutation")
def run_tfho(
    problem: Problem,
    rng: np.random.Generator,
    variant: str = "paper",
    init: str = "tent",
    steps: str = "relative",
    late_progress: str = "shifted",
    rounding: str = "half-away",
    theta: float = 0.3,
    beta: float = 1.5,
    levy_alpha: float = 1.0,
    levy: bool = True,
    gaussian: bool = True,
    cauchy: bool = True,
    keep_parents: bool = False,
) -> None:
    """TFHO main loop (see the module docstring for the options)."""
    check_choice("variant", variant, VARIANTS)
    check_choice("steps", steps, ("relative", "absolute"))
    check_choice("late_progress", late_progress, ("shifted", "literal"))
    check_choice("rounding", rounding, ("half-away", "half-even"))
    theta = check_number("theta", theta, 1e-9, 1.0 - 1e-9)
    beta = check_number("beta", beta, 0.1, 2.0)
    levy_alpha = check_number("levy_alpha", levy_alpha, 0.0)
    n = problem.pop_size
    if n < 3:
        from planner.errors import OptimizerError

        raise OptimizerError(f"pop_size={n} is too small for TFHO; expected >= 3")
    scale = problem.span if steps == "relative" else np.ones(problem.dim)

    X = problem.clip(initial_population(problem, rng, init))
    f = problem.evaluate(X)
    problem.end_iteration(initial=True)
    X, f = select_best(X, f, n)
    d = problem.dim
    sigma = mantegna_sigma(beta)
    inv_beta = 1.0 / beta
    nd = n * d
    while problem.running():
        n_levy, levy_scale, s_g, s_c = schedule(
            problem.progress(), n, theta, late_progress, rounding
        )
        k = min(n_levy, n) if levy and n_levy > 0 else 0
        nm = k + (n if gaussian else 0) + (n if cauchy else 0)
        C = fho_children(X, problem, rng, variant, extra=nm, clip=False)
        if nm:
            M = C[C.shape[0] - nm :]
            # One draw of standard normals for the Levy (u, v) and Gaussian steps.
            nz = 2 * k * d + (nd if gaussian else 0)
            z = rng.standard_normal(nz) if nz else None
            j = 0
            if k:
                zu = z[: k * d].reshape(k, d)
                zv = z[k * d : 2 * k * d].reshape(k, d)
                step = M[:k]
                if beta == 1.5:  # |v|^(2/3) = cbrt(v^2), several times cheaper than power
                    np.multiply(zv, zv, out=zv)
                    np.cbrt(zv, out=zv)
                else:
                    np.abs(zv, out=zv)
                    np.power(zv, inv_beta, out=zv)
                np.divide(zu, zv, out=step)  # Mantegna step / sigma
                step *= (levy_alpha * levy_scale * sigma) * scale
                step += X[:k]
                j = k
            if gaussian:
                G = M[j : j + n]
                zg = z[2 * k * d :].reshape(n, d)
                np.multiply(zg, s_g * scale, out=G)
                G += X
                j += n
            if cauchy:
                # Standard Cauchy by inversion, tan(pi (U - 1/2)): cheaper than a ratio of
                # normals.
                Cc = M[j : j + n]
                w = rng.random((n, d))
                w -= 0.5
                w *= math.pi
                np.tan(w, out=w)
                np.multiply(w, s_c * scale, out=Cc)
                Cc += X
        problem.clip(C)  # children and mutants at once
        fc = problem.evaluate(C)
        if keep_parents:  # "Add ... particles": the current population stays in the pool
            C, fc = np.concatenate([X, C]), np.concatenate([f, fc])
        X, f = select_best(C, fc, n)
        problem.end_iteration()
