"""Batch planning (issue 15): many task files planned into one folder with real joblib processes
and a real Dask cluster (tests/conftest.py), results identical to the local run, one failing
task reported while the others finish, interrupted or repeated batches resume without
replanning, and the ``planner batch`` command line."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner._io import REPO_ROOT, read_toml
from planner.case.batch import MARKER, BatchSettings, run_batch
from planner.case.tasks import task_refs
from planner.errors import InputError

#: Small budgets: the timing problems of these tasks are tiny.
SETTINGS = BatchSettings(max_fes=300, animation=False, toppra=False, command="test")


@pytest.fixture(scope="module")
def local_run(arm2_tasks, tmp_path_factory):
    refs = task_refs([str(arm2_tasks / f"{n}.toml") for n in ("a3", "bad", "b2")])
    out = tmp_path_factory.mktemp("batch") / "out"
    return refs, out, run_batch(refs, out, SETTINGS, n_jobs=2)


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_failing_task_is_reported_and_the_others_finish(local_run):
    refs, out, res = local_run
    assert [r.task for r in res.rows] == ["a3", "bad", "b2"]
    st = {r.task: r for r in res.rows}
    assert st["a3"].status == st["b2"].status == "planned"
    assert st["bad"].status == "failed"
    assert "InputError" in st["bad"].error and "outside the robot's range" in st["bad"].error
    assert "\n" not in st["bad"].error
    # the jerk-limited family plans when acceleration and jerk limits are given (auto)
    assert st["a3"].method == "jerk-limited" and st["b2"].method == "353"
    for name in ("a3", "b2"):
        for f in ("report.md", "report.json", "trajectory.csv", MARKER, "figures/joints.png"):
            assert (out / name / f).is_file(), (name, f)
    assert (out / "bad" / "error.txt").is_file() and not (out / "bad" / MARKER).exists()
    assert "Traceback" in (out / "bad" / "error.txt").read_text()
    assert not list(out.glob(".*.tmp"))  # no temporary folders left


def test_the_summary_files_agree_with_the_rows(local_run):
    _, out, res = local_run
    rows = _csv(out / "summary.csv")
    assert list(rows[0]) == ["task", "source", "status", "method", "total_s", "feasible",
                             "compute_s", "cpu_s", "n_points", "n_joints", "error"]
    for r, row in zip(res.rows, rows, strict=True):
        assert row["task"] == r.task and row["status"] == r.status
        if r.total_s is None:
            assert row["total_s"] == "" and row["error"] == r.error
        else:
            assert float(row["total_s"]) == pytest.approx(r.total_s, abs=1e-6)
            assert row["feasible"] == "true"
    md = (out / "summary.md").read_text()
    assert "| task | method | total (s) | feasible | compute (s) |" in md
    assert "2 planned, 0 resumed" in md and "1 failed" in md


def _fd_check(folder: Path, task_file: Path) -> None:
    """Independent check of a written plan: its samples start and end at rest on the task's
    first and last waypoint, the knots include every waypoint, and the finite-difference
    velocity of the positions stays within the task's velocity limits."""
    data = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)
    t, q = data[:, 0], data[:, 1:3]
    spec = read_toml(task_file, "task file")
    W = np.array(spec["waypoints"]["joints_rad"])
    vmax = np.array(spec["limits"]["velocity_rad_s"])
    rep = json.loads((folder / "report.json").read_text())
    assert t[0] == 0.0 and t[-1] == pytest.approx(rep["plan_total_s"], abs=1e-9)
    assert np.allclose(q[0], W[0], atol=1e-9) and np.allclose(q[-1], W[-1], atol=1e-9)
    for w in W:  # every waypoint is passed
        assert np.min(np.abs(q - w).max(axis=1)) < 1e-6
    v = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(v <= vmax * (1 + 1e-3))


def test_the_written_plans_pass_an_independent_check(local_run, arm2_tasks):
    _, out, _ = local_run
    for name in ("a3", "b2"):
        _fd_check(out / name, arm2_tasks / f"{name}.toml")


def test_dask_cluster_gives_the_local_results(local_run, arm2_tasks, dask_scheduler, tmp_path):
    refs, out, res = local_run
    # the workers plan from the task files' bytes, read here: the files may be gone
    copies = tmp_path / "tasks"
    copies.mkdir()
    for name in ("a3", "b2", "arm2"):
        ext = ".urdf" if name == "arm2" else ".toml"
        (copies / f"{name}{ext}").write_bytes((arm2_tasks / f"{name}{ext}").read_bytes())
    good = task_refs([str(copies / "a3.toml"), str(copies / "b2.toml")])
    for name in ("a3", "b2"):
        (copies / f"{name}.toml").unlink()
    dres = run_batch(good, tmp_path / "dask", SETTINGS, dask_scheduler=dask_scheduler)
    assert dres.layout == f"dask {dask_scheduler}"
    local = {r.task: r for r in res.rows}
    for r in dres.rows:
        assert r.status == "planned"
        assert (r.method, r.total_s, r.feasible) == (
            local[r.task].method, local[r.task].total_s, local[r.task].feasible)
        a = (out / r.task / "trajectory.csv").read_bytes()
        b = (tmp_path / "dask" / r.task / "trajectory.csv").read_bytes()
        assert a == b, r.task  # byte for byte
        ja = json.loads((out / r.task / "report.json").read_text())
        jb = json.loads((tmp_path / "dask" / r.task / "report.json").read_text())
        for key in ("plan_total_s", "synchronized_coupled", "per_joint", "checks"):
            assert ja[key] == jb[key], (r.task, key)


