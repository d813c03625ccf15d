"""The TCP speed limit (planner/constraints/tcp_speed.py, planner/case/hooks/tcp_speed.py).

The oracle is a second implementation: per sample the frame Jacobian
(``pinocchio.computeFrameJacobian``, ``LOCAL_WORLD_ALIGNED``) times the joint velocities, and
the speed's time derivative from the Jacobian's time variation
(``computeJointJacobiansTimeVariation`` / ``getFrameJacobianTimeVariation``) and the joint
accelerations; dense samples (0.5 ms), the maximum refined by a cubic Hermite fit of the speed
on the intervals beside the largest sample. The planner's constraint uses forward kinematics
with ``getFrameVelocity`` / ``getFrameClassicalAcceleration`` and a Hermite fit of the velocity
vector: different code paths.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import tomllib

from planner import Robot
from planner._io import REPO_ROOT, robots_dir
from planner.case.hooks import case_hooks
from planner.case.hooks.tcp_speed import TcpSpeedSpec
from planner.case.plan import case_from_spec, plan_case
from planner.case.waypoints import parse_waypoints
from planner.constraints.tcp_speed import TcpSpeedLimit
from planner.errors import FileFormatError, InputError
from planner.report.json import report_dict
from planner.report.markdown import report_md
from planner.trajectory.batch import PolyBatch

LIMIT = 0.5
#: robots/tasks/ur5_4.toml (4 joint waypoints, v/a/j limits), with the TCP speed limit
UR5_DOC = tomllib.loads((robots_dir() / "tasks" / "ur5_4.toml").read_text(encoding="utf-8"))
UR5_DOC["limits"]["tcp_speed_m_s"] = LIMIT


def oracle_peak(robot, frame: str, traj, dt: float = 5e-4) -> tuple[float, float]:
    """``(peak m/s, time s)`` of the frame origin's speed along ``traj`` (module docstring)."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    T = float(traj.duration)
    t = np.union1d(np.linspace(0.0, T, int(np.ceil(T / dt)) + 1), np.asarray(traj.knots))
    q, qd, qdd = (traj.evaluate(t, k) for k in (0, 1, 2))
    s = np.empty(t.size)
    ds = np.empty(t.size)
    for i in range(t.size):
        J = pin.computeFrameJacobian(model, data, q[i], fid, lwa)[:3]
        pin.computeJointJacobiansTimeVariation(model, data, q[i], qd[i])
        Jd = pin.getFrameJacobianTimeVariation(model, data, fid, lwa)[:3]
        v = J @ qd[i]
        a = J @ qdd[i] + Jd @ qd[i]
        s[i] = np.linalg.norm(v)
        ds[i] = float(v @ a) / s[i] if s[i] > 0 else 0.0
    i = int(np.argmax(s))
    best, t_best = float(s[i]), float(t[i])
    u = np.linspace(0.0, 1.0, 2001)
    for a_, b_ in ((i - 1, i), (i, i + 1)):
        if a_ < 0 or b_ >= t.size:
            continue
        h = t[b_] - t[a_]
        c = ((2 * u**3 - 3 * u**2 + 1) * s[a_] + (u**3 - 2 * u**2 + u) * h * ds[a_]
             + (3 * u**2 - 2 * u**3) * s[b_] + (u**3 - u**2) * h * ds[b_])  # fmt: skip
        j = int(np.argmax(c))
        if c[j] > best:
            best, t_best = float(c[j]), float(t[a_] + u[j] * h)
    return best, t_best


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def case(ur5):
    return case_from_spec(ur5, parse_waypoints(UR5_DOC))


@pytest.fixture(scope="module")
def plans(case):
    out = {}
    for method in ("353", "jerk-limited"):
        out[method] = plan_case(case, method=method, runs=0, n_jobs=1, toppra=False,
                                max_fes=600, dynamics=False)  # fmt: skip
    return out


def test_the_task_file_entry(ur5, case):
    assert case.constraint_specs == {"tcp_speed": TcpSpeedSpec(LIMIT, None)}
    assert [h.key for h in case_hooks(case)] == ["tcp_speed"]
    lim = dict(UR5_DOC["limits"])
    for bad, match in (
        ({"tcp_speed_m_s": -1.0}, "tcp_speed_m_s: expected a finite number > 0"),
        ({"tcp_speed_m_s": True}, "tcp_speed_m_s: expected a finite number > 0"),
        ({"tcp_frame": "tool0"}, "tcp_frame: given without tcp_speed_m_s"),
    ):
        doc = {**UR5_DOC, "limits": {**{k: v for k, v in lim.items() if k != "tcp_speed_m_s"},
                                     **bad}}  # fmt: skip
        with pytest.raises(FileFormatError, match=match):
            parse_waypoints(doc)
    doc = {**UR5_DOC, "limits": {**lim, "tcp_frame": "wrist_9"}}
    with pytest.raises(InputError, match="TCP frame 'wrist_9' is not a frame of robot"):
        case_from_spec(ur5, parse_waypoints(doc))
    doc = {**UR5_DOC, "limits": {**lim, "tcp_frame": "wrist_3_link"}}
    c = case_from_spec(ur5, parse_waypoints(doc))
    assert case_hooks(c)[0].constraints()[0].frame == "wrist_3_link"


