"""Conformance of every class that claims a declared contract (planner.trajectory.protocols,
planner.timing.protocols) and of the family registry and PlanSettings.

Values are checked against independent numbers: knots against the waypoints they must hit,
segment durations against the knots, piece samples against the trajectory's own evaluate at
the same instants (a different code path: the batch's vectorised kernels), exact peaks against a
dense sampling.
"""

import dataclasses
import math

import numpy as np
import pytest

from planner.case.settings import DEFAULTS, PlanSettings
from planner.constraints.limits import JointLimits
from planner.errors import InputError
from planner.families import (
    FAMILIES,
    FAMILY_NAMES,
    JERK_LIMITED,
    METHOD_CHOICES,
    POLYNOMIAL,
    family,
    resolve_family,
)
from planner.timing import DurationProblem
from planner.timing.knot_states import KnotStateProblem
from planner.timing.protocols import TimingProblem
from planner.trajectory.batch import PolyBatch
from planner.trajectory.jerk_limited import JerkLimitedTrajectory, TrajectoryBatch
from planner.trajectory.piecewise import PolyTrajectory
from planner.trajectory.poly353 import Trajectory353
from planner.trajectory.protocols import CandidateBatch, Trajectory
from planner.trajectory.scaled import TimeScaledTrajectory

W4 = np.array([[0.0, 0.2, -0.1], [0.5, -0.3, 0.4], [1.0, 0.1, 0.2], [0.6, 0.6, -0.5]])
W6 = np.array([[0.0, 0.0], [0.4, 0.3], [0.9, -0.2], [0.5, 0.1], [0.2, 0.5], [0.0, 0.0]])
LIM4 = JointLimits.uniform(3, velocity=2.0, acceleration=6.0, jerk=40.0)


def _trajectories():
    d3 = np.array([0.8, 1.1, 0.9])
    kv = np.array([[0.4, -0.3, 0.2], [0.1, 0.3, -0.2]])
    ka = np.zeros((2, 3))
    jl = JerkLimitedTrajectory(W4, kv, ka, np.full(3, 2.0), np.full(3, 6.0), np.full(3, 40.0))
    return {
        "Trajectory353": Trajectory353(W4, d3),
        "PolyTrajectory(N=4)": PolyTrajectory(W4, d3),
        "PolyTrajectory(N=6)": PolyTrajectory(W6, np.array([0.7, 0.9, 0.6, 0.8, 0.5])),
        "JerkLimitedTrajectory": jl,
        "TimeScaledTrajectory": TimeScaledTrajectory(jl, 1.3),
    }


@pytest.mark.parametrize("name", list(_trajectories()))
def test_trajectory_protocol(name):
    tr = _trajectories()[name]
    assert isinstance(tr, Trajectory)
    W = np.asarray(tr.waypoints)
    N, n = W.shape
    assert (tr.n_waypoints, tr.n_joints) == (N, n)
    kn = np.asarray(tr.knots)
    sd = np.asarray(tr.segment_durations)
    assert kn.shape == (N,) and sd.shape == (N - 1,)
    np.testing.assert_allclose(sd, np.diff(kn), rtol=0, atol=1e-12)
    assert math.isclose(float(sd.sum()), tr.duration, rel_tol=1e-12)
    np.testing.assert_allclose(tr.evaluate(kn, 0), W, atol=1e-9)  # the waypoints are hit
    s = tr.sample(0.002)
    assert np.all(np.isin(np.round(kn, 9), np.round(s.t, 9)))  # every knot in the grid
    pk = tr.peaks()
    dense = np.abs(s.qd).max(axis=0)
    assert np.all(pk.qd >= dense - 1e-9)  # exact peaks are never below a dense sampling
    assert np.all(pk.qd <= dense * 1.001 + 1e-6)  # ... and a 2 ms grid gets within 0.1 %


def test_old_duration_names_are_aliases():
    d3 = np.array([0.8, 1.1, 0.9])
    np.testing.assert_array_equal(PolyTrajectory(W4, d3).durations, d3)
    np.testing.assert_array_equal(Trajectory353(W4, d3).durations, np.tile(d3, (3, 1)))
    np.testing.assert_array_equal(Trajectory353(W4, d3).segment_durations, d3)


def _batches():
    D = np.array([[0.8, 1.1, 0.9], [1.0, 0.7, 1.2]])
    trs = [PolyTrajectory(W4, d) for d in D]
    return {
        "PolyBatch": (PolyBatch(W4, D), trs),
        "TrajectoryBatch": (TrajectoryBatch(trs), trs),
    }


