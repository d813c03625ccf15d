"""The ABB IRB 2600 in two joint conventions: the paper's (Table 6) and ABB's (the datasheet).

The paper's Table 6 (modified DH, offsets 0) and ABB's table (``robots/irb2600/abb.dh.toml``)
describe the same arm with other joint zeros and signs. With ABB axis angles

    q_abb = (q1, q2 - pi/2, q3, q4 + pi, -q5, q6 - pi/2)

the tool poses satisfy ``FK_abb(q_abb) = FK_paper(q) * Rz(+pi/2)`` for every q (verified on
random configurations in ``tests/test_irb2600_mapping.py``). The paper's tool frame is therefore
the ABB/ROS-Industrial ``tool0`` frame turned by -90 deg about its z axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.errors import InputError

#: q_abb = SIGN * q_paper + OFFSET (rad)
SIGN = np.array([1.0, 1.0, 1.0, 1.0, -1.0, 1.0])
OFFSET = np.array([0.0, -math.pi / 2, 0.0, math.pi, 0.0, -math.pi / 2])

#: Real axis ranges of the IRB 2600 (ABB convention, rad): datasheet A1..A6.
ABB_LOWER = np.radians([-180.0, -95.0, -180.0, -400.0, -120.0, -400.0])
ABB_UPPER = np.radians([180.0, 155.0, 75.0, 400.0, 120.0, 400.0])
#: Maximum axis speeds (rad/s), datasheet.
ABB_VELOCITY = np.radians([175.0, 175.0, 175.0, 360.0, 360.0, 500.0])

#: ``T_abb_tool = T_paper_tool @ TOOL_PAPER_TO_ABB`` (a rotation of +90 deg about z).
TOOL_PAPER_TO_ABB = np.array(
    [[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def _as_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 6:
        raise InputError(f"IRB 2600 joint values need 6 entries in the last axis, got {q.shape}")
    return q


def paper_to_abb(q: np.ndarray) -> np.ndarray:
    """Paper-convention joint values (rad) -> ABB axis values (rad); shape ``(..., 6)``."""
    q = _as_q(q)
    return SIGN * q + OFFSET


def abb_to_paper(q_abb: np.ndarray) -> np.ndarray:
    """ABB axis values (rad) -> paper-convention joint values (rad); shape ``(..., 6)``."""
    q_abb = _as_q(q_abb)
    return SIGN * (q_abb - OFFSET)


def pose_paper_to_abb(T: np.ndarray) -> np.ndarray:
    """Paper tool pose(s) ``(..., 4, 4)`` -> the ABB ``tool0`` pose(s) of the same arm pose."""
    return np.asarray(T, dtype=float) @ TOOL_PAPER_TO_ABB


def pose_abb_to_paper(T: np.ndarray) -> np.ndarray:
    """ABB ``tool0`` pose(s) ``(..., 4, 4)`` -> paper tool pose(s)."""
    return np.asarray(T, dtype=float) @ TOOL_PAPER_TO_ABB.T


#: Paper-convention ranges (rad) derived from the real ranges through the mapping.
PAPER_LOWER = np.minimum(abb_to_paper(ABB_LOWER), abb_to_paper(ABB_UPPER))
PAPER_UPPER = np.maximum(abb_to_paper(ABB_LOWER), abb_to_paper(ABB_UPPER))


@dataclass(frozen=True)
class RangeReport:
    """Which paper-convention joint values lie outside the real axis ranges.

    Attributes:
        ok: ``(m,)`` True where every joint is within range.
        violations: one line per offending (row, joint): value in both conventions and range.
    """

    ok: np.ndarray
    violations: list[str]

    def __str__(self) -> str:
        return (
            "all within the IRB 2600 axis ranges"
            if not self.violations
            else "; ".join(self.violations)
        )


def within_abb_ranges(q_paper: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """True where paper-convention joint values map into the real axis ranges.

    Args:
        q_paper: ``(..., 6)`` joint values (rad), paper convention.
        tol: slack (rad).

    Returns:
        Boolean array of shape ``(...)``.
    """
    qa = paper_to_abb(q_paper)
    return np.all((qa >= ABB_LOWER - tol) & (qa <= ABB_UPPER + tol), axis=-1)


def abb_range_report(q_paper: np.ndarray, tol: float = 1e-9) -> RangeReport:
    """Like :func:`within_abb_ranges`, with a readable list of the offending joints.

    ``q_paper`` may be ``(6,)`` or ``(m, 6)``; rows are numbered from 1.
    """
    q = np.atleast_2d(_as_q(q_paper))
    qa = paper_to_abb(q)
    bad = (qa < ABB_LOWER - tol) | (qa > ABB_UPPER + tol)
    lines = []
    for r, j in zip(*np.nonzero(bad), strict=True):
        lines.append(
            f"row {r + 1} joint {j + 1}: paper {math.degrees(q[r, j]):.3f} deg = ABB A{j + 1} "
            f"{math.degrees(qa[r, j]):.3f} deg outside [{math.degrees(ABB_LOWER[j]):.0f}, "
            f"{math.degrees(ABB_UPPER[j]):.0f}] deg"
        )
    return RangeReport(ok=~bad.any(axis=-1), violations=lines)


__all__ = [
    "paper_to_abb",
    "abb_to_paper",
    "pose_paper_to_abb",
    "pose_abb_to_paper",
    "within_abb_ranges",
    "abb_range_report",
    "RangeReport",
    "ABB_LOWER",
    "ABB_UPPER",
    "ABB_VELOCITY",
    "PAPER_LOWER",
    "PAPER_UPPER",
    "TOOL_PAPER_TO_ABB",
]
