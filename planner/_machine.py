"""What machine a benchmark ran on (for the benchmark scripts' reports), and the process
settings the planner plans with (one BLAS thread, glibc's malloc keeping freed memory)."""

from __future__ import annotations

import ctypes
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


#: glibc malloc settings of :func:`keep_freed_memory` (bytes): blocks up to ``MMAP_THRESHOLD``
#: come from the heap, and up to ``TRIM_THRESHOLD`` of free memory stays at its top.
MMAP_THRESHOLD = 32 * 2**20  # glibc's largest allowed value on 64-bit systems
TRIM_THRESHOLD = 64 * 2**20
#: Environment variables that mean the user chose the malloc settings (never overridden).
MALLOC_ENV = (
    "MALLOC_MMAP_THRESHOLD_",
    "MALLOC_TRIM_THRESHOLD_",
    "MALLOC_TOP_PAD_",
    "MALLOC_MMAP_MAX_",
    "GLIBC_TUNABLES",
)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's <malloc.h>
_kept: bool | None = None


def keep_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory for reuse, once per process; True if it was set.

    The planner's array temporaries are allocated and freed thousands of times per plan. With
    glibc's defaults, a block of more than 128 KiB (raised dynamically as such blocks are freed)
    is mapped fresh, and free memory of more than twice that at the top of the heap is given
    back to the system: the next call takes it again and page-faults on every 4 KiB page.
    Measured on the 2-core AMD EPYC machine: the 50-waypoint bench plan in a fresh process
    page-faulted 190,000-347,000 times and took 2.2-3.1 s; with these settings almost never,
    1.6-2.3 s (the 4,096-triple velocity check: 2.4 -> 5.8 M/s per joint). This
    sets ``M_MMAP_THRESHOLD`` = :data:`MMAP_THRESHOLD` and ``M_TRIM_THRESHOLD`` =
    :data:`TRIM_THRESHOLD` (``mallopt``) for the rest of the process: at most 64 MiB of freed
    memory stays mapped. It does nothing (False) where the C library is not glibc, or if any of
    :data:`MALLOC_ENV` is set (the user's or the cluster's choice, e.g. Dask's nanny sets
    ``MALLOC_TRIM_THRESHOLD_``), or if ``PLAN_MALLOC=default``.
    """
    global _kept
    if _kept is None:
        _kept = False
        chosen = any(k in os.environ for k in MALLOC_ENV)
        if not chosen and os.environ.get("PLAN_MALLOC", "") != "default":
            if platform.libc_ver()[0] == "glibc":
                try:
                    mallopt = ctypes.CDLL(None).mallopt
                except (OSError, AttributeError, TypeError):  # pragma: no cover
                    mallopt = None
                if mallopt is not None:
                    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
                    mallopt.restype = ctypes.c_int
                    _kept = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
                        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
                    )
    return _kept


def planning_call(func: _F) -> _F:
    """Decorator: ``func`` runs inside :func:`one_blas_thread`, after :func:`keep_freed_memory`."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        keep_freed_memory()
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
