"""Meshcat animation of a timed joint trajectory, exported as one self-contained HTML file.

The scene is built with no browser and no Meshcat server: :class:`OfflineWindow` takes the place
of Meshcat's ``ViewerWindow`` and keeps the scene tree the way the Meshcat server does (per node:
object, properties, transform, animation; depth first). :meth:`OfflineWindow.get_scene` then writes
the same kind of page as ``meshcat.Visualizer.static_html()``: the viewer JavaScript that ships
inside the ``meshcat`` package, inlined, followed by the recorded commands as base64 msgpack. The
page loads nothing from the network.

What the scene holds (paths under ``/meshcat/planner``):

- ``robot/<geometry>``: the robot's visual geometry (primitives as Meshcat primitives, meshes as
  triangle buffers taken from the meshes Pinocchio loaded, so they are inlined), in one
  distinctive colour by default (:data:`ROBOT_COLOR`);
- ``waypoints/wp<i>``: one sphere per waypoint (:data:`WAYPOINT_COLOR`);
- ``via/via<i>`` (optional): one cube per via point the router added (:data:`VIA_COLOR`): a
  pass-through point, drawn distinct from the user's waypoints;
- ``ee_path``: the end-effector path as a line (:data:`PATH_COLOR`);
- ``programmed_path`` (optional): a programmed tool path (e.g. the lines and arcs of a
  ``[[moves]]`` program) as a thin dark line (:data:`PROGRAMMED_COLOR`);
- ``obstacles/<name>`` (optional): fixed obstacles (:class:`planner.kinematics.collision.Obstacle`
  or anything with ``name``, ``pose`` and ``geometry()``), translucent (:data:`OBSTACLE_COLOR`);
- ``closest/p1``, ``closest/p2``, ``closest/segment`` (optional): the two closest points of the
  closest approach (a :class:`planner.kinematics.collision.ClearanceResult`, or anything with
  ``points (2, 3)``), drawn for the whole animation (:data:`CLOSEST_COLOR`);
- the animation: one clip per robot node (position + quaternion keys) at ``fps`` frames per
  second of trajectory time, so it plays in real time; it loops forever.

The camera frames the whole motion: the scene (robot, grid, axes) is shifted so that the centre
of the swept volume sits at the viewer's orbit centre, and the default camera is placed at a
distance that fits the swept bounding sphere into the field of view. (PyPI meshcat has no working
``setCameraPosition``; the camera is set through the ``position`` property of
``/Cameras/default/rotated/<object>``.)
"""

from __future__ import annotations

import base64
import csv
import json
import math
import os
import uuid
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import umsgpack
from meshcat.animation import Animation, AnimationClip, AnimationTrack

from planner._io import atomic_path, open_capped
from planner.errors import FileFormatError, InputError, PlannerError

#: Default robot colour (RGBA in [0, 1]): a saturated orange that nothing else in the scene uses.
ROBOT_COLOR: tuple[float, float, float, float] = (1.0, 0.42, 0.0, 1.0)
#: Colour of the waypoint spheres (RGBA).
WAYPOINT_COLOR: tuple[float, float, float, float] = (0.1, 0.35, 1.0, 1.0)
#: Colour of the via points the router added (magenta cubes; the waypoints: blue spheres).
VIA_COLOR: tuple[float, float, float, float] = (0.85, 0.1, 0.85, 1.0)
#: Colour of the end-effector path line (RGB).
PATH_COLOR: tuple[float, float, float] = (0.0, 0.6, 0.25)
#: Colour of a programmed tool path (RGB in [0, 1]).
PROGRAMMED_COLOR: tuple[float, float, float] = (0.15, 0.15, 0.15)
#: Colour of obstacles (RGBA, translucent grey-blue).
OBSTACLE_COLOR: tuple[float, float, float, float] = (0.45, 0.5, 0.6, 0.55)
#: Colour of the closest-approach markers (RGB, red).
CLOSEST_COLOR: tuple[float, float, float] = (0.9, 0.05, 0.05)

#: Meshcat path of everything this module draws.
SCENE_ROOT = "/meshcat/planner"
#: Longest motion animated (s): only a bound against unit errors (times in ns); the page's
#: size is bounded by :data:`MAX_KEY_FRAMES`, whatever the duration.
MAX_DURATION_S = 1.0e9
#: Most animation key frames of a page (about 1 kB of HTML each, besides the ~3 MB viewer):
#: a motion longer than ``(MAX_KEY_FRAMES - 1) / fps`` (100 s at 30 fps) gets this many key
#: frames, equally spaced in time (the browser interpolates between them; still real time).
MAX_KEY_FRAMES = 3000
#: Largest trajectory CSV read (bytes).
MAX_CSV_BYTES = 256 * 1024 * 1024
#: Vertical field of view of Meshcat's default camera (degrees).
CAMERA_FOV_DEG = 75.0
#: The viewer JavaScript shipped with the meshcat package (inlined into every page).
VIEWER_JS = Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"

_UUID_NAMESPACE = uuid.UUID("6f1c7f52-2f0e-4a8e-9a55-3c6d0c0e7a61")


# --------------------------------------------------------------------------------------------
# Offline window: records what a Meshcat server would store, writes the static page.
# --------------------------------------------------------------------------------------------


class _Node:
    __slots__ = ("children", "object", "properties", "transform", "animation")

    def __init__(self) -> None:
        self.children: dict[str, _Node] = {}
        self.object: bytes | None = None
        self.properties: list[bytes] = []
        self.transform: bytes | None = None
        self.animation: bytes | None = None


