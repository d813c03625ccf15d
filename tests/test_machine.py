"""Process settings the planner plans with (planner._machine): glibc's malloc keeping freed
memory, measured by the page faults of a real feasibility check in a fresh process."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# A fresh interpreter: 4,096 velocity checks of the paper case's joint 1 (what
# scripts/bench_trajectory.py measures), the minor page faults of 50 calls, before and after
# keep_freed_memory().
CHILD = r"""
import json, resource, sys
import numpy as np
from planner._machine import keep_freed_memory
from planner.constraints.limits import JointLimits, check_feasibility
w = np.array([0.0, 0.6, 1.2, 1.0])
lim = JointLimits(velocity=[1.4])
t = np.random.default_rng(0).uniform(0.1, 4.0, (4096, 3))

def faults():
    check_feasibility(w, t, lim, validate=False)
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        check_feasibility(w, t, lim, validate=False)
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0) / 50

before = faults()
kept = keep_freed_memory()
again = keep_freed_memory()
print(json.dumps({"before": before, "kept": kept, "again": again, "after": faults()}))
"""


def run_child(**env: str) -> dict:
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "PLAN_MALLOC"))}
    clean.pop("GLIBC_TUNABLES", None)
    out = subprocess.run(
        [sys.executable, "-c", CHILD],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
        env={**clean, **env, "PYTHONPATH": str(REPO)},
    )
    return json.loads(out.stdout)


glibc_only = pytest.mark.skipif(
    platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's (elsewhere a no-op)"
)


@glibc_only
def test_kept_freed_memory_removes_the_page_faults_of_a_check() -> None:
    got = run_child()
    assert got["kept"] is True and got["again"] is True
    # glibc's defaults give the check's ~1.3 MB of temporaries back to the system after each
    # call (200 faults per call measured here); kept, they are reused.
    assert got["after"] < 5, got
    assert got["after"] < got["before"] / 10, got


@glibc_only
@pytest.mark.parametrize(
    "env",
    [{"MALLOC_TRIM_THRESHOLD_": "65536"}, {"MALLOC_ARENA_MAX": "2", "PLAN_MALLOC": "default"}],
)
def test_a_users_malloc_choice_is_never_overridden(env: dict[str, str]) -> None:
    got = run_child(**env)
    assert got["kept"] is False and got["again"] is False


def test_planning_call_runs_with_one_blas_thread_and_returns_the_value() -> None:
    from threadpoolctl import threadpool_info

    from planner._machine import PLAN_THREADS, planning_call

    @planning_call
    def threads(x: int) -> tuple[int, list[int]]:
        return x, [i["num_threads"] for i in threadpool_info()]

    value, inside = threads(7)
    assert value == 7
    assert all(n == PLAN_THREADS for n in inside)
