"""Cartesian moves (issue 23): independent checks of planned ``[[moves]]`` programs.

Every check recomputes what it asserts from the task file's numbers and its own Pinocchio
model (built here from the URDF, not the planner's Robot): the programmed lines and arcs from
the targets, the tool position by ``framesForwardKinematics``, joint derivatives by finite
differences of the plan's positions, the tool speed by the frame Jacobian.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import tomllib

from planner import Robot
from planner.cartesian.moves import load_moves, parse_moves
from planner.cartesian.plan import plan_moves
from planner.errors import FileFormatError, IKError

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "robots" / "tasks" / "irb2600_moves.toml"
URDF = ROOT / "robots" / "irb2600" / "irb2600.urdf"


def _rpy(r, p, y):
    """R = Rz(y) Ry(p) Rx(r) (radians), written out independently of the planner."""
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@pytest.fixture(scope="module")
def planned():
    task = load_moves(TASK)
    robot = Robot.load("irb2600")
    plan = plan_moves(task, robot)
    dt = 5e-4
    t = np.arange(0.0, plan.duration, dt)
    q = plan.evaluate(t)[0]
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    fid = model.getFrameId("tool0")
    P = np.empty((t.size, 3))
    for k in range(t.size):
        pin.framesForwardKinematics(model, data, q[k])
        P[k] = data.oMf[fid].translation
    return {"plan": plan, "t": t, "q": q, "P": P, "dt": dt, "model": model, "fid": fid}


def _program():
    """(kind, start, end, via, zone_in, zone_out, tcp) per move, from the TOML numbers."""
    doc = tomllib.loads(TASK.read_text())
    p = np.array(doc["start"]["xyz_m"], dtype=float)
    out = []
    zone_in = 0.0
    for mv in doc["moves"]:
        end = np.array(mv["to_xyz_m"], dtype=float)
        via = np.array(mv["via_xyz_m"], dtype=float) if "via_xyz_m" in mv else None
        zone = float(mv.get("zone_m", 0.0))
        tcp = mv.get("tcp_speed_m_s", doc["limits"]["tcp_speed_m_s"])
        out.append((mv["kind"], p, end, via, zone_in, zone, tcp))
        zone_in = zone if mv["kind"] != "joint" else 0.0
        p = end
    return out


def _line_samples(P, a, b, z_in, z_out, margin=1e-3, gate=0.03):
    d = b - a
    L = float(np.linalg.norm(d))
    u = d / L
    lam = (P - a) @ u
    perp = np.linalg.norm(P - a - lam[:, None] * u, axis=1)
    sel = (lam > z_in + margin) & (lam < L - z_out - margin) & (perp < gate)
    return sel, perp


def test_tool_stays_on_the_programmed_lines_outside_zones(planned):
    P = planned["P"]
    n_checked = 0
    for kind, a, b, _via, z_in, z_out, _ in _program():
        if kind != "line":
            continue
        sel, perp = _line_samples(P, a, b, z_in, z_out)
        assert sel.sum() > 20, f"no samples along the line {a} -> {b}"
        assert perp[sel].max() < 1e-4, f"line {a} -> {b}: {perp[sel].max() * 1e3:.4f} mm"
        n_checked += sel.sum()
    assert n_checked > 1000


def test_tool_stays_on_the_programmed_arc_outside_zones(planned):
    P = planned["P"]
    for kind, a, b, via, z_in, z_out, _ in _program():
        if kind != "arc":
            continue
        # circumcircle of (a, via, b), independently: solve for the centre in the plane
        n = np.cross(via - a, b - a)
        n /= np.linalg.norm(n)
        A = np.array([via - a, b - a, n])
        rhs = np.array([0.5 * (via @ via - a @ a), 0.5 * (b @ b - a @ a), n @ a])
        c = np.linalg.solve(A, rhs)
        r = np.linalg.norm(a - c)
        e1 = (a - c) / r
        e2 = np.cross(n, e1)

        def ang(p, c=c, e1=e1, e2=e2):
            return math.atan2((p - c) @ e2, (p - c) @ e1) % (2 * math.pi)

        sweep = ang(b)
        sign = 1.0
        if not ang(via) < sweep:
            e2, sign = -e2, -1.0
            sweep = ang(b, e2=e2)
        d = P - c
        th = np.arctan2(d @ e2, d @ e1) % (2 * math.pi)
        zn = d @ n
        rad = np.linalg.norm(d - zn[:, None] * n, axis=1)
        dist = np.hypot(rad - r, zn)
        # outside the zones: arc length from both ends beyond the zone (+1 mm)
        sel = (th * r > z_in + 1e-3) & ((sweep - th) * r > z_out + 1e-3) & (dist < 0.03)
        assert sel.sum() > 20 and sign in (1.0, -1.0)
        assert dist[sel].max() < 1e-4, f"arc: {dist[sel].max() * 1e3:.4f} mm off the circle"


def test_zones_blend_near_the_corner(planned):
    """Inside a zone the tool leaves the corner by less than the zone radius."""
    P = planned["P"]
    prog = _program()
    for (k1, _a1, b1, *_r1), (k2, _a2, _b2, *_r2) in zip(prog[:-1], prog[1:], strict=True):
        zone = _r1[2]
        if zone <= 0 or k1 != "line" or k2 == "joint":
            continue
        near = np.linalg.norm(P - b1, axis=1) < zone
        assert near.any()
        assert np.linalg.norm(P[near] - b1, axis=1).min() < zone  # passes inside the zone sphere


def test_every_joint_limit_holds_dense(planned):
    plan, _t, q, dt = planned["plan"], planned["t"], planned["q"], planned["dt"]
    abb = tomllib.loads((ROOT / "robots" / "irb2600" / "abb.dh.toml").read_text())
    lo = np.radians([j["lower"] for j in abb["joints"]])
    hi = np.radians([j["upper"] for j in abb["joints"]])
    vmax = np.radians([j["velocity"] for j in abb["joints"]])
    amax = np.radians([j["acceleration"] for j in abb["joints"]])
    jmax = np.radians([j["jerk"] for j in abb["joints"]])
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    qd = np.diff(q, axis=0) / dt
    qdd = np.diff(q, 2, axis=0) / dt**2
    qddd = np.diff(q, 3, axis=0) / dt**3
    # difference quotients are averages of the derivative: bounded by its maximum
    assert np.all(np.abs(qd).max(axis=0) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(qdd).max(axis=0) <= amax * (1 + 1e-3))
    assert np.all(np.abs(qddd).max(axis=0) <= jmax * (1 + 1e-3))
    # the plan uses its limits: some joint reaches its jerk limit within 10 %
    assert (np.abs(qddd).max(axis=0) / jmax).max() > 0.9
    # rest at both ends
    qd0 = plan.evaluate(np.array([0.0, plan.duration]))[1]
    assert np.abs(qd0).max() < 1e-9


def test_tcp_speed_limit_holds(planned):
    model, fid, q, dt, P = (
        planned["model"],
        planned["fid"],
        planned["q"],
        planned["dt"],
        planned["P"],
    )
    data = model.createData()
    qd = np.gradient(q, dt, axis=0)
    v = np.empty(q.shape[0])
    for k in range(q.shape[0]):
        J = pin.computeFrameJacobian(model, data, q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        v[k] = np.linalg.norm(J[:3] @ qd[k])
    prog = _program()
    assert v.max() <= max(m[6] for m in prog) * (1 + 1e-3)
    for kind, a, b, _via, z_in, z_out, tcp in prog:
        if kind != "line":
            continue
        sel, _ = _line_samples(P, a, b, z_in, z_out)
        assert v[sel].max() <= tcp * (1 + 1e-3)
        assert v[sel].max() >= 0.9 * tcp  # and cruises near it on the longer lines
    # the bound is below the plan, which stays within 30 % of it on this program
    plan = planned["plan"]
    assert plan.toppra_duration < plan.duration < 1.3 * plan.toppra_duration


def _wrist_task(q5a_deg: float, q5b_deg: float) -> dict:
    robot = Robot.load("irb2600")
    qa = np.radians([10.0, 20.0, 10.0, 30.0, q5a_deg, 0.0])
    qb = np.radians([10.0, 20.0, 10.0, 30.0, q5b_deg, 0.0])
    Tb = robot.fk(qb)
    R = Tb[:3, :3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    pitch = math.asin(-R[2, 0])
    roll = math.atan2(R[2, 1], R[2, 2])
    assert np.allclose(_rpy(roll, pitch, yaw), R, atol=1e-9)
    return {
        "robot": "irb2600",
        "start": {"joints_deg": np.degrees(qa).tolist()},
        "limits": {"tcp_speed_m_s": 0.5},
        "moves": [
            {"kind": "line", "to_xyz_m": Tb[:3, 3].tolist(),
             "to_rpy_deg": np.degrees([roll, pitch, yaw]).tolist()},
        ],
    }  # fmt: skip


def test_a_line_through_the_wrist_singularity_is_refused():
    doc = _wrist_task(15.0, -15.0)
    task = parse_moves(doc)
    with pytest.raises(IKError, match=r"move 1 \(line\).*singularity"):
        plan_moves(task, Robot.load("irb2600"))


def test_a_line_that_stays_off_the_wrist_singularity_is_planned():
    task = parse_moves(_wrist_task(25.0, 40.0))
    plan = plan_moves(task, Robot.load("irb2600"))
    assert plan.duration > 0 and plan.segments[0].ik.min_wrist_deg > 20


def test_out_of_reach_is_refused_naming_the_move():
    doc = {
        "start": {"joints_deg": [0, 10, 20, 0, 60, 180]},
        "moves": [
            {"kind": "line", "to_xyz_m": [1.0, 0.0, 0.8]},
            {"kind": "line", "to_xyz_m": [2.5, 0.0, 0.8]},
        ],
    }
    with pytest.raises(IKError, match=r"move 2 \(line\).*reach"):
        plan_moves(parse_moves(doc), Robot.load("irb2600"))


@pytest.mark.parametrize(
    ("patch", "needle"),
    [
        ({"kind": "spline"}, "move 2 kind"),
        ({"zone_m": -0.01}, "move 2 (line) zone_m"),
        ({"kind": "arc"}, "move 2 (arc)"),  # no via point
        ({"to_xyz_m": [1.0, "x", 0.5]}, "move 2 (line) to_xyz_m"),
        ({"speed": 1.0}, "move 2 speed"),
    ],
)
def test_bad_moves_name_the_move_and_value(patch, needle):
    doc = {
        "start": {"joints_deg": [0, 10, 20, 0, 60, 180]},
        "moves": [{"kind": "line", "to_xyz_m": [1.0, 0.0, 0.8]},
                  {"kind": "line", "to_xyz_m": [1.1, 0.0, 0.8], **patch}],
    }  # fmt: skip
    with pytest.raises(FileFormatError) as exc:
        parse_moves(doc, "task.toml")
    assert needle in str(exc.value)


def test_cli_bad_move_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'robot = "irb2600"\n[start]\njoints_deg = [0, 10, 20, 0, 60, 180]\n'
        '[[moves]]\nkind = "line"\nto_xyz_m = [1.0, 0.0, 0.8]\n'
        '[[moves]]\nkind = "circle"\nto_xyz_m = [1.1, 0.0, 0.8]\n'
    )
    r = subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--waypoints", str(bad), "--out",
         str(tmp_path / "o"), "--quiet"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "move 2 kind" in lines[0] and "circle" in lines[0]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_dls_robot_line_stays_on_the_line():
    """A URDF robot (UR5) goes through the DLS IK path; independent FK checks the line."""
    robot = Robot.load("ur5")
    q0 = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
    T0 = robot.fk(q0)
    a = T0[:3, 3]
    b = a + np.array([0.0, 0.25, -0.1])
    doc = {
        "start": {"joints_rad": q0.tolist()},
        "limits": {"acceleration_deg_s2": 360.0, "jerk_deg_s3": 3600.0, "tcp_speed_m_s": 0.3},
        "moves": [{"kind": "line", "to_xyz_m": b.tolist()}],
    }
    plan = plan_moves(parse_moves(doc), robot)
    assert plan.solver == "DLS"
    t = np.linspace(0.0, plan.duration, 800)
    q = plan.evaluate(t)[0]
    model = robot.model
    data = model.createData()
    fid = model.getFrameId("tool0")
    P = np.empty((t.size, 3))
    for k in range(t.size):
        pin.framesForwardKinematics(model, data, q[k])
        P[k] = data.oMf[fid].translation
    sel, perp = _line_samples(P, a, b, 0.0, 0.0, margin=0.0)
    assert sel.sum() > 700 and perp.max() < 1e-4
    assert np.linalg.norm(P[-1] - b) < 1e-6


def test_cli_plans_the_example_and_exports(tmp_path):
    out = tmp_path / "moves"
    r = subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--waypoints", str(TASK), "--out", str(out),
         "--no-animation"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "TOPP-RA bound" in r.stdout
    for name in ("report.md", "report.json", "trajectory.csv", "figures/tcp_speed.png",
                 "figures/tcp_path.png"):  # fmt: skip
        assert (out / name).is_file(), name
    r2 = subprocess.run(
        [sys.executable, "-m", "planner", "export", "--trajectory", str(out / "trajectory.csv"),
         "--robot", "irb2600", "--format", "json"],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert r2.returncode == 0, r2.stderr
    assert "joint_6" in r2.stdout


def test_torque_limits_hold_and_bind():
    """With torque limits below the free motion's torques, the plan keeps them (RNEA of an
    independently built model on finite-difference derivatives) and TOPP-RA's bound grows."""
    doc = tomllib.loads(TASK.read_text())
    free = plan_moves(parse_moves(doc), Robot.load("irb2600"))
    doc["limits"]["torque_nm"] = [150.0, 600.0, 250.0, 61.0, 59.0, 25.0]
    plan = plan_moves(parse_moves(doc), Robot.load("irb2600"))
    assert plan.toppra_duration > free.toppra_duration + 0.02
    dt = 5e-4
    t = np.arange(dt, plan.duration - dt, dt)
    q = plan.evaluate(t)[0]
    qd = np.gradient(q, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(2, t.size - 2)])
    ratio = np.abs(tau).max(axis=0) / np.array(doc["limits"]["torque_nm"])
    assert ratio.max() <= 1.0 + 5e-3
    assert ratio.max() > 0.97  # binding


