"""Smoothness objectives: the integrated squared jerk and the peak jerk ratio of a batch.

Both follow the :class:`planner.objectives.Objective` contract (``values(problem, batch) ->
(m,)``, vectorised over the ``m`` candidates of a batch) and are exact for both families:

* :class:`IntegratedSquaredJerk` -- ``sum_j w_j integral qddd_j(t)^2 dt`` (rad^2/s^5 with unit
  weights). The polynomial family (:class:`planner.trajectory.batch.PolyBatch`): the jerk of a
  piece of degree <= 5 is a polynomial of degree <= 2, its square of degree <= 4, and Boole's
  rule on 5 equally spaced points per piece (``batch.piece_samples(5)``) integrates degree <= 5
  exactly. The jerk-limited family (a batch of built trajectories with a ``phase_table()``):
  the jerk is constant per phase, the integral is ``sum jerk^2 length``. Any other batch:
  composite Boole on ``batch.piece_samples(33)`` (exact for polynomial pieces, approximate
  otherwise).
* :class:`PeakJerkRatio` -- ``max_j peak |qddd_j| / jerk_limit_j`` from the batch's exact peaks
  (dimensionless; <= 1 iff the jerk limits hold). Under a uniform slow-down by ``k`` it scales
  as ``1 / k^3``. In the jerk-limited family every time-optimal ruckig segment drives some
  joint at its full jerk, so the ratio is 1 for every candidate there.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError
from planner.objectives.base import Objective

__all__ = ["BOOLE_WEIGHTS", "IntegratedSquaredJerk", "PeakJerkRatio", "squared_jerk_integrals"]

_Arr = NDArray[np.float64]

#: Boole's rule on 5 equally spaced points over ``[0, D]``: ``integral = D/90 (7, 32, 12, 32, 7)
#: . f`` (exact for polynomials of degree <= 5).
BOOLE_WEIGHTS = np.array([7.0, 32.0, 12.0, 32.0, 7.0]) / 90.0
#: Samples per piece of the composite rule for batches that are neither family's.
GENERIC_SAMPLES = 33


def _boole_composite(k: int) -> _Arr:
    """Weights ``(k,)`` of composite Boole over ``[0, 1]`` with ``(k - 1) / 4`` panels."""
    panels = (k - 1) // 4
    w = np.zeros(k)
    for p in range(panels):
        w[4 * p : 4 * p + 5] += BOOLE_WEIGHTS / panels
    return w


def squared_jerk_integrals(batch: Any) -> _Arr:
    """``(m, n)`` ``integral qddd_j^2 dt`` per candidate and joint (rad^2/s^5), exact for both
    families (see the module docstring)."""
    trajs = getattr(batch, "trajectories", None)
    if trajs is not None and all(hasattr(t, "phase_table") for t in trajs):
        if not trajs:
            return np.zeros((0, int(getattr(batch, "n", 0))))
        out = []
        for tr in trajs:
            _, _, _, _, jerk, length = tr.phase_table()
            out.append((jerk * jerk * length).sum(axis=1))
        return np.array(out)
    from planner.trajectory.batch import PolyBatch

    k = 5 if isinstance(batch, PolyBatch) else GENERIC_SAMPLES
    s = batch.piece_samples(k)
    w = BOOLE_WEIGHTS if k == 5 else _boole_composite(k)
    D = np.asarray(batch.durations, dtype=float)  # (m, P)
    per_piece = np.einsum("k,mpkn->mpn", w, s.qddd * s.qddd)  # (m, P, n), over [0, 1]
    return (per_piece * D[:, :, None]).sum(axis=1)


class IntegratedSquaredJerk(Objective):
    """``sum_j w_j integral qddd_j(t)^2 dt`` of every candidate: ``(m,)`` (rad^2/s^5 for unit
    weights).

    ``weights``: ``None`` (1 for every joint) or ``(n,)`` non-negative weights, e.g. ``1 /
    jerk_limit^2`` to make the joints comparable (then the unit is s).
    """

    name: ClassVar[str] = "jerk"

    def __init__(self, weights: ArrayLike | None = None) -> None:
        if weights is None:
            self.weights = None
        else:
            w = np.asarray(weights, dtype=float)
            if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise InputError(
                    f"jerk weights must be a (n,) array of finite values >= 0, got {weights!r}"
                )
            self.weights = w

    def values(self, problem: Any, batch: Any) -> _Arr:
        """``(m,)`` integrated squared jerk of the batch's candidates."""
        per = squared_jerk_integrals(batch)
        if self.weights is None:
            return per.sum(axis=1)
        if self.weights.shape[0] != per.shape[1]:
            raise InputError(
                f"jerk weights have {self.weights.shape[0]} entries; the batch has "
                f"{per.shape[1]} joints"
            )
        return per @ self.weights


class PeakJerkRatio(Objective):
    """``max_j peak |qddd_j| / jerk_limit_j`` of every candidate: ``(m,)``, dimensionless.

    ``limit``: ``(n,)`` or scalar jerk limits (rad/s^3, ``inf`` = unlimited joint); ``None``:
    ``problem.limits.jerk`` (an :class:`InputError` when the problem has no jerk limit).
    """

    name: ClassVar[str] = "peak-jerk"

    def __init__(self, limit: ArrayLike | None = None) -> None:
        self.limit = None if limit is None else _positive(limit)

    def _limit(self, problem: Any, n: int) -> _Arr:
        lim = self.limit
        if lim is None:
            limits = getattr(problem, "limits", None)
            jerk = getattr(limits, "jerk", None)
            if jerk is None:
                raise InputError(
                    "the peak jerk ratio needs jerk limits; give [limits] jerk_* in the task "
                    "file (or PeakJerkRatio(limit=...))"
                )
            lim = _positive(jerk)
        if lim.shape == (1,):
            lim = np.full(n, float(lim[0]))
        if lim.shape != (n,):
            raise InputError(f"jerk limits have {lim.shape[0]} entries; the batch has {n} joints")
        if not np.any(np.isfinite(lim)):
            raise InputError("the peak jerk ratio needs a finite jerk limit on some joint")
        return lim

    def values(self, problem: Any, batch: Any) -> _Arr:
        """``(m,)`` peak jerk over limit, the worst joint."""
        pk = np.asarray(batch.peaks(frozenset({"qddd"})).qddd, dtype=float)  # (m, n)
        lim = self._limit(problem, pk.shape[1])
        r = np.where(np.isfinite(lim), pk / lim, 0.0)
        return r.max(axis=1)


def _positive(value: ArrayLike) -> _Arr:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1 or np.any(np.isnan(a)) or np.any(a <= 0):
        raise InputError(f"jerk limits must be > 0 rad/s^3 (inf: unlimited), got {value!r}")
    return a
