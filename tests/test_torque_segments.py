"""Torque limits per segment for the jerk-limited family: every ruckig segment slowed down on
its own (planner.timing.torque_segments), checked against ``pinocchio.rnea`` called directly on
a dense sampling of the returned trajectory (not through the planner's torque code)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner import Robot
from planner._io import REPO_ROOT
from planner.case import case_from_spec, load_waypoints
from planner.case.torque import slow_down_onto
from planner.constraints.torque import TorqueLimit
from planner.errors import InputError
from planner.timing.knot_states import plan_jerk_limited
from planner.timing.torque_segments import slow_segments
from planner.trajectory.jerk_limited import JerkLimitedTrajectory

LIMITS = np.array([75.0, 55.0, 75.0, 14.0, 14.0, 14.0])


def rnea_peak_ratio(robot: Robot, traj, limit: np.ndarray, dt: float = 2e-4) -> float:
    """Largest ``|tau_j| / limit_j`` over ``traj`` sampled every ``dt``, by pinocchio.rnea."""
    model, data = robot.model, robot.model.createData()
    t = np.linspace(0.0, traj.duration, int(np.ceil(traj.duration / dt)) + 1)
    q, qd, qdd = traj.evaluate(t, 0), traj.evaluate(t, 1), traj.evaluate(t, 2)
    worst = 0.0
    for i in range(t.size):
        tau = pin.rnea(model, data, q[i], qd[i], qdd[i])
        worst = max(worst, float(np.max(np.abs(tau) / limit)))
    return worst


@pytest.fixture(scope="module")
def ur5_kinematic():
    robot = Robot.load("ur5")
    case = case_from_spec(robot, load_waypoints(REPO_ROOT / "robots" / "tasks" / "ur5_6.toml"))
    return robot, case, plan_jerk_limited(case.waypoints, case.limits)


def test_per_segment_slow_down_keeps_torque_and_beats_the_uniform_one(ur5_kinematic):
    robot, case, plan = ur5_kinematic
    kin = plan.trajectory
    limit = TorqueLimit(robot, LIMITS)
    assert rnea_peak_ratio(robot, kin, LIMITS, 1e-3) > 1.05  # the kinematic plan breaks it
    uniform, sp = slow_down_onto(limit, kin)
    seg = slow_segments(limit, kin)
    # no sample above the limit (independent RNEA, 0.2 ms)
    assert rnea_peak_ratio(robot, seg.trajectory, LIMITS) <= 1.0 + 1e-6
    # shorter than the uniform slow-down of the same kinematic plan
    assert seg.total_s < uniform.duration - 0.1
    assert np.any(seg.factors == 1.0) and np.all(seg.factors >= 1.0)
    # still within the kinematic limits and through the same waypoints
    pk = seg.trajectory.peaks()
    assert np.all(pk.qd <= case.limits.velocity * (1 + 1e-9))
    assert np.all(pk.qdd <= case.limits.acceleration * (1 + 1e-9))
    assert np.all(pk.qddd <= case.limits.jerk * (1 + 1e-9))
    np.testing.assert_allclose(seg.trajectory.evaluate(seg.trajectory.knots, 0),
                               case.waypoints, atol=1e-9)  # fmt: skip
    # continuous velocity and acceleration at the knots
    kn = seg.trajectory.knots[1:-1]
    for order in (1, 2):
        left = seg.trajectory.evaluate(kn - 1e-9, order)
        right = seg.trajectory.evaluate(kn + 1e-9, order)
        np.testing.assert_allclose(left, right, atol=1e-5)


def test_segment_scale_one_is_the_plain_trajectory_and_bad_factors_are_refused(ur5_kinematic):
    _, case, plan = ur5_kinematic
    kin = plan.trajectory
    vmax, amax, jmax = kin.limits
    same = JerkLimitedTrajectory(case.waypoints, kin.knot_velocities, kin.knot_accelerations,
                                 vmax, amax, jmax, segment_scale=np.ones(5))  # fmt: skip
    np.testing.assert_array_equal(same.segment_durations, kin.segment_durations)
    with pytest.raises(InputError, match="segment_scale"):
        JerkLimitedTrajectory(case.waypoints, None, None, vmax, amax, jmax,
                              segment_scale=[1.0, 0.5, 1.0, 1.0, 1.0])  # fmt: skip
    # a slowed segment with the neighbours' knot states unchanged is refused (a brake needed)
    with pytest.raises(InputError, match="knot state"):
        JerkLimitedTrajectory(case.waypoints, kin.knot_velocities, kin.knot_accelerations,
                              vmax, amax, jmax, segment_scale=[1, 1, 3, 1, 1])  # fmt: skip


def test_polynomial_torque_search_resamples_where_the_dense_check_finds_a_missed_peak(
    ur5_kinematic,
):
    """ur5_6 at [60, 60, 60, 10, 10, 10] N m: the 8-sample search's timing passes near a pose
    where gravity leaves joint 2 about 1 N m of room and needs a 2.3 x slow-down after the dense
    check; the re-run with denser samples plans about half that time."""
    import warnings

    from planner.timing import DurationProblem, reference_optimum
    from planner.timing.problem import poly_trajectory

    robot, case, _ = ur5_kinematic
    limits = np.array([60.0, 60.0, 60.0, 10.0, 10.0, 10.0])
    case = case_from_spec(robot, load_waypoints(REPO_ROOT / "robots" / "tasks" / "ur5_6.toml"))
    case.torque_limits, case.torque_source = limits, "test"
    kin = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")
    kref = reference_optimum(kin)
    from planner.case.torque import torque_setup

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The balance properties of Sobol")
        ctx, problem, ref = torque_setup(case, kin, kref, "scaled")
    d, _ = ctx.finish(problem, ref.durations, "reference")
    assert ctx.limit.samples_per_piece > 8 and any("samples per piece" in n for n in ctx.notes)
    assert d.sum() < 8.0  # the 8-sample timing slowed onto the limits takes 15.01 s
    assert rnea_peak_ratio(robot, poly_trajectory(case.waypoints, d), limits) <= 1.0 + 1e-6


def _plan_cli(tmp_path, task, *args):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--waypoints", str(task), "--fes", "1500",
         "--runs", "0", "--no-animation", "--no-closed-loop", *args],
        capture_output=True, text=True, cwd=tmp_path, timeout=900,
    )  # fmt: skip


def test_polynomial_torque_failure_is_an_infeasible_row_not_an_abort_of_the_jerk_limited_plan(
    tmp_path,
):
    """ur5_6 at [50, 50, 50, 7, 7, 7] N m: no polynomial timing keeps the limits (gravity along
    its path), the jerk-limited family can. Asked for the jerk-limited family, the plan is
    written (exit 0), the polynomial row is marked infeasible, the jerk-limited plan keeps the
    limits and the torque stages show progress; asked for the polynomial family it is an
    error (exit 2, one line)."""
    import json

    src = (REPO_ROOT / "robots" / "tasks" / "ur5_6.toml").read_text()
    task = tmp_path / "ur5_6_t50.toml"
    task.write_text(src.replace("[limits]\n", "[limits]\ntorque_nm = [50, 50, 50, 7, 7, 7]\n"))
    res = _plan_cli(tmp_path, task, "--family", "jerk-limited", "--out", str(tmp_path / "jl"))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "torque stages" in res.stderr  # the progress of the torque stages
    rd = json.loads((tmp_path / "jl" / "report.json").read_text())
    tq = rd["torque"]
    assert tq["polynomial_feasible"] is False
    rows = {c["method"]: c for c in rd["comparison"]}
    assert rows["poly"]["feasible"] is False and "torque" in rows["poly"]["note"]
    assert tq["check"]["max_ratio"] > 1.0  # the polynomial row really breaks the limits
    assert tq["jerk_limited"]["check"]["max_ratio"] <= 1.0
    assert rows["jerk_limited"]["total_s"] == pytest.approx(tq["jerk_limited"]["total_s"])
    assert "infeasible" in (tmp_path / "jl" / "report.md").read_text()

    bad = _plan_cli(tmp_path, task, "--family", "353", "--out", str(tmp_path / "p"), "--quiet")
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "torque limits" in lines[0] and "Traceback" not in bad.stderr


def test_toppra_knot_states_beat_the_per_segment_and_uniform_slow_downs(ur5_kinematic):
    """ur5_6 at [60, 60, 60, 10, 10, 10] N m: the torque stage the CLI uses
    (TorqueContext.slow_segments) takes the knot states of TOPP-RA's torque-limited
    parametrisation of the same path; its plan is shorter than both the per-segment slow-down
    of the kinematic knot states and the uniform one, keeps the limits under pinocchio.rnea
    (0.2 ms), and stays within the kinematic limits through the same waypoints."""
    from planner.case.torque import TorqueContext

    robot, case, plan = ur5_kinematic
    kin = plan.trajectory
    lim = np.array([60.0, 60.0, 60.0, 10.0, 10.0, 10.0])
    limit = TorqueLimit(robot, lim)
    ctx = TorqueContext(case=case, limit=limit, fine=limit, binds=True,
                        kinematic_total_s=kin.duration, kinematic_check=None)  # fmt: skip
    traj, sp = ctx.slow_segments(kin)
    assert sp.method == "per segment, TOPP-RA knot states"
    uniform, _ = slow_down_onto(limit, kin)
    per_segment = slow_segments(limit, kin)
    assert traj.duration < per_segment.total_s - 0.03
    assert per_segment.total_s < uniform.duration - 0.5  # the three differ
    assert rnea_peak_ratio(robot, traj, lim) <= 1.0 + 1e-6
    pk = traj.peaks()
    assert np.all(pk.qd <= case.limits.velocity * (1 + 1e-9))
    assert np.all(pk.qdd <= case.limits.acceleration * (1 + 1e-9))
    assert np.all(pk.qddd <= case.limits.jerk * (1 + 1e-9))
    np.testing.assert_allclose(traj.evaluate(traj.knots, 0), case.waypoints, atol=1e-9)
