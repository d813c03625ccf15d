"""Dynamics: model data, RNEA against CRBA/NLE, the time-scaling law, energy, TOPP-RA torques.

Every expected value comes from a different computation than the one tested: the equations of
motion assembled from CRBA and nonLinearEffects, the gradient of the potential energy, Jacobian
transposes, a re-solved slower trajectory, closed-form integrals, Monte Carlo solids.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from rnea_oracle import BatchRNEA

from planner import Robot
from planner._io import robots_dir
from planner.baseline import LIMIT_TOLERANCE, retime_ppoly, retime_ppoly_torque
from planner.errors import FileFormatError, InputError, RobotNotFoundError
from planner.kinematics import irb2600_estimate as est
from planner.kinematics.dh import load_dh, parse_dh
from planner.kinematics.dynamics import (
    energy_metrics,
    gravity_torques,
    joint_torques,
    mechanical_energy,
    min_time_scale_for_torque,
    scaled_torque,
    thermal_proxy,
)
from planner.kinematics.inertia import combine, cylinder, validate_inertial
from planner.kinematics.irb2600 import paper_to_abb
from planner.kinematics.urdfgen import dh_to_urdf
from planner.trajectory.poly353 import Trajectory353

ROBOTS = ["ur5", "panda", "irb2600-paper", "irb2600"]


@pytest.fixture(scope="module")
def robots():
    return {name: Robot.load(name) for name in ROBOTS}


def _states(robot, m, seed):
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.lower, -math.pi)
    hi = np.minimum(robot.upper, math.pi)
    q = rng.uniform(lo, hi, (m, robot.nq))
    return q, rng.normal(0, 1.5, (m, robot.nq)), rng.normal(0, 3.0, (m, robot.nq))


# ------------------------------------------------------------------ equations of motion
@pytest.mark.parametrize("name", ROBOTS)
def test_rnea_equals_mass_matrix_times_qdd_plus_nonlinear_effects(robots, name):
    r = robots[name]
    q, qd, qdd = _states(r, 40, seed=hash(name) % 1000)
    tau = r.inverse_dynamics(q, qd, qdd)
    M = r.mass_matrix(q)
    h = r.nonlinear_effects(q, qd)
    np.testing.assert_allclose(tau, np.einsum("kij,kj->ki", M, qdd) + h, rtol=1e-9, atol=1e-9)
    # C(q, qd) qd from Pinocchio's Coriolis matrix, g(q) from the gravity term
    data = r.model.createData()
    for k in range(5):
        C = pin.computeCoriolisMatrix(r.model, data, q[k], qd[k])
        np.testing.assert_allclose(h[k], C @ qd[k] + r.gravity(q[k]), rtol=1e-9, atol=1e-9)
    # symmetric positive definite, and ABA inverts RNEA
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    assert np.all(np.linalg.eigvalsh(M) > 0)
    np.testing.assert_allclose(r.forward_dynamics(q, qd, tau), qdd, rtol=1e-7, atol=1e-7)
    # single states give single results
    assert r.inverse_dynamics(q[0], qd[0], qdd[0]).shape == (r.nq,)
    assert r.mass_matrix(q[0]).shape == (r.nq, r.nq)


PRISMATIC_URDF = """<robot name="slide_arm">
  <link name="base"/>
  <link name="carriage"><inertial><origin xyz="0.1 0 0.05"/><mass value="4"/>
    <inertia ixx="0.05" iyy="0.06" izz="0.07" ixy="0.01" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.3 0 0" rpy="0 0.3 0"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.08" izz="0.08" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool0"/>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
    <origin xyz="0 0 0.2" rpy="0.2 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="turn" type="revolute"><parent link="carriage"/><child link="arm"/>
    <origin xyz="0.1 0.05 0" rpy="0 0.4 0.1"/><axis xyz="0.36 0 0.48"/>
    <limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="fix" type="fixed"><parent link="arm"/><child link="tool0"/>
    <origin xyz="0.6 0 0"/></joint>
