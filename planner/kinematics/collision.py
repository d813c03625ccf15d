"""Collision geometry, obstacles and certified clearance along a motion (Pinocchio + coal).

:class:`CollisionChecker` puts a robot's collision geometry (``Robot.collision_model``) and fixed
:class:`Obstacle` s (on the universe joint, poses in the robot's base frame) into one Pinocchio
``GeometryModel`` and checks two kinds of pairs:

* robot - obstacle: every robot geometry against every obstacle; each must stay ``margin`` (m)
  away (``required`` distance = margin);
* self: geometries of two different links, required distance 0, except pairs of
  - adjacent links: joined by one joint, or by joints at one point (zero-length links between
    them, e.g. the forearm and the flange side of a spherical wrist);
  - links the user allows (``allowed_pairs``, by link or obstacle names);
  - links an SRDF disables (``<disable_collisions>``; by default the SRDF that ships with an
    example-robot-data arm loaded by name, e.g. the Panda's);
  - geometries already in contact (distance <= 0) in the home configuration (default: zero,
    clipped into the limits), as MoveIt does: housings that overlap by design, never a
    collision the plan could avoid. Per geometry pair: other geometries of the two links stay
    checked.
  :attr:`CollisionChecker.skipped` lists every pair left out and why.

Distances are coal's signed distances (negative = penetration depth for primitives; meshes
report 0 or a small value when they intersect).

Speed: each geometry also gets a *bounding capsule* (a segment inside the shape and a radius
such that the capsule contains it: the axis of a cylinder or capsule, the longest axis of a box,
the centre of a sphere or mesh). The distance between two bounding capsules (closed form,
vectorised over configurations and pairs in numpy) is a lower bound of the true distance, so
:meth:`CollisionChecker.min_distance` calls coal only for the few pairs whose bound is below the
best exact distance found so far (and none at all for configurations whose bound exceeds a
``cutoff``).

Certified clearance (see docs/collisions.md for the derivation): a point of the geometry carried
by joints ``j`` moves at most ``sum_j |qd_j| L_j`` (m/s), where the lever arm ``L_j`` bounds the
distance from joint j's axis to any point of that geometry over all configurations (1 for a
prismatic joint). For a pair, ``s = sum_j V_j W_pj`` bounds how fast its distance can change
(``W`` sums the lever arms of both sides, only over joints between the two bodies for self
pairs). Between samples ``t_a, t_b = t_a + h`` with distances ``d_a, d_b``, the distance is at
least ``max(d_a - s (t - t_a), d_b - s (t_b - t))`` >= ``(d_a + d_b - s h) / 2``, a guaranteed
lower bound of the true distance on the whole interval. :meth:`CollisionChecker.clearance_of`
picks the step ``h = 2 tol / s_max`` (the bound then lies at most ``tol`` below the samples) and
bisects only the intervals whose bound stays below the target (:meth:`clearance_along`).
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from planner.errors import CollisionError, FileFormatError, InputError

__all__ = [
    "SHAPES",
    "ClearanceResult",
    "CollisionChecker",
    "MinDistances",
    "Obstacle",
    "SkippedPair",
    "check_waypoints_clear",
    "segment_distance",
    "srdf_disabled_pairs",
]

#: Obstacle shapes and the sizes they take (m).
SHAPES: dict[str, tuple[str, ...]] = {
    "box": ("x", "y", "z"),  # full edge lengths
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),  # length along the local z axis
    "capsule": ("radius", "length"),  # length of the cylindrical part (between sphere centres)
}
#: Largest number of samples a clearance check may use.
MAX_SAMPLES = 2_000_000
#: Bisection rounds of :meth:`CollisionChecker.clearance_of` at most.
MAX_REFINE_ROUNDS = 30
#: Pair lower bounds are evaluated in chunks of about this many (configuration, pair) entries.
_CHUNK_ENTRIES = 1 << 14
#: Amount (m) taken off a convex-hull distance so that it stays a lower bound of the mesh's
#: (GJK's tolerance on the hull, the mesh's own exact triangle distance).
HULL_SLACK_M = 1e-5


# --------------------------------------------------------------------------------------------
# Obstacles
# --------------------------------------------------------------------------------------------


def _pose(pose: ArrayLike, what: str) -> NDArray[np.float64]:
    T = np.array(pose, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{what}: pose must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    dev = float(np.abs(R.T @ R - np.eye(3)).max())
    if dev > 1e-6 or np.linalg.det(R) < 0 or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-12:
        raise InputError(
            f"{what}: pose is not a rigid transform (|R^T R - I| = {dev:.3g}, last row "
            f"{T[3].tolist()})"
        )
    T.setflags(write=False)
    return T


def _translation_pose(xyz: ArrayLike, rotation: ArrayLike | None = None) -> NDArray[np.float64]:
    T = np.eye(4)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    if rotation is not None:
        T[:3, :3] = np.asarray(rotation, dtype=float)
    return T


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A fixed obstacle in the robot's base frame.

    Attributes:
        name: unique name (used in pair names and messages).
        shape: ``"box"``, ``"sphere"``, ``"cylinder"`` or ``"capsule"``.
        size: sizes (m), as in :data:`SHAPES`: box ``(x, y, z)`` full edge lengths; sphere
            ``(radius,)``; cylinder and capsule ``(radius, length)``, the length along the local
            z axis (for a capsule the cylindrical part, between its two sphere centres).
        pose: ``(4, 4)`` pose of the shape's centre in the robot base frame (m), read-only.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    pose: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InputError(f"obstacle name must be a non-empty string, got {self.name!r}")
        if self.shape not in SHAPES:
            raise InputError(
                f"obstacle {self.name!r}: shape {self.shape!r}; expected one of {list(SHAPES)}"
            )
        want = SHAPES[self.shape]
        try:
            size = tuple(float(s) for s in np.atleast_1d(np.asarray(self.size, dtype=float)))
        except (TypeError, ValueError):
            raise InputError(
                f"obstacle {self.name!r}: size {self.size!r}; expected numbers {want} in m"
            ) from None
        if len(size) != len(want):
            raise InputError(
                f"obstacle {self.name!r}: {self.shape} takes {len(want)} size(s) {want} in m, "
                f"got {list(size)}"
            )
        bad = [(w, s) for w, s in zip(want, size, strict=True) if not (math.isfinite(s) and s > 0)]
        if self.shape == "capsule" and bad == [("length", 0.0)]:
            bad = []  # a capsule of length 0 is a sphere
        if bad:
            w, s = bad[0]
            raise InputError(
                f"obstacle {self.name!r}: {self.shape} {w} = {s!r}; expected a finite size > 0 m"
            )
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pose", _pose(self.pose, f"obstacle {self.name!r}"))

    # ---- constructors ---------------------------------------------------------------------
    @classmethod
    def box(
        cls, name: str, size: Sequence[float], xyz: Sequence[float], rotation: Any = None
    ) -> Obstacle:
        """Box with full edge lengths ``size`` (m) centred at ``xyz`` (m), optional 3x3 rotation."""
        return cls(name, "box", tuple(size), _translation_pose(xyz, rotation))

    @classmethod
    def sphere(cls, name: str, radius: float, xyz: Sequence[float]) -> Obstacle:
        """Sphere of ``radius`` (m) centred at ``xyz`` (m)."""
        return cls(name, "sphere", (radius,), _translation_pose(xyz))

    @classmethod
    def cylinder(
        cls, name: str, radius: float, length: float, xyz: Sequence[float], rotation: Any = None
    ) -> Obstacle:
        """Cylinder (m) along its local z axis, centred at ``xyz``, optional 3x3 rotation."""
        return cls(name, "cylinder", (radius, length), _translation_pose(xyz, rotation))

    @classmethod
    def capsule(
        cls, name: str, radius: float, length: float, xyz: Sequence[float], rotation: Any = None
    ) -> Obstacle:
        """Capsule (m): segment of ``length`` along local z, centred at ``xyz``, and ``radius``."""
        return cls(name, "capsule", (radius, length), _translation_pose(xyz, rotation))

    # ---- derived --------------------------------------------------------------------------
    @property
    def centre(self) -> NDArray[np.float64]:
        """Centre (3,) in the base frame (m)."""
        return self.pose[:3, 3].copy()

    def geometry(self) -> coal.ShapeBase:
        """The coal shape (in its local frame)."""
        s = self.size
        if self.shape == "box":
            return coal.Box(*s)
        if self.shape == "sphere":
            return coal.Sphere(s[0])
        if self.shape == "cylinder":
            return coal.Cylinder(s[0], s[1])
        return coal.Capsule(s[0], s[1])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Obstacle):
            return NotImplemented
        return (self.name, self.shape, self.size) == (other.name, other.shape, other.size) and bool(
            np.array_equal(self.pose, other.pose)
        )

    def __hash__(self) -> int:
        return hash((self.name, self.shape, self.size, self.pose.tobytes()))


# --------------------------------------------------------------------------------------------
# Bounding capsules and the segment distance
# --------------------------------------------------------------------------------------------


def _bounding_capsule(geom: Any) -> tuple[NDArray[np.float64], float]:
    """A segment ``(2, 3)`` inside the shape (its local frame) and a radius whose capsule
    contains the shape; radius ``inf`` when no finite one exists (half-spaces, planes)."""
    z = np.zeros(3)
    if isinstance(geom, coal.Sphere):
        return np.array([z, z]), float(geom.radius)
    if isinstance(geom, (coal.Capsule, coal.Cylinder, coal.Cone)):
        h = float(geom.halfLength)
        return np.array([[0.0, 0.0, -h], [0.0, 0.0, h]]), float(geom.radius)
    if isinstance(geom, coal.Box):
        half = np.asarray(geom.halfSide, dtype=float)
        k = int(np.argmax(half))
        seg = np.zeros((2, 3))
        seg[0, k], seg[1, k] = -half[k], half[k]
        others = np.delete(half, k)
        return seg, float(np.hypot(*others))
    if isinstance(geom, coal.Ellipsoid):
        return np.array([z, z]), float(np.max(np.asarray(geom.radii, dtype=float)))
    pts = None
    if isinstance(geom, coal.BVHModelBase):
        pts = np.asarray(geom.vertices(), dtype=float)
    elif isinstance(geom, coal.ConvexBase):
        pts = np.asarray(geom.points(), dtype=float)
    if pts is not None and pts.size:
        c = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
        return np.array([c, c]), float(np.linalg.norm(pts - c, axis=1).max())
    return np.array([z, z]), math.inf


def _centre_inside(geom: Any) -> bool:
    """True when the bounding capsule's segment lies inside the shape (primitives)."""
    return isinstance(
        geom, (coal.Sphere, coal.Capsule, coal.Cylinder, coal.Cone, coal.Box, coal.Ellipsoid)
    )


