"""The optimizer interface: one call, one result.

:func:`minimize` validates the problem, builds a :class:`Problem` (the evaluation wrapper that
counts evaluations, enforces the budget exactly and records the convergence history) and hands it
to the algorithm registered under the given name. An algorithm is one module that defines a
function ``run(problem, rng, **options) -> None`` and registers it with :func:`register`; it
loops ``while problem.running():`` and calls ``problem.evaluate(X)`` and
``problem.end_iteration()``. Algorithms know nothing about trajectories: the objective is any
function of an ``(m, dim)`` array returning ``m`` values.

Budget semantics (documented in ``docs/optimizers.md``):

- ``max_fes`` counts objective evaluations (the initial population included). It is never
  exceeded: the last batch is cut, the rows beyond the budget are not evaluated and get ``+inf``.
- ``max_iter`` counts generations after the initial population.
- With both, the run stops at whichever comes first. With neither, ``max_fes = 15000``.
- Schedules that depend on progress (GWO's ``a``, PSO's inertia, TFHO's phases) use
  :meth:`Problem.progress`: the fraction of the budget spent, ``max(nfev / max_fes,
  nit / max_iter)`` over the budgets that are set.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import OptimizerError

Objective = Callable[[np.ndarray], np.ndarray]

#: Budget used when neither ``max_fes`` nor ``max_iter`` is given.
DEFAULT_MAX_FES = 15000

#: Largest accepted population size.
MAX_POP_SIZE = 1_000_000
#: Largest evaluation / generation budget accepted (a typo like 1e300 would run forever).
MAX_BUDGET = 10_000_000_000


@dataclass(frozen=True)
class History:
    """Convergence history, one entry per generation (entry 0 = the initial population).

    Attributes:
        nfev: ``(k,)`` int, evaluations spent at the end of each generation.
        best: ``(k,)`` float, best objective value found so far at that point.
    """

    nfev: np.ndarray
    best: np.ndarray

    def best_at(self, fes: np.ndarray | float) -> np.ndarray:
        """Best-so-far value after ``fes`` evaluations (step function; ``+inf`` before any)."""
        idx = np.searchsorted(self.nfev, np.asarray(fes), side="right") - 1
        out = np.where(idx >= 0, self.best[np.clip(idx, 0, None)], np.inf)
        return out


@dataclass
class OptimizeResult:
    """Result of :func:`minimize` (scipy-like).

    Attributes:
        x: ``(dim,)`` best point found.
        fun: objective value at ``x``.
        nfev: number of objective evaluations spent (``<= max_fes``).
        nit: number of generations after the initial population.
        history: :class:`History` of the best-so-far value per generation.
        algorithm: registry name of the algorithm.
        options: the algorithm options actually used (defaults filled in).
        success: ``True`` when the run ended on its budget with a finite best value.
        message: why the run stopped.
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: History
    algorithm: str
    options: dict[str, Any]
    success: bool = True
    message: str = ""


@dataclass(frozen=True)
class Algorithm:
    """A registered algorithm: its ``run`` function and its default options."""

    name: str
    run: Callable[..., None]
    defaults: dict[str, Any]
    summary: str


#: name -> :class:`Algorithm`; filled by the algorithm modules through :func:`register`.
ALGORITHMS: dict[str, Algorithm] = {}


def register(name: str, defaults: dict[str, Any] | None = None, summary: str = ""):
    """Decorator registering ``run(problem, rng, **options)`` under ``name``."""

    def deco(fn: Callable[..., None]) -> Callable[..., None]:
        ALGORITHMS[name] = Algorithm(name, fn, dict(defaults or {}), summary or (fn.__doc__ or ""))
        return fn

    return deco


