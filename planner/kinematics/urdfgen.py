"""Generate a URDF (written with yourdfpy) from a :class:`~planner.kinematics.dh.DHTable`.

Naming follows ROS-Industrial: the base link is ``table.base_link`` (``base_link``), the moving
links are ``link_1 .. link_n``, the revolute joints carry the DH joint names (``joint_1 ..
joint_n`` in the shipped files), and the tool frame ``table.tool_frame`` (``tool0``) is a link
attached to ``link_n`` by a fixed joint ``joint_n-<tool>`` at DH frame n.

Joint origins (``theta = q + theta_offset``):

* modified DH row (alpha_{i-1}, a_{i-1}, d_i): origin of joint i in link i-1 is
  ``Rot_x(alpha) Trans_x(a) Trans_z(d) Rot_z(theta_offset)``, i.e. xyz =
  ``(a, -sin(alpha) d, cos(alpha) d)``, rotation ``Rot_x(alpha) Rot_z(theta_offset)``; the tool
  joint is the identity.
* standard DH row (alpha_i, a_i, d_i): origin of joint 1 is ``Rot_z(theta_offset_1)``, origin of
  joint i > 1 is ``Trans_z(d_{i-1}) Trans_x(a_{i-1}) Rot_x(alpha_{i-1}) Rot_z(theta_offset_i)``,
  the tool joint ``Trans_z(d_n) Trans_x(a_n) Rot_x(alpha_n)``.

Rotations are converted to URDF rpy (extrinsic x-y-z, ``R = Rz(yaw) Ry(pitch) Rx(roll)``) by
yourdfpy. Visual geometry is primitive: a cylinder along each leg of every link offset and a
cylinder on each joint axis. Inertial data of the table (if any) become ``<inertial>`` elements
(``link_i`` gets joint i's, the base link the table's ``base_inertial``; the payload is not
written), effort limits become ``<limit effort>`` (0 when the table has none). Collision
geometry is the visual primitives grown by ``COLLISION_PAD`` of the characteristic size on every
side (11.45 mm for the IRB 2600), a segment that runs into the next joint's housing stopping
where the housing covers it (see docs/collisions.md). The output is deterministic (same table
-> same bytes).
"""

from __future__ import annotations

import math

import numpy as np
import yourdfpy
from lxml import etree

from planner.kinematics.dh import DHTable

#: Values with smaller magnitude are written as exact zeros (removes 1e-17 from cos(pi/2)).
_SNAP = 1e-12

_LINK_RGBA = (0.93, 0.55, 0.14, 1.0)  # industrial orange
_JOINT_RGBA = (0.25, 0.25, 0.28, 1.0)  # dark grey
_BASE_RGBA = (0.35, 0.35, 0.38, 1.0)


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    T = np.eye(4)
    T[0:2, 0:2] = [[c, -s], [s, c]]
    return T


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _snap(T: np.ndarray) -> np.ndarray:
    T = np.array(T, dtype=float)
    T[np.abs(T) < _SNAP] = 0.0
    return T + 0.0  # turn -0.0 into 0.0


def joint_origins(table: DHTable) -> tuple[list[np.ndarray], np.ndarray]:
    """Fixed origins of the URDF joints.

    Returns:
        ``(origins, tool)``: ``origins[i]`` (4x4) places joint i+1 in its parent link; ``tool``
        (4x4) places the tool frame in ``link_n``.
    """
    origins: list[np.ndarray] = []
    js = table.joints
    if table.convention == "modified":
        for j in js:
            origins.append(_rot_x(j.alpha) @ _trans(j.a, 0.0, j.d) @ _rot_z(j.theta_offset))
        tool = np.eye(4)
    else:
        prev = np.eye(4)
        for j in js:
            origins.append(prev @ _rot_z(j.theta_offset))
            prev = _trans(0.0, 0.0, j.d) @ _trans(j.a, 0.0, 0.0) @ _rot_x(j.alpha)
        tool = prev
    return [_snap(T) for T in origins], _snap(tool)