def _segdist_soa(
    p0: Sequence[NDArray], p1: Sequence[NDArray], q0: Sequence[NDArray], q1: Sequence[NDArray]
) -> NDArray[np.float64]:
    """:func:`segment_distance` on components: each argument is ``(x, y, z)`` arrays."""
    d1 = [p1[i] - p0[i] for i in range(3)]
    d2 = [q1[i] - q0[i] for i in range(3)]
    r = [p0[i] - q0[i] for i in range(3)]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
    f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
    tiny = 1e-18
    a_s = np.maximum(a, tiny)
    e_ok = e > tiny
    e_s = np.maximum(e, tiny)
    denom = a * e - b * b
    general = denom > 1e-12 * a * e
    s = np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0)
    s = np.where(general, s, 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0.0, np.clip(-c / a_s, 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / a_s, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # the second segment is a point: closest point of the first segment to it
    s = np.where(e_ok, s, np.clip(-c / a_s, 0.0, 1.0))
    t = np.where(e_ok, t, 0.0)
    w = r[0] + d1[0] * s - d2[0] * t
    out = w * w
    for i in (1, 2):
        w = r[i] + d1[i] * s - d2[i] * t
        out += w * w
    return np.sqrt(out)


def segment_distance(
    p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike
) -> NDArray[np.float64]:
    """Distance (m) between segments ``[p0, p1]`` and ``[q0, q1]``, broadcast over ``(..., 3)``.

    The closest points of two segments in closed form: the parameters of the closest points of
    the two lines, clamped to [0, 1] and re-clamped (parallel segments take s = 0 first; a
    segment of length 0 is a point). Returns ``(...)``.
    """
    arrs = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p0, p1, q0, q1)))
    if arrs[0].shape[-1:] != (3,):
        raise InputError(f"segment end points must have shape (..., 3), got {arrs[0].shape}")
    comp = [[np.ascontiguousarray(x[..., i]) for i in range(3)] for x in arrs]
    return _segdist_soa(*comp)


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SkippedPair:
    """A pair of bodies (links or obstacles) that is never checked, and why.

    ``geometries`` names the geometry objects when the skip is per geometry pair (contact by
    design), ``None`` when every geometry pair of the two bodies is skipped.
    """

    bodies: tuple[str, str]
    reason: str
    geometries: tuple[str, str] | None = None


@dataclass(frozen=True, eq=False)
class MinDistances:
    """Per-configuration closest pair of a batch (see :meth:`CollisionChecker.min_distance`).

    Attributes:
        distance: ``(T,)`` smallest signed distance (m) over the checked pairs.
        pair: ``(T,)`` index (into :attr:`CollisionChecker.pairs`) of the pair at ``distance``.
        clearance: ``(T,)`` smallest ``distance - required`` (m) over the pairs (required =
            margin for robot-obstacle pairs, 0 for self pairs); equals ``distance`` when the
            margin is 0. Negative: a pair is too close (or in collision).
        clearance_pair: ``(T,)`` index of the pair at ``clearance``.
        exact: ``(T,)`` True where the values are coal's; False where the configuration was
            skipped by ``cutoff`` (then ``distance`` and ``clearance`` are lower bounds that
            are >= the cutoff, and the pair indices those of the bounds).
        pair_names: the ``(body_a, body_b)`` names of every pair, indexed by ``pair``.
    """

    distance: NDArray[np.float64]
    pair: NDArray[np.intp]
    clearance: NDArray[np.float64]
    clearance_pair: NDArray[np.intp]
    exact: NDArray[np.bool_]
    pair_names: tuple[tuple[str, str], ...]

    def names(self) -> list[tuple[str, str]]:
        """The closest pair's names per configuration, ``[(body_a, body_b), ...]`` (T,)."""
        return [self.pair_names[int(k)] for k in self.pair]


@dataclass(frozen=True, eq=False)
class ClearanceResult:
    """Clearance of a sampled motion, with a certified lower bound between the samples.

    Attributes:
        min_distance: smallest sampled signed distance (m) over the checked pairs.
        pair: ``(body_a, body_b)`` at ``min_distance``.
        time: sample time (s) of ``min_distance`` (the closest approach).
        points: ``(2, 3)`` closest points (m, base frame) of ``pair`` at ``time``.
        lower_bound: certified (m): at EVERY time of the motion (not only the samples) every
            checked pair is at least this far apart.
        lower_bound_pair: the pair that sets ``lower_bound``.
        lower_bound_interval: ``(t_a, t_b)`` (s) of the sample interval that sets it.
        margin: required distance of robot-obstacle pairs (m); self pairs require 0.
        min_clearance: smallest sampled ``distance - required`` (m); ``< 0`` is a witnessed
            violation.
        clearance_lower_bound: certified lower bound of ``distance - required`` (m) over the
            whole motion; ``>= 0`` proves the motion clear.
        clear: ``clearance_lower_bound >= 0``: certified free of collision, margin kept.
        violated: ``min_clearance < 0``: a sample collides or breaks the margin.
        n_samples: configurations checked (after refinement).
        max_step: largest sample spacing (s).
        speed_bound: largest bound used on how fast a pair distance changes (m/s).
    """

    min_distance: float
    pair: tuple[str, str]
    time: float
    points: NDArray[np.float64]
    lower_bound: float
    lower_bound_pair: tuple[str, str]
    lower_bound_interval: tuple[float, float]
    margin: float
    min_clearance: float
    clearance_lower_bound: float
    clear: bool
    violated: bool
    n_samples: int
    max_step: float
    speed_bound: float

    def summary(self) -> str:
        """One line for reports."""
        state = (
            "clear (certified)"
            if self.clear
            else ("VIOLATED" if self.violated else "not certified")
        )
        return (
            f"clearance {state}: closest {self.min_distance * 1e3:.1f} mm "
            f"({self.pair[0]} - {self.pair[1]}, t = {self.time:.3f} s), certified >= "
            f"{self.lower_bound * 1e3:.1f} mm, margin {self.margin * 1e3:.1f} mm, "
            f"{self.n_samples} samples"
        )


