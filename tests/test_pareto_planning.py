"""Pareto planning (planner.case.pareto, planner.objectives.jerk, planner pareto).

Every number is checked against an independent computation: the limits by dense sampling of
the trajectories (not the closed-form peaks the search uses), the torques and energies by the
numpy Newton-Euler oracle of tests/rnea_oracle.py on a 1 ms grid (not Pinocchio on the
search's piece samples), the integrated squared jerk by adaptive quadrature (scipy) and by
dense midpoint sums, the non-domination by brute force.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from rnea_oracle import BatchRNEA
from scipy.integrate import quad

from planner._io import REPO_ROOT
from planner.case.pareto import (
    OBJECTIVES,
    PhaseBatch,
    PlanningProblem,
    parse_objectives,
    parse_ref_point,
    plan_pareto,
)
from planner.case.plan import case_from_spec
from planner.case.results import Case
from planner.case.waypoints import load_waypoints
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.kinematics.robot import Robot
from planner.objectives.jerk import IntegratedSquaredJerk, PeakJerkRatio
from planner.report.pareto_report import PARETO_FILES, front_csv, write_pareto_outputs
from planner.timing import DurationProblem
from planner.timing.knot_states import KnotStateProblem
from planner.trajectory.batch import PolyBatch
from planner.trajectory.jerk_limited import TrajectoryBatch

TASK = REPO_ROOT / "robots" / "tasks" / "ur5_4.toml"
DENSE_DT = 1e-3
#: relative slack of the sampled checks (rounding only: the plans are feasible exactly)
TOL = 1e-9
#: the torques are limited at 16 samples per piece and re-checked on a 5 ms grid; the 1 ms
#: oracle may find them this much higher between those samples
TORQUE_TOL = 1e-4


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def case(ur5):
    return case_from_spec(ur5, load_waypoints(TASK))


@pytest.fixture(scope="module")
def tight_torques(case, ur5):
    """Torque limits that bind: 85 % of the peak torques of the fastest kinematically feasible
    timing with equal segments, but above the gravity torques along it."""
    p = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")
    t, q, qd, qdd, _ = p.trajectory(np.ones(3)).sample(2e-3)
    oracle = BatchRNEA(ur5.model)
    peak = np.abs(oracle(q, qd, qdd)).max(axis=0)
    grav = np.abs(oracle.gravity(q)).max(axis=0)
    return np.maximum(0.85 * peak, 1.2 * grav)


@pytest.fixture(scope="module")
def poly_plan(case, tight_torques):
    return plan_pareto(
        case, "time,energy", "353", max_fes=360, pop_size=12, weighted_sum=("tfho",),
        ws_weights=3, ws_pop=10, torque_limits=tight_torques, reference=False, seed=3,
    )  # fmt: skip


@pytest.fixture(scope="module")
def jl_plan(case):
    return plan_pareto(
        case, "time,thermal,jerk", "jerk-limited", max_fes=240, pop_size=12, weighted_sum=(),
        seed=1,
    )  # fmt: skip


def _dense(traj):
    t, q, qd, qdd, qddd = traj.sample(DENSE_DT)
    return np.asarray(t), q, qd, qdd, qddd


def _check_limits(case, traj):
    lim = case.limits
    _, q, qd, qdd, qddd = _dense(traj)
    assert np.all(q >= lim.lower - 1e-9) and np.all(q <= lim.upper + 1e-9)
    assert np.all(np.abs(qd).max(axis=0) <= lim.velocity * (1 + TOL))
    assert np.all(np.abs(qdd).max(axis=0) <= lim.acceleration * (1 + TOL))
    assert np.all(np.abs(qddd).max(axis=0) <= lim.jerk * (1 + TOL))
    # the waypoints are hit at the knots
    np.testing.assert_allclose(traj.evaluate(traj.knots, 0), case.waypoints, atol=1e-9)


def _brute_non_dominated(F):
    for i in range(F.shape[0]):
        for j in range(F.shape[0]):
            if i != j:
                assert not (np.all(F[j] <= F[i]) and np.any(F[j] < F[i])), (i, j)


def _trapezoid(t, y):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)[:, None]))


# ------------------------------------------------------------------------------------------
# Fronts: feasibility, non-domination, values, determinism
# ------------------------------------------------------------------------------------------
def test_polynomial_front_is_feasible_under_independent_checks(poly_plan, case, ur5,
                                                               tight_torques):  # fmt: skip
    pp = poly_plan
    assert pp.front.n_points >= 5
    oracle = BatchRNEA(ur5.model)
    worst = 0.0
    for x in pp.front.X:
        traj = PlanningProblem(case, "time,energy").trajectory(x)
        _check_limits(case, traj)
        t, q, qd, qdd, _ = _dense(traj)
        r = np.abs(oracle(q, qd, qdd)).max(axis=0) / tight_torques
        worst = max(worst, float(r.max()))
    assert worst <= 1.0 + TORQUE_TOL
    assert worst > 0.97  # the torque limits bind on the front
    assert np.all(pp.torque_ratio <= 1.0 + 1e-9)


def test_jerk_limited_front_is_feasible_under_independent_checks(jl_plan, case, ur5):
    pp = jl_plan
    assert pp.front.n_points >= 3 and pp.front.F.shape[1] == 3
    oracle = BatchRNEA(ur5.model)
    eff = ur5.effort_limits
    for x in pp.front.X:
        V = x[: x.size // 2].reshape(2, 6) * case.limits.velocity
        A = x[x.size // 2 :].reshape(2, 6) * case.limits.acceleration
        # no ruckig brake pre-profile: every knot state can be passed within the limits
        assert np.all(np.abs(V) + A**2 / (2 * case.limits.jerk) <= case.limits.velocity)
        traj = KnotStateProblem(case.waypoints, case.limits).trajectory(x)
        assert np.all(traj.brake_durations == 0.0)
        _check_limits(case, traj)
        t, q, qd, qdd, _ = _dense(traj)
        assert np.all(np.abs(oracle(q, qd, qdd)).max(axis=0) <= eff)


def test_fronts_are_non_dominated(poly_plan, jl_plan):
    for plan in (poly_plan, jl_plan):
        _brute_non_dominated(plan.front.F)
        for c in plan.comparisons:
            _brute_non_dominated(c.result.F)


def test_front_values_against_independent_dense_integrals(poly_plan, jl_plan, case, ur5):
    """time = the trajectory's duration; energy and thermal proxy from the 1 ms oracle within
    1 % (the search integrates 16 samples per piece: measured 0.1-0.7 %); jerk by dense
    midpoint sums."""
    oracle = BatchRNEA(ur5.model)
    for plan, cols in ((poly_plan, ("time", "energy")), (jl_plan, ("time", "thermal", "jerk"))):
        for x, f in zip(plan.front.X[::3], plan.front.F[::3], strict=True):
            traj = PlanningProblem(case, ",".join(cols), plan.family).trajectory(x)
            t, q, qd, qdd, _ = _dense(traj)
            tau = oracle(q, qd, qdd)
            want = {
                "time": float(traj.duration),
                "energy": _trapezoid(t, np.abs(tau * qd)),
                "thermal": _trapezoid(t, tau * tau),
            }
            tm = np.linspace(0, traj.duration, 200_001)
            mid = 0.5 * (tm[1:] + tm[:-1])
            want["jerk"] = float((traj.evaluate(mid, 3) ** 2).sum() * (tm[1] - tm[0]))
            for j, name in enumerate(cols):
                rel = 1e-12 if name == "time" else (1e-2 if name != "jerk" else 1e-4)
                assert f[j] == pytest.approx(want[name], rel=rel), name


def test_knee_is_planned_in_full(poly_plan, case):
    kn = poly_plan.knee
    F = poly_plan.front.F
    span = F.max(axis=0) - F.min(axis=0)
    norm = ((F - F.min(axis=0)) / span).sum(axis=1)
    assert kn.index == int(np.argmin(norm))  # the knee rule, recomputed
    np.testing.assert_array_equal(kn.objectives, F[kn.index])
    assert kn.total_s == pytest.approx(F[kn.index, 0], rel=1e-12)
    s = kn.samples
    assert np.max(np.diff(s.t)) <= 0.01 + 1e-12
    assert s.t[0] == 0.0 and s.t[-1] == pytest.approx(kn.total_s)
    assert np.all(kn.velocity_ratio <= 1 + TOL) and np.all(kn.torque_ratio <= 1 + 1e-9)
    assert kn.energy.mechanical_energy == pytest.approx(kn.objectives[1], rel=1e-2)


def test_weighted_sum_comparison_at_the_same_budget_and_reference(poly_plan):
    from planner.optimize import hypervolume

    pymoo, ws = poly_plan.comparisons
    assert pymoo.result.nfev == ws.result.nfev == 360
    assert ws.label == "weighted-sum/tfho"
    allF = np.vstack([pymoo.result.F, ws.result.F])
    nadir, ideal = allF.max(axis=0), allF.min(axis=0)
    np.testing.assert_allclose(poly_plan.ref_point, nadir + 0.1 * (nadir - ideal))
    for c in (pymoo, ws):
        assert c.hypervolume == pytest.approx(
            hypervolume(c.result.F, poly_plan.ref_point, strict=False), rel=1e-12
        )
    # 2-D hypervolume by hand: the staircase below the reference point
    F = pymoo.result.F[np.argsort(pymoo.result.F[:, 0])]
    r = poly_plan.ref_point
    xs = np.append(F[1:, 0], r[0])
    assert pymoo.hypervolume == pytest.approx(float(np.sum((xs - F[:, 0]) * (r[1] - F[:, 1]))))


def test_same_seed_same_bytes(case):
    kw = dict(max_fes=120, pop_size=8, weighted_sum=("pso",), ws_weights=2, ws_pop=8,
              reference=False, torque_limits=False)  # fmt: skip
    a = plan_pareto(case, "time,jerk", "353", seed=5, **kw)
    b = plan_pareto(case, "time,jerk", "353", seed=5, **kw)
    assert a.front.X.tobytes() == b.front.X.tobytes()
    assert a.front.F.tobytes() == b.front.F.tobytes()
    assert a.comparisons[1].result.F.tobytes() == b.comparisons[1].result.F.tobytes()
    assert front_csv(a) == front_csv(b)
    c = plan_pareto(case, "time,jerk", "353", seed=6, **kw)
    assert c.front.F.tobytes() != a.front.F.tobytes()


def test_problem_is_vectorised_and_marks_infeasible_rows(case):
    for family in ("353", "jerk-limited"):
        pp = PlanningProblem(case, "time,energy,jerk", family)
        lo, hi = pp.bounds[:, 0], pp.bounds[:, 1]
        X = lo + np.random.default_rng(4).random((8, pp.dim)) * (hi - lo)
        if family == "353":
            X[0] = lo  # 0.1 s segments: far beyond every limit
        else:
            X[0] = 1.0  # full velocity and acceleration at every knot: inadmissible
        F, V = pp.evaluate(X)
        assert V[0] > 0 and np.all(np.isinf(F[0]))
        assert np.all((V > 0) == np.isinf(F).any(axis=1))
        assert (V <= 0).sum() >= 2
        for i in range(X.shape[0]):
            Fi, Vi = pp.evaluate(X[i : i + 1])
            np.testing.assert_allclose(Fi[0], F[i], rtol=1e-12)
            assert Vi[0] == pytest.approx(V[i], rel=1e-12, abs=1e-15)


# ------------------------------------------------------------------------------------------
# The objectives on their own
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("N", [3, 4, 6])
def test_integrated_squared_jerk_is_exact_for_the_polynomial_family(N):
    rng = np.random.default_rng(N)
    W = np.cumsum(rng.uniform(-1, 1, (N, 3)), axis=0)
    D = rng.uniform(0.4, 2.0, (4, N - 1))
    problem = DurationProblem(W, JointLimits.uniform(3, velocity=10.0), box=(0.1, 5.0))
    got = IntegratedSquaredJerk().values(problem, PolyBatch(W, D))
    for i in range(D.shape[0]):
        traj = problem.trajectory(D[i], decode=False)
        kn = traj.knots
        want = 0.0
        for a, b in zip(kn[:-1], kn[1:], strict=True):
            for j in range(3):
                want += quad(lambda t, j=j, tr=traj: tr.evaluate([t], 3)[0, j] ** 2, a, b,
                             epsabs=0, epsrel=1e-12)[0]  # fmt: skip
        assert got[i] == pytest.approx(want, rel=1e-9)
    w = np.array([1.0, 0.0, 2.0])
    per = IntegratedSquaredJerk(w).values(problem, PolyBatch(W, D))
    assert np.all(per <= 2 * got + 1e-12)


def test_peak_jerk_ratio_against_dense_sampling(case):
    problem = DurationProblem(case.waypoints, case.limits, case.bounds)
    D = np.array([[1.2, 0.8, 1.5], [2.0, 2.0, 2.0]])
    got = PeakJerkRatio().values(problem, PolyBatch(case.waypoints, D))
    for i in range(2):
        _, _, _, _, j = problem.trajectory(D[i], decode=False).sample(1e-4)
        want = (np.abs(j).max(axis=0) / case.limits.jerk).max()
        assert want <= got[i] * (1 + 1e-12)
        assert got[i] == pytest.approx(want, rel=1e-4)
    # 1 / k^3 under a uniform slow-down
    slow = PeakJerkRatio().values(problem, PolyBatch(case.waypoints, 2.0 * D))
    np.testing.assert_allclose(slow, got / 8.0, rtol=1e-12)


def test_jerk_limited_batch_samples_and_jerk_integrals(case):
    p = KnotStateProblem(case.waypoints, case.limits)
    rng = np.random.default_rng(2)
    X = rng.uniform(-0.5, 0.5, (6, p.dim))
    X = X[p.is_feasible(X)][:4]
    trajs = [p.trajectory(x) for x in X]
    fast, ref = PhaseBatch(trajs).piece_samples(9), TrajectoryBatch(trajs).piece_samples(9)
    for a, b in zip(fast, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    got = IntegratedSquaredJerk().values(p, PhaseBatch(trajs))
    for g, tr in zip(got, trajs, strict=True):
        tm = np.linspace(0, tr.duration, 400_001)
        mid = 0.5 * (tm[1:] + tm[:-1])
        assert g == pytest.approx(float((tr.evaluate(mid, 3) ** 2).sum() * (tm[1] - tm[0])),
                                  rel=1e-5)  # fmt: skip
    # every time-optimal segment drives some joint at its full jerk
    np.testing.assert_allclose(PeakJerkRatio().values(p, PhaseBatch(trajs)), 1.0, rtol=1e-12)


# ------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------
def test_objective_names():
    assert parse_objectives("time, energy ,jerk") == ("time", "energy", "jerk")
    assert set(OBJECTIVES) == {"time", "energy", "thermal", "jerk", "peak-jerk"}
    with pytest.raises(InputError, match=r"at least 2 objectives, got \['time'\]"):
        parse_objectives("time")
    with pytest.raises(InputError, match=r"unknown objective\(s\) \['speed'\]"):
        parse_objectives("time,speed")
    with pytest.raises(InputError, match="given twice"):
        parse_objectives("time,energy,time")
    with pytest.raises(InputError, match="2 finite numbers"):
        parse_ref_point("1,2,3", 2)
    with pytest.raises(InputError, match="comma-separated numbers"):
        parse_ref_point("1,x", 2)


def test_reference_point_that_dominates_nothing(case):
    kw = dict(max_fes=60, pop_size=6, weighted_sum=(), torque_limits=False)
    # below the minimum time: refused before any search
    with pytest.raises(InputError, match="dominates nothing: its time 1 s is not above"):
        plan_pareto(case, "time,jerk", "353", ref_point="1,1e9", **kw)
    # no front point is below it in jerk: refused after the search, naming the front's nadir
    with pytest.raises(InputError, match="dominated by no front point.*nadir"):
        plan_pareto(case, "time,jerk", "353", ref_point=[100.0, 0.0], reference=False, **kw)


def test_robot_without_inertias_and_missing_limits(case):
    urdf = """<robot name="bare"><link name="base"/><link name="l1"/><link name="tool0"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
      <joint name="f" type="fixed"><parent link="l1"/><child link="tool0"/>
        <origin xyz="0.5 0 0"/></joint></robot>"""
    bare = Robot.from_urdf_string(urdf)
    W = np.array([[0.0], [0.5], [1.0], [0.2]])
    lim = JointLimits(lower=[-3.0], upper=[3.0], velocity=[2.0], n=1)
    c = Case(name="bare", robot=bare, robot_name="bare", limits_preset="file", waypoints=W,
             limits=lim, bounds=np.tile([0.1, 4.0], (3, 1)), manual=np.full(3, 4.0))  # fmt: skip
    with pytest.raises(InputError, match=r"no inertial data for links \['l1'\].*energy"):
        PlanningProblem(c, "time,energy")
    with pytest.raises(InputError, match="no inertial data"):
        PlanningProblem(c, "time,jerk", torque_limits=[5.0])
    pp = PlanningProblem(c, "time,jerk")  # no dynamics needed: no torque check
    assert pp.dynamics is None and "no torque check" in pp.torque_source
    with pytest.raises(InputError, match="needs acceleration and jerk limits.*--family 353"):
        PlanningProblem(c, "time,jerk", "jerk-limited")
    with pytest.raises(InputError, match="peak-jerk objective needs jerk limits"):
        PlanningProblem(c, "time,peak-jerk")
    with pytest.raises(InputError, match="is 1 for every motion of the jerk-limited family"):
        PlanningProblem(case, "time,peak-jerk", "jerk-limited")
    with pytest.raises(InputError, match=r"family must be one of \['353', 'jerk-limited'\]"):
        PlanningProblem(case, "time,jerk", "quintic")
    with pytest.raises(InputError, match=r"unknown weighted-sum algorithm\(s\) \['nsga2'\]"):
        plan_pareto(case, "time,jerk", weighted_sum=("nsga2",), max_fes=60, pop_size=6)


# ------------------------------------------------------------------------------------------
# Outputs and the CLI
# ------------------------------------------------------------------------------------------
def test_output_folder(poly_plan, tmp_path):
    out = tmp_path / "front"
    rd = write_pareto_outputs(poly_plan, out, command="planner pareto ...", animation=True)
    for f in (*PARETO_FILES, "animation.html"):
        assert (out / f).is_file(), f
    data = np.loadtxt(out / "front.csv", delimiter=",", skiprows=1, ndmin=2)
    head = (out / "front.csv").read_text().splitlines()[0].split(",")
    assert head[:5] == ["point", "knee", "time_s", "energy_J", "total_s"]
    np.testing.assert_allclose(data[:, 2:4], poly_plan.front.F, rtol=1e-11)
    assert data[:, 1].sum() == 1 and int(np.argmax(data[:, 1])) == poly_plan.knee.index
    np.testing.assert_allclose(data[:, 4], data[:, 5:8].sum(axis=1), rtol=1e-11)
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert traj[-1, 0] == pytest.approx(poly_plan.knee.total_s)
    np.testing.assert_allclose(traj[-1, 1:7], poly_plan.case.waypoints[-1], atol=1e-9)
    back = json.loads((out / "report.json").read_text())
    assert back == json.loads(json.dumps(rd))
    assert back["knee"]["index"] == poly_plan.knee.index
    md = (out / "report.md").read_text()
    assert "## Comparison at the same budget" in md and "weighted-sum/tfho" in md


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "planner", "pareto", *args], cwd=cwd or REPO_ROOT,
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def test_cli_writes_the_folder(tmp_path):
    out = tmp_path / "pf"
    r = _cli("--waypoints", str(TASK), "--objectives", "time,thermal", "--fes", "96", "--pop",
             "8", "--weighted-sum", "tfho,pso", "--ws-weights", "2", "--ws-pop", "8",
             "--no-animation", "--quiet", "--out", str(out))  # fmt: skip
    assert r.returncode == 0, r.stderr
    rd = json.loads((out / "report.json").read_text())
    assert [c["front"] for c in rd["comparison"]] == ["nsga2", "weighted-sum/tfho",
                                                      "weighted-sum/pso"]  # fmt: skip
    assert all(c["nfev"] == 96 for c in rd["comparison"])
    assert not (out / "animation.html").exists()
    assert rd["command"].startswith("planner pareto --waypoints")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--objectives", "time"], "at least 2 objectives"),
        (["--objectives", "time,fast"], "unknown objective(s) ['fast']"),
        (["--ref-point", "1,2,3"], "must be 2 finite numbers"),
        (["--weighted-sum", "gradient"], "unknown weighted-sum algorithm(s) ['gradient']"),
        (["--algorithm", "tfho"], "single-objective method"),
    ],
)
def test_cli_bad_input_is_one_line(args, message, tmp_path, capsys):
    from planner.cli import main

    code = main(["pareto", "--waypoints", str(TASK), "--fes", "40", "--pop", "4",
                 "--ws-weights", "2", "--ws-pop", "4", "--quiet", "--out", str(tmp_path / "x"),
                 *args])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert lines[0].startswith("planner pareto: error: ")
    assert not (tmp_path / "x").exists()