class OfflineWindow:
    """In-process stand-in for ``meshcat.visualizer.ViewerWindow``: no server, no browser.

    Use it as ``meshcat.Visualizer(window=OfflineWindow())``. Every command sent is packed with
    msgpack exactly as ``ViewerWindow.send`` packs it and stored in a scene tree with the Meshcat
    server's rules (a new object clears the node's properties; the last transform and animation
    win; ``delete`` removes a subtree). :meth:`commands` lists the stored commands in the order
    the server's ``static_html`` emits them.
    """

    def __init__(self) -> None:
        self.tree = _Node()

    def _find(self, path: Sequence[str]) -> _Node:
        node = self.tree
        for name in path:
            node = node.children.setdefault(name, _Node())
        return node

    def send(self, command: Any) -> None:
        """Record one Meshcat command (any object with ``lower() -> dict``)."""
        data = command.lower()
        kind = data["type"]
        path = [p for p in str(data.get("path", "")).split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "delete":
            if path:
                self._find(path[:-1]).children.pop(path[-1], None)
            else:
                self.tree = _Node()
            return
        node = self._find(path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:
            raise InputError(
                f"OfflineWindow cannot record a {kind!r} command; expected set_object, "
                "set_transform, set_property, set_animation or delete"
            )

    def commands(self) -> list[bytes]:
        """The stored commands (msgpack bytes), depth first, per node object/properties/
        transform/animation — the order of Meshcat's ``static_html``."""
        out: list[bytes] = []
        stack = [self.tree]
        while stack:
            node = stack.pop()
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
            stack.extend(reversed(list(node.children.values())))
        return out

    def get_scene(self, title: str = "MeshCat", legend: Sequence[str] = ()) -> str:
        """The self-contained HTML page of the recorded scene (what ``static_html()`` returns),
        with the ``legend`` lines in a box over the scene (none by default)."""
        return static_page(self.commands(), title=title, legend=legend)

    def get_image(self) -> None:
        """Not available: there is no browser to render the scene."""
        raise PlannerError("OfflineWindow has no browser: render the HTML in a browser instead")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def static_page(
    commands: Sequence[bytes], title: str = "MeshCat", legend: Sequence[str] = ()
) -> str:
    """Build a self-contained Meshcat page from msgpack-encoded commands.

    The viewer JavaScript is inlined and the commands are decoded and applied synchronously, in
    order, when the page loads. The global ``viewer`` is the ``MeshCat.Viewer``. ``legend``:
    lines of text shown in a box at the top left of the scene (``<div id="planner-legend">``,
    one ``<div>`` per line; none without).
    """
    js = VIEWER_JS.read_text(encoding="utf-8")
    payload = json.dumps([base64.b64encode(c).decode("ascii") for c in commands])
    safe_title = _escape(title) or "MeshCat"
    box = ""
    if legend:
        rows = "".join(f"<div>{_escape(str(line))}</div>" for line in legend)
        box = (
            '<div id="planner-legend" style="position:absolute;top:8px;left:8px;z-index:10;'
            "background:rgba(255,255,255,0.85);padding:4px 8px;font:12px sans-serif;"
            f'border-radius:4px;">{rows}</div>\n'
        )
    return (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>{safe_title}</title>\n"
        "<style>body{margin:0;}#meshcat-pane{width:100vw;height:100vh;overflow:hidden;}</style>\n"
        f'</head>\n<body>\n{box}<div id="meshcat-pane"></div>\n'
        f"<script>\n{js}\n</script>\n"
        "<script>\n"
        'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
        f"var planner_commands = {payload};\n"
        "for (var i = 0; i < planner_commands.length; i++) {\n"
        "  var s = atob(planner_commands[i]);\n"
        "  var b = new Uint8Array(s.length);\n"
        "  for (var j = 0; j < s.length; j++) { b[j] = s.charCodeAt(j); }\n"
        "  viewer.handle_command_bytearray(b);\n"
        "}\n"
        "</script>\n</body>\n</html>\n"
    )


# --------------------------------------------------------------------------------------------
# Input validation and the trajectory CSV
# --------------------------------------------------------------------------------------------


def _robot_label(robot: Any) -> str:
    return str(getattr(robot, "name", None) or getattr(robot.model, "name", "") or "robot")


def _robot_nq(robot: Any) -> int:
    nq = getattr(robot, "nq", None)
    return int(robot.model.nq if nq is None else nq)


def validate_trajectory(
    times: Any, q: Any, nq: int | None = None, what: str = "trajectory"
) -> tuple[np.ndarray, np.ndarray]:
    """Check a sampled joint trajectory and return it as float arrays.

    Args:
        times: sample times [s], shape ``(T,)``, strictly increasing, ``T >= 2``.
        q: joint values [rad or m], shape ``(T, n)``, finite.
        nq: expected number of joints ``n`` (``None``: any).
        what: name used in error messages.

    Returns:
        ``(times (T,), q (T, n))`` as ``float64`` arrays.

    Raises:
        InputError: naming the bad shape, sample or value.
    """
    t = np.asarray(times, dtype=float)
    qa = np.asarray(q, dtype=float)
    if t.ndim != 1:
        raise InputError(f"{what}: times must be a 1-D array (T,) in s, got shape {t.shape}")
    if qa.ndim == 1 and nq == 1:
        qa = qa[:, None]
    if qa.ndim != 2:
        raise InputError(f"{what}: q must be a 2-D array (T, nq), got shape {qa.shape}")
    if qa.shape[0] != t.shape[0]:
        raise InputError(
            f"{what}: q has {qa.shape[0]} samples but times has {t.shape[0]}; expected the same T"
        )
    if nq is not None and qa.shape[1] != nq:
        raise InputError(f"{what}: {qa.shape[1]} joint columns, but the robot has nq = {nq} joints")
    if t.shape[0] < 2:
        raise InputError(f"{what}: {t.shape[0]} sample(s); an animation needs at least 2")
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        i = int(bad_t[0])
        raise InputError(f"{what}: time of sample {i} is {t[i]}; expected a finite number (s)")
    bad = np.argwhere(~np.isfinite(qa))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise InputError(
            f"{what}: q{j + 1} of sample {i} (t = {t[i]:g} s) is {qa[i, j]}; "
            "expected finite joint values"
        )
    dt = np.diff(t)
    nonincr = np.flatnonzero(dt <= 0.0)
    if nonincr.size:
        i = int(nonincr[0]) + 1
        raise InputError(
            f"{what}: times must be strictly increasing, but t[{i}] = {t[i]:g} s "
            f"<= t[{i - 1}] = {t[i - 1]:g} s"
        )
    span = float(t[-1] - t[0])
    if span > MAX_DURATION_S:
        raise InputError(
            f"{what}: the motion lasts {span:g} s; expected at most {MAX_DURATION_S:g} s "
            "(times in s? a unit error?)"
        )
    return t, qa


@dataclass(frozen=True)
class TrajectoryTable:
    """The columns of a trajectory CSV (:func:`read_trajectory_table`).

    Attributes:
        path: the file read.
        t: ``(T,)`` sample times (s), strictly increasing.
        q: ``(T, n)`` joint positions (rad, m for prismatic joints).
        qd, qdd, qddd: ``(T, n)`` velocities, accelerations, jerks (rad/s, rad/s^2, rad/s^3), or
            ``None`` when the file has no such columns.
    """

    path: Path
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    qddd: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])


