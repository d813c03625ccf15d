"""The defects of issue 19 ("found when tried"), each through the real command line.

Every case writes real task / trajectory files into ``tmp_path`` and runs ``python -m planner``
in a subprocess: it ends in a plan (whose outputs are checked against independent numbers) or
in one line on stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

UR5_3 = [
    [0.000, -89.954, 89.954, -89.954, -89.954, 0.000],
    [22.310, -119.802, 134.359, -65.429, -134.660, -18.332],
    [-3.286, -92.698, 112.144, -114.047, -99.588, -64.152],
]
QUICK = ("--runs", "0", "--fes", "1500", "--no-animation", "--quiet")


def _rows(rows: list[list[float]]) -> str:
    return "[\n" + "".join(f"  {r!r},\n" for r in rows) + "]"


def _task(
    path: Path,
    rows: list[list[float]] = UR5_3,
    limits: str = "velocity_rad_s = 3.0\nacceleration_rad_s2 = 8.0\njerk_rad_s3 = 80.0\n",
    extra: str = "",
    robot: str = "ur5",
) -> Path:
    path.write_text(
        f'robot = "{robot}"\n[waypoints]\njoints_deg = {_rows(rows)}\n[limits]\n{limits}{extra}',
        encoding="utf-8",
    )
    return path


def _run(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


def _one_line_error(res: subprocess.CompletedProcess, command: str) -> str:
    """The run failed with exit 2 and exactly one stderr line, no traceback; that line."""
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"planner {command}: error: ")
    return lines[0]


# --------------------------------------------------------------------------------------------
# 1. task velocity limits above the robot's own: clipped to the robot's, said on stderr
# --------------------------------------------------------------------------------------------
def test_velocity_limits_above_the_robots_are_clipped_and_said(tmp_path):
    import json

    import numpy as np

    from planner import Robot

    urdf_v = Robot.load("ur5").velocity_limits  # 3.15, 3.15, 3.15, 3.2, 3.2, 3.2 rad/s
    limits = (
        "velocity_rad_s = [10, 2, 10, 10, 10, 10]\nacceleration_rad_s2 = 8.0\njerk_rad_s3 = 80.0\n"
    )
    task = _task(tmp_path / "fast.toml", limits=limits)
    res = _run("plan", "--waypoints", str(task), "--out", "out", *QUICK, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "Traceback" not in res.stderr and "ruckig" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("planner plan: note: The task's velocity "
                                                   "limit is above the robot's own")  # fmt: skip
    assert "1 shoulder_pan_joint (10 rad/s in " in lines[0] and "> 3.15 rad/s of ur5" in lines[0]
    assert "6 wrist_3_joint (10 rad/s in " in lines[0] and "> 3.2 rad/s of ur5" in lines[0]
    assert "2 shoulder_lift_joint" not in lines[0]  # 2 rad/s is below the robot's 3.15
    out = tmp_path / "out"
    assert "The task's velocity limit is above the robot's own" in (out / "report.md").read_text(
        encoding="utf-8")  # fmt: skip
    # the motion keeps both limits: the robot's, and the task's 2 rad/s on joint 2
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    qd = np.abs(np.column_stack([data[f"qd{j + 1}"] for j in range(6)])).max(axis=0)
    both = np.minimum(urdf_v, [10, 2, 10, 10, 10, 10])
    assert np.all(qd <= both * (1 + 1e-6)), (qd, both)
    rd = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rd["plan"] == "jerk_limited" and rd["plan_total_s"] > 0


# --------------------------------------------------------------------------------------------
# 3. a duration box far beyond any motion is refused when the file is read
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("search", "value"),
    [("upper_s = 1e300", "1e+300"), ("upper_s = 2e6", "2000000.0"), ("lower_s = 1e-9", "1e-09")],
)
def test_search_box_out_of_range_is_refused_when_read(tmp_path, search, value):
    task = _task(tmp_path / "t.toml", extra=f"[search]\n{search}\n")
    res = _run("plan", "--waypoints", str(task), "--out", "out", *QUICK, cwd=tmp_path)
    line = _one_line_error(res, "plan")
    key = search.split(" ")[0]
    assert f"[search] {key}: {value} s is outside the accepted range [1e-06, 1e+06] s" in line
    assert "RuntimeWarning" not in res.stderr and "overflow" not in res.stderr
    assert not (tmp_path / "out").exists()


def test_manual_durations_beyond_the_range_are_refused(tmp_path):
    task = _task(tmp_path / "t.toml", extra="[search]\nmanual_durations_s = [4.0, 1e300]\n")
    line = _one_line_error(_run("plan", "--waypoints", str(task), *QUICK, cwd=tmp_path), "plan")
    assert "[search] manual_durations_s: 1e+300 s is longer than 1e+06 s" in line


# --------------------------------------------------------------------------------------------
# 4. all waypoints the same point: refused naming them; a dwell (equal consecutive) plans
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3])
def test_all_waypoints_identical_is_refused(tmp_path, n):
    task = _task(tmp_path / "same.toml", rows=[UR5_3[0]] * n)
    line = _one_line_error(_run("plan", "--waypoints", str(task), *QUICK, cwd=tmp_path), "plan")
    assert f"[waypoints] joints_deg: all {n} waypoints are the same point" in line
    assert "need at least 2 samples" not in line


def test_all_cartesian_waypoints_identical_is_refused(tmp_path):
    task = tmp_path / "cart.toml"
    task.write_text(
        'robot = "ur5"\n[waypoints]\npositions_m = [[0.4, 0.1, 0.3], [0.4, 0.1, 0.3]]\n'
        "[limits]\nvelocity_rad_s = 3.0\n",
        encoding="utf-8",
    )
    line = _one_line_error(_run("plan", "--waypoints", str(task), *QUICK, cwd=tmp_path), "plan")
    assert "[waypoints] positions_m: all 2 waypoints are the same point" in line


def test_a_dwell_between_different_waypoints_plans(tmp_path):
    import numpy as np

    rows = [UR5_3[0], UR5_3[1], UR5_3[1], UR5_3[2]]
    task = _task(tmp_path / "dwell.toml", rows=rows)
    res = _run("plan", "--waypoints", str(task), "--out", "out", *QUICK, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    data = np.genfromtxt(tmp_path / "out" / "trajectory.csv", delimiter=",", names=True)
    q = np.column_stack([data[f"q{j + 1}"] for j in range(6)])
    W = np.radians(np.array(rows))
    # every waypoint is passed: the nearest sample to each is within the sampling error
    for w in W:
        assert np.abs(q - w).max(axis=1).min() < 1e-6
    # the jerk-limited plan stops at the dwell: some sample at waypoint 2 is at rest
    qd = np.column_stack([data[f"qd{j + 1}"] for j in range(6)])
    at_dwell = np.abs(q - W[1]).max(axis=1) < 1e-9
    assert at_dwell.any() and np.abs(qd[at_dwell]).max() < 1e-9


# --------------------------------------------------------------------------------------------
# 5. --robot that is not the task file's robot
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["plan", "pareto"])
def test_robot_option_differing_from_the_task_file_is_refused(tmp_path, command):
    task = _task(tmp_path / "ur5task.toml")
    flags = ("--no-animation", "--quiet") if command == "pareto" else QUICK
    res = _run(command, "--waypoints", str(task), "--robot", "ur10", "--out", "o", *flags,
               cwd=tmp_path)  # fmt: skip
    line = _one_line_error(res, command)
    assert "--robot ur10 is not the robot" in line and 'robot = "ur5"' in line
    assert str(task) in line
    assert not (tmp_path / "o").exists()


def test_robot_option_naming_the_same_robot_plans(tmp_path):
    task = _task(tmp_path / "ur5task.toml")
    res = _run("plan", "--waypoints", str(task), "--robot", "ur5", "--out", "o", *QUICK,
               cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "o" / "trajectory.csv").is_file()


def test_batch_robot_override_differing_from_a_task_fails_that_task(tmp_path):
    import csv

    task = _task(tmp_path / "ur5task.toml")
    res = _run("batch", str(task), "--robot", "ur10", "--out", "b", "--runs", "0", "--fes",
               "300", "--quiet", cwd=tmp_path)  # fmt: skip
    assert "Traceback" not in res.stderr
    with open(tmp_path / "b" / "summary.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1
    assert "--robot ur10 is not the robot" in rows[0]["error"]


# --------------------------------------------------------------------------------------------
# 6. I/O errors name the file
# --------------------------------------------------------------------------------------------
_EIO_FILE = "/proc/self/mem"  # reading offset 0 of a process's own memory gives EIO


def _gives_eio() -> bool:
    try:
        with open(_EIO_FILE, "rb", buffering=0) as fh:
            fh.read(16)
    except OSError as exc:
        return exc.errno == 5
    return False


@pytest.mark.skipif(not _gives_eio(), reason="/proc/self/mem does not give EIO on this system")
@pytest.mark.parametrize(
    ("args", "what"),
    [
        (("plan", "--waypoints", _EIO_FILE), "waypoint file"),
        (("pareto", "--waypoints", _EIO_FILE), "waypoint file"),
        (("animate", "--robot", "ur5", "--trajectory", _EIO_FILE, "-o", "x.html"),
         "trajectory file"),
        (("export", "--robot", "ur5", "--trajectory", _EIO_FILE), "trajectory file"),
        (("urdf", _EIO_FILE, "-o", "x.urdf"), "DH file"),
        (("batch", _EIO_FILE, "--out", "b"), "task file"),
    ],  # fmt: skip
)
def test_an_io_error_while_reading_names_the_file(tmp_path, args, what):
    res = _run(*args, cwd=tmp_path)
    line = _one_line_error(res, args[0])
    assert "Input/output error" in line and _EIO_FILE in line and what in line, line


@pytest.mark.parametrize(
    "args",
    [
        ("plan", "--waypoints", "DIR"),
        ("pareto", "--waypoints", "DIR"),
        ("animate", "--robot", "ur5", "--trajectory", "DIR", "-o", "x.html"),
        ("export", "--robot", "ur5", "--trajectory", "DIR"),
        ("simulate", "--robot", "ur5", "--trajectory", "DIR", "-o", "sim"),
        ("urdf", "DIR", "-o", "x.urdf"),
    ],
)
def test_a_folder_given_as_a_file_is_named(tmp_path, args):
    (tmp_path / "DIR").mkdir()
    line = _one_line_error(_run(*args, cwd=tmp_path), args[0])
    assert "DIR" in line, line


# --------------------------------------------------------------------------------------------
# 9. planner pareto resolves its family as planner plan does
# --------------------------------------------------------------------------------------------
PARETO_QUICK = ("--fes", "300", "--pop", "12", "--weighted-sum", "none", "--no-animation")


def _front_times(folder: Path) -> list[float]:
    import csv

    with open(folder / "front.csv", newline="", encoding="utf-8") as fh:
        return [float(r["time_s"]) for r in csv.DictReader(fh)]


def _poly_optimum(task: Path) -> float:
    """The 353 family's minimum time on the task, from the reference solver in this process."""
    from planner import Robot
    from planner.case import case_from_spec, load_waypoints
    from planner.timing import DurationProblem, reference_optimum

    case = case_from_spec(Robot.load("ur5"), load_waypoints(task))
    ref = reference_optimum(DurationProblem(case.waypoints, case.limits, case.bounds))
    assert ref.feasible
    return float(ref.total_s)


