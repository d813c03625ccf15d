"""The reference solver: a deterministic, multi-start global search for duration problems.

Every metaheuristic result the planner reports is measured against this solver, and the plan a
user gets is never worse than it. It works on the problem's constraints, whatever objective the
problem minimises:

1. **Scaled, log-parametrised view.** A uniform time scaling of a timing moves every velocity,
   acceleration, jerk (and torque) peak by a known power of the factor, so for any positive
   direction ``d`` the fastest feasible timing on the ray ``k d`` is known in closed form
   (:class:`planner.objectives.ScaledTime`). The search runs on ``u = log d``: the value
   ``sum(k d)`` is invariant to the scale of ``d`` and the box's lower bound becomes the
   constraint ``k >= lower_i / d_i`` instead of a cliff.
2. **Deterministic starts**: equal durations, durations proportional to what each segment
   needs at the velocity, acceleration and jerk limits (and their maximum), and a scrambled
   Sobol sample of the log-box (seeded).
3. **Global stage** (``dim <= GLOBAL_MAX_DIM``): scipy's differential evolution on the scaled
   log view (seeded, vectorised, initial population = the best starts plus Sobol points).
   Larger problems skip it: the result is then a multi-start local optimum and says so
   (``global_search=False``).
4. **Local stage**: (above ``GLOBAL_MAX_DIM`` segments first SLSQP from the best starts) a
   vectorised pattern search on the scaled log view from the best distinct points, then
   SLSQP on ``min sum(d)`` subject to every joint's, piece's and limit's smooth slack (exact
   peaks per piece) inside the box; a polished point is accepted only if the exact check passes
   (a bisection backs off toward the last feasible point otherwise), then stretched by
   ``1 + 1e-11`` so that its feasibility does not hang on the last bit.

If no timing in the box is feasible it says so (``feasible=False``, the smallest violation and
where it was found) and ``durations`` is NaN: an infeasible timing is never returned as a plan;
:func:`solve_or_raise` raises :class:`planner.errors.InfeasibleError` with the binding limits.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import differential_evolution
from scipy.optimize import minimize as sp_minimize
from scipy.stats import qmc

from planner.constraints import ConstraintSet
from planner.errors import InfeasibleError, InputError
from planner.objectives import ScaledTime

__all__ = [
    "GLOBAL_MAX_DIM",
    "ReferenceResult",
    "polish_timing",
    "reference_optimum",
    "solve_or_raise",
]

_Arr = NDArray[np.float64]

#: Largest number of segments for which the differential-evolution stage runs.
GLOBAL_MAX_DIM = 6
_ROBUST = 1e-11
_SCALED = ScaledTime()


@dataclass(frozen=True, eq=False)
class ReferenceResult:
    """Result of :func:`reference_optimum`.

    ``durations`` ``(N-1,)`` (s) and ``total_s`` of the best feasible timing, or NaN when
    nothing in the box is feasible (then ``feasible`` is False and ``durations`` must not be
    used); ``min_violation`` the smallest summed relative violation found (0 when feasible);
    ``least_violating`` ``(N-1,)`` the candidate with that violation (a diagnostic, not a plan);
    ``binding`` the joint limits active at the result (or most violated when infeasible);
    ``nfev`` candidate evaluations; ``compute_s`` wall time (s); ``global_search`` whether the
    differential-evolution stage ran (else: multi-start local only); ``method`` a one-line
    description.
    """

    durations: _Arr
    total_s: float
    feasible: bool
    min_violation: float
    least_violating: _Arr
    nfev: int
    compute_s: float = 0.0
    global_search: bool = True
    binding: tuple[str, ...] = ()
    method: str = ""


class _Counter:
    """The scaled log view of a problem with an evaluation counter."""

    def __init__(self, problem) -> None:
        self.p = problem
        self.nfev = 0
        self.has_scalable = bool(problem.constraints.scalable)

    def scaled(self, U: _Arr) -> _Arr:
        """``(m,)`` scaled totals at ``d = exp(U)`` (finite)."""
        U = np.atleast_2d(U)
        self.nfev += U.shape[0]
        D = np.exp(U)
        if not self.has_scalable:
            return self.p(D)
        return _SCALED.values(self.p, self.p.batch(D))

    def decode(self, u: _Arr) -> _Arr:
        d = np.exp(np.atleast_2d(u))
        if not self.has_scalable:
            return d[0]
        return _SCALED.decode(self.p, self.p.batch(d))[0]


def _starts(problem, seed: int, n_sobol: int) -> _Arr:
    """Deterministic start points in log-duration space ``(s, dim)``."""
    w = problem.waypoints
    dim = problem.dim
    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    dx = np.abs(np.diff(w, axis=0))  # (dim, n)
    cands = [np.ones(dim)]
    lim = problem.limits
    needs = []
    if lim is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            for arr, f in (
                (lim.velocity, lambda d, v: 3.0 * d / v),
                (lim.acceleration, lambda d, a: np.sqrt(6.0 * d / a)),
                (lim.jerk, lambda d, j: np.cbrt(6.0 * d / j)),
            ):
                if arr is not None:
                    t = np.where(np.isfinite(arr), f(dx, arr), 0.0).max(axis=1)
                    if np.all(np.isfinite(t)) and t.max() > 0:
                        needs.append(t)
    if needs:
        needs.append(np.max(needs, axis=0))
    for t in needs:
        t = np.maximum(t, 1e-3 * t.max())
        cands.append(t / t.mean())
    U = [np.log(np.clip(c * np.sqrt(lo * hi).mean() / c.mean(), lo, hi)) for c in cands]
    if n_sobol > 0:
        sob = qmc.Sobol(d=dim, scramble=True, seed=seed).random(n_sobol)
        U.extend(np.log(lo) + sob * (np.log(hi) - np.log(lo)))
    return np.array(U)


def _distinct(U: _Arr, f: _Arr, k: int, min_dist: float) -> _Arr:
    order = np.argsort(f, kind="stable")
    chosen: list[int] = []
    for i in order:
        if all(np.max(np.abs(U[i] - U[j])) >= min_dist for j in chosen):
            chosen.append(int(i))
            if len(chosen) == k:
                break
    return U[chosen]


def _robust(problem, d: _Arr) -> _Arr:
    """Stretch ``d`` by ``1 + 1e-11`` (inside the box) when that stays feasible."""
    dr = np.minimum(d * (1.0 + _ROBUST), problem.bounds[:, 1])
    return dr if problem.is_feasible(dr[None, :])[0] else d


def polish_timing(problem, durations: ArrayLike, max_iter: int = 20) -> tuple[_Arr, int]:
    """Locally improve a FEASIBLE timing: SLSQP on ``min sum(d)`` subject to the smooth slacks
    of every constraint inside the box, with a bisection back-off to the exact check.

    Returns ``(durations (N-1,), nfev)``; the input is returned unchanged when it is infeasible
    or nothing better is found.
    """
    x = np.asarray(durations, dtype=float).copy()
    if not problem.is_feasible(x[None, :])[0]:
        return x, 1
    nfev = 1
    cs = problem.constraints
    lb, ub = problem.bounds[:, 0], problem.bounds[:, 1]
    if not len(cs):
        return np.maximum(lb, np.minimum(x, lb)), nfev
    # a constraint no time scaling touches (joint ranges, clearance) that is far from active at
    # the start is left out of SLSQP (its exact slacks are the costly ones); the exact check
    # below still decides what is accepted
    b0 = problem.batch(x[None, :])
    keep = [c for c in cs if c.time_scalable or float(np.min(c.slacks(b0))) < 0.1]
    cs_all, cs = cs, ConstraintSet(keep)

    def slack_rows(D: _Arr) -> _Arr:
        sl = cs.slacks(problem.batch(D))
        return np.where(np.isfinite(sl), sl, -1.0)

    def slacks(d: _Arr) -> _Arr:
        return slack_rows(np.asarray(d, dtype=float)[None, :])[0]

    def jac(d: _Arr) -> _Arr:
        # forward differences, all dim + 1 rows in one vectorised call
        d = np.asarray(d, dtype=float)
        h = 1e-7 * np.maximum(np.abs(d), 1e-3)
        D = np.vstack([d, d[None, :] + np.diag(h)])
        S = slack_rows(D)
        return ((S[1:] - S[0]) / h[:, None]).T

    iterates: list[_Arr] = []

    def settled(xk: _Arr) -> None:
        # near the optimum the finite-difference Jacobians leave SLSQP jittering at ~1e-13 s,
        # short of ftol, until maxiter: stop once two steps in a row change the total by less
        # than 1e-12 relative
        iterates.append(np.array(xk, dtype=float))
        if len(iterates) >= 3:
            f = [float(np.sum(v)) for v in iterates[-3:]]
            tol = 1e-12 * max(1.0, abs(f[-1]))
            if abs(f[2] - f[1]) <= tol and abs(f[1] - f[0]) <= tol:
                raise StopIteration

    try:
        with np.errstate(all="ignore"):
            res = sp_minimize(
                lambda d: float(np.sum(d)),
                x,
                jac=lambda d: np.ones_like(d),
                method="SLSQP",
                bounds=list(zip(lb, ub, strict=True)),
                constraints=[{"type": "ineq", "fun": slacks, "jac": jac}],
                options={"ftol": 1e-13, "maxiter": max_iter},
                callback=settled,
            )
        nfev += int(getattr(res, "nfev", 0)) + int(getattr(res, "njev", 0)) * (x.size + 1)
        xs = np.clip(np.asarray(res.x, dtype=float), lb, ub)
    except StopIteration:  # scipy < 1.11 lets the callback's StopIteration through
        nfev += len(iterates) * (x.size + 2)
        xs = np.clip(iterates[-1], lb, ub)
    except (ValueError, ArithmeticError):  # pragma: no cover - SLSQP numerical failure
        return _robust(problem, x), nfev
    if not np.all(np.isfinite(xs)) or xs.sum() >= x.sum():
        return _robust(problem, x), nfev
    if cs_all.scalable:
        # SLSQP ends on the boundary, a hair outside: the smallest uniform stretch that makes
        # it feasible is closed form (the scaled objective's factor)
        xr = _robust(problem, _SCALED.decode(problem, problem.batch(xs[None, :]))[0])
        nfev += 2
        if problem.is_feasible(xr[None, :])[0] and xr.sum() < x.sum():
            return xr, nfev
    lam_lo, lam_hi = 0.0, 1.0
    for _ in range(13):
        lams = np.linspace(lam_lo, lam_hi, 17)
        pts = x[None, :] + lams[:, None] * (xs - x)[None, :]
        ok = problem.is_feasible(pts)
        nfev += len(lams)
        if ok[-1]:
            lam_lo = lams[-1]
            break
        last = int(np.nonzero(ok)[0].max()) if ok.any() else 0
        lam_lo, lam_hi = lams[last], lams[min(last + 1, len(lams) - 1)]
    xb = _robust(problem, x + lam_lo * (xs - x))
    nfev += 2
    if problem.is_feasible(xb[None, :])[0] and xb.sum() < x.sum():
        return xb, nfev
    return _robust(problem, x), nfev


def reference_optimum(
    problem,
    seed: int = 0,
    n_sobol: int | None = None,
    n_local: int = 3,
    global_search: bool | None = None,
    de_maxiter: int | None = None,
    polish: bool = True,
    local_iter: int | None = None,
) -> ReferenceResult:
    """Deterministic global minimum of a duration problem over its box (module docstring).

    Parameters
    ----------
    problem: a :class:`planner.timing.DurationProblem` (or anything with ``dim``, ``bounds``,
        ``waypoints``, ``limits``, ``constraints``, ``batch``, ``violation``, ``is_feasible``,
        ``__call__``).
    seed: seed of the Sobol starts and of differential evolution (same seed, same result).
    n_sobol: Sobol starts (default ``64 * 2^ceil(log2(dim))``, at most 4096).
    n_local: distinct points refined locally.
    global_search: run differential evolution (default: when ``dim <= GLOBAL_MAX_DIM``).
    de_maxiter: generations of differential evolution (default ``60 + 20 dim``).
    polish: run the SLSQP polish.
    local_iter: iterations of the pattern search (default 400 up to ``GLOBAL_MAX_DIM``
        segments, 100 above, where SLSQP runs first).
    """
    t0 = time.perf_counter()
    for label, v, lo in (
        ("seed", seed, 0),
        ("n_local", n_local, 1),
        ("n_sobol", n_sobol, 0),
        ("de_maxiter", de_maxiter, 1),
        ("local_iter", local_iter, 0),
    ):
        if v is None and label in ("n_sobol", "de_maxiter", "local_iter"):
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise InputError(f"{label} must be an integer >= {lo}, got {v!r}")
    if not hasattr(problem, "constraints") or not hasattr(problem, "bounds"):
        raise InputError(f"problem must be a duration problem, got {type(problem).__name__}")
    dim = int(problem.dim)
    if n_sobol is None:
        n_sobol = int(min(4096, 64 * 2 ** math.ceil(math.log2(max(dim, 1)))))
    if global_search is None:
        global_search = dim <= GLOBAL_MAX_DIM
    if local_iter is None:
        local_iter = 400 if dim <= GLOBAL_MAX_DIM else 100
    ev = _Counter(problem)
    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    llo, lhi = np.log(lo), np.log(hi)

    U = _starts(problem, seed, n_sobol)
    f = ev.scaled(U)
    pool_U, pool_f = [U], [f]
    if global_search and dim >= 1:
        npop = max(15 * dim, 30)
        init = np.clip(_distinct(U, f, npop, 1e-9), llo, lhi)
        if init.shape[0] < npop:
            extra = qmc.Sobol(d=dim, scramble=True, seed=seed + 1).random(npop - init.shape[0])
            init = np.vstack([init, llo + extra * (lhi - llo)])
        if dim == 1:
            init = init[: max(npop, 5)]
        with np.errstate(all="ignore"):
            de = differential_evolution(
                lambda Ut: ev.scaled(np.asarray(Ut).T),
                bounds=list(zip(llo, lhi, strict=True)),
                init=init,
                seed=seed,
                maxiter=de_maxiter if de_maxiter is not None else 60 + 20 * dim,
                tol=1e-12,
                atol=0.0,
                mutation=(0.5, 1.0),
                recombination=0.9,
                polish=False,
                vectorized=True,
                updating="deferred",
            )
        pool_U.append(np.atleast_2d(de.x))
        pool_f.append(np.atleast_1d(de.fun))
    U = np.vstack(pool_U)
    f = np.concatenate(pool_f)
    best = _distinct(U, f, n_local, 1e-3)
    nfev_pol = 0
    if polish and dim > GLOBAL_MAX_DIM:
        # large problems: SLSQP on the smooth slacks first (cheap per unit of progress in many
        # dimensions), then the pattern search from the polished points
        pol = []
        for u in best:
            d0 = ev.decode(u)
            if problem.is_feasible(d0[None, :])[0]:
                d1, k = polish_timing(problem, d0, max_iter=200)
                nfev_pol += k
                pol.append(np.log(np.clip(d1, lo, hi)))
        if pol:
            best = np.vstack([np.array(pol), best])[: max(n_local, len(pol))]
    # batched pattern search on the scaled log view from each distinct point
    refined = _pattern_search(ev, best, llo, lhi, seed, max_iter=local_iter)
    R = np.vstack([best, refined])
    fr = ev.scaled(R)
    order = np.argsort(fr, kind="stable")
    # decode to durations and keep the feasible ones
    cands = np.array([ev.decode(R[i]) for i in order])
    feas = problem.is_feasible(cands)
    nfev_extra = cands.shape[0]
    if not feas.any():
        viol = problem.violation(np.exp(U))
        k = int(np.argmin(viol))
        least, least_v = np.exp(U[k]), float(viol[k])
        if ev.has_scalable and any(
            not c.time_scalable and c.kind != "position" for c in problem.constraints
        ):
            # a constraint no scaling repairs (clearance): the scaled candidates keep the
            # scalable limits, so the least violating one is searched among them too
            Dd = np.vstack([_SCALED.decode(problem, problem.batch(np.exp(U))), cands])
            vd = problem.violation(Dd)
            kd = int(np.argmin(vd))
            if vd[kd] < least_v:
                least, least_v = Dd[kd], float(vd[kd])
        return ReferenceResult(
            durations=np.full(dim, np.nan),
            total_s=math.nan,
            feasible=False,
            min_violation=least_v,
            least_violating=least,
            nfev=ev.nfev + nfev_extra + U.shape[0],
            compute_s=time.perf_counter() - t0,
            global_search=bool(global_search),
            binding=tuple(_worst(problem, least)),
            method=_method(global_search),
        )
    good = cands[feas]
    x_best = None
    for x in good[:1]:
        xp, k = polish_timing(problem, x, max_iter=100) if polish else (_robust(problem, x), 1)
        nfev_pol += k
        if x_best is None or xp.sum() < x_best.sum():
            x_best = xp
    assert x_best is not None
    rep = problem.report(x_best[None, :])
    return ReferenceResult(
        durations=x_best,
        total_s=float(x_best.sum()),
        feasible=True,
        min_violation=0.0,
        least_violating=x_best.copy(),
        nfev=ev.nfev + nfev_extra + nfev_pol,
        compute_s=time.perf_counter() - t0,
        global_search=bool(global_search),
        binding=tuple(rep.binding[0]),
        method=_method(global_search),
    )


def _directions(dim: int, rng: np.random.Generator) -> _Arr:
    """Poll directions of the pattern search: +-e_i, +-(e_i +- e_j)/sqrt 2 for small ``dim``,
    else +-e_i and 2 dim random unit directions (redrawn every iteration)."""
    eye = np.eye(dim)
    dirs = [eye, -eye]
    if dim <= 6:
        for i in range(dim):
            for j in range(i + 1, dim):
                for si in (1.0, -1.0):
                    for sj in (1.0, -1.0):
                        v = np.zeros(dim)
                        v[i], v[j] = si, sj
                        dirs.append(v[None, :] / math.sqrt(2.0))
    else:
        r = rng.standard_normal((2 * dim, dim))
        dirs.append(r / np.linalg.norm(r, axis=1, keepdims=True))
    return np.vstack(dirs)


def _pattern_search(
    ev: _Counter,
    U0: _Arr,
    llo: _Arr,
    lhi: _Arr,
    seed: int,
    max_iter: int = 400,
    tol: float = 1e-9,
    expand: float = 1.0,
) -> _Arr:
    """Vectorised pattern search (all seeds and poll points in one evaluation per iteration)
    on the scaled log view; the step halves where no poll point improves."""
    U = np.array(U0, dtype=float)
    k, dim = U.shape
    f = ev.scaled(U)
    h = np.full(k, 0.25)
    rng = np.random.default_rng(seed)
    fixed = _directions(dim, rng) if dim <= 6 else None
    for _ in range(max_iter):
        active = h > tol
        if not active.any():
            break
        dirs = fixed if fixed is not None else _directions(dim, rng)
        cand = np.clip(U[:, None, :] + h[:, None, None] * dirs[None, :, :], llo, lhi)
        fc = ev.scaled(cand.reshape(-1, dim)).reshape(k, -1)
        j = np.argmin(fc, axis=1)
        fb = fc[np.arange(k), j]
        better = (fb < f) & active
        U = np.where(better[:, None], cand[np.arange(k), j], U)
        f = np.where(better, fb, f)
        h = np.where(better, np.minimum(expand * h, 0.5), 0.5 * h)
    return U


def _method(global_search: bool) -> str:
    return (
        "differential evolution + pattern search + SLSQP on the scaled log-duration view, "
        "deterministic multi-start"
        if global_search
        else "multi-start pattern search + SLSQP on the scaled log-duration view (no global stage: "
        "a local optimum)"
    )


def _worst(problem, x: _Arr) -> list[str]:
    """The most violated limits of candidate ``x (dim,)``, worst first (at most 3, one per
    constraint: its worst joint, or what the constraint names, e.g. the closest approach)."""
    batch = problem.batch(x[None, :])
    problem.constraints.prefetch(batch)
    items = []
    for c in problem.constraints:
        labels = c.binding_labels(batch, 0, tol=0.0)
        if labels:
            items.append(max(labels, key=lambda it: it[0]))
    items.sort(key=lambda it: -it[0])
    return [s for v, s in items[:3] if v > 1.0]


def solve_or_raise(problem, **kw) -> ReferenceResult:
    """:func:`reference_optimum`, raising :class:`planner.errors.InfeasibleError` when no timing
    in the box is feasible (the message names the binding limits and the smallest violation)."""
    res = reference_optimum(problem, **kw)
    if not res.feasible:
        raise InfeasibleError.from_search(
            f"no timing in the box {np.round(problem.bounds, 6).tolist()} s satisfies the limits",
            res.min_violation,
            res.least_violating,
            list(res.binding),
        )
    return res
