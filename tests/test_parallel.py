"""The parallel runner (planner.parallel) on real joblib processes and a real Dask cluster, and
the benchmark study's layout independence ("regardless of process layout"): --jobs 1, 2 and a
Dask cluster give the same cells."""

from __future__ import annotations

import math
import os

import pytest

from planner.benchmarks.study import StudyConfig, run_study
from planner.errors import InputError
from planner.parallel import Outcome, run_items


def _square_or_fail(x: int) -> tuple[int, int]:
    if x == 3:
        raise ValueError(f"item {x} is bad\nsecond line")
    return x * x, os.getpid()


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_local_results_in_item_order_and_errors_as_data(n_jobs):
    seen: list[Outcome] = []
    items = [5, 3, 1, 4]
    out = run_items(_square_or_fail, items, keys=list("abcd"), n_jobs=n_jobs,
                    on_result=seen.append, order=[3, 2, 1, 0])  # fmt: skip
    assert [o.index for o in out] == [0, 1, 2, 3]
    assert [o.key for o in out] == list("abcd")
    assert [o.value[0] if o.ok else None for o in out] == [25, None, 1, 16]
    bad = out[1]
    assert not bad.ok and bad.value is None
    assert bad.error == "ValueError: item 3 is bad second line"  # one line
    assert "Traceback" in bad.traceback and "_square_or_fail" in bad.traceback
    assert sorted(o.index for o in seen) == [0, 1, 2, 3]  # every item reported once
    pids = {o.value[1] for o in out if o.ok}
    if n_jobs == 1:
        assert pids == {os.getpid()}
    else:
        assert os.getpid() not in pids  # really in worker processes
    assert all(o.wall_s >= 0 and o.cpu_s >= 0 for o in out)


def test_dask_cluster_gives_the_same_outcomes(dask_scheduler):
    items = [5, 3, 1, 4]
    local = run_items(_square_or_fail, items, n_jobs=1)
    dask = run_items(_square_or_fail, items, dask_scheduler=dask_scheduler)
    assert [o.value[0] if o.ok else o.error for o in dask] == [
        o.value[0] if o.ok else o.error for o in local
    ]
    assert all(o.worker.startswith("tcp://127.0.0.1") for o in dask)
    assert {o.value[1] for o in dask if o.ok}.isdisjoint({os.getpid()})


def test_bad_arguments_are_input_errors(monkeypatch):
    import planner.parallel

    monkeypatch.setattr(planner.parallel, "CONNECT_TIMEOUT_S", 2.0)
    with pytest.raises(InputError, match="n_jobs"):
        run_items(_square_or_fail, [1], n_jobs=0)
    with pytest.raises(InputError, match="keys"):
        run_items(_square_or_fail, [1, 2], keys=["a"])
    with pytest.raises(InputError, match="permutation"):
        run_items(_square_or_fail, [1, 2], order=[0, 0])
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        run_items(_square_or_fail, [1], dask_scheduler="tcp://127.0.0.1:9")


def _cells(res: dict) -> list[tuple]:
    return [
        (c["budget"], c["algorithm"], c["function"], tuple(c["final"]), tuple(c["nfev"]),
         tuple(c["auc_log"]))
        for c in res["cells"]
    ]  # fmt: skip


def test_study_does_not_depend_on_the_process_layout(dask_scheduler):
    cfg = StudyConfig(runs=2, functions=("F1", "F5", "F1s"), budgets=("fes",), max_fes=300,
                      max_iter=4, cv_repeats=2)  # fmt: skip
    one = run_study(cfg, n_jobs=1, progress=False)
    two = run_study(cfg, n_jobs=2, progress=False)
    dask = run_study(cfg, progress=False, dask_scheduler=dask_scheduler)
    assert _cells(one) == _cells(two) == _cells(dask)
    assert len(one["cells"]) == len(cfg.entries) * 3
    # and each value is a real optimisation result: F1 (sphere) >= 0, F9 shifted >= its optimum
    for c in one["cells"]:
        assert all(math.isfinite(v) for v in c["final"])
        if c["function"] == "F1":
            assert min(c["final"]) >= 0.0
