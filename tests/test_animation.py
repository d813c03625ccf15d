"""Meshcat animation (planner.viz.animation): offline HTML, checked in real headless Chromium.

The browser tests open the exported file in Debian's ``chromium`` (software WebGL through
SwiftShader, no network: every host name resolves to nothing) and count pixels of the robot's
colour: thousands with WebGL, none with WebGL disabled; two virtual-time budgets give different
robot pixels (the robot moves).
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from types import SimpleNamespace

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from PIL import Image

from planner.cli import main as cli_main
from planner.errors import FileFormatError, InputError
from planner.viz.animation import (
    SCENE_ROOT,
    VIEWER_JS,
    OfflineWindow,
    animation_html,
    build_scene,
    read_trajectory_csv,
    write_animation,
)

# A 3-joint arm with primitive visuals only (box, cylinders, sphere), written here so that the
# scene tests do not depend on any robot file.
TOY_URDF = """<?xml version="1.0"?>
<robot name="toy3">
  <link name="base"><visual><origin xyz="0 0 0.05"/><geometry><box size="0.3 0.3 0.1"/></geometry>
    </visual></link>
  <link name="l1"><visual><origin xyz="0 0 0.2"/>
    <geometry><cylinder radius="0.05" length="0.4"/></geometry></visual></link>
  <link name="l2"><visual><origin xyz="0.25 0 0" rpy="0 1.5707963 0"/>
    <geometry><cylinder radius="0.04" length="0.5"/></geometry></visual></link>
  <link name="l3"><visual><origin xyz="0.15 0 0"/><geometry><sphere radius="0.06"/></geometry>
    </visual></link>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="tool" type="fixed"><parent link="l3"/><child link="tool0"/>
    <origin xyz="0.2 0 0"/></joint>
