"""The paper <-> ABB joint mapping of the IRB 2600, verified by FK; the real axis ranges."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import Robot
from planner._io import robots_dir
from planner.errors import InputError
from planner.kinematics.dh import load_dh
from planner.kinematics.irb2600 import (
    ABB_LOWER,
    ABB_UPPER,
    PAPER_LOWER,
    PAPER_UPPER,
    TOOL_PAPER_TO_ABB,
    abb_range_report,
    abb_to_paper,
    paper_to_abb,
    pose_abb_to_paper,
    pose_paper_to_abb,
    within_abb_ranges,
)

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

IRB = robots_dir() / "irb2600"
TABLE8 = np.array(tomllib.loads((IRB / "paper_case.toml").read_text())["table8"]["joints_rad"])


def test_mapping_verified_by_dh_fk_on_random_configurations():
    paper, abb = load_dh(IRB / "paper.dh.toml"), load_dh(IRB / "abb.dh.toml")
    Q = np.random.default_rng(1).uniform(-2 * math.pi, 2 * math.pi, (1000, 6))
    np.testing.assert_allclose(abb.fk(paper_to_abb(Q)), paper.fk(Q) @ TOOL_PAPER_TO_ABB, atol=1e-12)
    np.testing.assert_allclose(
        pose_abb_to_paper(pose_paper_to_abb(paper.fk(Q))), paper.fk(Q), atol=1e-15
    )


def test_mapping_verified_by_pinocchio_on_both_urdfs():
    rp, ra = Robot.load("irb2600-paper"), Robot.load("irb2600")
    Q = np.random.default_rng(2).uniform(PAPER_LOWER, PAPER_UPPER, (200, 6))
    np.testing.assert_allclose(
        ra.fk_batch(paper_to_abb(Q)), rp.fk_batch(Q) @ TOOL_PAPER_TO_ABB, atol=1e-12
    )


def test_mapping_formula_and_round_trip():
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(
        paper_to_abb(q), [0.1, 0.2 - math.pi / 2, 0.3, 0.4 + math.pi, -0.5, 0.6 - math.pi / 2]
    )
    Q = np.random.default_rng(3).normal(size=(5, 7, 6))
    np.testing.assert_allclose(abb_to_paper(paper_to_abb(Q)), Q, atol=1e-15)
    with pytest.raises(InputError, match="6 entries"):
        paper_to_abb(np.zeros(5))


def test_paper_ranges_are_the_mapped_real_ranges_and_match_the_dh_file():
    paper = load_dh(IRB / "paper.dh.toml")
    np.testing.assert_allclose(paper.lower, PAPER_LOWER, atol=1e-12)
    np.testing.assert_allclose(paper.upper, PAPER_UPPER, atol=1e-12)
    abb = load_dh(IRB / "abb.dh.toml")
    np.testing.assert_allclose(abb.lower, ABB_LOWER)
    np.testing.assert_allclose(abb.upper, ABB_UPPER)


def test_table8_within_real_ranges_and_report_names_offenders():
    assert within_abb_ranges(TABLE8).all()
    assert abb_range_report(TABLE8).violations == []
    q = TABLE8.copy()
    q[2, 1] = math.radians(250.0)  # A2 = 160 deg > 155
    q[3, 4] = math.radians(-130.0)  # A5 = 130 deg > 120
    ok = within_abb_ranges(q)
    np.testing.assert_array_equal(ok, [True, True, False, False])
    rep = abb_range_report(q)
    np.testing.assert_array_equal(rep.ok, ok)
    assert len(rep.violations) == 2
    assert "row 3 joint 2" in rep.violations[0] and "A2 160.000 deg" in rep.violations[0]
    assert "row 4 joint 5" in rep.violations[1] and "[-120, 120]" in rep.violations[1]
