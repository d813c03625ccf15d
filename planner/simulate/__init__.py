"""Closed-loop simulation of joint trajectories (computed torque on Pinocchio dynamics).

``simulate(robot, reference, ...) -> SimulationResult``; see :mod:`planner.simulate.simulate`
and docs/dynamics.md.
"""

from planner.simulate.reference import SampledTrajectory, as_reference, read_trajectory_samples
from planner.simulate.simulate import (
    DEFAULT_DAMPING,
    DEFAULT_NATURAL_FREQUENCY,
    METHODS,
    SimulationMetrics,
    SimulationResult,
    SimulationSettings,
    passive_motion,
    scaled_model,
    simulate,
    step_euler,
    step_rk4,
)

__all__ = [
    "DEFAULT_DAMPING",
    "DEFAULT_NATURAL_FREQUENCY",
    "METHODS",
    "SampledTrajectory",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSettings",
    "as_reference",
    "read_trajectory_samples",
    "passive_motion",
    "scaled_model",
    "simulate",
    "step_euler",
    "step_rk4",
]
