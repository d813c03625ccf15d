"""One parallel runner: a function over items, in this process, in local processes (joblib) or
on a Dask cluster, with ordered results and per-item errors as data.

:func:`run_items` is what ``planner batch``, ``scripts/compare_planners.py`` and the benchmark
study (:mod:`planner.benchmarks.study`) run on:

* ``n_jobs=1``: every item in this process, one after the other;
* ``n_jobs=N`` (``-1``: all cores): joblib's process pool (loky), one item per task, results
  streamed back as they finish;
* ``dask_scheduler="tcp://host:8786"``: the items go to the workers of that Dask cluster
  (``pip install '.[cluster]'``) through ``Client.map``; results are streamed back with
  ``distributed.as_completed``. joblib's own Dask backend returns results only once all are done
  (it has no ``return_as="generator"``), which would defeat progress, per-task writing and
  resuming; the function and the items are the same either way.

Whatever the layout, item ``i`` is computed by ``func(items[i])`` and nothing else: a result
depends on its item only (seeds come from the item, never from the worker or the order), so a
local run and a cluster run give the same values. Every item runs with one BLAS / OpenMP
thread (threadpoolctl), whatever the layout: a multi-threaded BLAS sums in another order, and the
same item gave results differing in the last bits between a process with two BLAS threads and a
worker with one (1e-15 s on a 3-5-3 plan's total, 1e-10 s further down the pipeline); with the
cores already shared by the items, one thread each is also the fastest. An exception raised by
``func`` is caught in the worker and returned as data (:attr:`Outcome.error`, one line, and the
traceback): one failing item never loses the others. ``on_result`` is called in this process as
each item finishes (completion order), e.g. to write its output folder at once.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from planner.errors import InputError

__all__ = ["Outcome", "available_cpus", "run_items"]

T = TypeVar("T")

#: BLAS / OpenMP threads of every item, in every layout (see the module docstring).
ITEM_THREADS = 1
#: Seconds to wait for a Dask scheduler to answer before giving up.
CONNECT_TIMEOUT_S = 20.0


@dataclass(frozen=True)
class Outcome(Generic[T]):
    """The result of one item.

    ``index`` (position in the input), ``key`` (its label), ``value`` (what ``func`` returned,
    ``None`` on error), ``error`` (one line ``"TypeName: message"`` or ``None``),
    ``traceback`` (the full traceback text of an error), ``wall_s`` and ``cpu_s`` (seconds of
    wall-clock and of CPU time of the thread that ran it, measured in the worker), ``worker``
    (``"local"``, ``"pid 1234"`` or the Dask worker address).
    """

    index: int
    key: str
    value: T | None
    error: str | None = None
    traceback: str | None = None
    wall_s: float = 0.0
    cpu_s: float = 0.0
    worker: str = "local"

    @property
    def ok(self) -> bool:
        """True when ``func`` returned (no error)."""
        return self.error is None


def available_cpus() -> int:
    """CPUs this process may run on (affinity mask, else ``os.cpu_count()``)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _call(func: Callable[[Any], Any], index: int, key: str, item: Any, where: str) -> Outcome:
    """Run ``func(item)`` with one BLAS / OpenMP thread and wrap it (this runs in the worker)."""
    from threadpoolctl import threadpool_limits

    from planner._machine import keep_freed_memory

    keep_freed_memory()  # a no-op where the user or the cluster chose malloc's settings
    w0, c0 = time.perf_counter(), time.thread_time()
    try:
        with threadpool_limits(limits=ITEM_THREADS):
            value = func(item)
    except Exception as exc:  # noqa: BLE001 - every item error is data, never lost
        return Outcome(
            index=index,
            key=key,
            value=None,
            error=_one_line(exc),
            traceback=traceback.format_exc(),
            wall_s=time.perf_counter() - w0,
            cpu_s=time.thread_time() - c0,
            worker=where,
        )
    return Outcome(
        index=index,
        key=key,
        value=value,
        wall_s=time.perf_counter() - w0,
        cpu_s=time.thread_time() - c0,
        worker=where,
    )


def _call_in_process(func: Callable[[Any], Any], index: int, key: str, item: Any) -> Outcome:
    return _call(func, index, key, item, f"pid {os.getpid()}")


def _call_on_dask(func: Callable[[Any], Any], index: int, key: str, item: Any) -> Outcome:
    try:
        from distributed import get_worker

        where = str(get_worker().address)
    except (ImportError, ValueError):  # pragma: no cover - not on a worker
        where = f"pid {os.getpid()}"
    return _call(func, index, key, item, where)


def _check_jobs(n_jobs: int) -> int:
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0 or n_jobs < -1:
        raise InputError(f"n_jobs must be a positive integer or -1 (all cores), got {n_jobs!r}")
    return available_cpus() if n_jobs == -1 else n_jobs


