"""Reference methods to compare the 3-5-3 plans with (TOPP-RA)."""

from planner.baseline.toppra import (
    DEFAULT_GRIDS,
    DEFAULT_TORQUE_GRIDS,
    LIMIT_TOLERANCE,
    PPolyPath,
    Straightened353Path,
    ToppraResult,
    ToppraTorqueResult,
    retime_path,
    retime_path_torque,
    retime_ppoly,
    retime_ppoly_torque,
    retime_spline,
)

__all__ = [
    "DEFAULT_GRIDS",
    "DEFAULT_TORQUE_GRIDS",
    "LIMIT_TOLERANCE",
    "PPolyPath",
    "Straightened353Path",
    "ToppraResult",
    "ToppraTorqueResult",
    "retime_path",
    "retime_path_torque",
    "retime_ppoly",
    "retime_ppoly_torque",
    "retime_spline",
]
