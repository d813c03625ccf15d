"""Typed results of the jerk-limited planner: the start states, one run per seed, the plan."""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.timing.jerk_limited.problem import _Arr
from planner.trajectory.jerk_limited import JerkLimitedTrajectory

__all__ = ["JerkLimitedPlan", "SeedRun", "StartPoint"]


@dataclass(frozen=True, eq=False)
class StartPoint:
    """One start state of the search: ``name``, ``x (dim,)``, ``total_s`` (NaN if infeasible)."""

    name: str
    x: _Arr
    total_s: float


@dataclass(frozen=True, eq=False)
class SeedRun:
    """One optimizer + polish run: RNG ``seed``, best ``total_s`` and the ``stage`` that found
    it, evaluations ``nfev`` (chains) and ``segments`` (ruckig calls), ``compute_s`` (wall)."""

    seed: int
    total_s: float
    optimizer_total_s: float
    stage: str
    nfev: int
    segments: int
    compute_s: float


@dataclass(frozen=True, eq=False)
class JerkLimitedPlan:
    """Result of :func:`plan_jerk_limited` (SI units).

    Attributes
    ----------
    trajectory: the best :class:`JerkLimitedTrajectory`. total_s: its duration (s).
    x: ``(dim,)`` its normalised decision vector. knot_velocities, knot_accelerations:
        ``(N-2, n)`` (rad/s, rad/s^2). segment_durations: ``(N-1,)`` s.
    stop_total_s: ruckig stopping at every waypoint (zero knot states), for comparison.
    starts: the start states tried and their totals. runs: one :class:`SeedRun` per RNG seed.
    stage: what found the best (``"start:<name>"``, ``"optimizer"`` or ``"polish"``).
    best_seed: the RNG seed of the best run. algorithm: optimizer name. nfev: chains evaluated
    (all stages). segments: synchronised ruckig segment calls; joint_calls: single-joint
    ruckig calls of the sweeps. compute_s, cpu_s: wall and CPU time (s).
    """

    trajectory: JerkLimitedTrajectory
    total_s: float
    x: _Arr
    knot_velocities: _Arr
    knot_accelerations: _Arr
    segment_durations: _Arr
    stop_total_s: float
    starts: tuple[StartPoint, ...]
    runs: tuple[SeedRun, ...]
    stage: str
    best_seed: int
    algorithm: str
    nfev: int
    segments: int
    joint_calls: int
    compute_s: float
    cpu_s: float
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        """Plain JSON-ready summary (no arrays of samples)."""
        return {
            "total_s": self.total_s,
            "stop_total_s": self.stop_total_s,
            "segment_durations_s": self.segment_durations.tolist(),
            "knot_velocities_rad_s": self.knot_velocities.tolist(),
            "knot_accelerations_rad_s2": self.knot_accelerations.tolist(),
            "stage": self.stage,
            "best_seed": self.best_seed,
            "algorithm": self.algorithm,
            "starts": [{"name": s.name, "total_s": s.total_s} for s in self.starts],
            "runs": [
                {
                    "seed": r.seed,
                    "total_s": r.total_s,
                    "optimizer_total_s": r.optimizer_total_s,
                    "stage": r.stage,
                    "nfev": r.nfev,
                    "segments": r.segments,
                    "compute_s": r.compute_s,
                }
                for r in self.runs
            ],
            "nfev": self.nfev,
            "segments": self.segments,
            "joint_calls": self.joint_calls,
            "compute_s": self.compute_s,
            "cpu_s": self.cpu_s,
            "notes": list(self.notes),
        }
