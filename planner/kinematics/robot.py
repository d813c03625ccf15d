"""A serial robot in Pinocchio: loading, forward kinematics and damped-least-squares IK.

``Robot.load(name)`` knows the two IRB 2600 models of the repository (``"irb2600-paper"``,
``"irb2600"``) and the fixed-base arms of example-robot-data; ``Robot.from_urdf(path)`` takes any
URDF of a fixed-base chain of revolute/prismatic joints.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from planner._io import read_text_capped, robot_data_file, robots_dir
from planner.errors import FileFormatError, IKError, InputError, RobotNotFoundError
from planner.kinematics.dh import load_dh

#: Robots of the repository: name -> (URDF, DH table it was generated from), relative to robots/.
BUILTIN_ROBOTS: dict[str, tuple[str, str]] = {
    "irb2600-paper": ("irb2600/irb2600_paper.urdf", "irb2600/paper.dh.toml"),
    "irb2600": ("irb2600/irb2600.urdf", "irb2600/abb.dh.toml"),
}

#: Fixed-base arms of example-robot-data: name -> (tool frame, joints locked at 0).
#: The Panda's two finger joints are locked at 0 (closed), so that nq = 7 (the arm only).
EXAMPLE_ROBOT_DATA_ARMS: dict[str, tuple[str, tuple[str, ...]]] = {
    "ur3": ("tool0", ()),
    "ur5": ("tool0", ()),
    "ur10": ("tool0", ()),
    "ur3_limited": ("tool0", ()),
    "ur5_limited": ("tool0", ()),
    "ur10_limited": ("tool0", ()),
    "panda": ("panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("link_eef", ()),
}

#: Largest URDF text accepted (characters).
MAX_URDF_CHARS = 20_000_000

_DOCTYPE = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def robot_names() -> list[str]:
    """All names :meth:`Robot.load` accepts."""
    return list(BUILTIN_ROBOTS) + list(EXAMPLE_ROBOT_DATA_ARMS)


@dataclass
class IKResult:
    """Outcome of an inverse-kinematics solve.

    Attributes:
        q: joint values (rad or m), shape ``(nq,)``: the solution, or the best attempt when
            ``success`` is False.
        success: True only if the pose errors are within the tolerances and q is inside the
            joint limits.
        position_error: distance between reached and target tool positions (m).
        orientation_error: rotation angle between reached and target tool orientations (rad);
            0 in position-only mode.
        iterations: DLS iterations over all attempts.
        message: what happened (converged / why not, with the residual).
        attempts: number of starts tried (1 + restarts used).
    """

    q: np.ndarray
    success: bool
    position_error: float
    orientation_error: float
    iterations: int
    message: str = ""
    attempts: int = 1


#: Largest number of ``<joint>`` elements accepted in a URDF.
MAX_URDF_JOINTS = 1000
#: Largest |coordinate| (m) of an origin and largest primitive size accepted in a URDF (the
#: example-robot-data arms stay below 2 m; a URDF in mm instead of m is caught).
MAX_URDF_LENGTH_M = 1.0e3

_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def _floats(text: str | None, n: int, what: str, where: str) -> list[float] | None:
    """Parse an attribute of n finite numbers (None if absent); FileFormatError otherwise."""
    if text is None:
        return None
    parts = text.split()
    try:
        vals = [float(v) for v in parts]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise FileFormatError(
            f"{where}: {what} = {text!r}; expected {n} finite number{'s' if n > 1 else ''}"
        )
    return vals


def _check_urdf_text(text: str, where: str) -> None:
    """Refuse URDF text before any XML library expands or resolves anything in it.

    Checks, in order: size (``MAX_URDF_CHARS``), no DOCTYPE/ENTITY declarations (entity bombs,
    external entities), well-formed XML with a ``<robot>`` root and a ``<link>``, at most
    ``MAX_URDF_JOINTS`` joints of known types, and finite numbers in every origin, axis, limit
    and primitive geometry (so that Pinocchio never sees NaN or text where numbers belong).
    """
    if len(text) > MAX_URDF_CHARS:
        raise FileFormatError(
            f"{where}: URDF has {len(text)} characters, more than {MAX_URDF_CHARS}"
        )
    if _DOCTYPE.search(text):
        raise FileFormatError(
            f"{where}: URDF contains a DOCTYPE or ENTITY declaration, which is refused"
        )
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FileFormatError(f"{where}: URDF is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise FileFormatError(f"{where}: URDF root element is <{root.tag}>, expected <robot>")
    if root.find("link") is None:
        raise FileFormatError(f"{where}: URDF has no <link> element")
    joints = root.findall("joint")
    if len(joints) > MAX_URDF_JOINTS:
        raise FileFormatError(
            f"{where}: URDF has {len(joints)} joints, more than {MAX_URDF_JOINTS}"
        )
    for elem in root.iter("origin"):
        for attr in ("xyz", "rpy"):
            vals = _floats(elem.get(attr), 3, f"<origin {attr}>", where)
            if attr == "xyz" and vals is not None and max(map(abs, vals)) > MAX_URDF_LENGTH_M:
                raise FileFormatError(
                    f"{where}: <origin xyz> = {elem.get(attr)!r} is beyond "
                    f"{MAX_URDF_LENGTH_M:g} m (URDF lengths are in metres)"
                )
    for js in joints:
        jname = js.get("name")
        label = f"joint {jname!r}"
        jtype = js.get("type")
        if jtype not in _URDF_JOINT_TYPES:
            raise FileFormatError(
                f"{where}: {label} has type {jtype!r}; expected one of {list(_URDF_JOINT_TYPES)}"
            )
        axis = js.find("axis")
        if axis is not None:
            xyz = _floats(axis.get("xyz"), 3, f"{label} <axis xyz>", where)
            if xyz is not None and jtype != "fixed" and math.hypot(*xyz) < 1e-9:
                raise FileFormatError(f"{where}: {label} <axis xyz> is the zero vector")
        limit = js.find("limit")
        if limit is not None:
            vals = {}
            for attr in ("lower", "upper", "effort", "velocity"):
                v = _floats(limit.get(attr), 1, f"{label} <limit {attr}>", where)
                vals[attr] = None if v is None else v[0]
            for attr in ("effort", "velocity"):
                if vals[attr] is not None and vals[attr] < 0:
                    raise FileFormatError(
                        f"{where}: {label} <limit {attr}> = {vals[attr]:g}; expected >= 0"
                    )
            lo, hi = vals["lower"], vals["upper"]
            if lo is not None and hi is not None and lo > hi:
                raise FileFormatError(
                    f"{where}: {label} <limit> lower = {lo:g} is above upper = {hi:g}"
                )
    for tag, attrs in (
        ("box", {"size": 3}),
        ("cylinder", {"radius": 1, "length": 1}),
        ("sphere", {"radius": 1}),
        ("mesh", {"scale": 3}),
    ):
        for elem in root.iter(tag):
            for attr, n in attrs.items():
                vals = _floats(elem.get(attr), n, f"<{tag} {attr}>", where)
                if vals is None or tag == "mesh":
                    continue
                if min(vals) < 0 or max(vals) > MAX_URDF_LENGTH_M:
                    raise FileFormatError(
                        f"{where}: <{tag} {attr}> = {elem.get(attr)!r}; expected 0 to "
                        f"{MAX_URDF_LENGTH_M:g} m"
                    )


@contextlib.contextmanager
def _stderr_to(buffer: list[str]) -> Iterator[None]:
    """Redirect the process's file descriptor 2 (C++ parser messages) into ``buffer``."""
    fd = 2  # C/C++ code writes to the process's fd 2 whatever sys.stderr is
    try:
        saved = os.dup(fd)
    except OSError:  # no usable stderr: nothing to capture
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            buffer.append(tmp.read(100_000).decode("utf-8", "replace"))