# --------------------------------------------------------------------------------------------
# The checker
# --------------------------------------------------------------------------------------------


def _joined_at(model: Any, ja: int, jb: int) -> str:
    """Name the joint(s) that join the links of joints ``ja`` and ``jb`` at one point, or "".

    Two links are adjacent when one is the parent of the other, or when every joint between
    them but the first sits at the origin of the one before it (zero-length links in between,
    e.g. the two joints of a spherical wrist): then they meet at one point.
    """
    for top, low in ((ja, jb), (jb, ja)):
        path = []
        j = low
        while j not in (0, top):
            path.append(j)
            j = int(model.parents[j])
        if j != top or not path:
            continue
        path = path[::-1]  # from the child of top down to low
        if all(np.linalg.norm(model.jointPlacements[k].translation) < 1e-9 for k in path[1:]):
            names = [str(model.names[k]) for k in path]
            if len(names) == 1:
                return f"joint {names[0]}"
            return f"joints {', '.join(names)} at one point"
    return ""


#: Largest SRDF read (bytes).
MAX_SRDF_BYTES = 5_000_000


def srdf_disabled_pairs(path: str | os.PathLike[str]) -> list[tuple[str, str, str]]:
    """The ``<disable_collisions link1 link2 reason>`` entries of an SRDF file.

    Returns ``[(link1, link2, reason), ...]`` (reason "" when absent).

    Raises:
        FileFormatError: unreadable, too large, DOCTYPE/ENTITY declarations, not XML.
    """
    from planner._io import read_text_capped

    try:
        text = read_text_capped(path, MAX_SRDF_BYTES, "SRDF file", "XML")
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot read the SRDF file ({exc.strerror})") from None
    if re.search(r"<!\s*(DOCTYPE|ENTITY)", text, re.IGNORECASE):
        raise FileFormatError(f"{path}: SRDF contains a DOCTYPE or ENTITY declaration")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FileFormatError(f"{path}: SRDF is not well-formed XML: {exc}") from None
    return [
        (str(e.get("link1")), str(e.get("link2")), str(e.get("reason") or ""))
        for e in root.iter("disable_collisions")
        if e.get("link1") and e.get("link2")
    ]


def _example_robot_srdf(robot: Any) -> str | None:
    """The SRDF shipped with an example-robot-data arm loaded by name, else None."""
    from planner.kinematics.robot import EXAMPLE_ROBOT_DATA_ARMS

    name = getattr(robot, "name", None)
    if name not in EXAMPLE_ROBOT_DATA_ARMS:
        return None
    from example_robot_data import robots_loader

    path = getattr(robots_loader.loader(name), "srdf_path", None)
    return str(path) if path and os.path.isfile(path) else None


@dataclass(frozen=True)
class _Joint:
    parent: int
    placement: NDArray[np.float64]  # (4, 4) in the parent joint frame
    axis: NDArray[np.float64]  # (3,) unit, local
    revolute: bool
    idx_q: int