def _local(
    func: Callable[[Any], Any], jobs: list[tuple[int, str, Any]], n_jobs: int
) -> Iterator[Outcome]:
    if n_jobs == 1 or len(jobs) <= 1:
        for i, key, item in jobs:
            yield _call(func, i, key, item, "local")
        return
    from joblib import Parallel, delayed

    par = Parallel(
        n_jobs=min(n_jobs, len(jobs)),
        return_as="generator_unordered",
        batch_size=1,
        pre_dispatch="all",
    )
    yield from par(delayed(_call_in_process)(func, i, key, item) for i, key, item in jobs)


def _dask(
    func: Callable[[Any], Any], jobs: list[tuple[int, str, Any]], address: str
) -> Iterator[Outcome]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - optional extra
        raise InputError(
            "--dask-scheduler needs the optional 'cluster' extra: pip install '.[cluster]'"
        ) from exc
    try:
        client = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(
            f"cannot reach the Dask scheduler at {address!r} ({_one_line(exc)}); expected the "
            "address of a running scheduler, e.g. tcp://127.0.0.1:8786"
        ) from exc
    try:
        futures = [
            client.submit(_call_on_dask, func, i, key, item, pure=False) for i, key, item in jobs
        ]
        index_of = {f.key: i for f, (i, _, _) in zip(futures, jobs, strict=True)}
        key_of = {i: key for i, key, _ in jobs}
        for fut in as_completed(futures, loop=client.loop):
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker: this item failed
                i = index_of[fut.key]
                yield Outcome(
                    index=i, key=key_of[i], value=None, error=_one_line(exc), worker="dask"
                )
            fut.release()
    finally:
        client.close()


def run_items(
    func: Callable[[Any], T],
    items: Sequence[Any],
    *,
    keys: Sequence[str] | None = None,
    n_jobs: int = 1,
    dask_scheduler: str | None = None,
    progress: bool = False,
    desc: str = "items",
    on_result: Callable[[Outcome[T]], None] | None = None,
    order: Sequence[int] | None = None,
) -> list[Outcome[T]]:
    """Run ``func(item)`` for every item; return one :class:`Outcome` per item, in item order.

    Parameters
    ----------
    func: a module-level function (it is pickled to the workers); its return value must be
        picklable.
    items: the inputs; each must carry everything its result depends on (seed included).
    keys: a label per item (default ``"0"``, ``"1"``, ...), for progress and errors.
    n_jobs: 1 (this process), N local processes, or -1 (all cores); ignored with
        ``dask_scheduler``.
    dask_scheduler: address of a Dask scheduler (``tcp://host:8786``); needs the ``cluster``
        extra.
    progress: a tqdm bar on stderr (``desc`` names it).
    on_result: called in this process with each :class:`Outcome` as it arrives.
    order: dispatch order (a permutation of ``range(len(items))``), e.g. longest first; the
        returned list is in item order regardless.

    Raises :class:`InputError` for bad arguments or an unreachable scheduler; item errors are
    returned, never raised. ``KeyboardInterrupt`` stops the run (the finished items were passed
    to ``on_result``).
    """
    n = len(items)
    if keys is None:
        keys = [str(i) for i in range(n)]
    keys = [str(k) for k in keys]
    if len(keys) != n:
        raise InputError(f"keys must hold one label per item ({n}), got {len(keys)}")
    ids = list(range(n)) if order is None else [int(i) for i in order]
    if sorted(ids) != list(range(n)):
        raise InputError(f"order must be a permutation of range({n}), got {list(order or [])}")
    if dask_scheduler is not None and not str(dask_scheduler).strip():
        raise InputError("dask_scheduler must be a scheduler address like tcp://host:8786, got ''")
    jobs = [(i, keys[i], items[i]) for i in ids]
    if dask_scheduler:
        stream = _dask(func, jobs, str(dask_scheduler))
    else:
        stream = _local(func, jobs, _check_jobs(n_jobs))
    bar = None
    if progress and n:
        from tqdm import tqdm

        bar = tqdm(total=n, desc=desc, file=sys.stderr, dynamic_ncols=True, leave=False)
    done: dict[int, Outcome] = {}
    try:
        for out in stream:
            done[out.index] = out
            if bar is not None:
                bar.set_postfix_str(f"{out.key}{'' if out.ok else ' FAILED'}", refresh=False)
                bar.update(1)
            if on_result is not None:
                on_result(out)
    finally:
        close = getattr(stream, "close", None)
        if close is not None:
            close()
        if bar is not None:
            bar.close()
    return [done[i] for i in range(n)]
