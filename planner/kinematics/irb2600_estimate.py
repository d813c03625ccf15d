"""ESTIMATED dynamic data of the ABB IRB 2600-12/1.65: link inertias and joint torque limits.

ABB publishes the robot's mass (about 272 kg), its rated payload (12 kg) and its axis speeds,
but no link masses, inertias or motor torques. Every number made here is an ASSUMPTION; the
procedure (docs/dynamics.md, "The IRB 2600 model"):

1. **Solids from the DH geometry.** Every link is a union of solid cylinders of one uniform
   density: a housing on its own joint axis (radius, length in :data:`AXIS_SOLIDS`), centred on
   the joint, a cylinder along its own axis over the DH offset ``d_i`` (the IRB 2600's forearm
   tube turns with axis 4, its flange with axis 6; radii :data:`AXIAL_RADII`) and one along
   the offset ``a_i`` to the next joint (:data:`OFFSET_RADII`); the fixed base is the column up
   to joint 1. The offsets are read from each DH table, so the paper-convention and
   ABB-convention models describe the same bodies in their own link frames.
2. **Masses scaled to the datasheet.** The density is chosen so that base + links weigh
   :data:`DATASHEET_MASS_KG`.
3. **Torque limits.** With the rated payload (:data:`RATED_PAYLOAD_KG`, a solid sphere of
   radius :data:`PAYLOAD_RADIUS_M`) at its worst allowed place :data:`WORST_PAYLOAD_COM_M`
   (off the flange axis, so that the wrist axes must hold it too),
   joint j's limit is :data:`TORQUE_FACTOR` x the largest, over a seeded sample of
   configurations in the ABB ranges plus the stretched horizontal arm, of
   ``|g_j(q)| + M_jj(q) a_j`` (holding the arm against gravity while accelerating joint j at
   its assumed acceleration limit ``a_j`` of ``abb.dh.toml``), rounded up to two significant
   digits. So the torque limits are consistent with the assumed acceleration limits.

``python scripts/estimate_irb2600_dynamics.py`` prints the TOML fragments (the numbers in
``robots/irb2600/*.dh.toml``) and ``--check`` verifies that the files hold them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from planner.kinematics.dh import DHTable
from planner.kinematics.inertia import Inertial, axis_frame, combine, cylinder

#: ASSUMPTION: mass of the IRB 2600-12/1.65 with its base (kg), ABB datasheet "about 272 kg".
DATASHEET_MASS_KG = 272.0
#: Rated payload (kg), ABB datasheet (IRB 2600-12/1.65).
RATED_PAYLOAD_KG = 12.0
#: ASSUMPTION: payload centre of mass in the tool frame (m): 0.1 m out along the flange axis.
PAYLOAD_COM_M = (0.0, 0.0, 0.1)
#: ASSUMPTION: the payload's centre of mass used for the torque limits (m, tool frame): 0.1 m
#: out along the flange axis and 0.1 m off it (a corner of a load diagram).
WORST_PAYLOAD_COM_M = (0.1, 0.0, 0.1)
#: ASSUMPTION: the payload's inertia is that of a solid sphere of this radius (m).
PAYLOAD_RADIUS_M = 0.05
#: ASSUMPTION: joint-axis housings, link index -> (radius m, length m), centred on the joint.
AXIS_SOLIDS: dict[int, tuple[float, float]] = {
    1: (0.16, 0.30),
    2: (0.11, 0.22),
    3: (0.11, 0.22),
    4: (0.07, 0.16),
    5: (0.06, 0.14),
    6: (0.04, 0.03),
}
#: ASSUMPTION: radius (m) of the cylinder along joint i's own axis over its offset ``d_i``,
#: carried by link i (``d_1``, the column up to joint 1, is carried by the fixed base).
AXIAL_RADII: dict[int, float] = {1: 0.18, 2: 0.10, 3: 0.10, 4: 0.06, 5: 0.05, 6: 0.045}
#: ASSUMPTION: radius (m) of the cylinder along the offset ``a_i`` from joint i to joint i + 1,
#: carried by link i.
OFFSET_RADII: dict[int, float] = {1: 0.14, 2: 0.075, 3: 0.09, 4: 0.06, 5: 0.05}
#: ASSUMPTION: torque limit = this factor x the largest holding-plus-accelerating torque.
TORQUE_FACTOR = 1.5
#: Configurations sampled (seed 0) for the torque limits.
TORQUE_SAMPLES = 4096
#: The stretched horizontal arm in the ABB convention (rad): lower arm horizontal (A2 = 90 deg),
#: forearm in line with it (A3 = -90 deg + atan(115 / 795)), wrist straight.
STRETCHED_ABB = np.radians([0.0, 90.0, -90.0 + math.degrees(math.atan2(115.0, 795.0)), 0, 0, 0])
#: The ABB axis ranges used for the sample (rad); axes 4 and 6 limited to one turn.
ABB_SAMPLE_LOWER = np.radians([-180.0, -95.0, -180.0, -180.0, -120.0, -180.0])
ABB_SAMPLE_UPPER = np.radians([180.0, 155.0, 75.0, 180.0, 120.0, 180.0])


def link_solids(table: DHTable, i: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Unit-density solids of link i (0 = base): ``(volume m^3, centre (3,) m, tensor)``.

    Only the modified (Craig) convention. Link i >= 1 carries a housing on its joint axis
    (:data:`AXIS_SOLIDS`), the cylinder along its own axis over ``d_i`` (from ``(0, 0, -d_i)``
    to its origin; radius :data:`AXIAL_RADII`) and the cylinder along the offset ``a_i`` to the
    next joint (to ``(a_i, 0, 0)``; radius :data:`OFFSET_RADII`). The base carries the column
    over ``d_1`` up to joint 1. Zero-length cylinders are left out. The tensor (about the
    solid's centre, link-frame axes) is the unit-density one (m^5): multiply volume and tensor
    by the density for kg and kg m^2.
    """
    if table.convention != "modified":
        raise NotImplementedError("the IRB 2600 estimate reads modified DH tables only")
    segments: list[tuple[float, np.ndarray, np.ndarray]] = []  # (radius, start, end)
    if i == 0:
        j = table.joints[0]
        p1 = np.array([j.a, 0.0, 0.0])
        p2 = np.array([j.a, -math.sin(j.alpha) * j.d, math.cos(j.alpha) * j.d])
        segments.append((AXIAL_RADII[1], p1, p2))
    else:
        d = table.joints[i - 1].d
        if i > 1:
            segments.append((AXIAL_RADII[i], np.array([0.0, 0.0, -d]), np.zeros(3)))
        if i < table.n:
            a = table.joints[i].a
            segments.append((OFFSET_RADII[i], np.zeros(3), np.array([a, 0.0, 0.0])))
    parts: list[tuple[float, np.ndarray, np.ndarray]] = []
    if i > 0:
        r, length = AXIS_SOLIDS[i]
        vol = math.pi * r * r * length
        parts.append((vol, np.zeros(3), cylinder(vol, r, length)))
    for r, s, e in segments:
        length = float(np.linalg.norm(e - s))
        if length < 1e-9:
            continue
        vol = math.pi * r * r * length
        R = axis_frame(e - s)
        parts.append((vol, 0.5 * (s + e), R @ cylinder(vol, r, length) @ R.T))
    return parts