</robot>"""


@pytest.mark.parametrize("name", [*ROBOTS, "ur5+payload", "prismatic"])
def test_rnea_against_an_independent_newton_euler(robots, name):
    """Pinocchio's RNEA against Newton-Euler written out in numpy (tests/rnea_oracle.py)."""
    if name == "ur5+payload":
        r = Robot.load("ur5", payload_kg=3.0)
    elif name == "prismatic":
        r = Robot.from_urdf_string(PRISMATIC_URDF)
    else:
        r = robots[name]
    q, qd, qdd = _states(r, 50, seed=21)
    oracle = BatchRNEA(r.model)
    np.testing.assert_allclose(r.inverse_dynamics(q, qd, qdd), oracle(q, qd, qdd), atol=1e-9)
    np.testing.assert_allclose(r.gravity(q), oracle.gravity(q), atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_gravity_is_the_gradient_of_the_potential_energy(robots, name):
    r = robots[name]
    q, _, _ = _states(r, 4, seed=7)
    data = r.model.createData()
    eps = 1e-6
    for qk in q:
        grad = np.empty(r.nq)
        for j in range(r.nq):
            dq = np.zeros(r.nq)
            dq[j] = eps
            up = pin.computePotentialEnergy(r.model, data, qk + dq)
            down = pin.computePotentialEnergy(r.model, data, qk - dq)
            grad[j] = (up - down) / (2 * eps)
        np.testing.assert_allclose(r.gravity(qk), grad, rtol=1e-6, atol=1e-5)


def test_payload_adds_jacobian_transpose_of_its_weight(robots):
    r = robots["ur5"]
    rp = Robot.load("ur5", payload_kg=2.5)
    assert rp.payload_kg == 2.5
    assert rp.total_mass == pytest.approx(r.total_mass + 2.5)
    q, _, _ = _states(r, 3, seed=3)
    data = r.model.createData()
    fid = r.model.getFrameId("tool0")
    for qk in q:
        J = pin.computeFrameJacobian(r.model, data, qk, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        weight = np.array([0.0, 0.0, 2.5 * 9.81])  # the force the joints must hold up
        np.testing.assert_allclose(rp.gravity(qk) - r.gravity(qk), J[:3].T @ weight, atol=1e-9)
    # the original robot is untouched
    assert r.total_mass == pytest.approx(Robot.load("ur5").total_mass)


def test_irb2600_rated_payload_sits_at_its_assumed_centre_of_mass():
    r = Robot.load("irb2600", payload_kg=est.RATED_PAYLOAD_KG)
    r0 = Robot.load("irb2600")
    q = np.radians([10.0, 20.0, -30.0, 40.0, 50.0, 60.0])
    data = r0.model.createData()
    fid = r0.model.getFrameId("tool0")
    pin.framesForwardKinematics(r0.model, data, q)
    oMf = data.oMf[fid]
    com_world = oMf.act(np.array(est.PAYLOAD_COM_M))
    # Jacobian of the payload's centre of mass = tool Jacobian moved to that point
    J6 = pin.computeFrameJacobian(r0.model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    lever = com_world - oMf.translation
    Jc = J6[:3] - np.cross(lever, J6[3:].T).T
    weight = np.array([0.0, 0.0, 12.0 * 9.81])
    np.testing.assert_allclose(r.gravity(q) - r0.gravity(q), Jc.T @ weight, atol=1e-8)


def test_effort_limits_come_from_the_urdf(robots):
    np.testing.assert_array_equal(robots["ur5"].effort_limits, [150, 150, 150, 28, 28, 28])
    np.testing.assert_array_equal(robots["panda"].effort_limits, [87, 87, 87, 87, 12, 12, 12])
    table = load_dh(robots_dir() / "irb2600" / "abb.dh.toml")
    np.testing.assert_array_equal(robots["irb2600"].effort_limits, table.effort)
    np.testing.assert_array_equal(robots["irb2600-paper"].effort_limits, table.effort)
    assert all(robots[n].has_inertias for n in ROBOTS)


# ------------------------------------------------------------------ the IRB 2600 estimate
def test_irb2600_total_mass_is_the_datasheet_figure(robots):
    for name in ("irb2600", "irb2600-paper"):
        assert robots[name].total_mass == pytest.approx(272.0, abs=1e-9)
    assert Robot.load("irb2600", payload_kg=12).total_mass == pytest.approx(284.0, abs=1e-9)
    for rel in ("abb.dh.toml", "paper.dh.toml"):
        assert load_dh(robots_dir() / "irb2600" / rel).total_mass == pytest.approx(272.0)


def test_paper_and_abb_models_are_the_same_bodies(robots):
    """Two URDFs with different frames: torques agree through the joint mapping."""
    rp, ra = robots["irb2600-paper"], robots["irb2600"]
    q, qd, qdd = _states(rp, 30, seed=11)
    sign = np.array([1, 1, 1, 1, -1, 1.0])  # q5_abb = -q5_paper, other offsets constant
    tau_p = rp.inverse_dynamics(q, qd, qdd)
    tau_a = ra.inverse_dynamics(paper_to_abb(q), sign * qd, sign * qdd)
    np.testing.assert_allclose(tau_p, sign * tau_a, rtol=1e-9, atol=1e-8)


def test_dh_files_hold_the_estimate_and_every_estimated_line_says_assumption():
    effort = est.derive_effort_limits(load_dh(robots_dir() / "irb2600" / "abb.dh.toml"))
    for rel in ("abb.dh.toml", "paper.dh.toml"):
        path = robots_dir() / "irb2600" / rel
        assert est.check_table(load_dh(path), effort) == []
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for k, line in enumerate(lines):
            if line.startswith(
                ("effort", "[joints.inertial]", "[base_inertial]", "com", "inertia")
            ):
                assert "ASSUMPTION" in line, line
            if line.startswith("mass"):  # only the rated payload's mass is the datasheet's
                assert "ASSUMPTION" in line or lines[k - 1].startswith("[payload]"), line
        assert text.count("ASSUMPTION") >= 6 * 5 + 4


def test_gravity_torque_is_the_moment_of_the_weights_and_the_limits_hold_it():
    r = Robot.load("irb2600", payload_kg=12)
    data = r.model.createData()
    stretched = est.STRETCHED_ABB
    rng = np.random.default_rng(5)
    for q in [stretched, *rng.uniform(est.ABB_SAMPLE_LOWER, est.ABB_SAMPLE_UPPER, (3, 6))]:
        pin.forwardKinematics(r.model, data, q)
        g = r.gravity(q)
        weight = np.array([0.0, 0.0, -9.81])
        for j in range(1, 7):  # joint j: moment of the weights of every body beyond it
            axis = data.oMi[j].rotation[:, 2]
            p = data.oMi[j].translation
            moment = sum(
                np.cross(
                    data.oMi[i].act(r.model.inertias[i].lever) - p,
                    r.model.inertias[i].mass * weight,
                )
                for i in range(j, r.model.njoints)
            )
            assert g[j - 1] == pytest.approx(-axis @ moment, abs=1e-8)
    g = r.gravity(stretched)
    assert abs(g[1]) > 800  # the horizontal arm weighs on axis 2
    assert np.all(r.effort_limits[1:3] > est.TORQUE_FACTOR * np.abs(g[1:3]))


def test_inertia_solids_against_monte_carlo():
    rng = np.random.default_rng(0)
    r, h, m = 0.1, 0.4, 3.0
    n = 400_000
    rad = r * np.sqrt(rng.uniform(0, 1, n))
    ang = rng.uniform(0, 2 * np.pi, n)
    pts = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), rng.uniform(-h / 2, h / 2, n)])
    mc = m * (np.eye(3) * np.mean(np.sum(pts**2, axis=1)) - pts.T @ pts / n)
    np.testing.assert_allclose(cylinder(m, r, h), mc, rtol=1e-2, atol=1e-4)
    # two point-like parts: parallel-axis theorem
    tiny = np.zeros((3, 3))
    both = combine([(1.0, [0, 0, 0], tiny), (1.0, [2.0, 0, 0], tiny)])
    assert both.com == (1.0, 0.0, 0.0)
    np.testing.assert_allclose(both.matrix, np.diag([0.0, 2.0, 2.0]), atol=1e-12)


