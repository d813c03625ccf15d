"""Multi-objective optimisation: Pareto fronts from pymoo, and weighted sums of our optimizers.

Two ways to trade ``k >= 2`` objectives off, with one result type, :class:`ParetoResult`:

- :func:`minimize_pareto` runs a pymoo multi-objective method (NSGA-II for two objectives,
  NSGA-III with Das-Dennis reference directions for three or more, SMS-EMOA on request) and
  returns the non-dominated feasible set of its final population.
- :func:`weighted_sum_front` runs one :func:`planner.optimize.minimize` per weight vector (any of
  our algorithms: ``tfho``, ``pso``, ...) on the weighted sum of the normalised objectives, an
  equal share of the budget each, and returns the non-dominated set of the runs' bests. It is
  the baseline: a weighted sum can only reach the convex hull of the front, never its concave
  parts (docs/pareto.md shows it).

Like :func:`minimize`, this module knows nothing of robots: an objective is any vectorised
function of an ``(m, dim)`` array. Utilities: :func:`non_dominated`, :func:`hypervolume`
(pymoo's indicator), :func:`knee_index` (the knee rule), :func:`default_ref_point` (the rule
for the reference point when none is given), :func:`simplex_lattice` (the weight vectors).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError, OptimizerError
from planner.optimize.base import (
    ALGORITHMS,
    DEFAULT_MAX_FES,
    MAX_BUDGET,
    MAX_POP_SIZE,
    _validate_bounds,
    _validate_int,
    minimize,
)

#: A vector objective ``(m, dim) -> (m, k)``, or ``k`` scalar ones ``(m, dim) -> (m,)``.
Objectives = Callable[[np.ndarray], np.ndarray] | Sequence[Callable[[np.ndarray], np.ndarray]]
#: A constraint ``(m, dim) -> (m,)`` violation; a row is infeasible when its value is ``> 0``.
Constraint = Callable[[np.ndarray], np.ndarray]

#: The pymoo methods :func:`minimize_pareto` offers (see docs/pareto.md for why these three).
PARETO_ALGORITHMS = ("nsga2", "nsga3", "smsemoa")
#: Population size when none is given (every method).
DEFAULT_POP_SIZE = 100
#: The default reference point lies this fraction of the front's range beyond its nadir.
REF_MARGIN = 0.1
#: :func:`weighted_sum_front`: an infeasible row scores ``INFEASIBLE_OFFSET + violation``.
INFEASIBLE_OFFSET = 1e12
#: :func:`weighted_sum_front` minimises the augmented sum ``sum_j (w_j + AUGMENT) f'_j``, so
#: that a zero weight cannot leave an objective free (weakly dominated optima at the corners).
AUGMENT = 1e-3
#: Weight vectors when ``n_weights`` is not given (k = 2: steps of 0.05; k = 3: lattice H = 5).
DEFAULT_N_WEIGHTS = 21


# -- results ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParetoHistory:
    """Progress per generation (per run for :func:`weighted_sum_front`).

    Attributes:
        nfev: ``(g,)`` int, evaluations spent at the end of each entry.
        hypervolume: ``(g,)`` float, hypervolume of the non-dominated feasible set at that point
            against the result's ``ref_point`` (0 while no point dominates it).
        n_points: ``(g,)`` int, size of that non-dominated feasible set.
    """

    nfev: np.ndarray
    hypervolume: np.ndarray
    n_points: np.ndarray


@dataclass(frozen=True)
class ParetoResult:
    """A Pareto front: result of :func:`minimize_pareto` and :func:`weighted_sum_front`.

    Attributes:
        X: ``(p, dim)`` decision vectors of the non-dominated feasible set (read-only).
        F: ``(p, k)`` their objective values, sorted by the first objective (then the next...);
            no two rows equal.
        hypervolume: hypervolume of ``F`` against ``ref_point`` (0.0 for an empty front).
        ref_point: ``(k,)`` reference point of every hypervolume in this result.
        ref_point_given: ``True`` when the caller gave ``ref_point``; ``False`` when it was
            derived from the front by :func:`default_ref_point` (then hypervolumes of two
            results are not comparable: pass the same ``ref_point`` to compare).
        nfev: objective evaluations spent (``<= max_fes``).
        n_gen: generations, the initial population included (weighted sums: summed over runs).
        history: :class:`ParetoHistory`.
        algorithm: ``"nsga2"``, ``"nsga3"``, ``"smsemoa"`` or ``"weighted-sum/<name>"``.
        seed: the seed of the run (same seed, same bytes).
        pop_size: population size (per run for weighted sums).
        weights: ``(r, k)`` weight vectors of a weighted-sum front in run order, else ``None``.
        success: ``True`` when the front is not empty.
        message: why the run stopped (and what went wrong when ``success`` is ``False``).
    """

    X: np.ndarray
    F: np.ndarray
    hypervolume: float
    ref_point: np.ndarray
    ref_point_given: bool
    nfev: int
    n_gen: int
    history: ParetoHistory
    algorithm: str
    seed: int
    pop_size: int
    weights: np.ndarray | None = None
    success: bool = True
    message: str = ""

    @property
    def n_obj(self) -> int:
        """Number of objectives ``k``."""
        return int(self.F.shape[1])

    @property
    def n_points(self) -> int:
        """Number of front points ``p``."""
        return int(self.F.shape[0])

    def knee(self) -> int:
        """Row index of the knee point of the front (rule: :func:`knee_index`).

        ``result.X[result.knee()]`` is the compromise decision vector.

        Raises:
            planner.errors.InputError: the front is empty.
        """
        return knee_index(self.F)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form for JSON reports (lists, floats, ints, strings)."""
        return {
            "algorithm": self.algorithm,
            "seed": self.seed,
            "pop_size": self.pop_size,
            "nfev": self.nfev,
            "n_gen": self.n_gen,
            "hypervolume": self.hypervolume,
            "ref_point": self.ref_point.tolist(),
            "ref_point_given": self.ref_point_given,
            "knee": self.knee() if self.n_points else None,
            "X": self.X.tolist(),
            "F": self.F.tolist(),
            "weights": None if self.weights is None else self.weights.tolist(),
            "history": {
                "nfev": self.history.nfev.tolist(),
                "hypervolume": self.history.hypervolume.tolist(),
                "n_points": self.history.n_points.tolist(),
            },
            "success": self.success,
            "message": self.message,
        }


