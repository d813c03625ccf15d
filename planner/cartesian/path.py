"""The geometric tool path of a program: lines, arcs, orientation slerp and zone blends.

A *chain* is a run of line/arc moves joined by zones, from a rest to a rest. Its path is
parametrised by the tool's arc length ``s`` (m): position ``p(s)`` with ``|p'(s)| = 1`` and
orientation ``R(s)``.

* A line moves the tool on the segment start-target; an arc on the circle through start, via
  point and target (the via point fixes the circle and the direction). The orientation is the
  slerp from the start orientation to the target's, proportional to the arc length (a constant
  angular rate per move: ``R(u) = R0 Exp(u / L log(R0^T R1))``).
* A zone of radius ``z`` between moves i and i + 1 replaces the last ``z`` of move i and the
  first ``z`` of move i + 1 (arc lengths; for lines the distance from the corner, as RAPID's
  zone sphere) by a Bezier curve ``B(w)`` of degree 7 that matches position, tangent, curvature
  vector ``K = p''(s)`` and its rate ``dK/ds`` at both ends (G3): ``P1 = P0 + l T0 / 7``,
  ``P2 = 2 P1 - P0 + l^2 K0 / 42``, ``P3 = 3 P2 - 3 P1 + P0 + l^3 dK0 / 210`` (so the first three
  derivatives at ``w = 0`` are ``l T0``, ``l^2 K0``, ``l^3 dK0``) and the mirror image at the
  end (:data:`BLEND_DEGREE` = 5 gives the G2 quintic instead). The end speed ``l`` (0.8 to 2
  times the chord ``|P7 - P0|``) is the one whose curvature and curvature rate let the tool
  through the zone fastest under reference tool limits (:data:`BLEND_A_REF`,
  :data:`BLEND_J_REF`). So the path is curvature continuous with a continuous curvature rate;
  re-parametrised by arc length (a cubic spline of the inverse arc-length table) ``p(s)`` is
  C2 with a third derivative continuous up to that table's accuracy: the joint path's third
  derivative has no jump at the zone's ends, and the jerk stays bounded through the zone.
  The zone is shortened to half of the shorter of the two moves (as a robot controller
  does); a zone where the path reverses (tangents more than 175 deg apart) becomes a fine
  point.
* In a blend the orientation goes from move i's slerp (continued) to move i + 1's (continued
  backwards) with a C2 smoothstep weight ``w = 10 t^3 - 15 t^4 + 6 t^5`` in the relative
  rotation: ``R = R_i Exp(w log(R_i^T R_{i+1}))`` -- equal to each move's own orientation with
  the same first and second derivatives at the zone's ends.

Blend arc length is tabulated by Gauss-Legendre quadrature (256 panels x 5 points) and
inverted with a cubic spline; everything is vectorised over ``s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from planner.cartesian.moves import Move
from planner.errors import InputError

__all__ = [
    "MIN_MOVE_LENGTH_M",
    "REVERSAL_DEG",
    "Arc",
    "Blend",
    "CartesianChain",
    "Line",
    "Piece",
    "build_chains",
]

#: Shortest line or arc (m): shorter moves have no direction to follow (use a joint move).
MIN_MOVE_LENGTH_M = 1e-4
#: Tangents more than this apart at a corner make its zone a fine point (the path reverses).
REVERSAL_DEG = 175.0
#: End speed factors ``l / chord`` tried for each blend, and the reference tool acceleration
#: (m/s^2) and jerk (m/s^3) of its cost: the factor with the shortest time through the zone at
#: the speed these allow (curvature and its derivative along the curve) is kept.
BLEND_FACTORS = np.linspace(0.8, 2.0, 25)
BLEND_A_REF = 10.0
#: Degree of the blend curves: 5 (G2) or 7 (G3: also the curvature's rate matches).
BLEND_DEGREE = 7
BLEND_J_REF = 100.0
#: Gauss-Legendre table of the blends' arc length: panels and points per panel.
_GL_PANELS = 256
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)


def _rot_exp(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(m, 3, 3)`` of rotation vectors ``(m, 3)``."""
    return Rotation.from_rotvec(rotvec).as_matrix()


