"""Clearance limit: every robot geometry keeps ``margin`` (m) from every obstacle, and the
robot does not touch itself, at EVERY instant of the motion (certified, not only at samples).

A batch of candidates is sampled at ``k`` points per piece (``batch.piece_samples(k)``, both
families' batches offer it); :meth:`planner.kinematics.collision.CollisionChecker.min_distance`
gives, per sample, the smallest ``distance - required`` over the checked pairs (``required`` =
the margin for robot-obstacle pairs, 0 for self pairs), called *clearance* ``c`` below.

**Certified bound between samples.** On a sample interval ``[t_a, t_b]`` of length ``h`` a
joint's speed is at most ``V_j = min(Vpeak_j, (|qd_a| + |qd_b| + A_j h) / 2)`` (exact peak
speed and acceleration ``A_j`` of the piece, or of the trajectory), so every pair distance
changes at most at ``s = max_pairs sum_j V_j W[pair, j]`` (m/s; ``W`` the checker's lever
arms). Then every pair keeps at least ``min((c_a + c_b - s h) / 2, c_a, c_b)`` on the whole
interval (see docs/collisions.md): a lower bound of the true clearance at every instant.
``s h`` is invariant under a uniform time scaling (speeds ``1/k``, steps ``k``), so the bound,
like the path, does not change when the scaled objective slows a candidate down.

**Choosing k from the bound.** An interval whose bound is below 0 while both samples are clear
is split into ``ceil(s h / (2 tol))`` parts (2 to 8 per round; only the new points are
computed, with ``batch.piece_points``) until the bound certifies it, a sample witnesses a
violation, or the bound's looseness ``s h / 2`` is below ``tol`` (m). A batch without
``piece_points`` keeps the level-0 bound (valid, looser). Far from every obstacle nothing is
refined and coal is not even called (``min_distance``'s ``cutoff``). A candidate's clearance
is then

* the certified lower bound (>= 0: certified clear), when no sample violates; else
* the smallest sampled clearance (< 0: a witnessed violation, the closest approach found;
  intervals that may hide a point deeper by more than a quarter of it, or ``tol``, are
  refined too, so the violation is graded within that).

Relative violation: ``max(-clearance, 0) / margin`` (``/ 1 cm`` when the margin is 0). Not time
scalable: a uniform time scaling does not move the path.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from planner.constraints.base import Constraint
from planner.errors import InputError
from planner.trajectory.batch import PolyBatch

__all__ = ["ClearanceEvaluation", "ClearanceLimit", "MARGIN_REFERENCE_M"]

_Arr = NDArray[np.float64]

#: Length (m) the relative violation divides by when the margin is 0.
MARGIN_REFERENCE_M = 0.01
#: Finest resolution of the refinement: samples per piece, both ends included.
MAX_SAMPLES_PER_PIECE = 4097
#: Polynomial paths are evaluated with durations / total rounded to multiples of 1 / _QUANTUM.
_QUANTUM = float(2**40)
#: Most sub-intervals one interval is split into per refinement round.
SUBDIVISION = 8
#: Paths kept in a limit's cache (polynomial candidates).
_CACHE_SIZE = 1 << 14
#: Clearance (m) reported for a piece a restricted limit does not check.
_UNCHECKED_M = 1.0


@dataclass(frozen=True, eq=False)
class ClearanceEvaluation:
    """The clearance of every candidate of one batch (see the module docstring).

    Attributes:
        clearance: ``(m,)`` m: the certified lower bound of ``distance - required`` over the
            whole motion, or (where ``witnessed``) the smallest sampled value (< 0).
        witnessed: ``(m,)`` True where a sample breaks the margin (or collides).
        certified: ``(m,)`` True where ``clearance >= 0`` is proven for every instant.
        piece_clearance: ``(m, P)`` the same per piece (smooth slacks for a local polish;
            every piece of a candidate with a witnessed violation gets at most that violation).
        piece_bound: ``(m, P)`` the certified lower bound per piece alone (< 0: the piece may
            break the margin).
        piece_sample: ``(m, P)`` the smallest sampled clearance per piece (< 0: a witnessed
            violation on that piece).
        closest_time: ``(m,)`` s, time of the smallest sampled clearance (the closest approach).
        closest_sample: ``(m,)`` m, that smallest sampled clearance.
        closest_pair: ``(m,)`` the ``(body_a, body_b)`` names of the pair there.
        closest_required: ``(m,)`` m, that pair's required distance (margin or 0).
        samples: configurations checked per candidate on average (after refinement).
        samples_per_piece: finest ``k`` the refinement reached.
    """

    clearance: _Arr
    witnessed: NDArray[np.bool_]
    certified: NDArray[np.bool_]
    piece_clearance: _Arr
    closest_time: _Arr
    closest_sample: _Arr
    closest_pair: tuple[tuple[str, str], ...]
    closest_required: _Arr
    samples: float
    samples_per_piece: int
    piece_bound: _Arr | None = None
    piece_sample: _Arr | None = None


class ClearanceLimit(Constraint):
    """Certified clearance of a batch of candidates against a :class:`CollisionChecker`.

    Args:
        checker: a :class:`planner.kinematics.collision.CollisionChecker` (its obstacles, self
            pairs and margin).
        margin: distance (m) robot-obstacle pairs keep; ``None`` (default) takes the checker's.
            It must equal the checker's (build the checker with the margin you want).
        samples_per_piece: samples per piece before refinement (>= 2, default 9).
        tol: looseness (m) of the certified bound at which an interval is no longer split
            (default 5 mm); smaller is tighter and costlier.

    ``n`` is the robot's joint count (the constraint covers the whole arm; its ``excess`` and
    ``ratio`` repeat the one value in every joint's column).
    """

    kind: ClassVar[str] = "clearance"
    unit: ClassVar[str] = "m"
    time_scalable: ClassVar[bool] = False
    needs: ClassVar[frozenset[str]] = frozenset()

    def __init__(
        self,
        checker: Any,
        margin: float | None = None,
        samples_per_piece: int = 9,
        tol: float = 0.005,
    ) -> None:
        for attr in ("min_distance", "lever_arms", "required", "nq", "margin"):
            if not hasattr(checker, attr):
                raise InputError(
                    f"checker must be a CollisionChecker, got {type(checker).__name__}"
                )
        if margin is not None:
            if isinstance(margin, bool) or not (
                isinstance(margin, (int, float, np.floating)) and math.isfinite(margin)
            ):
                raise InputError(f"margin = {margin!r}; expected a finite distance >= 0 m")
            if abs(float(margin) - float(checker.margin)) > 1e-12:
                raise InputError(
                    f"margin = {margin!r} m differs from the checker's margin "
                    f"{checker.margin!r} m; build the CollisionChecker with margin={margin!r}"
                )
        if (
            isinstance(samples_per_piece, bool)
            or not isinstance(samples_per_piece, (int, np.integer))
            or not 2 <= samples_per_piece <= MAX_SAMPLES_PER_PIECE
        ):
            raise InputError(
                f"samples_per_piece = {samples_per_piece!r}; expected an integer in "
                f"[2, {MAX_SAMPLES_PER_PIECE}]"
            )
        if isinstance(tol, bool) or not (
            isinstance(tol, (int, float, np.floating)) and math.isfinite(tol) and tol > 0
        ):
            raise InputError(f"tol = {tol!r}; expected a finite distance > 0 m")
        self.checker = checker
        self.margin = float(checker.margin)
        self.samples_per_piece = int(samples_per_piece)
        self.tol = float(tol)
        self.reference = self.margin if self.margin > 0 else MARGIN_REFERENCE_M
        self._W = np.asarray(checker.lever_arms, dtype=float)  # (pairs, nq)
        self._last: tuple[Any, ClearanceEvaluation] | None = None
        #: pieces checked (``None``: all); see :meth:`restricted`
        self.pieces: frozenset[int] | None = None
        #: clearance (m) asked beyond the margin (see :meth:`restricted`)
        self.pad = 0.0
        #: per-path results of polynomial candidates (key: the normalised durations' bytes)
        self._cache: dict[bytes, tuple] = {}
        #: candidates evaluated / answered from the path cache
        self.stats = {"evaluated": 0, "cached": 0}

    def restricted(self, pieces: Any, pad: float = 0.0) -> ClearanceLimit:
        """The same limit checked on the pieces ``pieces`` only (lazy constraint generation:
        a search sees the pieces where a violation was found; every other piece counts as clear,
        so the result must be checked with the full limit). ``pad`` (m) asks that much more
        clearance (a search then ends strictly inside the margin, not on it)."""
        out = ClearanceLimit(self.checker, None, self.samples_per_piece, self.tol)
        out.pieces = frozenset(int(p) for p in pieces)
        out.pad = float(pad)
        return out

    @property
    def n(self) -> int:
        return int(self.checker.nq)

    # ---- the evaluation -------------------------------------------------------------------
    def _speed(self, V: _Arr) -> _Arr:
        """``(...)`` largest pair speed bound (m/s) for joint speed bounds ``V (..., n)``."""
        if self._W.shape[0] == 0:
            return np.zeros(V.shape[:-1])
        return (V @ self._W.T).max(axis=-1)

    def _peaks(self, batch: Any) -> tuple[_Arr, _Arr | None]:
        """Joint speed and acceleration bounds ``(m, P, n)`` per piece (global peaks when the
        batch has no per-piece ones)."""
        m, P, n = batch.m, batch.n_pieces, batch.n
        if hasattr(batch, "piece_peaks"):
            pk = batch.piece_peaks(frozenset({"qd", "qdd"}))
            V = np.swapaxes(np.asarray(pk.qd, dtype=float), 1, 2)
            A = None if pk.qdd is None else np.swapaxes(np.asarray(pk.qdd, dtype=float), 1, 2)
            return V, A
        pk = batch.peaks(frozenset({"qd", "qdd"}))
        V = np.broadcast_to(np.asarray(pk.qd, dtype=float)[:, None, :], (m, P, n))
        A = (
            None
            if pk.qdd is None
            else np.broadcast_to(np.asarray(pk.qdd, dtype=float)[:, None, :], (m, P, n))
        )
        return V, A

    def _check(self, Q: _Arr, cutoff: float) -> tuple[_Arr, NDArray[np.intp]]:
        """``(T,)`` sampled clearance and pair index of configurations ``Q (T, n)``."""
        if Q.shape[0] == 0:
            return np.zeros(0), np.zeros(0, dtype=np.intp)
        pad = self.pad
        md = self.checker.min_distance(Q, cutoff=cutoff + pad, exact_cutoff=pad)
        return np.asarray(md.clearance, dtype=float) - pad, np.asarray(md.clearance_pair)

    def evaluate(self, batch: Any) -> ClearanceEvaluation:
        """The clearance of every candidate of ``batch`` (cached for the last batch).

        A polynomial batch is evaluated on its PATH: the durations divided by their total and
        rounded to 2^-40 (about 1e-12), so that every uniform time scaling of a candidate gets
        exactly the same value (a scaled objective evaluates ``x`` and plans ``k x``; without
        it a candidate on the boundary could pass for one and fail for the other in the last
        bit); times are scaled back.
        """
        if self._last is not None and self._last[0] is batch:
            return self._last[1]
        if isinstance(batch, PolyBatch):
            D = np.asarray(batch.durations, dtype=float)
            total = D.sum(axis=1)
            Dn = np.maximum(np.round(D / total[:, None] * _QUANTUM) / _QUANTUM, 1.0 / _QUANTUM)
            ev = self._cached(batch, Dn)
            ev = dataclasses.replace(ev, closest_time=ev.closest_time * total)
        else:
            self.stats["evaluated"] += int(batch.m)
            ev = self._evaluate(batch)
        self._last = (batch, ev)
        return ev

    _FIELDS = ("clearance", "witnessed", "certified", "piece_clearance", "closest_time",
               "closest_sample", "closest_required", "piece_bound", "piece_sample")

    def _cached(self, batch: PolyBatch, Dn: _Arr) -> ClearanceEvaluation:
        """The evaluation of the normalised paths ``Dn (m, P)``, each path computed once (a
        uniform time scaling of a candidate is the same path: the scaled objective, the
        polish and the report ask for it again). Invalid rows are never cached."""
        valid = np.ones(Dn.shape[0], dtype=bool) if batch.valid is None else np.asarray(
            batch.valid, dtype=bool)  # fmt: skip
        keys = [Dn[i].tobytes() if valid[i] else None for i in range(Dn.shape[0])]
        todo = [i for i, k in enumerate(keys) if k is None or k not in self._cache]
        # duplicates inside the batch are evaluated once
        first: dict[bytes, int] = {}
        uniq = []
        for i in todo:
            k = keys[i]
            if k is not None and k in first:
                continue
            if k is not None:
                first[k] = i
            uniq.append(i)
        self.stats["evaluated"] += len(uniq)
        self.stats["cached"] += Dn.shape[0] - len(uniq)
        fresh: dict[int, tuple] = {}
        samples = 0.0
        spp = 2
        if uniq:
            idx = np.array(uniq)
            sub = PolyBatch(batch.waypoints, Dn[idx], None if batch.valid is None else valid[idx])
            ev = self._evaluate(sub)
            samples, spp = ev.samples, ev.samples_per_piece
            for r, i in enumerate(uniq):
                row = tuple(getattr(ev, f)[r] for f in self._FIELDS) + (ev.closest_pair[r],)
                fresh[i] = row
                if keys[i] is not None:
                    if len(self._cache) >= _CACHE_SIZE:
                        self._cache.pop(next(iter(self._cache)))
                    self._cache[keys[i]] = row
        rows = [
            fresh[i] if i in fresh else (fresh[first[keys[i]]] if keys[i] in first and
                                         first[keys[i]] in fresh else self._cache[keys[i]])
            for i in range(Dn.shape[0])
        ]  # fmt: skip
        cols = list(zip(*rows, strict=True))
        vals = {f: np.array(cols[k]) for k, f in enumerate(self._FIELDS)}
        return ClearanceEvaluation(
            **vals, closest_pair=tuple(cols[-1]), samples=samples, samples_per_piece=spp
        )

    def _evaluate(self, batch: Any) -> ClearanceEvaluation:
        m, P, n = int(batch.m), int(batch.n_pieces), int(batch.n)
        k0 = self.samples_per_piece
        S = batch.piece_samples(k0)
        D = np.asarray(batch.durations, dtype=float)  # (m, P)
        Vp, Ap = self._peaks(batch)
        finite = (
            np.isfinite(S.q).all(axis=(1, 2, 3))
            & np.isfinite(S.qd).all(axis=(1, 2, 3))
            & np.isfinite(Vp).all(axis=(1, 2))
            & np.isfinite(D).all(axis=1)
        )
        if Ap is not None:
            finite &= np.isfinite(Ap).all(axis=(1, 2))
        rows = np.flatnonzero(finite)
        # level-0 samples: a cutoff above the largest looseness keeps coal away from the far
        # configurations (their bound alone certifies the intervals around them)
        h0 = D / (k0 - 1)
        loose = self._speed(Vp) * h0 / 2.0  # (m, P)
        cutoff = float(loose[rows].max()) * 1.001 + 1e-9 if rows.size else 0.0
        c = np.full((m, P, k0), np.inf)
        pair = np.zeros((m, P, k0), dtype=np.intp)
        active = (
            np.arange(P)
            if self.pieces is None
            else np.array(sorted(p for p in self.pieces if 0 <= p < P), dtype=np.intp)
        )
        if rows.size and active.size:
            Pa = active.size
            cv, pv = self._check(S.q[rows][:, active].reshape(-1, n), cutoff)
            c[np.ix_(rows, active)] = cv.reshape(rows.size, Pa, k0)
            pair[np.ix_(rows, active)] = pv.reshape(rows.size, Pa, k0)
        t = np.array(S.t, dtype=float)
        qd = np.abs(np.asarray(S.qd, dtype=float))
        # intervals as flat lists: candidate, piece, local fraction of both ends
        ii, pp, jj = np.meshgrid(np.arange(m), np.arange(P), np.arange(k0 - 1), indexing="ij")
        ii, pp, jj = ii.ravel(), pp.ravel(), jj.ravel()
        ok = finite[ii]
        if self.pieces is not None:
            ok &= np.isin(pp, np.fromiter(self.pieces, dtype=np.intp, count=len(self.pieces)))
        ii, pp, jj = ii[ok], pp[ok], jj[ok]
        ua, ub = jj / (k0 - 1), (jj + 1) / (k0 - 1)
        ca, cb = c[ii, pp, jj], c[ii, pp, jj + 1]
        qa, qb = qd[ii, pp, jj], qd[ii, pp, jj + 1]
        # per-candidate sample minimum (the closest approach found)
        flat_c = c.reshape(m, -1)
        kmin = np.argmin(flat_c, axis=1)
        best_c = flat_c[np.arange(m), kmin]
        best_t = t.reshape(m, -1)[np.arange(m), kmin]
        best_p = pair.reshape(m, -1)[np.arange(m), kmin]
        n_checked = float(rows.size * active.size * k0)
        piece_sample = c.min(axis=2)
        finest = 1.0 / (k0 - 1)
        can_refine = hasattr(batch, "piece_points")  # else: the level-0 bound, looser
        settled: list[tuple[NDArray[np.intp], NDArray[np.intp], _Arr]] = []
        while ii.size:
            frac = ub - ua
            h = frac * D[ii, pp]
            Vi = Vp[ii, pp]
            if Ap is not None:
                Vi = np.minimum(Vi, (qa + qb + Ap[ii, pp] * h[:, None]) / 2.0)
            s = self._speed(Vi)
            lb = np.minimum(np.minimum((ca + cb - s * h) / 2.0, ca), cb)
            # refine where the bound is below 0 but no sample is: the intervals of candidates
            # with no witnessed violation, while the bound is looser than tol
            # and, for a candidate with a witnessed violation, where the interval may hide a
            # point deeper than the worst sample by more than a quarter of its depth (so that
            # the violation, and the closest approach named, are within 25 % or tol)
            bc = best_c[ii]
            deeper = (bc < 0.0) & (lb < bc - np.maximum(self.tol, 0.25 * np.abs(bc)))
            refine = (
                can_refine
                & (((lb < 0.0) & (np.minimum(ca, cb) >= 0.0) & (bc >= 0.0)) | deeper)
                & (s * h / 2.0 > self.tol)
                & (frac * (MAX_SAMPLES_PER_PIECE - 1) > 1.0 + 1e-9)
            )
            settled.append((ii[~refine], pp[~refine], lb[~refine]))
            if not refine.any():
                break
            ii, pp, ua, ub = ii[refine], pp[refine], ua[refine], ub[refine]
            ca, cb, qa, qb = ca[refine], cb[refine], qa[refine], qb[refine]
            # choose the subdivision from the bound: f parts bring s h / 2 to about tol
            f = np.clip(np.ceil(s[refine] * h[refine] / (2.0 * self.tol)), 2, SUBDIVISION)
            f = np.minimum(f, np.floor(frac[refine] * (MAX_SAMPLES_PER_PIECE - 1))).astype(np.intp)
            f = np.maximum(f, 2)
            G = f.size
            grp = np.repeat(np.arange(G), f - 1)
            j = np.arange(grp.size) - np.repeat(np.cumsum(f - 1) - (f - 1), f - 1) + 1
            um = ua[grp] + (ub - ua)[grp] * j / f[grp]
            tm, Qm, qm = batch.piece_points(ii[grp], pp[grp], um)
            cm, pm = self._check(np.asarray(Qm, dtype=float), cutoff)
            qm = np.abs(np.asarray(qm, dtype=float))
            n_checked += cm.size
            np.minimum.at(piece_sample, (ii[grp], pp[grp]), cm)
            finest = min(finest, float((frac[refine] / f).min()))
            if cm.size:
                # the smallest new sample of each candidate, if it beats the best so far
                ci = ii[grp]
                order = np.lexsort((cm, ci))
                first = order[np.unique(ci[order], return_index=True)[1]]
                win = first[cm[first] < best_c[ci[first]]]
                best_c[ci[win]] = cm[win]
                best_t[ci[win]] = np.asarray(tm, dtype=float)[win]
                best_p[ci[win]] = pm[win]
            # every refined interval becomes f sub-intervals [a, p1], [p1, p2], ..., [p_f-1, b]
            sub = np.repeat(np.arange(G), f)
            pos = np.arange(sub.size) - np.repeat(np.cumsum(f) - f, f)
            base = (np.cumsum(f - 1) - (f - 1))[sub]
            first_sub, last_sub = pos == 0, pos == f[sub] - 1
            li = np.where(first_sub, 0, base + pos - 1)
            ri = np.where(last_sub, 0, base + pos)
            pad_u = np.concatenate([um, [0.0]])
            pad_c = np.concatenate([cm, [0.0]])
            pad_q = np.concatenate([qm, np.zeros((1, n))])
            li = np.where(first_sub, pad_u.size - 1, li)
            ri = np.where(last_sub, pad_u.size - 1, ri)
            ua_n = np.where(first_sub, ua[sub], pad_u[li])
            ub_n = np.where(last_sub, ub[sub], pad_u[ri])
            ca_n = np.where(first_sub, ca[sub], pad_c[li])
            cb_n = np.where(last_sub, cb[sub], pad_c[ri])
            qa_n = np.where(first_sub[:, None], qa[sub], pad_q[li])
            qb_n = np.where(last_sub[:, None], qb[sub], pad_q[ri])
            ii, pp = ii[sub], pp[sub]
            ua, ub, ca, cb, qa, qb = ua_n, ub_n, ca_n, cb_n, qa_n, qb_n
        piece = np.full((m, P), np.inf)
        for ci, pi, lbi in settled:
            np.minimum.at(piece, (ci, pi), lbi)
        if self.pieces is not None:
            piece[:, np.setdiff1d(np.arange(P), active)] = _UNCHECKED_M
        piece[~finite] = -np.inf
        best_c[~finite] = -np.inf
        witnessed = best_c < 0.0
        bound = piece.min(axis=1) if P else np.full(m, np.inf)
        clearance = np.where(witnessed, best_c, bound)
        names = tuple(
            tuple(self.checker.pairs[int(p)]) if np.isfinite(best_c[i]) else ("", "")
            for i, p in enumerate(best_p)
        )
        required = np.asarray(self.checker.required, dtype=float)
        req = required[best_p] if required.size else np.zeros(m)
        return ClearanceEvaluation(
            clearance=clearance,
            witnessed=witnessed,
            certified=clearance >= 0.0,
            piece_clearance=np.where(witnessed[:, None], np.minimum(piece, best_c[:, None]),
                                     piece),
            closest_time=best_t,
            closest_sample=best_c,
            closest_pair=names,  # type: ignore[arg-type]
            closest_required=np.where(np.isfinite(best_c), req, 0.0),
            samples=n_checked / max(int(rows.size), 1),
            samples_per_piece=int(round(1.0 / finest)) + 1,
            piece_bound=piece,
            piece_sample=piece_sample,
        )

    # ---- the contract ---------------------------------------------------------------------
    def violation(self, batch: Any) -> _Arr:
        """``(m,)`` ``max(-clearance, 0) / margin`` (0 iff certified clear)."""
        c = self.evaluate(batch).clearance
        return np.maximum(-c, 0.0) / self.reference

    def excess(self, batch: Any) -> _Arr:
        """``(m, n)`` m by which the clearance falls short (the same in every column)."""
        c = self.evaluate(batch).clearance
        return np.repeat(np.maximum(-c, 0.0)[:, None], self.n, axis=1)

    def ratio(self, batch: Any) -> _Arr:
        """``(m, n)`` ``1 - clearance / margin`` (<= 1 iff clear; the same in every column)."""
        c = self.evaluate(batch).clearance
        return np.repeat((1.0 - c / self.reference)[:, None], self.n, axis=1)

    def slacks(self, batch: Any) -> _Arr:
        """``(m, P)`` certified clearance of every piece over the margin (>= 0 iff clear)."""
        return self.evaluate(batch).piece_clearance / self.reference

    def binding_labels(self, batch: Any, row: int, tol: float = 1e-6) -> list[tuple[float, str]]:
        """One entry naming the closest approach when candidate ``row`` is at or beyond the
        margin: ``(ratio, "clearance: link_6 - ball at 12.3 mm, margin 20 mm, t = 1.234 s")``."""
        ev = self.evaluate(batch)
        r = 1.0 - float(ev.clearance[row]) / self.reference
        if r < 1.0 - tol:
            return []
        return [(r, self.closest_text(ev, row))]

    def closest_text(self, ev: ClearanceEvaluation, row: int = 0) -> str:
        """One line naming the closest approach of candidate ``row``."""
        a, b = ev.closest_pair[row]
        d = float(ev.closest_sample[row])
        if not math.isfinite(d):
            return "clearance: the candidate could not be sampled"
        req = float(ev.closest_required[row])
        what = "certified >=" if not ev.witnessed[row] else "sampled"
        return (
            f"clearance: closest approach {a} - {b} at {(d + req) * 1e3:.1f} mm (t = "
            f"{ev.closest_time[row]:.3f} s, margin {req * 1e3:.1f} mm; {what} "
            f"{ev.clearance[row] * 1e3:+.1f} mm clearance)"
        )

    def describe(self) -> str:
        ch = self.checker
        n_obs = len(getattr(ch, "obstacles", ()))
        n_self = int(np.count_nonzero(getattr(ch, "is_self", np.zeros(0, dtype=bool))))
        return (
            f"clearance >= {self.margin * 1e3:.4g} mm from {n_obs} obstacle(s) "
            f"({ch.n_pairs - n_self} robot-obstacle, {n_self} self pairs), certified between "
            f"samples ({self.samples_per_piece} per piece, refined to {self.tol * 1e3:.3g} mm)"
        )
