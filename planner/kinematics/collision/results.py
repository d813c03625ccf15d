"""Typed results of the collision checker: skipped pairs, batched minimum distances, certified
clearance of a motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["ClearanceResult", "MinDistances", "SkippedPair"]


@dataclass(frozen=True)
class SkippedPair:
    """A pair of bodies (links or obstacles) that is never checked, and why.

    ``geometries`` names the geometry objects when the skip is per geometry pair (contact by
    design), ``None`` when every geometry pair of the two bodies is skipped.
    """

    bodies: tuple[str, str]
    reason: str
    geometries: tuple[str, str] | None = None


@dataclass(frozen=True, eq=False)
class MinDistances:
    """Per-configuration closest pair of a batch (see :meth:`CollisionChecker.min_distance`).

    Attributes:
        distance: ``(T,)`` smallest signed distance (m) over the checked pairs.
        pair: ``(T,)`` index (into :attr:`CollisionChecker.pairs`) of the pair at ``distance``.
        clearance: ``(T,)`` smallest ``distance - required`` (m) over the pairs (required =
            margin for robot-obstacle pairs, 0 for self pairs); equals ``distance`` when the
            margin is 0. Negative: a pair is too close (or in collision).
        clearance_pair: ``(T,)`` index of the pair at ``clearance``.
        exact: ``(T,)`` True where the values are coal's; False where the configuration was
            skipped by ``cutoff`` (then ``distance`` and ``clearance`` are lower bounds that
            are >= the cutoff, and the pair indices those of the bounds).
        pair_names: the ``(body_a, body_b)`` names of every pair, indexed by ``pair``.
    """

    distance: NDArray[np.float64]
    pair: NDArray[np.intp]
    clearance: NDArray[np.float64]
    clearance_pair: NDArray[np.intp]
    exact: NDArray[np.bool_]
    pair_names: tuple[tuple[str, str], ...]

    def names(self) -> list[tuple[str, str]]:
        """The closest pair's names per configuration, ``[(body_a, body_b), ...]`` (T,)."""
        return [self.pair_names[int(k)] for k in self.pair]


@dataclass(frozen=True, eq=False)
class ClearanceResult:
    """Clearance of a sampled motion, with a certified lower bound between the samples.

    Attributes:
        min_distance: smallest sampled signed distance (m) over the checked pairs.
        pair: ``(body_a, body_b)`` at ``min_distance``.
        time: sample time (s) of ``min_distance`` (the closest approach).
        points: ``(2, 3)`` closest points (m, base frame) of ``pair`` at ``time``.
        lower_bound: certified (m): at EVERY time of the motion (not only the samples) every
            checked pair is at least this far apart.
        lower_bound_pair: the pair that sets ``lower_bound``.
        lower_bound_interval: ``(t_a, t_b)`` (s) of the sample interval that sets it.
        margin: required distance of robot-obstacle pairs (m); self pairs require 0.
        min_clearance: smallest sampled ``distance - required`` (m); ``< 0`` is a witnessed
            violation.
        clearance_lower_bound: certified lower bound of ``distance - required`` (m) over the
            whole motion; ``>= 0`` proves the motion clear.
        clear: ``clearance_lower_bound >= 0``: certified free of collision, margin kept.
        violated: ``min_clearance < 0``: a sample collides or breaks the margin.
        n_samples: configurations checked (after refinement).
        max_step: largest sample spacing (s).
        speed_bound: largest bound used on how fast a pair distance changes (m/s).
    """

    min_distance: float
    pair: tuple[str, str]
    time: float
    points: NDArray[np.float64]
    lower_bound: float
    lower_bound_pair: tuple[str, str]
    lower_bound_interval: tuple[float, float]
    margin: float
    min_clearance: float
    clearance_lower_bound: float
    clear: bool
    violated: bool
    n_samples: int
    max_step: float
    speed_bound: float

    def summary(self) -> str:
        """One line for reports."""
        state = (
            "clear (certified)"
            if self.clear
            else ("VIOLATED" if self.violated else "not certified")
        )
        return (
            f"clearance {state}: closest {self.min_distance * 1e3:.1f} mm "
            f"({self.pair[0]} - {self.pair[1]}, t = {self.time:.3f} s), certified >= "
            f"{self.lower_bound * 1e3:.1f} mm, margin {self.margin * 1e3:.1f} mm, "
            f"{self.n_samples} samples"
        )
