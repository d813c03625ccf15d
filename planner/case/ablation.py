"""The optimizer ablation on one joint (the paper's Table 9 and Figure 8).

FHO, Tent-FHO and TFHO (plus labelled extra rows) are run ``runs`` times each on one joint's
duration problem, with the paper's penalty objective by default. The runs are started early in
forked worker processes so that they overlap the other phases of a plan (they depend on nothing
but the case); each run has its own seed, so the numbers do not depend on the number of
processes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from planner.case.results import AblationResult, AblationRow, Case
from planner.constraints.limits import JointLimits
from planner.timing import DurationProblem

__all__ = [
    "ABLATION_ALGORITHMS",
    "REACH_TOL",
    "TABLE9_ROWS",
    "TFHO_TABLE9_OPTIONS",
    "AblationRunner",
    "run_once",
]

#: Seconds without any finished run after which the forked workers are taken as stalled (at once
#: if one of them died): they are stopped and the runs not yet back are done in this process
#: (same seeds, same numbers).
#: One run takes ~0.1-1 s. A stall was seen once in ~40 plans on a loaded 2-core machine: a
#: run's result never came back (the surviving worker waited idle for tasks, so the other most
#: likely died mid-run, and ``multiprocessing.Pool`` then waits for ever).
STALL_TIMEOUT_S = 120.0

#: TFHO options of the Table 9 reading: absolute mutation steps (s), the literal late-phase
#: progress ``p = FEs / theta`` of Eqs. 24/26 (the scale passes through zero at 60 % of the
#: budget: a fine local search), and the mutants *added* to the population (Table 1: "Add N ...
#: particles"), so the current individuals stay in the selection pool.
TFHO_TABLE9_OPTIONS: dict[str, Any] = {
    "steps": "absolute",
    "late_progress": "literal",
    "keep_parents": True,
}
#: The ablation's rows (Table 9 and labelled extras): name -> (registry name, options).
ABLATION_ALGORITHMS: dict[str, tuple[str, dict[str, Any]]] = {
    "FHO": ("fho", {}),
    "Tent-FHO": ("tent-fho", {}),
    "TFHO": ("tfho", TFHO_TABLE9_OPTIONS),
    "TFHO (parents replaced)": ("tfho", {"steps": "absolute", "late_progress": "literal"}),
    "TFHO (resolved defaults)": ("tfho", {}),
    "PSO": ("pso", {}),
}
#: The three rows of the paper's Table 9.
TABLE9_ROWS = ("FHO", "Tent-FHO", "TFHO")
#: Tolerance of the "evaluations to the optimum" statistic (s).
REACH_TOL = 1e-6

Progress = Callable[[str, int], Any]


def run_once(
    kind: str,
    waypoints: np.ndarray,
    limits: JointLimits,
    bounds: np.ndarray,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    seed: int,
    options: dict[str, Any] | None = None,
) -> tuple[float, bool, np.ndarray, np.ndarray]:
    """One run: ``(total of the timing found (s), feasible, history nfev, history best)``."""
    from planner.optimize import minimize

    problem = DurationProblem(waypoints, limits, bounds, objective=kind)
    res = minimize(
        problem,
        problem.bounds,
        algorithm=algorithm,
        pop_size=pop_size,
        max_fes=max_fes,
        seed=seed,
        **(options or {}),
    )
    d = problem.decode(res.x)
    feas = bool(np.all(np.isfinite(d)) and problem.is_feasible(d[None, :])[0])
    return float(np.sum(d)), feas, np.asarray(res.history.nfev), np.asarray(res.history.best)


def _worker_init() -> None:
    """A forked worker dies of SIGTERM at once (``Pool.terminate``), whatever it waits in.

    It would otherwise inherit the CLI's Python-level handler (:func:`planner.cli.
    sigterm_as_interrupt`), which runs only when the worker's interpreter gets to it: an idle
    worker blocked on the task queue's lock never did (seen in ~1 of 8 terminations), and
    ``Pool.terminate`` then waited for it for ever."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _indexed(item: tuple[int, tuple]) -> tuple[int, tuple]:
    return item[0], run_once(*item[1])


class AblationRunner:
    """The ablation's runs, possibly in forked worker processes.

    With ``n_jobs > 1`` on a platform with ``fork``, ``n_jobs`` forked workers take the runs as
    soon as :meth:`start` is called; :meth:`collect` waits for them. Otherwise the runs happen
    in :meth:`collect`. Results keep the order of the jobs.
    """

    def __init__(
        self,
        case: Case,
        kind: str,
        runs: int,
        pop_size: int,
        max_fes: int,
        seed: int,
        n_jobs: int,
        reference_optimum_s: float | None = None,
    ) -> None:
        j = case.ablation_joint
        w = case.waypoints[:, j : j + 1]
        lim = case.limits.subset(j)
        self.kind = kind
        self.runs = max(0, int(runs))
        self.max_fes = int(max_fes)
        self.pop_size = int(pop_size)
        self.joint = int(j + 1)
        self.reference_optimum_s = reference_optimum_s
        self.jobs: list[tuple[str, tuple]] = []
        for a_idx, (name, (alg, opts)) in enumerate(ABLATION_ALGORITHMS.items()):
            for r in range(self.runs):
                s = int(np.random.SeedSequence([seed, 1000 + a_idx, r]).generate_state(1)[0])
                self.jobs.append(
                    (name, (kind, w, lim, case.bounds, alg, pop_size, max_fes, s, opts))
                )
        self.n_jobs = max(1, min(int(n_jobs), len(self.jobs) or 1))
        self._pool = None
        self._procs: list[Any] = []
        self._iter = None
        self.t_start = time.perf_counter()
        #: runs redone in this process because a worker died or the workers stalled
        #: (:data:`STALL_TIMEOUT_S`)
        self.stalled_runs = 0
        #: results by job index, the indices still missing, the thread that takes them
        self._out: list[tuple | None] = [None] * len(self.jobs)
        self._pending: set[int] = set(range(len(self.jobs)))
        self._drain: Any = None
        self._closing = False

    def start(self, progress: Progress | None = None) -> AblationRunner:
        """Hand the runs to forked workers (no-op for ``n_jobs == 1`` or no fork).

        With ``progress``, a background thread takes the results as they come back and calls
        ``progress("ablation", 1)`` for each, so the ablation's bar moves while the other phases
        run; :meth:`collect` then waits for that thread (same results, same order).
        """
        self._out = [None] * len(self.jobs)  # the jobs as they are now (callers may filter)
        self._pending = set(range(len(self.jobs)))
        if self.n_jobs > 1 and self.jobs:
            import multiprocessing as mp

            try:
                ctx = mp.get_context("fork")
            except ValueError:  # pragma: no cover - no fork on this platform
                return self
            self._pool = ctx.Pool(self.n_jobs, initializer=_worker_init)
            # the first workers (the pool forgets a dead one within 0.1 s, replacing it)
            self._procs = list(getattr(self._pool, "_pool", []))
            items = list(enumerate(a for _, a in self.jobs))
            # chunksize 1: imap_unordered returns its iterator (with next(timeout)), not a generator
            self._iter = self._pool.imap_unordered(_indexed, items, chunksize=1)
            if progress is not None:
                import threading

                self._drain = threading.Thread(
                    target=self._drain_results, args=(progress,), name="ablation-results",
                    daemon=True,
                )  # fmt: skip
                self._drain.start()
        self.t_start = time.perf_counter()
        return self

    def _drain_results(self, progress: Progress | None) -> None:
        """Take the workers' results into :attr:`_out` until all are back, a worker died, the
        workers stalled (:data:`STALL_TIMEOUT_S`) or :meth:`close` was called; the runs still
        missing stay in :attr:`_pending` (:meth:`collect` redoes them in this process)."""
        import multiprocessing as mp

        last = time.perf_counter()
        while self._pending and not self._closing:
            try:
                i, r = self._iter.next(timeout=1.0)
            except mp.TimeoutError:
                # a worker that died mid-run never sends its result (the pool replaces the
                # worker and waits for ever): stop at once; a silent stall after the timeout
                if self._worker_died() or time.perf_counter() - last > STALL_TIMEOUT_S:
                    self.stalled_runs = len(self._pending)
                    break
                continue
            except StopIteration:  # pragma: no cover - every index arrives before it
                break
            except Exception:  # a run that raised: redone (and raising) in this process
                self.stalled_runs = len(self._pending)
                break
            last = time.perf_counter()
            self._out[i] = r
            self._pending.discard(i)
            if progress:
                progress("ablation", 1)

    def _worker_died(self) -> bool:
        """True if a worker process ended with an error (a crash, a signal); the pool's
        replacements are followed from the first call that sees them."""
        for proc in getattr(self._pool, "_pool", None) or []:
            if proc not in self._procs:
                self._procs.append(proc)
        return any(proc.exitcode not in (None, 0) for proc in self._procs)

    def close(self) -> None:
        """Stop the workers (also on errors and Ctrl-C)."""
        self._closing = True
        drain, self._drain = self._drain, None
        if drain is not None and drain.is_alive():
            drain.join(timeout=2.0)  # it sees the flag within 1 s
        if self._pool is not None:
            if self._iter is not None and not self._pending and not self.stalled_runs:
                # every run is back: the workers are idle, let them end (terminate's SIGTERM
                # can go unanswered by an idle worker blocked on the task queue)
                self._pool.close()
            else:
                self._pool.terminate()
            self._pool.join()
            self._pool = None

    def _results(self, progress: Progress | None) -> list[tuple]:
        args = [a for _, a in self.jobs]
        if self._iter is not None:
            if self._drain is None:  # no thread took them: take them here
                self._drain_results(progress)
            else:
                while self._drain.is_alive():  # short joins: Ctrl-C still interrupts
                    self._drain.join(timeout=0.5)
                self._drain = None
            self.close()
            out = self._out
            for i in sorted(self._pending):
                out[i] = run_once(*args[i])
                if progress:
                    progress("ablation", 1)
            self._pending.clear()
        elif self.n_jobs > 1:  # pragma: no cover - platforms without fork
            from joblib import Parallel, delayed

            out = list(Parallel(n_jobs=self.n_jobs)(delayed(run_once)(*a) for a in args))
            if progress:
                progress("ablation", len(args))
        else:
            out = [None] * len(args)
            for i, a in enumerate(args):
                out[i] = run_once(*a)
                if progress:
                    progress("ablation", 1)
        return out  # type: ignore[return-value]

    def empty(self) -> AblationResult:
        """The result of a skipped ablation (``runs == 0``)."""
        return AblationResult(
            runs=self.runs,
            max_fes=self.max_fes,
            pop_size=self.pop_size,
            joint=self.joint,
            objective=self.kind,
            rows={},
            curves={},
            reference_optimum_s=self.reference_optimum_s,
            reach_tolerance_s=REACH_TOL,
        )

    def collect(self, progress: Progress | None = None) -> AblationResult:
        """Wait for every run; return the ablation summary with the curves."""
        if not self.jobs:
            return self.empty()
        try:
            results = self._results(progress)
        finally:
            self.close()
        curves: dict[str, list] = {name: [] for name in ABLATION_ALGORITHMS}
        finals: dict[str, list] = {name: [] for name in ABLATION_ALGORITHMS}
        infeasible: dict[str, int] = dict.fromkeys(ABLATION_ALGORITHMS, 0)
        for (name, _), (total, feas, nfev, best) in zip(self.jobs, results, strict=True):
            finals[name].append(total if feas else math.nan)
            infeasible[name] += 0 if feas else 1
            curves[name].append((nfev, best))
        rows = {}
        ref = self.reference_optimum_s
        for name, (alg, opts) in ABLATION_ALGORITHMS.items():
            vals = np.asarray(finals[name], dtype=float)
            good = vals[np.isfinite(vals)]
            reach = None
            if ref is not None:
                hits = []
                for nfev, best in curves[name]:
                    ok = np.nonzero(np.asarray(best) <= ref + REACH_TOL)[0]
                    hits.append(float(np.asarray(nfev)[ok[0]]) if ok.size else math.inf)
                med = float(np.median(hits)) if hits else math.inf
                reach = med if math.isfinite(med) else None
            rows[name] = AblationRow(
                algorithm=alg,
                options=dict(opts),
                best=float(good.min()) if good.size else None,
                mean=float(good.mean()) if good.size else None,
                std=float(good.std(ddof=1)) if good.size > 1 else 0.0 if good.size else None,
                infeasible_runs=int(infeasible[name]),
                values=tuple(float(v) for v in vals),
                evaluations_to_optimum=reach,
            )
        return AblationResult(
            runs=self.runs,
            max_fes=self.max_fes,
            pop_size=self.pop_size,
            joint=self.joint,
            objective=self.kind,
            rows=rows,
            curves=curves,
            reference_optimum_s=ref,
            reach_tolerance_s=REACH_TOL,
            wall_s=time.perf_counter() - self.t_start,
        )
