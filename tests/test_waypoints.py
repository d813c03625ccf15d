"""The waypoint TOML format (planner.case.waypoints): units, validation, field names in errors."""

import math

import numpy as np
import pytest

from planner._io import robots_dir
from planner.case.waypoints import load_waypoints, parse_waypoints, rpy_to_matrix
from planner.errors import FileFormatError

JOINTS_DEG = [
    [0, -90, 90, 0, 90, 0],
    [30, -80, 80, 0, 90, 0],
    [60, -70, 70, 0, 90, 0],
    [90, -60, 60, 0, 90, 0],
]


def _doc(**over):
    doc = {"waypoints": {"joints_deg": JOINTS_DEG}, "limits": {"velocity_deg_s": 90.0}}
    for k, v in over.items():
        doc[k] = v
    return doc


def test_joint_waypoints_in_degrees_are_converted_to_radians():
    spec = parse_waypoints(_doc())
    assert spec.kind == "joint"
    np.testing.assert_allclose(spec.joints, np.deg2rad(JOINTS_DEG))
    lim = spec.limit_arrays(6)
    np.testing.assert_allclose(lim["velocity"], math.pi / 2)
    assert lim["acceleration"] is None
    assert spec.lower == 0.1 and spec.upper is None  # the default box grows with the distance
    assert spec.manual_durations is None  # 4 s per segment, set by the planner


def test_cartesian_waypoints_mm_and_rpy_deg():
    doc = {
        "waypoints": {
            "positions_mm": [[400, 0, 300], [400, 100, 300], [300, 200, 300], [200, 200, 300]],
            "rpy_deg": [[180, 0, 0]] * 4,
            "seed_deg": [0, -90, 90, 0, 90, 0],
        },
        "limits": {"velocity_rad_s": [1, 1, 1, 2, 2, 2], "acceleration_deg_s2": 180},
        "search": {"lower_s": 0.2, "upper_s": 3.0, "manual_durations_s": [3, 3, 3]},
    }
    spec = parse_waypoints(doc)
    assert spec.kind == "cartesian"
    np.testing.assert_allclose(spec.positions[0], [0.4, 0.0, 0.3])
    np.testing.assert_allclose(spec.rotations[0], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    np.testing.assert_allclose(spec.seed, np.deg2rad([0, -90, 90, 0, 90, 0]))
    lim = spec.limit_arrays(6)
    np.testing.assert_allclose(lim["acceleration"], math.pi)
    assert spec.lower == 0.2 and spec.upper == 3.0


def test_rpy_convention_is_rz_ry_rx():
    r, p, y = 0.3, -0.2, 1.1
    R = rpy_to_matrix(np.array([r, p, y]))

    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        return {
            "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
        }[axis]

    np.testing.assert_allclose(R, rot("z", y) @ rot("y", p) @ rot("x", r), atol=1e-15)


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        (_doc(waypoints={"joints_deg": JOINTS_DEG[:1]}), "at least 2 waypoints"),
        (_doc(waypoints={"joints_deg": [JOINTS_DEG[0], JOINTS_DEG[1][:3]]}), "row 2 has 3"),
        (_doc(waypoints={"joints_deg": [[True] * 6] * 4}), "boolean at [0][0]"),
        (_doc(waypoints={"joints_rad": [[0, "a"]] * 4}), "joints_rad"),
        (_doc(waypoints={"joints_deg": JOINTS_DEG, "positions_m": [[0, 0, 0]] * 4}), "exactly one"),
        (_doc(waypoints={"joints_deg": JOINTS_DEG, "extra": 1}), "extra"),
        (_doc(limits={}), "velocity_rad_s"),
        (_doc(limits={"velocity_deg_s": -1.0}), "velocity_deg_s"),
        (_doc(limits={"velocity_deg_s": 80.0, "jerk_rad_s3": [1.0, float("nan")]}), "jerk_rad_s3"),
        (_doc(search={"lower_s": 2.0, "upper_s": 1.0}), "lower_s"),
        (_doc(search={"manual_durations_s": [1, 2]}), "manual_durations_s"),
        (_doc(colour="red"), "colour"),
        (
            {
                "waypoints": {"positions_m": [[0.4, 0, 0.3]] * 4, "rotations": [np.eye(3) * 2] * 4},
                "limits": {"velocity_rad_s": 1.0},
            },
            "rotations[0]",
        ),
        (_doc(waypoints={"joints_deg": JOINTS_DEG, "rpy_deg": [[0, 0, 0]] * 4}), "rpy_deg"),
    ],
)
def test_malformed_documents_name_the_field(doc, field):
    if "rotations" in doc["waypoints"]:
        doc["waypoints"]["rotations"] = [r.tolist() for r in doc["waypoints"]["rotations"]]
    with pytest.raises(FileFormatError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_waypoints(doc)


def test_per_joint_limit_length_is_checked_against_the_robot():
    spec = parse_waypoints(_doc(limits={"velocity_rad_s": [1.0, 1.0]}))
    with pytest.raises(FileFormatError, match="6 joints"):
        spec.limit_arrays(6)


def test_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[waypoints\n", encoding="utf-8")
    with pytest.raises(FileFormatError, match="not valid TOML"):
        load_waypoints(bad)
    with pytest.raises(FileFormatError, match="not found"):
        load_waypoints(tmp_path / "missing.toml")


def test_shipped_examples_parse():
    spec = load_waypoints(robots_dir() / "examples" / "ur5_waypoints.toml")
    assert spec.kind == "joint" and spec.joints.shape == (4, 6)
    cart = load_waypoints(robots_dir() / "examples" / "ur5_cartesian.toml")
    assert cart.kind == "cartesian" and cart.positions.shape == (4, 3)
