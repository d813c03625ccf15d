"""Convex-hull bounds for pairs with a collision mesh (a mixin of the collision checker).

A mesh's convex hull contains it, so coal's distance between hulls (GJK, ~5 us instead of
~50-150 us for the mesh's BVH) minus :data:`HULL_SLACK_M` is a lower bound of the meshes'
distance; :meth:`CollisionChecker.min_distance` with a ``cutoff`` on a robot with meshes uses it
as a middle tier between the capsule bounds and the meshes' exact distances.
"""

from __future__ import annotations

from typing import Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from planner.kinematics.collision.results import MinDistances

__all__ = ["HULL_SLACK_M", "HullBoundsMixin"]

#: Amount (m) taken off a convex-hull distance so that it stays a lower bound of the mesh's
#: (GJK's tolerance on the hull, the mesh's own exact triangle distance).
HULL_SLACK_M = 1e-5


class HullBoundsMixin:
    """Hull-tier methods of :class:`planner.kinematics.collision.CollisionChecker` (they use its
    geometry model, pairs and exact distances)."""

    # set by CollisionChecker.__init__
    geometry_model: Any
    model: Any
    data: Any
    required: NDArray[np.float64]
    pairs: tuple[tuple[str, str], ...]
    _hull: tuple[Any, Any] | None
    _pair_mesh: NDArray[np.bool_]
    _moving: NDArray[np.bool_]
    _const: NDArray[np.float64]
    calls: dict[str, int]
    _exact_entries: Any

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