def _parser_message(captured: str) -> str:
    """The first error line printed by urdfdom/console_bridge, without the C++ location."""
    for line in captured.splitlines():
        line = line.strip()
        if line.startswith("Error:"):
            return line[len("Error:") :].strip()
    return ""


class Robot:
    """A fixed-base serial robot with Pinocchio kinematics.

    Attributes:
        name: robot name.
        model: ``pinocchio.Model``.
        data: ``pinocchio.Data`` of ``model`` (used by :meth:`fk` and :meth:`ik`; not thread
            safe: use one Robot per thread).
        visual_model: ``pinocchio.GeometryModel`` of the visual geometry.
        collision_model: ``pinocchio.GeometryModel`` of the collision geometry (the URDF's
            ``<collision>`` elements; empty when it has none), used by
            :class:`planner.kinematics.collision.CollisionChecker`.
        urdf_path: the URDF file (``None`` if built from text).
        package_dirs: folders used to resolve ``package://`` mesh paths.
        nq: number of joint coordinates.
        joint_names: names of the moving joints, base to tool.
        lower, upper: joint limits (rad or m), ``(nq,)``.
        velocity_limits: rad/s (or m/s), ``(nq,)``.
        acceleration_limits, jerk_limits: ``(nq,)`` or ``None`` (URDF has no such fields; the
            IRB 2600 models read them from their DH table when it gives them).
        tool_frame: name of the frame :meth:`fk` and :meth:`ik` work on.
        dh_path: the DH table the URDF was generated from, if known.
    """

    #: Size of the fixed random sample of configurations that seeds IK restarts.
    SEED_SAMPLES = 4096

    def __init__(
        self,
        name: str,
        model: Any,
        visual_model: Any,
        tool_frame: str,
        urdf_path: str | os.PathLike[str] | None = None,
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        acceleration_limits: np.ndarray | None = None,
        jerk_limits: np.ndarray | None = None,
        dh_path: str | os.PathLike[str] | None = None,
        collision_model: Any = None,
    ) -> None:
        if model.nq != model.nv:
            raise InputError(
                f"robot {name!r}: nq = {model.nq} differs from nv = {model.nv} (continuous or "
                "free-flyer joints); only revolute and prismatic joints are supported"
            )
        kinds = [j.shortname() for j in list(model.joints)[1:]]
        odd = [
            (str(n), k)
            for n, k in zip(list(model.names)[1:], kinds, strict=True)
            if not k.startswith(("JointModelR", "JointModelP"))
            or k.startswith(("JointModelRUB", "JointModelPlanar"))
        ]
        if odd:
            raise InputError(
                f"robot {name!r}: unsupported joint types {odd}; only revolute and prismatic "
                "joints are supported"
            )
        if model.nq == 0:
            raise InputError(f"robot {name!r} has no moving joints")
        if not model.existFrame(tool_frame):
            frames = [f.name for f in model.frames]
            raise InputError(
                f"tool frame {tool_frame!r} is not a frame of robot {name!r}; frames: {frames}"
            )
        self.name = name
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.collision_model = pin.GeometryModel() if collision_model is None else collision_model
        self.urdf_path = Path(urdf_path) if urdf_path is not None else None
        self.package_dirs = [str(p) for p in package_dirs] if package_dirs else []
        self.nq = int(model.nq)
        self.joint_names = [str(n) for n in list(model.names)[1:]]
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        self.velocity_limits = np.array(model.velocityLimit, dtype=float)
        self.acceleration_limits = _opt_limits(acceleration_limits, self.nq, "acceleration")
        self.jerk_limits = _opt_limits(jerk_limits, self.nq, "jerk")
        self.tool_frame = tool_frame
        self.dh_path = Path(dh_path) if dh_path is not None else None
        self._fid = model.getFrameId(tool_frame)
        self._seed_q: np.ndarray | None = None
        self._seed_p: np.ndarray | None = None
        self._seed_R: np.ndarray | None = None
        self._seed_c: np.ndarray | None = None
        self._revolute = np.array(
            [
                j.shortname().startswith(("JointModelR", "JointModelRevolute"))
                for j in list(model.joints)[1:]
            ]
        )
        self._sample_lo = np.where(
            self._revolute, np.maximum(self.lower, -math.pi), np.maximum(self.lower, -1.0)
        )
        self._sample_hi = np.where(
            self._revolute, np.minimum(self.upper, math.pi), np.minimum(self.upper, 1.0)
        )
        bad = self._sample_lo >= self._sample_hi
        self._sample_lo[bad] = self.lower[bad]
        self._sample_hi[bad] = self.upper[bad]
        # Upper bound on |tool position| (triangle inequality over the fixed placements);
        # valid when every joint is revolute.
        if np.all(self._revolute):
            frame = model.frames[self._fid]
            reach = sum(
                float(np.linalg.norm(model.jointPlacements[i].translation))
                for i in range(1, model.njoints)
            )
            self._reach = reach + float(np.linalg.norm(frame.placement.translation))
        else:
            self._reach = math.inf
        self._base_origin = np.zeros(3)

    def __repr__(self) -> str:
        return f"Robot(name={self.name!r}, nq={self.nq}, tool_frame={self.tool_frame!r})"

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        tool_frame: str = "tool0",
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        name: str | None = None,
        dh_path: str | os.PathLike[str] | None = None,
        lock_joints: dict[str, float] | None = None,
    ) -> Robot:
        """Load a robot from a URDF file.

        Args:
            path: URDF file.
            tool_frame: frame used by :meth:`fk` / :meth:`ik`.
            package_dirs: folders to resolve ``package://`` meshes (the URDF's folder is added).
            name: robot name (default: the URDF's ``<robot name>``).
            dh_path: DH table (TOML) the URDF was generated from; its acceleration and jerk
                limits (if any) become ``acceleration_limits`` / ``jerk_limits``.
            lock_joints: joints to remove, locked at the given value (rad or m).

        Raises:
            FileFormatError: malformed URDF (not XML, DOCTYPE/ENTITY declarations, rejected by
                Pinocchio) or DH table.
            InputError: unknown tool frame or lock joint, unsupported joint types.
        """
        p = Path(path)
        text = read_text_capped(p, MAX_URDF_CHARS, "URDF file", "XML")
        return cls.from_urdf_string(
            text,
            tool_frame=tool_frame,
            package_dirs=[*(package_dirs or []), p.resolve().parent],
            name=name,
            urdf_path=p,
            dh_path=dh_path,
            lock_joints=lock_joints,
        )

    @classmethod
    def from_urdf_string(
        cls,
        text: str,
        tool_frame: str = "tool0",
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        name: str | None = None,
        urdf_path: str | os.PathLike[str] | None = None,
        dh_path: str | os.PathLike[str] | None = None,
        lock_joints: dict[str, float] | None = None,
    ) -> Robot:
        """Like :meth:`from_urdf`, from URDF text."""
        where = str(urdf_path) if urdf_path is not None else "<urdf string>"
        _check_urdf_text(text, where)
        dirs = [str(d) for d in (package_dirs or [])]
        captured: list[str] = []
        try:
            with _stderr_to(captured):
                model = pin.buildModelFromXML(text)
                visual = pin.buildGeomFromUrdfString(
                    model, text, pin.GeometryType.VISUAL, package_dirs=dirs
                )
                collision = pin.buildGeomFromUrdfString(
                    model, text, pin.GeometryType.COLLISION, package_dirs=dirs
                )
        except (RuntimeError, ValueError) as exc:
            lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
            # Pinocchio's messages start with a C++ location ("From file: ..."); skip it
            text_lines = [
                ln.removeprefix("message:").strip()
                for ln in lines
                if not ln.startswith(("From file:", "in function:", "at line:"))
            ]
            msg = _parser_message("".join(captured)) or (
                text_lines[0] if text_lines else (lines[0] if lines else type(exc).__name__)
            )
            raise FileFormatError(f"{where}: URDF rejected by Pinocchio: {msg}") from None
        if captured and captured[0].strip():
            sys.stderr.write(captured[0])  # warnings of a successful parse stay visible
        if lock_joints:
            model, (visual, collision) = _lock(model, [visual, collision], lock_joints, where)
        acc = jerk = None
        if dh_path is not None:
            table = load_dh(dh_path)
            acc, jerk = table.acceleration, table.jerk
            if table.joint_names != [str(n) for n in list(model.names)[1:]]:
                raise FileFormatError(
                    f"DH table {dh_path} has joints {table.joint_names}, the URDF "
                    f"{list(model.names)[1:]}"
                )
        return cls(
            name=name or model.name,
            model=model,
            visual_model=visual,
            tool_frame=tool_frame,
            urdf_path=urdf_path,
            package_dirs=dirs,
            acceleration_limits=acc,
            jerk_limits=jerk,
            dh_path=dh_path,
            collision_model=collision,
        )

    @classmethod
    def load(cls, name: str, payload_kg: float | None = None) -> Robot:
        """Load a robot by name (optionally carrying a payload, see :meth:`with_payload`).

        ``"irb2600-paper"`` (``robots/irb2600/irb2600_paper.urdf``, paper convention, 80 deg/s),
        ``"irb2600"`` (``robots/irb2600/irb2600.urdf``, ABB convention, datasheet limits and the
        assumed acceleration/jerk limits of ``abb.dh.toml``), or a fixed-base arm of
        example-robot-data (see :data:`EXAMPLE_ROBOT_DATA_ARMS`; the Panda's fingers are locked).
        ``payload_kg`` (kg) adds a payload at the tool frame, at the centre of mass of the DH
        table's rated ``[payload]`` when it has one (IRB 2600: 0.1 m along the flange axis,
        ASSUMPTION), else at the tool frame's origin as a point mass.

        Raises:
            RobotNotFoundError: unknown name (the message lists the valid ones).
            InputError: a negative or non-finite ``payload_kg``.
            DataFileNotFoundError: the robot's data file is missing (a broken install or a
                wrong ``PLANNER_ROBOTS_DIR``).
        """
        if not isinstance(name, str):
            raise RobotNotFoundError(
                f"robot name must be a string, got {type(name).__name__} {name!r}; valid "
                f"names: {', '.join(robot_names())}"
            )
        if payload_kg is not None:
            return cls.load(name).with_payload(payload_kg)
        if name in BUILTIN_ROBOTS:
            urdf, dh = BUILTIN_ROBOTS[name]
            urdf_path, dh_path = robot_data_file(urdf), robot_data_file(dh)
            return cls.from_urdf(
                urdf_path,
                tool_frame="tool0",
                package_dirs=[robots_dir()],
                name=name,
                dh_path=dh_path,
            )
        if name in EXAMPLE_ROBOT_DATA_ARMS:
            from example_robot_data import robots_loader

            tool, locked = EXAMPLE_ROBOT_DATA_ARMS[name]
            loader = robots_loader.loader(name)
            wrapper = loader.robot
            model, visual = wrapper.model, wrapper.visual_model
            collision = wrapper.collision_model
            if locked:
                model, (visual, collision) = _lock(
                    model, [visual, collision], dict.fromkeys(locked, 0.0), name
                )
            return cls(
                name=name,
                model=model,
                visual_model=visual,
                tool_frame=tool,
                urdf_path=loader.df_path,
                package_dirs=[loader.model_path],
                collision_model=collision,
            )
        raise RobotNotFoundError(f"unknown robot {name!r}; valid names: {', '.join(robot_names())}")

    # ------------------------------------------------------------------ checks
    def check_q(self, q: Any) -> np.ndarray:
        """Return q as a float array of shape ``(nq,)``; raise InputError otherwise."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise InputError(
                f"q must have {self.nq} joint values for robot {self.name!r}, got shape {q.shape}"
            )
        if not np.isfinite(q).all():
            raise InputError(f"q contains NaN or infinite values: {q.tolist()}")
        return q

    def within_limits(self, q: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """True where ``lower - tol <= q <= upper + tol`` for every joint; q ``(..., nq)``."""
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)

    # ------------------------------------------------------------------ FK
    def fk(self, q: Any) -> np.ndarray:
        """Tool-frame pose in the base frame (m), shape ``(4, 4)``, for q ``(nq,)``."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,) or not np.isfinite(q).all():
            self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self._fid).homogeneous

    def fk_batch(self, Q: Any) -> np.ndarray:
        """Tool poses for many configurations: Q ``(m, nq)`` -> ``(m, 4, 4)``."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InputError(f"Q must have shape (m, {self.nq}), got {Q.shape}")
        if not np.isfinite(Q).all():
            raise InputError("Q contains NaN or infinite values")
        out = np.empty((Q.shape[0], 4, 4))
        model, data, fid = self.model, self.data, self._fid
        for k in range(Q.shape[0]):
            pin.forwardKinematics(model, data, Q[k])
            out[k] = pin.updateFramePlacement(model, data, fid).homogeneous
        return out

    # ------------------------------------------------------------------ IK
    def _target(self, target: Any) -> tuple[pin.SE3, bool]:
        if isinstance(target, pin.SE3):
            if not (np.isfinite(target.translation).all() and np.isfinite(target.rotation).all()):
                raise InputError(
                    "target pose (pinocchio.SE3) contains NaN or infinite values: translation "
                    f"{np.asarray(target.translation).tolist()}"
                )
            return target.copy(), False
        if isinstance(target, (str, bytes)) or target is None:
            raise InputError(
                f"target must be a (4, 4) pose, a pinocchio.SE3 or a (3,) position in m, got "
                f"{target!r}"
            )
        try:
            np.asarray(target, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"target must be a (4, 4) pose, a pinocchio.SE3 or a (3,) position of numbers "
                f"(m), got {type(target).__name__}"
            ) from None
        T = np.asarray(target, dtype=float)
        if T.shape == (3,):
            if not np.isfinite(T).all():
                raise InputError(f"target position contains NaN/inf: {T.tolist()}")
            return pin.SE3(np.eye(3), T.copy()), True
        if T.shape != (4, 4):
            raise InputError(f"target must be a (4, 4) pose or a (3,) position, got {T.shape}")
        if not np.isfinite(T).all():
            raise InputError("target pose contains NaN or infinite values")
        R = T[:3, :3]
        dev = float(np.abs(R.T @ R - np.eye(3)).max())
        if dev > 1e-6 or np.linalg.det(R) < 0 or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-12:
            raise InputError(
                f"target is not a rigid transform (|R^T R - I| = {dev:.3g}, det R = "
                f"{np.linalg.det(R):.6g}, last row {T[3].tolist()})"
            )
        if dev > 1e-12:  # re-orthonormalise mildly noisy rotations
            u, _, vt = np.linalg.svd(R)
            R = u @ vt
        return pin.SE3(R.copy(), T[:3, 3].copy()), False

    def _errors(self, q: np.ndarray, oMdes: pin.SE3, position_only: bool) -> tuple[float, float]:
        pin.forwardKinematics(self.model, self.data, q)
        oMf = pin.updateFramePlacement(self.model, self.data, self._fid)
        pe = float(np.linalg.norm(oMf.translation - oMdes.translation))
        if position_only:
            return pe, 0.0
        oe = float(np.linalg.norm(pin.log3(oMf.rotation.T @ oMdes.rotation)))
        return pe, oe

    def _dls(
        self,
        q: np.ndarray,
        oMdes: pin.SE3,
        position_only: bool,
        max_iter: int,
        eps: float,
        max_step: float,
    ) -> tuple[np.ndarray, int]:
        """One damped-least-squares descent from q; returns (q, iterations)."""
        model, data, fid = self.model, self.data, self._fid
        lo, hi = self.lower, self.upper
        LOCAL = pin.ReferenceFrame.LOCAL
        LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        p_des = oMdes.translation
        dim = 3 if position_only else 6
        eye = np.eye(dim)
        best_norm, best_it, best_q = math.inf, 0, q
        sigma_eps2 = 0.05**2  # squared singular-value threshold below which damping grows
        lam_max = 1e-2
        it = 0
        for it in range(1, max_iter + 1):  # noqa: B007
            pin.forwardKinematics(model, data, q)
            oMf = pin.updateFramePlacement(model, data, fid)
            if position_only:
                e = oMf.translation - p_des
            else:
                iMd = oMf.actInv(oMdes)
                e = pin.log6(iMd).vector
            nrm = float(np.sqrt(e @ e))
            if nrm < best_norm * 0.999:
                best_norm, best_it, best_q = nrm, it, q
            if nrm < eps:
                return q, it
            if it - best_it > 12:  # stagnating (limit or local minimum): give up this start
                return best_q, it
            if position_only:
                J = pin.computeFrameJacobian(model, data, q, fid, LWA)[:3]
            else:
                J = pin.computeFrameJacobian(model, data, q, fid, LOCAL)
                J = -pin.Jlog6(iMd.inverse()) @ J
            v = self._dls_step(J, e, nrm, eye, lam_max, sigma_eps2)
            # active set: joints at a limit that the step pushes outward are frozen, re-solve
            for _ in range(2):
                out = ((q <= lo) & (v < 0.0)) | ((q >= hi) & (v > 0.0))
                if not out.any():
                    break
                J = J.copy()
                J[:, out] = 0.0
                v = self._dls_step(J, e, nrm, eye, lam_max, sigma_eps2)
                v[out] = 0.0
            vmax = float(np.abs(v).max())
            if vmax > max_step:
                v *= max_step / vmax
            # revolute/prismatic joints only (nq == nv): integration is an addition
            q = np.minimum(np.maximum(q + v, lo), hi)
        return best_q, it

    @staticmethod
    def _dls_step(
        J: np.ndarray,
        e: np.ndarray,
        nrm: float,
        eye: np.ndarray,
        lam_max: float,
        sigma_eps2: float,
    ) -> np.ndarray:
        """Damped step ``-J^T (J J^T + lambda I)^-1 e`` with singularity-dependent lambda."""
        JJt = J @ J.T
        lam = 1e-12
        if nrm > 1e-3:
            s2 = float(np.linalg.eigvalsh(JJt)[0])
            if s2 < sigma_eps2:
                # grows near singularities, vanishes as the error does (keeps fast convergence)
                lam += lam_max * (1.0 - max(s2, 0.0) / sigma_eps2) ** 2 * min(1.0, nrm)
        else:
            # close to the target: skip the eigenvalue, bound the damping by the error instead
            lam += lam_max * nrm
        return -J.T @ np.linalg.solve(JJt + lam * eye, e)

    def _shift_revolute(self, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Shift revolute joints by multiples of 2 pi toward ref, staying within limits."""
        ks = 2.0 * math.pi * np.arange(-3, 4)
        C = q[:, None] + ks[None, :]
        ok = (C >= self.lower[:, None]) & (C <= self.upper[:, None])
        ok |= ks[None, :] == 0.0
        dist = np.where(ok, np.abs(C - ref[:, None]), np.inf)
        best = C[np.arange(self.nq), np.argmin(dist, axis=1)]
        return np.where(self._revolute, best, q)

    def _nearest_seeds(self, oMdes: pin.SE3, position_only: bool, k: int) -> list[np.ndarray]:
        """The k configurations of a fixed random sample whose tool poses are nearest the target.

        Distance: ``|p_i - p|^2 + w^2 |R_i - R|_F^2`` with w = 0.25 m (one matrix-vector product
        over the sample). The sample (``SEED_SAMPLES`` configurations, seed 0) is built on first
        use.
        """
        if self._seed_q is None:
            rng = np.random.default_rng(0)
            Q = rng.uniform(self._sample_lo, self._sample_hi, (self.SEED_SAMPLES, self.nq))
            T = self.fk_batch(Q)
            P, R = T[:, :3, 3], T[:, :3, :3].reshape(-1, 9)
            self._seed_q = Q
            self._seed_p = np.ascontiguousarray(-2.0 * P)
            self._seed_R = np.ascontiguousarray(-2.0 * 0.25**2 * R)
            self._seed_c = np.einsum("ij,ij->i", P, P)
        d = self._seed_c + self._seed_p @ oMdes.translation
        if not position_only:
            d = d + self._seed_R @ oMdes.rotation.reshape(9)
        k = min(k, d.size)
        idx = np.argpartition(d, k - 1)[:k] if k < d.size else np.arange(d.size)
        idx = idx[np.argsort(d[idx], kind="stable")]
        return [self._seed_q[i] for i in idx]

    def ik(
        self,
        target: Any,
        q0: Any = None,
        position_only: bool = False,
        pos_tol: float = 1e-6,
        rot_tol: float = 1e-6,
        max_iter: int = 100,
        restarts: int = 40,
        seed: int | np.random.Generator | None = 0,
        closest: bool = False,
        raise_on_failure: bool = False,
        max_step: float = 0.5,
    ) -> IKResult:
        """Inverse kinematics of the tool frame by damped least squares (Pinocchio).

        The error is ``log6(oMf^-1 oMdes)`` in the tool's local frame, the Jacobian
        ``-Jlog6(iMd^-1) J_local`` (position only: the world-aligned translational Jacobian),
        the step ``v = -J^T (J J^T + lambda I)^-1 e`` with lambda growing as the smallest
        singular value of J falls below 0.05, each step clipped to ``max_step`` (rad) and
        projected onto the joint limits (joints at a limit that the step pushes outward are
        frozen and the step re-solved). Starts: ``q0`` if given; then the configurations of a
        fixed sample of 4096 whose tool poses are nearest the target (half of ``restarts``);
        then random configurations in range (seeded). Without ``q0`` the first start is the
        nearest sample configuration.

        Args:
            target: ``(4, 4)`` pose or ``pinocchio.SE3`` (m), or a ``(3,)`` position (implies
                ``position_only``).
            q0: start configuration ``(nq,)``; also the reference when ``closest``.
            position_only: ignore the orientation.
            pos_tol: position tolerance (m) for ``success``.
            rot_tol: orientation tolerance (rad) for ``success``.
            max_iter: iterations per start.
            restarts: random restarts after the first start.
            seed: seed or generator for the restarts.
            closest: try every start and return the solution nearest q0 (revolute joints
                shifted by 2 pi when that brings them nearer within the limits).
            raise_on_failure: raise :class:`IKError` instead of returning ``success=False``.
            max_step: largest joint step per iteration (rad or m).

        Returns:
            IKResult; ``success`` is True only if both errors are within tolerance.
        """
        max_iter = _int_arg("max_iter", max_iter, 1)
        restarts = _int_arg("restarts", restarts, 0)
        pos_tol = _positive_arg("pos_tol", pos_tol, "m")
        rot_tol = _positive_arg("rot_tol", rot_tol, "rad")
        max_step = _positive_arg("max_step", max_step, "rad or m")
        rng = _rng_arg(seed)
        oMdes, pos_only_target = self._target(target)
        position_only = bool(position_only) or pos_only_target
        if q0 is None:
            q_start = 0.5 * (self._sample_lo + self._sample_hi)
            ref = None
        else:
            q_start = np.clip(self.check_q(q0), self.lower, self.upper)
            ref = q_start
        eps = 1e-6 * min(pos_tol, rot_tol)
        dist = float(np.linalg.norm(oMdes.translation - self._base_origin))
        unreachable = dist > self._reach * (1 + 1e-9) + pos_tol
        n_starts = 1 if unreachable else 1 + restarts

        n_near = min(restarts, max(restarts // 2, 1)) if restarts else 0
        near: list[np.ndarray] = []
        if q0 is None and not unreachable:
            # no start given: begin from the sampled configuration whose pose is nearest
            near = self._nearest_seeds(oMdes, position_only, n_near + 1)
            q_start, near = near[0], near[1:]
        total_it = 0
        best: tuple[float, np.ndarray, float, float] | None = None
        sols: list[tuple[np.ndarray, float, float]] = []
        attempts = 0
        for k in range(n_starts):
            attempts += 1
            if k == 0:
                qs = q_start
            elif k <= n_near:
                if not near:  # built only when the start q0 has failed
                    near = self._nearest_seeds(oMdes, position_only, n_near)
                qs = near[k - 1]
            else:
                qs = rng.uniform(self._sample_lo, self._sample_hi)
            q, it = self._dls(qs, oMdes, position_only, max_iter, eps, max_step)
            total_it += it
            pe, oe = self._errors(q, oMdes, position_only)
            score = pe + oe
            if best is None or score < best[0]:
                best = (score, q, pe, oe)
            if pe <= pos_tol and oe <= rot_tol:
                if not closest:
                    sols = [(q, pe, oe)]
                    break
                sols.append((q, pe, oe))

        if sols:
            if closest and ref is not None:
                shifted = [(self._shift_revolute(q, ref), pe, oe) for q, pe, oe in sols]
                q, pe, oe = min(shifted, key=lambda s: float(np.linalg.norm(s[0] - ref)))
            else:
                q, pe, oe = sols[0]
            msg = (
                f"converged: position error {pe:.3g} m, orientation error {oe:.3g} rad "
                f"after {attempts} start(s)"
            )
            return IKResult(q.copy(), True, pe, oe, total_it, msg, attempts)

        assert best is not None
        _, q, pe, oe = best
        if unreachable:
            why = (
                f"target is {dist:.4g} m from the base origin, farther than the reach "
                f"bound {self._reach:.4g} m"
            )
        else:
            why = f"no start of {attempts} converged"
        msg = (
            f"IK failed for target position {np.round(oMdes.translation, 6).tolist()} m: "
            f"{why}; best residual: position {pe:.3g} m, orientation {oe:.3g} rad"
        )
        if raise_on_failure:
            raise IKError(msg)
        return IKResult(q.copy(), False, pe, oe, total_it, msg, attempts)

    def ik_closest(self, target: Any, q0: Any, **kwargs: Any) -> IKResult:
        """IK solution nearest ``q0`` among all starts (``ik(..., closest=True)``)."""
        return self.ik(target, q0=q0, closest=True, **kwargs)

    # ------------------------------------------------------------------ dynamics
    #: Payload (kg) added by :meth:`with_payload` (0: none).
    payload_kg: float = 0.0

    @property
    def effort_limits(self) -> np.ndarray | None:
        """Joint torque (force) limits (N m or N), ``(nq,)``, from the URDF ``<limit effort>``.

        ``None`` when the URDF gives no positive effort; a joint whose effort is 0 or missing
        while others have one gets ``inf`` (unlimited).
        """
        e = np.array(self.model.effortLimit, dtype=float)
        if e.shape != (self.nq,) or not np.any(np.isfinite(e) & (e > 0)):
            return None
        return np.where(np.isfinite(e) & (e > 0), e, np.inf)

    @property
    def link_names(self) -> list[str]:
        """Name of the link each moving joint carries (its first body frame), ``nq`` names."""
        names = []
        for jid in range(1, self.model.njoints):
            body = [
                f.name
                for f in self.model.frames
                if f.type == pin.FrameType.BODY and f.parentJoint == jid
            ]
            names.append(str(body[0]) if body else self.joint_names[jid - 1])
        return names

    @property
    def link_masses(self) -> np.ndarray:
        """Mass carried by each moving joint (kg), ``(nq,)`` (merged fixed links included)."""
        return np.array([self.model.inertias[j].mass for j in range(1, self.model.njoints)])

    @property
    def has_inertias(self) -> bool:
        """True when every moving link has a positive mass (dynamics can be computed)."""
        return bool(np.all(self.link_masses > 0))

    @property
    def total_mass(self) -> float:
        """Mass of the whole model (kg): base and links (and the payload, if any)."""
        return float(sum(self.model.inertias[j].mass for j in range(self.model.njoints)))

    def massless_links(self) -> list[str]:
        """Names of the moving links without mass (empty when :attr:`has_inertias`)."""
        return [n for n, m in zip(self.link_names, self.link_masses, strict=True) if not m > 0]

    def require_inertias(self, what: str = "dynamics") -> None:
        """Raise :class:`InputError` naming the massless links unless :attr:`has_inertias`."""
        missing = self.massless_links()
        if missing:
            raise InputError(
                f"robot {self.name!r} has no inertial data for links {missing} (mass 0), so "
                f"{what} cannot be computed; give every moving link an <inertial> (a DH table: "
                "[joints.inertial])"
            )

    def _states(self, what: str, *arrays: Any) -> tuple[list[np.ndarray], bool]:
        """Validate joint arrays ``(nq,)`` or ``(m, nq)`` (broadcast together) -> 2-D copies."""
        self.require_inertias(what)
        out = []
        for name, a in zip(("q", "qd", "qdd/tau")[: len(arrays)], arrays, strict=False):
            x = np.asarray(a, dtype=float)
            if x.ndim not in (1, 2) or x.shape[-1] != self.nq:
                raise InputError(
                    f"{what}: {name} must have shape ({self.nq},) or (m, {self.nq}), got {x.shape}"
                )
            if not np.isfinite(x).all():
                raise InputError(f"{what}: {name} contains NaN or infinite values")
            out.append(x)
        single = all(x.ndim == 1 for x in out)
        try:
            b = np.broadcast_arrays(*[np.atleast_2d(x) for x in out])
        except ValueError:
            shapes = [x.shape for x in out]
            raise InputError(f"{what}: shapes {shapes} do not match") from None
        return [np.ascontiguousarray(x) for x in b], single

    def inverse_dynamics(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """Joint torques ``tau = M(q) qdd + C(q, qd) qd + g(q)`` (N m) by RNEA (Pinocchio).

        Args:
            q, qd, qdd: rad, rad/s, rad/s^2; each ``(nq,)`` or ``(m, nq)`` (broadcast).

        Returns:
            ``(nq,)`` or ``(m, nq)`` torques (N m; N for prismatic joints).

        Raises:
            InputError: wrong shapes, NaN, or a robot without inertias (names the links).
        """
        (Q, V, A), single = self._states("inverse dynamics", q, qd, qdd)
        model, data = self.model, self.data
        out = np.empty_like(Q)
        for k in range(Q.shape[0]):
            out[k] = pin.rnea(model, data, Q[k], V[k], A[k])
        return out[0] if single else out

    def gravity(self, q: Any) -> np.ndarray:
        """Gravity torques ``g(q)`` (N m): q ``(nq,)`` or ``(m, nq)`` -> the same shape."""
        (Q,), single = self._states("gravity torque", q)
        model, data = self.model, self.data
        out = np.empty_like(Q)
        for k in range(Q.shape[0]):
            out[k] = pin.computeGeneralizedGravity(model, data, Q[k])
        return out[0] if single else out

    def nonlinear_effects(self, q: Any, qd: Any) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques ``C(q, qd) qd + g(q)`` (N m).

        q, qd ``(nq,)`` or ``(m, nq)`` -> the same shape.
        """
        (Q, V), single = self._states("nonlinear effects", q, qd)
        model, data = self.model, self.data
        out = np.empty_like(Q)
        for k in range(Q.shape[0]):
            out[k] = pin.nonLinearEffects(model, data, Q[k], V[k])
        return out[0] if single else out

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space mass matrix ``M(q)`` (kg m^2) by CRBA, symmetric.

        q ``(nq,)`` -> ``(nq, nq)``; q ``(m, nq)`` -> ``(m, nq, nq)``.
        """
        (Q,), single = self._states("mass matrix", q)
        model, data = self.model, self.data
        out = np.empty((Q.shape[0], self.nq, self.nq))
        for k in range(Q.shape[0]):
            out[k] = pin.crba(model, data, Q[k])
        # older Pinocchio bindings fill only the upper triangle: symmetric from it, always
        out = np.triu(out) + np.swapaxes(np.triu(out, 1), -1, -2)
        return out[0] if single else out

    def forward_dynamics(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """Joint accelerations ``qdd = M(q)^-1 (tau - C(q, qd) qd - g(q))`` (rad/s^2) by ABA.

        q, qd, tau ``(nq,)`` or ``(m, nq)`` (rad, rad/s, N m) -> the same shape.
        """
        (Q, V, T), single = self._states("forward dynamics", q, qd, tau)
        model, data = self.model, self.data
        out = np.empty_like(Q)
        for k in range(Q.shape[0]):
            out[k] = pin.aba(model, data, Q[k], V[k], T[k])
        return out[0] if single else out

    def with_payload(
        self,
        mass_kg: float,
        com: Any = None,
        inertia: Any = None,
    ) -> Robot:
        """A copy of this robot carrying a rigid payload fixed to the tool frame.

        Args:
            mass_kg: payload mass (kg), >= 0 (0 returns an unchanged copy).
            com: payload centre of mass in the tool frame (m), ``(3,)``; default: the DH table's
                rated ``[payload]`` com when the robot has one, else the tool frame's origin.
            inertia: ``(3, 3)`` tensor about the com (kg m^2) in tool-frame axes; default: the
                DH table's rated payload tensor scaled by ``mass_kg / rated mass``, else zero (a
                point mass).

        Returns:
            A new :class:`Robot` (same name, :attr:`payload_kg` set) whose last joint carries the
            payload; the original robot is unchanged.

        Raises:
            InputError: negative or non-finite mass, bad com or tensor shapes or values.
        """
        from planner.kinematics.inertia import validate_inertial

        m = float(mass_kg) if isinstance(mass_kg, (int, float, np.floating)) else math.nan
        if not (math.isfinite(m) and 0.0 <= m <= 1.0e5):
            raise InputError(f"payload mass = {mass_kg!r} kg; expected a finite value 0..1e5 kg")
        rated = load_dh(self.dh_path).payload if self.dh_path is not None else None
        if com is None:
            com = rated.com if rated is not None else (0.0, 0.0, 0.0)
        if inertia is None:
            if rated is not None and rated.mass > 0:
                inertia = rated.matrix * (m / rated.mass)
            else:
                inertia = np.zeros((3, 3))
        c = np.asarray(com, dtype=float)
        II = np.asarray(inertia, dtype=float)
        if c.shape != (3,) or II.shape != (3, 3):
            raise InputError(
                f"payload com must be (3,) m and inertia (3, 3) kg m^2, got {c.shape}, {II.shape}"
            )
        if not np.allclose(II, II.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(II).max()))):
            raise InputError(f"payload inertia must be symmetric, got {II.tolist()}")
        model = self.model.copy()
        if m > 0:
            six = (II[0, 0], II[1, 1], II[2, 2], II[0, 1], II[0, 2], II[1, 2])
            validate_inertial(m, c.tolist(), six, "payload", allow_point_mass=True)
            frame = model.frames[self._fid]
            body = frame.placement.act(pin.Inertia(m, c, II))  # expressed in the joint frame
            model.appendBodyToJoint(frame.parentJoint, body, pin.SE3.Identity())
        robot = Robot(
            name=self.name,
            model=model,
            visual_model=self.visual_model,
            tool_frame=self.tool_frame,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
            acceleration_limits=self.acceleration_limits,
            jerk_limits=self.jerk_limits,
            dh_path=self.dh_path,
        )
        robot.payload_kg = self.payload_kg + m
        return robot


def _int_arg(name: str, value: Any, minimum: int) -> int:
    """An integer argument >= minimum (bools and non-integral floats refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _positive_arg(name: str, value: Any, unit: str) -> float:
    """A finite number > 0."""
    if isinstance(value, bool):
        raise InputError(f"{name} must be a finite number > 0 ({unit}), got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a finite number > 0 ({unit}), got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name} must be a finite number > 0 ({unit}), got {value!r}")
    return v


def _rng_arg(seed: Any) -> np.random.Generator:
    """A Generator from None, a non-negative integer, a SeedSequence or a Generator."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, np.random.SeedSequence):
        return np.random.default_rng(seed)
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
    ):
        raise InputError(
            f"seed must be None, a non-negative integer or a numpy Generator, got {seed!r}"
        )
    return np.random.default_rng(seed)


def _opt_limits(x: np.ndarray | None, nq: int, what: str) -> np.ndarray | None:
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    if x.shape != (nq,) or not np.all(np.isfinite(x)) or np.any(x <= 0):
        raise InputError(f"{what} limits must be {nq} positive finite values, got {x.tolist()}")
    return x


def _lock(
    model: Any, geoms: list[Any], joints: dict[str, float], where: str
) -> tuple[Any, list[Any]]:
    """Remove joints from a model, locked at the given values; reduce its geometry models too."""
    q_ref = pin.neutral(model)
    ids = []
    if not isinstance(joints, dict):
        raise InputError(
            f"{where}: lock_joints must be a dict {{joint name: value}}, got "
            f"{type(joints).__name__}"
        )
    for jname, val in joints.items():
        if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
            raise InputError(
                f"{where}: lock_joints[{jname!r}] = {val!r}; expected a finite number (rad or m)"
            )
        if not math.isfinite(float(val)):
            raise InputError(
                f"{where}: lock_joints[{jname!r}] = {val!r}; expected a finite number (rad or m)"
            )
        if not isinstance(jname, str) or not model.existJointName(jname):
            raise InputError(
                f"{where}: cannot lock {jname!r}: no such joint; joints: {list(model.names)[1:]}"
            )
        jid = model.getJointId(jname)
        iq = model.joints[jid].idx_q
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if not lo <= float(val) <= hi:
            raise InputError(
                f"{where}: lock_joints[{jname!r}] = {float(val):g} is outside the joint's range "
                f"[{lo:g}, {hi:g}]"
            )
        ids.append(jid)
        q_ref[iq] = float(val)
    reduced, reduced_geoms = pin.buildReducedModel(model, geoms, ids, q_ref)
    return reduced, list(reduced_geoms)


__all__ = [
    "Robot",
    "IKResult",
    "load_robot",
    "robot_names",
    "BUILTIN_ROBOTS",
    "EXAMPLE_ROBOT_DATA_ARMS",
]


def load_robot(spec: str, tool_frame: str = "tool0", relative_to: Path | None = None) -> Any:
    """A :class:`planner.Robot` from a robot name (``Robot.load``) or a URDF file path.

    ``relative_to``: the task file that names the robot; a relative URDF path is looked up beside
    it first (then in the current folder), so a task file and its URDF can travel together.
    """
    p = Path(spec)
    if relative_to is not None and not p.is_absolute():
        beside = Path(relative_to).parent / p
        if beside.is_file():
            p = beside
    if p.suffix.lower() == ".urdf" or p.is_file():
        if not p.is_file():
            where = f" (nor beside {relative_to})" if relative_to is not None else ""
            raise InputError(
                f"robot file {spec} does not exist{where}; expected a robot name or a URDF file"
            )
        return Robot.from_urdf(p, tool_frame=tool_frame)
    return Robot.load(spec)
