"""DH table files: reading, SI conversion, validation, and the numpy FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner._io import robots_dir
from planner.errors import FileFormatError, InputError
from planner.kinematics.dh import load_dh, parse_dh

PAPER = robots_dir() / "irb2600" / "paper.dh.toml"
ABB = robots_dir() / "irb2600" / "abb.dh.toml"

HEADER = """
name = "t"
convention = "modified"
length_unit = "mm"
angle_unit = "deg"
base_link = "base_link"
tool_frame = "tool0"
"""


def joint(name="j1", **kw):
    fields = dict(
        alpha=0.0, a=0.0, d=100.0, theta_offset=0.0, lower=-90.0, upper=90.0, velocity=80.0
    )
    fields.update(kw)
    body = "\n".join(f"{k} = {v}" for k, v in fields.items() if v is not None)
    return f'\n[[joints]]\nname = "{name}"\n{body}\n'


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x, y, z):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def test_paper_table_is_table6_in_si():
    t = load_dh(PAPER)
    assert t.convention == "modified" and t.n == 6
    assert t.joint_names == [f"joint_{i}" for i in range(1, 7)]
    rows = [(j.alpha, j.a, j.d, j.theta_offset) for j in t.joints]
    expect = [
        (0, 0, 0.445, 0),
        (-90, 0.150, 0, 0),
        (0, -0.700, 0, 0),
        (90, -0.115, 0.795, 0),
        (-90, 0, 0, 0),
        (90, 0, 0.085, 0),
    ]
    for (al, a, d, off), (eal, ea, ed, eoff) in zip(rows, expect, strict=True):
        assert al == pytest.approx(math.radians(eal), abs=1e-15)
        assert (a, d, off) == pytest.approx((ea, ed, eoff), abs=1e-15)
    np.testing.assert_allclose(t.velocity, math.radians(80.0))
    assert t.acceleration is None and t.jerk is None
    # ranges derived from the real axis ranges through the mapping
    np.testing.assert_allclose(np.degrees(t.lower), [-180, -5, -180, -580, -120, -310])
    np.testing.assert_allclose(np.degrees(t.upper), [180, 245, 75, 220, 120, 490])


def test_abb_table_has_datasheet_values_and_assumed_limits():
    t = load_dh(ABB)
    np.testing.assert_allclose(np.degrees(t.lower), [-180, -95, -180, -400, -120, -400])
    np.testing.assert_allclose(np.degrees(t.upper), [180, 155, 75, 400, 120, 400])
    np.testing.assert_allclose(np.degrees(t.velocity), [175, 175, 175, 360, 360, 500])
    assert t.acceleration is not None and t.jerk is not None
    assert np.all(t.jerk > t.acceleration)
    assert "ASSUMPTION" in ABB.read_text()


def test_fk_is_vectorised_and_matches_explicit_product_modified():
    t = load_dh(ABB)
    rng = np.random.default_rng(0)
    Q = rng.uniform(-3, 3, (2, 3, 6))
    T = t.fk(Q)
    assert T.shape == (2, 3, 4, 4)
    for idx in np.ndindex(2, 3):
        M = np.eye(4)
        for j, qi in zip(t.joints, Q[idx], strict=True):
            M = (
                M
                @ rot_x(j.alpha)
                @ trans(j.a, 0, 0)
                @ rot_z(qi + j.theta_offset)
                @ trans(0, 0, j.d)
            )
        np.testing.assert_allclose(T[idx], M, atol=1e-14)


def test_standard_convention_matches_explicit_product():
    text = (
        HEADER.replace("modified", "standard")
        + joint("a", alpha=90, a=50, d=300, theta_offset=30)
        + joint("b", alpha=-45, a=400, d=20, theta_offset=-60)
    )
    t = parse_dh(text)
    q = np.array([0.3, -1.1])
    M = np.eye(4)
    for j, qi in zip(t.joints, q, strict=True):
        M = M @ rot_z(qi + j.theta_offset) @ trans(0, 0, j.d) @ trans(j.a, 0, 0) @ rot_x(j.alpha)
    np.testing.assert_allclose(t.fk(q), M, atol=1e-14)
    assert t.joints[0].theta_offset == pytest.approx(math.radians(30))


def test_fk_rejects_wrong_length():
    with pytest.raises(InputError, match=r"6 joint values.*\(5,\)"):
        load_dh(PAPER).fk(np.zeros(5))


@pytest.mark.parametrize(
    "text, pattern",
    [
        (HEADER.replace('convention = "modified"\n', "") + joint(), "convention"),
        (HEADER + joint(d=None), r"joint 1 \('j1'\): missing field 'd'"),
        (HEADER.replace('"mm"', '"inch"') + joint(), r"length_unit = 'inch'"),
        (HEADER.replace('"deg"', '"grad"') + joint(), r"angle_unit = 'grad'"),
        (HEADER.replace('"modified"', '"craig"') + joint(), r"convention = 'craig'"),
        (HEADER + joint(a="nan"), r"a = nan is not finite"),
        (HEADER + joint(d="inf"), r"d = inf is not finite"),
        (HEADER + joint(a='"12"'), r"a must be a number, got '12'"),
        (HEADER + joint(a="true"), r"a must be a number, got True"),
        (HEADER + joint(lower=10, upper=-10), r"lower = 10 must be smaller than upper = -10"),
        (HEADER + joint(d=2e6), r"d = 2000000.0 is out of range"),
        (HEADER + joint(velocity=-1), r"velocity = -1 must be > 0"),
        (HEADER + joint(colour=1), r"unknown field\(s\) \['colour'\]"),
        (HEADER + joint("x") + joint("x"), r"duplicate joint name 'x'"),
        (HEADER + joint("x", acceleration=10) + joint("y"), r"acceleration.*missing for \['y'\]"),
        (HEADER, r"missing \[\[joints\]\]"),
        (HEADER + "joints = 3\n", "array of tables"),
        ("name = ", "not valid TOML"),
        (HEADER + "".join(joint(f"j{i}") for i in range(65)), r"65 joints given; expected 1..64"),
        (HEADER.replace('"tool0"', '"j1"') + joint(), "must differ"),
    ],
)
def test_bad_dh_text_names_the_problem(text, pattern):
    with pytest.raises(FileFormatError, match=pattern):
        parse_dh(text)


def test_bad_file_names_the_file(tmp_path):
    p = tmp_path / "bad.dh.toml"
    p.write_text(HEADER + joint(alpha="nan"))
    with pytest.raises(FileFormatError, match=r"bad\.dh\.toml.*alpha = nan"):
        load_dh(p)
    big = tmp_path / "big.toml"
    big.write_text("#" * 1_000_001)
    with pytest.raises(FileFormatError, match="larger than"):
        load_dh(big)


def test_si_conversion_of_rad_and_m():
    text = HEADER.replace('"mm"', '"m"').replace('"deg"', '"rad"') + joint(
        d=0.5, lower=-1.5, upper=2.0, velocity=3.0, acceleration=4.0, jerk=5.0
    )
    t = parse_dh(text)
    j = t.joints[0]
    assert (j.d, j.lower, j.upper, j.velocity, j.acceleration, j.jerk) == (
        0.5,
        -1.5,
        2.0,
        3.0,
        4.0,
        5.0,
    )