#: Derivative column groups of a trajectory CSV, in file order.
_DERIVATIVE_GROUPS = ("qd", "qdd", "qddd")


def read_trajectory_table(path: str | Path, nq: int | None = None) -> TrajectoryTable:
    """Read every column group of a trajectory CSV written by the planner.

    The header is ``t,q1..qn`` optionally followed by ``qd1..qdn``, ``qdd1..qddn``,
    ``qddd1..qdddn`` (in that order; a group is read only if all its ``n`` columns are there, in
    order); any further columns are ignored. The file is read through a byte counter capped at
    :data:`MAX_CSV_BYTES` (pipes and devices such as ``/dev/zero`` are refused at the cap).

    Args:
        path: the CSV file.
        nq: expected number of joints (``None``: take ``n`` from the header).

    Raises:
        FileFormatError: missing, empty or too large file, bad header, truncated or
            non-numeric row.
        InputError: wrong number of joints, NaN/inf, times not strictly increasing.
    """
    p = Path(path)
    try:
        with open_capped(
            p, MAX_CSV_BYTES, "trajectory file", text=True, encoding="utf-8-sig", newline=""
        ) as fh:
            rows = [
                (i + 1, r) for i, r in enumerate(csv.reader(fh)) if r and any(c.strip() for c in r)
            ]
    except FileNotFoundError as exc:
        raise FileFormatError(f"{p}: trajectory file not found") from exc
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    except csv.Error as exc:
        raise FileFormatError(f"{p}: not a valid CSV file: {exc}") from exc
    except IsADirectoryError as exc:
        raise FileFormatError(f"{p}: is a folder, expected a trajectory CSV file") from exc
    if not rows:
        raise FileFormatError(f"{p}: empty file; expected a header 't,q1,...,qn' and data rows")
    header_line, header = rows[0]
    header = [h.strip() for h in header]
    header[0] = header[0].lstrip("#").strip()  # numpy.savetxt writes "# t,q1,..." by default
    if header[0] != "t":
        raise FileFormatError(
            f"{p}: line {header_line}: first column is {header[0]!r}; expected 't'"
        )
    n = 0
    while n + 1 < len(header) and header[n + 1] == f"q{n + 1}":
        n += 1
    if n == 0:
        got = header[1] if len(header) > 1 else "nothing"
        raise FileFormatError(f"{p}: line {header_line}: column 2 is {got!r}; expected 'q1'")
    if nq is not None and n != nq:
        raise InputError(f"{p}: {n} joint columns (q1..q{n}), but the robot has nq = {nq} joints")
    groups = ["q"]
    for g in _DERIVATIVE_GROUPS:
        start = 1 + len(groups) * n
        if header[start : start + n] != [f"{g}{j + 1}" for j in range(n)]:
            break
        groups.append(g)
    ncols = 1 + len(groups) * n
    data = rows[1:]
    if not data:
        raise FileFormatError(f"{p}: no data rows after the header (file truncated?)")
    width = len(header)
    values = np.empty((len(data), ncols))
    for k, (line, row) in enumerate(data):
        if len(row) != width:
            raise FileFormatError(
                f"{p}: line {line} has {len(row)} fields; expected {width} as in the header "
                "(file truncated?)"
            )
        for j in range(ncols):
            try:
                values[k, j] = float(row[j])
            except ValueError:
                raise FileFormatError(
                    f"{p}: line {line}, column {header[j]!r}: {row[j]!r} is not a number"
                ) from None
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        k, j = (int(v) for v in bad[0])
        raise InputError(
            f"{p}: line {data[k][0]}, column {header[j]!r}: {values[k, j]}; "
            "expected a finite number"
        )
    step = np.flatnonzero(np.diff(values[:, 0]) <= 0.0)
    if step.size:
        k = int(step[0]) + 1
        raise InputError(
            f"{p}: line {data[k][0]}: t = {values[k, 0]:g} s is not after the previous "
            f"t = {values[k - 1, 0]:g} s; times must be strictly increasing"
        )
    cols = {g: values[:, 1 + i * n : 1 + (i + 1) * n] for i, g in enumerate(groups)}
    return TrajectoryTable(
        path=p,
        t=values[:, 0].copy(),
        q=cols["q"].copy(),
        qd=cols["qd"].copy() if "qd" in cols else None,
        qdd=cols["qdd"].copy() if "qdd" in cols else None,
        qddd=cols["qddd"].copy() if "qddd" in cols else None,
    )


