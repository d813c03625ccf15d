"""Closed-loop simulation (planner.simulate) and ``planner simulate``, on real Pinocchio models."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from planner import Robot
from planner._io import REPO_ROOT
from planner.errors import FileFormatError, InputError
from planner.kinematics.dh import parse_dh
from planner.kinematics.urdfgen import dh_to_urdf
from planner.simulate import (
    SampledTrajectory,
    passive_motion,
    read_trajectory_samples,
    simulate,
)
from planner.simulate.report import REPORT_FILES, write_outputs
from planner.trajectory.poly353 import Trajectory353

TABLE8 = np.array(
    [
        [-0.1974, 2.6103, -1.4271, -0.0014, -0.1634, 1.2424],
        [0.2113, 2.7113, -1.4272, -0.0608, -0.1603, 1.8252],
        [1.7682, 3.6742, -1.4272, -0.0764, -0.1623, 0.5747],
        [2.6180, 3.8563, -1.4272, -0.0005, -0.1668, 1.5479],
    ]
)
W_UR5 = np.array(
    [
        [0.0, -1.2, 1.0, -1.0, -1.5, 0.0],
        [0.8, -0.6, 0.5, -1.4, -1.2, 0.6],
        [1.6, -0.3, -0.2, -1.8, -0.9, 1.2],
        [2.2, -0.1, -0.6, -2.0, -0.6, 1.6],
    ]
)


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def ur5_plan():
    return Trajectory353(W_UR5, [1.0, 1.5, 1.0])


def _csv(traj: Trajectory353, path, dt=0.01):
    t, q, qd, qdd, qddd = traj.sample(dt)
    header = ["t"] + [f"{k}{j + 1}" for k in ("q", "qd", "qdd", "qddd") for j in range(q.shape[1])]
    rows = np.column_stack([t, q, qd, qdd, qddd])
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, rows, delimiter=",", fmt="%.17g")
    return path


# ------------------------------------------------------------------ tracking
def test_perfect_model_tracks_a_353_plan_of_the_irb2600_to_1e6_rad():
    robot = Robot.load("irb2600-paper", payload_kg=12)
    plan = Trajectory353(TABLE8, [2.6945, 3.7020, 3.4843])
    res = simulate(robot, plan, hold=0.2)
    m = res.metrics
    assert m.max_error_all < 1e-6
    assert m.tool_max_error < 1e-6 * 2.0  # reach < 2 m
    assert m.settling_time == 0.0 and m.saturation_time == 0.0
    # the applied torque is the inverse dynamics of the reference (independent RNEA call)
    tau_ref = robot.inverse_dynamics(res.q_ref[:-1], res.qd_ref[:-1], res.qdd_ref[:-1])
    assert np.abs(res.tau[:-1] - tau_ref).max() < 1e-3 * np.abs(tau_ref).max()
    assert res.t[1] - res.t[0] == pytest.approx(1e-3)


def test_ur5_perfect_model_and_the_zoh_compensation(ur5, ur5_plan):
    on = simulate(ur5, ur5_plan, hold=0.1)
    off = simulate(ur5, ur5_plan, hold=0.1, zoh_compensation=False)
    assert on.metrics.max_error_all < 1e-6
    assert off.metrics.max_error_all > 5 * on.metrics.max_error_all
    euler = simulate(ur5, ur5_plan, hold=0.1, method="euler")
    assert euler.metrics.max_error_all > 10 * on.metrics.max_error_all


def test_model_error_gives_a_finite_reported_error(ur5, ur5_plan, tmp_path):
    res = simulate(ur5, ur5_plan, model_error=0.1, hold=1.0)
    m = res.metrics
    assert 1e-5 < m.max_error_all < 0.05
    assert np.isfinite(m.rms_error).all() and np.isfinite(m.tool_max_error)
    # without integral action the gravity mismatch leaves a steady error of about
    # e g / ((1 + e) wn^2) at the goal; check its size against that estimate
    g = ur5.gravity(W_UR5[-1])
    M = ur5.mass_matrix(W_UR5[-1])
    steady = np.linalg.solve(M, 0.1 * g) / (1.1 * 40.0**2)
    np.testing.assert_allclose(-res.metrics.final_error, steady, rtol=0.05, atol=2e-6)
    data = write_outputs(res, tmp_path / "sim")
    for rel in REPORT_FILES:
        assert (tmp_path / "sim" / rel).is_file()
    assert data["metrics"]["max_error_all_rad"] == pytest.approx(m.max_error_all)
    json.loads((tmp_path / "sim" / "report.json").read_text(encoding="utf-8"))


def test_noise_is_seeded(ur5, ur5_plan):
    a = simulate(ur5, ur5_plan, noise=1e-4, velocity_noise=1e-3, seed=3, hold=0.0)
    b = simulate(ur5, ur5_plan, noise=1e-4, velocity_noise=1e-3, seed=3, hold=0.0)
    c = simulate(ur5, ur5_plan, noise=1e-4, velocity_noise=1e-3, seed=4, hold=0.0)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert not np.array_equal(a.q, c.q)
    assert 1e-6 < a.metrics.rms_error_all < 1e-3


def test_saturation_clips_torques_and_is_timed(ur5, ur5_plan):
    limits = 0.3 * ur5.effort_limits
    res = simulate(ur5, ur5_plan, effort_limits=limits, hold=0.5)
    assert res.metrics.saturation_time > 0
    assert np.all(np.abs(res.tau) <= limits + 1e-12)
    assert res.metrics.max_error_all > 1e-3  # it falls behind while saturated
    assert res.saturated.any()


# ------------------------------------------------------------------ the integrator
@pytest.mark.parametrize("name, q2", [("ur5", -1.2), ("panda", 1.0)])
def test_passive_motion_conserves_total_mechanical_energy(name, q2):
    robot = Robot.load(name)
    q0 = np.zeros(robot.nq)
    q0[1] = q2
    t, Q, V = passive_motion(robot, q0, duration=2.0, dt=1e-3)
    assert t[-1] == pytest.approx(2.0)
    M = robot.mass_matrix(Q)
    kinetic = 0.5 * np.einsum("ki,kij,kj->k", V, M, V)
    data = robot.model.createData()
    potential = np.array([pin.computePotentialEnergy(robot.model, data, q) for q in Q])
    total = kinetic + potential
    scale = kinetic.max()
    assert scale > 10.0  # it really falls
    assert np.abs(total - total[0]).max() / scale < 1e-4
    # semi-implicit Euler drifts far more: why RK4 is the default
    _, Qe, Ve = passive_motion(robot, q0, duration=2.0, dt=1e-3, method="euler")
    Me = robot.mass_matrix(Qe)
    ke = 0.5 * np.einsum("ki,kij,kj->k", Ve, Me, Ve)
    pe = np.array([pin.computePotentialEnergy(robot.model, data, q) for q in Qe])
    assert np.abs(ke + pe - total[0]).max() / scale > 1e-3


# ------------------------------------------------------------------ references
def test_sampled_reference_from_csv_reproduces_the_353_plan(ur5_plan, tmp_path):
    path = _csv(ur5_plan, tmp_path / "trajectory.csv")
    t, q, qd, qdd = read_trajectory_samples(path, nq=6)
    ref = SampledTrajectory(t, q, qd, qdd)
    assert ref.duration == pytest.approx(ur5_plan.duration)
    tt = np.random.default_rng(0).uniform(0, ur5_plan.duration, 500)
    for order in (0, 1, 2):
        np.testing.assert_allclose(ref.evaluate(tt, order), ur5_plan.evaluate(tt, order), atol=1e-9)
    # a simulation from the samples equals one from the plan
    robot = Robot.load("ur5")
    a = simulate(robot, (t, q, qd, qdd), hold=0.0)
    b = simulate(robot, ur5_plan, hold=0.0)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_bad_simulation_input(ur5, ur5_plan, tmp_path):
    with pytest.raises(InputError, match="model_error"):
        simulate(ur5, ur5_plan, model_error=-1.0)
    with pytest.raises(InputError, match="noise"):
        simulate(ur5, ur5_plan, noise=-1e-3)
    with pytest.raises(InputError, match="dt"):
        simulate(ur5, ur5_plan, dt=0.0)
    with pytest.raises(InputError, match="method"):
        simulate(ur5, ur5_plan, method="verlet")
    with pytest.raises(InputError, match="robot has 7 joints"):
        simulate(Robot.load("panda"), ur5_plan)
    with pytest.raises(InputError, match="reference must"):
        simulate(ur5, "trajectory.csv")
    table = parse_dh(
        'name = "t"\nconvention = "modified"\nlength_unit = "m"\nangle_unit = "rad"\n'
        'base_link = "b"\ntool_frame = "tool0"\n'
        '[[joints]]\nname = "j1"\nalpha = 0.0\na = 0.0\nd = 0.1\ntheta_offset = 0.0\n'
        "lower = -1.0\nupper = 1.0\nvelocity = 1.0\n"
    )
    bare = Robot.from_urdf_string(dh_to_urdf(table))
    with pytest.raises(InputError, match=r"link_1"):
        simulate(bare, (np.array([0.0, 1.0]), np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1))))
    bad = tmp_path / "pos_only.csv"
    bad.write_text("t,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n", encoding="utf-8")
    with pytest.raises(FileFormatError, match="qd1"):
        read_trajectory_samples(bad, nq=6)


# ------------------------------------------------------------------ CLI
def _cli(*args, cwd=None):
    """``python -m planner simulate ...`` in a fresh process (the real entry point)."""
    return subprocess.run(
        [sys.executable, "-m", "planner", "simulate", *args],
        capture_output=True,
        text=True,
        cwd=cwd or REPO_ROOT,
        timeout=300,
    )


def _cli_inprocess(capsys, *args):
    """``planner simulate ...`` through planner.cli.main in this process: (code, stderr)."""
    from planner.cli import main

    try:
        code = main(["simulate", *args])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    return code, capsys.readouterr().err


def test_cli_simulate_writes_the_report(ur5_plan, tmp_path):
    csv_path = _csv(ur5_plan, tmp_path / "trajectory.csv")
    out = tmp_path / "sim"
    p = _cli(
        "--robot", "ur5", "--trajectory", str(csv_path), "--model-error", "0.1",
        "--noise", "1e-4", "--payload-kg", "1.5", "-o", str(out),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "max tracking error" in p.stdout
    for rel in REPORT_FILES:
        assert (out / rel).is_file()
    data = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert data["settings"]["model_error"] == 0.1
    assert data["settings"]["payload_kg"] == 1.5
    assert data["command"].startswith("planner simulate")
    assert 0 < data["metrics"]["max_error_all_rad"] < 0.05


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--model-error", "-2"], "--model-error"),
        (["--noise", "-1"], "--noise"),
        (["--payload-kg", "-3"], "--payload-kg"),
        (["--model-error", "abc"], "not a number"),
        (["--dt", "0"], "dt"),
        (["--robot", "nope"], "unknown robot 'nope'"),
    ],
)
def test_cli_bad_values_exit_2_with_one_line(ur5_plan, tmp_path, capsys, extra, words):
    csv_path = _csv(ur5_plan, tmp_path / "trajectory.csv")
    args = ["--robot", "ur5", "--trajectory", str(csv_path), "-o", str(tmp_path / "o"), *extra]
    code, err = _cli_inprocess(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], err
    assert not (tmp_path / "o").exists()


def test_cli_robot_without_inertias_and_bad_csv(tmp_path, capsys):
    table = parse_dh(
        'name = "t"\nconvention = "modified"\nlength_unit = "m"\nangle_unit = "rad"\n'
        'base_link = "b"\ntool_frame = "tool0"\n'
        '[[joints]]\nname = "j1"\nalpha = 0.0\na = 0.0\nd = 0.1\ntheta_offset = 0.0\n'
        "lower = -1.0\nupper = 1.0\nvelocity = 1.0\n"
    )
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(dh_to_urdf(table), encoding="utf-8")
    csv_path = tmp_path / "t.csv"
    csv_path.write_text("t,q1,qd1,qdd1\n0,0,0,0\n1,0.1,0,0\n", encoding="utf-8")
    out = str(tmp_path / "o")
    code, err = _cli_inprocess(
        capsys, "--robot", str(urdf), "--trajectory", str(csv_path), "-o", out
    )
    assert code == 2 and "link_1" in err and len(err.strip().splitlines()) == 1
    code, err = _cli_inprocess(capsys, "--robot", "ur5", "--trajectory", str(csv_path), "-o", out)
    assert code == 2 and "1 joint columns" in err
    missing = str(tmp_path / "missing.csv")
    code, err = _cli_inprocess(capsys, "--robot", "ur5", "--trajectory", missing, "-o", out)
    assert code == 2 and "not found" in err


def test_bench_script_runs():
    """scripts/bench_dynamics.py (a short run): every figure it prints is produced."""
    p = subprocess.run(
        [sys.executable, "scripts/bench_dynamics.py", "--seconds", "0.2", "--reps", "1"],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
    )
    assert p.returncode == 0, p.stderr
    for words in ("simulate(method='rk4')", "RNEA", "samples/s", "min_time_scale_for_torque"):
        assert words in p.stdout
