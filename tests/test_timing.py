"""The timing problem: penalty, reference optimum, both synchronisations, the paper's case."""

from __future__ import annotations

import numpy as np
import pytest

from planner._io import robots_dir
from planner.constraints.limits import JointLimits, check_feasibility
from planner.errors import InfeasibleError, InputError
from planner.timing import (
    INVALID_VALUE,
    CoupledTimingProblem,
    JointTimingProblem,
    manual_baseline,
    per_joint_optima,
    reference_optimum,
    solve_or_raise,
    synchronize_max,
)
from planner.trajectory.poly353 import Trajectory353

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

V80 = np.deg2rad(80.0)


@pytest.fixture(scope="module")
def case():
    with open(robots_dir() / "irb2600" / "paper_case.toml", "rb") as fh:
        data = tomllib.load(fh)
    w = np.array(data["table8"]["joints_rad"], dtype=float)  # (4, 6)
    lim = JointLimits.uniform(6, velocity=np.deg2rad(data["limits"]["velocity_deg_s"]))
    return data, w, lim


@pytest.fixture(scope="module")
def optima(case):
    _, w, lim = case
    return per_joint_optima(w, lim)


def _sampled_max_speed(w, d):
    tr = Trajectory353(w, d)
    _, _, qd, _, _ = tr.sample(dt=tr.duration / 20_000)
    return np.abs(qd).max(axis=0)


def test_joint1_reference_optimum_matches_paper(case, optima):
    data, w, lim = case
    r = optima[0]
    assert r.feasible
    # the paper's best TFHO run (Table 9) is 4.129682 s; the global optimum is about 4.1295 s
    assert r.total_s == pytest.approx(4.13, abs=0.005)
    assert r.total_s <= data["table9"]["TFHO"]["best"] + 1e-9
    # feasible by the exact check and by an independent dense sampling
    p = JointTimingProblem(w[:, 0], lim.subset(0))
    assert p.is_feasible(r.durations[None])[0]
    assert _sampled_max_speed(w[:, 0], r.durations)[0] <= V80
    assert p(r.durations[None])[0] == pytest.approx(r.total_s)
    # the optimum is on the boundary: 0.1 % shorter is infeasible
    assert not p.is_feasible(0.999 * r.durations[None])[0]


def test_reference_not_worse_than_a_fine_grid(case, optima):
    _, w, lim = case
    p = JointTimingProblem(w[:, 0], lim.subset(0))
    axis = np.linspace(0.1, 4.0, 60)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    f = p(grid)
    assert optima[0].total_s <= f.min() + 1e-12


def test_paper_table10_rows_are_feasible_and_not_better_than_optima(case, optima):
    data, w, lim = case
    t10 = np.array(data["table10"]["durations_s"])
    rep = check_feasibility(w, t10[None], lim)  # per-joint durations (1, 6, 3)
    assert rep.feasible[0]
    for j in range(6):
        assert optima[j].total_s <= t10[j].sum() + 1e-9
    # joints 3 and 5 barely move: their optimum is the lower corner of the box
    for j in (2, 4):
        np.testing.assert_allclose(optima[j].durations, [0.1, 0.1, 0.1])
    assert optima[5].total_s == pytest.approx(9.88, abs=0.005)


def test_max_synchronisation_and_coupled(case, optima):
    _, w, lim = case
    per_joint = np.array([r.durations for r in optima])
    sync = synchronize_max(per_joint, w, lim)
    assert sync.total_s == pytest.approx(9.88, abs=0.005)
    np.testing.assert_allclose(sync.durations, per_joint.max(axis=0))
    assert sync.report.peaks.qd.shape == (1, 6)
    assert sync.feasible == bool(np.all(sync.report.peaks.qd <= V80))
    coupled = CoupledTimingProblem(w, lim)
    assert coupled.bounds.shape == (3, 2)
    c = reference_optimum(coupled)
    assert c.feasible
    assert c.total_s <= sync.total_s + 1e-6
    # no shared timing can beat the slowest joint alone
    assert c.total_s >= max(r.total_s for r in optima) - 1e-6
    assert coupled.is_feasible(c.durations[None])[0]
    assert np.all(_sampled_max_speed(w, c.durations) <= V80)


