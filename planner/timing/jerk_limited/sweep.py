"""Per-joint sweeps of the jerk-limited search: one joint's knot states searched with the others
fixed, on single-joint ruckig segment times."""

from __future__ import annotations

import math

import numpy as np

from planner.optimize.nelder_mead import boxed_nelder_mead as _nelder_mead
from planner.timing.jerk_limited.problem import (
    MARGIN,
    KnotStateProblem,
    _Arr,
)
from planner.trajectory.jerk_limited import SegmentChain, SegmentRefused

__all__: list[str] = []

class _JointSweep:
    """Per-joint moves: one joint's knot states searched with the others fixed.

    With the other joints fixed, segment ``k`` cannot end before ``M_k``, the largest of their
    own minimum times (ruckig's ``independent_min_durations``), so joint ``j`` alone sees
    ``g_j(s_j) = sum_k max(T_jk(s_j), M_k)``, computed with single-joint ruckig calls (~3x
    cheaper than a synchronised n-joint segment). A sweep samples ``g_j`` around the current
    states (seeded Gaussian steps of three sizes), runs Nelder-Mead from the best sample and
    keeps the move when the true synchronised chain total decreases (blocked intervals of the
    synchronisation are therefore accounted for). It moves a joint from one basin to another
    (e.g. the sign of a knot acceleration), which the joint-coupled Nelder-Mead rarely does.
    """

    def __init__(self, problem: KnotStateProblem, scale: _Arr) -> None:
        self.p = problem
        self.k = problem.n_waypoints - 2
        self.n = problem.n_joints
        self.r, self.wcap = problem._reparam()
        self.scale = scale
        self.calls = 0
        # one single-joint chain per joint (planner.trajectory.jerk_limited owns the ruckig calls)
        self._chains = [
            SegmentChain(
                problem.waypoints[:, j : j + 1],
                problem.vmax[j : j + 1],
                problem.amax[j : j + 1],
                problem.jmax[j : j + 1],
            )
            for j in range(self.n)
        ]

    def _index(self, j: int) -> _Arr:
        h = self.k * self.n
        ks = np.arange(self.k) * self.n + j
        return np.concatenate([ks, h + ks])

    def _times(self, j: int, yj: _Arr) -> list[float] | None:
        k = self.k
        wc, r = float(self.wcap[j]), float(self.r[j])
        vm, am = float(self.p.vmax[j]), float(self.p.amax[j])
        V, A = [0.0], [0.0]
        for i in range(k):
            w = min(max(float(yj[k + i]), -1.0), 1.0) * wc
            u = min(max(float(yj[i]), -1.0), 1.0) * max(1.0 - MARGIN - r * w * w, 0.0)
            V.append(u * vm)
            A.append(w * am)
        V.append(0.0)
        A.append(0.0)
        chain = self._chains[j]
        res = []
        for q in range(k + 1):
            self.calls += 1
            try:
                res.append(chain.segment(q, [V[q]], [A[q]], [V[q + 1]], [A[q + 1]]))
            except SegmentRefused:
                return None
        return res

    def _chain(self, y: _Arr) -> tuple[float, _Arr]:
        """True total and the ``(N-1, n)`` independent minimum times of the chain at ``y``."""
        p = self.p
        V, A = p.decode(p.to_admissible(y))
        Vl, Al = p.chain.states(V, A)
        total = 0.0
        T = np.zeros((p.n_waypoints - 1, self.n))
        for q in range(p.n_waypoints - 1):
            try:
                total += p.chain.segment(q, Vl[q], Al[q], Vl[q + 1], Al[q + 1])
            except SegmentRefused:
                return math.inf, T
            T[q] = p.chain.ruckig_trajectory.independent_min_durations
        if p.has_position:
            total = float(p.totals(p.to_admissible(y)[None])[0])
            total = total if math.isfinite(total) else math.inf
        return total, T

    def sweep(self, y: _Arr, rng: np.random.Generator, samples: int = 48, nm_fev: int = 120):
        """One pass over the joints from ``y``; returns ``(y, total_s)``."""
        k = self.k
        cur, T = self._chain(y)
        if not math.isfinite(cur):
            return y, cur
        for j in range(self.n):
            M = np.delete(T, j, axis=1).max(axis=1) if self.n > 1 else np.zeros(k + 1)
            Ml = M.tolist()
            idx = self._index(j)

            def g(yj, j=j, Ml=Ml):
                t = self._times(j, yj)
                if t is None:
                    return math.inf
                return sum(max(a, b) for a, b in zip(t, Ml, strict=True))

            y0 = y[idx].copy()
            g0 = g(y0)
            sj = np.concatenate([np.full(k, self.scale[j]), np.ones(k)])
            sizes = (0.1, 0.5, 2.0)
            best_c, best_v = y0, g0
            for m in range(samples):
                c = np.clip(y0 + rng.standard_normal(2 * k) * sj * sizes[m % 3], -1.0, 1.0)
                v = g(c)
                if v < best_v:
                    best_c, best_v = c, v
            zb, fb, _ = _nelder_mead(g, best_c, 0.05 * np.maximum(np.abs(best_c), sj), nm_fev)
            if fb >= g0 - 1e-12:
                continue
            yn = y.copy()
            yn[idx] = np.clip(zb, -1.0, 1.0)
            tn, Tn = self._chain(yn)
            if tn < cur:
                y, cur, T = yn, tn, Tn
        return y, cur
