"""Sampled trajectories: one grid in global time, or k points per piece of a batch.

Both are NamedTuples, so they unpack like plain tuples: ``t, q, qd, qdd, qddd = traj.sample(dt)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = [
    "MAX_OUTPUT_SAMPLES",
    "MAX_SAMPLES",
    "MAX_STEP_SAMPLES",
    "PieceSamples",
    "Samples",
    "capped_step",
    "sample_times",
]

#: Largest time grid :func:`sample_times` builds (points).
MAX_SAMPLES = 10_000_000
#: Most samples of the fixed-step samplings a plan makes for its checks and figures (energy
#: and torques every 1 ms, TOPP-RA's samples every 2 ms, the figures' every 10 ms): a longer
#: motion is sampled at ``duration / (MAX_STEP_SAMPLES - 1)`` instead (:func:`capped_step`).
MAX_STEP_SAMPLES = 200_000
#: Most rows of a plan's trajectory.csv (and so its figures and animation): 500 s at 10 ms.
MAX_OUTPUT_SAMPLES = 50_000


def capped_step(duration: float, dt: float, max_samples: int = MAX_STEP_SAMPLES) -> float:
    """The step (s) that samples a ``duration`` (s) motion at ``dt`` (s) with at most
    ``max_samples`` points: ``max(dt, duration / (max_samples - 1))`` (the knots that
    :func:`sample_times` adds come on top). The one rule every capped sampling follows."""
    if not (math.isfinite(duration) and duration > 0):
        return dt
    return max(dt, duration / (max_samples - 1))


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