class CollisionChecker:
    """Distances between a robot's links and fixed obstacles, and between its own links.

    Args:
        robot: a :class:`planner.Robot` (anything with ``model``, ``collision_model``,
            ``lower``, ``upper`` and ``nq``).
        obstacles: fixed :class:`Obstacle` s in the robot's base frame.
        margin: distance (m) every robot geometry must keep from every obstacle (>= 0).
        self_collision: also check the robot against itself.
        allowed_pairs: pairs of body names (link names as in the URDF, or obstacle names)
            never checked, e.g. ``[("link_1", "link_3")]``.
        home: configuration ``(nq,)`` (rad or m) whose self contacts are skipped (overlap by
            design); default: zero clipped into the joint limits.
        srdf: SRDF file whose ``<disable_collisions>`` pairs are skipped; ``"auto"`` (default):
            the SRDF of an example-robot-data arm loaded by name, none otherwise.

    Attributes:
        geometry_model, geometry_data: the Pinocchio ``GeometryModel`` (robot collision
            geometry + obstacles on the universe joint, the checked pairs as collision pairs)
            and its ``GeometryData``.
        pairs: ``(body_a, body_b)`` names of the checked pairs (body = link or obstacle), in
            the order of :meth:`distances`; one entry per geometry pair.
        pair_geometries: geometry object names of each pair.
        required: ``(P,)`` required distance per pair (m): margin or 0.
        is_self: ``(P,)`` True for self pairs.
        skipped: the pairs left out, with reasons (:class:`SkippedPair`).
        lever_arms: ``(P, nq)`` ``W``: a pair's distance changes at most at
            ``sum_j |qd_j| W[p, j]`` (m/s).
        home: the home configuration used.

    One ``GeometryData`` is reused by every query: not thread safe (one checker per thread).

    Raises:
        InputError: robot without collision geometry, duplicate or clashing names, unknown
            names in ``allowed_pairs``, negative margin, bad ``home``.
    """

    def __init__(
        self,
        robot: Any,
        obstacles: Iterable[Obstacle] = (),
        margin: float = 0.0,
        self_collision: bool = True,
        allowed_pairs: Iterable[Sequence[str]] = (),
        home: ArrayLike | None = None,
        srdf: str | os.PathLike[str] | None = "auto",
    ) -> None:
        model = robot.model
        robot_geoms = robot.collision_model
        label = str(getattr(robot, "name", "") or model.name or "robot")
        if len(robot_geoms.geometryObjects) == 0:
            raise InputError(
                f"robot {label!r} has no collision geometry (no <collision> elements in its URDF)"
            )
        if isinstance(margin, bool) or not (
            isinstance(margin, (int, float, np.floating)) and math.isfinite(margin) and margin >= 0
        ):
            raise InputError(f"margin = {margin!r}; expected a finite distance >= 0 m")
        obstacles = tuple(obstacles)
        for ob in obstacles:
            if not isinstance(ob, Obstacle):
                raise InputError(f"obstacles must be Obstacle objects, got {type(ob).__name__}")
        self.robot = robot
        self.model = model
        self.data = model.createData()
        self.nq = int(model.nq)
        self.margin = float(margin)
        self.obstacles = obstacles
        self.self_collision = bool(self_collision)
        lower = np.asarray(getattr(robot, "lower", model.lowerPositionLimit), dtype=float)
        upper = np.asarray(getattr(robot, "upper", model.upperPositionLimit), dtype=float)

        gm = robot_geoms.copy()
        gm.removeAllCollisionPairs()
        n_robot = len(gm.geometryObjects)
        body = [str(model.frames[g.parentFrame].name) for g in gm.geometryObjects]
        joint_of = [int(g.parentJoint) for g in gm.geometryObjects]
        link_names = {str(f.name) for f in model.frames}
        geom_names = {str(g.name) for g in gm.geometryObjects}
        seen: set[str] = set()
        for ob in obstacles:
            if ob.name in seen:
                raise InputError(f"obstacle name {ob.name!r} is used twice; names must be unique")
            if ob.name in link_names or ob.name in geom_names:
                raise InputError(
                    f"obstacle name {ob.name!r} is also a frame or geometry of robot {label!r}; "
                    "choose another name"
                )
            seen.add(ob.name)
            placement = pin.SE3(ob.pose[:3, :3].copy(), ob.pose[:3, 3].copy())
            gm.addGeometryObject(pin.GeometryObject(ob.name, 0, 0, placement, ob.geometry()))
            body.append(ob.name)
            joint_of.append(0)
        self._body = body
        self._joint_of = np.array(joint_of, dtype=int)

        # allowed pairs, by body names
        bodies = set(body) | link_names
        allowed: set[frozenset[str]] = set()
        for item in allowed_pairs:
            pair = tuple(item) if not isinstance(item, str) else (item,)
            if len(pair) != 2 or not all(isinstance(x, str) for x in pair):
                raise InputError(
                    f"allowed pair {item!r}; expected two link or obstacle names [a, b]"
                )
            for x in pair:
                if x not in bodies:
                    raise InputError(
                        f"allowed pair {list(pair)}: {x!r} is not a link or obstacle name; "
                        f"links with collision geometry: {sorted(set(body[:n_robot]))}, "
                        f"obstacles: {[o.name for o in obstacles]}"
                    )
            allowed.add(frozenset(pair))

        # candidate pairs
        skipped: dict[tuple[str, str, str], SkippedPair] = {}

        def skip(a: int, b: int, reason: str, per_geometry: bool = False) -> None:
            names = (body[a], body[b])
            geoms = (str(gm.geometryObjects[a].name), str(gm.geometryObjects[b].name))
            key = (*names, reason if not per_geometry else reason + "|".join(geoms))
            skipped.setdefault(key, SkippedPair(names, reason, geoms if per_geometry else None))

        obstacle_pairs: list[tuple[int, int]] = []
        self_pairs: list[tuple[int, int]] = []
        for a in range(n_robot):
            for o in range(n_robot, len(body)):
                if frozenset((body[a], body[o])) in allowed:
                    skip(a, o, "allowed by the user")
                    continue
                obstacle_pairs.append((a, o))
        if home is None:
            q_home = np.clip(np.zeros(self.nq), lower, upper)
        else:
            q_home = np.asarray(home, dtype=float)
            if q_home.shape != (self.nq,) or not np.all(np.isfinite(q_home)):
                raise InputError(
                    f"home must be {self.nq} finite joint values, got shape {q_home.shape}"
                )
        self.home = q_home
        srdf_pairs: dict[frozenset[str], str] = {}
        if srdf == "auto":
            srdf = _example_robot_srdf(robot)
        if srdf is not None:
            for l1, l2, why in srdf_disabled_pairs(srdf):
                srdf_pairs[frozenset((l1, l2))] = why
        if self.self_collision:
            for a in range(n_robot):
                for b in range(a + 1, n_robot):
                    ja, jb = joint_of[a], joint_of[b]
                    if ja == jb:
                        continue  # one rigid body: never a pair
                    joint = _joined_at(model, ja, jb)
                    if joint:
                        skip(a, b, f"adjacent links ({joint})")
                        continue
                    key = frozenset((body[a], body[b]))
                    if key in allowed:
                        skip(a, b, "allowed by the user")
                        continue
                    if key in srdf_pairs:
                        skip(a, b, f"disabled in the SRDF ({srdf_pairs[key]})")
                        continue
                    self_pairs.append((a, b))

        # self pairs in contact at home: overlapping by design (housings that share a joint)
        if self_pairs:
            probe = gm.copy()
            for a, b in self_pairs:
                probe.addCollisionPair(pin.CollisionPair(a, b))
            pdata = pin.GeometryData(probe)
            pin.computeDistances(model, self.data, probe, pdata, q_home)
            at_home = [r.min_distance <= 0.0 for r in pdata.distanceResults]
            for k in np.flatnonzero(at_home):
                a, b = self_pairs[k]
                skip(a, b, "in contact at home", per_geometry=True)
            self_pairs = [pr for pr, touch in zip(self_pairs, at_home, strict=True) if not touch]

        all_pairs = obstacle_pairs + self_pairs
        if not all_pairs:
            raise InputError(
                f"robot {label!r}: nothing to check (no obstacles and no self pair left; "
                f"skipped: {len(skipped)})"
            )
        for a, b in all_pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self._ga = np.array([a for a, _ in all_pairs], dtype=int)
        self._gb = np.array([b for _, b in all_pairs], dtype=int)
        self.pairs: tuple[tuple[str, str], ...] = tuple((body[a], body[b]) for a, b in all_pairs)
        self.pair_geometries: tuple[tuple[str, str], ...] = tuple(
            (str(gm.geometryObjects[a].name), str(gm.geometryObjects[b].name)) for a, b in all_pairs
        )
        self.is_self = np.array([b < n_robot for _, b in all_pairs])
        self.required = np.where(self.is_self, 0.0, self.margin)
        self.skipped: tuple[SkippedPair, ...] = tuple(skipped.values())

        # kinematic tree for the batched placements and the lever arms
        self._joints = self._joint_table(model)
        segs, radii = [], []
        for g in gm.geometryObjects:
            seg, rho = _bounding_capsule(g.geometry)
            M = g.placement.homogeneous
            segs.append(seg @ M[:3, :3].T + M[:3, 3])
            radii.append(rho)
        self._seg_local = np.array(segs)  # (G, 2, 3) in the parent joint frame
        self._rho = np.array(radii)  # (G,)
        self._pair_rho = self._rho[self._ga] + self._rho[self._gb]
        half = np.linalg.norm(self._seg_local[:, 1] - self._seg_local[:, 0], axis=1) / 2.0
        sphere = half + self._rho
        self._pair_sphere = sphere[self._ga] + sphere[self._gb]
        inside = np.array([_centre_inside(g.geometry) for g in gm.geometryObjects])
        self._pair_inside = inside[self._ga] & inside[self._gb]
        moving = (self._joint_of[self._ga] != 0) | (self._joint_of[self._gb] != 0)
        self._moving = moving
        self._const = np.full(len(all_pairs), np.nan)
        if (~moving).any():
            pin.updateGeometryPlacements(model, self.data, gm, self.geometry_data, q_home)
            for k in np.flatnonzero(~moving):
                self._const[k] = pin.computeDistance(gm, self.geometry_data, int(k)).min_distance
        self.lever_arms = self._lever_arms(lower, upper)
        # meshes: a convex hull of each gives a cheap, tight lower bound (GJK, ~5 us instead
        # of ~50-150 us for the mesh's BVH), built when first needed
        mesh = np.array([isinstance(g.geometry, coal.BVHModelBase) for g in gm.geometryObjects])
        self._pair_mesh = mesh[self._ga] | mesh[self._gb]
        self._hull: tuple[Any, Any] | None = None
        #: coal calls made so far: ``{"exact": mesh or primitive distances, "hull": hulls}``
        self.calls = {"exact": 0, "hull": 0}

    # ---- set-up helpers -------------------------------------------------------------------
    @staticmethod
    def _joint_table(model: Any) -> list[_Joint]:
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        out = [_Joint(0, np.eye(4), np.zeros(3), True, -1)]
        for j in range(1, model.njoints):
            S = np.asarray(data.joints[j].S, dtype=float).reshape(6, -1)[:, 0]
            lin, ang = S[:3], S[3:]
            revolute = bool(np.linalg.norm(ang) > 0.5)
            axis = ang if revolute else lin
            out.append(
                _Joint(
                    int(model.parents[j]),
                    model.jointPlacements[j].homogeneous.copy(),
                    axis / np.linalg.norm(axis),
                    revolute,
                    int(model.joints[j].idx_q),
                )
            )
        return out

    def _lever_arms(self, lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray:
        """``W (P, nq)``: the lever arms of both sides of every pair (m, or 1 for prismatic)."""
        joints = self._joints
        G = len(self._rho)
        qabs = np.maximum(np.abs(lower), np.abs(upper))

        def chain(j: int) -> list[int]:
            out = []
            while j != 0:
                out.append(j)
                j = joints[j].parent
            return out[::-1]  # root first

        # L[g, idx_q]: distance bound from joint axis to the points of geometry g
        L = np.zeros((G, self.nq))
        for g in range(G):
            jg = int(self._joint_of[g])
            if jg == 0:
                continue
            path = chain(jg)
            seg, rho = self._seg_local[g], self._rho[g]
            # reach[k]: bound on the distance from the origin of path[k]'s frame (after its own
            # motion) to any point of g, over all configurations
            reach = np.zeros(len(path))
            reach[-1] = float(np.linalg.norm(seg, axis=1).max()) + rho
            for k in range(len(path) - 2, -1, -1):
                child = joints[path[k + 1]]
                step = float(np.linalg.norm(child.placement[:3, 3]))
                if not child.revolute:
                    step += float(qabs[child.idx_q])
                reach[k] = step + reach[k + 1]
            for k, j in enumerate(path):
                jt = joints[j]
                if not jt.revolute:
                    L[g, jt.idx_q] = 1.0
                    continue
                a = jt.axis
                if k == len(path) - 1:
                    pts = seg
                    extra = rho
                else:
                    nxt = joints[path[k + 1]]
                    pts = nxt.placement[:3, 3][None, :]
                    extra = reach[k + 1] + (0.0 if nxt.revolute else float(qabs[nxt.idx_q]))
                perp = pts - (pts @ a)[:, None] * a[None, :]
                L[g, jt.idx_q] = float(np.linalg.norm(perp, axis=1).max()) + extra
        W = np.zeros((len(self._ga), self.nq))
        for p, (a, b) in enumerate(zip(self._ga, self._gb, strict=True)):
            ja, jb = int(self._joint_of[a]), int(self._joint_of[b])
            ca, cb = set(chain(ja)), set(chain(jb))
            common = ca & cb
            for g, cg in ((a, ca), (b, cb)):
                for j in cg - common:
                    W[p, joints[j].idx_q] += L[g, joints[j].idx_q]
        return W

    # ---- batched kinematics and bounds ----------------------------------------------------
    def _check_Q(self, Q: ArrayLike, what: str = "Q") -> NDArray[np.float64]:
        Qa = np.asarray(Q, dtype=float)
        if Qa.ndim == 1 and Qa.shape == (self.nq,):
            Qa = Qa[None, :]
        if Qa.ndim != 2 or Qa.shape[1] != self.nq:
            raise InputError(f"{what} must have shape (T, {self.nq}) (rad or m), got {Qa.shape}")
        if not np.all(np.isfinite(Qa)):
            raise InputError(f"{what} contains NaN or infinite values")
        return Qa

    def _frames(self, Q: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """World rotations ``(T, nj, 3, 3)`` and origins ``(T, nj, 3)`` of every joint frame."""
        T = Q.shape[0]
        nj = len(self._joints)
        R = np.empty((T, nj, 3, 3))
        p = np.empty((T, nj, 3))
        R[:, 0] = np.eye(3)
        p[:, 0] = 0.0
        for j in range(1, nj):
            jt = self._joints[j]
            Rp, tp = jt.placement[:3, :3], jt.placement[:3, 3]
            q = Q[:, jt.idx_q]
            if jt.revolute:
                a = jt.axis
                K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
                K2 = K @ K
                Rq = (
                    np.eye(3) + np.sin(q)[:, None, None] * K + (1.0 - np.cos(q))[:, None, None] * K2
                )
                Rl = Rp @ Rq  # (T, 3, 3)
                tl = np.broadcast_to(tp, (T, 3))
            else:
                Rl = np.broadcast_to(Rp, (T, 3, 3))
                tl = tp + q[:, None] * (Rp @ jt.axis)
            Rpar, ppar = R[:, jt.parent], p[:, jt.parent]
            R[:, j] = Rpar @ Rl
            p[:, j] = np.einsum("tij,tj->ti", Rpar, tl) + ppar
        return R, p

    def _pair_lower_bounds(
        self,
        Q: NDArray[np.float64],
        threshold: NDArray[np.float64] | float | None = None,
        prune_to_best: bool = False,
    ) -> NDArray[np.float64]:
        """``(T, P)`` lower bounds (m) of every pair's distance (exact for constant pairs).

        Two tiers: bounding spheres of the bounding capsules for every pair (``|c_a - c_b| -
        R_a - R_b``), then the capsule bound (segment distance minus radii) where the sphere
        bound of ``distance - required`` is below ``threshold`` (broadcast to ``(T, P)``;
        ``None``: everywhere). ``prune_to_best`` also skips the capsule bound for pairs whose
        sphere bound exceeds the smallest centre distance of the configuration (an upper bound
        of its closest pair: the centres lie inside the shapes), which cannot be the closest.
        """
        T = Q.shape[0]
        P = len(self._ga)
        out = np.empty((T, P))
        const = ~self._moving
        out[:, const] = self._const[const]
        mv = np.flatnonzero(self._moving)  # pairs with a moving side: bounds computed
        if mv.size == 0:
            return out
        jg, ga, gb = self._joint_of, self._ga[mv], self._gb[mv]
        req = self.required[mv]
        sphere, rho, inside = self._pair_sphere[mv], self._pair_rho[mv], self._pair_inside[mv]
        # constant pairs bound the closest clearance from above (exact values)
        ub_const = (
            float((self._const[const] - self.required[const]).min()) if const.any() else np.inf
        )
        thr_full = None if threshold is None else np.broadcast_to(threshold, (T, P))[:, mv]
        R, p = self._frames(Q)
        # world end points of every geometry's segment, components first: (2, 3, T, G)
        Rg = np.ascontiguousarray(R[:, jg].transpose(2, 3, 0, 1))  # (3, 3, T, G)
        pg = np.ascontiguousarray(p[:, jg].transpose(2, 0, 1))  # (3, T, G)
        e = self._seg_local  # (G, 2, 3)
        S = np.empty((2, 3, T, len(jg)))
        for k in range(2):
            for i in range(3):
                S[k, i] = Rg[i, 0] * e[:, k, 0] + Rg[i, 1] * e[:, k, 1] + Rg[i, 2] * e[:, k, 2]
                S[k, i] += pg[i]
        C = 0.5 * (S[0] + S[1])  # (3, T, G)
        chunk = max(1, _CHUNK_ENTRIES // max(mv.size, 1))
        for s0 in range(0, T, chunk):
            sl = slice(s0, s0 + chunk)
            Ca = [C[i, sl][:, ga] for i in range(3)]
            Cb = [C[i, sl][:, gb] for i in range(3)]
            cd = np.sqrt(
                (Ca[0] - Cb[0]) ** 2 + (Ca[1] - Cb[1]) ** 2 + (Ca[2] - Cb[2]) ** 2
            )  # (t, M)
            lb = cd - sphere
            if thr_full is None and not prune_to_best:
                lb = (
                    _segdist_soa(
                        [S[0, i, sl][:, ga] for i in range(3)],
                        [S[1, i, sl][:, ga] for i in range(3)],
                        [S[0, i, sl][:, gb] for i in range(3)],
                        [S[1, i, sl][:, gb] for i in range(3)],
                    )
                    - rho
                )
            else:
                thr = (
                    np.full(lb.shape, np.inf)
                    if thr_full is None
                    else np.array(thr_full[sl], dtype=float)
                )
                if prune_to_best:
                    # upper bounds of the closest pair's clearance: centre distances, the
                    # segment distance of the pair with the smallest sphere bound (the
                    # segments lie inside the shapes), the constant pairs
                    ub = np.where(inside, cd - req, np.inf).min(axis=1)
                    first = np.argmin(lb - req, axis=1)
                    rr = np.arange(first.size) + s0
                    fa, fb = ga[first], gb[first]
                    dseg = _segdist_soa(
                        [S[0, i, rr, fa] for i in range(3)],
                        [S[1, i, rr, fa] for i in range(3)],
                        [S[0, i, rr, fb] for i in range(3)],
                        [S[1, i, rr, fb] for i in range(3)],
                    )
                    ub_seg = np.where(inside[first], dseg - req[first], np.inf)
                    ub = np.minimum(np.minimum(ub, ub_seg), ub_const)
                    thr = np.minimum(thr, ub[:, None])
                rows, cols = np.nonzero(lb - req < thr)
                if rows.size:
                    rows_g = rows + s0
                    ia, ib = ga[cols], gb[cols]
                    lb[rows, cols] = (
                        _segdist_soa(
                            [S[0, i, rows_g, ia] for i in range(3)],
                            [S[1, i, rows_g, ia] for i in range(3)],
                            [S[0, i, rows_g, ib] for i in range(3)],
                            [S[1, i, rows_g, ib] for i in range(3)],
                        )
                        - rho[cols]
                    )
            out[sl, mv] = lb
        return out

    def _exact(self, q: NDArray[np.float64], pairs: Iterable[int]) -> dict[int, float]:
        """coal distances of the given pairs at one configuration."""
        gm, gd = self.geometry_model, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, q)
        out = {}
        for k in pairs:
            k = int(k)
            out[k] = (
                float(self._const[k])
                if not self._moving[k]
                else pin.computeDistance(gm, gd, k).min_distance
            )
        return out

    def _exact_entries(
        self, Q: NDArray[np.float64], rows: NDArray[np.intp], cols: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        """coal distances of the (configuration row, pair col) entries, one placement update per
        configuration; returns ``(len(rows),)``."""
        out = np.empty(rows.size)
        const = ~self._moving[cols]
        out[const] = self._const[cols[const]]
        idx = np.flatnonzero(~const)
        if idx.size == 0:
            return out
        idx = idx[np.argsort(rows[idx], kind="stable")]
        model, data, gm, gd = self.model, self.data, self.geometry_model, self.geometry_data
        update, distance = pin.updateGeometryPlacements, pin.computeDistance
        last = -1
        for n, k, p in zip(idx.tolist(), rows[idx].tolist(), cols[idx].tolist(), strict=True):
            if k != last:
                update(model, data, gm, gd, Q[k])
                last = k
            out[n] = distance(gm, gd, p).min_distance
        self.calls["exact"] += idx.size
        return out

    def _hull_model(self) -> tuple[Any, Any]:
        """The geometry model with every mesh replaced by its convex hull (same pairs)."""
        if self._hull is None:
            hm = self.geometry_model.copy()
            for g in hm.geometryObjects:
                geo = g.geometry
                if isinstance(geo, coal.BVHModelBase):
                    c = geo.clone()
                    c.buildConvexHull(False, "Qt")
                    g.geometry = c.convex
            self._hull = (hm, pin.GeometryData(hm))
        return self._hull

    def _bound_entries(
        self, Q: NDArray[np.float64], rows: NDArray[np.intp], cols: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        """Lower bounds (m) of the (configuration row, pair col) distances: coal's exact distance
        for pairs of primitives, the convex hulls' (minus :data:`HULL_SLACK_M`) for pairs with a
        mesh (a hull contains its mesh); ``(len(rows),)``."""
        mesh = self._pair_mesh[cols]
        out = np.empty(rows.size)
        if (~mesh).any():
            out[~mesh] = self._exact_entries(Q, rows[~mesh], cols[~mesh])
        idx = np.flatnonzero(mesh & self._moving[cols])
        out[mesh & ~self._moving[cols]] = self._const[cols[mesh & ~self._moving[cols]]]
        if idx.size == 0:
            return out
        idx = idx[np.argsort(rows[idx], kind="stable")]
        hm, hd = self._hull_model()
        model, data = self.model, self.data
        update, distance = pin.updateGeometryPlacements, pin.computeDistance
        last = -1
        for n, k, p in zip(idx.tolist(), rows[idx].tolist(), cols[idx].tolist(), strict=True):
            if k != last:
                update(model, data, hm, hd, Q[k])
                last = k
            out[n] = distance(hm, hd, p).min_distance - HULL_SLACK_M
        self.calls["hull"] += idx.size
        return out

    def _two_phase(
        self,
        Qa: NDArray[np.float64],
        todo: NDArray[np.intp],
        LB: NDArray[np.float64],
        entries: Any,
        D: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``(todo.size, P)`` values of the pairs that can be the closest (clearance) at the
        configurations ``todo``, NaN elsewhere: first the pair with the smallest bound, then
        every pair whose bound ``LB`` is below the smallest value found (``entries(Q, rows,
        cols)`` computes them). ``D`` holds values already known (kept)."""
        req = self.required
        if D is None:
            D = np.full((todo.size, LB.shape[1]), np.nan)
        SL = LB[todo] - req
        first = np.argmin(np.where(np.isnan(D), SL, np.inf), axis=1)
        known = np.nanmin(np.where(np.isnan(D), np.inf, D - req), axis=1)
        need = SL[np.arange(todo.size), first] < known
        r1 = np.flatnonzero(need)
        if r1.size:
            D[r1, first[r1]] = entries(Qa, todo[r1], first[r1])
        best = np.nanmin(np.where(np.isnan(D), np.inf, D - req), axis=1)
        cand = (SL < best[:, None]) & np.isnan(D)
        r2, c2 = np.nonzero(cand)
        if r2.size:
            D[r2, c2] = entries(Qa, todo[r2], c2)
        return D

    def _min_distance_tiered(
        self, Qa: NDArray[np.float64], LB: NDArray[np.float64], cutoff: float,
        exact_cutoff: float,
    ) -> MinDistances:
        """:meth:`min_distance` with a cutoff on a robot with meshes: capsule bounds, then the
        convex hulls' distances where the capsule bound of the clearance is below ``cutoff``,
        then the meshes' exact distances only where the hulls' bound is below
        ``exact_cutoff``."""
        T = Qa.shape[0]
        req = self.required
        SL = LB - req
        rows_all = np.arange(T)
        cpair = SL.argmin(axis=1)
        clear = SL[rows_all, cpair]
        dpair = LB.argmin(axis=1)
        dist = LB[rows_all, dpair]
        exact = np.zeros(T, dtype=bool)
        todo = np.flatnonzero(clear < cutoff)
        if todo.size:
            D = self._two_phase(Qa, todo, LB, self._bound_entries)
            Dc = np.where(np.isnan(D), np.inf, D - req)
            lb_c = Dc.min(axis=1)
            sel = np.flatnonzero(lb_c < exact_cutoff)
            is_exact = np.zeros(D.shape, dtype=bool)
            is_exact[:, ~self._pair_mesh] = True
            if sel.size:
                # the hull values of the selected configurations are bounds: two phases again
                # on them with the meshes' exact distances
                Ds = np.where(is_exact[sel], D[sel], np.nan)
                Ls = LB.copy()
                Ls[todo[sel]] = np.where(np.isnan(D[sel]), LB[todo[sel]], D[sel])
                Ds = self._two_phase(Qa, todo[sel], Ls, self._exact_entries, Ds)
                D[sel] = np.where(np.isnan(Ds), D[sel], Ds)
                is_exact[sel] = ~np.isnan(Ds)
            Dc = np.where(np.isnan(D), np.inf, D - req)
            cp = Dc.argmin(axis=1)
            cpair[todo] = cp
            clear[todo] = Dc[np.arange(todo.size), cp]
            Dd = np.where(np.isnan(D), np.inf, D)
            dp = Dd.argmin(axis=1)
            dpair[todo] = dp
            dist[todo] = Dd[np.arange(todo.size), dp]
            exact[todo] = is_exact[np.arange(todo.size), cp]
        return MinDistances(dist, dpair, clear, cpair, exact, self.pairs)

    # ---- public queries -------------------------------------------------------------------
    @property
    def n_pairs(self) -> int:
        """Number of checked pairs ``P``."""
        return len(self._ga)

    def distances(self, q: ArrayLike) -> NDArray[np.float64]:
        """Signed distance (m) of every checked pair at configuration ``q (nq,)``: ``(P,)``,
        in the order of :attr:`pairs` (coal, every pair)."""
        qa = self._check_Q(q, "q")
        if qa.shape[0] != 1:
            raise InputError(f"q must have shape ({self.nq},), got {np.shape(q)}")
        pin.computeDistances(self.model, self.data, self.geometry_model, self.geometry_data, qa[0])
        return np.fromiter(
            (r.min_distance for r in self.geometry_data.distanceResults), float, self.n_pairs
        )

    def closest_points(self, q: ArrayLike, pair: int) -> NDArray[np.float64]:
        """``(2, 3)`` closest points (m, base frame) of pair ``pair`` at ``q (nq,)``."""
        qa = self._check_Q(q, "q")[0]
        if not (0 <= int(pair) < self.n_pairs):
            raise InputError(f"pair = {pair!r}; expected an index in [0, {self.n_pairs})")
        gm, gd = self.geometry_model, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, qa)
        r = pin.computeDistance(gm, gd, int(pair))
        return np.array([r.getNearestPoint1(), r.getNearestPoint2()], dtype=float)

    def min_distance(
        self, Q: ArrayLike, cutoff: float | None = None, exact_cutoff: float | None = None
    ) -> MinDistances:
        """The closest pair at each of many configurations ``Q (T, nq)``.

        Bounding-capsule lower bounds of all pairs are computed for all configurations at once
        (numpy); coal is called per configuration only for pairs whose bound is below the best
        exact value found so far (usually one or two). With ``cutoff`` (m), configurations whose
        lower bound of the clearance is ``>= cutoff`` are not computed exactly (``exact`` False):
        ``cutoff=0`` answers "is anything too close?" with exact values only where it is.
        Any batch shape can be flattened into T, e.g. ``(m * P * k, nq)``.

        On a robot with collision meshes and a ``cutoff``, the bound is tightened by coal on the
        meshes' convex hulls (a hull contains its mesh: ~10 x cheaper than the mesh, and near
        it for convex-ish links) where the capsule bound is below ``cutoff``, and the meshes'
        exact distances are computed only where that bound is below ``exact_cutoff`` (m,
        default ``cutoff``; at most ``cutoff``): elsewhere ``clearance`` is the bound
        (``exact`` False). Without meshes or without ``cutoff`` nothing changes.
        """
        Qa = self._check_Q(Q)
        if cutoff is not None and not (
            isinstance(cutoff, (int, float, np.floating)) and not math.isnan(cutoff)
        ):
            raise InputError(f"cutoff = {cutoff!r}; expected a number (m) or None")
        if exact_cutoff is not None and not (
            isinstance(exact_cutoff, (int, float, np.floating)) and not math.isnan(exact_cutoff)
        ):
            raise InputError(f"exact_cutoff = {exact_cutoff!r}; expected a number (m) or None")
        T = Qa.shape[0]
        req = self.required
        LB = self._pair_lower_bounds(
            Qa, None if cutoff is None else float(cutoff), prune_to_best=True
        )
        if cutoff is not None and bool(self._pair_mesh.any()):
            ec = float(cutoff) if exact_cutoff is None else min(float(exact_cutoff), cutoff)
            return self._min_distance_tiered(Qa, LB, float(cutoff), ec)
        SL = LB - req
        has_margin = bool(np.any(req != 0.0))
        rows_all = np.arange(T)
        cpair = SL.argmin(axis=1)
        clear = SL[rows_all, cpair]
        dpair = LB.argmin(axis=1) if has_margin else cpair
        dist = LB[rows_all, dpair]
        exact = np.zeros(T, dtype=bool)
        todo = rows_all if cutoff is None else np.flatnonzero(clear < cutoff)
        if todo.size:
            # phase 1: the pair(s) with the smallest bound, exactly
            if has_margin:  # both closest pairs, once where they are the same pair
                other = dpair[todo] != cpair[todo]
                rows = np.concatenate([todo, todo[other]])
                cols = np.concatenate([cpair[todo], dpair[todo][other]])
            else:
                rows, cols = todo, cpair[todo]
            D = np.full((todo.size, LB.shape[1]), np.nan)
            local = np.searchsorted(todo, rows)
            D[local, cols] = self._exact_entries(Qa, rows, cols)
            # phase 2: every other pair whose bound is below the exact value found
            best_c = np.nanmin(D - req, axis=1)
            cand = SL[todo] < best_c[:, None]
            if has_margin:
                best_d = np.nanmin(D, axis=1)
                cand |= LB[todo] < best_d[:, None]
            cand &= np.isnan(D)
            r2, c2 = np.nonzero(cand)
            if r2.size:
                D[r2, c2] = self._exact_entries(Qa, todo[r2], c2)
            Dc = np.where(np.isnan(D), np.inf, D - req)
            cpair[todo] = Dc.argmin(axis=1)
            clear[todo] = Dc[np.arange(todo.size), cpair[todo]]
            if has_margin:
                Dd = np.where(np.isnan(D), np.inf, D)
                dpair[todo] = Dd.argmin(axis=1)
                dist[todo] = Dd[np.arange(todo.size), dpair[todo]]
            else:
                dpair, dist = cpair, clear
            exact[todo] = True
        return MinDistances(dist, dpair, clear, cpair, exact, self.pairs)

    # ---- certified clearance --------------------------------------------------------------
    def point_speed_bounds(self, qd_max: ArrayLike) -> NDArray[np.float64]:
        """``(..., P)`` bounds (m/s) on how fast each pair's distance changes, given joint speed
        bounds ``qd_max (..., nq)`` (rad/s or m/s): ``sum_j |qd_j| W[p, j]``."""
        V = np.abs(np.asarray(qd_max, dtype=float))
        return V @ self.lever_arms.T

    def clearance_along(
        self,
        times: ArrayLike,
        q: ArrayLike,
        qd_max: Any,
        *,
        tol: float = 0.005,
        refine: bool = True,
        min_step: float = 1e-4,
    ) -> ClearanceResult:
        """Clearance of a sampled motion with a certified lower bound between the samples.

        For every sample interval ``[t_a, t_b]`` (length h) and pair, with ``s`` the pair's
        speed bound on the interval, ``(d_a + d_b - s h) / 2`` bounds the pair distance from
        below on the whole interval. Far pairs use their bounding-capsule bound for ``d``;
        coal's exact distance is computed wherever the bound of ``distance - required`` falls
        below the target ``tau``: ``c - tol`` when the smallest sampled clearance ``c`` exceeds
        ``tol``, 0 when ``0 < c <= tol`` (enough to certify), ``c - tol`` otherwise; or where
        the bound of the distance falls below ``d - tol`` (``d`` the smallest sampled
        distance). Intervals that still miss a target are bisected when the trajectory is
        given.

        Args:
            times: ``(T,)`` strictly increasing sample times (s), ``T >= 2``.
            q: ``(T, nq)`` configurations at ``times``.
            qd_max: a bound on the joint speeds valid between the samples: ``(nq,)`` over the
                whole motion or ``(T - 1, nq)`` per interval (rad/s); or the trajectory itself
                (anything with ``evaluate(t, order)`` and ``peaks()`` giving exact ``qd`` and
                ``qdd``, e.g. :class:`planner.trajectory.poly353.Trajectory353`): then each
                interval's bound is ``min(V, (|qd_a| + |qd_b| + A h) / 2)`` from the exact peak
                speed ``V`` and acceleration ``A``, and intervals whose bound stays below the
                target are bisected (``refine``) down to ``min_step`` (s).
            tol: looseness (m) accepted between the sampled clearance and the certified bound.

        Returns:
            :class:`ClearanceResult`.
        """
        t = np.asarray(times, dtype=float)
        Qa = self._check_Q(q, "q")
        if t.ndim != 1 or t.shape[0] != Qa.shape[0] or t.shape[0] < 2:
            raise InputError(
                f"times must be (T,) with T >= 2 matching q {Qa.shape}, got shape {t.shape}"
            )
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("times must be finite and strictly increasing (s)")
        if not (isinstance(tol, (int, float, np.floating)) and math.isfinite(tol) and tol > 0):
            raise InputError(f"tol = {tol!r}; expected a finite distance > 0 m")
        traj = None
        Qd: NDArray | None = None
        v_peak = a_peak = fixed_V = None
        if hasattr(qd_max, "evaluate") and hasattr(qd_max, "peaks"):
            traj = qd_max
            pk = traj.peaks()
            v_peak = np.asarray(pk.qd, dtype=float)
            a_peak = None if pk.qdd is None else np.asarray(pk.qdd, dtype=float)
            Qd = np.asarray(traj.evaluate(t, 1), dtype=float)
        else:
            V = np.abs(np.asarray(qd_max, dtype=float))
            if V.shape not in ((self.nq,), (t.shape[0] - 1, self.nq)) or not np.all(np.isfinite(V)):
                raise InputError(
                    f"qd_max must be ({self.nq},) or ({t.shape[0] - 1}, {self.nq}) finite speed "
                    f"bounds (rad/s) or a trajectory, got shape {V.shape}"
                )
            fixed_V = np.broadcast_to(V, (t.shape[0] - 1, self.nq))
            refine = False

        def speeds(tt: NDArray, qd: NDArray | None) -> NDArray:
            """(I, P) pair speed bounds (m/s) per interval."""
            if fixed_V is not None:
                return self.point_speed_bounds(fixed_V)
            assert qd is not None and v_peak is not None
            h = np.diff(tt)
            Vi = np.broadcast_to(v_peak, (h.size, self.nq))
            if a_peak is not None:
                aq = np.abs(qd)
                Vi = np.minimum(Vi, (aq[:-1] + aq[1:] + a_peak * h[:, None]) / 2.0)
            return self.point_speed_bounds(Vi)

        req = self.required
        D = self._pair_lower_bounds(Qa)
        E = np.zeros(D.shape, dtype=bool)
        E[:, ~self._moving] = True
        rounds = 0
        while True:
            c_min = self._global_min(Qa, D, E, req)[0]
            d_min = self._global_min(Qa, D, E, None)[0]
            tau = c_min - tol if (c_min - tol > 0 or c_min <= 0) else 0.0
            tau_d = d_min - tol  # the raw bound, too, within tol of the samples
            h = np.diff(t)
            S = speeds(t, Qd)  # (I, P)
            B = (D[:-1] + D[1:]) / 2.0 - S * h[:, None] / 2.0
            fail = (B - req < tau) | (B < tau_d)
            need = np.zeros(D.shape, dtype=bool)
            need[:-1] |= fail
            need[1:] |= fail
            need &= ~E
            if need.any():
                rows, cols = np.nonzero(need)
                D[rows, cols] = self._exact_entries(Qa, rows, cols)
                E[rows, cols] = True
                B = (D[:-1] + D[1:]) / 2.0 - S * h[:, None] / 2.0
                fail = (B - req < tau) | (B < tau_d)
            if not refine or rounds >= MAX_REFINE_ROUNDS:
                break
            split = np.flatnonzero(fail.any(axis=1) & (h > 2 * min_step))
            if split.size == 0 or t.size + split.size > MAX_SAMPLES:
                break
            assert traj is not None and Qd is not None
            tm = (t[split] + t[split + 1]) / 2.0
            Qm = self._check_Q(traj.evaluate(tm, 0), "trajectory positions")
            Qdm = np.asarray(traj.evaluate(tm, 1), dtype=float)
            Dm = self._pair_lower_bounds(Qm)
            Em = np.zeros(Dm.shape, dtype=bool)
            Em[:, ~self._moving] = True
            order = np.argsort(np.concatenate([t, tm]), kind="stable")
            t = np.concatenate([t, tm])[order]
            Qa = np.concatenate([Qa, Qm])[order]
            Qd = np.concatenate([Qd, Qdm])[order]
            D = np.concatenate([D, Dm])[order]
            E = np.concatenate([E, Em])[order]
            rounds += 1

        # the bound never exceeds the exact sample values at the interval ends
        ends = np.minimum(np.where(E[:-1], D[:-1], np.inf), np.where(E[1:], D[1:], np.inf))
        B = np.minimum(B, ends)
        i_lb, p_lb = np.unravel_index(int(np.argmin(B)), B.shape)
        clearance_lb = float((B - req).min())
        c_min = self._global_min(Qa, D, E, req)[0]
        d_min, k_d, p_d = self._global_min(Qa, D, E, None)
        return ClearanceResult(
            min_distance=d_min,
            pair=self.pairs[p_d],
            time=float(t[k_d]),
            points=self.closest_points(Qa[k_d], p_d),
            lower_bound=float(B[i_lb, p_lb]),
            lower_bound_pair=self.pairs[int(p_lb)],
            lower_bound_interval=(float(t[i_lb]), float(t[i_lb + 1])),
            margin=self.margin,
            min_clearance=c_min,
            clearance_lower_bound=clearance_lb,
            clear=clearance_lb >= 0.0,
            violated=c_min < 0.0,
            n_samples=int(t.size),
            max_step=float(h.max()),
            speed_bound=float(S.max()) if S.size else 0.0,
        )

    def _global_min(
        self, Qa: NDArray, D: NDArray, E: NDArray, req: NDArray | None
    ) -> tuple[float, int, int]:
        """Smallest exact ``D - req`` over all samples and pairs: ``(value, sample, pair)``.

        ``D`` holds lower bounds (exact where ``E``); entries are made exact (in place) in
        increasing order of their bound until the bound exceeds the best exact value.
        """
        off = np.zeros(D.shape[1]) if req is None else req
        L = D - off
        while True:
            V = np.where(E, D - off, np.inf)
            flat = int(np.argmin(V))
            best = float(V.flat[flat])
            cand = np.flatnonzero(((L < best) & ~E).ravel())
            if cand.size == 0:
                break
            if cand.size > 2048:  # the smallest bounds first: a good best prunes the rest
                cand = cand[np.argpartition(L.ravel()[cand], 2047)[:2048]]
            rows, cols = np.divmod(cand, D.shape[1])
            D[rows, cols] = self._exact_entries(Qa, rows, cols)
            E[rows, cols] = True
        bk, bp = divmod(flat, D.shape[1])
        return best, bk, bp

    def clearance_of(
        self, trajectory: Any, tol: float = 0.005, min_step: float = 1e-4
    ) -> ClearanceResult:
        """Certified clearance of a whole trajectory, sampling step chosen from the bound.

        With ``s_max`` the largest pair speed bound (exact peak joint speeds times the lever
        arms), the step is ``h = 2 tol / s_max`` (so the certified bound lies at most ``tol``
        (m) below the sampled distances), the knots are added, then intervals whose bound is
        below the required distance are bisected (see :meth:`clearance_along`).

        Args:
            trajectory: anything with ``duration``, ``evaluate(t, order)`` and ``peaks()``
                (exact ``qd``, ``qdd``), optionally ``knots``.
            tol: looseness (m) accepted between samples and the certified bound, > 0.
            min_step: smallest interval bisected (s).
        """
        if not (isinstance(tol, (int, float, np.floating)) and math.isfinite(tol) and tol > 0):
            raise InputError(f"tol = {tol!r}; expected a finite distance > 0 m")
        duration = float(trajectory.duration)
        if not (math.isfinite(duration) and duration > 0):
            raise InputError(f"trajectory duration = {duration!r}; expected > 0 s")
        v_peak = np.asarray(trajectory.peaks().qd, dtype=float)
        s_max = float(self.point_speed_bounds(v_peak).max()) if self.n_pairs else 0.0
        n = 1 if s_max <= 0 else math.ceil(duration * s_max / (2.0 * tol))
        if n + 1 > MAX_SAMPLES:
            raise InputError(
                f"tol = {tol!r} m needs {n + 1} samples over {duration:g} s "
                f"(pair speed bound {s_max:.3g} m/s); expected at most {MAX_SAMPLES} (a larger "
                "tol)"
            )
        t = np.linspace(0.0, duration, n + 1)
        knots = np.asarray(getattr(trajectory, "knots", np.zeros(0)), dtype=float).ravel()
        t = np.unique(np.concatenate([t, knots[(knots >= 0) & (knots <= duration)]]))
        Q = trajectory.evaluate(t, 0)
        return self.clearance_along(t, Q, trajectory, tol=tol, refine=True, min_step=min_step)


def check_waypoints_clear(checker: CollisionChecker, waypoints: ArrayLike) -> None:
    """Raise :class:`CollisionError` if a waypoint configuration collides or breaks the margin.

    Args:
        checker: the collision checker of the task.
        waypoints: ``(N, nq)`` joint values (rad or m).

    Raises:
        CollisionError: naming the waypoint (1-based, as in the task file), the obstacle or
            link pair, the distance and the required one.
    """
    W = checker._check_Q(waypoints, "waypoints")
    res = checker.min_distance(W)
    for i in range(W.shape[0]):
        if res.clearance[i] < 0.0:
            p = int(res.clearance_pair[i])
            a, b = checker.pairs[p]
            d = res.clearance[i] + checker.required[p]
            if checker.is_self[p]:
                what = f"links {a!r} and {b!r} collide (distance {d * 1e3:.1f} mm)"
            else:
                what = (
                    f"obstacle {b!r} is {d * 1e3:.1f} mm from link {a!r}; the margin is "
                    f"{checker.required[p] * 1e3:.1f} mm"
                    if d >= 0
                    else f"link {a!r} is inside obstacle {b!r} ({-d * 1e3:.1f} mm deep)"
                )
            raise CollisionError(f"waypoint {i + 1} of {W.shape[0]}: {what}")