def test_constraint_against_the_jacobian_oracle_and_its_closed_form_scale(ur5, case):
    D = np.array([[0.6, 0.8, 0.7], [1.0, 1.2, 0.9]])
    lim = TcpSpeedLimit(ur5, LIMIT)
    batch = PolyBatch(case.waypoints, D)
    peaks = lim.peak(batch)
    for i in range(2):
        traj = case_hooks(case)[0].case  # noqa: F841 - the case the hook is bound to
        from planner.timing.problem import poly_trajectory

        ref, _ = oracle_peak(ur5, "tool0", poly_trajectory(case.waypoints, D[i]))
        # 12 samples per piece + Hermite x4 against a 0.5 ms oracle: within 0.5 %
        assert peaks[i] == pytest.approx(ref, rel=5e-3)
        assert peaks[i] <= ref * (1 + 1e-9)  # samples of the true speed never exceed its max
        dense = lim.check(poly_trajectory(case.waypoints, D[i]))
        assert dense.peak == pytest.approx(ref, rel=1e-6)
    # t -> k t divides every speed by k: min_scale is exact
    k = lim.min_scale(batch)
    scaled = PolyBatch(case.waypoints, D * k[:, None])
    np.testing.assert_allclose(lim.peak(scaled), LIMIT, rtol=1e-9)


@pytest.mark.parametrize("method", ["353", "jerk-limited"])
def test_both_families_keep_the_limit_on_the_oracle(ur5, plans, method):
    res = plans[method]
    assert res.family == method
    peak, _ = oracle_peak(ur5, "tool0", res.trajectory)
    assert peak <= LIMIT * (1 + 1e-6)
    rep = res.constraint_reports["tcp_speed"]
    assert rep.plan.peak == pytest.approx(peak, rel=1e-6)
    # it slows down where the tool is fast: shorter than the family's own plan without the
    # limit slowed down uniformly onto it
    if method == "353":
        assert rep.unconstrained.peak > 1.5 * LIMIT
        assert rep.unconstrained_total_s < res.plan_total_s < 0.75 * rep.uniform_total_s
    else:
        searched, uniform, stretched = rep.stretch
        assert stretched == pytest.approx(res.plan_total_s, rel=1e-12)
        assert uniform > 2.0 * searched  # the searched plan's tool peaks above 1 m/s
        assert searched < stretched < 0.95 * uniform


def test_report_json_markdown_and_legend(plans, tmp_path):
    from planner.report.write import write_outputs

    res = plans["353"]
    rd = report_dict(res)
    e = rd["constraints"]["tcp_speed"]
    assert e["limit_m_s"] == LIMIT and e["frame"] == "tool0"
    assert e["plan"]["peak_m_s"] <= LIMIT * (1 + 1e-9)
    assert e["uniform_slow_down_total_s"] > res.plan_total_s
    md = report_md(res, rd, "test")
    assert "## TCP speed" in md and "slowed down uniformly onto the limit it would take" in md
    out = tmp_path / "out"
    write_outputs(res, out, command="test")
    html = (out / "animation.html").read_text(encoding="utf-8")
    assert 'id="planner-legend"' in html and "TCP speed (tool0) &lt;= 0.5 m/s" in html
    assert json.loads((out / "report.json").read_text())["constraints"]["tcp_speed"]


def test_pareto_front_keeps_the_limit(ur5, case):
    from planner.case.pareto import plan_pareto

    pp = plan_pareto(case, objectives=("time", "jerk"), family="353", max_fes=400, pop_size=20,
                     seed=0, weighted_sum=())  # fmt: skip
    assert any("TCP speed" in n for n in pp.notes)
    peak, _ = oracle_peak(ur5, "tool0", pp.knee.trajectory)
    assert peak <= LIMIT * (1 + 1e-3)  # the front's samples (12 per piece + Hermite)


def test_batch_plans_with_the_limit(tmp_path):
    from planner.case.batch import BatchSettings, run_batch
    from planner.case.tasks import task_refs


    task = tmp_path / "ur5_tcp.toml"
    task.write_text((REPO_ROOT / "robots/tasks/ur5_4.toml").read_text() + "tcp_speed_m_s = 0.5\n")
    out = tmp_path / "batch"
    res = run_batch(task_refs([str(task)]), out, BatchSettings(max_fes=600, toppra=False,
                                                               animation=False))  # fmt: skip
    row = res.rows[0]
    assert row.status == "planned" and row.feasible
    rd = json.loads((out / row.task / "report.json").read_text())
    assert rd["constraints"]["tcp_speed"]["plan"]["peak_m_s"] <= 0.5 * (1 + 1e-9)


def test_benchmark_script_prints_its_table():
    r = subprocess.run(
        [sys.executable, str(REPO_ROOT / "scripts" / "bench_tcp_speed.py"), "--tasks", "ur5_4",
         "--limit", "0.5", "--fes", "300"],
        capture_output=True, text=True, timeout=900, cwd=REPO_ROOT,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "uniform" in r.stdout and "ur5_4" in r.stdout


def test_a_default_box_too_small_for_the_limit_is_widened(ur5):
    from planner.timing.problem import poly_trajectory

    base = (REPO_ROOT / "robots/tasks/ur5_6.toml").read_text()
    text = base + "tcp_speed_m_s = 0.5\n"  # the file ends in its [limits] table
    plain = case_from_spec(ur5, parse_waypoints(tomllib.loads(base)))
    c = case_from_spec(ur5, parse_waypoints(tomllib.loads(text)))
    up0, up = plain.bounds[:, 1], c.bounds[:, 1]
    assert oracle_peak(ur5, "tool0", poly_trajectory(c.waypoints, up0))[0] > LIMIT  # too small
    assert np.all(up > up0)
    assert oracle_peak(ur5, "tool0", poly_trajectory(c.waypoints, up))[0] < LIMIT
    assert any("was widened" in n for n in c.notes)
    # a box the file sets is the user's: kept
    given = text.replace("[limits]", "[search]\nupper_s = 4.0\n\n[limits]")
    c2 = case_from_spec(ur5, parse_waypoints(tomllib.loads(given)))
    np.testing.assert_array_equal(c2.bounds[:, 1], 4.0)
