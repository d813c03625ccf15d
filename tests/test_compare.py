"""The comparison suite (issue 11): every method on every task, results.md / results.json /
figure, the same numbers in one process, in joblib processes (through the script) and on a real
Dask cluster (tests/conftest.py), a failing task reported while the others are compared."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

from planner._io import REPO_ROOT, read_toml
from planner.case.compare import (
    METHOD_KEYS,
    POLY_RATIO_TARGET,
    SuiteSettings,
    check_targets,
    default_tasks,
    run_suite,
)
from planner.case.tasks import task_refs
from planner.errors import FileFormatError
from planner.report.compare import (
    DOC_BEGIN,
    DOC_END,
    suite_dict,
    suite_from_dict,
    update_docs,
    write_suite,
)

SETTINGS = SuiteSettings(max_fes=300)


@pytest.fixture(scope="module")
def suite(arm2_tasks):
    refs = task_refs([str(arm2_tasks / f"{n}.toml") for n in ("a3", "c4", "bad")])
    return refs, run_suite(refs, SETTINGS, n_jobs=1)


def test_every_method_on_every_task_and_the_failure_reported(suite):
    _, res = suite
    assert [t.task for t in res.tasks] == ["a3", "c4"]
    for t in res.tasks:
        assert [e.key for e in t.entries] == list(METHOD_KEYS)
        assert all(e.total_s > 0 and e.compute_s >= 0 for e in t.entries)
        assert t.n_joints == 2 and t.robot == "arm2"
    assert [f.task for f in res.failures] == ["bad"]
    assert "outside the robot's range" in res.failures[0].error
    assert res.layout == "1 process"
    # the case without acceleration/jerk limits gets the 3-5-3 plan's own peaks
    c4 = res.tasks[1]
    assert "polynomial plan's own peak" in c4.limits_source
    assert c4.entry("poly").acceleration_ratio == pytest.approx(1.0, abs=1e-9)


def _stop_total(W: np.ndarray, v, a, j) -> float:
    """ruckig rest-to-rest segments called directly: the stop-at-every-waypoint total."""
    n = W.shape[1]
    otg, inp, out = Ruckig(n), InputParameter(n), Trajectory(n)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(v), list(a), list(j)
    total = 0.0
    for k in range(W.shape[0] - 1):
        inp.current_position, inp.target_position = W[k].tolist(), W[k + 1].tolist()
        otg.calculate(inp, out)
        total += out.duration
    return total


def test_ruckig_stop_agrees_with_ruckig_called_directly(suite, arm2_tasks):
    _, res = suite
    spec = read_toml(arm2_tasks / "a3.toml", "task")
    W = np.array(spec["waypoints"]["joints_rad"])
    lim = spec["limits"]
    ref = _stop_total(W, lim["velocity_rad_s"], lim["acceleration_rad_s2"], lim["jerk_rad_s3"])
    assert res.tasks[0].entry("ruckig_stop").total_s == pytest.approx(ref, rel=1e-12)


def test_ratios_and_targets(suite):
    _, res = suite
    for t in res.tasks:
        jl = t.entry("jerk_limited")
        for e in t.entries:
            assert t.ratio(e.key) == pytest.approx(e.total_s / jl.total_s, rel=1e-15)
        c = check_targets(t)
        stop, poly = t.entry("ruckig_stop"), t.entry("poly")
        assert c.vs_stop == (jl.total_s <= stop.total_s + 1e-9) and c.vs_stop
        assert c.poly_ratio == pytest.approx(jl.total_s / poly.total_s)
        assert c.vs_poly == (c.poly_ratio <= POLY_RATIO_TARGET)
        assert c.time_target_s is None  # neither the paper's case nor N = 10
        # jerk-bounded methods have continuous acceleration; TOPP-RA's jumps
        for e in t.entries:
            assert (e.max_acceleration_jump < 1e-6) == e.jerk_bounded, e.key


def test_outputs(suite, tmp_path):
    _, res = suite
    d = write_suite(res, tmp_path / "cmp", command="test")
    assert (tmp_path / "cmp" / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((tmp_path / "cmp" / "results.json").read_text())
    assert data == json.loads(json.dumps(d)) and data["command"] == "test"
    # results.json gives the same result back (--from-results rewrites the outputs from it)
    assert suite_dict(suite_from_dict(data), "test") == data
    for t in data["tasks"]:
        jl = next(m for m in t["methods"] if m["method"] == "jerk_limited")
        for m in t["methods"]:
            assert m["ratio_to_jerk_limited"] == pytest.approx(m["total_s"] / jl["total_s"])
        assert t["targets"]["vs_stop"] is True
    assert [f["task"] for f in data["failures"]] == ["bad"]
    md = (tmp_path / "cmp" / "results.md").read_text()
    for needle in ("## Summary", "## Targets of the jerk-limited planner", "### a3", "### c4",
                   "## Failures", "| TOPP-RA, cubic spline |", "![duration ratios"):
        assert needle in md, needle
    # one table row per method in each task's table
    a3 = md.split("### a3", 1)[1].split("###", 1)[0]
    assert sum(line.startswith("| ") for line in a3.splitlines()) == 1 + len(METHOD_KEYS)


def _comparable(d: dict) -> list:
    """results.json without what depends on the layout or the machine's load."""
    out = []
    for t in d["tasks"]:
        methods = [{k: v for k, v in m.items() if k != "compute_s"} for m in t["methods"]]
        out.append((t["task"], t["n_points"], t["limits_source"], t["jerk_limited_stage"],
                    t["poly_planned_by"], methods))  # fmt: skip
    return out


