"""The planner as a user meets it (issue 24): defaults made for a user's task.

The optimizer ablation and the manual 4 s-per-segment baseline are the paper's studies: a plan
of a task file runs neither unless asked for (``--runs N``, ``[search] manual_durations_s``),
while the paper's case keeps both.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from planner._io import robots_dir
from planner.case import load_paper_case
from planner.commands._common import case_from_args
from planner.commands.plan import PAPER_RUNS, ablation_runs


def _plan(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=900,
    )


def test_default_runs_paper_case_and_user_task():
    task = robots_dir() / "tasks" / "ur5_3.toml"
    user = case_from_args(None, task, None)
    assert user.paper is None and user.manual is None  # no hand-picked baseline in the file
    assert ablation_runs(None, user) == 0
    assert ablation_runs(4, user) == 4
    paper = load_paper_case("paper")
    assert ablation_runs(None, paper) == PAPER_RUNS == 30
    assert ablation_runs(0, paper) == 0
    assert paper.manual.tolist() == [4.0, 4.0, 4.0]


def test_user_task_plan_runs_no_ablation_unless_asked(tmp_path):
    task = str(robots_dir() / "tasks" / "ur5_3.toml")
    common = ("--waypoints", task, "--fes", "600", "--no-animation", "--no-closed-loop")
    out = tmp_path / "plain"
    res = _plan(*common, "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["ablation"]["runs"] == 0
    assert rep["manual"] is None and rep["reduction_vs_manual_percent"] is None
    assert "reduction vs manual" not in res.stdout and "ablation (joint" not in res.stdout
    assert not (out / "figures" / "ablation.png").exists()
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "manual baseline" not in md and "Reduction against the manual" not in md

    asked = tmp_path / "asked"
    res = _plan(*common, "--runs", "2", "--jobs", "1", "--out", str(asked), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rep = json.loads((asked / "report.json").read_text(encoding="utf-8"))
    assert rep["ablation"]["runs"] == 2
    assert len(rep["ablation"]["TFHO"]["values"]) == 2
