"""Reference methods to compare the 3-5-3 plans with (TOPP-RA)."""

from planner.baseline.toppra import (
    DEFAULT_GRIDS,
    LIMIT_TOLERANCE,
    PPolyPath,
    Straightened353Path,
    ToppraResult,
    retime_path,
    retime_ppoly,
    retime_spline,
)

__all__ = [
    "DEFAULT_GRIDS",
    "LIMIT_TOLERANCE",
    "PPolyPath",
    "Straightened353Path",
    "ToppraResult",
    "retime_path",
    "retime_ppoly",
    "retime_spline",
]
