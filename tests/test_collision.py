"""Collision geometry, obstacles and certified clearance (real Pinocchio + coal).

Independent numbers: closed-form distances (point-sphere, point-box, point-segment), a brute-force
segment distance, the containment test of two cylinders at points, every pair by coal against
the pruned search, and a dense reference sampling against the certified bound.
"""

from __future__ import annotations

import base64
import json
import math
import re

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import planner
from planner.case import load_paper_case
from planner.case.obstacles import ClearanceSpec, parse_clearance, parse_obstacles
from planner.case.waypoints import rpy_to_matrix
from planner.errors import CollisionError, FileFormatError, InputError
from planner.kinematics.collision import (
    CollisionChecker,
    JointTree,
    Obstacle,
    check_waypoints_clear,
    parse_allowed_pairs,
    segment_distance,
    select_pairs,
)
from planner.trajectory.poly353 import Trajectory353
from planner.viz.animation import SCENE_ROOT, OfflineWindow, animation_html, build_scene

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

# One revolute joint (z, at height 0.2 m) carrying a sphere of radius 0.1 m at 0.5 m from the
# axis: its centre is (0.5 cos q, 0.5 sin q, 0.2).
PROBE_URDF = """<?xml version="1.0"?>
<robot name="probe">
  <link name="base"/>
  <link name="arm"><collision><origin xyz="0.5 0 0"/><geometry><sphere radius="0.1"/></geometry>
    </collision><visual><origin xyz="0.5 0 0"/><geometry><sphere radius="0.1"/></geometry>
    </visual></link>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-3.2" upper="3.2" effort="1" velocity="2"/></joint>
  <joint name="tool" type="fixed"><parent link="arm"/><child link="tool0"/>
    <origin xyz="0.5 0 0"/></joint>
</robot>
"""
R_PROBE, ARM = 0.1, 0.5


def probe_centre(q: float) -> np.ndarray:
    return np.array([ARM * math.cos(q), ARM * math.sin(q), 0.2])


def pose(xyz, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(np.asarray(rpy, dtype=float))
    T[:3, 3] = xyz
    return T


@pytest.fixture(scope="module")
def probe() -> planner.Robot:
    return planner.Robot.from_urdf_string(PROBE_URDF, name="probe")


@pytest.fixture(scope="module")
def irb() -> planner.Robot:
    return planner.Robot.load("irb2600")


@pytest.fixture(scope="module")
def paper_robot() -> planner.Robot:
    return planner.Robot.load("irb2600-paper")


@pytest.fixture(scope="module")
def paper_case():
    return load_paper_case()


#: Obstacles around the paper's motion (5 to 40 cm from it), in the paper robot's base frame.
CELL = [
    ("sphere_0", "sphere", (0.15,), (1.643, -0.777, 0.816)),
    ("box_1", "box", (0.3, 0.4, 0.2), (1.41, 0.307, 0.32)),
    ("cylinder_2", "cylinder", (0.1, 0.6), (0.931, 1.363, -0.714)),
    ("capsule_3", "capsule", (0.08, 0.4), (-0.361, 0.406, -0.449)),
    ("sphere_4", "sphere", (0.15,), (0.648, -0.474, 0.651)),
    ("box_5", "box", (0.3, 0.4, 0.2), (-0.385, -0.544, -0.026)),
]


def cell() -> list[Obstacle]:
    return [Obstacle(n, k, s, pose(c, (0.1 * i, -0.2, 0.3))) for i, (n, k, s, c) in enumerate(CELL)]


# ------------------------------------------------------------------ analytic distances


def _point_box(p: np.ndarray, T: np.ndarray, size) -> float:
    local = T[:3, :3].T @ (p - T[:3, 3])
    half = np.asarray(size) / 2
    return float(np.linalg.norm(local - np.clip(local, -half, half)))


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + u * (b - a))))


