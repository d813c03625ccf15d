"""Input hardening (issue 15): every bad value of the "found when tried" list gets a planner error
whose one-line message names the value and what was expected; readers stop at their byte cap
on pipes and endless devices; no warnings on stderr under ``--quiet``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import planner.viz.animation as animation_mod
from planner import Robot
from planner._io import REPO_ROOT, read_text_capped
from planner.cli import main
from planner.errors import (
    DataFileNotFoundError,
    FileFormatError,
    InputError,
    OptimizerError,
    PlannerError,
)
from planner.optimize import minimize


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("irb2600-paper")


# ------------------------------------------------------------------------------------ IK
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_iter": 2.5}, r"max_iter must be an integer >= 1, got 2\.5"),
        ({"max_iter": True}, r"max_iter must be an integer"),
        ({"restarts": 2.5}, r"restarts must be an integer >= 0, got 2\.5"),
        ({"restarts": -1}, r"restarts must be an integer >= 0, got -1"),
        ({"seed": "x"}, r"seed must be None, a non-negative integer or a numpy Generator, got 'x'"),
        ({"seed": -3}, r"seed must be .* got -3"),
        ({"pos_tol": float("nan")}, r"pos_tol must be a finite number > 0 \(m\), got nan"),
        ({"rot_tol": 0.0}, r"rot_tol must be a finite number > 0"),
        ({"max_step": float("inf")}, r"max_step must be a finite number > 0"),
    ],
)
def test_ik_arguments(robot, kwargs, match):
    with pytest.raises(InputError, match=match):
        robot.ik(robot.fk(np.zeros(6)), **kwargs)


def test_ik_nan_targets_fail_fast(robot):
    T = robot.fk(np.zeros(6))
    Tn = T.copy()
    Tn[0, 3] = np.nan
    se3 = pin.SE3(np.eye(3), np.array([np.nan, 0.0, 1.0]))
    for target, match in (
        (Tn, "NaN"),
        (np.array([np.nan, 0.0, 1.0]), "NaN"),
        (se3, r"SE3\) contains NaN"),  # used to run all 41 starts
        ("x", "target must be"),
        (None, "target must be"),
        ([["a"] * 4] * 4, "target must be"),
    ):
        t0 = time.perf_counter()
        with pytest.raises(InputError, match=match):
            robot.ik(target)
        assert time.perf_counter() - t0 < 5.0  # refused, not searched (generous: loaded host)
    assert robot.ik(T, seed=np.random.SeedSequence(3)).success  # still a valid seed


def test_lock_joints_values(robot):
    urdf = robot.urdf_path
    for value, match in (
        (float("nan"), r"lock_joints\['joint_1'\] = nan; expected a finite number"),
        (float("inf"), r"expected a finite number"),
        ("0.5", r"lock_joints\['joint_1'\] = '0\.5'; expected a finite number"),
        (100.0, r"outside the joint's range"),
    ):
        with pytest.raises(InputError, match=match):
            Robot.from_urdf(urdf, lock_joints={"joint_1": value})
    with pytest.raises(InputError, match="no such joint"):
        Robot.from_urdf(urdf, lock_joints={"nope": 0.0})
    assert Robot.from_urdf(urdf, lock_joints={"joint_1": 0.25}).nq == 5


def test_robot_data_missing_is_a_clear_planner_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PLANNER_ROBOTS_DIR", str(tmp_path))
    with pytest.raises(DataFileNotFoundError, match=r"irb2600_paper\.urdf not found in") as exc:
        Robot.load("irb2600-paper")
    assert isinstance(exc.value, PlannerError) and isinstance(exc.value, FileNotFoundError)
    assert "PLANNER_ROBOTS_DIR" in str(exc.value)
    with pytest.raises(PlannerError, match="robot name must be a string"):
        Robot.load(None)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------ minimize
@pytest.mark.parametrize(
    ("objective", "match"),
    [
        (lambda X: 1.0, r"returned a scalar float \(1\.0\); expected 30 values"),
        (lambda X: None, r"returned None; expected 30 values"),
        (lambda X: X, r"returned an array of shape \(30, 2\) .* expected 30 values"),
        (lambda X: [1.0, 2.0], r"returned a list of length 2; expected 30 values"),
        (lambda X: np.float64(3.0), r"returned a scalar float64"),
        (lambda X: ["a"] * len(X), r"not numeric"),
    ],
)
def test_minimize_reports_what_the_objective_returned(objective, match):
    with pytest.raises(OptimizerError, match=match):
        minimize(objective, [[0.0, 1.0], [0.0, 1.0]], max_fes=100, seed=0)


def test_minimize_refuses_overflowing_bounds():
    f = lambda X: (X**2).sum(axis=1)  # noqa: E731
    with pytest.raises(OptimizerError, match=r"beyond \+-1e\+100.*overflow"):
        minimize(f, [[-1e308, 1e308]] * 2, max_fes=100, seed=0)
    with pytest.raises(OptimizerError, match=r"must be finite, got row 1"):
        minimize(f, [[0.0, 1.0], [-np.inf, 1.0]], max_fes=100, seed=0)
    # wide but safe boxes still work and stay finite
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = minimize(f, [[-1e100, 1e100]] * 30, max_fes=300, seed=0)
    assert np.isfinite(r.fun)
    # an objective of shape (m, 1) is accepted (a column of values)
    r = minimize(lambda X: (X**2).sum(axis=1, keepdims=True), [[-1.0, 1.0]] * 2, max_fes=200,
                 seed=0)
    assert r.fun < 0.5


# ------------------------------------------------------------------------------------ figures
def test_ablation_figure_warns_nothing_when_runs_start_late(tmp_path):
    """Grid points before a run's first history entry are NaN in every run: no All-NaN or
    empty-slice warnings (they reached stderr under --quiet)."""
    import importlib

    figures = importlib.import_module("planner.report.figures")
    plot_ablation = figures.plot_ablation

    curves = {
        "TFHO": [(np.array([600, 1200, 1500]), np.array([5.0, 4.2, 4.13]))] * 3,
        "PSO": [(np.array([900, 1500]), np.array([5.5, 4.3]))],
    }
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plot_ablation(tmp_path / "a.png", curves, max_fes=1500, reference=4.1)
        plot_ablation(tmp_path / "b.png", curves, max_fes=1500, reference=None)
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"


def test_plan_quiet_prints_nothing_on_stderr(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT), MPLBACKEND="Agg")
    r = subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--runs", "1", "--jobs", "1", "--fes", "600",
         "--quiet", "--no-animation", "--out", str(tmp_path / "o")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and r.stdout == ""


# ------------------------------------------------------------------------------------ readers
def _endless_pipe(header: bytes, line: bytes) -> tuple[str, threading.Thread, int]:
    """A pipe fed forever by a thread (until the reader closes it); returns /dev/fd path."""
    r, w = os.pipe()

    def feed() -> None:
        try:
            os.write(w, header)
            while True:
                os.write(w, line * 1000)
        except OSError:  # the reader closed its end: broken pipe
            pass
        finally:
            os.close(w)

    th = threading.Thread(target=feed, daemon=True)
    th.start()
    return f"/dev/fd/{r}", th, r


@pytest.mark.skipif(not Path("/dev/fd").exists(), reason="needs /dev/fd")
def test_trajectory_reader_stops_at_the_cap_on_pipes_and_devices(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(animation_mod, "MAX_CSV_BYTES", 1_000_000)
    with pytest.raises(FileFormatError, match=r"/dev/zero: trajectory file is over 1000000 bytes"):
        animation_mod.read_trajectory_csv("/dev/zero")
    path, th, r = _endless_pipe(b"t,q1\n", b"0.5,0.25\n")
    try:
        with pytest.raises(FileFormatError, match=r"over 1000000 bytes.*counted while reading"):
            animation_mod.read_trajectory_csv(path)
    finally:
        os.close(r)
        th.join(timeout=10)
    assert not th.is_alive()
    # the command line: one line, exit 2 (used to read 2.6 GB before a MemoryError)
    assert main(["animate", "--robot", "irb2600-paper", "--trajectory", "/dev/zero",
                 "-o", str(tmp_path / "a.html")]) == 2
    err = capsys.readouterr().err
    assert "over 1000000 bytes" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "a.html").exists()


@pytest.mark.skipif(not Path("/dev/fd").exists(), reason="needs /dev/fd")
def test_text_reader_counts_bytes_on_pipes():
    path, th, r = _endless_pipe(b"", b"# comment\n")
    try:
        with pytest.raises(FileFormatError, match=r"over 50000 bytes, larger than allowed"):
            read_text_capped(path, 50_000, "DH file", "TOML")
    finally:
        os.close(r)
        th.join(timeout=10)
    # a small pipe is read whole
    rr, ww = os.pipe()
    os.write(ww, b"x = 1\n")
    os.close(ww)
    try:
        assert read_text_capped(f"/dev/fd/{rr}", 50_000, "DH file", "TOML") == "x = 1\n"
    finally:
        os.close(rr)
