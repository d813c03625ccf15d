"""Collision-aware plans: obstacles in the task file, the certified clearance constraint in both
families, infeasible tasks named by their closest approach, bad input.

Every distance a test relies on is checked by an INDEPENDENT dense oracle: the returned
trajectory sampled every 0.5 ms, Pinocchio's ``computeDistances`` with coal shapes built here
from the task file's numbers (not through the constraint, the checker or the parser).
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib
import umsgpack
from coal_oracle import SphereOracle

from planner import Robot
from planner._io import REPO_ROOT
from planner.case import case_from_spec, load_waypoints, parse_waypoints, plan_case
from planner.constraints.clearance import ClearanceLimit
from planner.errors import CollisionError, FileFormatError, InfeasibleError, InputError
from planner.kinematics.collision import CollisionChecker, Obstacle
from planner.report.json import report_dict
from planner.timing import DurationProblem, reference_optimum
from planner.timing.knot_states import KnotStateProblem, plan_jerk_limited
from planner.timing.problem import poly_trajectory
from planner.timing.reference import polish_timing
from planner.trajectory.batch import PolyBatch
from planner.trajectory.jerk_limited import TrajectoryBatch

TASKS = REPO_ROOT / "robots" / "tasks"
AVOIDABLE = TASKS / "irb2600_obstacle.toml"
BLOCKED = TASKS / "irb2600_obstacle_blocked.toml"


# ------------------------------------------------------------------ the independent oracle


@pytest.fixture(scope="module")
def irb() -> Robot:
    return Robot.load("irb2600")


@pytest.fixture(scope="module")
def avoidable_case(irb):
    return case_from_spec(irb, load_waypoints(AVOIDABLE))


@pytest.fixture(scope="module")
def oracle(irb) -> SphereOracle:
    return SphereOracle(irb, AVOIDABLE)


@pytest.fixture(scope="module")
def unconstrained(avoidable_case):
    """The kinematically fastest 3-5-3 timing (no clearance constraint)."""
    c = avoidable_case
    ref = reference_optimum(DurationProblem(c.waypoints, c.limits, c.bounds, objective="scaled"))
    assert ref.feasible
    return ref


@pytest.fixture(scope="module")
def planned(avoidable_case):
    return plan_case(
        avoidable_case, max_fes=300, runs=0, n_jobs=1, toppra=False, jerk_limited=False
    )


# ------------------------------------------------------------------ the constraint


def test_task_file_carries_the_obstacles_and_the_margin(avoidable_case) -> None:
    doc = tomllib.loads(AVOIDABLE.read_text(encoding="utf-8"))
    (ob,) = avoidable_case.obstacles
    assert ob.name == doc["obstacles"][0]["name"] and ob.shape == "sphere"
    np.testing.assert_allclose(ob.centre, doc["obstacles"][0]["xyz_m"])
    assert avoidable_case.clearance.margin == pytest.approx(0.03)
    assert avoidable_case.checker.margin == pytest.approx(0.03)
    assert not avoidable_case.checker.self_collision


def test_constraint_is_a_certified_lower_bound_on_both_families(
    avoidable_case, oracle, unconstrained
) -> None:
    c = avoidable_case
    clr = ClearanceLimit(c.checker)
    assert clr.kind == "clearance" and clr.unit == "m" and not clr.time_scalable
    rng = np.random.default_rng(7)
    D = unconstrained.durations * np.exp(rng.normal(0.0, 0.25, (10, 3)))
    D[0] = unconstrained.durations
    poly = PolyBatch(c.waypoints, D)
    ev = clr.evaluate(poly)
    # the jerk-limited family: stop at every waypoint and two seeded knot-state vectors
    ksp = KnotStateProblem(c.waypoints, c.limits)
    X = np.vstack([np.zeros(ksp.dim), 0.3 * rng.uniform(-1, 1, (2, ksp.dim))])
    jl = TrajectoryBatch([ksp.trajectory(x) for x in X])
    ev_jl = clr.evaluate(jl)
    for e, trajs in (
        (ev, [poly_trajectory(c.waypoints, d) for d in D]),
        (ev_jl, jl.trajectories),
    ):
        for i, tr in enumerate(trajs):
            true = oracle.along(tr, dt=1e-3) - oracle.margin  # dense clearance (m)
            if e.witnessed[i]:  # a sample breaks the margin: a real configuration's value...
                w = float(e.clearance[i])
                q = tr.evaluate([e.closest_time[i]], 0)
                at = float(oracle.distances(q)[0]) - oracle.margin
                assert w < 0.0 and at == pytest.approx(w, abs=1e-6), (i, w, at)
                # ...and no deeper point hides between the samples by more than 25 % (or tol)
                assert true >= w - max(0.005, 0.25 * abs(w)) - 0.005, (i, w, true)
            else:  # certified: below the truth at every instant
                assert e.clearance[i] <= true + 1e-6, (i, e.clearance[i], true)
    assert ev.witnessed[0]  # the fastest timing collides
    assert clr.violation(poly)[0] == pytest.approx(-ev.clearance[0] / 0.03)
    assert np.all(clr.violation(poly)[ev.certified] == 0.0)
    # the path does not change under a uniform time scaling: neither does the constraint
    ev_slow = ClearanceLimit(c.checker).evaluate(poly.scaled(np.full(len(D), 1.7)))
    np.testing.assert_allclose(ev_slow.clearance, ev.clearance, atol=1e-9)
    # the closest approach is named
    label = clr.binding_labels(poly, 0)
    assert label and "ball" in label[0][1] and "closest approach" in label[0][1]


def test_both_objectives_and_the_polish_see_the_constraint(avoidable_case, unconstrained, planned):
    c = avoidable_case
    d_fast, d_plan = unconstrained.durations, planned.coupled.durations
    for objective in ("scaled", "penalty"):
        p = DurationProblem(c.waypoints, c.limits, c.bounds, objective=objective,
                            constraints=[ClearanceLimit(c.checker)])  # fmt: skip
        f = p(np.vstack([d_fast, d_plan * 1.05]))
        assert f[0] > 1e3  # the penalty base: worse than any feasible timing
        assert f[1] == pytest.approx(
            d_plan.sum() * (1.0 if objective == "scaled" else 1.05), rel=1e-6
        )
    p = DurationProblem(c.waypoints, c.limits, c.bounds, objective="scaled",
                        constraints=[ClearanceLimit(c.checker)])  # fmt: skip
    slow = d_plan * 1.2
    polished, _ = polish_timing(p, slow)
    assert p.is_feasible(polished[None])[0] and polished.sum() < slow.sum()


# ------------------------------------------------------------------ the two tasks


def test_avoidable_task_keeps_the_margin_where_the_fastest_plan_collides(
    planned, unconstrained, oracle, tmp_path
) -> None:
    fast = poly_trajectory(planned.case.waypoints, unconstrained.durations)
    assert oracle.along(fast) < 0.0  # the fastest timing puts the arm INTO the sphere
    dense = oracle.along(planned.trajectory)
    assert dense >= oracle.margin - 1e-6, dense  # the plan keeps 30 mm at every sample
    assert planned.coupled.feasible and planned.plan_total_s > unconstrained.total_s
    rep = report_dict(planned)["clearance"]
    plan = rep["plan"]
    assert plan["keeps_margin"] and "ball" in plan["closest_pair"]
    assert oracle.margin <= plan["certified_lower_bound_m"] <= dense + 1e-6
    assert plan["min_distance_m"] == pytest.approx(dense, abs=2e-3)
    assert 0.0 <= plan["time_of_closest_approach_s"] <= planned.plan_total_s
    assert rep["constraint_active"] and rep["unconstrained"]["min_distance_m"] < 0.0
    assert rep["unconstrained"]["total_s"] == pytest.approx(unconstrained.total_s, rel=1e-9)
    json.dumps(rep)
    # the report and the animation: obstacle drawn, closest approach marked
    from planner.report.write import write_outputs

    out = tmp_path / "out"
    write_outputs(planned, out, command="test")
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "## Clearance" in md and "keeps the margin (certified)" in md
    html = (out / "animation.html").read_text(encoding="utf-8")
    payload = re.search(r"var planner_commands = (\[.*?\]);\n", html, re.S)
    cmds = [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(payload.group(1))]
    paths = {c.get("path", "") for c in cmds}
    assert any(p.endswith("/obstacles/ball") for p in paths)
    assert any(p.endswith("/closest/p1") for p in paths)


def test_jerk_limited_plan_keeps_the_margin(avoidable_case, oracle) -> None:
    c = avoidable_case
    kw = dict(max_fes=120, polish_fes=600, polish_each=300, sweeps=0, seed=1)
    free = plan_jerk_limited(c.waypoints, c.limits, **kw)
    assert oracle.along(free.trajectory) < oracle.margin  # unconstrained: inside the margin
    kept = plan_jerk_limited(
        c.waypoints, c.limits, constraints=[ClearanceLimit(c.checker)], constrained_fes=200, **kw
    )
    assert oracle.along(kept.trajectory) >= oracle.margin - 1e-6
    assert c.checker.clearance_of(kept.trajectory, tol=0.002).clear
    assert kept.total_s >= free.total_s - 1e-9
    assert any("constraint" in n for n in kept.notes)


def _plan_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}  # this checkout's planner
    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", "--runs", "0", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=900,
    )


def test_blocked_task_is_infeasible_and_names_the_closest_approach(irb, tmp_path) -> None:
    # independent proof that no timing can help: the first 3-5-3 piece is the straight joint
    # line w0 -> w1 for every timing, and it passes inside the margin
    spec = load_waypoints(BLOCKED)
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    line = spec.joints[0] + s * (spec.joints[1] - spec.joints[0])
    oracle = SphereOracle(irb, BLOCKED)
    closest = float(oracle.distances(line).min())
    assert 0.0 < closest < oracle.margin
    out = tmp_path / "out"
    res = _plan_cli("--waypoints", str(BLOCKED), "--fes", "60", "--no-animation", "--route",
                    "off", "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "keeps the clearance margin 30 mm" in err and "closest approach" in err
    m = re.search(r"closest approach: (\w+) - ball at ([-\d.]+) mm", err)
    assert m is not None, err
    assert float(m.group(2)) == pytest.approx(closest * 1e3, abs=0.5)
    assert not out.exists()
    # through the API: the error carries what it names
    with pytest.raises(InfeasibleError) as info:
        plan_case(case_from_spec(irb, spec), max_fes=60, runs=0, n_jobs=1, toppra=False,
                  jerk_limited=False, route="off")  # fmt: skip
    err = info.value
    assert err.min_violation > 0 and "ball" in err.binding[0]
    # ... and where, as numbers (routing reads these, never the message): the dense oracle's
    # closest instant of the least violating timing lies in the segment and near the time
    case = case_from_spec(irb, spec)
    traj = poly_trajectory(case.waypoints, err.least_violating)
    t = np.linspace(0.0, traj.duration, int(math.ceil(traj.duration / 5e-4)) + 1)
    d = oracle.distances(traj.evaluate(t, 0))
    knots = np.concatenate([[0.0], np.cumsum(err.least_violating)])
    t_min = float(t[np.argmin(d)])
    assert err.segment == int(np.searchsorted(knots, t_min, side="right") - 1) == 0
    assert err.time_s == pytest.approx(t_min, abs=0.02)


# ------------------------------------------------------------------ bad input

BASE = """robot = "irb2600"
[waypoints]
joints_deg = [[-60, 20, -20, 0, 40, 0], [-30, 40, -40, 20, 50, 10], [30, 10, -10, -20, 30, -10],
              [60, 30, -30, 0, 45, 0]]