def test_distances_match_closed_forms(probe: planner.Robot) -> None:
    T_box = pose((0.2, 0.75, 0.3), (0.3, -0.2, 0.5))
    T_cap = pose((-0.7, -0.1, 0.5), (0.9, 0.4, -0.3))
    obstacles = [
        Obstacle.sphere("ball", 0.2, (0.3, -0.55, 0.35)),
        Obstacle("crate", "box", (0.2, 0.4, 0.6), T_box),
        Obstacle("rod", "capsule", (0.05, 0.8), T_cap),
    ]
    checker = CollisionChecker(probe, obstacles)
    assert checker.pairs == (("arm", "ball"), ("arm", "crate"), ("arm", "rod"))
    axis_z = T_cap[:3, 2]
    a, b = T_cap[:3, 3] - 0.4 * axis_z, T_cap[:3, 3] + 0.4 * axis_z
    Q = np.linspace(-3.0, 3.0, 61)
    expected = np.array(
        [
            [
                np.linalg.norm(probe_centre(q) - [0.3, -0.55, 0.35]) - 0.3,
                _point_box(probe_centre(q), T_box, (0.2, 0.4, 0.6)) - R_PROBE,
                _point_segment(probe_centre(q), a, b) - 0.15,
            ]
            for q in Q
        ]
    )
    got = np.array([checker.distances([q]) for q in Q])
    # the box distance is closed form only while the centre is outside the box
    assert np.all([_point_box(probe_centre(q), T_box, (0.2, 0.4, 0.6)) > 0 for q in Q])
    assert (expected < 0).any() and (expected > 0).any()  # penetration and separation
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    res = checker.min_distance(Q[:, None])
    np.testing.assert_allclose(res.distance, expected.min(axis=1), rtol=0, atol=1e-9)
    assert res.exact.all()
    assert [checker.pairs[k] for k in res.pair] == res.names()
    np.testing.assert_array_equal(res.pair, expected.argmin(axis=1))


def test_closest_points_and_lever_arm_of_the_probe(probe: planner.Robot) -> None:
    o = np.array([1.0, 0.6, 0.4])
    checker = CollisionChecker(probe, [Obstacle.sphere("ball", 0.2, o)])
    q = 0.3
    c = probe_centre(q)
    u = (o - c) / np.linalg.norm(o - c)
    pts = checker.closest_points([q], 0)
    np.testing.assert_allclose(pts, [c + R_PROBE * u, o - 0.2 * u], atol=1e-9)
    # the farthest point of the sphere from the joint axis is 0.5 + 0.1 m away
    np.testing.assert_allclose(checker.lever_arms, [[ARM + R_PROBE]], atol=1e-12)
    np.testing.assert_allclose(checker.point_speed_bounds([2.0]), [2.0 * (ARM + R_PROBE)])


def test_segment_distance_matches_brute_force() -> None:
    rng = np.random.default_rng(3)
    P0, P1, Q0, Q1 = (rng.normal(size=(400, 3)) for _ in range(4))
    P1[:40] = P0[:40]  # points
    Q1[40:80] = Q0[40:80]
    Q1[80:120] = Q0[80:120] + 1.7 * (P1[80:120] - P0[80:120])  # parallel
    d = segment_distance(P0, P1, Q0, Q1)
    s = np.linspace(0.0, 1.0, 401)
    for k in range(400):
        A = P0[k] + s[:, None] * (P1[k] - P0[k])
        B = Q0[k] + s[:, None] * (Q1[k] - Q0[k])
        brute = np.sqrt(((A[:, None] - B[None]) ** 2).sum(-1)).min()
        grid = (np.linalg.norm(P1[k] - P0[k]) + np.linalg.norm(Q1[k] - Q0[k])) / 400
        assert brute - grid - 1e-12 <= d[k] <= brute + 1e-12


def test_pruned_search_equals_every_pair_and_bounds_are_lower_bounds(irb) -> None:
    obstacles = [Obstacle(n, k, s, pose(c)) for n, k, s, c in CELL]
    checker = CollisionChecker(irb, obstacles, margin=0.02)
    rng = np.random.default_rng(7)
    Q = rng.uniform(irb.lower, irb.upper, (150, 6))
    every = np.array([checker.distances(q) for q in Q])  # coal, all pairs
    res = checker.min_distance(Q)
    # GJK pairs (cylinders, boxes) agree to coal's tolerance only (warm starts differ)
    np.testing.assert_allclose(res.distance, every.min(axis=1), atol=5e-6)
    np.testing.assert_allclose(res.clearance, (every - checker.required).min(axis=1), atol=5e-6)
    # cutoff: configurations whose bound clears it get the bound only (self pairs off here: the
    # forearm end and the wrist housing are always closer than their bounding capsules)
    obstacles_only = CollisionChecker(irb, obstacles, margin=0.02, self_collision=False)
    exact = (every[:, ~checker.is_self] - 0.02).min(axis=1)
    lb = obstacles_only.min_distance(Q, cutoff=0.0)
    assert not lb.exact.all() and lb.exact.any()
    skipped = ~lb.exact
    assert np.all(lb.clearance[skipped] >= 0.0)
    assert np.all(lb.clearance[skipped] <= exact[skipped] + 5e-6)  # lower bounds
    np.testing.assert_allclose(lb.clearance[lb.exact], exact[lb.exact], atol=5e-6)


# ------------------------------------------------------------------ robot geometry, self pairs