class Problem:
    """Evaluation wrapper handed to an algorithm.

    Attributes:
        lb, ub: ``(dim,)`` bounds; ``span = ub - lb``.
        dim: number of variables. pop_size: population size.
        max_fes, max_iter: the budgets (``None`` when not set).
        nfev, nit: evaluations and generations spent so far.
        best_x, best_f: best point and value seen so far.
    """

    def __init__(
        self,
        objective: Objective,
        lb: np.ndarray,
        ub: np.ndarray,
        pop_size: int,
        max_fes: int | None,
        max_iter: int | None,
    ) -> None:
        self._objective = objective
        self.lb = lb
        self.ub = ub
        self.span = ub - lb
        self.dim = lb.shape[0]
        self.pop_size = pop_size
        self.max_fes = max_fes
        self.max_iter = max_iter
        self.nfev = 0
        self.nit = 0
        self.best_x = 0.5 * (lb + ub)
        self.best_f = math.inf
        self._hist_nfev: list[int] = []
        self._hist_best: list[float] = []

    # -- budget ----------------------------------------------------------------------------
    def remaining(self) -> int:
        """Evaluations left (a large number when ``max_fes`` is not set)."""
        return (self.max_fes - self.nfev) if self.max_fes is not None else 1 << 62

    def running(self) -> bool:
        """``True`` while neither budget is exhausted (test at the top of each generation)."""
        if self.max_fes is not None and self.nfev >= self.max_fes:
            return False
        return not (self.max_iter is not None and self.nit >= self.max_iter)

    def progress(self) -> float:
        """Fraction of the budget spent, in [0, 1]: ``max(nfev/max_fes, nit/max_iter)``."""
        p = 0.0
        if self.max_fes is not None:
            p = self.nfev / self.max_fes
        if self.max_iter is not None:
            p = max(p, self.nit / self.max_iter)
        return min(p, 1.0)

    def total_fes(self) -> float:
        """The evaluation budget used by FEs-based schedules (TFHO's ``MaxFEs``).

        ``max_fes`` when set; with only ``max_iter``, the estimate ``nfev / progress()``
        (evaluations so far extrapolated over the iteration budget), so that ``FEs / MaxFEs``
        equals the iteration fraction.
        """
        if self.max_fes is not None:
            if self.max_iter is None:
                return float(self.max_fes)
            p = self.progress()
            return float(self.max_fes) if p <= 0 else min(float(self.max_fes), self.nfev / p)
        p = self.progress()
        return math.inf if p <= 0 else self.nfev / p

    # -- evaluation ------------------------------------------------------------------------
    def clip(self, X: np.ndarray) -> np.ndarray:
        """Clip ``(m, dim)`` positions into the bounds (in place, returned)."""
        np.maximum(X, self.lb, out=X)
        return np.minimum(X, self.ub, out=X)

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Evaluate ``(m, dim)`` positions; return ``(m,)`` values.

        Counts evaluations; rows beyond ``max_fes`` are not evaluated and get ``+inf``;
        NaN/inf values count as the worst possible (``+inf``). Updates the best-so-far.
        """
        m = X.shape[0]
        k = m if self.max_fes is None else min(m, self.max_fes - self.nfev)
        if k <= 0:
            return np.full(m, np.inf)
        Xe = X if k == m else X[:k]
        try:
            out = self._objective(Xe)
        except (TypeError, ValueError) as exc:
            raise OptimizerError(f"objective failed on a ({k}, {self.dim}) array: {exc}") from exc
        val = _objective_values(out, k, self.dim)
        i = int(val.argmin())
        vi = float(val[i])
        if not math.isfinite(vi) or not math.isfinite(float(val.sum())):
            # NaN / -inf / +inf somewhere (or an overflowing sum): NaN and inf become +inf.
            val = np.where(np.isfinite(val), val, np.inf)
            i = int(val.argmin())
            vi = float(val[i])
        self.nfev += k
        if vi < self.best_f:
            self.best_f = vi
            self.best_x = Xe[i].copy()
        if k == m:
            return val
        f = np.full(m, np.inf)
        f[:k] = val
        return f

    def end_iteration(self, initial: bool = False) -> None:
        """Record the history entry of the generation just finished (``initial``: generation 0)."""
        if not initial:
            self.nit += 1
        self._hist_nfev.append(self.nfev)
        self._hist_best.append(self.best_f)

    def history(self) -> History:
        return History(
            np.asarray(self._hist_nfev, dtype=np.int64), np.asarray(self._hist_best, dtype=float)
        )


def _describe(out: Any) -> str:
    """What an objective returned, for error messages."""
    if out is None:
        return "None"
    if isinstance(out, np.ndarray):
        return f"an array of shape {out.shape} and dtype {out.dtype}"
    if isinstance(out, (bool, int, float, complex, np.generic)):
        return f"a scalar {type(out).__name__} ({out!r})"
    if isinstance(out, (list, tuple)):
        return f"a {type(out).__name__} of length {len(out)}"
    return f"a {type(out).__name__}"


def _objective_values(out: Any, k: int, dim: int) -> np.ndarray:
    """The ``(k,)`` float values of an objective's output; OptimizerError naming what it returned.

    Accepted: anything numpy turns into ``k`` real numbers of shape ``(k,)`` or ``(k, 1)``.
    """
    expected = f"expected {k} values, an array of shape ({k},), for the ({k}, {dim}) input"
    if out is None or np.isscalar(out) or (isinstance(out, np.ndarray) and out.ndim == 0):
        raise OptimizerError(
            f"objective returned {_describe(out)}; {expected} (objectives are vectorised: "
            "one value per row)"
        )
    try:
        val = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OptimizerError(
            f"objective returned {_describe(out)} that is not numeric ({exc}); {expected}"
        ) from None
    if val.shape == (k, 1):
        val = val.reshape(k)
    if val.shape != (k,):
        raise OptimizerError(f"objective returned {_describe(out)}; {expected}")
    return val


#: Largest |bound| accepted: the algorithms square and sum positions (distances), which would
#: overflow to inf beyond about 1e154; 1e100 leaves room for any dimension.
MAX_ABS_BOUND = 1e100


def _validate_bounds(bounds: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        b = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OptimizerError(f"bounds must be a (dim, 2) array of numbers, got {bounds!r}") from exc
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise OptimizerError(f"bounds must have shape (dim, 2), got shape {b.shape}")
    if not np.all(np.isfinite(b)):
        i = int(np.argwhere(~np.isfinite(b))[0][0])
        raise OptimizerError(f"bounds must be finite, got row {i}: {b[i].tolist()}")
    big = np.argwhere(np.abs(b) > MAX_ABS_BOUND)
    if big.size:
        i = int(big[0][0])
        raise OptimizerError(
            f"bounds row {i}: {b[i].tolist()} is beyond +-{MAX_ABS_BOUND:g}; such boxes overflow "
            "the algorithms' arithmetic (widths, squared distances): rescale the variables"
        )
    bad = np.nonzero(b[:, 0] >= b[:, 1])[0]
    if bad.size:
        i = int(bad[0])
        raise OptimizerError(
            f"bounds row {i}: lower {b[i, 0]} must be < upper {b[i, 1]}"
        )
    return b[:, 0].copy(), b[:, 1].copy()


def _validate_int(name: str, value: Any, minimum: int) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise OptimizerError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise OptimizerError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def minimize(
    objective: Objective,
    bounds: Any,
    algorithm: str = "tfho",
    pop_size: int = 30,
    max_fes: int | None = None,
    max_iter: int | None = None,
    seed: int | np.random.Generator | None = None,
    **options: Any,
) -> OptimizeResult:
    """Minimise a vectorised objective inside a box.

    Args:
        objective: ``f(X) -> values`` with ``X`` of shape ``(m, dim)`` and ``m`` values out.
            NaN/inf values count as the worst possible.
        bounds: ``(dim, 2)`` array of finite (lower, upper), lower < upper.
        algorithm: a name in :data:`ALGORITHMS` (``fho``, ``tent-fho``, ``tfho``, ``pso``,
            ``gwo``, ``woa``).
        pop_size: population size N (>= 2; FHO-based algorithms need >= 3).
        max_fes: evaluation budget, never exceeded.
        max_iter: generation budget (generations after the initial population).
        seed: integer seed or a ``numpy.random.Generator``; same seed -> same result.
        **options: algorithm options (see ``docs/optimizers.md``); unknown names are errors.

    Returns:
        :class:`OptimizeResult`.

    Raises:
        planner.errors.OptimizerError: unknown algorithm or option, bad bounds or budgets.
    """
    # Importing the package registers the algorithms.
    import planner.optimize  # noqa: F401

    if algorithm not in ALGORITHMS:
        raise OptimizerError(
            f"unknown algorithm {algorithm!r}; expected one of {sorted(ALGORITHMS)}"
        )
    algo = ALGORITHMS[algorithm]
    lb, ub = _validate_bounds(bounds)
    pop = _validate_int("pop_size", pop_size, 2)
    if pop is None or pop > MAX_POP_SIZE:
        raise OptimizerError(
            f"pop_size must be an integer in [2, {MAX_POP_SIZE}], got {pop_size!r}"
        )
    max_fes = _validate_int("max_fes", max_fes, 1)
    max_iter = _validate_int("max_iter", max_iter, 0)
    for name, value in (("max_fes", max_fes), ("max_iter", max_iter)):
        if value is not None and value > MAX_BUDGET:
            raise OptimizerError(f"{name} must be at most {MAX_BUDGET:,}, got {value!r}")
    if max_fes is None and max_iter is None:
        max_fes = DEFAULT_MAX_FES
    unknown = sorted(set(options) - set(algo.defaults))
    if unknown:
        raise OptimizerError(
            f"unknown option(s) {unknown} for algorithm {algorithm!r}; "
            f"valid options: {sorted(algo.defaults)}"
        )
    opts = {**algo.defaults, **options}
    if isinstance(seed, np.random.Generator):
        rng = seed
    else:
        try:
            rng = np.random.default_rng(seed)
        except (TypeError, ValueError) as exc:
            raise OptimizerError(
                f"seed must be None, a non-negative integer or a numpy Generator, got {seed!r}"
            ) from exc
    problem = Problem(objective, lb, ub, pop, max_fes, max_iter)
    algo.run(problem, rng, **opts)
    if not problem._hist_nfev:
        problem.end_iteration(initial=True)
    finite = math.isfinite(problem.best_f)
    if max_fes is not None and problem.nfev >= max_fes:
        msg = f"evaluation budget reached ({problem.nfev} of {max_fes})"
    else:
        msg = f"iteration budget reached ({problem.nit} of {max_iter})"
    if not finite:
        msg += "; no finite objective value was found"
    return OptimizeResult(
        x=np.asarray(problem.best_x, dtype=float).copy(),
        fun=float(problem.best_f),
        nfev=int(problem.nfev),
        nit=int(problem.nit),
        history=problem.history(),
        algorithm=algorithm,
        options=opts,
        success=finite,
        message=msg,
    )


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """Raise :class:`OptimizerError` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise OptimizerError(f"option {name}={value!r} is invalid; expected one of {choices}")
    return value


def check_number(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> float:
    """Raise :class:`OptimizerError` unless ``value`` is a finite number in ``[lo, hi]``."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise OptimizerError(f"option {name}={value!r} must be a number") from exc
    if not math.isfinite(v) or v < lo or v > hi:
        raise OptimizerError(f"option {name}={value!r} must be a finite number in [{lo}, {hi}]")
    return v


def initial_population(problem: Problem, rng: np.random.Generator, init: str) -> np.ndarray:
    """Initial ``(pop_size, dim)`` positions from the named initialiser (``random``/``tent``...)."""
    from planner.optimize.init import INITIALISERS

    if init not in INITIALISERS:
        raise OptimizerError(f"option init={init!r} is invalid; expected one of "
                             f"{tuple(INITIALISERS)}")
    return INITIALISERS[init](problem.pop_size, problem.lb, problem.ub, rng)


__all__ = [
    "ALGORITHMS",
    "Algorithm",
    "History",
    "OptimizeResult",
    "Problem",
    "minimize",
    "register",
    "DEFAULT_MAX_FES",
]
