"""Population-based optimisers behind one interface, :func:`minimize`.

Algorithms (registry :data:`ALGORITHMS`, one module each): ``fho`` (variants ``paper`` and
``matlab``), ``tent-fho`` (FHO with a Tent-chaotic start only), ``tfho`` (the paper's method),
``pso``, ``gwo``, ``woa``. Initialisers ``random``, ``tent``, ``tent-literal`` and the CV of
pairwise distances (Eq. 16). See ``docs/optimizers.md``.

Multi-objective (``planner.optimize.pareto``, docs/pareto.md): :func:`minimize_pareto` (pymoo's
NSGA-II / NSGA-III / SMS-EMOA) and :func:`weighted_sum_front` (weighted sums of our algorithms),
both returning a :class:`ParetoResult`; utilities :func:`non_dominated`, :func:`hypervolume`,
:func:`knee_index`, :func:`default_ref_point`, :func:`simplex_lattice`.
"""

from __future__ import annotations

from planner.optimize import fho, gwo, pso, tfho, woa  # noqa: F401  (register the algorithms)
from planner.optimize.base import (
    ALGORITHMS,
    DEFAULT_MAX_FES,
    History,
    OptimizeResult,
    Problem,
    minimize,
    register,
)
from planner.optimize.init import (
    INITIALISERS,
    pairwise_cv,
    random_init,
    tent_init,
    tent_literal_init,
    tent_sequence,
)
from planner.optimize.pareto import (
    PARETO_ALGORITHMS,
    ParetoHistory,
    ParetoResult,
    default_ref_point,
    hypervolume,
    knee_index,
    minimize_pareto,
    non_dominated,
    simplex_lattice,
    weighted_sum_front,
)

__all__ = [
    "ALGORITHMS",
    "DEFAULT_MAX_FES",
    "History",
    "INITIALISERS",
    "OptimizeResult",
    "PARETO_ALGORITHMS",
    "ParetoHistory",
    "ParetoResult",
    "Problem",
    "default_ref_point",
    "hypervolume",
    "knee_index",
    "minimize",
    "minimize_pareto",
    "non_dominated",
    "pairwise_cv",
    "random_init",
    "register",
    "simplex_lattice",
    "tent_init",
    "tent_literal_init",
    "tent_sequence",
    "weighted_sum_front",
]