def _legs(table: DHTable, i: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Straight segments (start, end) in the frame of link i (0 = base) up to the next joint."""
    js = table.joints
    n = table.n
    if table.convention == "modified":
        if i >= n:
            return []
        j = js[i]
        p1 = np.array([j.a, 0.0, 0.0])
        p2 = np.array([j.a, -math.sin(j.alpha) * j.d, math.cos(j.alpha) * j.d])
    else:
        if i == 0:
            return []
        j = js[i - 1]
        p1 = np.array([0.0, 0.0, j.d])
        p2 = np.array([j.a, 0.0, j.d])
    legs = []
    for s, e in ((np.zeros(3), p1), (p1, p2)):
        if np.linalg.norm(e - s) > 1e-9:
            legs.append((s, e))
    return legs


def _cylinder_between(s: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, float]:
    """Pose (4x4) of a cylinder whose axis (z) runs from s to e, and its length."""
    v = e - s
    length = float(np.linalg.norm(v))
    z = v / length
    # deterministic orthonormal frame with z along v
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    T[:3, 3] = (s + e) / 2.0
    return _snap(T), length


def _scale(table: DHTable) -> float:
    """Characteristic size (m) for the visual radii."""
    total = sum(abs(j.a) + abs(j.d) for j in table.joints)
    return max(total, 0.05)


def _r(x: float) -> float:
    """Round a visual dimension so the file is short and deterministic."""
    return float(f"{x:.6g}")


def _link_inertial(table: DHTable, i: int) -> yourdfpy.Inertial | None:
    """The ``<inertial>`` of link i (0 = base link) from the table, or None when it has none."""
    inertial = table.base_inertial if i == 0 else table.joints[i - 1].inertial
    if inertial is None:
        return None
    origin = np.eye(4)
    origin[:3, 3] = inertial.com
    return yourdfpy.Inertial(origin=_snap(origin), mass=inertial.mass, inertia=inertial.matrix)


#: Collision geometry pad, as a fraction of the characteristic size: every visual primitive is
#: copied as a collision primitive grown by this much on every side (radius, half-length, box
#: half-sides); 0.005 x 2.29 m = 11.45 mm for the IRB 2600.
COLLISION_PAD = 0.005


def _collisions(
    visuals: list[yourdfpy.Visual],
    pad: float,
    next_joint: np.ndarray | None = None,
    next_housing: float = 0.0,
) -> list[yourdfpy.Collision]:
    """Collision primitives of a link: its visual primitives, each grown by ``pad`` (m).

    A cylinder gets radius + pad and length + 2 pad, a box every edge + 2 pad, a sphere radius
    + pad; same origin and name. The grown copy contains the visual shape with ``pad`` to spare
    everywhere (URDF has no capsule, so cylinders stay cylinders). One exception: a link segment
    that ends at the next joint and runs along its axis stops where the next link's grown joint
    housing (its axis cylinder, ``next_housing`` long, wider than the segment) begins, i.e.
    ``next_housing / 2 + pad`` (m) short of the joint; the housing covers the rest. So the
    column of the base ends below the housing of joint 1 and the forearm below the wrist: links
    two or three joints apart do not overlap at the joints by construction.

    Args:
        visuals: the link's visual elements.
        pad: growth (m).
        next_joint: ``(4, 4)`` origin of the next joint in this link's frame (z = its axis).
        next_housing: length (m) of the next link's axis cylinder.
    """
    out = []
    for v in visuals:
        g = v.geometry
        origin = v.origin
        if g.cylinder is not None:
            length = float(g.cylinder.length)
            if next_joint is not None and "_segment_" in (v.name or ""):
                z, c = origin[:3, 2], origin[:3, 3]
                end = c + z * length / 2.0
                along = np.linalg.norm(np.cross(z, next_joint[:3, 2])) < 1e-9
                if along and np.linalg.norm(end - next_joint[:3, 3]) < 1e-9:
                    trim = min(next_housing / 2.0 + pad, length)
                    if length - trim <= 1e-9:
                        continue  # wholly inside the next joint's housing
                    origin = origin.copy()
                    origin[:3, 3] = c - z * trim / 2.0
                    origin = _snap(origin)
                    length -= trim
            geom = yourdfpy.Geometry(
                cylinder=yourdfpy.Cylinder(
                    radius=_r(g.cylinder.radius + pad), length=_r(length + 2 * pad)
                )
            )
        elif g.box is not None:
            geom = yourdfpy.Geometry(
                box=yourdfpy.Box(size=np.array([_r(s + 2 * pad) for s in g.box.size]))
            )
        elif g.sphere is not None:
            geom = yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=_r(g.sphere.radius + pad)))
        else:  # pragma: no cover - the generator draws primitives only
            continue
        out.append(yourdfpy.Collision(name=v.name, origin=origin, geometry=geom))
    return out


def dh_to_urdf(table: DHTable) -> str:
    """Build the URDF of a DH table with yourdfpy and return it as a string.

    Joint limits, velocities (rad/s) and efforts (N m; 0 when the table has none) come from the
    table, and so do the links' ``<inertial>`` elements when it has inertial data. The text is
    deterministic: regenerating it from the same table gives the same bytes.
    """
    n = table.n
    size = _scale(table)
    r_link = _r(0.025 * size)
    r_joint = _r(0.035 * size)
    l_joint = _r(0.09 * size)
    mat_link = yourdfpy.Material(name="link", color=yourdfpy.Color(rgba=np.array(_LINK_RGBA)))
    mat_joint = yourdfpy.Material(name="joint", color=yourdfpy.Color(rgba=np.array(_JOINT_RGBA)))
    mat_base = yourdfpy.Material(name="base", color=yourdfpy.Color(rgba=np.array(_BASE_RGBA)))
    origins, tool = joint_origins(table)
    link_names = [table.base_link] + [f"link_{i}" for i in range(1, n + 1)]

    links: list[yourdfpy.Link] = []
    for i, lname in enumerate(link_names):
        visuals: list[yourdfpy.Visual] = []
        if i == 0:
            h = _r(0.06 * size)
            visuals.append(
                yourdfpy.Visual(
                    name=f"{lname}_pedestal",
                    origin=_snap(_trans(0.0, 0.0, -h / 2.0)),
                    geometry=yourdfpy.Geometry(
                        box=yourdfpy.Box(size=np.array([_r(0.2 * size), _r(0.2 * size), h]))
                    ),
                    material=mat_base,
                )
            )
        else:
            visuals.append(
                yourdfpy.Visual(
                    name=f"{lname}_axis",
                    origin=np.eye(4),
                    geometry=yourdfpy.Geometry(
                        cylinder=yourdfpy.Cylinder(radius=r_joint, length=l_joint)
                    ),
                    material=mat_joint,
                )
            )
        for k, (s, e) in enumerate(_legs(table, i)):
            T, length = _cylinder_between(s, e)
            visuals.append(
                yourdfpy.Visual(
                    name=f"{lname}_segment_{k + 1}",
                    origin=T,
                    geometry=yourdfpy.Geometry(
                        cylinder=yourdfpy.Cylinder(radius=r_link, length=_r(length))
                    ),
                    material=mat_link,
                )
            )
        links.append(yourdfpy.Link(name=lname, visuals=visuals, inertial=_link_inertial(table, i)))
    links.append(yourdfpy.Link(name=table.tool_frame))
    pad = _r(COLLISION_PAD * size)
    for i, link in enumerate(links[: n + 1]):
        nxt = links[i + 1] if i < n else None
        housing = [v for v in nxt.visuals if v.name.endswith("_axis")] if nxt else []
        link.collisions.extend(
            _collisions(
                link.visuals,
                pad,
                origins[i] if housing else None,
                float(housing[0].geometry.cylinder.length) if housing else 0.0,
            )
        )

    joints: list[yourdfpy.Joint] = []
    for i, j in enumerate(table.joints):
        joints.append(
            yourdfpy.Joint(
                name=j.name,
                type="revolute",
                parent=link_names[i],
                child=link_names[i + 1],
                origin=origins[i],
                axis=np.array([0.0, 0.0, 1.0]),
                limit=yourdfpy.Limit(
                    effort=j.effort or 0.0, velocity=j.velocity, lower=j.lower, upper=j.upper
                ),
            )
        )
    joints.append(
        yourdfpy.Joint(
            name=f"{table.joints[-1].name}-{table.tool_frame}",
            type="fixed",
            parent=link_names[-1],
            child=table.tool_frame,
            origin=tool,
        )
    )
    robot = yourdfpy.Robot(
        name=table.name, links=links, joints=joints, materials=[mat_link, mat_joint, mat_base]
    )
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    xml = etree.tostring(
        urdf.write_xml(), xml_declaration=True, pretty_print=True, encoding="UTF-8"
    ).decode("utf-8")
    header = (
        f"<!-- Generated by planner.kinematics.urdfgen from the DH table {table.name!r} "
        f"({table.convention} DH). Do not edit by hand: regenerate with scripts/gen_urdfs.py "
        "or `planner urdf`. -->\n"
    )
    first, rest = xml.split("\n", 1)
    return f"{first}\n{header}{rest}"


__all__ = ["dh_to_urdf", "joint_origins"]