def _rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(m, 3)`` of rotation matrices ``(m, 3, 3)``."""
    return Rotation.from_matrix(R).as_rotvec()


class _Primitive:
    """A line or an arc of one move, by arc length ``u`` from its start (extrapolates)."""

    kind = ""
    length = 0.0

    def __init__(self, move: Move, R0: np.ndarray, R1: np.ndarray) -> None:
        self.move = move
        self.R0 = np.asarray(R0, dtype=float)
        self.R1 = np.asarray(R1, dtype=float)
        self.rotvec = _rot_log((self.R0.T @ self.R1)[None])[0]
        self.angle = float(np.linalg.norm(self.rotvec))
        if self.angle > math.radians(179.0):
            raise InputError(
                f"{move.label}: the tool turns {math.degrees(self.angle):.1f} deg; the slerp is "
                "ambiguous beyond 179 deg (split the move)"
            )

    def point(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def tangent(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def curvature(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def distance(self, P: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def curvature_rate(self, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def rotation(self, u: np.ndarray) -> np.ndarray:
        """Orientation ``(m, 3, 3)`` at arc lengths ``u (m,)`` (slerp, extrapolated outside)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        frac = u / self.length
        return np.einsum("ij,mjk->mik", self.R0, _rot_exp(frac[:, None] * self.rotvec[None]))

    @property
    def rate(self) -> float:
        """Angular rate of the orientation per metre of tool path (rad/m)."""
        return self.angle / self.length


class Line(_Primitive):
    """The straight line of a move from ``p0`` to ``p1`` (m)."""

    kind = "line"

    def __init__(self, move: Move, p0: np.ndarray, p1: np.ndarray, R0, R1) -> None:
        self.p0 = np.asarray(p0, dtype=float)
        self.p1 = np.asarray(p1, dtype=float)
        d = self.p1 - self.p0
        self.length = float(np.linalg.norm(d))
        if self.length < MIN_MOVE_LENGTH_M:
            raise InputError(
                f"{move.label}: the tool moves {self.length * 1e3:.3f} mm; a line needs at "
                f"least {MIN_MOVE_LENGTH_M * 1e3:g} mm (use a joint move to only turn the tool)"
            )
        self.t = d / self.length
        super().__init__(move, R0, R1)

    def point(self, u):
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return self.p0 + u[:, None] * self.t

    def tangent(self, u):
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return np.broadcast_to(self.t, (u.size, 3)).copy()

    def curvature(self, u):
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return np.zeros((u.size, 3))

    def curvature_rate(self, u):
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return np.zeros((u.size, 3))

    def distance(self, P):
        """Distance (m) of points ``(m, 3)`` from the segment."""
        P = np.atleast_2d(P)
        lam = np.clip((P - self.p0) @ self.t, 0.0, self.length)
        return np.linalg.norm(P - (self.p0 + lam[:, None] * self.t), axis=1)