def test_robots_carry_collision_geometry() -> None:
    for name, n_geoms, kind in (("irb2600", 12, "Cylinder"), ("ur5", 8, "BVHModelOBBRSS")):
        robot = planner.Robot.load(name)
        geoms = robot.collision_model.geometryObjects
        assert len(geoms) == n_geoms
        assert type(geoms[1].geometry).__name__ == kind
    panda = planner.Robot.load("panda")  # fingers locked: geometry reduced with the model
    assert panda.nq == 7 and len(panda.collision_model.geometryObjects) == 17
    assert max(g.parentJoint for g in panda.collision_model.geometryObjects) == 7
    checker = CollisionChecker(panda)
    assert checker.min_distance(checker.home[None]).distance[0] > 0


def _inside(points: np.ndarray, M: np.ndarray, shape) -> np.ndarray:
    """Which points (k, 3) lie inside a coal Box or Cylinder placed at M (4, 4)."""
    x = (points - M[:3, 3]) @ M[:3, :3]
    if type(shape).__name__ == "Box":
        return np.all(np.abs(x) <= np.asarray(shape.halfSide) + 1e-12, axis=1)
    radial = np.hypot(x[:, 0], x[:, 1])
    return (np.abs(x[:, 2]) <= shape.halfLength + 1e-12) & (radial <= shape.radius + 1e-12)