def test_resume_skips_finished_tasks_and_replans_changed_ones(local_run, arm2_tasks, tmp_path):
    import shutil

    refs, out, _ = local_run
    work = tmp_path / "out"
    shutil.copytree(out, work)
    stamp = {n: (work / n / MARKER).stat().st_mtime_ns for n in ("a3", "b2")}
    again = run_batch(refs, work, SETTINGS, n_jobs=1)
    st = {r.task: r for r in again.rows}
    assert st["a3"].status == st["b2"].status == "resumed"
    assert st["bad"].status == "failed"  # failures are retried
    assert {n: (work / n / MARKER).stat().st_mtime_ns for n in stamp} == stamp  # untouched
    assert st["a3"].total_s == {r.task: r for r in local_run[2].rows}["a3"].total_s
    assert "2 resumed" in (work / "summary.md").read_text()
    # a changed task file (a slower velocity limit) is planned again, the other resumes
    tasks = tmp_path / "tasks"
    shutil.copytree(arm2_tasks, tasks)
    b2 = tasks / "b2.toml"
    b2.write_text(b2.read_text().replace("[2.0, 2.5]", "[1.0, 2.5]"))
    changed = task_refs([str(tasks / "a3.toml"), str(b2)])
    third = run_batch(changed, work, SETTINGS, n_jobs=1)
    st3 = {r.task: r for r in third.rows}
    assert st3["a3"].status == "resumed" and st3["b2"].status == "planned"
    assert st3["b2"].total_s > st["b2"].total_s  # slower joint 1: a longer plan
    # other settings (anything a plan depends on) do not match the marker: planned again
    from planner.case.batch import _job_key

    key = _job_key(changed[0], SETTINGS)
    assert key == json.loads((work / "a3" / MARKER).read_text())["key"]
    assert _job_key(changed[0], SETTINGS) == _job_key(task_refs([str(tasks / "a3.toml")])[0],
                                                      SETTINGS)  # fmt: skip
    for other in (BatchSettings(max_fes=301, animation=False, toppra=False),
                  BatchSettings(max_fes=300, animation=False, toppra=False, seed=1),
                  BatchSettings(max_fes=300, animation=True, toppra=False)):  # fmt: skip
        assert _job_key(changed[0], other) != key
    # the command line is not part of it
    assert _job_key(changed[0], BatchSettings(max_fes=300, animation=False, toppra=False,
                                              command="other")) == key  # fmt: skip


def test_an_interrupted_batch_keeps_what_finished(arm2_tasks, tmp_path, monkeypatch):
    """Ctrl-C while the second task plans: the first one's folder and marker stay, the summary
    marks the second 'not run', and the next run plans only that one."""
    import planner.case.batch as batch

    twin = tmp_path / "b2x.toml"  # a second cheap task: the same motion under another name
    twin.write_text((arm2_tasks / "b2.toml").read_text())
    (tmp_path / "arm2.urdf").write_bytes((arm2_tasks / "arm2.urdf").read_bytes())
    refs = task_refs([str(arm2_tasks / "b2.toml"), str(twin)])
    real = batch.plan_task
    calls = []

    def interrupt_the_second(job):
        calls.append(job.ref.name)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(batch, "plan_task", interrupt_the_second)
    with pytest.raises(KeyboardInterrupt):
        run_batch(refs, tmp_path / "out", SETTINGS, n_jobs=1)
    assert calls == ["b2", "b2x"]
    assert (tmp_path / "out" / "b2" / MARKER).is_file()
    assert not (tmp_path / "out" / "b2x").exists()
    rows = _csv(tmp_path / "out" / "summary.csv")
    assert [(r["task"], r["status"]) for r in rows] == [("b2", "planned"), ("b2x", "not run")]
    monkeypatch.setattr(batch, "plan_task", real)
    res = run_batch(refs, tmp_path / "out", SETTINGS, n_jobs=1)
    assert [r.status for r in res.rows] == ["resumed", "planned"]


def test_bad_batch_arguments():
    with pytest.raises(InputError, match="not found"):
        task_refs(["no/such/task.toml"])
    with pytest.raises(InputError, match="same name"):
        task_refs([str(REPO_ROOT / "robots/tasks/ur5_3.toml")] * 2)
    with pytest.raises(InputError, match="unknown built-in"):
        task_refs(["@nothing"])
    with pytest.raises(InputError, match="method"):
        BatchSettings(method="fast").validate()
    with pytest.raises(InputError, match="max_fes"):
        BatchSettings(max_fes=0).validate()


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", "batch", *args],
        capture_output=True, text=True, cwd=cwd, timeout=600,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
    )  # fmt: skip


def test_cli_resumes_reports_the_failure_and_exits_1(local_run, tmp_path):
    import shutil

    refs, out, _ = local_run
    work = tmp_path / "out"
    shutil.copytree(out, work)
    r = _cli(*[x.spec for x in refs], "--out", str(work), "--fes", "300", "--no-animation",
             "--no-toppra", "--quiet", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 1, r.stderr
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert err == [ln for ln in err if ln.startswith("planner batch: task bad failed")]
    assert len(err) == 1
    rows = _csv(work / "summary.csv")
    assert [x["status"] for x in rows] == ["resumed", "failed", "resumed"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["missing.toml", "--out", "o"], "task file 'missing.toml' not found"),
        (["@paper", "--out", "o", "--jobs", "0"], "--jobs must be"),
        (["@paper"], "required: -o/--out"),
        (["@paper", "--out", "o", "--family", "fast"], "invalid choice: 'fast'"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, args, needle):
    from planner.cli import main

    monkeypatch.chdir(tmp_path)
    try:
        code = main(["batch", *args])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    assert code == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], lines
    assert not (tmp_path / "o").exists()