def test_pareto_defaults_to_the_family_plan_plans(tmp_path):
    import json

    task = _task(tmp_path / "aj.toml")  # acceleration and jerk limits: plan plans jerk-limited
    res = _run("pareto", "--waypoints", str(task), "--out", "auto", *PARETO_QUICK, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "family jerk-limited (auto: the case gives acceleration and jerk limits" in res.stderr
    rd = json.loads((tmp_path / "auto" / "report.json").read_text(encoding="utf-8"))
    assert rd["family"] == "jerk-limited"
    poly = _poly_optimum(task)
    # the jerk-limited front starts below the fastest polynomial motion (1.85 s vs 1.56 s here)
    assert min(_front_times(tmp_path / "auto")) < poly - 0.1
    # --family 353 still gives the polynomial front, never faster than its optimum
    res = _run("pareto", "--waypoints", str(task), "--family", "353", "--out", "poly", "--quiet",
               *PARETO_QUICK, cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    rd = json.loads((tmp_path / "poly" / "report.json").read_text(encoding="utf-8"))
    assert rd["family"] == "353"
    assert min(_front_times(tmp_path / "poly")) >= poly * (1 - 1e-6)


@pytest.mark.parametrize(
    ("rows", "limits", "objectives", "why"),
    [
        (UR5_3[:2], "velocity_rad_s = 3.0\nacceleration_rad_s2 = 8.0\njerk_rad_s3 = 80.0\n",
         "time,energy", "2 waypoints leave the jerk-limited family no knot state"),
        (UR5_3, "velocity_rad_s = 3.0\n", "time,energy", "no acceleration and jerk limits"),
        (UR5_3, "velocity_rad_s = 3.0\nacceleration_rad_s2 = 8.0\njerk_rad_s3 = 80.0\n",
         "time,peak-jerk", "the peak-jerk objective is 1 for every jerk-limited motion"),
    ],  # fmt: skip
)
def test_pareto_auto_falls_back_to_353_where_jerk_limited_cannot_search(
    tmp_path, rows, limits, objectives, why
):
    import json

    task = _task(tmp_path / "t.toml", rows=rows, limits=limits)
    res = _run("pareto", "--waypoints", str(task), "--objectives", objectives, "--out", "o",
               *PARETO_QUICK, cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert f"family 353 (auto: {why}" in res.stderr or why in res.stderr, res.stderr
    rd = json.loads((tmp_path / "o" / "report.json").read_text(encoding="utf-8"))
    assert rd["family"] == "353"


# --------------------------------------------------------------------------------------------
# 7. / 8. planner animate: joint values outside the ranges warn; long motions are capped
# --------------------------------------------------------------------------------------------
UR5_Q0 = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]


def _csv(path: Path, times: list[float], rows: list[list[float]]) -> Path:
    head = "t," + ",".join(f"q{j + 1}" for j in range(len(rows[0]))) + "\n"
    body = "".join(
        ",".join(repr(float(v)) for v in [t, *r]) + "\n"
        for t, r in zip(times, rows, strict=True)
    )
    path.write_text(head + body, encoding="utf-8")
    return path


def test_animate_warns_about_joint_values_outside_the_ranges(tmp_path):
    # a file written in degrees: the UR5 elbow (range +-pi rad) at 150 "rad"
    deg = [[0.0, -90.0, 90.0, -90.0, -90.0, 0.0], [5.0, -80.0, 150.0, -50.0, -40.0, 60.0]]
    csv = _csv(tmp_path / "deg.csv", [0.0, 2.0], deg)
    res = _run("animate", "--robot", "ur5", "--trajectory", str(csv), "-o", "deg.html",
               cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planner animate: warning: ")
    assert "joint 3 (elbow_joint) reaches 150 rad at t = 2 s, outside its range " \
           "[-3.14159, 3.14159] rad" in lines[0]  # fmt: skip
    assert "joint 2 (shoulder_lift_joint) reaches -90 rad at t = 0 s" in lines[0]
    assert "joint 1 " not in lines[0]  # 5 "rad" is inside +-2 pi
    assert (tmp_path / "deg.html").is_file()
    ok = _csv(tmp_path / "rad.csv", [0.0, 2.0], [UR5_Q0, [0.2, -1.2, 1.2, -1.2, -1.2, 0.3]])
    res = _run("animate", "--robot", "ur5", "--trajectory", str(ok), "-o", "rad.html",
               cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0 and res.stderr == "", res.stderr


def test_animate_caps_the_key_frames_of_a_long_motion(tmp_path):
    from planner.viz.animation import MAX_KEY_FRAMES

    rows = [UR5_Q0, [0.5, -1.2, 1.2, -1.2, -1.2, 0.5], [1.0, -1.0, 1.0, -1.0, -1.0, 1.0]]
    long_csv = _csv(tmp_path / "long.csv", [0.0, 600.0, 1200.0], rows)
    res = _run("animate", "--robot", "ur5", "--trajectory", str(long_csv), "-o", "long.html",
               cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert (f"planner animate: note: 1200 s at 30 fps would be 36,001 key frames; capped at "
            f"{MAX_KEY_FRAMES:,}") in res.stderr  # fmt: skip
    # a motion just below the cap (99 s: 2,971 key frames) gives about the same page
    short_csv = _csv(tmp_path / "short.csv", [0.0, 49.5, 99.0], rows)
    res = _run("animate", "--robot", "ur5", "--trajectory", str(short_csv), "-o", "short.html",
               cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0 and "note" not in res.stderr, res.stderr
    long_size = (tmp_path / "long.html").stat().st_size
    short_size = (tmp_path / "short.html").stat().st_size
    assert long_size < 1.05 * short_size, (long_size, short_size)
    assert long_size < 8e6  # was 39 MB before the cap


# --------------------------------------------------------------------------------------------
# 2. a slow but feasible task plans, sampled coarser by the stated rule
# --------------------------------------------------------------------------------------------
def test_a_slow_task_plans_with_a_coarser_output_step(tmp_path):
    import json
    import math

    import numpy as np

    from planner import Robot
    from planner.case import case_from_spec, load_waypoints
    from planner.timing import DurationProblem, reference_optimum
    from planner.trajectory.samples import MAX_OUTPUT_SAMPLES

    slow = _task(tmp_path / "slow.toml", limits="velocity_deg_s = 0.05\n",
                 extra="[search]\nupper_s = 10000\n")  # fmt: skip
    res = _run("plan", "--waypoints", str(slow), "--out", "out", "--runs", "0", "--fes", "1500",
               "--quiet", cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert "MemoryError" not in res.stderr and "Traceback" not in res.stderr
    out = tmp_path / "out"
    rd = json.loads((out / "report.json").read_text(encoding="utf-8"))
    total = rd["plan_total_s"]
    # independent number: with velocity limits only, the optimum scales exactly with 1 / v; the
    # same waypoints at 1000 x the speed (50 deg/s), solved here, times 1000
    fast = _task(tmp_path / "fast.toml", limits="velocity_deg_s = 50.0\n",
                 extra="[search]\nupper_s = 10\n")  # fmt: skip
    case = case_from_spec(Robot.load("ur5"), load_waypoints(fast))
    ref = reference_optimum(DurationProblem(case.waypoints, case.limits, case.bounds))
    assert rd["plan"] == "synchronized_coupled"
    assert total == pytest.approx(1000.0 * ref.total_s, rel=1e-4)
    # the rule: at most MAX_OUTPUT_SAMPLES samples (+ knots), step = duration / (cap - 1)
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    t = data["t"]
    step = total / (MAX_OUTPUT_SAMPLES - 1)
    assert len(t) <= MAX_OUTPUT_SAMPLES + 3
    assert np.diff(t).max() <= step * (1 + 1e-9) and t[-1] == pytest.approx(total)
    qd = np.column_stack([data[f"qd{j + 1}"] for j in range(6)])
    assert np.abs(qd).max() <= math.radians(0.05) * (1 + 1e-6)
    assert np.abs(qd).max() >= math.radians(0.05) * (1 - 1e-3)  # the limit binds
    note = f"The plan lasts {total:.6g} s: trajectory.csv, the figures and the animation sample"
    assert f"planner plan: note: {note}" in res.stderr
    assert note in (out / "report.md").read_text(encoding="utf-8")
    assert (out / "animation.html").stat().st_size < 8e6
