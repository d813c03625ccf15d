"""Sampled trajectories: one grid in global time, or k points per piece of a batch.

Both are NamedTuples, so they unpack like plain tuples: ``t, q, qd, qdd, qddd = traj.sample(dt)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = ["Samples", "PieceSamples", "MAX_SAMPLES", "sample_times"]

#: Largest time grid :func:`sample_times` builds (points).
MAX_SAMPLES = 10_000_000


def sample_times(knots: ArrayLike, dt: float) -> NDArray[np.float64]:
    """A time grid ``(T,)`` (s) with step <= ``dt`` (s) that contains every knot.

    ``knots``: the knot times (any shape; every distinct value is a breakpoint). Each interval
    between consecutive breakpoints is cut into equal steps of at most ``dt``. Refuses
    (:class:`planner.errors.InputError`) a ``dt`` that is not a finite number > 0 and a grid of
    more than :data:`MAX_SAMPLES` points.
    """
    if not (
        isinstance(dt, (int, float, np.floating))
        and not isinstance(dt, bool)
        and math.isfinite(dt)
        and dt > 0
    ):
        raise InputError(f"dt must be a finite step > 0 s, got {dt!r}")
    bps = np.unique(np.asarray(knots, dtype=float).ravel())
    count = float(bps[-1] - bps[0]) / dt + bps.size
    if count > MAX_SAMPLES:
        raise InputError(
            f"dt = {dt!r} s gives about {count:.3g} samples over {bps[-1] - bps[0]:g} s; "
            f"expected at most {MAX_SAMPLES:,} (a larger step)"
        )
    pieces = []
    for a, b in zip(bps[:-1], bps[1:], strict=True):
        k = max(1, math.ceil((b - a) / dt - 1e-12))
        pieces.append(np.linspace(a, b, k + 1)[:-1])
    pieces.append(bps[-1:])
    return np.concatenate(pieces)


class Samples(NamedTuple):
    """A trajectory sampled on one time grid (what ``Trajectory.sample(dt)`` returns).

    Attributes
    ----------
    t: ``(T,)`` global times (s), increasing, every knot included.
    q, qd, qdd, qddd: ``(T, n)`` position (rad), velocity (rad/s), acceleration (rad/s^2) and
        jerk (rad/s^3) of the ``n`` joints.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    qddd: NDArray[np.float64]


class PieceSamples(NamedTuple):
    """A batch of ``m`` trajectories sampled at ``k`` points per piece.

    The ``k`` points are equally spaced in each piece's local time, both ends included (so a
    knot appears twice: as the last point of one piece and the first of the next; the jerk
    there is each piece's own one-sided value).

    Attributes
    ----------
    t: ``(m, P, k)`` global times (s).
    q, qd, qdd, qddd: ``(m, P, k, n)`` position (rad), velocity (rad/s), acceleration
        (rad/s^2) and jerk (rad/s^3) of the ``n`` joints.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    qddd: NDArray[np.float64]