def test_manual_baseline(case):
    _, w, lim = case
    m = manual_baseline(w, lim)
    assert m.total_s == 12.0 and m.feasible
    np.testing.assert_array_equal(m.durations, [4.0, 4.0, 4.0])


def test_objective_shape_penalty_and_grading(case):
    _, w, lim = case
    p = JointTimingProblem(w[:, 0], lim.subset(0))
    x = np.array(
        [[4.0, 4.0, 4.0], [0.1, 0.1, 0.1], [0.2, 0.2, 0.2], [np.nan, 1.0, 1.0], [-1.0, 1, 1]]
    )
    f = p(x)
    assert f.shape == (5,) and np.all(np.isfinite(f))
    assert f[0] == pytest.approx(12.0)
    assert f[1] > 1e3 and f[2] > 1e3  # infeasible: above any feasible total
    assert f[2] < f[1]  # graded: less violation, lower value
    assert f[3] == INVALID_VALUE and f[4] == INVALID_VALUE
    # along a ray toward feasibility the penalised value decreases monotonically
    ray = np.linspace(0.2, 0.95, 20)[:, None] * np.array([[1.0, 1.2, 1.9]])
    assert np.all(np.diff(p(ray)) < 0)
    # outside the box: penalised too
    assert p(np.array([[5.0, 4.0, 4.0]]))[0] > 1e3
    with pytest.raises(InputError, match="shape"):
        p(np.ones((3, 2)))


def test_infeasible_box_is_reported_never_returned(case):
    _, w, _ = case
    slow = JointLimits.uniform(1, velocity=0.01)
    p = JointTimingProblem(w[:, 0], slow)
    r = reference_optimum(p)
    assert not r.feasible
    assert np.all(np.isnan(r.durations)) and np.isnan(r.total_s)
    assert r.min_violation > 0
    # the least-violating point is the slowest corner region, and it is indeed infeasible
    assert not p.is_feasible(r.least_violating[None])[0]
    assert p.violation(r.least_violating[None])[0] == pytest.approx(r.min_violation)
    with pytest.raises(InfeasibleError, match="violation"):
        solve_or_raise(p)


def test_coupled_with_acceleration_and_jerk_limits():
    w = np.array([[0.0, 0.2], [0.6, -0.3], [1.2, 0.4], [1.5, 0.1]])
    lim = JointLimits(velocity=[1.0, 1.0], acceleration=[2.0, 2.0], jerk=[8.0, 8.0])
    p = CoupledTimingProblem(w, lim)
    r = solve_or_raise(p)
    rep = check_feasibility(w, r.durations[None], lim)
    assert rep.feasible[0]
    # some limit is active at the optimum
    pk = rep.peaks
    ratios = np.concatenate([pk.qd[0] / 1.0, pk.qdd[0] / 2.0, pk.qddd[0] / 8.0])
    assert ratios.max() == pytest.approx(1.0, abs=1e-6)


def test_bad_problem_inputs():
    lim = JointLimits.uniform(1, velocity=1.0)
    with pytest.raises(InputError, match="box"):
        JointTimingProblem([0, 1, 2, 3], lim, box=(0.0, 4.0))
    with pytest.raises(InputError, match="at least 2 rows"):
        JointTimingProblem([0.5], lim)  # one waypoint is no motion
    with pytest.raises(InputError, match="shape"):
        JointTimingProblem([[0, 1], [2, 3]], lim)  # two joints for a one-joint problem
    with pytest.raises(InputError, match="joints"):
        CoupledTimingProblem(np.zeros((4, 2)), lim)
    with pytest.raises(InputError, match=r"-2\.0"):
        synchronize_max(np.array([[1.0, -2.0, 1.0]]), np.zeros((4, 1)), lim)
    with pytest.raises(InputError, match="nan"):
        manual_baseline(np.zeros((4, 1)), lim, durations=(4.0, np.nan, 4.0))