class Arc(_Primitive):
    """The circular arc from ``p0`` through ``via`` to ``p1`` (m)."""

    kind = "arc"

    def __init__(self, move: Move, p0, via, p1, R0, R1) -> None:
        p0, via, p1 = (np.asarray(x, dtype=float) for x in (p0, via, p1))
        a, b = via - p0, p1 - p0
        n = np.cross(a, b)
        nn = float(np.linalg.norm(n))
        scale = max(float(np.linalg.norm(a)), float(np.linalg.norm(b)), 1e-12)
        if min(np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(p1 - via)) < 1e-4 or (
            nn < 1e-6 * scale**2
        ):
            raise InputError(
                f"{move.label}: start {np.round(p0 * 1e3, 2).tolist()} mm, via "
                f"{np.round(via * 1e3, 2).tolist()} mm and target {np.round(p1 * 1e3, 2).tolist()}"
                " mm do not define a circle (they coincide or lie on one line)"
            )
        n = n / nn
        # circumcentre of the triangle (p0, via, p1)
        aa, bb = a @ a, b @ b
        ab = a @ b
        den = 2.0 * (aa * bb - ab * ab)
        alpha = bb * (aa - ab) / den
        beta = aa * (bb - ab) / den
        c = p0 + alpha * a + beta * b
        self.center = c
        self.radius = float(np.linalg.norm(p0 - c))
        self.e1 = (p0 - c) / self.radius
        self.e2 = np.cross(n, self.e1)
        self.normal = n

        def ang(p: np.ndarray) -> float:
            return math.atan2((p - c) @ self.e2, (p - c) @ self.e1) % (2 * math.pi)

        if not ang(via) < ang(p1):  # turn the other way round: via lies between p0 and p1
            n = -n
            self.e2 = np.cross(n, self.e1)
        self.sweep = ang(p1)
        self.length = self.radius * self.sweep
        self.p0, self.via, self.p1 = p0, via, p1
        if self.length < MIN_MOVE_LENGTH_M:
            raise InputError(f"{move.label}: the arc is {self.length * 1e3:.3f} mm long")
        super().__init__(move, R0, R1)

    def _cs(self, u):
        th = np.atleast_1d(np.asarray(u, dtype=float)) / self.radius
        return np.cos(th)[:, None], np.sin(th)[:, None]

    def point(self, u):
        c, s = self._cs(u)
        return self.center + self.radius * (c * self.e1 + s * self.e2)

    def tangent(self, u):
        c, s = self._cs(u)
        return -s * self.e1 + c * self.e2

    def curvature(self, u):
        c, s = self._cs(u)
        return -(c * self.e1 + s * self.e2) / self.radius

    def curvature_rate(self, u):
        """``d/du`` of the curvature vector: ``-T / r^2``."""
        return -self.tangent(u) / self.radius**2

    def distance(self, P):
        """Distance (m) of points ``(m, 3)`` from the arc (the circle between its ends)."""
        P = np.atleast_2d(P)
        d = P - self.center
        z = d @ self.normal
        inplane = d - z[:, None] * self.normal
        th = np.arctan2(inplane @ self.e2, inplane @ self.e1) % (2 * math.pi)
        r = np.linalg.norm(inplane, axis=1)
        on = th <= self.sweep
        d_circle = np.sqrt((r - self.radius) ** 2 + z**2)
        d_ends = np.minimum(
            np.linalg.norm(P - self.p0, axis=1), np.linalg.norm(P - self.p1, axis=1)
        )
        return np.where(on, d_circle, d_ends)


def _smoothstep(t: np.ndarray) -> np.ndarray:
    """C2 weight 0 -> 1 on [0, 1] with zero first and second derivatives at both ends."""
    t = np.clip(t, 0.0, 1.0)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