# -- utilities -------------------------------------------------------------------------------
def _as_front(F: Any, name: str = "F") -> np.ndarray:
    try:
        A = np.asarray(F, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a (p, k) array of numbers, got {F!r}") from exc
    if A.ndim != 2:
        raise InputError(f"{name} must be a (p, k) array, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        i, j = np.argwhere(~np.isfinite(A))[0]
        raise InputError(f"{name}[{i}, {j}] = {A[i, j]}; objective values must be finite")
    return A


def non_dominated(F: Any) -> np.ndarray:
    """Mask of the rows of ``F`` that no other row dominates (minimisation).

    Row ``a`` dominates row ``b`` when ``a <= b`` in every objective and ``a < b`` in at least
    one. Equal rows do not dominate each other: all copies are kept.

    Args:
        F: ``(m, k)`` finite objective values.

    Returns:
        ``(m,)`` bool mask, ``True`` for the non-dominated rows.
    """
    A = _as_front(F) + 0.0  # -0.0 -> 0.0: equal values, equal bytes
    m, k = A.shape
    if m == 0:
        return np.zeros(0, dtype=bool)
    # On distinct rows in lexicographic order a row can only be dominated by an earlier one,
    # and (distinct rows) "dominates" is just "<= in every objective".
    U, inv = np.unique(A, axis=0, return_inverse=True)
    order = np.lexsort(U.T[::-1])
    S = U[order]
    if k == 1:
        keep = np.arange(S.shape[0]) == 0
    elif k == 2:
        prev = np.concatenate([[np.inf], np.minimum.accumulate(S[:, 1])[:-1]])
        keep = S[:, 1] < prev
    else:
        keep = np.zeros(S.shape[0], dtype=bool)
        front = np.empty((0, k))
        chunk = 256
        for s in range(0, S.shape[0], chunk):
            C = S[s : s + chunk]
            c = C.shape[0]
            dom = np.zeros(c, dtype=bool)
            if front.shape[0]:
                dom |= np.any(np.all(front[None, :, :] <= C[:, None, :], axis=2), axis=1)
            inner = np.all(C[None, :, :] <= C[:, None, :], axis=2)  # [i, j]: row j <= row i
            dom |= np.any(inner & np.tri(c, c, -1, dtype=bool), axis=1)
            keep[s : s + c] = ~dom
            front = np.vstack([front, C[~dom]])
    keep_u = np.empty_like(keep)
    keep_u[order] = keep
    return keep_u[inv.reshape(-1)]


def _hv(F: np.ndarray, ref: np.ndarray) -> float:
    """pymoo's hypervolume, 0.0 when no row strictly dominates ``ref``."""
    if F.shape[0] == 0 or not np.any(np.all(F < ref, axis=1)):
        return 0.0
    from pymoo.indicators.hv import HV

    return float(HV(ref_point=ref)(F))


def _check_ref(ref_point: Any, k: int) -> np.ndarray:
    try:
        r = np.asarray(ref_point, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"ref_point must be {k} numbers, got {ref_point!r}") from exc
    if r.shape != (k,):
        raise InputError(f"ref_point must have shape ({k},) for {k} objectives, got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise InputError(f"ref_point must be finite, got {r.tolist()}")
    return r


def _check_dominates(F: np.ndarray, ref: np.ndarray) -> None:
    if F.shape[0] and np.any(np.all(F < ref, axis=1)):
        return
    if F.shape[0] == 0:
        raise InputError(f"ref_point {ref.tolist()}: the front is empty, no hypervolume")
    worse = F >= ref
    raise InputError(
        f"ref_point {ref.tolist()} is dominated by no front point: each of the {F.shape[0]} "
        f"points is >= it in some objective (objective(s) "
        f"{sorted({int(j) + 1 for j in np.nonzero(worse)[1]})}), so the hypervolume is 0; "
        f"expected a point beyond the front's nadir {F.max(axis=0).tolist()}"
    )


def hypervolume(F: Any, ref_point: Any, strict: bool = True) -> float:
    """Hypervolume (pymoo's indicator, exact) of the region ``F`` dominates, up to ``ref_point``.

    Rows that do not strictly dominate ``ref_point`` contribute nothing; dominated rows are
    ignored.

    Args:
        F: ``(p, k)`` finite objective values (minimisation).
        ref_point: ``(k,)`` reference point.
        strict: ``True``: no row strictly dominating ``ref_point`` is an error (a reference
            point below the front is almost always a mistake); ``False``: the hypervolume is
            then 0 (comparisons of several fronts at one fixed reference point).

    Returns:
        The hypervolume, in the product of the objectives' units.

    Raises:
        planner.errors.InputError: bad shapes or values, or (``strict``) no row strictly
            dominates ``ref_point`` (every row is worse than it in some objective).
    """
    A = _as_front(F)
    r = _check_ref(ref_point, A.shape[1])
    if strict:
        _check_dominates(A, r)
    return _hv(A, r)


def _span(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ideal, nadir = F.min(axis=0), F.max(axis=0)
    span = nadir - ideal
    return ideal, nadir, span


def default_ref_point(F: Any) -> np.ndarray:
    """The reference point used when none is given: the nadir plus 10 % of the range.

    ``ref_j = nadir_j + REF_MARGIN * (nadir_j - ideal_j)`` over the front ``F``; an objective
    with zero range gets ``REF_MARGIN * max(|nadir_j|, 1)`` instead, so that every point of the
    front strictly dominates the reference and the extreme points contribute.

    Args:
        F: ``(p, k)`` front, ``p >= 1``.

    Returns:
        ``(k,)`` reference point.
    """
    A = _as_front(F)
    if A.shape[0] == 0:
        raise InputError("default_ref_point needs a front with at least one point, got none")
    _, nadir, span = _span(A)
    span = np.where(span > 0, span, np.maximum(np.abs(nadir), 1.0))
    return nadir + REF_MARGIN * span


def knee_index(F: Any) -> int:
    """Index of the knee of a front: the point farthest below the plane through the extremes.

    Each objective is normalised over the front, ``f'_j = (f_j - ideal_j) / (nadir_j -
    ideal_j)`` (a zero range counts as 1). The knee is the point with the smallest ``sum_j
    f'_j``: the one farthest below the hyperplane ``sum_j f'_j = 1``, which for two objectives
    is the line through the two extreme points of the front (equivalently, the best point for
    equal weights on the normalised objectives). Ties go to the first row. On a concave front
    every point lies above that line and the rule returns an extreme point: there is no knee.

    Args:
        F: ``(p, k)`` front, ``p >= 1``.

    Returns:
        Row index into ``F``.

    Raises:
        planner.errors.InputError: empty or malformed ``F``.
    """
    A = _as_front(F)
    if A.shape[0] == 0:
        raise InputError("the front is empty: no knee point")
    ideal, _, span = _span(A)
    span = np.where(span > 0, span, 1.0)
    return int(np.argmin(((A - ideal) / span).sum(axis=1)))


def simplex_lattice(k: int, n_partitions: int) -> np.ndarray:
    """Das-Dennis simplex-lattice weights: all ``w >= 0``, ``sum w = 1``, ``w * H`` integer.

    Args:
        k: number of objectives (>= 2). n_partitions: ``H`` (>= 1).

    Returns:
        ``(C(H + k - 1, k - 1), k)`` weights, corners first (``e_1 .. e_k``), then the others in
        pymoo's lattice order.
    """
    from pymoo.util.ref_dirs import get_reference_directions

    W = np.asarray(get_reference_directions("das-dennis", k, n_partitions=n_partitions), float)
    corner = np.isclose(W.max(axis=1), 1.0)
    corners = W[corner][np.argsort(np.argmax(W[corner], axis=1))]
    return np.vstack([corners, W[~corner]])


def _lattice_partitions(k: int, n_max: int) -> int:
    """Largest ``H >= 1`` whose lattice has at most ``n_max`` points (at least 1)."""
    h = 1
    while math.comb(h + 1 + k - 1, k - 1) <= n_max:
        h += 1
    return h


# -- evaluation ------------------------------------------------------------------------------
class _Evaluator:
    """Validated, counted evaluation of the objectives and the constraint on ``(m, dim)``."""

    def __init__(self, objectives: Objectives, constraint: Constraint | None, dim: int) -> None:
        if callable(objectives):
            self._single = objectives
            self._many: list[Callable[[np.ndarray], np.ndarray]] | None = None
            self.k: int | None = None
        else:
            try:
                many = list(objectives)  # type: ignore[arg-type]
            except TypeError as exc:
                raise InputError(
                    "objectives must be a callable (m, dim) -> (m, k) or a sequence of "
                    f"callables (m, dim) -> (m,), got {objectives!r}"
                ) from exc
            for j, f in enumerate(many):
                if not callable(f):
                    raise InputError(f"objectives[{j}] = {f!r} is not callable")
            if len(many) < 2:
                raise InputError(
                    f"{len(many)} objective(s) given; a Pareto front needs at least 2 "
                    "(for one objective use planner.optimize.minimize())"
                )
            self._single = None
            self._many = many
            self.k = len(many)
        if constraint is not None and not callable(constraint):
            raise InputError(f"constraint must be a callable (m, dim) -> (m,), got {constraint!r}")
        self._constraint = constraint
        self.dim = dim
        self.nfev = 0

    @staticmethod
    def _call(f: Callable[[np.ndarray], np.ndarray], X: np.ndarray, what: str) -> np.ndarray:
        try:
            return np.asarray(f(X), dtype=float)
        except (TypeError, ValueError) as exc:
            raise OptimizerError(f"{what} failed on a {X.shape} array: {exc}") from exc

    def __call__(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F (m, k)`` and violation ``V (m,)`` (zeros without a constraint) of ``X (m, dim)``."""
        m = X.shape[0]
        if self._many is not None:
            cols = []
            for j, f in enumerate(self._many):
                v = self._call(f, X, f"objectives[{j}]")
                if v.size != m or v.ndim > 2:
                    raise OptimizerError(
                        f"objectives[{j}] returned shape {v.shape} for {m} points; expected ({m},)"
                    )
                cols.append(v.reshape(m))
            F = np.stack(cols, axis=1)
        else:
            F = self._call(self._single, X, "objectives")  # type: ignore[arg-type]
            if F.ndim != 2 or F.shape[0] != m:
                raise OptimizerError(
                    f"objectives returned shape {F.shape} for {m} points; expected ({m}, k) "
                    "with k >= 2 objectives"
                )
            if F.shape[1] < 2:
                raise OptimizerError(
                    f"objectives returned {F.shape[1]} objective(s); a Pareto front needs at "
                    "least 2 (for one objective use planner.optimize.minimize())"
                )
            if self.k is None:
                self.k = int(F.shape[1])
            elif F.shape[1] != self.k:
                raise OptimizerError(
                    f"objectives returned shape {F.shape}; earlier calls gave {self.k} "
                    "objectives"
                )
        if self._constraint is not None:
            V = self._call(self._constraint, X, "constraint")
            if V.size != m or V.ndim > 2:
                raise OptimizerError(
                    f"constraint returned shape {V.shape} for {m} points; expected ({m},)"
                )
            V = V.reshape(m)
            if np.isnan(V).any():
                i = int(np.argmax(np.isnan(V)))
                raise OptimizerError(
                    f"constraint returned NaN at row {i} (x = {X[i].tolist()}); expected a "
                    "violation (> 0 infeasible)"
                )
        else:
            V = np.zeros(m)
        bad = ~np.isfinite(F)
        if bad.any():
            # Infeasible rows may have undefined objectives; feasible rows may not.
            rows = np.nonzero(bad.any(axis=1) & ~(V > 0))[0]
            if rows.size:
                i = int(rows[0])
                j = int(np.argmax(bad[i]))
                raise OptimizerError(
                    f"objective {j + 1} returned {F[i, j]} at row {i} (x = {X[i].tolist()}); "
                    "objective values must be finite (mark infeasible points with constraint=)"
                )
            F = np.where(bad, np.inf, F)
        self.nfev += m
        return F, V


def _common_args(
    bounds: Any, max_fes: Any, seed: Any
) -> tuple[np.ndarray, np.ndarray, int, int]:
    lb, ub = _validate_bounds(bounds)
    fes = _validate_int("max_fes", max_fes, 1)
    if fes is None:
        fes = DEFAULT_MAX_FES
    if fes > MAX_BUDGET:
        raise OptimizerError(f"max_fes must be at most {MAX_BUDGET:,}, got {max_fes!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise OptimizerError(f"seed must be a non-negative integer, got {seed!r}")
    return lb, ub, fes, int(seed)


def _finish_front(
    X: np.ndarray, F: np.ndarray, V: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Feasible, non-dominated, unique-in-F rows, sorted by F lexicographically."""
    ok = (V <= 0) & np.all(np.isfinite(F), axis=1)
    X, F = X[ok], F[ok]
    if F.shape[0] == 0:
        return X, F
    nd = non_dominated(F)
    X, F = X[nd], F[nd]
    _, first = np.unique(F, axis=0, return_index=True)
    first = np.sort(first)
    X, F = X[first], F[first]
    order = np.lexsort(F.T[::-1])
    return X[order], F[order]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _result(
    X: np.ndarray,
    F: np.ndarray,
    dim: int,
    k: int,
    ref_point: Any,
    strict: bool,
    fronts: list[np.ndarray],
    nfevs: list[int],
    **fields: Any,
) -> ParetoResult:
    if ref_point is not None:
        ref = _check_ref(ref_point, k)
        if strict:
            _check_dominates(F, ref)
        given = True
    elif F.shape[0]:
        ref, given = default_ref_point(F), False
    else:
        ref, given = np.full(k, np.nan), False
    hv = _hv(F, ref) if F.shape[0] else 0.0
    hist = ParetoHistory(
        nfev=_frozen(np.asarray(nfevs, dtype=np.int64)),
        hypervolume=_frozen(np.array([_hv(f, ref) if f.shape[0] else 0.0 for f in fronts])),
        n_points=_frozen(np.array([f.shape[0] for f in fronts], dtype=np.int64)),
    )
    return ParetoResult(
        X=_frozen(X.reshape(-1, dim)),
        F=_frozen(F.reshape(-1, k)),
        hypervolume=float(hv),
        ref_point=_frozen(ref),
        ref_point_given=given,
        history=hist,
        **fields,
    )


# -- pymoo -----------------------------------------------------------------------------------
def _pymoo_problem(ev: _Evaluator, lb: np.ndarray, ub: np.ndarray, k: int, first: tuple):
    """A vectorised pymoo Problem over ``ev``; the first call may be served from ``first``."""
    from pymoo.core.problem import Problem

    class _Vectorised(Problem):
        def __init__(self) -> None:
            super().__init__(
                n_var=lb.shape[0], n_obj=k, n_ieq_constr=1, xl=lb, xu=ub, elementwise=False
            )
            self._first: tuple | None = first

        def _evaluate(self, x: np.ndarray, out: dict, *args: Any, **kwargs: Any) -> None:
            cached, self._first = self._first, None
            if cached is not None and cached[0].shape == x.shape and np.array_equal(cached[0], x):
                F, V = cached[1], cached[2]
            else:
                F, V = ev(np.ascontiguousarray(x, dtype=float))
            out["F"] = F
            out["G"] = V[:, None]

    return _Vectorised()


def _pymoo_algorithm(name: str, k: int, pop: int, X0: np.ndarray, n_partitions: int | None):
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(pop_size=pop, sampling=X0, eliminate_duplicates=True), None
    if name == "smsemoa":
        from pymoo.algorithms.moo.sms import SMSEMOA

        return SMSEMOA(pop_size=pop, sampling=X0, eliminate_duplicates=True), None
    from pymoo.algorithms.moo.nsga3 import NSGA3

    h = n_partitions if n_partitions is not None else _lattice_partitions(k, pop)
    ref_dirs = simplex_lattice(k, h)
    if ref_dirs.shape[0] > pop:
        raise OptimizerError(
            f"n_partitions={h} gives {ref_dirs.shape[0]} reference directions for {k} "
            f"objectives, more than pop_size={pop}; lower n_partitions or raise pop_size"
        )
    return NSGA3(ref_dirs=ref_dirs, pop_size=pop, sampling=X0, eliminate_duplicates=True), h


def minimize_pareto(
    objectives: Objectives,
    bounds: Any,
    algorithm: str | None = None,
    pop_size: int | None = None,
    max_fes: int | None = None,
    seed: int = 0,
    constraint: Constraint | None = None,
    ref_point: Any = None,
    n_partitions: int | None = None,
    strict: bool = True,
) -> ParetoResult:
    """Approximate the Pareto front of ``k >= 2`` vectorised objectives inside a box (pymoo).

    Args:
        objectives: one callable ``(m, dim) -> (m, k)``, or a sequence of ``k`` callables
            ``(m, dim) -> (m,)``. Each call gets a whole population. Values must be finite
            except in rows that ``constraint`` marks infeasible.
        bounds: ``(dim, 2)`` finite (lower, upper), lower < upper (as for :func:`minimize`).
        algorithm: ``"nsga2"``, ``"nsga3"`` or ``"smsemoa"``; ``None``: NSGA-II for two
            objectives, NSGA-III for three or more.
        pop_size: population size (>= 4); ``None``: :data:`DEFAULT_POP_SIZE` (100). The front
            has at most ``pop_size`` points.
        max_fes: evaluation budget, never exceeded (the last batch of offspring is cut to
            fit); ``None``: 15,000. Must be >= ``pop_size``.
        seed: non-negative integer; the same seed gives the same result, byte for byte.
        constraint: optional ``(m, dim) -> (m,)`` violation, ``> 0`` infeasible (pymoo's
            ``G``); infeasible points are never in the front.
        ref_point: ``(k,)`` reference point of the hypervolumes; ``None``:
            :func:`default_ref_point` of the final front (``ref_point_given`` is then False).
        n_partitions: NSGA-III only: the Das-Dennis lattice ``H`` of its reference directions;
            ``None``: the largest lattice with at most ``pop_size`` directions (k = 3: H = 12,
            91 directions for a population of 100).
        strict: as for :func:`hypervolume`: ``True`` raises when no front point dominates a
            given ``ref_point``; ``False`` reports hypervolume 0 instead.

    Returns:
        :class:`ParetoResult`: the non-dominated feasible set of the final population.

    Raises:
        planner.errors.OptimizerError: bad bounds, budget, population, algorithm; objectives
            of the wrong shape or non-finite; fewer than two objectives.
        planner.errors.InputError: ``ref_point`` of the wrong shape, or (``strict``) dominated
            by no point of the final front.
    """
    lb, ub, fes, seed = _common_args(bounds, max_fes, seed)
    dim = lb.shape[0]
    if algorithm is not None and algorithm not in PARETO_ALGORITHMS:
        hint = " (that is a single-objective method: see weighted_sum_front)" if (
            algorithm in ALGORITHMS) else ""
        raise OptimizerError(
            f"unknown algorithm {algorithm!r}{hint}; expected one of {list(PARETO_ALGORITHMS)}"
        )
    pop = _validate_int("pop_size", pop_size, 4)
    pop = DEFAULT_POP_SIZE if pop is None else pop
    if pop > MAX_POP_SIZE:
        raise OptimizerError(f"pop_size must be at most {MAX_POP_SIZE}, got {pop_size!r}")
    if fes < pop:
        raise OptimizerError(
            f"max_fes={fes} is smaller than pop_size={pop}: the initial population alone "
            "needs pop_size evaluations"
        )
    n_part = _validate_int("n_partitions", n_partitions, 1)
    if n_part is not None and algorithm not in (None, "nsga3"):
        raise OptimizerError(f"n_partitions is an NSGA-III option, not one of {algorithm!r}")
    ev = _Evaluator(objectives, constraint, dim)
    if ev.k is not None and ref_point is not None:
        _check_ref(ref_point, ev.k)

    from pymoo.core.termination import NoTermination

    init_seq, algo_seq = np.random.SeedSequence(seed).spawn(2)
    X0 = lb + np.random.default_rng(init_seq).random((pop, dim)) * (ub - lb)
    F0, V0 = ev(X0)
    k = int(F0.shape[1])
    if ref_point is not None:
        _check_ref(ref_point, k)
    name = algorithm or ("nsga2" if k == 2 else "nsga3")
    if n_part is not None and name != "nsga3":
        raise OptimizerError(f"n_partitions is an NSGA-III option, not one of {name!r}")
    algo, _ = _pymoo_algorithm(name, k, pop, X0, n_part)
    problem = _pymoo_problem(ev, lb, ub, k, (X0, F0, V0))
    algo.setup(
        problem,
        termination=NoTermination(),
        seed=int(algo_seq.generate_state(1)[0]),
        verbose=False,
    )
    fronts: list[np.ndarray] = []
    nfevs: list[int] = []
    message = f"evaluation budget reached ({fes} of {fes})"
    while True:
        off = algo.ask()
        if off is None or len(off) == 0:
            message = f"stopped after {ev.nfev} of {fes} evaluations: no new offspring"
            break
        left = fes - ev.nfev
        if len(off) > left:
            off = off[:left]
        algo.evaluator.eval(problem, off, algorithm=algo)
        algo.tell(infills=off)
        P = algo.pop
        _, Fg = _finish_front(P.get("X"), P.get("F"), P.get("CV")[:, 0])
        fronts.append(Fg)
        nfevs.append(ev.nfev)
        if ev.nfev >= fes:
            break
    P = algo.pop
    X, F = _finish_front(P.get("X"), P.get("F"), P.get("CV")[:, 0])
    success = F.shape[0] > 0
    if not success:
        cv = P.get("CV")[:, 0]
        message += f"; no feasible point found (least violation {float(cv.min()):.6g})"
    return _result(
        X, F, dim, k, ref_point, strict, fronts, nfevs,
        nfev=int(ev.nfev), n_gen=len(fronts), algorithm=name, seed=seed, pop_size=pop,
        weights=None, success=success, message=message,
    )


# -- weighted sums of our optimizers ---------------------------------------------------------
def weighted_sum_front(
    objectives: Objectives,
    bounds: Any,
    algorithm: str = "tfho",
    n_weights: int | None = None,
    max_fes: int | None = None,
    seed: int = 0,
    normalise: str | Any = "payoff",
    constraint: Constraint | None = None,
    ref_point: Any = None,
    pop_size: int = 30,
    points: str = "bests",
    strict: bool = True,
    **options: Any,
) -> ParetoResult:
    """Pareto front from weighted sums: one :func:`minimize` run per weight vector.

    The weights are a simplex lattice, corners first: for two objectives ``n_weights`` evenly
    spaced ``(w, 1 - w)``; for ``k >= 3`` the largest Das-Dennis lattice with at most
    ``n_weights`` points (k = 3: 21 points for H = 5). Run ``r`` minimises the augmented sum
    ``sum_j (w_rj + AUGMENT) f'_j(x)`` (``AUGMENT = 1e-3``: a zero weight would leave an
    objective free and give weakly dominated corner points) with ``max_fes // r_total``
    evaluations (the remainder spread over the first runs, so the whole budget is used), from
    its own seed (``SeedSequence(seed).spawn``). An infeasible row (``constraint > 0``) scores
    ``INFEASIBLE_OFFSET + violation``.

    Args:
        objectives, bounds, constraint, ref_point, strict: as for :func:`minimize_pareto`. A single
            vector callable is first evaluated once at the box centre to learn ``k`` (one
            evaluation of the budget; the point joins the ``"all"`` archive).
        algorithm: one of ours (:data:`planner.optimize.ALGORITHMS`: ``tfho``, ``pso``, ...).
        n_weights: number of weight vectors (>= k); ``None``: 21.
        max_fes: the TOTAL evaluation budget over all runs (default 15,000).
        seed: non-negative integer.
        normalise: ``"payoff"`` (default): the corner runs (one objective each) come first,
            normalised by the range of their own initial population; their bests give the
            payoff table, then ``f'_j = (f_j - ideal_j) / (nadir_j - ideal_j)`` with ideal =
            the table's minima, nadir = its maxima (a zero range counts as 1); ``"none"``: raw
            objectives; or a ``(2, k)`` array ``[ideal, nadir]``.
        pop_size: population size of each run (each run needs >= pop_size evaluations).
        points: ``"bests"`` (default): the front is the non-dominated set of the runs' best
            points, what a weighted-sum method returns (at most one point per weight);
            ``"all"``: of every feasible point evaluated, an archive that also keeps points
            the runs passed on the way (more points, but no longer the method's answer).
        **options: options of ``algorithm`` (see docs/optimizers.md).

    Returns:
        :class:`ParetoResult` with ``algorithm = "weighted-sum/<name>"``, ``weights`` the
        weight vectors in run order, one history entry per run.

    Raises:
        planner.errors.OptimizerError / InputError: as :func:`minimize_pareto`, and a share
            below ``pop_size``, ``n_weights < k``, a bad ``normalise`` or ``points``.
    """
    lb, ub, fes, seed = _common_args(bounds, max_fes, seed)
    dim = lb.shape[0]
    if algorithm not in ALGORITHMS:
        hint = " (a pymoo method: use minimize_pareto)" if algorithm in PARETO_ALGORITHMS else ""
        raise OptimizerError(
            f"unknown algorithm {algorithm!r}{hint}; expected one of {sorted(ALGORITHMS)}"
        )
    nw = _validate_int("n_weights", n_weights, 2)
    nw = DEFAULT_N_WEIGHTS if nw is None else nw
    if points not in ("bests", "all"):
        raise OptimizerError(f"points={points!r} is invalid; expected 'bests' or 'all'")
    if isinstance(normalise, str) and normalise not in ("payoff", "none"):
        raise OptimizerError(
            f"normalise={normalise!r} is invalid; expected 'payoff', 'none' or a (2, k) "
            "array [ideal, nadir]"
        )
    ev = _Evaluator(objectives, constraint, dim)
    # every evaluated batch since the last merge; arch_*: feasible non-dominated set of all
    pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    arch_X, arch_F = np.empty((0, dim)), None
    budget = fes
    if ev.k is None:
        xc = 0.5 * (lb + ub)[None, :]
        Fc, Vc = ev(xc)
        pending.append((xc, Fc, Vc))
        budget -= 1
    k = int(ev.k)  # type: ignore[arg-type]
    if ref_point is not None:
        _check_ref(ref_point, k)
    if nw < k:
        raise OptimizerError(
            f"n_weights={nw} is fewer than the {k} objectives (the lattice corners)"
        )
    W = simplex_lattice(k, nw - 1 if k == 2 else _lattice_partitions(k, nw))
    if not isinstance(normalise, str):
        try:
            box = np.asarray(normalise, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"normalise must be 'payoff', 'none' or (2, {k}) numbers, got "
                             f"{normalise!r}") from exc
        if box.shape != (2, k) or not np.all(np.isfinite(box)) or np.any(box[1] <= box[0]):
            raise InputError(
                f"normalise as an array must be (2, {k}) finite [ideal, nadir] with nadir > "
                f"ideal, got {box.tolist()}"
            )
    r_total = W.shape[0]
    share, extra = divmod(budget, r_total)
    if share < pop_size:
        raise OptimizerError(
            f"max_fes={fes} over {r_total} weight vectors gives {share} evaluations per run, "
            f"fewer than pop_size={pop_size}; raise max_fes or lower n_weights / pop_size"
        )
    seqs = np.random.SeedSequence(seed).spawn(r_total)
    bests_X: list[np.ndarray] = []
    bests_F: list[np.ndarray] = []
    bests_V: list[np.ndarray] = []
    fronts: list[np.ndarray] = []
    nfevs: list[int] = []
    n_gen = 0
    ideal, scale = np.zeros(k), np.ones(k)
    if normalise == "none":
        pass
    elif not isinstance(normalise, str):
        ideal, scale = box[0], box[1] - box[0]
    for r in range(r_total):
        w = W[r]
        corner = normalise == "payoff" and r < k
        if normalise == "payoff" and r == k:
            # payoff table from the corner runs' bests (feasible ones; else all feasible seen)
            T = np.array([f for f, v in zip(bests_F, bests_V, strict=True) if v <= 0])
            if T.shape[0] == 0:
                T = arch_F
            if T.shape[0]:
                ideal, nadir = T.min(axis=0), T.max(axis=0)
                span = nadir - ideal
                scale = np.where(span > 0, span, 1.0)
        state = {"val": math.inf, "x": None, "f": None, "v": 0.0, "box": None}
        if not corner:
            state["box"] = (ideal, scale)

        def scalar(X: np.ndarray, w=w, state=state) -> np.ndarray:
            F, V = ev(X)
            pending.append((X.copy(), F, V))
            if state["box"] is None:
                # a payoff corner: no table yet; normalise by this run's first batch
                ok = (V <= 0) & np.all(np.isfinite(F), axis=1)
                Fi = F[ok] if ok.any() else np.zeros((1, k))
                span = Fi.max(axis=0) - Fi.min(axis=0)
                state["box"] = (Fi.min(axis=0), np.where(span > 0, span, 1.0))
            lo, sc = state["box"]
            s = ((F - lo) / sc) @ (w + AUGMENT)
            s = np.where(V > 0, INFEASIBLE_OFFSET + V, s)
            i = int(np.argmin(s))
            if s[i] < state["val"]:
                state.update(val=float(s[i]), x=X[i].copy(), f=F[i].copy(), v=float(V[i]))
            return s

        try:
            res = minimize(
                scalar, np.column_stack([lb, ub]), algorithm, pop_size=pop_size,
                max_fes=share + (1 if r < extra else 0), seed=np.random.default_rng(seqs[r]),
                **options,
            )
        except OptimizerError as exc:
            if isinstance(exc.__cause__, OptimizerError):
                raise exc.__cause__ from None  # our own message, not minimize()'s wrapper
            raise
        n_gen += res.nit + 1
        if state["x"] is not None:
            bests_X.append(state["x"])
            bests_F.append(state["f"])
            bests_V.append(state["v"])
        if arch_F is None:
            arch_F = np.empty((0, k))
        arch_X, arch_F = _finish_front(
            np.vstack([arch_X] + [b[0] for b in pending]),
            np.vstack([arch_F] + [b[1] for b in pending]),
            np.concatenate([np.zeros(arch_F.shape[0])] + [b[2] for b in pending]),
        )
        pending.clear()
        if points == "bests":
            X, F = _finish_front(
                np.array(bests_X).reshape(-1, dim), np.array(bests_F).reshape(-1, k),
                np.array(bests_V),
            )
        else:
            X, F = arch_X, arch_F
        fronts.append(F)
        nfevs.append(ev.nfev)
    success = F.shape[0] > 0
    message = f"evaluation budget reached ({ev.nfev} of {fes}) over {r_total} weight vectors"
    if not success:
        message += "; no feasible point found"
    return _result(
        X, F, dim, k, ref_point, strict, fronts, nfevs,
        nfev=int(ev.nfev), n_gen=n_gen, algorithm=f"weighted-sum/{algorithm}", seed=seed,
        pop_size=pop_size, weights=_frozen(W.copy()), success=success, message=message,
    )


__all__ = [
    "AUGMENT",
    "DEFAULT_N_WEIGHTS",
    "DEFAULT_POP_SIZE",
    "INFEASIBLE_OFFSET",
    "PARETO_ALGORITHMS",
    "REF_MARGIN",
    "ParetoHistory",
    "ParetoResult",
    "default_ref_point",
    "hypervolume",
    "knee_index",
    "minimize_pareto",
    "non_dominated",
    "simplex_lattice",
    "weighted_sum_front",
]
