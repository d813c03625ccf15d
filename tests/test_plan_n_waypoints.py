"""Any number of waypoints through the command line (issue 10).

A 10-waypoint UR5 task and a 20-waypoint Panda task with velocity, acceleration and jerk limits
are planned by ``planner plan --family 353``; report, CSV and HTML are written, and the plan is
feasible under an independent dense check: the polynomials are rebuilt from the report's
durations with the DENSE linear system (numpy.linalg.solve, not the planner's banded solver) and
sampled at 2,000 points per piece.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner._io import robots_dir
from planner.case import load_waypoints
from planner.trajectory.piecewise import linear_system, piece_degrees


def _plan(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=900,
    )


def _dense_check(W: np.ndarray, durations: np.ndarray, limits: dict) -> dict[str, float]:
    """Max |value| / limit over 2,000 samples per piece, per quantity, from the dense system."""
    n = W.shape[1]
    degs = piece_degrees(W.shape[0])
    worst = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0, "knot": 0.0}
    for j in range(n):
        A, b = linear_system(W[:, j], durations)
        sol = np.linalg.solve(A, b)
        k = 0
        for i, (deg, d) in enumerate(zip(degs, durations, strict=True)):
            c = sol[k : k + deg + 1][::-1]  # descending powers for numpy.polyval
            k += deg + 1
            tau = np.linspace(0.0, d, 2000)
            worst["knot"] = max(
                worst["knot"],
                abs(np.polyval(c, 0.0) - W[i, j]),
                abs(np.polyval(c, d) - W[i + 1, j]),
            )
            for order, key in ((1, "velocity"), (2, "acceleration"), (3, "jerk")):
                vals = np.polyval(np.polyder(c, order), tau)
                worst[key] = max(worst[key], float(np.abs(vals).max() / limits[key][j]))
    return worst


@pytest.mark.parametrize(
    ("task", "robot", "n_points"), [("ur5_10", "ur5", 10), ("panda_20", "panda", 20)]
)
def test_many_waypoints_through_the_cli(tmp_path, task, robot, n_points):
    path = robots_dir() / "tasks" / f"{task}.toml"
    out = tmp_path / task
    res = _plan(
        "--waypoints", str(path), "--family", "353", "--runs", "0", "--fes", "6000",
        "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    for name in ("report.md", "report.json", "trajectory.csv", "animation.html"):
        assert (out / name).is_file(), name
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["robot"] == robot and rep["n_waypoints"] == n_points
    d = np.array(rep["synchronized_coupled"]["durations_s"])
    assert d.shape == (n_points - 1,)
    assert rep["synchronized_coupled"]["feasible"]
    # the plan is never worse than the reference solver
    assert rep["plan_total_s"] <= rep["synchronized_coupled"]["reference_total_s"] + 1e-9
    spec = load_waypoints(path)
    W = np.asarray(spec.joints)
    lims = {
        "velocity": np.asarray(spec.velocity),
        "acceleration": np.asarray(spec.acceleration),
        "jerk": np.asarray(spec.jerk),
    }
    worst = _dense_check(W, d, lims)
    assert worst["velocity"] <= 1 + 1e-9 and worst["acceleration"] <= 1 + 1e-9
    assert worst["jerk"] <= 1 + 1e-9 and worst["knot"] < 1e-9
    # some limit binds: the plan is as short as the limits allow
    assert max(worst["velocity"], worst["acceleration"], worst["jerk"]) > 0.999
    rows = list(csv.reader((out / "trajectory.csv").open(encoding="utf-8")))
    data = np.array(rows[1:], dtype=float)
    assert rows[0][0] == "t" and data.shape[1] == 1 + 4 * W.shape[1]
    assert data[-1, 0] == pytest.approx(d.sum(), abs=1e-9)
    md = (out / "report.md").read_text(encoding="utf-8")
    assert f"{n_points} waypoints" in md


def _short_second_row(text: str) -> str:
    """The task text with its second waypoint row cut to 3 values."""
    lines = text.splitlines()
    rows = [i for i, ln in enumerate(lines) if ln.strip().startswith("[") and "," in ln]
    i = rows[1]
    lines[i] = "  [" + ", ".join(lines[i].strip(" [],").split(",")[:3]) + "],"
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.split("joints_deg = [")[0] + "joints_deg = [[0, 0, 0, 0, 0, 0]]\n\n[limits]\n"
         "velocity_deg_s = 90.0\n", "at least 2 waypoints"),
        (lambda t: _short_second_row(t), "row 2 has 3 values"),
        (lambda t: t + "\n[search]\nmanual_durations_s = [4.0, 4.0]\n", "6 waypoints need 5"),
    ],
    ids=["one waypoint", "short row", "manual durations count"],
)  # fmt: skip
def test_bad_waypoint_counts_exit_2_with_one_line(tmp_path, edit, message):
    text = (robots_dir() / "tasks" / "ur5_6.toml").read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(text), encoding="utf-8")
    res = _plan("--waypoints", str(bad), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert res.returncode == 2
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / "o").exists()
