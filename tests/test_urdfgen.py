"""URDF generation: committed files are up to date; Pinocchio, yourdfpy and the DH product agree."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from planner._io import robots_dir
from planner.kinematics.dh import load_dh, parse_dh
from planner.kinematics.urdfgen import dh_to_urdf

IRB = robots_dir() / "irb2600"
PAIRS = [
    (IRB / "paper.dh.toml", IRB / "irb2600_paper.urdf"),
    (IRB / "abb.dh.toml", IRB / "irb2600.urdf"),
]

# A table that exists only here: standard DH, non-zero theta offsets, mm and degrees, 5 joints.
TEST_TABLE = """
name = "test_arm"
convention = "standard"
length_unit = "mm"
angle_unit = "deg"
base_link = "world_base"
tool_frame = "flange"
""" + "".join(
    f"""
[[joints]]
name = "j{i}"
alpha = {al}
a = {a}
d = {d}
theta_offset = {off}
lower = -170
upper = 170
velocity = 90
"""
    for i, (al, a, d, off) in enumerate(
        [(90, 30, 400, 15), (0, 450, 0, -80), (-90, 20, 35, 37), (60, 0, 380, 180), (0, 0, 90, -5)],
        start=1,
    )
)


@pytest.mark.parametrize("dh, urdf", PAIRS, ids=["paper", "abb"])
def test_committed_urdf_is_regenerated_byte_for_byte(dh, urdf):
    assert dh_to_urdf(load_dh(dh)) == urdf.read_text(encoding="utf-8")


def test_generation_is_deterministic():
    t = parse_dh(TEST_TABLE)
    assert dh_to_urdf(t) == dh_to_urdf(parse_dh(TEST_TABLE))


@pytest.mark.parametrize("dh, urdf", PAIRS, ids=["paper", "abb"])
def test_urdf_names_limits_and_visuals(dh, urdf):
    table = load_dh(dh)
    root = ET.parse(urdf).getroot()
    links = [link.get("name") for link in root.findall("link")]
    assert links == ["base_link"] + [f"link_{i}" for i in range(1, 7)] + ["tool0"]
    joints = root.findall("joint")
    assert [j.get("name") for j in joints[:6]] == [f"joint_{i}" for i in range(1, 7)]
    assert all(j.get("type") == "revolute" for j in joints[:6])
    assert joints[6].get("type") == "fixed" and joints[6].find("child").get("link") == "tool0"
    for j, dj in zip(joints[:6], table.joints, strict=True):
        lim = j.find("limit")
        assert float(lim.get("lower")) == dj.lower and float(lim.get("upper")) == dj.upper
        assert float(lim.get("velocity")) == dj.velocity
    # primitive visual geometry: a joint cylinder on every moving link, link segments as well
    n_cyl = len(root.findall("link/visual/geometry/cylinder"))
    assert n_cyl >= 6 + 5
    assert root.find("link/visual/geometry/mesh") is None


def _cross_check(table, urdf_text, tmp_path, n=1000, seed=0):
    path = tmp_path / "robot.urdf"
    path.write_text(urdf_text)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    fid = model.getFrameId(table.tool_frame)
    ydf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    rng = np.random.default_rng(seed)
    Q = rng.uniform(table.lower, table.upper, (n, table.n))
    T_dh = table.fk(Q)
    worst_pin = worst_ydf = 0.0
    for k in range(n):
        pin.framesForwardKinematics(model, data, Q[k])
        T_pin = data.oMf[fid].homogeneous
        ydf.update_cfg(Q[k])
        T_ydf = ydf.get_transform(table.tool_frame, table.base_link)
        worst_pin = max(worst_pin, float(np.abs(T_pin - T_dh[k]).max()))
        worst_ydf = max(worst_ydf, float(np.abs(T_ydf - T_dh[k]).max()))
    return worst_pin, worst_ydf


@pytest.mark.parametrize("dh, urdf", PAIRS, ids=["paper", "abb"])
def test_pinocchio_yourdfpy_dh_agree_on_irb2600(dh, urdf, tmp_path):
    table = load_dh(dh)
    worst_pin, worst_ydf = _cross_check(table, urdf.read_text(), tmp_path)
    assert worst_pin < 1e-9 and worst_ydf < 1e-9


def test_pinocchio_yourdfpy_dh_agree_on_standard_table_with_offsets(tmp_path):
    table = parse_dh(TEST_TABLE)
    assert table.joints[3].theta_offset == pytest.approx(math.pi)
    worst_pin, worst_ydf = _cross_check(table, dh_to_urdf(table), tmp_path)
    assert worst_pin < 1e-9 and worst_ydf < 1e-9


def test_modified_row_with_theta_offset_gives_proper_rpy(tmp_path):
    text = TEST_TABLE.replace('"standard"', '"modified"')
    table = parse_dh(text)
    worst_pin, worst_ydf = _cross_check(table, dh_to_urdf(table), tmp_path, n=200)
    assert worst_pin < 1e-9 and worst_ydf < 1e-9