class Blend:
    """The curvature-continuous blend in the zone between primitives ``a`` and ``b``.

    ``za``, ``zb``: arc lengths (m) cut from the end of ``a`` and the start of ``b``.
    """

    kind = "blend"

    def __init__(self, a: _Primitive, b: _Primitive, za: float, zb: float) -> None:
        self.a, self.b, self.za, self.zb = a, b, za, zb
        ua = np.array([a.length - za])
        ub = np.array([zb])
        P0, T0, K0 = a.point(ua)[0], a.tangent(ua)[0], a.curvature(ua)[0]
        P5, T5, K5 = b.point(ub)[0], b.tangent(ub)[0], b.curvature(ub)[0]
        chord = float(np.linalg.norm(P5 - P0))

        D0, D5 = a.curvature_rate(ua)[0], b.curvature_rate(ub)[0]

        def ctrl(lam: float) -> np.ndarray:
            if BLEND_DEGREE == 5:  # position, tangent, curvature at both ends (G2)
                return np.array(
                    [
                        P0,
                        P0 + lam * T0 / 5.0,
                        P0 + 2.0 * lam * T0 / 5.0 + lam**2 * K0 / 20.0,
                        P5 - 2.0 * lam * T5 / 5.0 + lam**2 * K5 / 20.0,
                        P5 - lam * T5 / 5.0,
                        P5,
                    ]
                )
            # degree 7: also the curvature vector's rate (G3), third derivative l^3 dK/ds
            Q1 = P0 + lam * T0 / 7.0
            Q2 = 2.0 * Q1 - P0 + lam**2 * K0 / 42.0
            Q3 = 3.0 * Q2 - 3.0 * Q1 + P0 + lam**3 * D0 / 210.0
            Q6 = P5 - lam * T5 / 7.0
            Q5 = 2.0 * Q6 - P5 + lam**2 * K5 / 42.0
            Q4 = 3.0 * Q5 - 3.0 * Q6 + P5 - lam**3 * D5 / 210.0
            return np.array([P0, Q1, Q2, Q3, Q4, Q5, Q6, P5])

        best = (math.inf, chord)
        for c in BLEND_FACTORS:  # the end speed l that lets the tool pass fastest
            self.ctrl = ctrl(c * chord)
            cost = self._zone_time()
            if cost < best[0]:
                best = (cost, c * chord)
        self.lam = best[1]
        self.ctrl = ctrl(self.lam)
        # arc length table
        edges = np.linspace(0.0, 1.0, _GL_PANELS + 1)
        h = np.diff(edges)
        mid = 0.5 * (edges[:-1] + edges[1:])
        w = mid[:, None] + 0.5 * h[:, None] * _GL_X[None, :]
        speed = np.linalg.norm(self._bezier(w.ravel(), 1), axis=1).reshape(w.shape)
        seg = 0.5 * h * (speed * _GL_W[None, :]).sum(axis=1)
        s_nodes = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(s_nodes[-1])
        self._w_of_s = CubicSpline(s_nodes, edges)

    def _zone_time(self) -> float:
        """Time to pass the blend at the speed that reference tool limits allow: acceleration
        ``kappa v^2 <= A_REF`` and jerk ``|dkappa/ds| v^3 <= J_REF`` (the blend's cost when
        choosing its end speed factor)."""
        w = np.linspace(0.0, 1.0, 241)
        d1, d2 = self._bezier(w, 1), self._bezier(w, 2)
        sp = np.linalg.norm(d1, axis=1)
        kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(sp, 1e-300) ** 3
        ds = 0.5 * (sp[1:] + sp[:-1]) * np.diff(w)
        dk = np.abs(np.diff(kappa)) / np.maximum(ds, 1e-300)
        v_acc = math.sqrt(BLEND_A_REF / max(float(kappa.max()), 1e-12))
        v_jerk = (BLEND_J_REF / max(float(dk.max()), 1e-12)) ** (1.0 / 3.0)
        return float(ds.sum()) / min(v_acc, v_jerk)

    def _bezier(self, w: np.ndarray, order: int = 0) -> np.ndarray:
        """Derivative ``order`` (0..2) of the Bezier curve at ``w (m,)``: ``(m, 3)``."""
        w = np.atleast_1d(np.asarray(w, dtype=float))
        P = self.ctrl
        for _ in range(order):
            P = (P.shape[0] - 1) * np.diff(P, axis=0)
        deg = P.shape[0] - 1
        from math import comb

        basis = np.stack(
            [comb(deg, i) * w**i * (1.0 - w) ** (deg - i) for i in range(deg + 1)], axis=1
        )
        return basis @ P

    def point(self, v: np.ndarray) -> np.ndarray:
        """Positions ``(m, 3)`` at arc lengths ``v (m,)`` from the blend's start."""
        w = np.clip(self._w_of_s(np.clip(v, 0.0, self.length)), 0.0, 1.0)
        return self._bezier(w)

    def rotation(self, v: np.ndarray) -> np.ndarray:
        """Orientations ``(m, 3, 3)`` at arc lengths ``v (m,)`` from the blend's start."""
        v = np.atleast_1d(np.asarray(v, dtype=float))
        Ra = self.a.rotation(self.a.length - self.za + v)
        Rb = self.b.rotation(self.zb - (self.length - v))
        rel = _rot_log(np.einsum("mji,mjk->mik", Ra, Rb))
        wt = _smoothstep(v / self.length)
        return np.einsum("mij,mjk->mik", Ra, _rot_exp(wt[:, None] * rel))

    def corner_distance(self, P: np.ndarray) -> np.ndarray:
        """Distance (m) of points from the programmed corner (the two primitives)."""
        return np.minimum(self.a.distance(P), self.b.distance(P))