@pytest.mark.parametrize("name", list(_batches()))
def test_candidate_batch_protocol(name):
    batch, trs = _batches()[name]
    assert isinstance(batch, CandidateBatch)
    assert (batch.m, batch.n, batch.n_pieces) == (2, 3, 3)
    np.testing.assert_allclose(batch.totals, [t.duration for t in trs], rtol=1e-12)
    ps = batch.piece_samples(5)
    assert ps.t.shape == (2, 3, 5) and ps.q.shape == (2, 3, 5, 3)
    for i, tr in enumerate(trs):
        flat = ps.t[i].ravel()
        np.testing.assert_allclose(ps.q[i].reshape(-1, 3), tr.evaluate(flat, 0), atol=1e-9)
        np.testing.assert_allclose(ps.qd[i].reshape(-1, 3), tr.evaluate(flat, 1), atol=1e-8)
    t, q, qd = batch.piece_points(np.array([0, 1]), np.array([2, 0]), np.array([0.25, 0.5]))
    np.testing.assert_allclose(q[0], trs[0].evaluate([t[0]], 0)[0], atol=1e-9)
    np.testing.assert_allclose(qd[1], trs[1].evaluate([t[1]], 1)[0], atol=1e-8)
    pk = batch.peaks(frozenset({"qd"}))
    for i, tr in enumerate(trs):
        np.testing.assert_allclose(pk.qd[i], np.abs(tr.sample(0.0005).qd).max(axis=0),
                                   rtol=1e-4)  # fmt: skip


def test_timing_problem_protocol():
    probs = [
        POLYNOMIAL.problem(W4, LIM4, np.tile([0.1, 4.0], (3, 1))),
        JERK_LIMITED.problem(W4, LIM4),
    ]
    assert isinstance(probs[0], DurationProblem) and isinstance(probs[1], KnotStateProblem)
    rng = np.random.default_rng(0)
    for p in probs:
        assert isinstance(p, TimingProblem)
        assert p.bounds.shape == (p.dim, 2)
        lo, hi = p.bounds[:, 0], p.bounds[:, 1]
        X = lo + (hi - lo) * rng.random((7, p.dim))
        f, v, ok = p(X), p.violation(X), p.is_feasible(X)
        assert f.shape == v.shape == ok.shape == (7,)
        assert np.all(np.isfinite(f))
        np.testing.assert_array_equal(ok, v <= 0.0)
    # the polynomial problem's decision is the durations: its trajectory takes them as they are
    d = np.array([1.0, 1.5, 1.2])
    tr = POLYNOMIAL.trajectory(probs[0], d)
    assert isinstance(tr, Trajectory)
    np.testing.assert_allclose(tr.segment_durations, d)
    # the rest states are always admissible: the jerk-limited trajectory stops at every knot
    jl = JERK_LIMITED.trajectory(probs[1], np.zeros(probs[1].dim))
    np.testing.assert_allclose(jl.evaluate(jl.knots[1:-1], 1), 0.0, atol=1e-9)
    assert isinstance(JERK_LIMITED.batch(probs[1], np.zeros((2, probs[1].dim))), CandidateBatch)


def test_family_registry():
    assert METHOD_CHOICES == ("auto", *FAMILY_NAMES) == ("auto", "353", "jerk-limited")
    for spelling in ("353", "poly", "polynomial", "synchronized_coupled"):
        assert family(spelling) is POLYNOMIAL
    for spelling in ("jerk-limited", "jerk_limited", "ruckig"):
        assert family(spelling) is JERK_LIMITED
    with pytest.raises(InputError, match="unknown trajectory family 'cubic'; valid: 353"):
        family("cubic")
    no_aj = JointLimits.uniform(3, velocity=2.0)
    assert resolve_family("auto", LIM4) is JERK_LIMITED
    assert resolve_family("auto", no_aj) is POLYNOMIAL
    assert resolve_family(None, no_aj) is POLYNOMIAL
    assert resolve_family("353", LIM4) is POLYNOMIAL
    assert JERK_LIMITED.missing(no_aj) == ["acceleration", "jerk"]
    assert len({f.key for f in FAMILIES}) == len(FAMILIES)
    from planner.case.waypoints import METHODS

    assert tuple(METHODS) == METHOD_CHOICES


def test_plan_settings():
    assert DEFAULTS == PlanSettings()
    s = PlanSettings.from_kwargs(max_fes=600, runs=0)
    assert (s.max_fes, s.runs, s.algorithm) == (600, 0, "tfho")
    with pytest.raises(InputError, match="unknown plan setting 'max_fe'"):
        PlanSettings.from_kwargs(max_fe=600)
    with pytest.raises(InputError, match="max_fes must be an integer >= 1"):
        DEFAULTS.replace(max_fes=0)
    with pytest.raises(InputError, match="method must be one of auto, 353, jerk-limited"):
        DEFAULTS.replace(method="cubic")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.max_fes = 1  # type: ignore[misc]
    # the batch and the suite read their defaults from PlanSettings
    from planner.case.batch import BatchSettings
    from planner.case.compare import SuiteSettings

    for cls in (BatchSettings, SuiteSettings):
        b = cls()
        for f in ("algorithm", "max_fes", "pop_size", "seed", "objective"):
            assert getattr(b, f) == getattr(DEFAULTS, f)
        assert isinstance(b.plan_settings(), PlanSettings)