def read_trajectory_csv(path: str | Path, nq: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read the times and positions of a trajectory CSV written by the planner.

    The header is ``t,q1,...,qn`` optionally followed by more columns (``qd1..qdn``,
    ``qdd1..qddn``, ``qddd1..qdddn``; see :func:`read_trajectory_table`), which are ignored here.
    Times in s, joints in rad (m for prismatic joints).

    Args:
        path: the CSV file.
        nq: expected number of joints (``None``: take ``n`` from the header).

    Returns:
        ``(times (T,), q (T, n))``.

    Raises:
        FileFormatError: empty file, bad header, truncated or non-numeric row, over the size
            cap (counted while reading).
        InputError: wrong number of joints, NaN/inf, times not strictly increasing.
    """
    table = read_trajectory_table(path, nq)
    return validate_trajectory(table.t, table.q, table.n, what=str(table.path))


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------


class _ZCylinder(mg.Cylinder):
    """Meshcat cylinder (three.js: axis y) turned so that its axis is z, as in URDF/coal."""

    def intrinsic_transform(self) -> np.ndarray:
        return np.array(
            [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0, 0, 0, 1.0]]
        )


def _rgb_int(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _det_uuid(element: Any, key: str) -> None:
    element.uuid = str(uuid.uuid5(_UUID_NAMESPACE, key))


def _geometry(geometry_object: Any) -> tuple[Any, np.ndarray, float] | None:
    """Meshcat geometry of a Pinocchio GeometryObject, its local centre (3,) and radius [m].

    Returns ``None`` for a shape Meshcat cannot draw.
    """
    import coal

    g = geometry_object.geometry
    zero = np.zeros(3)
    if isinstance(g, coal.Box):
        size = 2.0 * np.asarray(g.halfSide, dtype=float)
        return mg.Box(size.tolist()), zero, float(np.linalg.norm(size) / 2)
    if isinstance(g, coal.Sphere):
        return mg.Sphere(float(g.radius)), zero, float(g.radius)
    if isinstance(g, coal.Ellipsoid):
        radii = np.asarray(g.radii, dtype=float)
        return mg.Ellipsoid(radii.tolist()), zero, float(radii.max())
    if isinstance(g, coal.Cylinder):
        h, r = 2.0 * float(g.halfLength), float(g.radius)
        return _ZCylinder(h, r), zero, math.hypot(h / 2, r)
    if isinstance(g, coal.Cone):
        h, r = 2.0 * float(g.halfLength), float(g.radius)
        return _ZCylinder(h, r, radiusTop=0.0, radiusBottom=r), zero, math.hypot(h / 2, r)
    if isinstance(g, coal.Capsule):
        import trimesh

        h, r = 2.0 * float(g.halfLength), float(g.radius)
        cap = trimesh.creation.capsule(height=h, radius=r, count=[16, 16])
        return mg.TriangularMeshGeometry(cap.vertices, cap.faces), zero, h / 2 + r
    if isinstance(g, coal.BVHModelBase):
        # Pinocchio loads meshes with the URDF scale already applied to the vertices (checked:
        # scale="2 2 2" doubles them), so meshScale is not applied again.
        vertices = np.asarray(g.vertices(), dtype=float)
        faces = np.array(
            [[tri[0], tri[1], tri[2]] for tri in (g.tri_indices(k) for k in range(g.num_tris))],
            dtype=np.uint32,
        ).reshape(-1, 3)
    elif isinstance(g, coal.ConvexBase):
        vertices = np.asarray(g.points(), dtype=float)
        faces = np.array(
            [[p[0], p[1], p[2]] for p in (g.polygons(k) for k in range(g.num_polygons))],
            dtype=np.uint32,
        ).reshape(-1, 3)
    else:
        return None
    if vertices.shape[0] == 0 or faces.shape[0] == 0:
        return None
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(vertices - centre, axis=1).max())
    return mg.TriangularMeshGeometry(vertices, faces), centre, radius


# --------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew.

    Attributes:
        robot_nodes: Meshcat paths of the robot's geometry nodes.
        n_frames: number of animation key frames.
        duration: trajectory duration [s] (= animation clip length at real time).
        fps: key frames per second of trajectory time.
        centre: world point [m] (3,) put at the viewer's orbit centre.
        radius: radius [m] of the bounding sphere of the whole motion.
        camera_position: camera position [m] (3,) in the world frame of the robot.
        ee_path: end-effector positions [m] (N, 3) drawn as the path line.
        waypoint_positions: waypoint marker positions [m] (k, 3).
        via_positions: added via point marker positions [m] (v, 3).
    """

    robot_nodes: tuple[str, ...]
    n_frames: int
    duration: float
    fps: float
    centre: np.ndarray
    radius: float
    camera_position: np.ndarray
    ee_path: np.ndarray
    waypoint_positions: np.ndarray
    via_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def joints_outside_ranges(robot: Any, times: np.ndarray, q: np.ndarray, tol: float = 1e-6
                          ) -> list[str]:
    """One description per joint whose values ``q (T, nq)`` (rad) leave the robot's range
    (``robot.lower``, ``robot.upper``, rad) by more than ``tol``: its number and name, the value
    farthest outside, when, and the range. ``[]`` when every joint stays inside (or the robot
    has no ranges)."""
    lo = getattr(robot, "lower", None)
    hi = getattr(robot, "upper", None)
    if lo is None or hi is None:
        return []
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    names = list(getattr(robot, "joint_names", [])) or [f"q{j + 1}" for j in range(q.shape[1])]
    out = []
    excess = np.maximum(lo - q, q - hi)  # (T, nq), > 0 outside
    for j in np.flatnonzero(excess.max(axis=0) > tol):
        i = int(np.argmax(excess[:, j]))
        out.append(
            f"joint {j + 1} ({names[j]}) reaches {q[i, j]:.6g} rad at t = {times[i]:.6g} s, "
            f"outside its range [{lo[j]:.6g}, {hi[j]:.6g}] rad"
        )
    return out


def _tool_positions(robot: Any, q: np.ndarray) -> np.ndarray:
    """End-effector positions [m] (N, 3) at configurations ``q`` (N, nq)."""
    fk_batch = getattr(robot, "fk_batch", None)
    if callable(fk_batch):
        return np.asarray(fk_batch(q), dtype=float)[:, :3, 3]
    fk = getattr(robot, "fk", None)
    if callable(fk):
        return np.array([np.asarray(fk(qi), dtype=float)[:3, 3] for qi in q]).reshape(-1, 3)
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    frame = getattr(robot, "tool_frame", None) or "tool0"
    fid = model.getFrameId(frame) if model.existFrame(frame) else model.nframes - 1
    out = np.empty((q.shape[0], 3))
    for k, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        out[k] = data.oMf[fid].translation
    return out


def _fit_distance(spheres: np.ndarray, centre: np.ndarray, direction: np.ndarray) -> float:
    """Camera distance [m] from ``centre`` along unit ``direction`` at which every sphere
    ``(x, y, z, r)`` (N, 4) lies inside the view cone of Meshcat's default camera (vertical
    field of view :data:`CAMERA_FOV_DEG`, also used horizontally: the window is rarely taller
    than wide), with a 10 % margin."""
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(up, direction)
    if np.linalg.norm(right) < 1e-9:  # looking straight down or up
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    cam_up = np.cross(direction, right)
    v = spheres[:, :3] - centre
    along = v @ direction
    lateral = np.maximum(np.abs(v @ right), np.abs(v @ cam_up))
    half = 0.9 * math.radians(CAMERA_FOV_DEG) / 2
    need = along + lateral / math.tan(half) + spheres[:, 3] / math.sin(half)
    return float(max(need.max(), 1e-2))


def key_frame_count(duration: float, fps: float) -> int:
    """Key frames of a ``duration`` (s) motion at ``fps`` without the cap (the last sample
    included)."""
    n = int(math.floor(duration * fps + 1e-9)) + 1
    return n + 1 if duration - (n - 1) / fps > 1e-9 else n


def _frame_times(t0: float, t1: float, fps: float, max_frames: int = MAX_KEY_FRAMES) -> np.ndarray:
    """Key-frame times (s): every ``1 / fps`` from ``t0`` and ``t1``; more than ``max_frames``
    of them become ``max_frames`` equally spaced ones (:data:`MAX_KEY_FRAMES`)."""
    if key_frame_count(t1 - t0, fps) > max_frames:
        return np.linspace(t0, t1, max_frames)
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    tf = t0 + np.arange(n) / fps
    if t1 - tf[-1] > 1e-9:
        tf = np.append(tf, t1)
    return tf


def _interp(times: np.ndarray, q: np.ndarray, tf: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(tf, times, q[:, j]) for j in range(q.shape[1])], axis=1)