@dataclass(frozen=True)
class Piece:
    """One piece of a chain: a primitive's kept part or a blend, on ``[s0, s1]`` (m)."""

    kind: str  # "line" | "arc" | "blend"
    moves: tuple[int, ...]  # the move index (one) or the two blended moves
    s0: float
    s1: float
    geometry: object = field(repr=False)
    u0: float = 0.0  # primitive's own arc length at s0 (primitives only)
    tcp_speed: float | None = None


class CartesianChain:
    """The tool path of consecutive line/arc moves joined by zones, rest to rest.

    Attributes:
        pieces: the :class:`Piece` list in path order.
        primitives: the moves' :class:`Line` / :class:`Arc` objects.
        length: total arc length (m).
        moves: the move indices of the chain.
        zones: per junction between consecutive moves, the zone actually used (m, 0 = none
            possible here since chains are split at fine points) and the note when shortened.
    """

    def __init__(self, primitives: list[_Primitive], zones: list[float]) -> None:
        self.primitives = primitives
        self.moves = tuple(p.move.index for p in primitives)
        self.notes: list[str] = []
        n = len(primitives)
        cut = [0.0] * n, [0.0] * n  # start cut, end cut per primitive
        used: list[float] = []
        blends: list[Blend | None] = []
        for i in range(n - 1):
            a, b = primitives[i], primitives[i + 1]
            z = zones[i]
            zmax = 0.5 * min(a.length, b.length)
            if z > zmax:
                self.notes.append(
                    f"zone of {a.move.label} shortened from {z * 1e3:.4g} mm to "
                    f"{zmax * 1e3:.4g} mm (half of the shorter move)"
                )
                z = zmax
            used.append(z)
            blend = Blend(a, b, z, z)
            blends.append(blend)
            cut[1][i] = z
            cut[0][i + 1] = z
        self.zones = used
        pieces: list[Piece] = []
        s = 0.0
        for i, prim in enumerate(primitives):
            u0, u1 = cut[0][i], prim.length - cut[1][i]
            pieces.append(
                Piece(
                    prim.kind, (prim.move.index,), s, s + (u1 - u0), prim, u0, prim.move.tcp_speed
                )  # fmt: skip
            )
            s += u1 - u0
            if i < n - 1:
                bl = blends[i]
                sp = [v for v in (prim.move.tcp_speed, primitives[i + 1].move.tcp_speed) if v]
                pieces.append(
                    Piece(
                        "blend",
                        (prim.move.index, primitives[i + 1].move.index),
                        s,
                        s + bl.length,
                        bl,
                        0.0,
                        min(sp) if sp else None,
                    )  # fmt: skip
                )
                s += bl.length
        self.pieces = pieces
        self.length = s
        self._edges = np.array([p.s0 for p in pieces] + [s])

    def piece_index(self, s: np.ndarray) -> np.ndarray:
        """Index of the piece holding each ``s (m,)``."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return np.clip(np.searchsorted(self._edges, s, side="right") - 1, 0, len(self.pieces) - 1)

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(m, 3)`` (m) and orientations ``(m, 3, 3)`` at arc lengths ``s (m,)``."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        idx = self.piece_index(s)
        P = np.empty((s.size, 3))
        R = np.empty((s.size, 3, 3))
        for k in np.unique(idx):
            m = idx == k
            pc = self.pieces[k]
            local = s[m] - pc.s0
            if pc.kind == "blend":
                P[m] = pc.geometry.point(local)
                R[m] = pc.geometry.rotation(local)
            else:
                P[m] = pc.geometry.point(pc.u0 + local)
                R[m] = pc.geometry.rotation(pc.u0 + local)
        return P, R

    def poses(self, s: np.ndarray) -> np.ndarray:
        """Tool poses ``(m, 4, 4)`` at ``s (m,)``."""
        P, R = self.evaluate(s)
        T = np.zeros((P.shape[0], 4, 4))
        T[:, :3, :3] = R
        T[:, :3, 3] = P
        T[:, 3, 3] = 1.0
        return T

    def move_at(self, s: np.ndarray) -> np.ndarray:
        """The move index (1-based; the first of the two in a blend) at each ``s``."""
        return np.array([self.pieces[k].moves[0] for k in self.piece_index(s)], dtype=int)

    def in_zone(self, s: np.ndarray) -> np.ndarray:
        """True where ``s`` lies inside a blend."""
        return np.array([self.pieces[k].kind == "blend" for k in self.piece_index(s)])

    def tcp_speed_limit(self, s: np.ndarray, default: float | None) -> np.ndarray:
        """The tool speed limit (m/s, ``inf`` when none) at each ``s``: the move's own, else
        ``default``; in a blend the smaller of the two moves'."""
        lims = np.array(
            [
                (p.tcp_speed if p.tcp_speed is not None else (default or math.inf))
                if default is None or p.tcp_speed is None
                else min(p.tcp_speed, default)
                for p in self.pieces
            ]
        )
        return lims[self.piece_index(s)]

    def deviation(self, P: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Distance (m) of tool positions ``P (m, 3)`` at path positions ``s`` from the
        programmed geometry: the move's line/arc outside zones, the corner (both moves) inside."""
        idx = self.piece_index(s)
        out = np.empty(len(idx))
        for k in np.unique(idx):
            m = idx == k
            g = self.pieces[k].geometry
            out[m] = g.corner_distance(P[m]) if isinstance(g, Blend) else g.distance(P[m])
        return out

    def sample_positions(self, step: float, angle_step: float) -> np.ndarray:
        """Path positions ``s`` with spacing <= ``step`` (m) of tool travel and <= ``angle_step``
        (rad) of tool rotation, every piece boundary included."""
        out = [np.array([0.0])]
        for p in self.pieces:
            L = p.s1 - p.s0
            if p.kind == "blend":
                rate = 1.5 * max(p.geometry.a.rate, p.geometry.b.rate)
            else:
                rate = p.geometry.rate
            n = max(4, math.ceil(L / step), math.ceil(rate * L / angle_step))
            out.append(np.linspace(p.s0, p.s1, n + 1)[1:])
        s = np.concatenate(out)
        s[-1] = self.length
        return s


def _tangent_angle(a: _Primitive, b: _Primitive) -> float:
    ta = a.tangent(np.array([a.length]))[0]
    tb = b.tangent(np.array([0.0]))[0]
    return math.degrees(math.acos(float(np.clip(ta @ tb, -1.0, 1.0))))


def build_chains(
    moves: list[Move], p_start: np.ndarray, R_start: np.ndarray
) -> tuple[list[CartesianChain], list[str]]:
    """The chains of consecutive line/arc ``moves`` starting at the tool pose
    (``p_start (3,)`` m, ``R_start (3, 3)``).

    A new chain starts after every fine point: a zone of 0, the last move, or a corner where
    the path reverses (tangents more than :data:`REVERSAL_DEG` apart; noted). Returns the chains
    and notes. Raises :class:`InputError` naming a bad move.
    """
    prims: list[_Primitive] = []
    p, R = np.asarray(p_start, dtype=float), np.asarray(R_start, dtype=float)
    for mv in moves:
        R1 = R if mv.to_rot is None else np.asarray(mv.to_rot, dtype=float)
        if mv.kind == "line":
            prims.append(Line(mv, p, mv.to_xyz, R, R1))
        elif mv.kind == "arc":
            prims.append(Arc(mv, p, mv.via_xyz, mv.to_xyz, R, R1))
        else:
            raise InputError(f"{mv.label}: a joint move is not part of a Cartesian chain")
        p, R = np.asarray(mv.to_xyz, dtype=float), R1
    notes: list[str] = []
    chains: list[CartesianChain] = []
    group: list[_Primitive] = [prims[0]]
    zones: list[float] = []
    for a, b in zip(prims[:-1], prims[1:], strict=True):
        z = a.move.zone
        if z > 0 and _tangent_angle(a, b) > REVERSAL_DEG:
            notes.append(
                f"{a.move.label}: the path reverses into move {b.move.index}; its zone is a "
                "fine point"
            )
            z = 0.0
        if z > 0:
            group.append(b)
            zones.append(z)
        else:
            chains.append(CartesianChain(group, zones))
            group, zones = [b], []
    chains.append(CartesianChain(group, zones))
    for ch in chains:
        notes.extend(ch.notes)
    return chains, notes