</robot>
"""

# Virtual-time budgets (ms). How much animation time a budget shows varies from run to run (the
# page load runs on the same clock), so further budgets are tried until two images differ.
BUDGETS_MS = (600, 3000, 1800, 1200)
MIN_ROBOT_PIXELS = 2000
# Static pixels cancel exactly in the XOR of two robot masks (the renderer is deterministic), so
# a few hundred changed pixels already mean the robot moved.
MIN_MOVED_PIXELS = 200
# One browser run: a few seconds (up to ~8 s with both cores busy); a run past TIMEOUT_S is
# taken as hung and started again, at most ATTEMPTS times in all.
TIMEOUT_S = 60
ATTEMPTS = 3


# ------------------------------------------------------------------------------ helpers


@pytest.fixture(scope="module")
def toy(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    path = tmp_path_factory.mktemp("toy") / "toy3.urdf"
    path.write_text(TOY_URDF)
    model, _, visual = pin.buildModelsFromUrdf(str(path))
    return SimpleNamespace(name="toy3", model=model, visual_model=visual, nq=model.nq)


def monotone_motion(qa: np.ndarray, qb: np.ndarray, duration: float, n: int = 401):
    """Smooth joint-space motion qa -> qb whose pose changes at every instant (no rest).

    s(u) = u - 0.5 sin(2 pi u) / (2 pi) is smooth and strictly increasing (s' = 1 - 0.5 cos >=
    0.5), so two different animation times always show two different poses.
    """
    t = np.linspace(0.0, duration, n)
    u = t / duration
    s = u - 0.5 * np.sin(2 * np.pi * u) / (2 * np.pi)
    return t, qa + s[:, None] * (qb - qa)


def write_csv(path: Path, t: np.ndarray, q: np.ndarray) -> Path:
    n = q.shape[1]
    header = ",".join(["t", *(f"q{i + 1}" for i in range(n)), *(f"qd{i + 1}" for i in range(n))])
    qd = np.gradient(q, t, axis=0)
    rows = [
        ",".join(f"{v:.10g}" for v in (tk, *qk, *qdk)) for tk, qk, qdk in zip(t, q, qd, strict=True)
    ]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def commands_of(html: str) -> list[dict]:
    """Decode the msgpack commands embedded in one of our pages."""
    payload = re.search(r"var planner_commands = (\[.*?\]);\n", html, re.S)
    assert payload is not None
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(payload.group(1))]


def chromium_or_skip() -> str:
    exe = shutil.which("chromium")
    if exe:
        return exe
    if os.environ.get("CI"):
        pytest.fail("chromium is not on PATH but CI is set (.ci/run installs Debian's chromium)")
    pytest.skip("chromium is not on PATH (Debian: apt-get install chromium); CI is not set")


def screenshots(html: Path, runs: list[tuple[int, bool]]) -> list[np.ndarray]:
    """Render ``html`` in headless Chromium, one fresh browser per ``(budget_ms, webgl)`` run,
    one after the other; return the screenshots as RGB (768, 1024, 3) integer arrays."""
    exe = chromium_or_skip()
    with tempfile.TemporaryDirectory(prefix="chromium-") as tmp:
        pngs = []
        for k, (budget_ms, webgl) in enumerate(runs):
            png = Path(tmp) / f"shot{k}.png"
            args = [
                exe,
                "--headless",
                "--no-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--host-resolver-rules=MAP * ~NOTFOUND",  # nothing can come from a network
                f"--user-data-dir={Path(tmp) / f'profile{k}'}",
                "--window-size=1024,768",
                f"--virtual-time-budget={budget_ms}",
                f"--screenshot={png}",
            ]
            if not webgl:
                # No GPU process and no software rasteriser: no WebGL context at all. (Chromium
                # 156's --disable-webgl --disable-3d-apis hung past the virtual-time budget in
                # about 1 run of 7 on a loaded 2-core machine; these flags hung in none of 40.)
                args += ["--disable-gpu", "--disable-software-rasterizer"]
            # One browser at a time: several SwiftShader renderers at once on a 2-core machine
            # under load have been seen to take over a minute.
            pngs.append(png)
            for attempt in range(ATTEMPTS):
                proc = subprocess.Popen(
                    [*args, html.resolve().as_uri()],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
                try:
                    proc.wait(timeout=TIMEOUT_S)
                    break
                except subprocess.TimeoutExpired:
                    # A hung browser (seen with Chromium 156 under load, a few seconds being the
                    # usual) is killed and started again with a fresh profile; the last
                    # attempt's timeout fails the test.
                    if attempt == ATTEMPTS - 1:
                        raise
                finally:
                    if proc.poll() is None:
                        proc.kill()
                        proc.wait()
                shutil.rmtree(Path(tmp) / f"profile{k}", ignore_errors=True)
        for png in pngs:
            assert png.is_file(), "chromium wrote no screenshot"
        return [np.asarray(Image.open(png).convert("RGB")).astype(int) for png in pngs]


def robot_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the robot's orange (ROBOT_COLOR under Phong shading): red high, green 0.2-0.7
    of red, little blue. The background (blue gradient), grid (grey), path (green) and
    waypoints (blue) never match."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r >= 80) & (g >= 0.2 * r) & (g <= 0.7 * r) & (b <= 0.35 * r)


def check_drawn_framed_and_moving(html: Path, blank_control: bool = False) -> dict[str, int]:
    """The robot is drawn, inside the view, and moves; with ``blank_control`` also renders with
    WebGL disabled and requires zero robot pixels. Returns the measured pixel counts."""
    runs = [(BUDGETS_MS[0], True), (BUDGETS_MS[1], True)]
    if blank_control:
        runs.append((BUDGETS_MS[0], False))
    shots = screenshots(html, runs)
    first = robot_mask(shots[0])
    counts = {"robot_pixels": int(first.sum())}
    if blank_control:
        counts["robot_pixels_webgl_disabled"] = int(robot_mask(shots[2]).sum())
        assert counts["robot_pixels_webgl_disabled"] == 0
    assert first.sum() >= MIN_ROBOT_PIXELS, f"only {first.sum()} robot pixels"
    rows, cols = np.nonzero(first)
    h, w = first.shape
    # Framed: the robot does not touch the image border and covers a fair part of it.
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < h - 1 and cols.max() < w - 1
    assert (rows.max() - rows.min()) > 0.15 * h or (cols.max() - cols.min()) > 0.15 * w
    other = shots[1]
    for budget in (None, *BUDGETS_MS[2:]):
        if budget is not None:
            other = screenshots(html, [(budget, True)])[0]
        mask = robot_mask(other)
        assert mask.sum() >= MIN_ROBOT_PIXELS
        counts["moved_pixels"] = int((first ^ mask).sum())
        if counts["moved_pixels"] >= MIN_MOVED_PIXELS:
            break
    assert counts["moved_pixels"] >= MIN_MOVED_PIXELS, f"robot pixels: {counts}"
    return counts


# ------------------------------------------------------------------------------ scene contents


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # meshcat's server imports old zmq API
def test_offline_window_sends_what_a_meshcat_server_stores(toy: SimpleNamespace) -> None:
    """Cross-check: the offline recorder and a real Meshcat server hold the same commands."""
    t, q = monotone_motion(np.zeros(3), np.array([1.0, -0.5, 0.8]), 2.0, n=50)
    window = OfflineWindow()
    build_scene(meshcat.Visualizer(window=window), toy, t, q, waypoints=q[[0, -1]])
    vis = meshcat.Visualizer()  # starts the server subprocess
    try:
        build_scene(vis, toy, t, q, waypoints=q[[0, -1]])
        server_html = vis.static_html()
    finally:
        vis.window.server_proc.kill()
        vis.window.server_proc.wait(timeout=10)
    server = [base64.b64decode(s) for s in re.findall(r'base64,([A-Za-z0-9+/=]+)"', server_html)]
    assert len(server) > 10
    assert window.commands() == server


def test_keys_are_real_time_and_match_pinocchio(toy: SimpleNamespace) -> None:
    """Animation keys: one per 1/fps s of trajectory time, poses equal to Pinocchio's FK."""
    duration, fps = 2.5, 20.0
    qa, qb = np.array([-0.5, 0.2, 0.1]), np.array([1.0, -0.6, 1.2])
    t, q = monotone_motion(qa, qb, duration, n=251)
    cmds = commands_of(animation_html(toy, t + 7.0, q, fps=fps))  # any start time
    anim = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anim) == 1
    assert anim[0]["options"] == {"play": True, "repetitions": math.inf}
    clips = {a["path"]: a["clip"] for a in anim[0]["animations"]}
    assert len(clips) == len(toy.visual_model.geometryObjects)
    data, gdata = toy.model.createData(), pin.GeometryData(toy.visual_model)
    for gid, go in enumerate(toy.visual_model.geometryObjects):
        clip = clips[f"{SCENE_ROOT}/robot/{go.name}"]
        assert clip["fps"] == fps
        tracks = {tr["name"]: tr["keys"] for tr in clip["tracks"]}
        times = np.array([k["time"] for k in tracks[".position"]])
        np.testing.assert_allclose(times, np.arange(int(duration * fps) + 1))  # 51 keys
        for k in (0, 17, len(times) - 1):
            qk = np.array([np.interp(k / fps, t, q[:, j]) for j in range(3)])
            pin.forwardKinematics(toy.model, data, qk)
            pin.updateGeometryPlacements(toy.model, data, toy.visual_model, gdata)
            M = gdata.oMg[gid]
            np.testing.assert_allclose(tracks[".position"][k]["value"], M.translation, atol=1e-12)
            x, y, z, w = tracks[".quaternion"][k]["value"]
            R = pin.Quaternion(w, x, y, z).toRotationMatrix()
            np.testing.assert_allclose(R, M.rotation, atol=1e-12)