def density(table: DHTable) -> float:
    """Uniform density (kg/m^3) that makes base + links weigh :data:`DATASHEET_MASS_KG`."""
    volume = sum(v for i in range(table.n + 1) for v, _, _ in link_solids(table, i))
    return DATASHEET_MASS_KG / volume


def estimate_inertials(table: DHTable) -> tuple[Inertial, list[Inertial]]:
    """ESTIMATED inertials ``(base, [link_1 .. link_n])`` of an IRB 2600 DH table.

    Rounded to 6 significant digits (as written into the DH files); the base mass takes the
    rounding remainder so that the total is :data:`DATASHEET_MASS_KG`.
    """
    rho = density(table)
    out = []
    for i in range(table.n + 1):
        parts = [(rho * v, c, rho * I) for v, c, I in link_solids(table, i)]
        out.append(combine(parts).rounded(6))
    # the base takes the rounding remainder, so that the total is the datasheet figure exactly
    base_mass = round(DATASHEET_MASS_KG - sum(x.mass for x in out[1:]), 9)
    return dataclasses.replace(out[0], mass=base_mass), out[1:]


def rated_payload() -> Inertial:
    """The ASSUMED rated payload: 12 kg, com 0.1 m along the flange axis, a 0.05 m sphere."""
    i = 0.4 * RATED_PAYLOAD_KG * PAYLOAD_RADIUS_M**2
    return Inertial(RATED_PAYLOAD_KG, PAYLOAD_COM_M, (i, i, i, 0.0, 0.0, 0.0))


def with_inertials(table: DHTable, effort: np.ndarray | None = None) -> DHTable:
    """``table`` with the estimated inertials, the rated payload and (optionally) efforts."""
    base, links = estimate_inertials(table)
    joints = tuple(
        dataclasses.replace(
            j, inertial=links[k], effort=None if effort is None else float(effort[k])
        )
        for k, j in enumerate(table.joints)
    )
    return dataclasses.replace(table, joints=joints, base_inertial=base, payload=rated_payload())


def _round_up(x: float, digits: int = 2) -> float:
    """Round up to ``digits`` significant digits (1234 -> 1300)."""
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - digits + 1
    return float(math.ceil(x / 10.0**e - 1e-9) * 10.0**e)