# ------------------------------------------------------------------ bad input
HEADER = """
name = "t"
convention = "modified"
length_unit = "mm"
angle_unit = "deg"
base_link = "base_link"
tool_frame = "tool0"
"""


def _joint(name, inertial="", effort=""):
    text = (
        f'\n[[joints]]\nname = "{name}"\nalpha = 0.0\na = 0.0\nd = 100.0\ntheta_offset = 0.0\n'
        "lower = -90.0\nupper = 90.0\nvelocity = 80.0\n"
    )
    if effort:
        text += f"effort = {effort}\n"
    if inertial:
        text += f"[joints.inertial]\n{inertial}\n"
    return text


GOOD = "mass = 2.0\ncom = [0.0, 0.0, 50.0]\ninertia = { ixx = 0.02, iyy = 0.02, izz = 0.01 }"


@pytest.mark.parametrize(
    "inertial, words",
    [
        ("mass = -2.0\ncom = [0.0, 0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = 1 }", "mass"),
        ("mass = 0.0\ncom = [0.0, 0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = 1 }", "mass"),
        (
            "mass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = -1 }",
            "positive definite",
        ),
        (
            "mass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = 3 }",
            "triangle",
        ),
        (
            "mass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = 1, ixy = 2 }",
            "positive definite",
        ),
        ("mass = 1.0\ncom = [0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = 1 }", "com"),
        ("mass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = { ixx = 1, iyy = 1, izz = 1, q = 0 }", "q"),
        ("mass = 1.0\ncom = [0.0, 0.0, 0.0]", "inertia"),
    ],
)
def test_bad_inertial_names_the_link(inertial, words):
    text = HEADER + _joint("j1", GOOD) + _joint("j2", inertial)
    with pytest.raises(FileFormatError) as exc:
        parse_dh(text)
    msg = str(exc.value)
    assert "link_2" in msg and "'j2'" in msg and words in msg
    assert "\n" not in msg


