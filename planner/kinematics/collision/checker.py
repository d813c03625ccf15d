"""The collision checker: a robot's collision geometry and fixed obstacles in one Pinocchio
``GeometryModel``, batched capsule bounds and coal's exact distances (see
:mod:`planner.kinematics.collision` for the rules and the bounds)."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from planner.errors import CollisionError, InputError
from planner.kinematics.collision.capsules import _bounding_capsule, _centre_inside, _segdist_soa
from planner.kinematics.collision.certified import CertifiedClearanceMixin
from planner.kinematics.collision.hull import HullBoundsMixin
from planner.kinematics.collision.obstacles import Obstacle
from planner.kinematics.collision.pairs import (
    JointTree,
    PairSelection,
    _example_robot_srdf,
    parse_allowed_pairs,
    select_pairs,
    srdf_disabled_pairs,
)
from planner.kinematics.collision.results import MinDistances, SkippedPair
from planner.kinematics.collision.tree import joint_table, lever_arms

__all__ = ["CollisionChecker", "check_waypoints_clear"]

#: Pair lower bounds are evaluated in chunks of about this many (configuration, pair) entries.
_CHUNK_ENTRIES = 1 << 14


def _check_inputs(robot: Any, obstacles: Sequence[Obstacle], margin: float) -> str:
    """Check the robot has collision geometry, the margin and the obstacles; returns the
    robot's label for messages."""
    model = robot.model
    label = str(getattr(robot, "name", "") or model.name or "robot")
    if len(robot.collision_model.geometryObjects) == 0:
        raise InputError(
            f"robot {label!r} has no collision geometry (no <collision> elements in its URDF)"
        )
    if isinstance(margin, bool) or not (
        isinstance(margin, (int, float, np.floating)) and math.isfinite(margin) and margin >= 0
    ):
        raise InputError(f"margin = {margin!r}; expected a finite distance >= 0 m")
    for ob in obstacles:
        if not isinstance(ob, Obstacle):
            raise InputError(f"obstacles must be Obstacle objects, got {type(ob).__name__}")
    return label


def _add_obstacles(
    gm: Any, model: Any, obstacles: Sequence[Obstacle], link_names: set[str], label: str
) -> tuple[list[str], list[int]]:
    """Add the obstacles to the geometry model on the universe joint; returns the body name and
    the parent joint of every geometry (robot geometries first)."""
    body = [str(model.frames[g.parentFrame].name) for g in gm.geometryObjects]
    joint_of = [int(g.parentJoint) for g in gm.geometryObjects]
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
    return body, joint_of


def _srdf_pairs(robot: Any, srdf: str | os.PathLike[str] | None) -> dict[frozenset[str], str]:
    """The pairs an SRDF disables (``"auto"``: the example-robot-data arm's), with reasons."""
    if srdf == "auto":
        srdf = _example_robot_srdf(robot)
    out: dict[frozenset[str], str] = {}
    if srdf is not None:
        for l1, l2, why in srdf_disabled_pairs(srdf):
            out[frozenset((l1, l2))] = why
    return out