def holding_torques(robot, acceleration: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``|g_j(q)| + M_jj(q) a_j`` (N m) at configurations q ``(m, n)`` -> ``(m, n)``."""
    g = robot.gravity(q)
    M = robot.mass_matrix(q)
    return np.abs(g) + np.diagonal(M, axis1=-2, axis2=-1) * acceleration


def derive_effort_limits(abb_table: DHTable) -> np.ndarray:
    """ASSUMED torque limits (N m) of the IRB 2600 from the ABB-convention table (see module).

    ``abb_table`` must give acceleration limits; the estimate uses its own inertials plus the
    rated payload.
    """
    from planner.kinematics.robot import Robot
    from planner.kinematics.urdfgen import dh_to_urdf

    acc = abb_table.acceleration
    if acc is None:
        raise ValueError("the ABB table needs acceleration limits to derive torque limits")
    table = with_inertials(abb_table)
    robot = Robot.from_urdf_string(dh_to_urdf(table), name="irb2600-estimate")
    payload = rated_payload()
    robot = robot.with_payload(RATED_PAYLOAD_KG, com=WORST_PAYLOAD_COM_M, inertia=payload.matrix)
    rng = np.random.default_rng(0)
    Q = rng.uniform(ABB_SAMPLE_LOWER, ABB_SAMPLE_UPPER, (TORQUE_SAMPLES, table.n))
    stretched = STRETCHED_ABB
    Q = np.vstack([stretched, Q])
    worst = holding_torques(robot, acc, Q).max(axis=0)
    return np.array([_round_up(TORQUE_FACTOR * w) for w in worst])


def _fmt(x: float) -> str:
    return repr(float(f"{x:.9g}")) if abs(x) >= 1e-12 else "0.0"


def inertial_toml(
    header: str, inertial: Inertial, frame: str = "link frame", assumed_mass: bool = True
) -> str:
    """One inertial as a TOML table (com in mm, as in the IRB files), every number marked
    ASSUMPTION (the mass too unless ``assumed_mass`` is False).

    Zero off-diagonal tensor entries are left out (they default to 0).
    """
    com = ", ".join(_fmt(1000.0 * c) for c in inertial.com)
    six = ", ".join(
        f"{k} = {_fmt(v)}"
        for k, v in zip(("ixx", "iyy", "izz", "ixy", "ixz", "iyz"), inertial.inertia, strict=True)
        if k in ("ixx", "iyy", "izz") or abs(v) >= 1e-12
    )
    mass_note = "kg, ASSUMPTION" if assumed_mass else "kg, ABB datasheet"
    return (
        f"{header}  # ASSUMPTION: estimated, see docs/dynamics.md\n"
        f"mass = {_fmt(inertial.mass)}  # {mass_note}\n"
        f"com = [{com}]  # mm, {frame}, ASSUMPTION\n"
        f"inertia = {{ {six} }}  # kg m^2 at the com, ASSUMPTION\n"
    )


def toml_fragments(table: DHTable, effort: np.ndarray) -> dict[str, str]:
    """TOML text of the estimated data: ``{joint name: effort + [joints.inertial], "base":
    [base_inertial], "payload": [payload]}``."""
    base, links = estimate_inertials(table)
    out = {}
    for k, j in enumerate(table.joints):
        out[j.name] = f"effort = {_fmt(effort[k])}  # ASSUMPTION (N m), derived\n" + inertial_toml(
            "[joints.inertial]", links[k]
        )
    out["base"] = inertial_toml("[base_inertial]", base)
    out["payload"] = inertial_toml(
        "[payload]", rated_payload(), frame="tool frame", assumed_mass=False
    ).replace("ASSUMPTION: estimated", "rated payload: ABB datasheet mass; com and tensor ASSUMED")
    return out


def check_table(table: DHTable, effort: np.ndarray, rtol: float = 1e-9) -> list[str]:
    """Differences between a DH table's dynamic data and the estimate (empty: they agree).

    ``effort``: the torque limits derived from the ABB table (:func:`derive_effort_limits`).
    """
    problems: list[str] = []
    base, links = estimate_inertials(table)
    want = [
        ("base_inertial", table.base_inertial, base),
        ("payload", table.payload, rated_payload()),
    ]
    want += [(f"{j.name} inertial", j.inertial, links[k]) for k, j in enumerate(table.joints)]
    for label, got, exp in want:
        if got is None:
            problems.append(f"{table.name}: {label} missing")
            continue
        a = np.array([got.mass, *got.com, *got.inertia])
        b = np.array([exp.mass, *exp.com, *exp.inertia])
        if not np.allclose(a, b, rtol=rtol, atol=1e-12):
            problems.append(f"{table.name}: {label} is {a.tolist()}, the estimate {b.tolist()}")
    got_e = table.effort
    if got_e is None or not np.allclose(got_e, effort, rtol=rtol):
        problems.append(f"{table.name}: effort {got_e}, the estimate {effort.tolist()}")
    return problems


__all__ = [
    "ABB_SAMPLE_LOWER",
    "ABB_SAMPLE_UPPER",
    "AXIS_SOLIDS",
    "DATASHEET_MASS_KG",
    "AXIAL_RADII",
    "OFFSET_RADII",
    "PAYLOAD_COM_M",
    "PAYLOAD_RADIUS_M",
    "RATED_PAYLOAD_KG",
    "STRETCHED_ABB",
    "TORQUE_FACTOR",
    "WORST_PAYLOAD_COM_M",
    "density",
    "derive_effort_limits",
    "estimate_inertials",
    "holding_torques",
    "link_solids",
    "rated_payload",
    "check_table",
    "inertial_toml",
    "toml_fragments",
    "with_inertials",
]
