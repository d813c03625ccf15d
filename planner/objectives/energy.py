"""Energy objectives: the mechanical energy and the thermal proxy of every candidate.

For a batch of candidates (either family: ``batch.piece_samples(k)``), joint torques by RNEA
(:func:`planner.kinematics.dynamics.joint_torques`, no friction) at ``k`` samples per piece,
integrated per piece by the trapezoid rule (error ``O(h^2)`` in the sample step ``h``):

* :class:`MechanicalEnergy` -- ``sum_j integral |tau_j qd_j| dt`` (J): the work the drives do,
  braking counted as spent (no regeneration);
* :class:`ThermalProxy` -- ``sum_j integral tau_j^2 dt`` (N^2 m^2 s): proportional to the
  copper losses ``R I^2`` of motors with equal torque constants and winding resistances.

Feasibility: the values are finite, and with ``penalty_base`` (default :data:`PENALTY_BASE`)
a candidate that violates the problem's constraints or box gets ``penalty_base + value +
penalty_scale * min(violation, 1e6)``, so that it is worse than any feasible one (as long as
feasible values stay below ``penalty_base``); ``penalty_base=None`` returns the plain energy
(for a caller that handles the constraints itself, e.g. a constrained Pareto search).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from planner.errors import InputError
from planner.objectives.base import Objective

__all__ = ["DEFAULT_SAMPLES", "PENALTY_BASE", "MechanicalEnergy", "ThermalProxy"]

#: Samples per piece of the energy integrals (ends included).
DEFAULT_SAMPLES = 32
#: Value added to infeasible candidates (J, or N^2 m^2 s).
PENALTY_BASE = 1e9


class _EnergyObjective(Objective):
    """Shared machinery: torques at the piece samples, trapezoid integral per piece."""

    def __init__(
        self,
        robot: Any,
        samples_per_piece: int = DEFAULT_SAMPLES,
        penalty_base: float | None = PENALTY_BASE,
        penalty_scale: float = 1e6,
    ) -> None:
        if not hasattr(robot, "require_inertias"):
            raise InputError(f"robot must be a planner Robot, got {type(robot).__name__}")
        robot.require_inertias(f"the {self.name} objective")
        k = samples_per_piece
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2:
            raise InputError(f"samples_per_piece must be an integer >= 2, got {k!r}")
        for label, v in (("penalty_base", penalty_base), ("penalty_scale", penalty_scale)):
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"{label} must be a finite number >= 0, got {v!r}")
        self.robot = robot
        self.samples_per_piece = int(k)
        self.penalty_base = None if penalty_base is None else float(penalty_base)
        self.penalty_scale = float(penalty_scale)

    def _integrand(self, tau: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray:
        raise NotImplementedError

    def energy(self, batch: Any) -> NDArray[np.float64]:
        """``(m,)`` the integral of every candidate (no penalty)."""
        from planner.kinematics.dynamics import joint_torques

        ps = batch.piece_samples(self.samples_per_piece)
        tau = joint_torques(self.robot, ps.q, ps.qd, ps.qdd)  # (m, P, k, n)
        f = self._integrand(tau, ps.qd).sum(axis=-1)  # (m, P, k)
        dt = np.diff(ps.t, axis=-1)  # (m, P, k-1)
        return (0.5 * (f[..., 1:] + f[..., :-1]) * dt).sum(axis=(1, 2))

    def values(self, problem: Any, batch: Any) -> NDArray[np.float64]:
        """``(m,)`` energies, penalised where the candidate is infeasible (module docstring)."""
        e = self.energy(batch)
        if self.penalty_base is None:
            return e
        v = np.asarray(problem.constraints.violation(batch), dtype=float)
        if hasattr(problem, "box_violation"):
            v = v + problem.box_violation(batch.durations)
        pen = self.penalty_base + e + self.penalty_scale * np.minimum(v, 1e6)
        out = np.where(v > 0.0, pen, e)
        return np.where(np.isfinite(out), out, 1e12 + self.penalty_base)


class MechanicalEnergy(_EnergyObjective):
    """``sum_j integral |tau_j qd_j| dt`` (J) of every candidate.

    ``MechanicalEnergy(robot, samples_per_piece=32, penalty_base=1e9, penalty_scale=1e6)``;
    ``robot`` with inertias (a payload: load it on the robot).
    """

    name: ClassVar[str] = "mechanical_energy"

    def _integrand(self, tau: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray:
        return np.abs(tau * qd)


class ThermalProxy(_EnergyObjective):
    """``sum_j integral tau_j^2 dt`` (N^2 m^2 s) of every candidate.

    ``ThermalProxy(robot, samples_per_piece=32, penalty_base=1e9, penalty_scale=1e6)``.
    """

    name: ClassVar[str] = "thermal_proxy"

    def _integrand(self, tau: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray:
        return tau * tau