def test_scene_has_markers_path_camera_and_inlined_viewer(toy: SimpleNamespace) -> None:
    t, q = monotone_motion(np.zeros(3), np.array([1.5, -0.5, 0.5]), 3.0)
    html = animation_html(toy, t, q, waypoints=q[[0, 200, -1]])
    assert VIEWER_JS.read_text(encoding="utf-8") in html  # viewer inlined
    assert not re.search(r"https?://(?!www\.w3\.org/1999/xhtml)", html)  # no network address
    assert "<script src" not in html and "<link" not in html
    cmds = commands_of(html)
    paths = {c["path"] for c in cmds}
    assert {f"{SCENE_ROOT}/waypoints/wp{i}" for i in range(3)} <= paths
    line = next(c for c in cmds if c["path"] == f"{SCENE_ROOT}/ee_path")
    assert line["object"]["object"]["type"] == "Line"
    camera = next(c for c in cmds if c["path"] == "/Cameras/default/rotated/<object>")
    assert camera["property"] == "position"
    # Waypoint markers sit at the tool positions (toy: tool0 frame) of the given joint values.
    data = toy.model.createData()
    fid = toy.model.getFrameId("tool0")
    for i, k in enumerate((0, 200, -1)):
        pin.framesForwardKinematics(toy.model, data, q[k])
        marker = next(
            c
            for c in cmds
            if c["type"] == "set_transform" and c["path"] == f"{SCENE_ROOT}/waypoints/wp{i}"
        )
        np.testing.assert_allclose(marker["matrix"][12:15], data.oMf[fid].translation)
    # The same inputs give the same page, byte for byte.
    assert animation_html(toy, t, q, waypoints=q[[0, 200, -1]]) == html


