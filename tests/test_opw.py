"""Analytic OPW IK of the IRB 2600: all 8 solutions, vectorised, cross-checked with the DH FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner._io import robots_dir
from planner.errors import IKError, InputError
from planner.kinematics.dh import load_dh
from planner.kinematics.irb2600 import ABB_LOWER, ABB_UPPER, PAPER_LOWER, PAPER_UPPER
from planner.kinematics.opw import (
    in_limits,
    irb2600_ik_abb,
    irb2600_ik_paper,
    nearest_solution,
    opw_fk,
    opw_ik,
    select_branch,
    shift_into_limits,
)

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

IRB = robots_dir() / "irb2600"
ABB = load_dh(IRB / "abb.dh.toml")
PAPER = load_dh(IRB / "paper.dh.toml")
TABLE8 = np.array(tomllib.loads((IRB / "paper_case.toml").read_text())["table8"]["joints_rad"])


def angle_diff(a, b):
    return np.abs(np.angle(np.exp(1j * (a - b))))


def test_opw_fk_matches_dh_table():
    Q = np.random.default_rng(0).uniform(-math.pi, math.pi, (1000, 6))
    np.testing.assert_allclose(opw_fk(Q), ABB.fk(Q), atol=1e-12)


def test_1000_random_poses_return_generating_configuration():
    rng = np.random.default_rng(11)
    Q = rng.uniform(ABB_LOWER, ABB_UPPER, (1000, 6))
    T = ABB.fk(Q)
    S = irb2600_ik_abb(T)
    assert S.shape == (1000, 8, 6)
    d = angle_diff(S, Q[:, None, :]).max(axis=-1)  # (1000, 8); NaN for missing branches
    assert np.all(np.nanmin(d, axis=1) < 1e-8)
    # every branch that exists is an exact solution
    ok = ~np.isnan(S).any(axis=-1)
    assert ok.sum() >= 4 * 1000
    T_all = ABB.fk(S[ok])
    T_ref = np.broadcast_to(T[:, None], (1000, 8, 4, 4))[ok]
    assert np.abs(T_all - T_ref).max() < 1e-9


def test_paper_poses_give_table8_exactly():
    T = PAPER.fk(TABLE8)
    S = irb2600_ik_paper(T)
    assert S.shape == (4, 8, 6)
    q = nearest_solution(S, TABLE8)
    np.testing.assert_allclose(q, TABLE8, atol=1e-8)
    # all solutions reproduce the paper poses
    ok = ~np.isnan(S).any(axis=-1)
    assert np.abs(PAPER.fk(S[ok]) - np.broadcast_to(T[:, None], (4, 8, 4, 4))[ok]).max() < 1e-9


def test_select_branch_gives_one_configuration_for_the_paper_points():
    S = irb2600_ik_paper(PAPER.fk(TABLE8))
    k, q = select_branch(S, PAPER_LOWER, PAPER_UPPER)
    assert 0 <= k < 8 and q.shape == (4, 6)
    assert in_limits(q, PAPER_LOWER, PAPER_UPPER).all()
    np.testing.assert_allclose(PAPER.fk(q), PAPER.fk(TABLE8), atol=1e-9)
    # with the table's first row as reference, the chosen branch is Table 8's (elbow branch
    # aside, see test_robot: the points sit at the elbow singularity)
    k, q = select_branch(S, PAPER_LOWER, PAPER_UPPER, q_ref=TABLE8[0])
    assert np.abs(q - TABLE8).max() < 2e-4


def test_unreachable_pose_is_all_nan_and_select_branch_raises():
    T = np.eye(4)
    T[:3, 3] = (5.0, 0.0, 0.0)
    S = opw_ik(T)
    assert S.shape == (8, 6) and np.isnan(S).all()
    with pytest.raises(IKError, match="no single arm configuration"):
        select_branch(S[None])


def test_shift_into_limits_and_nearest():
    lo, hi = np.radians([-400.0]), np.radians([400.0])
    q = np.array([[3.0]])
    np.testing.assert_allclose(
        shift_into_limits(q, lo, hi, ref=np.array([-3.0])), 3.0 - 2 * math.pi
    )
    one = (np.array([-1.0]), np.array([1.0]))
    np.testing.assert_allclose(shift_into_limits(np.array([[7.0]]), *one), 7.0 - 2 * math.pi)
    # no in-range equivalent: left as it is (and in_limits says so)
    assert shift_into_limits(np.array([[8.0]]), *one)[0, 0] == 8.0
    assert not in_limits(np.array([[8.0]]), *one)[0]
    S = np.array([[[0.0, 0.0], [np.nan, np.nan], [1.0, 1.0]]])
    np.testing.assert_array_equal(nearest_solution(S, np.array([0.9, 0.9])), [[1.0, 1.0]])


def test_bad_input():
    with pytest.raises(InputError, match=r"\(4, 4\) or \(m, 4, 4\).*\(3, 3\)"):
        opw_ik(np.eye(3))
    with pytest.raises(InputError, match="NaN"):
        opw_ik(np.full((4, 4), np.nan))
