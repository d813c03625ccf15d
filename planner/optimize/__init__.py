"""Population-based optimisers behind one interface, :func:`minimize`.

Algorithms (registry :data:`ALGORITHMS`, one module each): ``fho`` (variants ``paper`` and
``matlab``), ``tent-fho`` (FHO with a Tent-chaotic start only), ``tfho`` (the paper's method),
``pso``, ``gwo``, ``woa``. Initialisers ``random``, ``tent``, ``tent-literal`` and the CV of
pairwise distances (Eq. 16). See ``docs/optimizers.md``.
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

__all__ = [
    "ALGORITHMS",
    "DEFAULT_MAX_FES",
    "History",
    "INITIALISERS",
    "OptimizeResult",
    "Problem",
    "minimize",
    "pairwise_cv",
    "random_init",
    "register",
    "tent_init",
    "tent_literal_init",
    "tent_sequence",
]