def _fill(M: np.ndarray, shape, rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Random points (n, 3) filling a coal Box or Cylinder placed at M, surface included."""
    u = rng.uniform(-1.0, 1.0, (n, 3))
    u[: n // 4] = np.sign(u[: n // 4])  # corners and rims
    if type(shape).__name__ == "Box":
        local = u * np.asarray(shape.halfSide)
    else:
        ang = np.pi * u[:, 0]
        rad = shape.radius * np.sqrt(np.abs(u[:, 1]))
        rad[: n // 4] = shape.radius
        local = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), u[:, 2] * shape.halfLength])
    return local @ M[:3, :3].T + M[:3, 3]


@pytest.mark.parametrize("name", ["irb2600", "irb2600-paper"])
def test_collision_geometry_covers_the_visuals(name: str) -> None:
    """At random configurations every point of every visual primitive lies inside the union of
    the collision primitives (a segment may end inside the next link's joint housing)."""
    robot = planner.Robot.load(name)
    rng = np.random.default_rng(0)
    vdata, cdata = pin.GeometryData(robot.visual_model), pin.GeometryData(robot.collision_model)
    for q in rng.uniform(robot.lower, robot.upper, (5, robot.nq)):
        pin.updateGeometryPlacements(robot.model, robot.data, robot.visual_model, vdata, q)
        pin.updateGeometryPlacements(robot.model, robot.data, robot.collision_model, cdata, q)
        cols = [
            (cdata.oMg[k].homogeneous, g.geometry)
            for k, g in enumerate(robot.collision_model.geometryObjects)
        ]
        for k, g in enumerate(robot.visual_model.geometryObjects):
            pts = _fill(vdata.oMg[k].homogeneous, g.geometry, rng)
            covered = np.zeros(len(pts), dtype=bool)
            for M, shape in cols:
                covered |= _inside(pts, M, shape)
            assert covered.all(), (g.name, pts[~covered][:3])


def _cylinder_points(T: np.ndarray, radius: float, length: float, n: int = 12) -> np.ndarray:
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    z = np.linspace(-length / 2, length / 2, n)
    r = np.linspace(0, radius, 4)
    g = np.array([[rr * math.cos(a), rr * math.sin(a), zz] for a in ang for zz in z for rr in r])
    return g @ T[:3, :3].T + T[:3, 3]


def test_known_self_collision_names_the_link_pair(irb) -> None:
    """Wrist bent 115 deg: the flange housing (link_6) dips into the forearm (link_3).

    Proven without coal: a point of link_6's collision cylinder lies inside link_3's forearm
    cylinder (both from the URDF, placed by Pinocchio's forward kinematics)."""
    checker = CollisionChecker(irb)
    q = np.array([0.0, 0.0, 0.0, 0.0, math.radians(115), 0.0])
    data = irb.model.createData()
    pin.framesForwardKinematics(irb.model, data, q)
    geo = {g.name: g for g in irb.collision_model.geometryObjects}

    def world(name):
        g = geo[name]
        return (data.oMf[g.parentFrame] * g.placement).homogeneous, g.geometry

    T6, c6 = world("link_6_0")
    T3, c3 = world("link_3_2")
    pts = _cylinder_points(T6, c6.radius, 2 * c6.halfLength)
    local = (pts - T3[:3, 3]) @ T3[:3, :3]
    inside = (np.abs(local[:, 2]) < c3.halfLength) & (
        np.hypot(local[:, 0], local[:, 1]) < c3.radius
    )
    assert inside.any()
    res = checker.min_distance(q[None])
    assert res.distance[0] < 0 and res.names()[0] == ("link_3", "link_6")
    # allowed by the user: never checked, and listed as skipped
    allowed = CollisionChecker(irb, allowed_pairs=[("link_6", "link_3")])
    assert ("link_3", "link_6") not in allowed.pairs
    assert allowed.min_distance(q[None]).distance[0] > 0
    assert any(
        s.reason == "allowed by the user" and set(s.bodies) == {"link_3", "link_6"}
        for s in allowed.skipped
    )


def test_adjacent_home_contacts_and_srdf_pairs_are_skipped(irb) -> None:
    abb = CollisionChecker(irb)
    adjacent = {s.bodies: s.reason for s in abb.skipped if s.reason.startswith("adjacent")}
    chain = ["base_link"] + [f"link_{i}" for i in range(1, 7)]
    assert set(adjacent) == set(zip(chain[:-1], chain[1:], strict=True)) | {("link_3", "link_5")}
    assert adjacent[("link_3", "link_5")] == "adjacent links (joints joint_4, joint_5 at one point)"
    at_home = [s.geometries for s in abb.skipped if s.reason == "in contact at home"]
    assert at_home == [("link_4_0", "link_6_0")]  # the two wrist housings
    assert abb.min_distance(abb.home[None]).distance[0] > 0  # the home is clear otherwise
    # another home: the wrist folded onto the forearm becomes "by design" (and is not reported)
    folded = np.array([0.0, 0.0, 0.0, 0.0, math.radians(115), 0.0])
    assert abb.min_distance(folded[None]).distance[0] < 0
    custom = CollisionChecker(irb, home=folded)
    assert ("link_3_2", "link_6_0") in [s.geometries for s in custom.skipped]
    assert custom.min_distance(folded[None]).distance[0] > 0
    # the Panda's SRDF (example-robot-data) disables pairs its meshes always touch
    panda = planner.Robot.load("panda")
    with_srdf = CollisionChecker(panda)
    reasons = {frozenset(s.bodies): s.reason for s in with_srdf.skipped}
    assert reasons[frozenset(("panda_link5", "panda_link7"))] == "disabled in the SRDF (Default)"
    without = CollisionChecker(panda, srdf=None)
    assert ("panda_link5_0", "panda_link7_0") in [s.geometries for s in without.skipped]
    assert without.n_pairs > with_srdf.n_pairs


def test_pair_selection_on_plain_data() -> None:
    """The pair rules on a hand-made tree (no robot, no coal object), expected pairs by hand.

    Joints 1-5 in a chain; joint 3 sits 0.2 m from joint 2, joints 4 and 5 at the origin of the
    joint before them (a spherical wrist). Geometries 0-4 on links l1-l5, geometry 5 a second
    one on l5, geometry 6 the obstacle "box".
    """
    tree = JointTree(
        parents=(0, 0, 1, 2, 3, 4),
        offsets=(0.0, 0.1, 0.3, 0.2, 0.0, 0.0),
        names=("universe", "j1", "j2", "j3", "j4", "j5"),
    )
    body = ["l1", "l2", "l3", "l4", "l5", "l5", "box"]
    geoms = ["l1_0", "l2_0", "l3_0", "l4_0", "l5_0", "l5_1", "box"]
    joint_of = [1, 2, 3, 4, 5, 5, 0]
    allowed = parse_allowed_pairs([("l1", "box"), ["l1", "l4"]], body, set(body[:6]), 6)
    assert allowed == {frozenset(("l1", "box")), frozenset(("l1", "l4"))}
    srdf = {frozenset(("l1", "l5")): "Never"}
    sel = select_pairs(body, geoms, joint_of, 6, tree, allowed, srdf, True)
    assert sel.obstacle_pairs == [(1, 6), (2, 6), (3, 6), (4, 6), (5, 6)]
    assert sel.self_pairs == [(0, 2)]  # l1 - l3: joint 3 is 0.2 m away, not at one point
    assert [(*s.bodies, s.reason) for s in sel.skipped.values()] == [
        ("l1", "box", "allowed by the user"),
        ("l1", "l2", "adjacent links (joint j2)"),
        ("l1", "l4", "allowed by the user"),
        ("l1", "l5", "disabled in the SRDF (Never)"),
        ("l2", "l3", "adjacent links (joint j3)"),
        ("l2", "l4", "adjacent links (joints j3, j4 at one point)"),
        ("l2", "l5", "adjacent links (joints j3, j4, j5 at one point)"),
        ("l3", "l4", "adjacent links (joint j4)"),
        ("l3", "l5", "adjacent links (joints j4, j5 at one point)"),
        ("l4", "l5", "adjacent links (joint j5)"),
    ]
    assert all(s.geometries is None for s in sel.skipped.values())
    # per geometry pair (contact by design): one entry per geometry pair
    sel.skip(4, 2, "in contact at home", per_geometry=True)
    sel.skip(5, 2, "in contact at home", per_geometry=True)
    assert [s.geometries for s in sel.skipped.values()][-2:] == [("l5_0", "l3_0"), ("l5_1", "l3_0")]
    # without self collision: the obstacle pairs only
    alone = select_pairs(body, geoms, joint_of, 6, tree, allowed, srdf, False)
    assert alone.self_pairs == [] and alone.obstacle_pairs == sel.obstacle_pairs
    assert len(alone.skipped) == 1
    with pytest.raises(InputError, match="'l9' is not a link or obstacle name"):
        parse_allowed_pairs([("l1", "l9")], body, set(body[:6]), 6)
    with pytest.raises(InputError, match="expected two link or obstacle names"):
        parse_allowed_pairs(["l1"], body, set(body[:6]), 6)


def test_joint_tree_of_a_model_matches_the_urdf(irb) -> None:
    """JointTree.of_model on the IRB 2600: a chain, the wrist's joint 5 at joint 4's origin
    (one point), the flange 85 mm past joint 5 (the datasheet's wrist length)."""
    tree = JointTree.of_model(irb.model)
    assert tree.parents == (0, 0, 1, 2, 3, 4, 5)
    assert tree.names[1:] == tuple(f"joint_{i}" for i in range(1, 7))
    assert tree.offsets[5] < 1e-9 and tree.offsets[4] > 0.1
    assert tree.offsets[6] == pytest.approx(0.085)


def test_paper_waypoints_and_plan_are_free_of_self_collision(paper_robot, paper_case) -> None:
    checker = CollisionChecker(paper_robot)
    W = paper_case.waypoints
    check_waypoints_clear(checker, W)  # raises on a collision
    assert np.all(checker.min_distance(W).distance > 0.03)
    for durations in ([4.0, 4.0, 4.0], [2.6945, 3.7020, 3.4843]):  # manual; paper's joint 6
        result = checker.clearance_of(Trajectory353(W, durations), tol=0.005)
        assert result.clear and not result.violated
        assert result.lower_bound > 0.03
        assert result.min_distance - result.lower_bound <= 0.005 + 1e-9


# ------------------------------------------------------------------ the certified bound


def test_certified_bound_holds_on_a_ten_times_finer_sampling(paper_robot, paper_case) -> None:
    traj = Trajectory353(paper_case.waypoints, [2.6945, 3.7020, 3.4843])
    checker = CollisionChecker(paper_robot, cell(), margin=0.02)
    t = np.linspace(0.0, traj.duration, 121)  # ~0.083 s steps
    Q = traj.evaluate(t)
    by_traj = checker.clearance_along(t, Q, traj, refine=False)
    by_peak = checker.clearance_along(t, Q, traj.peaks().qd)
    assert by_traj.n_samples == by_peak.n_samples == t.size
    assert by_peak.lower_bound <= by_traj.lower_bound <= by_traj.min_distance
    fine = np.linspace(0.0, traj.duration, 10 * (t.size - 1) + 1)
    Qf = traj.evaluate(fine)
    ref = checker.min_distance(Qf)
    for r in (by_traj, by_peak):
        assert ref.distance.min() >= r.lower_bound - 1e-6
        assert ref.clearance.min() >= r.clearance_lower_bound - 1e-6
    # every pair, every fine step: the distance changes no faster than its bound
    k_min = int(np.argmin(ref.clearance))
    for centre in (k_min, len(fine) // 2):  # the closest approach, and mid-motion (fast)
        window = slice(max(centre - 30, 0), centre + 30)
        D = np.array([checker.distances(q) for q in Qf[window]])
        tw = fine[window]
        qd = np.abs(traj.evaluate(tw, 1))
        V = np.maximum(qd[:-1], qd[1:]) + traj.peaks().qdd * np.diff(tw)[:, None]
        S = checker.point_speed_bounds(V)
        change = np.abs(np.diff(D, axis=0))
        assert np.all(change <= S * np.diff(tw)[:, None] + 1e-5)  # 1e-5: GJK tolerance
        if centre != k_min:
            assert change.max() > 1e-3  # mid-motion the distances do change


def test_refinement_certifies_a_close_pass(paper_robot, paper_case) -> None:
    """A sphere 3 mm from the arm's path: the initial step leaves a negative bound, bisection
    certifies it; a sphere 1 mm deeper than that is a witnessed violation."""
    traj = Trajectory353(paper_case.waypoints, [2.6945, 3.7020, 3.4843])
    t_star = 4.0
    q_star = traj.evaluate([t_star])[0]
    data = paper_robot.model.createData()
    pin.framesForwardKinematics(paper_robot.model, data, q_star)
    wrist = data.oMf[paper_robot.model.getFrameId("link_5")].translation
    probe = CollisionChecker(
        paper_robot, [Obstacle.sphere("s", 0.05, wrist + [0, 0, 0.5])], self_collision=False
    )
    d_free = probe.min_distance(traj.evaluate(np.linspace(0, traj.duration, 4001))).distance.min()
    ball = Obstacle.sphere("ball", 0.05 + d_free - 0.003, wrist + [0, 0, 0.5])
    checker = CollisionChecker(paper_robot, [ball], self_collision=False)
    res = checker.clearance_of(traj, tol=0.01)
    assert res.clear and 0 <= res.lower_bound <= res.min_distance < 0.0035
    fine = np.linspace(0.0, traj.duration, 20001)
    assert checker.min_distance(traj.evaluate(fine)).distance.min() >= res.lower_bound - 1e-6
    worse = CollisionChecker(
        paper_robot,
        [Obstacle.sphere("ball", ball.size[0] + 0.004, ball.centre)],
        self_collision=False,
    )
    bad = worse.clearance_of(traj, tol=0.01)
    assert bad.violated and not bad.clear and bad.pair[1] == "ball"


# ------------------------------------------------------------------ task file and bad input


TASK = """
[[obstacles]]
name = "fixture"
shape = "sphere"
radius_mm = 50
xyz_m = [0.4, 0.0, 0.3]

[[obstacles]]
shape = "box"
size_m = [0.1, 0.2, 0.3]
xyz_mm = [400, 0, 300]
rpy_deg = [0, 0, 90]

[[obstacles]]
shape = "capsule"
radius_m = 0.02
length_m = 0.3
xyz_m = [0, 1, 0]
rpy_rad = [1.5707963267948966, 0, 0]

[clearance]
margin_mm = 20
self_collision = false
allowed_pairs = [["link_1", "link_3"]]
"""


def test_task_tables_parse_to_si() -> None:
    doc = tomllib.loads(TASK)
    obs = parse_obstacles(doc["obstacles"], "task.toml")
    assert [o.name for o in obs] == ["fixture", "obstacle_2", "obstacle_3"]
    assert obs[0] == Obstacle.sphere("fixture", 0.05, (0.4, 0.0, 0.3))
    np.testing.assert_allclose(obs[1].pose[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(obs[1].centre, [0.4, 0.0, 0.3])
    assert obs[1].size == (0.1, 0.2, 0.3) and obs[2].size == (0.02, 0.3)
    spec = parse_clearance(doc["clearance"], "task.toml")
    assert spec == ClearanceSpec(0.02, False, (("link_1", "link_3"),))
    assert parse_clearance(None, "task.toml") == ClearanceSpec()


@pytest.mark.parametrize(
    "table, field",
    [
        ({"shape": "cone", "radius_m": 1, "xyz_m": [0, 0, 0]}, "shape"),
        ({"radius_m": 1, "xyz_m": [0, 0, 0]}, "shape"),
        ({"shape": "sphere", "xyz_m": [0, 0, 0]}, "radius_m"),
        ({"shape": "cylinder", "radius_m": 0.1, "xyz_m": [0, 0, 0]}, "length_m"),
        ({"shape": "box", "xyz_m": [0, 0, 0]}, "size_m"),
        ({"shape": "sphere", "radius_m": -0.1, "xyz_m": [0, 0, 0]}, "radius_m"),
        ({"shape": "box", "size_mm": [10, 0, 10], "xyz_m": [0, 0, 0]}, "size_mm"),
        ({"shape": "box", "size_m": [1, 1], "xyz_m": [0, 0, 0]}, "size_m"),
        ({"shape": "box", "size_m": [1, 1, 1], "radius_m": 1, "xyz_m": [0, 0, 0]}, "radius_m"),
        ({"shape": "sphere", "radius_m": 1}, "xyz_m"),
        ({"shape": "sphere", "radius_m": 1, "xyz_m": [0, 0, 0], "colour": "red"}, "colour"),
        ({"shape": "sphere", "radius_m": 1, "radius_mm": 1, "xyz_m": [0, 0, 0]}, "radius_mm"),
        ({"shape": "sphere", "radius_m": "1", "xyz_m": [0, 0, 0]}, "radius_m"),
        ({"shape": "sphere", "radius_m": 1, "xyz_m": [0, 0, 0], "rpy_deg": [0, 0]}, "rpy_deg"),
        ({"shape": "sphere", "radius_m": 1, "xyz_m": [0, 0, 0], "name": 3}, "name"),
        ({"shape": "sphere", "radius_m": 1, "xyz_m": [0, float("nan"), 0]}, "xyz_m"),
    ],
)
def test_bad_obstacle_tables_name_the_field(table: dict, field: str) -> None:
    with pytest.raises(FileFormatError) as exc:
        parse_obstacles([table], "task.toml")
    msg = str(exc.value)
    assert msg.startswith("task.toml: [[obstacles]] #1") and f" {field}:" in msg
    assert "\n" not in msg


def test_bad_clearance_and_checker_input() -> None:
    for table, field in (
        ({"margin_m": -0.01}, "margin_m"),
        ({"margin": 0.01}, "margin"),
        ({"self_collision": "yes"}, "self_collision"),
        ({"allowed_pairs": [["link_1"]]}, "allowed_pairs[0]"),
        ({"allowed_pairs": "link_1"}, "allowed_pairs"),
    ):
        with pytest.raises(FileFormatError, match=re.escape(f"[clearance] {field}:")):
            parse_clearance(table, "task.toml")
    with pytest.raises(FileFormatError, match="name: 'a' is used by an earlier obstacle"):
        parse_obstacles([{"name": "a", "shape": "sphere", "radius_m": 1, "xyz_m": [0, 0, 0]}] * 2)
    with pytest.raises(InputError, match="shape 'cone'"):
        Obstacle("x", "cone", (1.0,))
    with pytest.raises(InputError, match="radius = -1.0"):
        Obstacle.sphere("x", -1.0, (0, 0, 0))
    with pytest.raises(InputError, match="not a rigid transform"):
        Obstacle("x", "sphere", (1.0,), np.diag([2.0, 1.0, 1.0, 1.0]))


def test_bad_checker_arguments(irb, probe) -> None:
    ball = Obstacle.sphere("ball", 0.1, (1, 1, 1))
    with pytest.raises(InputError, match="used twice"):
        CollisionChecker(irb, [ball, ball])
    with pytest.raises(InputError, match="'link_2' is also a frame"):
        CollisionChecker(irb, [Obstacle.sphere("link_2", 0.1, (1, 1, 1))])
    with pytest.raises(InputError, match="'link_9' is not a link or obstacle name"):
        CollisionChecker(irb, allowed_pairs=[("link_1", "link_9")])
    with pytest.raises(InputError, match="margin = -0.1"):
        CollisionChecker(irb, [ball], margin=-0.1)
    bare = planner.Robot.from_urdf_string(
        PROBE_URDF.replace("<collision>", "<!--").replace("</collision>", "-->"), name="bare"
    )
    with pytest.raises(InputError, match="no collision geometry"):
        CollisionChecker(bare, [ball])
    checker = CollisionChecker(probe, [ball])
    with pytest.raises(InputError, match=r"shape \(T, 1\)"):
        checker.min_distance(np.zeros((3, 2)))
    with pytest.raises(InputError, match="strictly increasing"):
        checker.clearance_along([0.0, 0.0], np.zeros((2, 1)), [1.0])
    with pytest.raises(InputError, match="qd_max must be"):
        checker.clearance_along([0.0, 1.0], np.zeros((2, 1)), [1.0, 2.0])


def test_waypoint_in_an_obstacle_names_obstacle_and_waypoint(paper_robot, paper_case) -> None:
    W = paper_case.waypoints
    data = paper_robot.model.createData()
    pin.framesForwardKinematics(paper_robot.model, data, W[2])
    elbow = data.oMf[paper_robot.model.getFrameId("link_3")].translation
    inside = CollisionChecker(paper_robot, [Obstacle.sphere("fixture", 0.05, elbow)])
    with pytest.raises(
        CollisionError,
        match=r"waypoint 3 of 4: link 'link_\d' is inside obstacle "
        "'fixture'",
    ):
        check_waypoints_clear(inside, W)
    # clear of it by 1 cm, but the margin is 2 cm
    d = (
        CollisionChecker(
            paper_robot,
            [Obstacle.sphere("fixture", 0.05, elbow + [0, 0, 1.0])],
            self_collision=False,
        )
        .min_distance(W[2][None])
        .distance[0]
    )
    near = Obstacle.sphere("fixture", 0.05 + d - 0.01, elbow + [0, 0, 1.0])
    checker = ClearanceSpec(margin=0.02).checker(paper_robot, [near])
    with pytest.raises(
        CollisionError,
        match=r"waypoint 3 of 4: obstacle 'fixture' is 10.0 mm from "
        r"link 'link_\d'; the margin is 20.0 mm",
    ):
        check_waypoints_clear(checker, W)
    assert issubclass(CollisionError, InputError)


# ------------------------------------------------------------------ animation


def _commands(html: str) -> list[dict]:
    payload = re.search(r"var planner_commands = (\[.*?\]);\n", html, re.S)
    assert payload is not None
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(payload.group(1))]


def test_animation_draws_obstacles_and_the_closest_approach(paper_robot, paper_case) -> None:
    traj = Trajectory353(paper_case.waypoints, [2.6945, 3.7020, 3.4843])
    t, q = traj.sample(0.05)[:2]
    obstacles = cell()
    checker = CollisionChecker(paper_robot, obstacles)
    closest = checker.clearance_of(traj, tol=0.02)
    plain = animation_html(paper_robot, t, q)
    assert "/obstacles/" not in "".join(c.get("path", "") for c in _commands(plain))
    html = animation_html(paper_robot, t, q, obstacles=obstacles, closest=closest)
    cmds = _commands(html)
    drawn = {c["path"]: c for c in cmds if c["type"] == "set_object"}
    moved = {c["path"]: c for c in cmds if c["type"] == "set_transform"}
    for ob in obstacles:
        path = f"{SCENE_ROOT}/obstacles/{ob.name}"
        assert path in drawn
        M = np.array(moved[path]["matrix"], dtype=float).reshape(4, 4).T  # column-major
        np.testing.assert_allclose(M, ob.pose, atol=1e-6)
    for k in (1, 2):
        M = np.array(moved[f"{SCENE_ROOT}/closest/p{k}"]["matrix"], dtype=float).reshape(4, 4).T
        np.testing.assert_allclose(M[:3, 3], closest.points[k - 1], atol=1e-6)
    assert f"{SCENE_ROOT}/closest/segment" in drawn
    # the robot part of the scene is unchanged by the extras
    robot_plain = [c for c in _commands(plain) if "/robot/" in c.get("path", "")]
    robot_extra = [c for c in cmds if "/robot/" in c.get("path", "")]
    assert robot_plain == robot_extra
    with pytest.raises(InputError, match="closest"):
        build_scene(meshcat.Visualizer(window=OfflineWindow()), paper_robot, t, q, closest=[1, 2])


@pytest.mark.browser
def test_obstacles_and_closest_markers_render_in_chromium(paper_robot, tmp_path) -> None:
    """Same robot pose and camera with and without the extras: the obstacles change thousands
    of pixels, the closest-approach markers are red pixels that are not there without them."""
    from test_animation import screenshots

    q = np.tile(np.array([0.3, 2.6, -1.4, 0.0, -0.2, 1.2]), (2, 1))  # standing still
    t = np.array([0.0, 1.0])
    data = paper_robot.model.createData()
    pin.framesForwardKinematics(paper_robot.model, data, q[0])
    elbow = data.oMf[paper_robot.model.getFrameId("link_3")].translation
    ball = Obstacle.sphere("ball", 0.12, elbow + [0.0, 0.0, 0.45])  # above the elbow
    checker = CollisionChecker(paper_robot, [ball], self_collision=False)
    closest = checker.clearance_along(t, q, np.zeros(6))
    frames = []
    for extras in ({}, {"obstacles": [ball], "closest": closest}):
        info = build_scene(meshcat.Visualizer(window=OfflineWindow()), paper_robot, t, q, **extras)
        frames.append(info.camera_position)
    np.testing.assert_allclose(frames[0], frames[1], atol=1e-9)  # the extras lie in the view
    plain = tmp_path / "plain.html"
    plain.write_text(animation_html(paper_robot, t, q))
    extra = tmp_path / "extra.html"
    extra.write_text(animation_html(paper_robot, t, q, obstacles=[ball], closest=closest))
    a, b = screenshots(plain, [(600, True)])[0], screenshots(extra, [(600, True)])[0]

    def red(img):
        r, g, bl = img[..., 0], img[..., 1], img[..., 2]
        return (r >= 100) & (g <= 0.15 * r) & (bl <= 0.15 * r)

    changed = (np.abs(a - b).max(axis=2) > 30).sum()
    assert changed >= 2000, changed
    assert red(a).sum() == 0 and red(b).sum() >= 30, (red(a).sum(), red(b).sum())
