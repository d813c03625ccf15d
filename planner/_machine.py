"""What machine a benchmark ran on (for the benchmark scripts' reports), and the BLAS
thread setting the planner runs with."""

from __future__ import annotations

import functools
import os
import platform
from collections.abc import Callable
from typing import Any, TypeVar

_F = TypeVar("_F", bound=Callable[..., Any])

#: BLAS / OpenMP threads the planning pipeline runs with (:func:`one_blas_thread`).
PLAN_THREADS = 1


def one_blas_thread() -> Any:
    """A context manager limiting BLAS / OpenMP to :data:`PLAN_THREADS` thread (threadpoolctl).

    The planner's linear algebra is small and called thousands of times (an objective call
    multiplies ``(10, 6)`` by ``(6, k)`` matrices and solves band systems of order ~1,400):
    a multi-threaded OpenBLAS only adds synchronisation there. Measured on the 2-core machine,
    TFHO + polish of the 10-waypoint bench case took 1.12 s of CPU with OpenBLAS's default
    threads and 0.90 s with one. A multi-threaded BLAS also sums in another order: with one
    thread a local plan sums in the same order as the same task in a batch worker
    (:mod:`planner.parallel` runs every item with one thread too).
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=PLAN_THREADS)


def one_blas_thread_call(func: _F) -> _F:
    """Decorator: ``func`` runs inside :func:`one_blas_thread`."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with one_blas_thread():
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def nproc() -> int:
    """CPUs this process may use (what ``nproc`` prints)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (Linux), else ``platform.processor()``."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"