def test_dls_robot_through_the_wrist_singularity_is_refused():
    """UR5 (DLS IK): a line whose end needs the wrist flipped (q5 from +15 to -15 deg)."""
    robot = Robot.load("ur5")
    qa = np.radians([0.0, -90.0, 90.0, -90.0, 15.0, 0.0])
    qb = np.radians([0.0, -90.0, 90.0, -90.0, -15.0, 0.0])
    T = robot.fk(qb)
    R = T[:3, :3]
    rpy = [math.atan2(R[2, 1], R[2, 2]), math.asin(-R[2, 0]), math.atan2(R[1, 0], R[0, 0])]
    assert np.allclose(_rpy(*rpy), R, atol=1e-9)
    doc = {
        "start": {"joints_rad": qa.tolist()},
        "limits": {"acceleration_deg_s2": 360.0, "jerk_deg_s3": 3600.0},
        "moves": [
            {"kind": "line", "to_xyz_m": [0.3, 0.1, 0.5]},
            {"kind": "line", "to_xyz_m": T[:3, 3].tolist(), "to_rpy_deg": np.degrees(rpy).tolist()},
        ],
    }
    doc["moves"][0]["to_xyz_m"] = robot.fk(qa)[:3, 3] + np.array([0.0, 0.0, -0.05])
    doc["moves"][0]["to_xyz_m"] = doc["moves"][0]["to_xyz_m"].tolist()
    doc["moves"][1]["to_xyz_m"] = (T[:3, 3] + np.array([0.0, 0.0, -0.05])).tolist()
    with pytest.raises(IKError, match=r"move 2 \(line\).*singularity"):
        plan_moves(parse_moves(doc), robot)