def test_same_results_in_processes_and_on_a_dask_cluster(suite, arm2_tasks, dask_scheduler,
                                                         tmp_path):  # fmt: skip
    refs, res = suite
    local = _comparable(suite_dict(res))[:1]  # a3 (c4 is planned once only: time)
    # the script, two joblib processes; exit 1 because one task fails
    r = subprocess.run(
        [sys.executable, str(REPO_ROOT / "scripts" / "compare_planners.py"), "--tasks",
         refs[0].spec, refs[2].spec, "--jobs", "2", "--fes", "300", "--out",
         str(tmp_path / "jobs2"), "--quiet"],
        capture_output=True, text=True, cwd=tmp_path, timeout=900,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
    )  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert [ln for ln in r.stderr.splitlines() if ln.strip()] == [
        f"compare_planners.py: task bad failed: {res.failures[0].error}"
    ]
    two = json.loads((tmp_path / "jobs2" / "results.json").read_text())
    assert two["layout"] == "2 processes"
    assert _comparable(two) == local
    dres = run_suite(refs[:1], SETTINGS, dask_scheduler=dask_scheduler)
    assert dres.layout == f"dask {dask_scheduler}"
    assert _comparable(suite_dict(dres)) == local


def test_the_default_suite():
    refs = default_tasks()
    names = [r.name for r in refs]
    assert len(refs) >= 8 and len(set(names)) == len(names)
    assert names[:2] == ["irb2600-paper", "irb2600-datasheet"]
    for robot in ("ur5", "panda"):
        for n in (3, 6, 10):
            assert f"{robot}_{n}" in names
    for r in refs[2:]:
        assert r.path.is_file() and not r.display.startswith("/")


def test_update_docs_rewrites_only_the_marked_section(suite, tmp_path):
    _, res = suite
    doc = tmp_path / "comparison.md"
    doc.write_text(f"# Title\n\nkept\n\n{DOC_BEGIN}\nold\n{DOC_END}\n\nalso kept\n")
    update_docs(res, "cmd", docs_dir=tmp_path)
    text = doc.read_text()
    assert text.startswith("# Title\n\nkept\n\n") and text.endswith("\n\nalso kept\n")
    assert "old" not in text and "### Summary" in text and "#### a3" in text
    assert "](comparison.png)" in text and (tmp_path / "comparison.png").is_file()
    doc.write_text("# no markers\n")
    with pytest.raises(FileFormatError, match="markers"):
        update_docs(res, "cmd", docs_dir=tmp_path)