class CollisionChecker(HullBoundsMixin, CertifiedClearanceMixin):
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
        obstacles = tuple(obstacles)
        label = _check_inputs(robot, obstacles, margin)
        self.robot = robot
        self.model = model
        self.data = model.createData()
        self.nq = int(model.nq)
        self.margin = float(margin)
        self.obstacles = obstacles
        self.self_collision = bool(self_collision)
        lower = np.asarray(getattr(robot, "lower", model.lowerPositionLimit), dtype=float)
        upper = np.asarray(getattr(robot, "upper", model.upperPositionLimit), dtype=float)

        gm = robot.collision_model.copy()
        gm.removeAllCollisionPairs()
        n_robot = len(gm.geometryObjects)
        link_names = {str(f.name) for f in model.frames}
        body, joint_of = _add_obstacles(gm, model, obstacles, link_names, label)
        self._body = body
        self._joint_of = np.array(joint_of, dtype=int)
        allowed = parse_allowed_pairs(allowed_pairs, body, link_names, n_robot)
        self.home = self._home_configuration(home, lower, upper)
        sel = select_pairs(
            body,
            [str(g.name) for g in gm.geometryObjects],
            joint_of,
            n_robot,
            JointTree.of_model(model),
            allowed,
            _srdf_pairs(robot, srdf),
            self.self_collision,
        )
        self._drop_contacts_at_home(gm, sel)
        self._install_pairs(gm, sel, n_robot, label)
        # kinematic tree for the batched placements and the lever arms
        self._joints = joint_table(model)
        self._bounding_geometry()
        self.lever_arms = lever_arms(
            self._joints, self._joint_of, self._seg_local, self._rho, self._ga, self._gb,
            self.nq, lower, upper,
        )
        # meshes: a convex hull of each gives a cheap, tight lower bound (GJK, ~5 us instead
        # of ~50-150 us for the mesh's BVH), built when first needed
        mesh = np.array([isinstance(g.geometry, coal.BVHModelBase) for g in gm.geometryObjects])
        self._pair_mesh = mesh[self._ga] | mesh[self._gb]
        self._hull: tuple[Any, Any] | None = None
        #: coal calls made so far: ``{"exact": mesh or primitive distances, "hull": hulls}``
        self.calls = {"exact": 0, "hull": 0}

    # ---- set-up steps ---------------------------------------------------------------------
    def _home_configuration(
        self, home: ArrayLike | None, lower: NDArray[np.float64], upper: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The home configuration ``(nq,)``: ``home``, or zero clipped into the limits."""
        if home is None:
            return np.clip(np.zeros(self.nq), lower, upper)
        q_home = np.asarray(home, dtype=float)
        if q_home.shape != (self.nq,) or not np.all(np.isfinite(q_home)):
            raise InputError(
                f"home must be {self.nq} finite joint values, got shape {q_home.shape}"
            )
        return q_home

    def _drop_contacts_at_home(self, gm: Any, sel: PairSelection) -> None:
        """Skip the self pairs in contact at home: overlapping by design (housings that share a
        joint), per geometry pair."""
        if not sel.self_pairs:
            return
        probe = gm.copy()
        for a, b in sel.self_pairs:
            probe.addCollisionPair(pin.CollisionPair(a, b))
        pdata = pin.GeometryData(probe)
        pin.computeDistances(self.model, self.data, probe, pdata, self.home)
        at_home = [r.min_distance <= 0.0 for r in pdata.distanceResults]
        for k in np.flatnonzero(at_home):
            a, b = sel.self_pairs[k]
            sel.skip(a, b, "in contact at home", per_geometry=True)
        sel.self_pairs = [
            pr for pr, touch in zip(sel.self_pairs, at_home, strict=True) if not touch
        ]

    def _install_pairs(self, gm: Any, sel: PairSelection, n_robot: int, label: str) -> None:
        """Put the checked pairs into the geometry model; set :attr:`pairs`, :attr:`required`,
        :attr:`is_self`, :attr:`skipped`."""
        all_pairs = sel.obstacle_pairs + sel.self_pairs
        if not all_pairs:
            raise InputError(
                f"robot {label!r}: nothing to check (no obstacles and no self pair left; "
                f"skipped: {len(sel.skipped)})"
            )
        body = self._body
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
        self.skipped: tuple[SkippedPair, ...] = tuple(sel.skipped.values())

    def _bounding_geometry(self) -> None:
        """Bounding capsules of every geometry, their pair sums, and the exact distances of the
        pairs that never move."""
        gm = self.geometry_model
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
        self._const = np.full(len(self._ga), np.nan)
        if (~moving).any():
            pin.updateGeometryPlacements(self.model, self.data, gm, self.geometry_data, self.home)
            for k in np.flatnonzero(~moving):
                self._const[k] = pin.computeDistance(gm, self.geometry_data, int(k)).min_distance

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

