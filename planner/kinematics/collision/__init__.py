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

Layout (one job per module; the names above are importable from this package):

* ``obstacles``: :class:`Obstacle` and :data:`SHAPES`;
* ``pairs``: which pairs are checked and why the others are skipped, on plain data (no coal
  object needed): :func:`select_pairs`, :func:`joined_at`, :func:`srdf_disabled_pairs`;
* ``capsules``: bounding capsules and the closed-form :func:`segment_distance`;
* ``tree``: the joint tree as numpy data and the lever arms;
* ``checker``: :class:`CollisionChecker` (set-up, capsule bounds, exact distances,
  ``min_distance``) and :func:`check_waypoints_clear`;
* ``hull``: the convex-hull tier for meshes; ``certified``: certified clearance along a motion
  (``clearance_along``, ``clearance_of``);
* ``results``: :class:`SkippedPair`, :class:`MinDistances`, :class:`ClearanceResult`.
"""

from __future__ import annotations

from planner.kinematics.collision.capsules import segment_distance
from planner.kinematics.collision.certified import MAX_REFINE_ROUNDS, MAX_SAMPLES
from planner.kinematics.collision.checker import CollisionChecker, check_waypoints_clear
from planner.kinematics.collision.hull import HULL_SLACK_M
from planner.kinematics.collision.obstacles import SHAPES, Obstacle
from planner.kinematics.collision.pairs import (
    MAX_SRDF_BYTES,
    JointTree,
    PairSelection,
    joined_at,
    parse_allowed_pairs,
    select_pairs,
    srdf_disabled_pairs,
)
from planner.kinematics.collision.results import ClearanceResult, MinDistances, SkippedPair

__all__ = [
    "HULL_SLACK_M",
    "MAX_REFINE_ROUNDS",
    "MAX_SAMPLES",
    "MAX_SRDF_BYTES",
    "SHAPES",
    "ClearanceResult",
    "CollisionChecker",
    "JointTree",
    "MinDistances",
    "Obstacle",
    "PairSelection",
    "SkippedPair",
    "check_waypoints_clear",
    "joined_at",
    "parse_allowed_pairs",
    "segment_distance",
    "select_pairs",
    "srdf_disabled_pairs",
]
