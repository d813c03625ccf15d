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
    """No timing inside the search box satisfies the limits.

    Attributes (``None`` / empty when not known): ``min_violation`` the smallest summed relative
    violation found, ``least_violating`` the candidate that had it (a diagnostic, not a plan),
    ``binding`` the joint limits it violates most, e.g. ``["joint 3 velocity (1.21 x limit)"]``;
    ``segment`` the 0-based segment (between waypoints ``segment`` and ``segment + 1``) of the
    least violating candidate's closest approach when the clearance is what cannot be kept, and
    ``time_s`` its instant (s) -- structured data for callers (routing), never parsed from the
    message.
    """

    def __init__(
        self,
        message: str,
        min_violation: float | None = None,
        least_violating: object = None,
        binding: list[str] | None = None,
        segment: int | None = None,
        time_s: float | None = None,
    ) -> None:
        super().__init__(message)
        self.min_violation = min_violation
        self.least_violating = least_violating
        self.binding = list(binding or [])
        self.segment = segment
        self.time_s = time_s

    @classmethod
    def from_search(
        cls,
        what: str,
        min_violation: float,
        least_violating: object,
        binding: list[str],
        segment: int | None = None,
        time_s: float | None = None,
    ) -> InfeasibleError:
        """``"<what>; binding: ...; smallest relative violation ... at ..."``, one line."""
        import numpy as np

        where = np.round(np.asarray(least_violating, dtype=float), 4).tolist()
        bind = f"; binding: {', '.join(binding)}" if binding else ""
        return cls(
            f"{what}{bind}; smallest relative violation {min_violation:.4g} at {where}",
            min_violation,
            least_violating,
            binding,
            segment,
            time_s,
        )


class CollisionError(InputError):
    """A configuration given by the user (a waypoint) collides or breaks the clearance margin."""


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
    "CollisionError",
]
