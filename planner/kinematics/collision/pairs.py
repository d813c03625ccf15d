"""Which pairs of geometries the collision checker checks, and why the others are skipped.

Everything here works on plain data (body names, the joint tree's parents and offsets, name
pairs): no coal and no Pinocchio object is needed, so the selection rules are testable on their
own (tests/test_collision.py::test_pair_selection_on_plain_data).

Rules (see :mod:`planner.kinematics.collision`): every robot geometry against every obstacle
unless the user allows the pair; self pairs between geometries of two different links except
adjacent links (one joint, or joints at one point), pairs the user allows and pairs an SRDF
disables. Contacts at the home configuration are dropped afterwards by the checker (they need
coal's distances).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.errors import FileFormatError, InputError
from planner.kinematics.collision.results import SkippedPair

__all__ = [
    "JointTree",
    "PairSelection",
    "joined_at",
    "parse_allowed_pairs",
    "select_pairs",
    "srdf_disabled_pairs",
]


@dataclass(frozen=True)
class JointTree:
    """The joint tree as plain data.

    Attributes:
        parents: ``(nj,)`` parent joint of every joint (joint 0 is the universe).
        offsets: ``(nj,)`` length (m) of every joint's placement in its parent's frame.
        names: ``(nj,)`` joint names.
    """

    parents: tuple[int, ...]
    offsets: tuple[float, ...]
    names: tuple[str, ...]

    @classmethod
    def of_model(cls, model: Any) -> JointTree:
        """The tree of a Pinocchio ``Model``."""
        return cls(
            tuple(int(p) for p in model.parents),
            tuple(float(np.linalg.norm(m.translation)) for m in model.jointPlacements),
            tuple(str(n) for n in model.names),
        )


def joined_at(tree: JointTree, ja: int, jb: int) -> str:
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
            j = int(tree.parents[j])
        if j != top or not path:
            continue
        path = path[::-1]  # from the child of top down to low
        if all(tree.offsets[k] < 1e-9 for k in path[1:]):
            names = [tree.names[k] for k in path]
            if len(names) == 1:
                return f"joint {names[0]}"
            return f"joints {', '.join(names)} at one point"
    return ""


def parse_allowed_pairs(
    allowed_pairs: Iterable[Sequence[str]],
    body: Sequence[str],
    link_names: set[str],
    n_robot: int,
) -> set[frozenset[str]]:
    """The user's allowed pairs as name sets, checked against the body and link names.

    Args:
        allowed_pairs: pairs of link or obstacle names.
        body: body name of every geometry (robot geometries first, then the obstacles).
        link_names: every frame name of the robot.
        n_robot: number of robot geometries at the start of ``body``.

    Raises:
        InputError: not a pair of strings, or a name that is no link or obstacle.
    """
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
                    f"obstacles: {list(body[n_robot:])}"
                )
        allowed.add(frozenset(pair))
    return allowed


@dataclass
class PairSelection:
    """Candidate pairs (geometry indices) and the pairs left out, in the order found.

    Attributes:
        body: body name of every geometry; geometry_names: geometry object names.
        obstacle_pairs: ``(robot geometry, obstacle geometry)`` index pairs.
        self_pairs: ``(a, b)`` robot geometry index pairs, ``a < b``.
        skipped: the pairs left out, keyed by names and reason (first reason kept).
    """

    body: Sequence[str]
    geometry_names: Sequence[str]
    obstacle_pairs: list[tuple[int, int]] = field(default_factory=list)
    self_pairs: list[tuple[int, int]] = field(default_factory=list)
    skipped: dict[tuple[str, str, str], SkippedPair] = field(default_factory=dict)

    def skip(self, a: int, b: int, reason: str, per_geometry: bool = False) -> None:
        """Record geometries ``a``, ``b`` as skipped (per body pair, or per geometry pair)."""
        names = (self.body[a], self.body[b])
        geoms = (self.geometry_names[a], self.geometry_names[b])
        key = (*names, reason if not per_geometry else reason + "|".join(geoms))
        self.skipped.setdefault(key, SkippedPair(names, reason, geoms if per_geometry else None))


def select_pairs(
    body: Sequence[str],
    geometry_names: Sequence[str],
    joint_of: Sequence[int],
    n_robot: int,
    tree: JointTree,
    allowed: set[frozenset[str]],
    srdf_pairs: dict[frozenset[str], str],
    self_collision: bool,
) -> PairSelection:
    """The candidate pairs before the home-contact test.

    Args:
        body: body (link or obstacle) name of every geometry, robot geometries first.
        geometry_names: name of every geometry object.
        joint_of: parent joint of every geometry (0 for obstacles).
        n_robot: number of robot geometries.
        tree: the robot's joint tree.
        allowed: pairs the user allows (:func:`parse_allowed_pairs`).
        srdf_pairs: pairs an SRDF disables, with the SRDF's reason.
        self_collision: also select self pairs.
    """
    sel = PairSelection(body, geometry_names)
    for a in range(n_robot):
        for o in range(n_robot, len(body)):
            if frozenset((body[a], body[o])) in allowed:
                sel.skip(a, o, "allowed by the user")
                continue
            sel.obstacle_pairs.append((a, o))
    if not self_collision:
        return sel
    for a in range(n_robot):
        for b in range(a + 1, n_robot):
            ja, jb = joint_of[a], joint_of[b]
            if ja == jb:
                continue  # one rigid body: never a pair
            joint = joined_at(tree, ja, jb)
            if joint:
                sel.skip(a, b, f"adjacent links ({joint})")
                continue
            key = frozenset((body[a], body[b]))
            if key in allowed:
                sel.skip(a, b, "allowed by the user")
                continue
            if key in srdf_pairs:
                sel.skip(a, b, f"disabled in the SRDF ({srdf_pairs[key]})")
                continue
            sel.self_pairs.append((a, b))
    return sel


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

