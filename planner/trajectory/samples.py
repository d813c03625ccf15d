"""Sampled trajectories: one grid in global time, or k points per piece of a batch.

Both are NamedTuples, so they unpack like plain tuples: ``t, q, qd, qdd, qddd = traj.sample(dt)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["Samples", "PieceSamples"]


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
