"""Torque limits in planning, energy of every plan, the closed-loop report section.

Real Pinocchio, ruckig and toppra throughout. Independent numbers: torques from the numpy
Newton-Euler oracle (tests/rnea_oracle.py) on dense samplings of the returned trajectories,
the scaling law checked on actually rescaled trajectories, TOPP-RA's time-optimal retiming of
the same path as a lower bound, trapezoid integrals written out here.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rnea_oracle import BatchRNEA

from planner import Robot
from planner.baseline import retime_ppoly_torque
from planner.case.dynamics import dynamics_report
from planner.case.plan import case_from_spec, plan_case
from planner.case.torque import (
    apply_torque_mode,
    slow_down_onto,
    torque_setup,
)
from planner.case.waypoints import parse_waypoints
from planner.constraints.torque import TorqueLimit
from planner.errors import FileFormatError, InfeasibleError, InputError
from planner.kinematics.dh import parse_dh
from planner.kinematics.dynamics import torque_rates
from planner.kinematics.urdfgen import dh_to_urdf
from planner.objectives import MechanicalEnergy, ThermalProxy
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import poly_trajectory
from planner.trajectory.batch import PolyBatch
from planner.trajectory.jerk_limited import JerkLimitedTrajectory

#: A UR5 motion whose shoulder torque binds at half the URDF effort (150, 150, 150, 28, 28,
#: 28 N m): the kinematic optimum needs about 1.03 x the limit on joint 2.
W_DEG = [
    [0, -90, 90, -90, -90, 0],
    [40, -40, 40, -90, -90, 0],
    [-20, -120, 120, -80, -90, 10],
    [30, -60, 60, -90, -90, 0],
]


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def oracle(ur5):
    return BatchRNEA(ur5.model)


def _doc(torque=None, **limits):
    lim = {"velocity_rad_s": 3.15, "acceleration_rad_s2": 8.0, "jerk_rad_s3": 80.0}
    lim.update(limits)
    if torque is not None:
        lim["torque_nm"] = torque
    return {"name": "ur5-torque", "robot": "ur5", "waypoints": {"joints_deg": W_DEG},
            "limits": lim}  # fmt: skip


def _half(ur5):
    return (0.5 * ur5.effort_limits).tolist()


def _dense_ratio(oracle, traj, limit, dt):
    """Max over joints and a dense sampling of |tau| / limit, torques by the numpy oracle."""
    t, q, qd, qdd, _ = traj.sample(dt)
    tau = oracle(q, qd, qdd)
    g = oracle.gravity(q)
    return float(np.max(np.maximum(np.abs(tau), np.abs(g)) / limit))


# ------------------------------------------------------------------------------------------
# the constraint
# ------------------------------------------------------------------------------------------
def test_torque_rates_are_the_time_derivative_along_the_motion(ur5, oracle):
    W = np.radians(W_DEG)
    traj = poly_trajectory(W, np.array([0.9, 1.3, 1.1]))
    t = np.linspace(0.05, 3.25, 23)
    q, qd, qdd, qddd = (traj.evaluate(t, o) for o in range(4))
    tau, g, dtau, dg = torque_rates(ur5, q, qd, qdd, qddd)
    h = 1e-5
    plus = oracle(*(traj.evaluate(t + h, o) for o in range(3)))
    minus = oracle(*(traj.evaluate(t - h, o) for o in range(3)))
    np.testing.assert_allclose(tau, oracle(q, qd, qdd), atol=1e-9)
    np.testing.assert_allclose(dtau, (plus - minus) / (2 * h), rtol=1e-4, atol=1e-3)
    gp, gm = oracle.gravity(traj.evaluate(t + h, 0)), oracle.gravity(traj.evaluate(t - h, 0))
    np.testing.assert_allclose(dg, (gp - gm) / (2 * h), rtol=1e-4, atol=1e-3)


def test_min_scale_closed_form_against_the_rescaled_trajectory(ur5, oracle):
    W = np.radians(W_DEG)
    lim = 0.5 * ur5.effort_limits
    D = np.array([[0.5, 0.7, 0.6], [0.9, 1.2, 1.0], [2.5, 3.0, 2.0]])
    for upsample in (1, 4):
        tl = TorqueLimit(ur5, lim, samples_per_piece=12, upsample=upsample)
        k = tl.min_scale(PolyBatch(W, D))
        assert np.all((k > 0) & np.isfinite(k))
        assert k[0] > 1.0 > k[2]  # too fast; slow enough to be sped up
        ratio = tl.ratio(PolyBatch(W, D * k[:, None])).max(axis=1)
        np.testing.assert_allclose(ratio, 1.0, atol=1e-6 if upsample > 1 else 1e-9)
        # slightly faster than k breaks the limit, slightly slower keeps it
        assert np.all(tl.ratio(PolyBatch(W, D * (0.999 * k)[:, None])).max(axis=1) > 1.0)
        assert np.all(tl.violation(PolyBatch(W, D * (1.001 * k)[:, None])) == 0.0)
    # on the same sample points, the rescaled trajectory's torques by the numpy oracle
    tl = TorqueLimit(ur5, lim, samples_per_piece=12, upsample=1)
    k = tl.min_scale(PolyBatch(W, D))
    for i in range(len(D)):
        tr = poly_trajectory(W, D[i] * k[i])
        tt = np.concatenate(
            [np.linspace(a, b, 12) for a, b in zip(tr.knots[:-1], tr.knots[1:], strict=True)]
        )
        q, qd, qdd = (tr.evaluate(tt, o) for o in range(3))
        r = np.maximum(np.abs(oracle(q, qd, qdd)), np.abs(oracle.gravity(q))) / lim
        assert r.max() == pytest.approx(1.0, abs=1e-9)


def test_gravity_beyond_the_limit_cannot_be_scaled_away(ur5):
    W = np.radians(W_DEG)
    lim = np.array([75.0, 20.0, 75.0, 14.0, 14.0, 14.0])  # joint 2 holds ~37-49 N m
    tl = TorqueLimit(ur5, lim)
    b = PolyBatch(W, np.array([[5.0, 5.0, 5.0]]))
    assert np.isinf(tl.min_scale(b)[0])
    assert tl.violation(b)[0] > 0 and tl.excess(b)[0, 1] > 0
    with pytest.raises(InfeasibleError, match=r"joint 2 .* waypoint \d"):
        tl.check_waypoints(W)


def test_hermite_refinement_never_lowers_and_gets_closer_to_a_dense_sampling(ur5, oracle):
    W = np.radians(W_DEG)
    D = np.array([[0.56, 1.58, 1.05], [0.9, 1.2, 1.0], [0.7, 0.8, 1.9]])
    lim = 0.5 * ur5.effort_limits
    plain = TorqueLimit(ur5, lim, samples_per_piece=8, upsample=1).ratio(PolyBatch(W, D))
    herm = TorqueLimit(ur5, lim, samples_per_piece=8, upsample=4).ratio(PolyBatch(W, D))
    assert np.all(herm >= plain - 1e-12)
    dense = np.array([
        [np.max(np.abs(oracle(*(poly_trajectory(W, d).sample(2e-4)[1:4]))) / lim, axis=0)]
        for d in D
    ])[:, 0]  # fmt: skip
    dense = np.maximum(dense, plain)  # gravity part, as the constraint counts it
    err_plain = np.abs(dense - plain).max()
    err_herm = np.abs(dense - herm).max()
    assert err_herm < 0.5 * err_plain


def test_bad_torque_limit_input(ur5):
    with pytest.raises(InputError, match="torque limits must be > 0"):
        TorqueLimit(ur5, [1, 2, 3, 4, 5, -6])
    with pytest.raises(InputError, match=r"\(6,\)"):
        TorqueLimit(ur5, [1, 2, 3])
    with pytest.raises(InputError, match="samples_per_piece"):
        TorqueLimit(ur5, 10.0, samples_per_piece=1)
    with pytest.raises(InputError, match="per-joint subset"):
        TorqueLimit(ur5, 10.0).subset([0])


# ------------------------------------------------------------------------------------------
# planning
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ur5_plan(ur5, tmp_path_factory):
    """plan_case on the torque-binding UR5 motion (small budgets) and its written report."""
    from planner.report.write import write_outputs

    case = case_from_spec(ur5, parse_waypoints(_doc(torque=_half(ur5))))
    res = plan_case(case, max_fes=600, runs=0, n_jobs=1)
    out = tmp_path_factory.mktemp("torque") / "out"
    rd = write_outputs(res, out, command="test", animation=False)
    return res, rd, out


def test_torque_limited_ur5_plan_passes_a_dense_check_and_toppra_bounds_it(ur5, oracle, ur5_plan):
    res, rd, _ = ur5_plan
    lim = 0.5 * ur5.effort_limits
    tq = res.torque
    assert tq is not None and tq.binds
    traj = res.poly_trajectory
    # the kinematic optimum breaks the limit, the plan keeps it on an independent sampling
    assert tq.kinematic_check.max_ratio > 1.01
    assert _dense_ratio(oracle, traj, lim, 2e-4) <= 1.0 + 1e-9
    assert traj.duration > tq.kinematic_total_s
    # and it is binding (not slowed down more than needed)
    assert _dense_ratio(oracle, traj, lim, 2e-4) > 0.999
    # TOPP-RA under the same velocity, acceleration and torque limits on the same path is the
    # time-optimal bound for that path
    top = retime_ppoly_torque(traj.to_ppoly(), ur5, lim, res.case.limits.velocity,
                              res.case.limits.acceleration)  # fmt: skip
    assert traj.duration >= top.duration * (1 - 1e-6)
    # the chosen plan (jerk-limited here: the case has acceleration and jerk limits) too
    assert res.plan_name == "jerk_limited"
    assert _dense_ratio(oracle, res.trajectory, lim, 2e-4) <= 1.0 + 1e-9
    # the kinematic limits still hold (exact peaks)
    pk = traj.peaks()
    assert np.all(pk.qd <= res.case.limits.velocity * (1 + 1e-9))
    assert np.all(pk.qdd <= res.case.limits.acceleration * (1 + 1e-9))


@pytest.mark.filterwarnings("ignore:The balance properties of Sobol")
def test_torque_stage_matches_the_reference_on_the_torque_problem(ur5, ur5_plan):
    """The plan is not worse than a direct reference solve of the torque problem."""
    res, _, _ = ur5_plan
    case = res.case
    tl = TorqueLimit(ur5, case.torque_limits, samples_per_piece=48)
    p = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled",
                        constraints=[tl])  # fmt: skip
    ref = reference_optimum(p, n_sobol=16, de_maxiter=10, local_iter=30)
    assert ref.feasible
    assert res.torque.total_s <= ref.total_s * (1 + 2e-3)


@pytest.mark.filterwarnings("ignore:The balance properties of Sobol")
def test_torque_setup_without_binding_keeps_the_kinematic_search(ur5):
    case = case_from_spec(ur5, parse_waypoints(_doc(torque=_half(ur5), velocity_rad_s=1.0)))
    kin = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")
    kref = reference_optimum(kin, n_sobol=32, de_maxiter=20, local_iter=40)
    ctx, problem, ref = torque_setup(case, kin, kref, "scaled")
    assert not ctx.binds and problem is kin and ref is kref
    d, by = ctx.finish(problem, kref.durations, "reference")
    np.testing.assert_array_equal(d, kref.durations)
    assert ctx.result().check.certified


def test_jerk_limited_slow_down_keeps_kinematic_limits_and_torque(ur5, oracle):
    W = np.radians(W_DEG)
    v, a, j = np.full(6, 3.15), np.full(6, 16.0), np.full(6, 300.0)
    jl = JerkLimitedTrajectory(W, None, None, v, a, j)
    lim = np.array([75.0, 60.0, 75.0, 14.0, 14.0, 14.0])
    assert _dense_ratio(oracle, jl, lim, 5e-4) > 1.05
    slowed, sp = slow_down_onto(TorqueLimit(ur5, lim), jl)
    assert sp.factor > 1.0 and slowed.duration == pytest.approx(sp.factor * jl.duration)
    assert _dense_ratio(oracle, slowed, lim, 2e-4) <= 1.0 + 1e-9
    pk0, pk = jl.peaks(), slowed.peaks()
    assert np.all(pk.qd <= pk0.qd + 1e-12) and np.all(pk.qdd <= pk0.qdd + 1e-12)
    assert np.all(pk.qddd <= pk0.qddd + 1e-12)
    # the same motion, slower: positions at scaled times agree
    t = np.linspace(0, jl.duration, 50)
    np.testing.assert_allclose(slowed.evaluate(sp.factor * t, 0), jl.evaluate(t, 0), atol=1e-12)
    np.testing.assert_allclose(slowed.evaluate(sp.factor * t, 1) * sp.factor,
                               jl.evaluate(t, 1), atol=1e-9)  # fmt: skip


# ------------------------------------------------------------------------------------------
# bad input and the task file
# ------------------------------------------------------------------------------------------
def test_torque_limit_below_gravity_at_a_waypoint_is_infeasible_and_says_why(ur5, oracle):
    lim = [75.0, 20.0, 75.0, 14.0, 14.0, 14.0]
    g = np.abs(oracle.gravity(np.radians(W_DEG)))
    worst = int(np.argmax(g[:, 1])) + 1
    with pytest.raises(InfeasibleError) as exc:
        case_from_spec(ur5, parse_waypoints(_doc(torque=lim)))
    msg = str(exc.value)
    assert "joint 2" in msg and f"waypoint {worst}" in msg and "gravity" in msg
    assert f"{g[worst - 1, 1]:.4g}"[:4] in msg
    assert exc.value.binding and "joint 2 torque" in exc.value.binding[0]


def test_cli_torque_below_gravity_exits_2_with_one_line(tmp_path):
    text = (
        'robot = "ur5"\n[waypoints]\njoints_deg = ' + json.dumps(W_DEG) + "\n[limits]\n"
        "velocity_rad_s = 3.15\nacceleration_rad_s2 = 8\njerk_rad_s3 = 80\n"
        "torque_nm = [75, 20, 75, 14, 14, 14]\n"
    )
    task = tmp_path / "t.toml"
    task.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", "--waypoints", str(task), "--out",
         str(out), "--runs", "0"],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[1],
    )  # fmt: skip
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "joint 2" in lines[0] and "waypoint" in lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "value, expect",
    [(100.0, [100.0] * 6), ([150, 150, 150, 28, 28, 28], [150, 150, 150, 28, 28, 28])],
)
def test_task_file_torque_nm(ur5, value, expect):
    spec = parse_waypoints(_doc(torque=value))
    case = case_from_spec(ur5, spec)
    np.testing.assert_array_equal(case.torque_limits, expect)
    assert "torque_nm" in case.torque_source


def test_task_file_torque_robot_uses_the_effort_limits(ur5):
    doc = _doc()
    doc["limits"]["torque"] = "robot"
    case = case_from_spec(ur5, parse_waypoints(doc))
    np.testing.assert_array_equal(case.torque_limits, ur5.effort_limits)
    # the command line can switch them off, or ask for the robot's
    apply_torque_mode(case, "off")
    assert case.torque_limits is None
    apply_torque_mode(case, "robot")
    np.testing.assert_array_equal(case.torque_limits, ur5.effort_limits)
    with pytest.raises(InputError, match="--torque-limits"):
        apply_torque_mode(case, "sometimes")


@pytest.mark.parametrize(
    "limits, words",
    [
        ({"torque_nm": -5.0}, "torque_nm: must be a finite number > 0"),
        ({"torque_nm": [1, 2, 0, 4, 5, 6]}, "every value must be > 0"),
        ({"torque_nm": True}, "expected a number or a list"),
        ({"torque_nm": [1, 2, "x"]}, "expected numbers"),
        ({"torque": "urdf"}, 'expected "robot"'),
        ({"torque": "robot", "torque_nm": 5.0}, "at most one of torque_nm, torque"),
    ],
)
def test_task_file_bad_torque_values(limits, words):
    doc = _doc()
    doc["limits"].update(limits)
    with pytest.raises(FileFormatError, match=words):
        parse_waypoints(doc)


def test_task_file_torque_of_the_wrong_length(ur5):
    with pytest.raises(FileFormatError, match=r"torque_nm has 3 values; the robot has 6"):
        case_from_spec(ur5, parse_waypoints(_doc(torque=[1.0, 2.0, 3.0])))


def _massless_robot():
    head = ('name = "t"\nconvention = "modified"\nlength_unit = "mm"\nangle_unit = "deg"\n'
            'base_link = "base_link"\ntool_frame = "tool0"\n')  # fmt: skip
    joint = ('\n[[joints]]\nname = "{}"\nalpha = 0.0\na = 0.0\nd = 100.0\ntheta_offset = 0.0\n'
             "lower = -90.0\nupper = 90.0\nvelocity = 80.0\n")  # fmt: skip
    return Robot.from_urdf_string(dh_to_urdf(parse_dh(head + joint.format("j1") +
                                                      joint.format("j2"))))  # fmt: skip


def test_torque_limits_need_inertias_and_efforts():
    r = _massless_robot()
    doc = {"waypoints": {"joints_deg": [[0, 0], [10, 20], [30, 10]]},
           "limits": {"velocity_deg_s": 50.0, "torque_nm": 5.0}}  # fmt: skip
    with pytest.raises(InputError, match=r"link_1.*link_2"):
        case_from_spec(r, parse_waypoints(doc))
    doc["limits"] = {"velocity_deg_s": 50.0, "torque": "robot"}
    with pytest.raises(InputError, match=r"link_1|effort"):
        case_from_spec(r, parse_waypoints(doc))


# ------------------------------------------------------------------------------------------
# the report
# ------------------------------------------------------------------------------------------
def test_report_torque_section_and_numbers(ur5_plan):
    res, rd, out = ur5_plan
    tq = rd["torque"]
    assert tq["binds"] and tq["check"]["certified"] and tq["check"]["max_ratio"] <= 1 + 1e-9
    assert tq["total_s"] == pytest.approx(rd["synchronized_coupled"]["total_s"], rel=1e-12)
    assert rd["limits"]["torque_Nm"] == pytest.approx([75, 75, 75, 14, 14, 14])
    keys = [c["method"] for c in rd["comparison"]]
    assert "toppra_torque" in keys
    by = {c["method"]: c for c in rd["comparison"]}
    assert by["toppra_torque"]["total_s"] <= by["poly"]["total_s"]
    assert tq["toppra_same_path"]["torque_ratio"] <= 1.01
    md = (out / "report.md").read_text(encoding="utf-8")
    for head in ("## Torque limits", "## Torques and energy", "## Closed-loop tracking"):
        assert head in md
    assert f"{tq['total_s']:.4f} s" in md
    for name in ("torques.png", "closed_loop.png"):
        png = (out / "figures" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_report_energy_figures_match_an_independent_integration(ur5, oracle, ur5_plan):
    res, rd, _ = ur5_plan
    dyn = rd["dynamics"]
    assert dyn["available"] and dyn["limit_kind"] == "torque limits"
    motions = {m["method"]: m for m in dyn["motions"]}
    assert set(motions) >= {"poly", "jerk_limited", "ruckig_stop", "toppra_same_path",
                            "toppra_torque"}  # fmt: skip
    for key, traj in (("poly", res.poly_trajectory), ("jerk_limited", res.jerk_limited.trajectory)):
        t, q, qd, qdd, _ = traj.sample(1e-3)
        tau = oracle(q, qd, qdd)
        dt = np.diff(t)[:, None]
        mech = float(np.sum(0.5 * (np.abs(tau * qd)[1:] + np.abs(tau * qd)[:-1]) * dt))
        therm = float(np.sum(0.5 * ((tau**2)[1:] + (tau**2)[:-1]) * dt))
        m = motions[key]
        assert m["mechanical_energy_J"] == pytest.approx(mech, rel=1e-9)
        assert m["thermal_proxy_N2m2s"] == pytest.approx(therm, rel=1e-9)
        assert m["duration_s"] == pytest.approx(traj.duration, rel=1e-12)
        assert m["max_torque_ratio"] == pytest.approx(
            np.max(np.abs(tau).max(axis=0) / (0.5 * ur5.effort_limits)), rel=1e-9
        )
    # the polynomial plan is at its torque limit; TOPP-RA's kinematic retiming has torque jumps
    assert motions["poly"]["max_torque_ratio"] == pytest.approx(1.0, abs=1e-3)
    assert motions["toppra_same_path"]["max_torque_rate_Nm_s"] > 10 * motions["poly"][
        "max_torque_rate_Nm_s"
    ]


def test_report_closed_loop_numbers_are_consistent(ur5_plan):
    res, rd, _ = ur5_plan
    cl = rd["dynamics"]["closed_loop"]
    assert cl is not None and cl["settings"]["saturate"]
    entries = {e["method"]: e for e in cl["entries"]}
    assert set(entries) == {"poly", "jerk_limited", "toppra_same_path", "toppra_torque"}
    by = {c["method"]: c for c in rd["comparison"]}
    for key, e in entries.items():
        assert e["duration_s"] == pytest.approx(by[key]["total_s"], rel=1e-9)
        assert 0 < e["rms_error_rad"] <= e["max_error_rad"]
        assert e["tool_max_error_m"] >= 0 and e["saturation_time_s"] >= 0
    # smoothness: the polynomial plan's applied torque changes far slower than TOPP-RA's and
    # it is tracked more closely
    assert entries["poly"]["peak_torque_rate_Nm_s"] < 0.2 * entries["toppra_same_path"][
        "peak_torque_rate_Nm_s"
    ]
    assert entries["poly"]["max_error_rad"] < entries["toppra_same_path"]["max_error_rad"]
    # the applied peak torque of the torque-limited plan is its limit (exact model, half effort)
    assert entries["poly"]["peak_torque_ratio"] == pytest.approx(0.5, abs=2e-3)


def test_a_robot_without_inertias_gets_a_report_that_says_so(tmp_path):
    from planner.report.write import write_outputs

    r = _massless_robot()
    doc = {"name": "massless", "waypoints": {"joints_deg": [[0, 0], [10, 20], [30, 10]]},
           "limits": {"velocity_deg_s": 50.0}}  # fmt: skip
    res = plan_case(case_from_spec(r, parse_waypoints(doc)), max_fes=300, runs=0, n_jobs=1,
                    toppra=False, jerk_limited=False)  # fmt: skip
    assert res.dynamics is not None and not res.dynamics.available
    rd = write_outputs(res, tmp_path / "out", command="test", animation=False)
    assert rd["dynamics"]["available"] is False and "no inertial data" in rd["dynamics"]["reason"]
    md = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "## Torques and energy" in md and "no inertial data" in md
    assert "## Closed-loop tracking" not in md
    assert not (tmp_path / "out" / "figures" / "torques.png").exists()
    # and turning the section off says so too
    off = dynamics_report(res, enabled=False)
    assert not off.available and off.reason == "turned off"


def test_the_paper_case_has_no_torque_limits_by_default():
    from planner.case import load_paper_case

    case = load_paper_case("paper")
    assert case.torque_limits is None
    apply_torque_mode(case, "robot")  # the ESTIMATED limits, and gravity holds everywhere
    assert case.torque_limits is not None and "ESTIMATED" in case.torque_source


# ------------------------------------------------------------------------------------------
# energy objectives
# ------------------------------------------------------------------------------------------
def test_energy_objectives_are_vectorised_and_match_a_dense_integration(ur5, oracle):
    W = np.radians(W_DEG)
    D = np.array([[1.8, 2.4, 2.0], [2.5, 3.0, 2.6], [0.3, 0.3, 0.3]])
    lim = 0.5 * ur5.effort_limits
    problem = DurationProblem(W, None, box=(0.1, 10.0), constraints=[TorqueLimit(ur5, lim)])
    mech = MechanicalEnergy(ur5, samples_per_piece=200)
    therm = ThermalProxy(ur5, samples_per_piece=200)
    vm = mech.values(problem, problem.batch(D))
    vt = therm.values(problem, problem.batch(D))
    assert vm.shape == vt.shape == (3,)
    for i in range(2):  # feasible rows: the plain integrals
        t, q, qd, qdd, _ = poly_trajectory(W, D[i]).sample(2e-4)
        tau = oracle(q, qd, qdd)
        e = np.abs(tau * qd).sum(axis=1)
        th = (tau**2).sum(axis=1)
        assert vm[i] == pytest.approx(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t)), rel=2e-4)
        assert vt[i] == pytest.approx(np.sum(0.5 * (th[1:] + th[:-1]) * np.diff(t)), rel=2e-4)
    # the too-fast row breaks the torque limit: worse than every feasible one
    assert vm[2] > 1e9 > vm[:2].max() and vt[2] > 1e9 > vt[:2].max()
    plain = MechanicalEnergy(ur5, samples_per_piece=200, penalty_base=None)
    assert plain.values(problem, problem.batch(D))[2] == pytest.approx(
        mech.energy(problem.batch(D))[2]
    )
    # a slower motion holds against gravity for longer: more heat, here less work
    assert vt[1] > vt[0]
    assert math.isfinite(vm[0])


def test_cli_closed_loop_with_model_error_and_a_urdf_beside_the_task(arm2_tasks, tmp_path):
    """``planner plan --torque-limits robot --closed-loop --model-error 0.1`` (as in
    docs/dynamics.md), run from another folder: the task's ``robot = "arm2.urdf"`` is found
    beside the task file, the torque limits are the URDF's efforts, the closed loop runs with
    the controller's model 10 % off."""
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", "--waypoints",
         str(arm2_tasks / "a3.toml"), "--torque-limits", "robot", "--closed-loop",
         "--model-error", "0.1", "--runs", "0", "--fes", "300", "--no-animation",
         "--out", str(out)],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    rd = json.loads((out / "report.json").read_text(encoding="utf-8"))
    cl = rd["dynamics"]["closed_loop"]
    assert cl["settings"]["model_error"] == pytest.approx(0.1)
    assert cl["settings"]["effort_limits_Nm"] == [50.0, 30.0]  # tests/data/arm2.urdf
    entries = {e["method"]: e for e in cl["entries"]}
    assert {"poly", "jerk_limited"} <= set(entries)
    for e in entries.values():
        assert 0 < e["rms_error_rad"] <= e["max_error_rad"] < 0.05


def test_cli_missing_urdf_is_one_line_exit_2(tmp_path):
    task = tmp_path / "t.toml"
    task.write_text('robot = "nowhere.urdf"\n[waypoints]\njoints_rad = [[0, 0], [0.5, 0.5]]\n'
                    "[limits]\nvelocity_rad_s = 1.0\n", encoding="utf-8")  # fmt: skip
    r = subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", "--waypoints", str(task), "--out",
         str(tmp_path / "o")],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "nowhere.urdf does not exist" in r.stderr
