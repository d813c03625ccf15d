"""Batches of candidate trajectories: what constraints and objectives read.

A timing problem turns its ``(m, dim)`` decision array into a batch of ``m`` candidate
trajectories of one family; constraints ask the batch for exact peaks (:meth:`PolyBatch.peaks`)
or for samples per piece (:meth:`PolyBatch.piece_samples`), both computed lazily and cached, so
that several constraints share one computation.

:class:`PolyBatch` is the batch of the polynomial family (3-5-...-5-3 for N >= 4, 4-4 for
N = 3, a quintic for N = 2): ``m`` duration vectors for the same ``(N, n)`` waypoints.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.trajectory.peaks import Peaks, peaks_353
from planner.trajectory.piecewise import (
    coefficients,
    compute_peaks,
    sample_pieces,
    scale_factors,
)
from planner.trajectory.samples import PieceSamples

__all__ = ["PolyBatch"]

_Arr = NDArray[np.float64]
_ALL = frozenset({"q", "qd", "qdd", "qddd"})


class PolyBatch:
    """``m`` candidates of the polynomial family through the same waypoints.

    Parameters
    ----------
    waypoints: ``(N, n)`` (rad), rows are points.
    durations: ``(m, N-1)`` segment durations (s), all > 0 and finite (not validated: the
        problems pass only valid rows and mark the others in ``valid``).
    valid: ``(m,)`` bool, rows the problem could build (others hold placeholder durations).
    """

    def __init__(
        self,
        waypoints: _Arr,
        durations: _Arr,
        valid: NDArray[np.bool_] | None = None,
        x353: _Arr | None = None,
    ) -> None:
        self.waypoints = waypoints
        self.durations = durations
        self.m = int(durations.shape[0])
        self.n = int(waypoints.shape[1])
        self.n_pieces = int(durations.shape[1])
        self._valid = valid
        self._peaks: Peaks | None = None
        self._which: frozenset[str] = frozenset()
        self._pos: Any = None
        self._samples: dict[int, PieceSamples] = {}
        self._piece: Peaks | None = None
        self._piece_which: frozenset[str] = frozenset()
        # ``x353``: ``waypoints.T`` as a C-contiguous ``(n, 4)`` array, handed on by
        # :meth:`scaled` and :meth:`rows` (same waypoints) instead of copied again
        if waypoints.shape[0] == 4:
            self._x = x353 if x353 is not None else waypoints.T.copy()
        else:
            self._x = None
        self._coef: _Arr | None = None

    @property
    def valid(self) -> NDArray[np.bool_]:
        """``(m,)`` bool, rows the problem could build."""
        if self._valid is None:
            self._valid = np.ones(self.m, dtype=bool)
        return self._valid

    @property
    def totals(self) -> _Arr:
        """``(m,)`` total time of every candidate (s)."""
        return self.durations.sum(axis=1)

    def peaks(self, which: frozenset[str], pos_bounds: Any = None) -> Peaks:
        """Exact peaks ``(m, n)`` of at least the quantities in ``which`` (cached).

        ``pos_bounds = (lower (n,), upper (n,))`` lets the position range use a cheap
        Bernstein-hull bound where it already proves the range check (exact elsewhere).
        """
        if self._peaks is not None and which <= self._which and (
            "q" not in which or pos_bounds is None or self._pos is not None
        ):
            return self._peaks
        want = frozenset(which) | self._which
        pos = pos_bounds if pos_bounds is not None else self._pos
        self._peaks = _poly_peaks(self.waypoints, self._x, self.durations, want, pos)
        self._which = want
        self._pos = pos
        return self._peaks

    def max_scale(
        self, limits: dict[str, _Arr], pos_bounds: Any = None
    ) -> NDArray[np.float64] | None:
        """``(m,)`` the smallest uniform slow-down meeting the derivative ``limits``
        (``{"qd" | "qdd" | "qddd": (n,)}``) in one pass for ``N >= 5``
        (:func:`planner.trajectory.piecewise.scale_factors`); with ``pos_bounds`` the position
        range is computed in the same pass and cached for :meth:`peaks`. None for ``N < 5``
        (the caller then reduces :meth:`peaks` itself)."""
        if self.n_pieces < 4:
            return None
        k, pk = scale_factors(self.waypoints, self.durations, limits, pos_bounds)
        if pk is not None and self._peaks is None:
            self._peaks, self._which, self._pos = pk, frozenset({"q"}), pos_bounds
        return k

    def piece_peaks(self, which: frozenset[str]) -> Peaks:
        """Exact peaks per piece, ``(m, n, P)`` arrays (cached; a later request for more
        quantities computes the union once)."""
        if self._piece is not None and which <= self._piece_which:
            return self._piece
        want = frozenset(which) | self._piece_which
        self._piece = _poly_peaks(
            self.waypoints, self._x, self.durations, want, None, per_piece=True
        )
        self._piece_which = want
        return self._piece

    def piece_samples(self, k: int) -> PieceSamples:
        """``k`` samples per piece, both ends included (cached per ``k``)."""
        if k not in self._samples:
            self._samples[k] = sample_pieces(self.waypoints, self.durations, k)
        return self._samples[k]

    def piece_points(
        self, rows: NDArray[np.intp], pieces: NDArray[np.intp], u: _Arr
    ) -> tuple[_Arr, _Arr, _Arr]:
        """Points of single pieces: candidate ``rows (r,)``, piece ``pieces (r,)`` at the
        fraction ``u (r,)`` in [0, 1] of the piece's local time. Returns ``(t (r,) s,
        q (r, n) rad, qd (r, n) rad/s)`` (the same values as :meth:`piece_samples` on its grid;
        what an adaptive sampler such as the clearance constraint refines with)."""
        if self._coef is None:
            self._coef = coefficients(self.waypoints.T, self.durations[:, None, :])  # (m,n,P,6)
        rows = np.asarray(rows, dtype=np.intp)
        pieces = np.asarray(pieces, dtype=np.intp)
        d = self.durations[rows, pieces]
        tau = (np.asarray(u, dtype=float) * d)[:, None]  # (r, 1)
        c = self._coef[rows, :, pieces]  # (r, n, 6)
        q = c[..., 5] * tau + c[..., 4]
        qd = 5.0 * c[..., 5] * tau + 4.0 * c[..., 4]
        for k in (3, 2, 1):
            q = q * tau + c[..., k]
            qd = qd * tau + k * c[..., k]
        q = q * tau + c[..., 0]
        starts = np.cumsum(self.durations, axis=1) - self.durations
        return starts[rows, pieces] + tau[:, 0], q, qd

    def scaled(self, k: _Arr) -> PolyBatch:
        """The batch with every candidate slowed down by its factor ``k`` ``(m,)``."""
        return PolyBatch(
            self.waypoints, self.durations * np.asarray(k)[:, None], self._valid, self._x
        )

    def rows(self, idx: NDArray[np.int_]) -> PolyBatch:
        """A sub-batch of the candidates ``idx``."""
        valid = None if self._valid is None else self._valid[idx]
        return PolyBatch(self.waypoints, self.durations[idx], valid, self._x)


def _poly_peaks(
    waypoints: _Arr,
    x353: _Arr | None,
    durations: _Arr,
    which: frozenset[str],
    pos: Any,
    per_piece: bool = False,
) -> Peaks:
    if x353 is not None:  # the tuned 3-5-3 kernel, without the validation layer
        return peaks_353(x353, durations[:, None, :], set(which), per_piece, pos)

    return compute_peaks(
        waypoints,
        durations,
        which=tuple(sorted(which)),
        per_piece=per_piece,
        validate=False,
        pos_bounds=pos,
    )
