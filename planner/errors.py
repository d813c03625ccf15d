"""Exception hierarchy of the planner.

Every error the planner raises on purpose derives from :class:`PlannerError`. Messages name the
offending value and what was expected, so that the command line can print them as one line.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Root of all planner errors."""


class InputError(PlannerError, ValueError):
    """A value given by the user is invalid (wrong shape, NaN, out of range, wrong unit...)."""


class FileFormatError(InputError):
    """A file the planner reads (DH TOML, waypoint TOML, trajectory CSV, URDF) is malformed."""


class RobotNotFoundError(InputError):
    """A robot name that :meth:`planner.Robot.load` does not know."""


class DataFileNotFoundError(PlannerError, FileNotFoundError):
    """A data file of the planner itself (robots/ data: DH tables, URDFs, the paper case) is
    missing: a broken install or a wrong ``PLANNER_ROBOTS_DIR``."""


class IKError(PlannerError):
    """Inverse kinematics could not reach a target (carries the residual in its message)."""


class InfeasibleError(PlannerError):
    """No timing inside the search box satisfies the limits."""


class OptimizerError(InputError):
    """An optimizer was called with invalid settings (unknown algorithm, bad budget, bounds)."""


__all__ = [
    "PlannerError",
    "InputError",
    "FileFormatError",
    "RobotNotFoundError",
    "DataFileNotFoundError",
    "IKError",
    "InfeasibleError",
    "OptimizerError",
]