def test_animation_draws_the_programmed_path(tmp_path):
    import base64
    import json
    import re

    import umsgpack

    from planner.cartesian.report import programmed_polyline, write_moves_outputs
    from planner.viz.animation import SCENE_ROOT

    task = parse_moves(
        {
            "start": {"joints_deg": [0.0, 10.0, 20.0, 0.0, 60.0, 180.0]},
            "limits": {"tcp_speed_m_s": 0.5},
            "moves": [
                {"kind": "line", "to_xyz_m": [1.2, 0.0, 0.7], "zone_m": 0.03},
                {"kind": "line", "to_xyz_m": [1.2, 0.3, 0.7]},
            ],
        }
    )
    plan = plan_moves(task, Robot.load("irb2600"))
    write_moves_outputs(plan, tmp_path / "out")
    html = (tmp_path / "out" / "animation.html").read_text()
    payload = re.search(r"var planner_commands = (\[.*?\]);\n", html, re.S)
    cmds = [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(payload.group(1))]
    line = next(c for c in cmds if c.get("path") == f"{SCENE_ROOT}/programmed_path")
    assert line["object"]["object"]["type"] == "Line"
    raw = line["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    pts = np.frombuffer(getattr(raw, "data", raw), dtype=np.float32).reshape(-1, 3)
    prog = programmed_polyline(plan)
    assert pts.shape == prog.shape and np.allclose(pts, prog, atol=1e-6)
    # the programmed corner is at the first target; the lines pass through it
    assert np.linalg.norm(pts - [1.2, 0.0, 0.7], axis=1).min() < 1e-6


def _random_program(seed: int) -> dict:
    """Five lines/arcs around (1.1, 0, 0.7) m, tool down, random zones and speeds (seeded)."""
    rng = np.random.default_rng(seed)
    p0 = np.array([1.1, 0.0, 0.7])
    moves, p = [], p0.copy()
    for k in range(5):
        q = p0 + rng.uniform([-0.25, -0.35, -0.2], [0.25, 0.35, 0.2])
        zone = float(rng.choice([0.0, 0.01, 0.05, 0.1]))
        if k and rng.random() < 0.3:
            via = (p + q) / 2 + rng.uniform(-0.08, 0.08, 3)
            via[2] = (p[2] + q[2]) / 2
            yaw = float(rng.uniform(-30, 30))
            moves.append({"kind": "arc", "via_xyz_m": via.tolist(), "to_xyz_m": q.tolist(),
                          "zone_m": zone, "to_rpy_deg": [180.0, 0.0, yaw]})  # fmt: skip
        else:
            moves.append({"kind": "line", "to_xyz_m": q.tolist(), "zone_m": zone,
                          "tcp_speed_m_s": float(rng.uniform(0.2, 1.5))})  # fmt: skip
        p = q
    return {"start": {"xyz_m": p0.tolist(), "rpy_deg": [180.0, 0.0, 0.0],
                      "seed_deg": [0, 10, 20, 0, 60, 180]}, "moves": moves}  # fmt: skip


@pytest.mark.parametrize("seed", [3, 4, 7])
def test_random_programs_converge_and_hold_the_limits(seed):
    """Sharp corners with 10 mm zones, arcs, fine points: the repair loop converges without
    the uniform slow-down, and the limits hold (finite differences, 0.5 ms)."""
    robot = Robot.load("irb2600")
    plan = plan_moves(parse_moves(_random_program(seed)), robot)
    assert all(sg.slowdown == 1.0 for sg in plan.segments)
    assert plan.duration < 2.0 * plan.toppra_duration
    dt = 5e-4
    q = plan.evaluate(np.arange(0.0, plan.duration, dt))[0]
    for order, lim, tol in ((1, robot.velocity_limits, 1e-6), (2, robot.acceleration_limits, 1e-3),
                            (3, robot.jerk_limits, 1e-3)):  # fmt: skip
        peak = np.abs(np.diff(q, order, axis=0)).max(axis=0) / dt**order
        assert np.all(peak <= lim * (1 + tol)), (order, peak / lim)


def test_waypoint_reader_points_a_moves_file_to_planner_plan():
    from planner.case.waypoints import load_waypoints

    with pytest.raises(FileFormatError, match=r"\[\[moves\]\].*planner plan --waypoints"):
        load_waypoints(TASK)
