"""The Cartesian moves as one family of the registry (issue 23): ``planner plan``, ``batch``
and ``pareto`` on a ``[[moves]]`` task, through the CLI."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cartesian.plan import plan_moves
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.families import (
    CARTESIAN,
    FAMILIES,
    JERK_LIMITED,
    PARETO_CHOICES,
    PLAN_CHOICES,
    REGISTRY,
    family,
    family_for_task,
    resolve_family,
)

ROOT = Path(__file__).resolve().parents[1]
MOVES = ROOT / "robots" / "tasks" / "irb2600_moves.toml"
JOINT_TASK = ROOT / "robots" / "tasks" / "ur5_3.toml"


def _cli(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", *argv], capture_output=True, text=True, cwd=cwd,
        timeout=600,
    )  # fmt: skip


def test_cartesian_is_a_family_of_the_registry():
    assert CARTESIAN in REGISTRY and CARTESIAN not in FAMILIES
    assert family("cartesian") is CARTESIAN and family("moves") is CARTESIAN
    assert CARTESIAN.task == "moves" and not CARTESIAN.has_pareto
    assert all(f.has_pareto for f in FAMILIES)
    # its planner entry is planner.cartesian's plan_moves
    from planner.families import _load

    assert _load(CARTESIAN.planner) is plan_moves
    assert PLAN_CHOICES == ("auto", "353", "jerk-limited", "cartesian")
    assert PARETO_CHOICES == ("auto", "353", "jerk-limited")
    assert family_for_task(None, "moves") is CARTESIAN
    assert family_for_task("auto", "moves") is CARTESIAN
    lim = JointLimits.uniform(3, velocity=1.0, acceleration=2.0, jerk=10.0)
    assert family_for_task("auto", "waypoints", lim) is JERK_LIMITED
    with pytest.raises(InputError, match="--family 353 plans a joint-space waypoint task"):
        family_for_task("353", "moves")
    # a waypoint task never plans with the Cartesian family, silently or otherwise
    with pytest.raises(InputError, match="family cartesian plans a \\[\\[moves\\]\\] program"):
        resolve_family("cartesian", lim)
    with pytest.raises(InputError):
        CARTESIAN.problem(None, lim)


def test_plan_family_mismatch_is_one_line_exit_2(tmp_path):
    r = _cli("plan", "--waypoints", str(MOVES), "--family", "353", "--out",
             str(tmp_path / "a"), "--quiet", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "--family 353" in line and "[[moves]]" in line and "auto, cartesian" in line
    assert not (tmp_path / "a").exists()
    r = _cli("plan", "--waypoints", str(JOINT_TASK), "--family", "cartesian", "--out",
             str(tmp_path / "b"), "--quiet", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "--family cartesian" in line and "auto, 353, jerk-limited" in line
    assert not (tmp_path / "b").exists()


def test_pareto_refuses_a_moves_task_in_one_line(tmp_path):
    r = _cli("pareto", "--waypoints", str(MOVES), "--out", str(tmp_path / "p"), "--quiet",
             cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "no Pareto front" in line and "353, jerk-limited" in line and "planner plan" in line
    assert not (tmp_path / "p").exists()
    r = _cli("pareto", "--waypoints", str(MOVES), "--family", "cartesian", cwd=tmp_path)
    assert r.returncode == 2 and "invalid choice: 'cartesian'" in r.stderr


def test_batch_plans_a_moves_task(tmp_path):
    out = tmp_path / "b"
    r = _cli("batch", str(MOVES), "--out", str(out), "--no-animation", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    with (out / "summary.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["method"] == "cartesian" and row["status"] == "planned"
    assert row["feasible"].lower() == "true"
    # the row's total is the written trajectory's duration (its last sample is the end)
    with (out / "irb2600_moves" / "trajectory.csv").open() as fh:
        rows = [ln for ln in csv.reader(fh) if ln and not ln[0].startswith("#")]
    t_end = float(rows[-1][0])
    assert float(row["total_s"]) == pytest.approx(t_end, abs=0.01)
    rd = json.loads((out / "irb2600_moves" / "report.json").read_text())
    assert float(row["total_s"]) == pytest.approx(rd["duration_s"], abs=1e-4)
    # the same command again resumes it
    r = _cli("batch", str(MOVES), "--out", str(out), "--no-animation", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    with (out / "summary.csv").open() as fh:
        assert next(csv.DictReader(fh))["status"] == "resumed"
    # a family of the other task kind fails the task with one line, exit 1
    r = _cli("batch", str(MOVES), "--out", str(tmp_path / "c"), "--family", "353", "--quiet",
             cwd=tmp_path)  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "irb2600_moves failed" in line and "--family 353" in line