def _quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (F, 3, 3), signs kept continuous."""
    from scipy.spatial.transform import Rotation

    quat = Rotation.from_matrix(R).as_quat()
    for k in range(1, quat.shape[0]):
        if np.dot(quat[k], quat[k - 1]) < 0.0:
            quat[k] = -quat[k]
    return quat


def _draw_obstacles(vis: meshcat.Visualizer, obstacles: Sequence[Any]) -> list[np.ndarray]:
    """Draw fixed obstacles; return their bounding spheres ``(1, 4)`` each."""
    from types import SimpleNamespace

    out: list[np.ndarray] = []
    if obstacles is None:
        return out
    for k, ob in enumerate(obstacles):
        name = str(getattr(ob, "name", f"obstacle_{k + 1}"))
        try:
            pose = np.asarray(ob.pose, dtype=float)
            shape = ob.geometry()
        except (AttributeError, TypeError) as exc:
            raise InputError(
                f"obstacle {k + 1}: expected an Obstacle (name, pose, geometry()), got "
                f"{type(ob).__name__}"
            ) from exc
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise InputError(f"obstacle {name!r}: pose must be a finite 4x4 matrix")
        made = _geometry(SimpleNamespace(geometry=shape))
        if made is None:
            raise InputError(f"obstacle {name!r}: shape {type(shape).__name__} cannot be drawn")
        geom, centre_local, radius = made
        material = mg.MeshPhongMaterial(color=_rgb_int(OBSTACLE_COLOR))
        material.transparent = True
        material.opacity = float(OBSTACLE_COLOR[3])
        path = f"{SCENE_ROOT}/obstacles/{name.replace('/', '_')}"
        obj = mg.Mesh(geom, material)
        for el, key in ((geom, "#geometry"), (material, "#material"), (obj, "#object")):
            _det_uuid(el, path + key)
        vis[path].set_object(obj)
        vis[path].set_transform(pose)
        c = pose[:3, :3] @ centre_local + pose[:3, 3]
        out.append(np.array([[c[0], c[1], c[2], radius]]))
    return out


def _draw_closest(vis: meshcat.Visualizer, closest: Any, radius_hint: float) -> list[np.ndarray]:
    """Mark the two closest points (and the segment between them); return their spheres."""
    if closest is None:
        return []
    pts = np.asarray(getattr(closest, "points", closest), dtype=float)
    if pts.shape != (2, 3) or not np.all(np.isfinite(pts)):
        raise InputError(
            f"closest: expected a ClearanceResult or (2, 3) closest points in m, got shape "
            f"{pts.shape}"
        )
    r = max(0.025 * radius_hint, 0.005)
    for k, p in enumerate(pts):
        path = f"{SCENE_ROOT}/closest/p{k + 1}"
        geom, mat = mg.Sphere(r), mg.MeshPhongMaterial(color=_rgb_int(CLOSEST_COLOR))
        obj = mg.Mesh(geom, mat)
        for el, key in ((geom, "#geometry"), (mat, "#material"), (obj, "#object")):
            _det_uuid(el, path + key)
        vis[path].set_object(obj)
        T = np.eye(4)
        T[:3, 3] = p
        vis[path].set_transform(T)
    path = f"{SCENE_ROOT}/closest/segment"
    geom = mg.PointsGeometry(pts.T.astype(np.float32))
    mat = mg.LineBasicMaterial(color=_rgb_int(CLOSEST_COLOR), linewidth=3)
    obj = mg.Line(geom, mat)
    for el, key in ((geom, "#geometry"), (mat, "#material"), (obj, "#object")):
        _det_uuid(el, path + key)
    vis[path].set_object(obj)
    return [np.column_stack([pts, np.full(2, r)])]


def build_scene(
    vis: meshcat.Visualizer,
    robot: Any,
    times: Any,
    q: Any,
    waypoints: Any = None,
    *,
    fps: float = 30.0,
    color: Sequence[float] | None = ROBOT_COLOR,
    view_direction: Sequence[float] = (1.0, -1.2, 0.8),
    max_path_points: int = 2000,
    obstacles: Sequence[Any] = (),
    closest: Any = None,
    via_points: Any = None,
    programmed_path: Any = None,
) -> SceneInfo:
    """Draw the robot, waypoints, end-effector path, camera and animation into ``vis``.

    ``vis`` may be any Meshcat visualizer (offline as ``Visualizer(window=OfflineWindow())``,
    or one with a server). See :func:`animation_html` for the arguments.
    """
    import pinocchio as pin

    nq = _robot_nq(robot)
    label = _robot_label(robot)
    t, qa = validate_trajectory(times, q, nq, what=f"trajectory for {label}")
    if not (isinstance(fps, (int, float)) and 1.0 <= float(fps) <= 240.0):
        raise InputError(f"fps = {fps!r}; expected a number of frames per second in [1, 240]")
    fps = float(fps)
    if color is not None and (len(color) not in (3, 4) or not np.all(np.isfinite(color))):
        raise InputError(f"color = {color!r}; expected RGB or RGBA values in [0, 1]")
    direction = np.asarray(view_direction, dtype=float)
    if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not direction.any():
        raise InputError(f"view_direction = {view_direction!r}; expected a non-zero 3-vector")
    direction = direction / np.linalg.norm(direction)

    # Waypoints: joint values (k, nq) or Cartesian positions (k, 3).
    wp_pos = np.zeros((0, 3))
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim == 1:
            wp = wp[None, :]
        if wp.ndim != 2 or wp.shape[1] not in (nq, 3) or wp.shape[0] == 0:
            raise InputError(
                f"waypoints have shape {wp.shape}; expected (k, {nq}) joint values or "
                "(k, 3) positions in m"
            )
        if not np.all(np.isfinite(wp)):
            raise InputError("waypoints contain NaN or inf; expected finite values")
        wp_pos = _tool_positions(robot, wp) if wp.shape[1] == nq else wp
    via_pos = np.zeros((0, 3))
    if via_points is not None and np.size(via_points):
        vp = np.atleast_2d(np.asarray(via_points, dtype=float))
        if vp.ndim != 2 or vp.shape[1] != nq or not np.all(np.isfinite(vp)):
            raise InputError(
                f"via_points have shape {vp.shape}; expected (v, {nq}) finite joint values"
            )
        via_pos = _tool_positions(robot, vp)

    model, gmodel = robot.model, robot.visual_model
    data, gdata = model.createData(), pin.GeometryData(gmodel)

    # Animation key frames at fps, real time: key k is at trajectory time t0 + k / fps (at
    # most MAX_KEY_FRAMES of them, equally spaced, for a long motion).
    tf = _frame_times(float(t[0]), float(t[-1]), fps)
    qf = _interp(t, qa, tf)
    n_geom = len(gmodel.geometryObjects)
    poses = np.empty((len(tf), n_geom, 4, 4))
    for k, qk in enumerate(qf):
        pin.forwardKinematics(model, data, qk)
        pin.updateGeometryPlacements(model, data, gmodel, gdata)
        for i in range(n_geom):
            poses[k, i] = gdata.oMg[i].homogeneous

    # End-effector path from the given samples (at most max_path_points of them).
    idx = np.unique(np.linspace(0, len(t) - 1, min(len(t), max(2, max_path_points))).round())
    ee = _tool_positions(robot, qa[idx.astype(int)])

    # Robot geometry.
    nodes: list[tuple[str, int]] = []
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    spheres: list[np.ndarray] = []  # (x, y, z, r) bounding spheres of everything drawn [m]
    for i, go in enumerate(gmodel.geometryObjects):
        made = _geometry(go)
        if made is None:
            warnings.warn(
                f"{label}: visual geometry {go.name!r} ({type(go.geometry).__name__}) cannot be "
                "drawn by Meshcat; skipped",
                stacklevel=2,
            )
            continue
        geom, centre_local, radius = made
        rgba = list(color) if color is not None else list(np.asarray(go.meshColor, dtype=float))
        if len(rgba) == 3:
            rgba.append(1.0)
        material = mg.MeshPhongMaterial(color=_rgb_int(rgba))
        if rgba[3] < 1.0:
            material.transparent = True
            material.opacity = float(rgba[3])
        path = f"{SCENE_ROOT}/robot/{go.name.replace('/', '_')}"
        obj = mg.Mesh(geom, material)
        _det_uuid(geom, path + "#geometry")
        _det_uuid(material, path + "#material")
        _det_uuid(obj, path + "#object")
        vis[path].set_object(obj)
        vis[path].set_transform(poses[0, i])
        nodes.append((path, i))
        centres = poses[:, i, :3, :3] @ centre_local + poses[:, i, :3, 3]
        lo = np.minimum(lo, centres.min(axis=0) - radius)
        hi = np.maximum(hi, centres.max(axis=0) + radius)
        spheres.append(np.column_stack([centres, np.full(len(centres), radius)]))
    if not nodes:
        raise InputError(f"{label}: no visual geometry that Meshcat can draw")
    spheres.extend(_draw_obstacles(vis, obstacles))
    spheres.extend(_draw_closest(vis, closest, radius_hint=float(np.linalg.norm(hi - lo) / 2)))
    for extra in spheres[len(nodes) :]:
        lo = np.minimum(lo, (extra[:, :3] - extra[:, 3:]).min(axis=0))
        hi = np.maximum(hi, (extra[:, :3] + extra[:, 3:]).max(axis=0))
    for pts in (ee, wp_pos, via_pos):
        if len(pts):
            lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
            spheres.append(np.column_stack([pts, np.zeros(len(pts))]))
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo) / 2), 1e-3)

    # Waypoint markers and end-effector path.
    marker_r = max(0.02 * radius, 0.005)
    for k, p in enumerate(wp_pos):
        path = f"{SCENE_ROOT}/waypoints/wp{k}"
        geom, mat = mg.Sphere(marker_r), mg.MeshPhongMaterial(color=_rgb_int(WAYPOINT_COLOR))
        obj = mg.Mesh(geom, mat)
        for el, key in ((geom, "#geometry"), (mat, "#material"), (obj, "#object")):
            _det_uuid(el, path + key)
        vis[path].set_object(obj)
        T = np.eye(4)
        T[:3, 3] = p
        vis[path].set_transform(T)
    for k, p in enumerate(via_pos):  # added via points: cubes, another colour
        path = f"{SCENE_ROOT}/via/via{k}"
        geom = mg.Box([1.6 * marker_r] * 3)
        mat = mg.MeshPhongMaterial(color=_rgb_int(VIA_COLOR))
        obj = mg.Mesh(geom, mat)
        for el, key in ((geom, "#geometry"), (mat, "#material"), (obj, "#object")):
            _det_uuid(el, path + key)
        vis[path].set_object(obj)
        T = np.eye(4)
        T[:3, 3] = p
        vis[path].set_transform(T)
    if programmed_path is not None:
        prog = np.asarray(programmed_path, dtype=float)
        if prog.ndim != 2 or prog.shape[1] != 3 or prog.shape[0] < 2 or not np.isfinite(prog).all():
            raise InputError(
                f"programmed_path has shape {prog.shape}; expected (k >= 2, 3) finite positions"
            )
        path = f"{SCENE_ROOT}/programmed_path"
        geom = mg.PointsGeometry(prog.T.astype(np.float32))
        mat = mg.LineBasicMaterial(color=_rgb_int(PROGRAMMED_COLOR), linewidth=1)
        obj = mg.Line(geom, mat)
        for el, key in ((geom, "#geometry"), (mat, "#material"), (obj, "#object")):
            _det_uuid(el, path + key)
        vis[path].set_object(obj)
    if len(ee) >= 2:
        path = f"{SCENE_ROOT}/ee_path"
        geom = mg.PointsGeometry(ee.T.astype(np.float32))
        mat = mg.LineBasicMaterial(color=_rgb_int(PATH_COLOR), linewidth=2)
        obj = mg.Line(geom, mat)
        for el, key in ((geom, "#geometry"), (mat, "#material"), (obj, "#object")):
            _det_uuid(el, path + key)
        vis[path].set_object(obj)

    # Framing: put the centre of the swept volume at the orbit centre (world origin of the
    # viewer), and the camera on the view direction at a distance that fits the whole motion.
    shift = np.eye(4)
    shift[:3, 3] = -centre
    for node in ("/meshcat", "/Grid", "/Axes"):
        vis[node].set_transform(shift)
    distance = _fit_distance(np.concatenate(spheres), centre, direction)
    offset = distance * direction
    # The camera lives in /Cameras/default/rotated, which is y-up: world (x, y, z) -> (x, z, -y).
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )

    # Animation: one clip per robot node, keys in frames at fps (real time).
    anim = Animation(default_framerate=fps)
    keys = ((tf - tf[0]) * fps).tolist()
    for path, i in nodes:
        pos = poses[:, i, :3, 3].tolist()
        quat = _quaternions_xyzw(poses[:, i, :3, :3]).tolist()
        clip = AnimationClip(fps=fps)
        clip.tracks["position"] = AnimationTrack("position", "vector3", list(keys), pos)
        clip.tracks["quaternion"] = AnimationTrack("quaternion", "quaternion", list(keys), quat)
        anim.clips[vis[path].path] = clip
    vis.set_animation(anim, play=True, repetitions=math.inf)

    return SceneInfo(
        robot_nodes=tuple(p for p, _ in nodes),
        n_frames=len(tf),
        duration=float(t[-1] - t[0]),
        fps=fps,
        centre=centre,
        radius=radius,
        camera_position=centre + offset,
        ee_path=ee,
        waypoint_positions=wp_pos,
        via_positions=via_pos,
    )


def animation_html(
    robot: Any,
    times: Any,
    q: Any,
    waypoints: Any = None,
    *,
    fps: float = 30.0,
    color: Sequence[float] | None = ROBOT_COLOR,
    view_direction: Sequence[float] = (1.0, -1.2, 0.8),
    max_path_points: int = 2000,
    title: str | None = None,
    obstacles: Sequence[Any] = (),
    closest: Any = None,
    via_points: Any = None,
    programmed_path: Any = None,
    legend: Sequence[str] = (),
) -> str:
    """Self-contained HTML page that replays a joint trajectory in real time, looping.

    Builds the scene with :class:`OfflineWindow` (no server, no browser).

    Args:
        robot: anything with ``model`` (pinocchio.Model), ``visual_model``
            (pinocchio.GeometryModel) and ``nq``; ``fk(q) -> (4, 4)`` and ``tool_frame`` are used
            for the end-effector path when present (else the ``tool0`` frame or the last frame
            of the model). A :class:`planner.Robot` or an example-robot-data ``RobotWrapper``.
        times: sample times [s], shape ``(T,)``, strictly increasing.
        q: joint values [rad], shape ``(T, nq)``; linearly interpolated to the key frames.
        waypoints: optional markers: joint values ``(k, nq)`` (drawn at the tool position) or
            tool positions ``(k, 3)`` [m]. With ``nq == 3`` rows are read as joint values.
        fps: animation key frames per second of trajectory time (subsampling; the browser
            interpolates between keys).
        color: robot colour, RGB(A) in [0, 1]; ``None`` keeps the colours of the model.
        view_direction: world direction (3,) from the scene centre towards the camera.
        max_path_points: at most this many samples are drawn in the end-effector path line.
        title: page title (default: the robot's name).
        obstacles: fixed obstacles to draw (``Obstacle`` s: ``name``, ``pose (4, 4)`` in the
            base frame, ``geometry()`` a coal shape); none by default.
        closest: the closest approach to mark (a ``ClearanceResult`` or anything with
            ``points (2, 3)`` in m): two red spheres and the segment between them.
        via_points: joint values ``(v, nq)`` of the via points the router added (drawn as
            cubes at the tool position, :data:`VIA_COLOR`); none by default.
        programmed_path: tool positions ``(k, 3)`` [m] of a programmed path, drawn as a thin
            dark line (:data:`PROGRAMMED_COLOR`); none by default.
        legend: lines shown over the scene (e.g. the limits the plan keeps); none by default.

    Returns:
        The HTML text (viewer JavaScript and scene inlined; loads nothing from the network).

    Raises:
        InputError: wrong joint count, NaN, times not strictly increasing, bad options.
    """
    window = OfflineWindow()
    vis = meshcat.Visualizer(window=window)
    build_scene(
        vis,
        robot,
        times,
        q,
        waypoints,
        fps=fps,
        color=color,
        view_direction=view_direction,
        max_path_points=max_path_points,
        obstacles=obstacles,
        closest=closest,
        via_points=via_points,
        programmed_path=programmed_path,
    )
    return window.get_scene(
        title=title or f"{_robot_label(robot)}: planned motion", legend=tuple(legend)
    )


def write_animation(
    robot: Any, times: Any, q: Any, path: str | Path, waypoints: Any = None, **options: Any
) -> Path:
    """Write :func:`animation_html` to ``path`` atomically and return the path.

    On bad input nothing is written (the error is raised before the file is touched). The file
    gets the usual permissions for a new file (``0o666`` minus the umask), not the private
    ``0o600`` of the temporary file: it is meant to be opened, shared or served.
    """
    html = animation_html(robot, times, q, waypoints, **options)
    umask = os.umask(0)
    os.umask(umask)
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
        os.chmod(tmp, 0o666 & ~umask)
    return Path(path)


__all__ = [
    "CAMERA_FOV_DEG",
    "CLOSEST_COLOR",
    "MAX_KEY_FRAMES",
    "OBSTACLE_COLOR",
    "OfflineWindow",
    "PATH_COLOR",
    "PROGRAMMED_COLOR",
    "ROBOT_COLOR",
    "SCENE_ROOT",
    "SceneInfo",
    "TrajectoryTable",
    "VIEWER_JS",
    "VIA_COLOR",
    "WAYPOINT_COLOR",
    "animation_html",
    "build_scene",
    "joints_outside_ranges",
    "key_frame_count",
    "read_trajectory_csv",
    "read_trajectory_table",
    "static_page",
    "validate_trajectory",
    "write_animation",
]
