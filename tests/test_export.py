"""``planner export``: a trajectory CSV as a ROS 2 trajectory_msgs/JointTrajectory (YAML, JSON).

Checked against independent readers: PyYAML (what ``ros2 topic pub`` parses its YAML with) and
``json``; times against a decimal rounding of the CSV text to the nanosecond; values against
``float()`` of the CSV text (bit for bit).
"""

from __future__ import annotations

import json
from decimal import ROUND_HALF_EVEN, Decimal
from pathlib import Path

import numpy as np
import pytest

from planner.cli import main
from planner.errors import FileFormatError, InputError
from planner.export import Duration, from_trajectory_csv, joint_trajectory, to_json, to_yaml

NAMES = [f"joint_{j}" for j in range(1, 7)]  # the IRB 2600 models' joint names

#: times chosen off the half-nanosecond ties; values with exponents, signs, -0.0, tiny and huge
T_TEXT = ["0", "0.1", "0.123456789123", "1.5", "2.0000000014", "3.999999999999"]


def _csv(path: Path, n: int = 6, times: list[str] = T_TEXT, derivatives: int = 3) -> list[list]:
    rng = np.random.default_rng(7)
    groups = ["q", "qd", "qdd", "qddd"][: 1 + derivatives]
    header = ["t"] + [f"{g}{j + 1}" for g in groups for j in range(n)]
    rows = []
    for i, t in enumerate(times):
        vals = [repr(float(v)) for v in rng.normal(size=len(header) - 1) * 10.0 ** (i - 3)]
        if i == 1:
            vals[0], vals[1], vals[2] = "1e-05", "-0.0", "1.5e+16"
        rows.append([t, *vals])
    path.write_text(
        ",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows), encoding="utf-8"
    )
    return rows


def _ns(text: str) -> tuple[int, int]:
    total = int((Decimal(text) * 10**9).quantize(Decimal(1), rounding=ROUND_HALF_EVEN))
    return divmod(total, 10**9)


def _check_message(d: dict, rows: list[list], n: int = 6) -> None:
    assert d["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base_link"}
    assert d["joint_names"] == NAMES[:n]
    assert len(d["points"]) == len(rows)
    for p, row in zip(d["points"], rows, strict=True):
        assert set(p) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        sec, nanosec = _ns(row[0])
        assert p["time_from_start"] == {"sec": sec, "nanosec": nanosec}
        want = [float(v) for v in row[1:]]
        for key, k in (("positions", 0), ("velocities", 1), ("accelerations", 2)):
            got = p[key]
            assert all(isinstance(v, float) for v in got), (key, got)
            assert got == want[k * n : (k + 1) * n]  # exact, bit for bit
            assert [np.signbit(v) for v in got] == [np.signbit(v) for v in want[k * n:(k + 1) * n]]
        assert p["effort"] == []


def test_yaml_parses_back_exactly(tmp_path):
    yaml = pytest.importorskip("yaml")  # PyYAML: the reader ros2 uses
    rows = _csv(tmp_path / "t.csv")
    msg = from_trajectory_csv(tmp_path / "t.csv", NAMES, frame_id="base_link")
    text = to_yaml(msg)
    _check_message(yaml.safe_load(text), rows)
    goal = yaml.safe_load(to_yaml(msg, goal=True))
    assert set(goal) == {"trajectory"}
    _check_message(goal["trajectory"], rows)
    assert "1.0e-05" in text and "1.5e+16" in text  # YAML 1.1 floats need the dot


def test_json_parses_back_exactly(tmp_path):
    rows = _csv(tmp_path / "t.csv")
    msg = from_trajectory_csv(tmp_path / "t.csv", NAMES, frame_id="base_link")
    _check_message(json.loads(to_json(msg)), rows)
    assert json.loads(to_json(msg, goal=True))["trajectory"]["joint_names"] == NAMES


def test_positions_only_csv_gives_empty_velocities(tmp_path):
    yaml = pytest.importorskip("yaml")
    _csv(tmp_path / "p.csv", derivatives=0)
    d = yaml.safe_load(to_yaml(from_trajectory_csv(tmp_path / "p.csv", NAMES)))
    assert all(p["velocities"] == [] and p["accelerations"] == [] for p in d["points"])
    assert all(len(p["positions"]) == 6 for p in d["points"])


