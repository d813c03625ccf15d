"""Certified clearance along a motion (a mixin of the collision checker).

Between samples ``t_a, t_b = t_a + h`` with pair distances ``d_a, d_b`` and ``s`` the pair's
speed bound (lever arms times joint speed bounds), the distance is at least ``(d_a + d_b - s h)
/ 2`` on the whole interval (docs/collisions.md). :meth:`clearance_of` picks the step from the
bound, :meth:`clearance_along` makes the needed samples exact and bisects the intervals whose
bound stays below the target.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError
from planner.kinematics.collision.results import ClearanceResult

__all__ = ["MAX_REFINE_ROUNDS", "MAX_SAMPLES", "CertifiedClearanceMixin"]

#: Largest number of samples a clearance check may use.
MAX_SAMPLES = 2_000_000
#: Bisection rounds of :meth:`CollisionChecker.clearance_of` at most.
MAX_REFINE_ROUNDS = 30


class CertifiedClearanceMixin:
    """Certified-clearance methods of :class:`planner.kinematics.collision.CollisionChecker`
    (they use its lever arms, capsule bounds and exact distances)."""

    # set by CollisionChecker.__init__
    nq: int
    margin: float
    required: NDArray[np.float64]
    pairs: tuple[tuple[str, str], ...]
    lever_arms: NDArray[np.float64]
    _moving: NDArray[np.bool_]
    _check_Q: Any
    _pair_lower_bounds: Any
    _exact_entries: Any
    closest_points: Any
    n_pairs: Any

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
        t, Qa, traj, Qd, speeds = self._motion_inputs(times, q, qd_max, tol)
        refine = refine and traj is not None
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

        return self._motion_result(t, Qa, D, E, B, S, h)

    def _motion_inputs(
        self, times: ArrayLike, q: ArrayLike, qd_max: Any, tol: float
    ) -> tuple[NDArray, NDArray, Any, NDArray | None, Callable[[NDArray, NDArray | None], NDArray]]:
        """Checked inputs of :meth:`clearance_along`: ``t (T,)``, ``Q (T, nq)``, the trajectory
        (or None when ``qd_max`` holds speed bounds), its ``qd`` at ``t`` (or None) and
        ``speeds(t, qd)``, the ``(I, P)`` pair speed bounds (m/s) per interval."""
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

        return t, Qa, traj, Qd, speeds

    def _motion_result(
        self, t: NDArray, Qa: NDArray, D: NDArray, E: NDArray, B: NDArray, S: NDArray,
        h: NDArray,
    ) -> ClearanceResult:
        """The :class:`ClearanceResult` of :meth:`clearance_along` from its final samples ``t``,
        ``Qa``, pair bounds ``D`` (exact where ``E``), interval bounds ``B``, speeds ``S`` and
        steps ``h``."""
        req = self.required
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