def test_inertial_and_effort_are_all_or_none_and_efforts_positive():
    with pytest.raises(FileFormatError, match=r"inertial is given for some joints.*j2"):
        parse_dh(HEADER + _joint("j1", GOOD) + _joint("j2"))
    with pytest.raises(FileFormatError, match=r"effort = -5"):
        parse_dh(HEADER + _joint("j1", effort="-5.0"))
    with pytest.raises(FileFormatError, match=r"effort is given for some joints"):
        parse_dh(HEADER + _joint("j1", effort="5.0") + _joint("j2"))
    with pytest.raises(InputError, match="payload"):
        validate_inertial(-1.0, [0, 0, 0], [0] * 6, "payload", allow_point_mass=True)


def test_generated_urdf_carries_the_inertials_exactly(tmp_path):
    text = HEADER + _joint("j1", GOOD, effort="12.5") + _joint("j2", GOOD, effort="3.0")
    text += "\n[base_inertial]\nmass = 5.0\ncom = [0.0, 0.0, 10.0]\n"
    text += "inertia = { ixx = 0.1, iyy = 0.1, izz = 0.1 }\n"
    table = parse_dh(text)
    r = Robot.from_urdf_string(dh_to_urdf(table))
    np.testing.assert_array_equal(r.effort_limits, [12.5, 3.0])
    assert r.total_mass == pytest.approx(9.0)
    inert = r.model.inertias[1]
    assert inert.mass == pytest.approx(2.0)
    np.testing.assert_allclose(inert.lever, [0, 0, 0.05])
    np.testing.assert_allclose(inert.inertia, np.diag([0.02, 0.02, 0.01]))


def test_torques_of_a_robot_without_inertias_name_the_links():
    table = parse_dh(HEADER + _joint("j1") + _joint("j2"))
    r = Robot.from_urdf_string(dh_to_urdf(table))
    assert not r.has_inertias and r.effort_limits is None
    for call in (
        lambda: r.inverse_dynamics(np.zeros(2), np.zeros(2), np.zeros(2)),
        lambda: r.gravity(np.zeros(2)),
        lambda: r.mass_matrix(np.zeros(2)),
        lambda: joint_torques(r, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2))),
    ):
        with pytest.raises(InputError, match=r"link_1.*link_2"):
            call()


