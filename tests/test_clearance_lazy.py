"""The clearance inside the search, fast: convex-hull bounds before coal's mesh distances, the
path cache, the constraint restricted to pieces (lazy constraint generation) and the UR5 task
whose fastest jerk-limited plan breaks the margin.

Distances the tests rely on come from an INDEPENDENT dense oracle: Pinocchio's
``computeDistances`` on the robot's own collision meshes with a coal sphere built here from the
task file's numbers, every 1 ms plus two cubic-Hermite points between samples (positions from
the samples' positions and velocities).
"""

from __future__ import annotations

import math

import numpy as np
from coal_oracle import SphereOracle

from planner import Robot
from planner._io import REPO_ROOT
from planner.case import case_from_spec, load_waypoints
from planner.constraints.clearance import ClearanceLimit
from planner.kinematics.collision import CollisionChecker, Obstacle
from planner.timing.knot_states import plan_jerk_limited
from planner.trajectory.batch import PolyBatch

UR5_TASK = REPO_ROOT / "robots" / "tasks" / "ur5_obstacle.toml"


def test_hull_tier_is_a_lower_bound_and_exact_where_asked():
    robot = Robot.load("ur5")
    ch = CollisionChecker(
        robot,
        [Obstacle.sphere("ball", 0.05, (0.2855, 0.0595, 0.9542)),
         Obstacle.box("crate", (0.3, 0.3, 0.3), (0.5, -0.3, 0.3))],
        margin=0.03,
    )  # fmt: skip
    Q = np.random.default_rng(1).uniform(robot.lower, robot.upper, (150, 6))
    full = ch.min_distance(Q)  # no cutoff: coal on the meshes, as before
    for cutoff, exact_cutoff in ((0.1, None), (0.1, 0.0), (0.0, None)):
        md = ch.min_distance(Q, cutoff=cutoff, exact_cutoff=exact_cutoff)
        assert np.all(md.clearance <= full.clearance + 1e-9)  # a bound, never above
        np.testing.assert_allclose(md.clearance[md.exact], full.clearance[md.exact], atol=1e-9)
        need = full.clearance < (cutoff if exact_cutoff is None else exact_cutoff)
        assert np.all(md.exact[need])
    assert ch.calls["hull"] > 0


def test_path_cache_and_restricted_pieces():
    case = case_from_spec(Robot.load("ur5"), load_waypoints(UR5_TASK))
    clr = ClearanceLimit(case.checker)
    d = np.array([[1.0106, 1.0354, 0.3147, 1.1383, 1.0542], [0.8, 1.2, 0.5, 1.0, 1.3]])
    ev = clr.evaluate(PolyBatch(case.waypoints, d))
    n0 = clr.stats["evaluated"]
    ev2 = clr.evaluate(PolyBatch(case.waypoints, d * 1.7))  # same paths, slower
    assert clr.stats["evaluated"] == n0 and clr.stats["cached"] >= 2
    np.testing.assert_array_equal(ev.clearance, ev2.clearance)
    np.testing.assert_allclose(ev2.closest_time, ev.closest_time * 1.7, rtol=1e-12)
    # restricted to the piece of the closest approach: the same clearance there, the other
    # pieces unchecked
    p = int(np.argmin(ev.piece_sample[0]))
    ev_r = clr.restricted([p]).evaluate(PolyBatch(case.waypoints, d[:1]))
    assert math.isclose(ev_r.piece_sample[0, p], ev.piece_sample[0, p], abs_tol=1e-9)
    assert np.all(np.isinf(np.delete(ev_r.piece_sample[0], p)))


def test_ur5_obstacle_fast_plan_collides_constrained_plan_is_clear():
    robot = Robot.load("ur5")
    case = case_from_spec(robot, load_waypoints(UR5_TASK))
    oracle = SphereOracle(robot, UR5_TASK)
    free = plan_jerk_limited(case.waypoints, case.limits)
    # the fast plan breaks the 30 mm margin
    assert oracle.along(free.trajectory, 1e-3, hermite=True) < oracle.margin - 5e-3
    steps = []
    plan = plan_jerk_limited(
        case.waypoints, case.limits, constraints=[ClearanceLimit(case.checker)],
        progress=lambda phase, k: steps.append(phase),
    )  # fmt: skip
    assert oracle.along(plan.trajectory, 1e-3, hermite=True) >= oracle.margin
    assert plan.total_s <= 1.10 * free.total_s  # knot states bend it away: within 10 %
    assert steps and set(steps) == {"clearance"}  # one progress step per lazy round
    assert any("lazily" in n for n in plan.notes)
