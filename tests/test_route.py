"""Routing around obstacles (planner.route): OMPL's paths and the chosen via points checked
against an independent dense oracle (coal spheres built from the task file's numbers,
Pinocchio's computeDistances on every robot-obstacle pair; not the checker's bounds)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from coal_oracle import SphereOracle

from planner import Robot
from planner._io import REPO_ROOT
from planner.case import case_from_spec, load_waypoints
from planner.errors import InputError
from planner.route import (
    MotionChecker,
    RouteSettings,
    blocked_segments,
    family_curves,
    route_waypoints,
    search_path,
)
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import default_box, poly_trajectory

TASKS = REPO_ROOT / "robots" / "tasks"
BLOCKED = TASKS / "irb2600_obstacle_blocked.toml"


@pytest.fixture(scope="module")
def irb() -> Robot:
    return Robot.load("irb2600")


@pytest.fixture(scope="module")
def blocked_case(irb):
    return case_from_spec(irb, load_waypoints(BLOCKED))


@pytest.fixture(scope="module")
def oracle(irb) -> SphereOracle:
    return SphereOracle(irb, BLOCKED)


@pytest.fixture(scope="module")
def routed(blocked_case):
    c = blocked_case
    lim = c.limits
    return route_waypoints(
        c.checker, c.waypoints, blocked_segments(c.checker, c.waypoints), lim.lower, lim.upper,
        lim.velocity, curves=family_curves(lim),
    )  # fmt: skip


def test_certified_motion_is_a_lower_bound_of_the_dense_oracle(blocked_case, oracle) -> None:
    """Every straight motion the certified check accepts keeps the margin at 1001 oracle
    samples; the blocked task's first segment is refused and the oracle sees it too."""
    c = blocked_case
    m = MotionChecker(c.checker)
    W = c.waypoints
    first = m.check_motion(W[0], W[1])
    assert not first.valid
    assert oracle.line(W[0], W[1]) < oracle.margin - 0.005  # 15 mm from the sphere
    rng = np.random.default_rng(3)
    accepted = refused = 0
    for _ in range(16):
        qa = W[0] + rng.normal(0, 0.15, 6)
        qb = W[1] + rng.normal(0, 0.15, 6)
        if not (m.is_valid(qa) and m.is_valid(qb)):
            continue
        r = m.check_motion(qa, qb, certify=True)
        d = oracle.line(qa, qb)
        if r.valid:
            accepted += 1
            assert d >= oracle.margin - 1e-6
            # the certified bound is below the oracle's smallest distance minus the margin
            assert r.lower_bound <= d - oracle.margin + 1e-6
        else:
            refused += 1
    assert accepted >= 3 and refused >= 1


def test_ompl_path_is_seeded_and_certified(blocked_case, oracle) -> None:
    c = blocked_case
    W, lim = c.waypoints, c.limits
    m = MotionChecker(c.checker)
    runs = [
        search_path(m, W[0], W[1], lim.lower, lim.upper, lim.velocity, seed=s) for s in (5, 5, 6)
    ]
    assert runs[0].path.tobytes() == runs[1].path.tobytes()  # same seed, same bytes
    assert runs[0].raw_path.tobytes() == runs[1].raw_path.tobytes()
    assert runs[0].planner == "RRTConnect"
    for r in runs:
        assert np.array_equal(r.path[0], W[0]) and np.array_equal(r.path[-1], W[1])
        assert r.path.shape[0] <= r.raw_path.shape[0] + 2  # shortcuts, no B-spline
        for a, b in zip(r.path[:-1], r.path[1:], strict=True):
            assert oracle.line(a, b) >= oracle.margin - 1e-6


def test_asymptotically_optimal_planner_to_choose(blocked_case, oracle) -> None:
    c = blocked_case
    W, lim = c.waypoints, c.limits
    m = MotionChecker(c.checker)
    r = search_path(m, W[0], W[1], lim.lower, lim.upper, lim.velocity, planner="bitstar")
    assert "BIT" in r.planner
    for a, b in zip(r.path[:-1], r.path[1:], strict=True):
        assert oracle.line(a, b) >= oracle.margin - 1e-6
    with pytest.raises(InputError, match="planner"):
        search_path(m, W[0], W[1], lim.lower, lim.upper, planner="rrt-home-made")
    with pytest.raises(InputError, match="route planner"):
        RouteSettings(planner="prm")


