"""planner: time-optimal, smooth 3-5-3 joint trajectories for industrial robots.

The data flow is visible in the package layout:

``kinematics`` (DH table -> URDF -> Pinocchio model, FK/IK) -> ``trajectory`` (3-5-3 polynomials,
exact limits, the timing problem) -> ``optimize`` (FHO, TFHO, PSO, GWO, WOA) -> ``baseline``
(TOPP-RA reference) -> ``case`` (the IRB 2600 pipeline, reports, figures) -> ``viz`` (Meshcat)
-> ``simulate`` (closed-loop computed-torque simulation).
"""

from __future__ import annotations

__version__ = "0.1.0"


def __getattr__(name: str):
    # Lazy import so that ``import planner`` stays cheap and optional parts load on demand.
    if name == "Robot":
        from planner.kinematics.robot import Robot

        return Robot
    if name == "IKResult":
        from planner.kinematics.robot import IKResult

        return IKResult
    raise AttributeError(f"module 'planner' has no attribute {name!r}")


__all__ = ["Robot", "IKResult", "__version__"]
