"""Kinematics: DH tables -> URDF -> Pinocchio model (FK, DLS IK), analytic IK for the IRB 2600.

* :mod:`planner.kinematics.dh` -- the DH table file format and a plain numpy FK.
* :mod:`planner.kinematics.urdfgen` -- URDF generation from a DH table (yourdfpy).
* :mod:`planner.kinematics.robot` -- :class:`Robot` (Pinocchio FK / IK) and :class:`IKResult`.
* :mod:`planner.kinematics.irb2600` -- the paper <-> ABB joint mapping of the IRB 2600.
* :mod:`planner.kinematics.opw` -- analytic (OPW) IK for the IRB 2600, all 8 solutions.
* :mod:`planner.kinematics.inertia` -- inertial data (:class:`Inertial`), validation, solids.
* :mod:`planner.kinematics.irb2600_estimate` -- the ESTIMATED IRB 2600 inertias and torque limits.
* :mod:`planner.kinematics.dynamics` -- torques and energy of sampled trajectories, the torque
  law of uniform time scaling.
"""

from __future__ import annotations

from planner.kinematics.dh import DHJoint, DHTable, load_dh, parse_dh
from planner.kinematics.robot import IKResult, Robot, robot_names

__all__ = ["DHJoint", "DHTable", "load_dh", "parse_dh", "Robot", "IKResult", "robot_names"]