# ------------------------------------------------------------------------------ the IRB 2600


@pytest.fixture(scope="module")
def irb_html(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import planner

    robot = planner.Robot.load("irb2600-paper")
    qa = np.array([-0.1974, 2.6103, -1.4271, -0.0014, -0.1634, 1.2424])  # paper Table 8, row 1
    qb = np.array([1.7682, 3.6742, -1.4272, -0.0764, -0.1623, 0.5747])  # row 3
    t, q = monotone_motion(qa, qb, 4.0)
    return write_animation(
        robot, t, q, tmp_path_factory.mktemp("irb") / "irb.html", waypoints=np.stack([qa, qb])
    )


def test_irb2600_ten_second_file_is_small(tmp_path: Path) -> None:
    import planner

    robot = planner.Robot.load("irb2600-paper")
    t, q = monotone_motion(np.zeros(6), np.array([2.0, 0.5, -0.5, 1.0, 1.0, 2.0]), 10.0, 10001)
    out = write_animation(robot, t, q, tmp_path / "ten.html", waypoints=q[[0, 5000, -1]])
    assert out.stat().st_size <= 3_000_000


@pytest.mark.browser
def test_irb2600_drawn_and_moves_in_chromium(irb_html: Path) -> None:
    counts = check_drawn_framed_and_moving(irb_html, blank_control=True)
    print("irb2600-paper", counts)


@pytest.mark.browser
def test_ur5_meshes_drawn_and_move_in_chromium(tmp_path: Path) -> None:
    import example_robot_data

    ur5 = example_robot_data.load("ur5")  # a RobotWrapper: meshes (.dae) from example-robot-data
    qa = np.array([0.0, -1.2, 1.5, -1.8, -1.57, 0.0])
    qb = np.array([1.5, -0.6, 0.6, -1.2, -1.0, 1.0])
    t, q = monotone_motion(qa, qb, 4.0)
    html = write_animation(ur5, t, q, tmp_path / "ur5.html", waypoints=np.stack([qa, qb]))
    cmds = commands_of(html.read_text())
    meshes = [c for c in cmds if c["type"] == "set_object" and "/robot/" in c["path"]]
    assert len(meshes) == len(ur5.visual_model.geometryObjects) == 7
    assert all(m["object"]["geometries"][0]["type"] == "BufferGeometry" for m in meshes)
    counts = check_drawn_framed_and_moving(html, blank_control=True)
    print("ur5", counts)


# ------------------------------------------------------------------------------ bad input


def test_read_trajectory_csv_round_trip(tmp_path: Path) -> None:
    t, q = monotone_motion(np.zeros(3), np.ones(3), 1.0, n=11)
    times, qq = read_trajectory_csv(write_csv(tmp_path / "ok.csv", t, q), nq=3)
    np.testing.assert_allclose(times, t)
    np.testing.assert_allclose(qq, q, rtol=1e-9)
    # numpy.savetxt's default "# " header comment and t,q1..qn only are accepted too.
    plain = tmp_path / "plain.csv"
    np.savetxt(plain, np.column_stack([t, q]), delimiter=",", header="t,q1,q2,q3")
    times, qq = read_trajectory_csv(plain)
    np.testing.assert_allclose(qq, q)


@pytest.mark.parametrize(
    ("edit", "error", "message"),
    [
        ("drop_joint", InputError, "2 joint columns (q1..q2), but the robot has nq = 3"),
        ("nan", InputError, "column 'q2': nan"),
        ("repeat_time", InputError, "times must be strictly increasing"),
        ("empty", FileFormatError, "empty file"),
        ("header_only", FileFormatError, "no data rows"),
        ("truncated", FileFormatError, "fields; expected 7"),
        ("text", FileFormatError, "'abc' is not a number"),
    ],
)
def test_bad_trajectory_csv_is_rejected_and_nothing_written(
    toy: SimpleNamespace, tmp_path: Path, edit: str, error: type, message: str
) -> None:
    t, q = monotone_motion(np.zeros(3), np.ones(3), 1.0, n=11)
    path = write_csv(tmp_path / "bad.csv", t, q)
    lines = path.read_text().splitlines()
    if edit == "drop_joint":
        write_csv(path, t, q[:, :2])
    elif edit == "nan":
        f = lines[5].split(",")
        f[2] = "nan"
        lines[5] = ",".join(f)
    elif edit == "repeat_time":
        f = lines[6].split(",")
        f[0] = lines[5].split(",")[0]
        lines[6] = ",".join(f)
    elif edit == "empty":
        lines = []
    elif edit == "header_only":
        lines = lines[:1]
    elif edit == "truncated":
        lines[-1] = lines[-1][: len(lines[-1]) // 2]
    elif edit == "text":
        f = lines[3].split(",")
        f[1] = "abc"
        lines[3] = ",".join(f)
    if edit != "drop_joint":
        path.write_text("\n".join(lines) + ("\n" if lines else ""))
    with pytest.raises(error, match=re.escape(message)):
        read_trajectory_csv(path, nq=toy.nq)
    out = tmp_path / "out.html"
    # The CLI: one line on stderr, exit 2, no file (a URDF path works as --robot).
    urdf = tmp_path / "toy3.urdf"
    urdf.write_text(TOY_URDF)
    code = cli_main(["animate", "--robot", str(urdf), "--trajectory", str(path), "-o", str(out)])
    assert code == 2
    assert not out.exists()
    assert not list(tmp_path.glob("*.html*"))


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("joints", "4 joint columns, but the robot has nq = 3"),
        ("nan", "q2 of sample 3 (t = 0.3 s) is nan"),
        ("times", "t[4] = 0.3 s <= t[3] = 0.3 s"),
        ("one_sample", "an animation needs at least 2"),
    ],
)
def test_bad_arrays_raise_and_write_nothing(
    toy: SimpleNamespace, tmp_path: Path, case: str, message: str
) -> None:
    t, q = monotone_motion(np.zeros(3), np.ones(3), 1.0, n=11)
    if case == "joints":
        q = np.hstack([q, q[:, :1]])
    elif case == "nan":
        q[3, 1] = np.nan
    elif case == "times":
        t[4] = t[3]
    elif case == "one_sample":
        t, q = t[:1], q[:1]
    out = tmp_path / "never.html"
    with pytest.raises(InputError, match=re.escape(message)):
        write_animation(toy, t, q, out)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_cli_writes_the_animation(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    qa = np.zeros(6)
    qb = np.array([1.0, 2.8, -1.0, 0.5, 0.5, 1.0])
    t, q = monotone_motion(qa, qb, 2.0, n=201)
    csv_path = write_csv(tmp_path / "trajectory.csv", t, q)
    out = tmp_path / "anim" / "animation.html"
    args = ["animate", "--robot", "irb2600-paper", "--trajectory", str(csv_path), "-o", str(out)]
    assert cli_main(args) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out
    assert len(commands_of(out.read_text())) > 10


def test_cli_ur5_with_waypoint_file(tmp_path: Path) -> None:
    from planner._io import robots_dir

    qa = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
    qb = np.radians([120.0, -80.0, 95.0, -100.0, -90.0, 60.0])
    t, q = monotone_motion(qa, qb, 2.0, n=101)
    csv_path = write_csv(tmp_path / "ur5.csv", t, q)
    out = tmp_path / "ur5.html"
    wp_file = robots_dir() / "examples" / "ur5_waypoints.toml"
    args = ["animate", "--robot", "ur5", "--trajectory", str(csv_path), "-o", str(out)]
    assert cli_main([*args, "--waypoints", str(wp_file)]) == 0
    cmds = commands_of(out.read_text())
    markers = [c for c in cmds if c["type"] == "set_object" and "/waypoints/" in c["path"]]
    assert len(markers) == 4


def test_cli_urdf_file_with_tool_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``planner animate --robot path/to/arm.urdf --tool-frame FRAME`` (docs/visualization.md)."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(TOY_URDF)
    t, q = monotone_motion(np.zeros(3), np.array([0.5, -0.4, 0.3]), 1.0, n=51)
    csv_path = write_csv(tmp_path / "traj.csv", t, q)
    out = tmp_path / "arm.html"
    args = ["animate", "--robot", str(urdf), "--trajectory", str(csv_path), "-o", str(out)]
    assert cli_main([*args, "--tool-frame", "tool0"]) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out
    assert cli_main([*args, "--tool-frame", "no_such_frame"]) == 2
    assert "no_such_frame" in capsys.readouterr().err