[limits]
velocity_deg_s = 175
acceleration_deg_s2 = 700
jerk_deg_s3 = 7000
"""


@pytest.mark.parametrize(
    ("obstacle", "names"),
    [
        ('shape = "cone"\nradius_m = 0.1\nxyz_m = [1, 0, 1]', ["shape", "'cone'"]),
        ('shape = "sphere"\nradius_m = -0.1\nxyz_m = [1, 0, 1]', ["radius_m", "-0.1"]),
        ('shape = "box"\nsize_m = [0.1, -0.2, 0.3]\nxyz_m = [1, 0, 1]', ["size_m", "> 0"]),
        ('shape = "cylinder"\nradius_m = 0.1\nxyz_m = [1, 0, 1]', ["length_m", "missing"]),
    ],
)
def test_bad_obstacles_are_refused_naming_the_field(obstacle, names, tmp_path) -> None:
    text = BASE + f'[[obstacles]]\nname = "fixture"\n{obstacle}\n'
    with pytest.raises(FileFormatError) as info:
        parse_waypoints(tomllib.loads(text), "task.toml")
    assert all(n in str(info.value) for n in names + ["fixture"]), str(info.value)
    with pytest.raises(FileFormatError, match="margin_m"):
        parse_waypoints(tomllib.loads(BASE + "[clearance]\nmargin_m = -0.01\n"), "task.toml")
    wp = tmp_path / "task.toml"
    wp.write_text(text, encoding="utf-8")
    res = _plan_cli("--waypoints", str(wp), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert all(n in res.stderr for n in names), res.stderr


def test_an_obstacle_containing_a_waypoint_is_refused_naming_it(irb, tmp_path) -> None:
    spec = parse_waypoints(tomllib.loads(BASE), "task.toml")
    tool = irb.fk(spec.joints[2])[:3, 3]  # the flange at waypoint 3
    text = BASE + (
        '[[obstacles]]\nname = "pillar"\nshape = "sphere"\nradius_m = 0.2\n'
        f"xyz_m = [{tool[0]:.4f}, {tool[1]:.4f}, {tool[2]:.4f}]\n"
    )
    with pytest.raises(CollisionError) as info:
        case_from_spec(irb, parse_waypoints(tomllib.loads(text), "task.toml"))
    msg = str(info.value)
    assert isinstance(info.value, InputError)
    assert "task.toml" in msg and "waypoint 3 of 4" in msg and "'pillar'" in msg, msg
    wp = tmp_path / "task.toml"
    wp.write_text(text, encoding="utf-8")
    res = _plan_cli("--waypoints", str(wp), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "waypoint 3 of 4" in res.stderr and "pillar" in res.stderr


def test_constraint_refuses_bad_settings(avoidable_case) -> None:
    ch = avoidable_case.checker
    with pytest.raises(InputError, match="samples_per_piece"):
        ClearanceLimit(ch, samples_per_piece=1)
    with pytest.raises(InputError, match="tol"):
        ClearanceLimit(ch, tol=0.0)
    with pytest.raises(InputError, match="differs from the checker"):
        ClearanceLimit(ch, margin=0.05)
    with pytest.raises(InputError, match="CollisionChecker"):
        ClearanceLimit(object())
    other = CollisionChecker(avoidable_case.robot, [Obstacle.sphere("b", 0.1, (3, 0, 0))])
    assert ClearanceLimit(other).describe().startswith("clearance >= 0 mm")
