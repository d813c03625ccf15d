"""planner.Robot: loading, Pinocchio FK against the paper's tables, DLS IK, bad input."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from planner import IKResult, Robot
from planner._io import robots_dir
from planner.errors import FileFormatError, IKError, InputError, RobotNotFoundError

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

CASE = tomllib.loads((robots_dir() / "irb2600" / "paper_case.toml").read_text())
TABLE7_M = np.array(CASE["table7"]["positions_mm"]) / 1000.0
TABLE8 = np.array(CASE["table8"]["joints_rad"])


@pytest.fixture(scope="module")
def paper():
    return Robot.load("irb2600-paper")


def paper_poses():
    P = np.array(CASE["poses"]["positions_mm"]) / 1000.0
    R = np.array(CASE["poses"]["rotations"])
    T = np.tile(np.eye(4), (4, 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R, P
    return T


def test_attributes(paper):
    assert paper.name == "irb2600-paper" and paper.nq == 6 and paper.tool_frame == "tool0"
    assert paper.joint_names == [f"joint_{i}" for i in range(1, 7)]
    assert paper.urdf_path.name == "irb2600_paper.urdf"
    np.testing.assert_allclose(paper.velocity_limits, math.radians(80.0))
    assert paper.acceleration_limits is None and paper.jerk_limits is None
    assert paper.lower.shape == paper.upper.shape == (6,)
    assert isinstance(paper.visual_model, pin.GeometryModel)
    assert paper.visual_model.ngeoms > 6
    abb = Robot.load("irb2600")
    np.testing.assert_allclose(np.degrees(abb.velocity_limits), [175, 175, 175, 360, 360, 500])
    np.testing.assert_allclose(
        np.degrees(abb.acceleration_limits), [700, 700, 700, 1440, 1440, 2000]
    )
    assert abb.jerk_limits.shape == (6,)


def test_table8_gives_table7_within_0_1_mm(paper):
    for q, p in zip(TABLE8, TABLE7_M, strict=True):
        T = paper.fk(q)
        assert T.shape == (4, 4)
        assert np.abs(T[:3, 3] - p).max() < 1e-4


def test_case_poses_are_fk_of_table8(paper):
    np.testing.assert_allclose(paper.fk_batch(TABLE8), paper_poses(), atol=1e-12)


def test_fk_batch_matches_fk(paper):
    Q = np.random.default_rng(3).uniform(paper.lower, paper.upper, (20, 6))
    T = paper.fk_batch(Q)
    assert T.shape == (20, 4, 4)
    for q, t in zip(Q, T, strict=True):
        np.testing.assert_array_equal(paper.fk(q), t)


def test_dls_ik_of_paper_poses_returns_table8(paper):
    # The four points sit at the elbow singularity: q3 = -1.4271 / -1.4272 is the stretched arm
    # (-pi/2 + atan2(115, 795) = -1.427123), so the pose fixes q3 only to ~1e-4 and the two
    # elbow branches lie 1.2e-4 rad apart. Started on the table's arm configuration (q0 0.05 rad
    # or 0.2 rad away, or the nearest of all starts to a 2-decimal copy of the row), DLS returns
    # the Table 8 row within 2e-4 rad, and every DLS answer is one of the exact analytic (OPW)
    # solutions. Without q0 DLS may land on another arm configuration (e.g. the flipped wrist),
    # which is still an exact solution.
    from planner.kinematics.opw import irb2600_ik_paper

    for q_tab, T in zip(TABLE8, paper_poses(), strict=True):
        S = irb2600_ik_paper(T)
        results = [
            paper.ik(T, q0=q_tab + 0.05),
            paper.ik(T, q0=q_tab - 0.2),
            paper.ik_closest(T, q0=np.round(q_tab, 2)),
        ]
        for res in results:
            assert isinstance(res, IKResult) and res.success
            assert res.position_error <= 1e-6 and res.orientation_error <= 1e-6
            assert np.abs(res.q - q_tab).max() < 2e-4
        results.append(paper.ik(T))
        for res in results:
            assert res.success
            d = np.abs(np.angle(np.exp(1j * (S - res.q)))).max(axis=1)
            assert np.nanmin(d) < 1e-6


def test_dls_ik_1000_random_reachable_poses(paper):
    rng = np.random.default_rng(2024)
    lo, hi = paper.lower.copy(), paper.upper.copy()
    Q = rng.uniform(lo, hi, (1000, 6))
    T = paper.fk_batch(Q)
    n_ok = 0
    for t in T:
        res = paper.ik(t, seed=1)
        pe, oe = _pose_errors(paper.fk(res.q), t)
        # never silently wrong: success <=> the reported and the re-measured errors are small
        assert res.position_error == pytest.approx(pe, abs=1e-12)
        assert res.orientation_error == pytest.approx(oe, abs=1e-9)
        assert res.success == (pe <= 1e-6 and oe <= 1e-6)
        assert paper.within_limits(res.q)
        n_ok += res.success
    assert n_ok >= 995


def _pose_errors(T, T_des):
    pe = float(np.linalg.norm(T[:3, 3] - T_des[:3, 3]))
    oe = float(np.linalg.norm(pin.log3(T[:3, :3].T @ T_des[:3, :3])))
    return pe, oe


def test_ik_is_seeded_and_reproducible(paper):
    T = paper.fk(np.array([0.5, 2.0, -0.5, 1.0, 0.7, -1.0]))
    a, b = paper.ik(T, q0=np.zeros(6), seed=7), paper.ik(T, q0=np.zeros(6), seed=7)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.iterations == b.iterations


def test_position_only(paper):
    p = TABLE7_M[1]
    res = paper.ik(p)
    assert res.success and res.orientation_error == 0.0
    assert np.linalg.norm(paper.fk(res.q)[:3, 3] - p) < 1e-6
    res = paper.ik(paper_poses()[1], position_only=True)
    assert res.success


def test_ik_closest_prefers_q0(paper):
    q = np.array([0.3, 2.2, -0.8, 2.8, 0.9, 2.5])  # q4, q6 have 2 pi equivalents in range
    T = paper.fk(q)
    res = paper.ik_closest(T, q0=q + 0.1)
    assert res.success and np.abs(res.q - q).max() < 1e-6
    ref = q.copy()
    ref[5] -= 2 * math.pi  # the same pose with joint 6 one turn lower is nearer this reference
    res = paper.ik_closest(T, q0=ref + 0.05)
    assert res.success and abs(res.q[5] - ref[5]) < 1e-6


def test_unreachable_target_gives_failure_with_residual(paper):
    T = np.eye(4)
    T[:3, 3] = (5.0, 0.0, 0.0)
    res = paper.ik(T)
    assert not res.success
    assert res.position_error > 5.0 - 2.2
    assert "5 m" in res.message and "residual" in res.message
    with pytest.raises(IKError, match=r"5\.0, 0\.0, 0\.0"):
        paper.ik(T, raise_on_failure=True)
    # orientation impossible at a reachable-looking point: still reported, never success
    far = paper.ik(np.array([0.0, 0.0, 2.5]))
    assert not far.success and far.position_error > 0.1


def test_wrong_q_length_and_nan(paper):
    with pytest.raises(InputError, match=r"6 joint values.*\(5,\)"):
        paper.fk(np.zeros(5))
    with pytest.raises(InputError, match=r"6 joint values.*\(7,\)"):
        paper.ik(np.eye(4), q0=np.zeros(7))
    with pytest.raises(InputError, match="NaN"):
        paper.fk(np.array([0, 0, 0, np.nan, 0, 0]))
    with pytest.raises(InputError, match=r"\(m, 6\)"):
        paper.fk_batch(np.zeros((3, 5)))
    with pytest.raises(InputError, match="rigid transform"):
        paper.ik(np.full((4, 4), 0.5))
    with pytest.raises(InputError, match=r"\(4, 4\) pose or a \(3,\)"):
        paper.ik(np.zeros(2))


def test_unknown_robot_lists_valid_names():
    with pytest.raises(RobotNotFoundError, match=r"'kuka'.*irb2600-paper.*ur5.*panda"):
        Robot.load("kuka")


GOOD_LINK = '<link name="base_link"/><link name="l1"/>'
BAD_URDFS = {
    "not xml": ("<robot name='x'><link name='a'>", "not well-formed XML"),
    "doctype": (
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY e "boom">]><robot name="x">'
        + GOOD_LINK
        + "</robot>",
        "DOCTYPE or ENTITY",
    ),
    "root": ("<robot_x name='x'/>", r"root element is <robot_x>"),
    "no links": ("<robot name='x'></robot>", "no <link>"),
    "dangling joint": (
        "<robot name='x'>" + GOOD_LINK + "<joint name='j' type='revolute'>"
        "<parent link='base_link'/><child link='nowhere'/><axis xyz='0 0 1'/>"
        "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>",
        "rejected by Pinocchio",
    ),
}


@pytest.mark.parametrize("case", list(BAD_URDFS))
def test_malformed_urdf(tmp_path, case):
    text, pattern = BAD_URDFS[case]
    p = tmp_path / "bad.urdf"
    p.write_text(text)
    with pytest.raises(FileFormatError, match=pattern):
        Robot.from_urdf(p)


def test_unknown_tool_frame(tmp_path):
    with pytest.raises(InputError, match=r"tool frame 'flange'.*tool0"):
        Robot.from_urdf(robots_dir() / "irb2600" / "irb2600.urdf", tool_frame="flange")


def test_from_urdf_any_file_no_dh_limits():
    r = Robot.from_urdf(robots_dir() / "irb2600" / "irb2600.urdf")
    assert r.name == "irb2600" and r.acceleration_limits is None and r.jerk_limits is None


@pytest.mark.parametrize("name, nq", [("ur5", 6), ("panda", 7)])
def test_example_robot_data_arms_round_trip(name, nq):
    r = Robot.load(name)
    assert r.nq == nq and len(r.joint_names) == nq and r.urdf_path is not None
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(np.maximum(r.lower, -3), np.minimum(r.upper, 3))
        T = r.fk(q)
        res = r.ik(T)
        assert res.success
        pe, oe = _pose_errors(r.fk(res.q), T)
        assert pe <= 1e-6 and oe <= 1e-6
        assert r.within_limits(res.q)
