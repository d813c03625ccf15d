"""Every file the planner reads, fed malformed, truncated, wrong-unit, huge and empty variants.

Files: DH TOML (:func:`planner.kinematics.dh.load_dh`), URDF (:meth:`planner.Robot.from_urdf`),
waypoint TOML (:func:`planner.case.waypoints.load_waypoints`) and trajectory CSV
(:func:`planner.viz.animation.read_trajectory_csv`). Contract: only :mod:`planner.errors`
exceptions come out, each with a message naming the problem; the command line exits 2 with one
line on stderr and no traceback. Untrusted URDFs (entity bombs, external entities) are refused
before any XML library sees them; absurd sizes are refused before any per-joint work.

"Refused before parsing" is made observable without timing: the TOML parser of the module under
test is wrapped by a spy that fails the test if it is handed an oversized text, and the URDF
parsers (Pinocchio, the stdlib XML parser) are wrapped likewise for hostile URDFs.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner import Robot
from planner._io import robots_dir
from planner.cli import main
from planner.errors import FileFormatError, InputError, PlannerError
from planner.kinematics import dh as dh_mod
from planner.kinematics import robot as robot_mod
from planner.kinematics.dh import load_dh, parse_dh

IRB = robots_dir() / "irb2600"
DH_TEXT = (IRB / "paper.dh.toml").read_text(encoding="utf-8")
URDF_TEXT = (IRB / "irb2600_paper.urdf").read_text(encoding="utf-8")
WAYPOINT_TEXT = (robots_dir() / "examples" / "ur5_waypoints.toml").read_text(encoding="utf-8")

HYP = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _write(tmp: Path, name: str, data: str | bytes) -> Path:
    p = tmp / name
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        p.write_text(data, encoding="utf-8")
    return p


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    assert "Traceback" not in err
    return lines[0]


def _cli(argv: list[str], capfd) -> tuple[int, str]:
    """Run the CLI in this process; return (exit code, the single stderr line)."""
    capfd.readouterr()
    try:
        code = main(argv)
    except Exception as exc:  # the dispatcher let it through: a traceback for the user
        pytest.fail(f"{type(exc).__name__} escaped the CLI: {str(exc)[:200]}", pytrace=False)
    err = capfd.readouterr().err
    return code, (_one_error_line(err) if code else err)


def _cli_subprocess(argv: list[str], cwd: Path) -> tuple[int, str]:
    r = subprocess.run(
        [sys.executable, "-m", "planner", *argv],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )
    return r.returncode, r.stderr


def _expect(exc_type: type, pattern: str, fn, *args, **kwargs) -> None:
    """``pytest.raises`` that reports an escaping exception in one line.

    (A RecursionError's thousand-frame traceback takes pytest many seconds to format.)
    """
    try:
        with pytest.raises(exc_type, match=pattern):
            fn(*args, **kwargs)
    except (RecursionError, UnicodeDecodeError, MemoryError) as exc:
        pytest.fail(
            f"{type(exc).__name__} escaped instead of {exc_type.__name__}: {str(exc)[:200]}",
            pytrace=False,
        )


class _ParseSpy:
    """Wraps a parser function; fails loudly if it is handed text larger than ``limit``."""

    def __init__(self, real, limit: int) -> None:
        self.real, self.limit, self.calls = real, limit, 0

    def __call__(self, text, *args, **kwargs):
        self.calls += 1
        if len(text) > self.limit:
            raise AssertionError(f"parser was handed {len(text)} characters before a size check")
        return self.real(text, *args, **kwargs)


# ==================================================================================== DH TOML
def _dh_variants() -> list[tuple[str, str | bytes, str]]:
    """(label, file content, regex the message must match)."""
    half = DH_TEXT[: len(DH_TEXT) // 2]
    return [
        ("empty", "", r"missing top-level field 'name'"),
        ("whitespace", "  \n\n\t\n", r"missing top-level field 'name'"),
        ("truncated mid-table", half, r"missing|not valid TOML"),
        (
            "truncated mid-line",
            DH_TEXT[: DH_TEXT.index("d = 445.0") + 5],
            r"missing field 'theta_offset'",
        ),
        ("truncated in a string", DH_TEXT[: DH_TEXT.index('"joint_1"') + 4], r"not valid TOML"),
        ("binary", b"\xff\xfe\x00\x01garbage\x00", r"not UTF-8"),
        ("utf-16", DH_TEXT.encode("utf-16"), r"not UTF-8"),
        ("NUL byte", DH_TEXT.replace("d = 445.0", "d = 4\x0045.0"), r"not valid TOML"),
        ("not TOML", "<robot/>", r"not valid TOML"),
        ("5000-digit int", DH_TEXT.replace("d = 445.0", "d = " + "9" * 5000), r"not valid TOML"),
        ("deep nesting", "x = " + "{a = " * 5000 + "1" + "}" * 5000, r"nested too deeply"),
        ("NaN", DH_TEXT.replace("d = 445.0", "d = nan"), r"d = nan is not finite"),
        ("inf", DH_TEXT.replace("d = 445.0", "d = -inf"), r"d = -inf is not finite"),
        ("string number", DH_TEXT.replace("d = 445.0", 'd = "445"'), r"d must be a number"),
        ("bool", DH_TEXT.replace("d = 445.0", "d = true"), r"d must be a number"),
        (
            "unknown unit",
            DH_TEXT.replace('length_unit = "mm"', 'length_unit = "in"'),
            r"length_unit = 'in' is not one of",
        ),
        (
            "typo field",
            DH_TEXT.replace("theta_offset = 0.0", "theta_ofset = 0.0", 1),
            r"unknown field\(s\) \['theta_ofset'\]",
        ),
        ("missing field", DH_TEXT.replace("velocity = 80.0", "", 1), r"missing field 'velocity'"),
        # wrong units: the paper's mm table labelled metres; degrees labelled radians
        (
            "mm labelled m",
            DH_TEXT.replace('length_unit = "mm"', 'length_unit = "m"'),
            r"d = 445.0 is out of range .*length_unit = 'm' right",
        ),
        (
            "deg labelled rad",
            DH_TEXT.replace('angle_unit = "deg"', 'angle_unit = "rad"'),
            r"is out of range .*angle_unit = 'rad' right",
        ),
        ("1e300 length", DH_TEXT.replace("d = 445.0", "d = 1e300"), r"d = 1e\+300 is out of range"),
        (
            "1e300 speed",
            DH_TEXT.replace("velocity = 80.0", "velocity = 1e300", 1),
            r"velocity = 1e\+300 is out of range",
        ),
        ("huge int", DH_TEXT.replace("d = 445.0", "d = 9" * 1 + "9" * 30), r"is out of range"),
        (
            "negative speed",
            DH_TEXT.replace("velocity = 80.0", "velocity = -80.0", 1),
            r"velocity = -80.0 must be > 0",
        ),
        (
            "lower > upper",
            DH_TEXT.replace("lower = -180.0", "lower = 200.0", 1),
            r"lower = 200.0 must be smaller than upper",
        ),
        ("no joints", DH_TEXT[: DH_TEXT.index("[[joints]]")], r"missing \[\[joints\]\]"),
        (
            "joints not tables",
            DH_TEXT[: DH_TEXT.index("[[joints]]")] + "joints = [1, 2]\n",
            r"array of tables",
        ),
    ]


@pytest.mark.parametrize("label,content,pattern", _dh_variants(), ids=lambda v: str(v)[:20])
def test_dh_file_variants_raise_file_format_error(tmp_path, label, content, pattern):
    p = _write(tmp_path, "robot.dh.toml", content)
    _expect(FileFormatError, pattern, load_dh, p)


def test_dh_valid_file_still_loads():
    table = load_dh(IRB / "paper.dh.toml")
    assert table.n == 6 and math.isclose(table.joints[0].d, 0.445)


@HYP
@given(data=st.data())
def test_dh_random_text_mutations_only_planner_errors(data):
    """Delete / insert / replace characters of a valid DH file: parses or FileFormatError."""
    text = DH_TEXT
    for _ in range(data.draw(st.integers(1, 4), label="n_mutations")):
        i = data.draw(st.integers(0, len(text)), label="pos")
        op = data.draw(st.sampled_from(["del", "ins", "rep", "cut"]), label="op")
        chunk = data.draw(st.text(min_size=1, max_size=6), label="chunk")
        if op == "del":
            text = text[:i] + text[i + len(chunk) :]
        elif op == "ins":
            text = text[:i] + chunk + text[i:]
        elif op == "rep":
            text = text[:i] + chunk + text[i + len(chunk) :]
        else:
            text = text[:i]
    try:
        table = parse_dh(text)
    except FileFormatError as exc:
        assert str(exc).strip()
    else:  # a mutation that leaves a valid table must give finite SI values
        assert 1 <= table.n <= dh_mod.MAX_JOINTS
        assert np.isfinite(table.fk(np.zeros(table.n))).all()


@HYP
@given(data=st.data())
def test_dh_random_byte_mutations_only_planner_errors(tmp_path, data):
    """Byte-level corruption of the file (invalid UTF-8 included): FileFormatError only."""
    raw = bytearray(DH_TEXT.encode("utf-8"))
    for _ in range(data.draw(st.integers(1, 6), label="n_flips")):
        i = data.draw(st.integers(0, len(raw) - 1), label="pos")
        raw[i] = data.draw(st.integers(0, 255), label="byte")
    p = tmp_path / "mutated.dh.toml"
    p.write_bytes(bytes(raw))
    try:
        load_dh(p)
    except FileFormatError as exc:
        assert str(exc).strip()


def test_dh_million_joints_refused_before_parsing(tmp_path, monkeypatch):
    """10^6 joints: refused on the file size, before TOML parsing or any per-joint work.

    The file is sparse (no disk space): a valid header, one joint, then a hole up to the size
    of a million joint tables. Reading it would be slow and the spy would fail the test.
    """
    spy = _ParseSpy(dh_mod.tomllib.loads, dh_mod.MAX_FILE_BYTES)
    monkeypatch.setattr(dh_mod.tomllib, "loads", spy)
    p = tmp_path / "million.dh.toml"
    one_joint = DH_TEXT[: DH_TEXT.index("[[joints]]", DH_TEXT.index("[[joints]]") + 1)]
    p.write_text(one_joint, encoding="utf-8")
    with p.open("r+b") as fh:
        fh.truncate(len(one_joint.encode()) * 1_000_000 // 8)
    with pytest.raises(FileFormatError, match=r"larger than"):
        load_dh(p)
    assert spy.calls == 0
    # the same text in memory is refused by parse_dh before TOML parsing too
    header = DH_TEXT[: DH_TEXT.index("[[joints]]")]
    with pytest.raises(FileFormatError, match=r"characters, more than allowed"):
        parse_dh(header + "[[joints]]\n" * 1_000_000)
    assert spy.calls == 0


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_endless_device_is_read_only_up_to_the_cap():
    """/dev/zero reports size 0 but never ends: the readers stop at their cap."""
    with pytest.raises(FileFormatError, match=r"larger than"):
        load_dh("/dev/zero")
    with pytest.raises(FileFormatError, match=r"larger than"):
        Robot.from_urdf("/dev/zero")


def test_dh_too_many_joints_refused_before_per_joint_checks():
    """90,000 empty joint tables (under the size cap): the count is refused first.

    Per-joint validation would complain about joint 1's missing fields; the message names the
    count instead, so no joint was looked at.
    """
    header = DH_TEXT[: DH_TEXT.index("[[joints]]")]
    with pytest.raises(FileFormatError, match=r"90000 joints given; expected 1\.\.64"):
        parse_dh(header + "[[joints]]\n" * 90_000)


# ==================================================================================== URDF
BOMB = """<?xml version="1.0"?>
<!DOCTYPE robot [
<!ENTITY l0 "lol">
{levels}
]>
<robot name="bomb&l{top};"><link name="base_link"/></robot>
"""


def _bomb(levels: int) -> str:
    lines = [f'<!ENTITY l{i} "{("&l" + str(i - 1) + ";") * 10}">' for i in range(1, levels + 1)]
    return BOMB.format(levels="\n".join(lines), top=levels)


def _xxe(uri: str) -> str:
    return (
        '<?xml version="1.0"?>\n'
        f'<!DOCTYPE robot [<!ENTITY x SYSTEM "{uri}">]>\n'
        '<robot name="r&x;"><link name="base_link"/></robot>\n'
    )


class _Listener:
    """A local TCP server that records whether anyone connected (an XXE fetch would)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.connections = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.connections += 1
            conn.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


@pytest.fixture
def parser_spies(monkeypatch):
    """Spies on every XML parser the URDF path could reach; counts their calls."""
    calls = {"pin": 0, "geom": 0, "etree": 0}

    def wrap(key, real):
        def f(*a, **k):
            calls[key] += 1
            return real(*a, **k)

        return f

    monkeypatch.setattr(
        robot_mod.pin, "buildModelFromXML", wrap("pin", robot_mod.pin.buildModelFromXML)
    )
    monkeypatch.setattr(
        robot_mod.pin,
        "buildGeomFromUrdfString",
        wrap("geom", robot_mod.pin.buildGeomFromUrdfString),
    )
    monkeypatch.setattr(robot_mod.ET, "fromstring", wrap("etree", robot_mod.ET.fromstring))
    return calls


@pytest.mark.parametrize("levels", [3, 10])
def test_urdf_entity_bomb_refused_before_any_parser(tmp_path, parser_spies, levels):
    p = _write(tmp_path, "bomb.urdf", _bomb(levels))
    with pytest.raises(FileFormatError, match=r"DOCTYPE or ENTITY declaration"):
        Robot.from_urdf(p)
    assert parser_spies == {"pin": 0, "geom": 0, "etree": 0}


def test_urdf_external_entities_refused_not_fetched(tmp_path, parser_spies):
    secret = _write(tmp_path, "secret.txt", "TOP-SECRET-MARKER")
    srv = _Listener()
    try:
        for uri in (secret.as_uri(), "file:///etc/passwd", f"http://127.0.0.1:{srv.port}/x"):
            p = _write(tmp_path, "xxe.urdf", _xxe(uri))
            with pytest.raises(FileFormatError, match=r"DOCTYPE or ENTITY") as exc:
                Robot.from_urdf(p)
            assert "TOP-SECRET-MARKER" not in str(exc.value)
            with pytest.raises(FileFormatError, match=r"DOCTYPE or ENTITY"):
                Robot.from_urdf_string(_xxe(uri))
    finally:
        srv.close()
    assert srv.connections == 0
    assert parser_spies == {"pin": 0, "geom": 0, "etree": 0}


def test_what_the_libraries_do_by_default_with_entities(tmp_path):
    """Why the planner refuses DOCTYPE itself: the libraries' defaults differ.

    * lxml (used by yourdfpy) EXPANDS internal entities by default: a 3-level bomb's robot name
      grows from 8 to 3,004 characters; external entities are not resolved (lxml >= 5 default
      ``resolve_entities="internal"``), so the local file is not read.
    * Pinocchio (urdfdom / tinyxml2) expands nothing: the name stays ``bomb&l3;``.
    Only small inputs are given to the libraries here.
    """
    import pinocchio as pin
    import yourdfpy

    bomb = _write(tmp_path, "bomb3.urdf", _bomb(3))
    urdf = yourdfpy.URDF.load(str(bomb), build_scene_graph=False, load_meshes=False)
    assert len(urdf.robot.name) == len("bomb") + 3 * 10**3
    assert pin.buildModelFromXML(bomb.read_text()).name == "bomb&l3;"

    secret = _write(tmp_path, "secret.txt", "TOP-SECRET-MARKER")
    xxe = _write(tmp_path, "xxe.urdf", _xxe(secret.as_uri()))
    from lxml import etree

    try:
        root = etree.parse(str(xxe), etree.XMLParser()).getroot()
        assert "TOP-SECRET-MARKER" not in (root.get("name") or "")
    except etree.XMLSyntaxError as exc:  # "Entity 'x' not defined": not resolved
        assert "TOP-SECRET-MARKER" not in str(exc)
    assert "TOP-SECRET-MARKER" not in pin.buildModelFromXML(xxe.read_text()).name


def _urdf_variants() -> list[tuple[str, str | bytes, str]]:
    u = URDF_TEXT
    first_origin = 'xyz="0.0 0.0 0.2225"'
    first_limit = 'velocity="1.3962634015954636" lower="-3.141592653589793"'
    assert first_origin in u and first_limit in u
    return [
        ("empty", "", r"not well-formed XML"),
        ("truncated", u[: len(u) // 2], r"not well-formed XML"),
        ("binary", b"\x89PNG\r\n\x1a\n\x00\xff", r"not UTF-8"),
        ("utf-16", u.encode("utf-16"), r"not UTF-8"),
        ("not robot", "<html><body/></html>", r"root element is <html>, expected <robot>"),
        ("no link", '<robot name="r"/>', r"no <link> element"),
        (
            "NaN origin",
            u.replace(first_origin, 'xyz="nan 0 0.2225"', 1),
            r"<origin xyz> = 'nan 0 0.2225'; expected 3 finite numbers",
        ),
        (
            "text origin",
            u.replace(first_origin, 'xyz="zero zero 0.2225"', 1),
            r"<origin xyz> = 'zero zero 0.2225'",
        ),
        ("2-vector origin", u.replace(first_origin, 'xyz="0 0"', 1), r"expected 3 finite"),
        ("1e400 origin", u.replace(first_origin, 'xyz="0 0 1e400"', 1), r"expected 3 finite"),
        ("1e300 origin", u.replace(first_origin, 'xyz="0 0 1e300"', 1), r"beyond 1000 m"),
        (
            "mm origin",
            u.replace(first_origin, 'xyz="0 0 2225.0"', 1),
            r"URDF lengths are in metres",
        ),
        (
            "lower > upper",
            u.replace(first_limit, 'velocity="1.3962634015954636" lower="9.0"', 1),
            r"lower = 9 is above upper",
        ),
        (
            "negative velocity",
            u.replace('velocity="1.3962634015954636"', 'velocity="-1"', 1),
            r"<limit velocity> = -1; expected >= 0",
        ),
        (
            "inf velocity",
            u.replace('velocity="1.3962634015954636"', 'velocity="inf"', 1),
            r"<limit velocity> = 'inf'",
        ),
        (
            "bad joint type",
            u.replace('type="revolute"', 'type="hinge"', 1),
            r"type 'hinge'; expected one of",
        ),
        (
            "zero axis",
            u.replace('<axis xyz="0.0 0.0 1.0"/>', '<axis xyz="0 0 0"/>', 1),
            r"<axis xyz> is the zero vector",
        ),
        (
            "negative radius",
            u.replace('<cylinder radius="', '<cylinder radius="-', 1),
            r"<cylinder radius> = '-.*expected 0 to 1000 m",
        ),
        (
            "missing parent link",
            u.replace('<parent link="base_link"/>', '<parent link="nowhere"/>', 1),
            r"rejected by Pinocchio",
        ),
        (
            "mesh outside",
            u.replace(
                "<cylinder radius", '<mesh filename="file:///etc/passwd"/><cylinder radius', 1
            ),
            r"rejected by Pinocchio: .*passwd",
        ),
    ]


@pytest.mark.parametrize("label,content,pattern", _urdf_variants(), ids=lambda v: str(v)[:20])
def test_urdf_file_variants_raise_file_format_error(tmp_path, capfd, label, content, pattern):
    p = _write(tmp_path, "robot.urdf", content)
    with pytest.raises(FileFormatError, match=pattern):
        Robot.from_urdf(p)
    # the C++ parser's own messages are folded into the exception, not printed
    assert capfd.readouterr().err == ""


def test_urdf_huge_file_refused_before_reading(tmp_path, parser_spies):
    p = _write(tmp_path, "huge.urdf", URDF_TEXT)
    with p.open("r+b") as fh:  # sparse: no disk space used
        fh.truncate(robot_mod.MAX_URDF_CHARS + 1)
    with pytest.raises(FileFormatError, match=r"bytes, more than"):
        Robot.from_urdf(p)
    assert parser_spies == {"pin": 0, "geom": 0, "etree": 0}


def test_urdf_too_many_joints_refused_before_pinocchio(tmp_path, parser_spies):
    n = robot_mod.MAX_URDF_JOINTS + 1
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
        for i in range(n)
    )
    p = _write(tmp_path, "chain.urdf", f'<robot name="chain">{links}{joints}</robot>')
    with pytest.raises(FileFormatError, match=rf"{n} joints, more than"):
        Robot.from_urdf(p)
    assert parser_spies["pin"] == 0


@HYP
@given(cut=st.integers(0, len(URDF_TEXT) - 1))
def test_urdf_truncated_anywhere_only_planner_errors(cut):
    try:
        Robot.from_urdf_string(URDF_TEXT[:cut])
    except (FileFormatError, InputError) as exc:
        assert str(exc).strip()


# ==================================================================================== waypoints
import planner.case.waypoints as waypoints_mod  # noqa: E402


def _wp_variants() -> list[tuple[str, str | bytes, str]]:
    w = WAYPOINT_TEXT
    row = "[0.0, -90.0, 90.0, -90.0, -90.0, 0.0]"
    assert row in w and "velocity_deg_s = 90.0" in w
    return [
        ("empty", "", r"\[waypoints\]"),
        ("truncated", w[: w.index("[limits]") + 5], r"not valid TOML|\[limits\]"),
        ("truncated row", w[: w.index(row) + 10], r"not valid TOML"),
        ("binary", b"\xff\xfe\x00\x01", r"not UTF-8|not valid TOML"),
        ("NaN joint", w.replace(row, "[nan, -90.0, 90.0, -90.0, -90.0, 0.0]"), r"finite"),
        (
            "string joint",
            w.replace(row, '["a", -90.0, 90.0, -90.0, -90.0, 0.0]'),
            r"expected numbers",
        ),
        ("ragged rows", w.replace(row, "[0.0, -90.0, 90.0]"), r"row \d has \d values"),
        ("3 waypoints, 3 manual", w.replace(row + ",", "", 1), r"3 waypoints need 2"),
        ("unknown key", w.replace("velocity_deg_s", "velocity_rpm"), r"unknown key"),
        ("two units", w.replace("joints_deg", "joints_deg = []\njoints_rad", 1), r"exactly one of"),
        ("zero speed", w.replace("velocity_deg_s = 90.0", "velocity_deg_s = 0.0"), r"> 0"),
        ("inf speed", w.replace("velocity_deg_s = 90.0", "velocity_deg_s = inf"), r"finite"),
        ("bad box", w.replace("lower_s = 0.1", "lower_s = 5.0"), r"0 < lower < upper"),
        ("no limits", w[: w.index("[limits]")], r"\[limits\]"),
        (
            "5000-digit int",
            w.replace("velocity_deg_s = 90.0", "velocity_deg_s = " + "9" * 5000),
            r"not valid TOML|exceeds|digits",
        ),
        ("deep nesting", "name = " + "{a = " * 5000 + "1" + "}" * 5000, r"not valid TOML|nest"),
    ]


@pytest.mark.parametrize("label,content,pattern", _wp_variants(), ids=lambda v: str(v)[:20])
def test_waypoint_file_variants_raise_file_format_error(tmp_path, label, content, pattern):
    p = _write(tmp_path, "case.toml", content)
    _expect(FileFormatError, pattern, waypoints_mod.load_waypoints, p)


def test_waypoint_valid_example_loads():
    spec = waypoints_mod.load_waypoints(robots_dir() / "examples" / "ur5_waypoints.toml")
    assert spec.joints.shape == (4, 6)
    assert math.isclose(spec.joints[1, 0], math.radians(30.0))


def test_waypoint_wrong_units_are_caught_against_the_robot(tmp_path):
    """mm labelled m, degrees labelled rad: the parser cannot tell, the case builder can."""
    from planner.case import case_from_spec
    from planner.errors import IKError

    ur5 = Robot.load("ur5")
    cart = (robots_dir() / "examples" / "ur5_cartesian.toml").read_text(encoding="utf-8")
    spec = waypoints_mod.load_waypoints(
        _write(tmp_path, "m.toml", cart.replace("positions_mm", "positions_m"))
    )
    with pytest.raises(IKError, match=r"waypoint 1 is unreachable.*farther than the reach"):
        case_from_spec(ur5, spec)
    spec = waypoints_mod.load_waypoints(
        _write(tmp_path, "rad.toml", WAYPOINT_TEXT.replace("joints_deg", "joints_rad"))
    )
    with pytest.raises(InputError, match=r"joint 2 = -90 rad is outside the robot's range"):
        case_from_spec(ur5, spec)


def test_waypoint_non_utf8_is_a_file_format_error(tmp_path):
    """Non-UTF-8 text is a FileFormatError (was a bare UnicodeDecodeError, now fixed)."""
    p = _write(
        tmp_path,
        "latin1.toml",
        WAYPOINT_TEXT.replace("ur5-joint-demo", "d\xe9mo").encode("latin-1"),
    )
    with pytest.raises(FileFormatError):
        waypoints_mod.load_waypoints(p)


def test_waypoint_1e300_values_refused(tmp_path):
    """Absurd magnitudes are refused by the parser (1e300 m positions, 1e300 rad joints)."""
    cart = (robots_dir() / "examples" / "ur5_cartesian.toml").read_text(encoding="utf-8")
    p = _write(tmp_path, "far.toml", cart.replace("[486.9, 109.2, 431.9]", "[1e300, 0.0, 0.0]"))
    with pytest.raises(FileFormatError, match=r"positions"):
        waypoints_mod.load_waypoints(p)
    row = "[0.0, -90.0, 90.0, -90.0, -90.0, 0.0]"
    p = _write(tmp_path, "big.toml", WAYPOINT_TEXT.replace(row, "[1e300, 0, 0, 0, 0, 0]"))
    with pytest.raises(FileFormatError, match=r"joints"):
        waypoints_mod.load_waypoints(p)


def test_waypoint_million_joints_refused_before_parsing(tmp_path, monkeypatch):
    """4 rows of 10^6 joints (8 MB) are refused on the file size, before TOML parsing.

    (Parsing them would take ~13 s on this machine; the spy turns that into an immediate
    failure if the size check ever goes.)
    """
    import tomllib

    spy = _ParseSpy(tomllib.loads, waypoints_mod.MAX_FILE_BYTES)
    monkeypatch.setattr(tomllib, "loads", spy)
    row = "[" + "0," * 1_000_000 + "0]"
    text = WAYPOINT_TEXT.replace(
        WAYPOINT_TEXT[WAYPOINT_TEXT.index("joints_deg") : WAYPOINT_TEXT.index("[limits]")],
        "joints_rad = [" + ",".join([row] * 4) + "]\n\n",
    )
    p = _write(tmp_path, "million.toml", text)
    with pytest.raises(FileFormatError, match=r"bytes|joints|large"):
        waypoints_mod.load_waypoints(p)


def test_waypoint_too_many_joints_refused():
    """A joint-count cap like the DH table's: 10,000 joints per waypoint are refused."""
    row = [0.0] * 10_000
    data = {"waypoints": {"joints_rad": [row] * 4}, "limits": {"velocity_rad_s": 1.0}}
    with pytest.raises(FileFormatError, match=r"joints"):
        waypoints_mod.parse_waypoints(data)


# ==================================================================================== CSV
import planner.viz.animation as animation_mod  # noqa: E402

CSV_OK = "t,q1,q2,q3,q4,q5,q6\n" + "".join(
    f"{k * 0.1:.1f},{0.01 * k},0.1,0.2,0.3,0.4,0.5\n" for k in range(11)
)


def _csv_variants() -> list[tuple[str, str | bytes, type, str]]:
    head = "t,q1,q2,q3,q4,q5,q6\n"
    return [
        ("empty", "", FileFormatError, r"empty file"),
        ("blank lines", "\n\n  \n", FileFormatError, r"empty file"),
        ("header only", head, FileFormatError, r"no data rows"),
        ("truncated row", CSV_OK[:-12], FileFormatError, r"fields; expected 7"),
        ("bad header", CSV_OK.replace("t,", "time,", 1), FileFormatError, r"expected 't'"),
        ("no joints", "t,x\n0,1\n1,2\n", FileFormatError, r"expected 'q1'"),
        (
            "text value",
            CSV_OK.replace("0.1,0.2", "abc,0.2", 1),
            FileFormatError,
            r"'abc' is not a number",
        ),
        ("NUL", CSV_OK.replace("0.1,0.2", "0.\x001,0.2", 1), FileFormatError, r"not a number"),
        ("NaN", CSV_OK.replace("0.1,0.2", "nan,0.2", 1), InputError, r"expected a finite"),
        ("inf", CSV_OK.replace("0.1,0.2", "1e400,0.2", 1), InputError, r"expected a finite"),
        (
            "time backwards",
            CSV_OK.replace("\n0.3,", "\n0.1,", 1),
            InputError,
            r"strictly increasing",
        ),
        ("one sample", head + "0,0,0,0,0,0,0\n", InputError, r"at least 2"),
        ("wrong nq", "t,q1,q2\n0,0,0\n1,1,1\n", InputError, r"nq = 6"),
    ]


@pytest.mark.parametrize("label,content,exc,pattern", _csv_variants(), ids=lambda v: str(v)[:20])
def test_csv_variants_raise_planner_errors(tmp_path, label, content, exc, pattern):
    p = _write(tmp_path, "trajectory.csv", content)
    _expect(exc, pattern, animation_mod.read_trajectory_csv, p, nq=6)


def test_csv_valid_round_trip(tmp_path):
    t, q = animation_mod.read_trajectory_csv(_write(tmp_path, "ok.csv", CSV_OK), nq=6)
    assert t.shape == (11,) and q.shape == (11, 6) and math.isclose(q[10, 0], 0.1)


def test_csv_non_utf8_is_a_file_format_error(tmp_path):
    """Non-UTF-8 CSV text is a FileFormatError (was a bare UnicodeDecodeError)."""
    p = _write(tmp_path, "latin1.csv", b"t,q1\n0,0\n1,\xe9\n")
    with pytest.raises(FileFormatError):
        animation_mod.read_trajectory_csv(p)


def test_csv_huge_field_is_a_file_format_error(tmp_path):
    """A field over 131072 characters is a FileFormatError (was ``csv.Error``, not even a
    ValueError)."""
    p = _write(tmp_path, "bigfield.csv", "t,q1\n0," + "1" * 200_000 + "\n1,2\n")
    with pytest.raises(FileFormatError):
        animation_mod.read_trajectory_csv(p)


def test_animation_absurd_duration_refused(tmp_path):
    """t spanning 1e12 s (e.g. a unit slip) is refused with an InputError naming the duration.

    (It used to make ``_frame_times`` ask numpy for 3e13 frames: a MemoryError and a traceback
    from ``planner animate``; a span of ~1e6 s would have run for a very long time.)
    """
    t = np.array([0.0, 1e12])
    q = np.zeros((2, 6))
    robot = Robot.load("irb2600-paper")
    with pytest.raises(InputError, match=r"s"):
        animation_mod.animation_html(robot, t, q)


# ==================================================================================== CLI
def test_cli_urdf_bad_files_exit_2_one_line(tmp_path, capfd):
    for label, content, _ in _dh_variants()[:6]:
        p = _write(tmp_path, f"{label.replace(' ', '_')}.toml", content)
        code, line = _cli(["urdf", str(p), "-o", str(tmp_path / "x.urdf")], capfd)
        assert code == 2 and line.startswith("planner urdf: error:"), (label, line)
    assert not (tmp_path / "x.urdf").exists()


def test_cli_urdf_subprocess_no_traceback(tmp_path):
    p = _write(tmp_path, "bin.toml", b"\xff\xfe\x00\x01")
    code, err = _cli_subprocess(["urdf", str(p)], tmp_path)
    assert code == 2
    assert "not UTF-8" in _one_error_line(err)


def test_cli_animate_hostile_and_bad_urdf_exit_2(tmp_path, capfd):
    csv_path = _write(tmp_path, "ok.csv", CSV_OK)
    out = tmp_path / "a.html"
    for name, content, pattern in (
        ("bomb.urdf", _bomb(10), "DOCTYPE or ENTITY"),
        ("xxe.urdf", _xxe("file:///etc/passwd"), "DOCTYPE or ENTITY"),
        ("nan.urdf", URDF_TEXT.replace('xyz="0.0 0.0 0.2225"', 'xyz="nan 0 0"', 1), "finite"),
        (
            "parent.urdf",
            URDF_TEXT.replace('<parent link="base_link"/>', '<parent link="x"/>', 1),
            "rejected by Pinocchio",
        ),
    ):
        p = _write(tmp_path, name, content)
        code, line = _cli(
            ["animate", "--robot", str(p), "--trajectory", str(csv_path), "-o", str(out)], capfd
        )
        assert code == 2 and pattern in line, (name, line)
    assert not out.exists()


@pytest.mark.parametrize(
    "label,content",
    [(v[0], v[1]) for v in _csv_variants() if v[0] in ("empty", "truncated row", "NaN")]
    + [("huge field", "t,q1,q2,q3,q4,q5,q6\n0," + "1" * 200_000 + ",0,0,0,0,0\n")]
    + [("non-utf8", b"t,q1,q2,q3,q4,q5,q6\n0,\xe9,0,0,0,0,0\n1,0,0,0,0,0,0\n")],
    ids=lambda v: str(v)[:20],
)
def test_cli_animate_bad_csv_exit_2(tmp_path, capfd, label, content):
    p = _write(tmp_path, "bad.csv", content)
    out = tmp_path / "a.html"
    code, line = _cli(
        ["animate", "--robot", "irb2600-paper", "--trajectory", str(p), "-o", str(out)], capfd
    )
    assert code == 2 and line.startswith("planner animate: error:"), line
    assert not out.exists()


def test_cli_animate_bad_waypoint_file_exit_2(tmp_path, capfd):
    csv_path = _write(tmp_path, "ok.csv", CSV_OK)
    out = tmp_path / "a.html"
    for name, content in (
        ("empty.toml", ""),
        ("typo.toml", WAYPOINT_TEXT.replace("limits", "limit")),
    ):
        wp = _write(tmp_path, name, content)
        argv = [
            "animate",
            "--robot",
            "irb2600-paper",
            "--trajectory",
            str(csv_path),
            "-o",
            str(out),
        ]
        code, line = _cli([*argv, "--waypoints", str(wp)], capfd)
        assert code == 2 and name in line, line
    assert not out.exists()


def test_cli_animate_subprocess_huge_field_no_traceback(tmp_path):
    """csv.Error used to pass the dispatcher (a traceback and exit 1); now one line, exit 2."""
    p = _write(tmp_path, "bad.csv", "t,q1,q2,q3,q4,q5,q6\n0," + "1" * 200_000 + ",0,0,0,0,0\n")
    code, err = _cli_subprocess(
        ["animate", "--robot", "irb2600-paper", "--trajectory", str(p), "-o", "a.html"], tmp_path
    )
    assert code == 2
    _one_error_line(err)


@pytest.mark.parametrize(
    "label,content",
    [
        (v[0], v[1])
        for v in _wp_variants()
        if v[0] in ("empty", "NaN joint", "unknown key", "deep nesting")
    ]
    + [("non-utf8", b"name = '\xe9'\n")],
    ids=lambda v: str(v)[:20],
)
def test_cli_plan_bad_waypoints_exit_2(tmp_path, capfd, label, content):
    p = _write(tmp_path, "case.toml", content)
    out = tmp_path / "out"
    code, line = _cli(
        ["plan", "--robot", "ur5", "--waypoints", str(p), "--out", str(out), "--quiet"], capfd
    )
    assert code == 2 and line.startswith("planner plan: error:"), line
    assert not out.exists()


def test_cli_plan_subprocess_bad_waypoints_no_traceback(tmp_path):
    p = _write(tmp_path, "case.toml", WAYPOINT_TEXT.replace("velocity_deg_s", "velocity_rpm"))
    code, err = _cli_subprocess(
        ["plan", "--robot", "ur5", "--waypoints", str(p), "--out", "out", "--quiet"], tmp_path
    )
    assert code == 2
    assert "velocity_rpm" in _one_error_line(err)
    assert not (tmp_path / "out").exists()


def test_only_planner_errors_are_raised_by_contract():
    """The hierarchy the tests above rely on."""
    assert issubclass(FileFormatError, InputError) and issubclass(InputError, PlannerError)
    assert issubclass(InputError, ValueError)