def test_route_adds_pass_through_vias_and_both_curves_keep_the_margin(
    blocked_case, routed, oracle
) -> None:
    """The blocked segment gets via points; the user's waypoints stay, in order, unchanged;
    the polynomial family's fastest timing through the new set keeps the margin under the
    dense oracle (a curve planned here, not the route's own check)."""
    c = blocked_case
    assert blocked_segments(c.checker, c.waypoints) == [0]
    assert routed.n_added >= 1
    assert np.array_equal(routed.waypoints[routed.user_index], c.waypoints)
    assert routed.is_via[0] == routed.is_via[-1] == np.False_
    seg = routed.segments[0]
    assert seg.segment == 0 and seg.straight.lower_bound < -0.005
    assert {k.family for k in seg.curves} == {"353", "jerk-limited"}
    assert all(k.clear for k in seg.curves)
    Wn, lim = routed.waypoints, c.limits
    ref = reference_optimum(DurationProblem(Wn, lim, default_box(Wn, lim, 0.1)))
    traj = poly_trajectory(Wn, ref.durations)
    assert oracle.along(traj) >= oracle.margin
    # pass-through: the curve does not stop at an added via point
    kn = np.asarray(traj.knots)
    speed = np.linalg.norm(traj.evaluate(kn[routed.is_via], 1), axis=1)
    assert np.all(speed > 0.05)


def test_route_is_deterministic(blocked_case, routed) -> None:
    c = blocked_case
    lim = c.limits
    again = route_waypoints(
        c.checker, c.waypoints, [0], lim.lower, lim.upper, lim.velocity,
        curves=family_curves(lim),
    )  # fmt: skip
    assert again.waypoints.tobytes() == routed.waypoints.tobytes()


# ------------------------------------------------------------------ planner plan, routed

TWO = TASKS / "irb2600_two_obstacles_blocked.toml"
ENCLOSED = TASKS / "irb2600_enclosed.toml"


def _cli(*args: str, command: str = "plan"):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "planner", command, *args], capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip


def _csv_clear_and_ordered(irb, task: Path, csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """The CSV keeps the margin under the dense oracle and reaches every user waypoint in
    order; returns its ``t`` and ``q``."""
    data = np.genfromtxt(csv, delimiter=",", names=True)
    names = data.dtype.names
    t = np.asarray(data[names[0]], dtype=float)
    q = np.column_stack([data[c] for c in names[1:7]])
    qd = np.column_stack([data[c] for c in names[7:13]])
    oracle = SphereOracle(irb, task)
    assert oracle.distances(_hermite_dense(t, q, qd)).min() >= oracle.margin
    hits = []
    for w in case_from_spec(irb, load_waypoints(task)).waypoints:
        k = int(np.argmin(np.abs(q - w).max(axis=1)))
        assert np.abs(q[k] - w).max() < 1e-6
        hits.append(t[k])
    assert np.all(np.diff(hits) > 0)
    return t, q


def _hermite_dense(t, q, qd, k: int = 8) -> np.ndarray:
    """Cubic Hermite refinement of the CSV samples, k points per interval (ends included)."""
    s = np.linspace(0.0, 1.0, k + 1)[:-1]
    h = np.diff(t)[:, None, None]
    h00 = (2 * s**3 - 3 * s**2 + 1)[None, :, None]
    h10 = (s**3 - 2 * s**2 + s)[None, :, None]
    h01 = (-2 * s**3 + 3 * s**2)[None, :, None]
    h11 = (s**3 - s**2)[None, :, None]
    Q = (h00 * q[:-1, None] + h10 * h * qd[:-1, None] + h01 * q[1:, None]
         + h11 * h * qd[1:, None])  # fmt: skip
    return np.vstack([Q.reshape(-1, q.shape[1]), q[-1:]])


@pytest.mark.parametrize("task", [BLOCKED, TWO], ids=["one-ball", "two-balls"])
def test_planner_plan_routes_the_blocked_task(irb, task, tmp_path) -> None:
    """The blocked tasks plan; the CSV reaches every user waypoint in order and keeps the
    margin under the dense oracle (Hermite-refined samples, coal directly)."""
    import json

    out = tmp_path / "out"
    p = _cli("--waypoints", str(task), "--fes", "300", "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    rd = json.loads((out / "report.json").read_text())
    route = rd["route"]
    assert route["found_by"] == "OMPL" and route["n_added"] >= 1
    seg = route["segments"][0]
    assert seg["segment"] == 1 and seg["clearance_before_m"] < 0 < seg["clearance_after_m"]
    assert len(seg["via_points_tcp_m"]) == len(seg["via_points_rad"]) == route["n_added"]
    md = (out / "report.md").read_text()
    assert "## Route around the obstacles (OMPL)" in md
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    names = data.dtype.names
    t = np.asarray(data[names[0]], dtype=float)
    n = 6
    q = np.column_stack([data[c] for c in names[1 : 1 + n]])
    qd = np.column_stack([data[c] for c in names[1 + n : 1 + 2 * n]])
    oracle = SphereOracle(irb, task)
    d = oracle.distances(_hermite_dense(t, q, qd))
    assert d.min() >= oracle.margin, d.min()
    # every user waypoint is reached, in order, at strictly increasing times
    user = case_from_spec(irb, load_waypoints(task)).waypoints
    hits = []
    for w in user:
        k = int(np.argmin(np.abs(q - w).max(axis=1)))
        assert np.abs(q[k] - w).max() < 1e-6
        hits.append(t[k])
    assert np.all(np.diff(hits) > 0)
    # the export path takes the routed CSV: the ROS 2 message holds its samples
    import yaml

    p = _cli("--trajectory", str(out / "trajectory.csv"), "--robot", "irb2600", "-o",
             str(out / "traj.yaml"), command="export")  # fmt: skip
    assert p.returncode == 0, p.stderr
    msg = yaml.safe_load((out / "traj.yaml").read_text())
    pts = msg["points"]
    assert len(pts) == len(t)
    np.testing.assert_allclose([pt["positions"] for pt in pts], q, atol=1e-9)
    ts = [pt["time_from_start"]["sec"] + 1e-9 * pt["time_from_start"]["nanosec"] for pt in pts]
    np.testing.assert_allclose(ts, t, atol=1e-8)
    for v in np.array(seg["via_points_rad"]):  # the via points are in the exported motion
        assert np.abs(np.array([pt["positions"] for pt in pts]) - v).max(axis=1).min() < 1e-6
    if task == TWO:
        assert route["n_added"] >= 2
        # one via point does not suffice: through the waypoints plus any single one of them,
        # the polynomial family's fastest curve or the jerk-limited plan breaks the margin
        from planner.route import insert_vias
        from planner.timing.knot_states import plan_jerk_limited

        c = case_from_spec(irb, load_waypoints(task))
        for v in np.array(seg["via_points_rad"]):
            Wv = insert_vias(c.waypoints, 0, v[None, :])
            ref = reference_optimum(DurationProblem(Wv, c.limits, default_box(Wv, c.limits, 0.1)))
            d_poly = oracle.along(poly_trajectory(Wv, ref.durations), dt=2e-3)
            d_jl = oracle.along(plan_jerk_limited(Wv, c.limits).trajectory, dt=2e-3)
            assert min(d_poly, d_jl) < oracle.margin


def test_enclosed_segment_is_disconnected(irb) -> None:
    """The enclosed task's segment 1 has no collision-free path: joint 1 goes from -60 to +60
    deg in an interval (no wrap-around), so every path passes q1 = 0, and there every
    configuration is in collision (the wall cuts the joint-2 axis housing, whatever joints 2-6:
    checked on uniform random samples of their ranges). Its waypoints keep the margin."""
    c = case_from_spec(irb, load_waypoints(ENCLOSED))
    lo, hi = c.limits.lower, c.limits.upper
    W = c.waypoints
    assert lo[0] < min(W[0, 0], W[1, 0]) and W[0, 0] < 0 < W[1, 0] < hi[0]
    assert c.checker.min_distance(W).clearance.min() > 0
    Q = lo + np.random.default_rng(1).random((4000, 6)) * (hi - lo)
    Q[:, 0] = 0.0
    r = c.checker.min_distance(Q)
    assert r.exact.all() and r.clearance.max() < -0.05  # >= 41.6 mm into the wall


def test_enclosed_goal_is_a_clear_error_naming_the_segment(tmp_path) -> None:
    p = _cli("--waypoints", str(ENCLOSED), "--route-budget", "2", "--out",
             str(tmp_path / "o"), "--quiet")  # fmt: skip
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr
    assert "segment 1 (waypoint 1 -> 2)" in lines[0] and "no collision-free route" in lines[0]
    assert not (tmp_path / "o" / "report.json").exists()


def test_routed_infeasibility_names_the_user_segment(blocked_case, routed) -> None:
    """A routed plan's clearance failure (``segment`` of the routed waypoints) is reported with
    the user's segment that holds it, counted from the via flags; other attributes kept."""
    from planner.case.routing import naming_user_segment, routed_case
    from planner.errors import InfeasibleError

    case = routed_case(blocked_case, routed)
    n_user = int(np.count_nonzero(~routed.is_via))
    for j in range(routed.waypoints.shape[0] - 1):
        k = int(np.cumsum(~routed.is_via)[j]) - 1  # user waypoints up to routed waypoint j
        exc = InfeasibleError("closest approach: x", 0.5, None, ["b"], segment=j, time_s=1.25)
        out = naming_user_segment(exc, case)
        assert str(out).startswith(f"segment {k + 1} (waypoint {k + 1} -> {k + 2}), routed")
        assert str(out).endswith(": closest approach: x") and 0 <= k < n_user - 1
        assert (out.segment, out.time_s, out.min_violation, out.binding) == (j, 1.25, 0.5, ["b"])
    plain = InfeasibleError("no segment")
    assert naming_user_segment(plain, case) is plain
    seg1 = InfeasibleError("x", segment=0)
    assert naming_user_segment(seg1, blocked_case) is seg1  # not routed: unchanged


def test_route_off_keeps_the_refusal(tmp_path) -> None:
    p = _cli("--waypoints", str(BLOCKED), "--route", "off", "--fes", "200", "--out",
             str(tmp_path / "o"), "--quiet")  # fmt: skip
    assert p.returncode == 2 and "clearance margin" in p.stderr


def test_animation_draws_via_points_distinct(irb, routed) -> None:
    import meshcat

    from planner.viz.animation import OfflineWindow, build_scene

    q = routed.waypoints
    t = np.arange(q.shape[0], dtype=float)
    vis = meshcat.Visualizer(window=OfflineWindow())
    info = build_scene(vis, irb, t, q, routed.user_waypoints,
                       via_points=q[routed.is_via])  # fmt: skip
    assert info.waypoint_positions.shape == (4, 3)
    assert info.via_positions.shape == (routed.n_added, 3)
    np.testing.assert_allclose(info.via_positions, irb.fk_batch(q[routed.is_via])[:, :3, 3])


def test_ruckig_stop_baseline_rests_at_user_waypoints_only(blocked_case, routed) -> None:
    """The stop-at-every-waypoint baseline of a routed plan stops at the user's waypoints and
    passes the via points: velocity and acceleration zero at the user's knots (evaluated), not
    at the via points; every waypoint is passed; shorter than stopping at every knot."""
    import ruckig

    from planner.baseline.ruckig_stop import ruckig_stop

    lim = blocked_case.limits
    W = routed.waypoints
    res = ruckig_stop(W, lim, ~routed.is_via)
    every = ruckig_stop(W, lim)
    traj = res.trajectory
    knots = np.concatenate([[0.0], np.cumsum(res.segment_durations)])
    q, qd, qdd = (traj.evaluate(knots, k) for k in (0, 1, 2))
    np.testing.assert_allclose(q, W, atol=1e-9)
    user = ~routed.is_via
    assert np.abs(qd[user]).max() < 1e-9 and np.abs(qdd[user]).max() < 1e-9
    assert np.linalg.norm(qd[routed.is_via], axis=1).min() > 0.1  # rad/s: passed, not a stop
    assert res.total_s < every.total_s
    # a user segment without via points is ruckig's own rest-to-rest motion (ruckig directly)
    k = int(np.flatnonzero(user)[-2])  # the last user segment (not routed)
    assert not routed.is_via[k + 1]
    inp = ruckig.InputParameter(W.shape[1])
    inp.current_position, inp.target_position = W[k].tolist(), W[k + 1].tolist()
    inp.current_velocity = inp.current_acceleration = [0.0] * W.shape[1]
    inp.target_velocity = inp.target_acceleration = [0.0] * W.shape[1]
    inp.max_velocity = np.asarray(lim.velocity).tolist()
    inp.max_acceleration = np.asarray(lim.acceleration).tolist()
    inp.max_jerk = np.asarray(lim.jerk).tolist()
    out = ruckig.Trajectory(W.shape[1])
    ruckig.Ruckig(W.shape[1]).calculate(inp, out)
    assert res.segment_durations[k] == pytest.approx(out.duration, rel=1e-9)


def test_pareto_routes_the_blocked_task(irb, tmp_path) -> None:
    """planner pareto on the blocked task routes first: report.json's route, the knee point's
    CSV keeps the margin under the dense oracle and reaches the user's waypoints in order."""
    import json

    out = tmp_path / "p"
    p = _cli("--waypoints", str(BLOCKED), "--fes", "200", "--pop", "10", "--weighted-sum",
             "none", "--out", str(out), "--quiet", command="pareto")  # fmt: skip
    assert p.returncode == 0, p.stderr
    rd = json.loads((out / "report.json").read_text())
    assert rd["route"]["found_by"] == "OMPL" and rd["route"]["n_added"] >= 1
    assert rd["route"]["segments"][0]["clearance_before_m"] < 0
    assert "## Route around the obstacles (OMPL)" in (out / "report.md").read_text()
    _csv_clear_and_ordered(irb, BLOCKED, out / "trajectory.csv")
    p = _cli("--waypoints", str(BLOCKED), "--fes", "200", "--pop", "10", "--weighted-sum",
             "none", "--route", "off", "--out", str(tmp_path / "off"), "--quiet",
             command="pareto")  # fmt: skip
    # without routing no front point keeps the margin (the first piece is straight)
    assert p.returncode == 2 and "clearance margin" in p.stderr, p.stderr


def test_batch_routes_the_blocked_task(irb, tmp_path) -> None:
    import json

    out = tmp_path / "b"
    p = _cli(str(BLOCKED), "--out", str(out), "--fes", "200", "--no-toppra", "--no-animation",
             "--quiet", command="batch")  # fmt: skip
    assert p.returncode == 0, p.stderr
    task = out / BLOCKED.stem
    rd = json.loads((task / "report.json").read_text())
    assert rd["route"]["found_by"] == "OMPL" and rd["route"]["n_added"] >= 1
    _csv_clear_and_ordered(irb, BLOCKED, task / "trajectory.csv")


def test_ur5_task_routes_its_blocked_last_segment(tmp_path) -> None:
    """Routing on a robot it was not built around: the UR5 (collision meshes), a sphere on the
    straight joint line of the last segment (the 3-5-...-5-3 family's last piece is straight for
    every timing): planned with --method 353 it routes segment 5 and keeps the margin under the
    dense oracle (coal on the UR5's meshes directly)."""
    import json

    ur5 = Robot.load("ur5")
    task = TASKS / "ur5_obstacle_blocked.toml"
    c = case_from_spec(ur5, load_waypoints(task))
    oracle = SphereOracle(ur5, task)
    assert oracle.line(c.waypoints[-2], c.waypoints[-1]) < oracle.margin  # blocked
    assert oracle.distances(c.waypoints).min() >= oracle.margin
    out = tmp_path / "u"
    p = _cli("--waypoints", str(task), "--family", "353", "--fes", "200", "--no-animation",
             "--out", str(out), "--quiet")  # fmt: skip
    assert p.returncode == 0, p.stderr
    route = json.loads((out / "report.json").read_text())["route"]
    assert [s["segment"] for s in route["segments"]] == [5] and route["n_added"] >= 1
    _csv_clear_and_ordered(ur5, task, out / "trajectory.csv")
