"""The polish of the jerk-limited search: block Nelder-Mead in the admissible parametrisation
(every point brake-free), and the successive-halving race of polishes over candidates."""

from __future__ import annotations

import math

import numpy as np

from planner.optimize.nelder_mead import boxed_nelder_mead as _nelder_mead
from planner.timing.jerk_limited.problem import (
    MARGIN,
    KnotStateProblem,
    _Arr,
)
from planner.trajectory.jerk_limited import SegmentRefused

__all__: list[str] = []

class _Local:
    """The current chain in the admissible parametrisation ``y`` and its segment times.

    ``seg`` holds the time of every segment (position-range excess added as a penalty); a
    block of consecutive inner knots is re-evaluated on the segments it touches only.
    """

    def __init__(self, problem: KnotStateProblem, y: _Arr) -> None:
        self.p = problem
        self.k = problem.n_waypoints - 2
        self.n = problem.n_joints
        self.r, self.wcap = problem._reparam()
        self.y = np.clip(y, -1.0, 1.0).copy()
        x = problem.to_admissible(self.y)
        V, A = problem.decode(x)
        self.V, self.A = problem.chain.states(V, A)
        seg = self._segments(0, problem.n_waypoints - 1, self.V, self.A)
        self.seg = seg

    def _segments(self, s0: int, s1: int, V: list, A: list) -> list[float]:
        """Times of segments ``s0 .. s1 - 1`` for the full state lists ``V``, ``A``."""
        p = self.p
        chain = p.chain
        out = []
        for s in range(s0, s1):
            try:
                d = chain.segment(s, V[s], A[s], V[s + 1], A[s + 1])
            except SegmentRefused:
                return [math.inf] * (s1 - s0)
            if p.has_position:
                lo, hi = chain.segment_range(s, d, p.lower, p.upper)
                ex = np.maximum(p.lower - lo, 0.0) + np.maximum(hi - p.upper, 0.0)
                if np.any(ex > 0):
                    d = d + p.upper_bound + 1e3 * float((ex / p._span).sum())
            out.append(d)
        return out

    @property
    def total(self) -> float:
        return float(sum(self.seg))

    @property
    def x(self) -> _Arr:
        return self.p.to_admissible(self.y)

    def block(self, knots: range) -> tuple[_Arr, _Arr, object]:
        """Start ``yb``, per-coordinate scale index and the cost function of a block of
        consecutive inner knots (0-based); ``yb`` = the block's velocities then accelerations.
        """
        n, h = self.n, self.k * self.n
        i0, i1 = knots[0], knots[-1] + 1
        iu = np.arange(i0 * n, i1 * n)
        idx = np.concatenate([iu, h + iu])
        nb = iu.size
        vm = np.tile(self.p.vmax, i1 - i0)
        am = np.tile(self.p.amax, i1 - i0)
        r = np.tile(self.r, i1 - i0)
        wc = np.tile(self.wcap, i1 - i0)
        V, A = list(self.V), list(self.A)
        s0, s1 = i0, i1 + 1  # segments touching full knots i0 + 1 .. i1
        margin = 1.0 - MARGIN

        def cost(yb: _Arr) -> tuple[float, list, list, list]:
            w = yb[nb:] * wc
            u = yb[:nb] * np.maximum(margin - r * w * w, 0.0)
            vv = (u * vm).tolist()
            aa = (w * am).tolist()
            for b in range(i1 - i0):
                V[i0 + 1 + b] = vv[b * n : (b + 1) * n]
                A[i0 + 1 + b] = aa[b * n : (b + 1) * n]
            seg = self._segments(s0, s1, V, A)
            return float(sum(seg)), seg, V[i0 + 1 : i1 + 1], A[i0 + 1 : i1 + 1]

        return self.y[idx].copy(), idx, cost

    def accept(self, knots: range, idx: _Arr, yb: _Arr, seg: list, vb: list, ab: list) -> None:
        i0, i1 = knots[0], knots[-1] + 1
        self.y[idx] = yb
        self.V[i0 + 1 : i1 + 1] = vb
        self.A[i0 + 1 : i1 + 1] = ab
        self.seg[i0 : i1 + 1] = seg


def _polish(
    problem: KnotStateProblem, x: _Arr, scale: _Arr, budget: int, step: float = 0.2
) -> tuple[_Arr, float]:
    """Block Nelder-Mead on the segments touched by up to two consecutive inner knots at a
    time, in the admissible parametrisation (every point is brake-free), restarted with
    smaller simplices while the budget (ruckig segment calls) lasts. Returns the best
    admissible ``x`` and its total (s)."""
    k = problem.n_waypoints - 2
    if k == 0:
        return x, float(problem.totals(x[None])[0])
    loc = _Local(problem, problem.from_admissible(x))
    blocks = [range(0, k)] if k <= 2 else [range(i, i + 2) for i in range(k - 1)]
    calls0 = problem.chain.calls
    rel = step
    while rel > 1e-6:
        spent = problem.chain.calls - calls0
        if spent >= budget:
            break
        before = loc.total
        per_round = (budget - spent) if len(blocks) == 1 else max(1, (budget - spent) // 3)
        for bi, knots in enumerate(blocks):
            left = budget - (problem.chain.calls - calls0)
            if left <= 0:
                break
            nseg = len(knots) + 1
            yb, idx, cost = loc.block(knots)
            stp = rel * np.maximum(np.abs(yb), scale[idx])
            base = float(sum(loc.seg[knots[0] : knots[-1] + 2]))
            found: dict = {}

            def f(z, cost=cost, found=found):
                c, seg, vb, ab = cost(z)
                if c < found.get("c", math.inf):
                    found.update(c=c, z=z.copy(), seg=seg, vb=[list(v) for v in vb],
                                 ab=[list(a) for a in ab])
                return c

            fev = max(2 * yb.size + 2, per_round // (nseg * (len(blocks) - bi)) if
                      len(blocks) > 1 else left // nseg)
            _nelder_mead(f, yb, stp, fev)
            if found.get("c", math.inf) < base:
                loc.accept(knots, idx, found["z"], found["seg"], found["vb"], found["ab"])
        gain = before - loc.total
        rel *= 0.5 if gain < 1e-9 * max(before, 1.0) else 0.7
    return loc.x, loc.total


def _race(
    problem: KnotStateProblem,
    cands: list[tuple[float, _Arr, str]],
    scale: _Arr,
    budget: int,
    first: int,
) -> tuple[float, _Arr, str]:
    """Successive halving of polishes: every candidate ``(total_s, x, origin)`` is polished
    with ``first`` segment calls, the better half continues with twice as many, and so on;
    the last one gets what is left of ``budget``. Returns the best ``(total_s, x, stage)``.
    """
    live = [c for c in cands if math.isfinite(c[0])]
    if not live:
        return min(cands, key=lambda c: c[0])
    calls0 = problem.chain.calls
    each = max(int(first), 1)
    while True:
        spent = problem.chain.calls - calls0
        left = budget - spent
        if left <= 0:
            break
        final = len(live) == 1
        per = left if final else min(each, left // len(live))
        if per <= 0:
            break
        nxt = []
        for f, x, origin in live:
            px, _ = _polish(problem, x, scale, per)
            pf = float(problem.totals(px[None])[0])
            if math.isfinite(pf) and pf < f:
                tag = origin if origin.startswith("polish:") else f"polish:{origin}"
                nxt.append((pf, px, tag))
            else:
                nxt.append((f, x, origin))
        nxt.sort(key=lambda c: c[0])
        live = nxt[: max(1, (len(nxt) + 1) // 2)]
        if final:
            break
        each *= 2
    return live[0]