def test_nanosecond_rounding():
    assert Duration.from_seconds(0.0) == Duration(0, 0)
    assert Duration.from_seconds(1.5) == Duration(1, 500_000_000)
    assert Duration.from_seconds(2.9999999996) == Duration(3, 0)  # rounds up into the next second
    assert Duration.from_seconds(0.1234567894) == Duration(0, 123_456_789)
    assert Duration(12, 3).to_seconds() == pytest.approx(12.000000003, abs=1e-15)


def test_validation_messages():
    q = np.zeros((3, 6))
    with pytest.raises(InputError, match=r"has 2 joints but the robot has 6"):
        joint_trajectory([0, 1, 2], np.zeros((3, 2)), NAMES)
    with pytest.raises(InputError, match=r"strictly increasing.*times\[2\]"):
        joint_trajectory([0, 1, 1], q, NAMES)
    with pytest.raises(InputError, match=r"same nanosecond"):
        joint_trajectory([0, 1, 1 + 1e-10], q, NAMES)
    with pytest.raises(InputError, match=r">= 0"):
        joint_trajectory([-1, 0, 1], q, NAMES)
    with pytest.raises(InputError, match=r"positions\[1, 3\] is nan"):
        bad = q.copy()
        bad[1, 3] = np.nan
        joint_trajectory([0, 1, 2], bad, NAMES)
    with pytest.raises(InputError, match=r"velocities must have shape \(3, 6\)"):
        joint_trajectory([0, 1, 2], q, NAMES, velocities=np.zeros((3, 5)))
    with pytest.raises(InputError, match=r"duplicates"):
        joint_trajectory([0, 1, 2], q, ["a", "b", "c", "d", "e", "a"])


def test_csv_errors(tmp_path):
    _csv(tmp_path / "t.csv", n=2)
    with pytest.raises(InputError, match=r"2 joint columns .* robot has 6 joints"):
        from_trajectory_csv(tmp_path / "t.csv", NAMES)
    _csv(tmp_path / "back.csv", times=["0", "1", "0.5"])
    with pytest.raises(InputError, match=r"strictly increasing"):
        from_trajectory_csv(tmp_path / "back.csv", NAMES)
    with pytest.raises(FileFormatError, match=r"not found"):
        from_trajectory_csv(tmp_path / "missing.csv", NAMES)


def test_cli_export_json_and_yaml(tmp_path, capsys):
    yaml = pytest.importorskip("yaml")
    rows = _csv(tmp_path / "trajectory.csv")
    args = ["export", "--trajectory", str(tmp_path / "trajectory.csv"), "--robot",
            "irb2600-paper", "--frame-id", "base_link"]
    assert main([*args, "--format", "json", "-o", str(tmp_path / "t.json")]) == 0
    assert "6 points, 6 joints" in capsys.readouterr().out
    _check_message(json.loads((tmp_path / "t.json").read_text(encoding="utf-8")), rows)
    assert main([*args, "--format", "ros2-yaml", "-o", str(tmp_path / "t.yaml")]) == 0
    _check_message(yaml.safe_load((tmp_path / "t.yaml").read_text(encoding="utf-8")), rows)
    capsys.readouterr()
    assert main([*args, "--goal"]) == 0  # no -o: printed
    _check_message(yaml.safe_load(capsys.readouterr().out)["trajectory"], rows)
    # joint count mismatch with the robot: one line, exit 2
    assert main(["export", "--trajectory", str(tmp_path / "trajectory.csv"), "--robot",
                 "panda"]) == 2
    err = capsys.readouterr().err
    assert "6 joint columns" in err and "7 joints" in err and len(err.strip().splitlines()) == 1
    # an existing file that is not .yaml/.yml/.json is not overwritten without --force
    doc = tmp_path / "notes.txt"
    doc.write_text("mine", encoding="utf-8")
    assert main([*args, "-o", str(doc)]) == 2
    assert "--force" in capsys.readouterr().err and doc.read_text(encoding="utf-8") == "mine"