def test_bad_dynamics_input():
    r = Robot.load("ur5")
    with pytest.raises(InputError, match="shape"):
        r.inverse_dynamics(np.zeros(5), np.zeros(6), np.zeros(6))
    with pytest.raises(InputError, match="NaN"):
        r.gravity(np.full(6, np.nan))
    with pytest.raises(InputError, match="payload mass"):
        r.with_payload(-1.0)
    with pytest.raises(RobotNotFoundError, match="unknown robot 'nope'"):
        Robot.load("nope", payload_kg=1.0)
    with pytest.raises(InputError, match="limits must be > 0"):
        min_time_scale_for_torque(np.ones(6), np.zeros(6), np.zeros(6))


# ------------------------------------------------------------------ time scaling
W_UR5 = np.array(
    [
        [0.0, -1.2, 1.0, -1.0, -1.5, 0.0],
        [0.8, -0.6, 0.5, -1.4, -1.2, 0.6],
        [1.6, -0.3, -0.2, -1.8, -0.9, 1.2],
        [2.2, -0.1, -0.6, -2.0, -0.6, 1.6],
    ]
)
D_UR5 = np.array([1.0, 1.5, 1.0])


def test_scaled_torque_equals_rnea_of_the_slowed_trajectory(robots):
    r = robots["ur5"]
    fast = Trajectory353(W_UR5, D_UR5)
    t = np.linspace(0.0, fast.duration, 301)
    q, qd, qdd = (fast.evaluate(t, o) for o in (0, 1, 2))
    tau = joint_torques(r, q, qd, qdd)
    g = gravity_torques(r, q)
    for k in (0.7, 1.0, 1.6, 3.0):
        slow = Trajectory353(W_UR5, k * D_UR5)  # solved from scratch for the new durations
        ts = k * t
        tau_slow = r.inverse_dynamics(*(slow.evaluate(ts, o) for o in (0, 1, 2)))
        np.testing.assert_allclose(scaled_torque(tau, g, k), tau_slow, rtol=1e-8, atol=1e-8)
    # batch of candidates: one scale per leading row
    both = scaled_torque(np.stack([tau, tau]), np.stack([g, g]), np.array([1.0, 2.0]))
    np.testing.assert_allclose(both[1], scaled_torque(tau, g, 2.0))


def test_min_time_scale_is_exactly_where_the_slowed_trajectory_touches_the_limit(robots):
    r = robots["ur5"]
    fast = Trajectory353(W_UR5, 0.35 * D_UR5)
    t = np.linspace(0.0, fast.duration, 401)
    q, qd, qdd = (fast.evaluate(t, o) for o in (0, 1, 2))
    tau = joint_torques(r, q, qd, qdd)
    g = gravity_torques(r, q)
    limit = 0.5 * r.effort_limits
    assert np.abs(tau).max(axis=0)[0] > limit[0]  # too fast as it is
    k = float(min_time_scale_for_torque(tau, g, limit).max())
    assert k > 1
    slow = Trajectory353(W_UR5, k * 0.35 * D_UR5)
    tau_k = r.inverse_dynamics(*(slow.evaluate(k * t, o) for o in (0, 1, 2)))
    ratio = np.abs(tau_k) / limit
    assert ratio.max() == pytest.approx(1.0, abs=1e-9)
    slower = Trajectory353(W_UR5, 0.999 * k * 0.35 * D_UR5)
    tau_s = r.inverse_dynamics(*(slower.evaluate(0.999 * k * t, o) for o in (0, 1, 2)))
    assert (np.abs(tau_s) / limit).max() > 1.0
    # per joint and per sample, with the batch axes kept
    kj = min_time_scale_for_torque(tau[None], g[None], limit, per_joint=True)
    assert kj.shape == (1, len(t), 6)


def test_min_time_scale_closed_form_cases():
    limit = np.array([10.0])
    cases = [  # (tau, g) -> k
        ((5.0, 2.0), math.sqrt(3.0 / 8.0)),  # pushes up: d / (L - g)
        ((-5.0, 2.0), math.sqrt(7.0 / 12.0)),  # pushes down: |d| / (L + g)
        ((3.0, 3.0), 0.0),  # no inertial torque
        ((0.0, 11.0), math.inf),  # gravity alone beyond the limit
        ((25.0, 10.0), math.inf),  # gravity at the limit, pushed out
    ]
    for (tau, g), want in cases:
        got = float(min_time_scale_for_torque([tau], [g], limit))
        assert got == pytest.approx(want) if math.isfinite(want) else math.isinf(got)


# ------------------------------------------------------------------ energy
def test_energy_metrics_against_closed_form_integrals():
    t = np.linspace(0.0, 2 * np.pi, 20001)
    tau = np.column_stack([np.sin(t), 2.0 * np.ones_like(t)])
    qd = np.column_stack([np.cos(t), 0.5 * np.ones_like(t)])
    em = energy_metrics(t, tau, qd)
    # integral |sin cos| over 2 pi = 2; |2 x 0.5| over 2 pi = 2 pi
    np.testing.assert_allclose(em.mechanical_energy_per_joint, [2.0, 2 * np.pi], rtol=1e-6)
    # integral sin^2 = pi; 4 over 2 pi = 8 pi
    np.testing.assert_allclose(em.thermal_proxy_per_joint, [np.pi, 8 * np.pi], rtol=1e-6)
    np.testing.assert_allclose(em.peak_torque, [1.0, 2.0], rtol=1e-6)
    np.testing.assert_allclose(em.peak_torque_rate, [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(em.rms_torque, [math.sqrt(0.5), 2.0], rtol=1e-6)
    assert em.mechanical_energy == pytest.approx(2.0 + 2 * np.pi, rel=1e-6)
    # batched: (m, T, n) with shared times
    batch = np.stack([tau, 2 * tau])
    np.testing.assert_allclose(thermal_proxy(t, batch), [9 * np.pi, 36 * np.pi], rtol=1e-6)
    e2 = mechanical_energy(t, batch, np.stack([qd, qd]))
    np.testing.assert_allclose(e2, [2 + 2 * np.pi, 4 + 4 * np.pi], rtol=1e-6)


# ------------------------------------------------------------------ TOPP-RA with torques
def test_toppra_torque_retiming_of_a_ur5_path_is_checked_densely(robots):
    r = robots["ur5"]
    limit = 0.5 * r.effort_limits
    pp = Trajectory353(W_UR5, D_UR5).to_ppoly()
    res = retime_ppoly_torque(pp, r, torque=limit, dt=2e-4)
    # dense: several samples per grid interval; torques recomputed from the samples
    assert len(res.times) > 5 * len(res.gridpoints)
    tau = r.inverse_dynamics(res.q, res.qd, res.qdd)
    ratio = np.abs(tau).max(axis=0) / limit
    assert ratio.max() <= 1 + LIMIT_TOLERANCE
    assert ratio.max() >= 0.99  # time-optimal: some torque sits at its limit
    np.testing.assert_allclose(res.tau, tau)
    np.testing.assert_allclose(res.q[0], W_UR5[0], atol=1e-9)
    np.testing.assert_allclose(res.q[-1], W_UR5[-1], atol=1e-9)
    # the velocity-only retiming of the same path is faster and breaks the torque limit
    free = retime_ppoly(pp, r.velocity_limits, 1e3 * np.ones(6))
    assert free.duration < res.duration
    tau_free = r.inverse_dynamics(free.q, free.qd, free.qdd)
    assert (np.abs(tau_free).max(axis=0) / limit).max() > 1.05
    # collocation (unchecked) overshoots between grid points: why the check is needed
    col = retime_ppoly_torque(pp, r, torque=limit, discretization="collocation", check=False)
    assert col.torque_ratio > 1 + LIMIT_TOLERANCE
