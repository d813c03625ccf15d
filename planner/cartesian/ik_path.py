"""Inverse kinematics along a tool path, dense, on one consistent arm configuration.

* The IRB 2600 models (``"irb2600"``: ABB axes, ``"irb2600-paper"``: the paper's) are solved in
  closed form (OPW, :mod:`planner.kinematics.opw`), all 8 solutions of every sample at once; at
  each sample the solution nearest the previous one is kept (revolute joints shifted by 2 pi
  into their ranges toward it), so the arm stays on the branch it started on.
* Any other robot is solved by the Robot's damped-least-squares IK, warm-started at the
  previous sample (no restarts: a dense path never needs a jump).

A move is refused (:class:`planner.errors.IKError`, naming the move and where) when along it

* the target leaves the reach (no solution),
* a joint leaves its range on the branch being followed,
* the arm passes a singularity: the wrist (OPW: ``|q5| <`` :data:`WRIST_SINGULARITY_DEG`), or
  the scaled Jacobian's smallest singular value falls below :data:`SIGMA_MIN` (any robot), or
  the joints jump between neighbouring samples (a branch change).

Samples: every ``step`` metres of tool travel and every ``angle_step`` of tool rotation, with
every piece boundary (line, arc, blend) included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.cartesian.path import CartesianChain
from planner.errors import IKError, InputError
from planner.kinematics import opw

__all__ = [
    "ANGLE_STEP_RAD",
    "JUMP_RAD",
    "SIGMA_MIN",
    "STEP_M",
    "WRIST_SINGULARITY_DEG",
    "IKPath",
    "PathIK",
    "jacobian_sigma",
    "path_ik_for",
]

#: Sample spacing of the IK along the path: tool travel (m) and tool rotation (rad).
STEP_M = 0.002
ANGLE_STEP_RAD = math.radians(0.5)
#: OPW: a wrist closer than this to q5 = 0 (deg) is a singularity.
WRIST_SINGULARITY_DEG = 1.0
#: Smallest singular value of the Jacobian ``[J_v / L; J_w]`` (L = the robot's reach bound)
#: accepted along a path (dimensionless). The IRB 2600 has 0.005 to 0.007 at |q5| = 1 deg.
SIGMA_MIN = 3e-3
#: Largest joint change between neighbouring samples (rad): more is a branch change.
JUMP_RAD = 0.25


@dataclass(frozen=True)
class IKPath:
    """Joint values along one rest-to-rest segment of the program.

    Attributes:
        kind: ``"cartesian"`` (``s`` = tool arc length, m) or ``"joint"`` (``s`` = joint-space
            distance, rad).
        s: ``(m,)`` path positions of the samples, increasing, from 0.
        q: ``(m, nq)`` joint values (rad).
        moves: ``(m,)`` move index (1-based) of each sample.
        in_zone: ``(m,)`` True for samples inside a blend.
        chain: the tool path (Cartesian segments) or ``None``.
        sigma_min: smallest scaled-Jacobian singular value along the segment.
        min_wrist_deg: OPW only: smallest ``|q5|`` (deg), else ``None``.
    """

    kind: str
    s: np.ndarray
    q: np.ndarray
    moves: np.ndarray
    in_zone: np.ndarray
    chain: CartesianChain | None
    sigma_min: float
    min_wrist_deg: float | None

    @property
    def length(self) -> float:
        """``s`` of the last sample."""
        return float(self.s[-1])


def jacobian_sigma(robot, Q: np.ndarray) -> np.ndarray:
    """Smallest singular value of ``[J_v / L; J_w]`` (tool frame, world-aligned) per row of
    ``Q (m, nq)``; ``L`` = the robot's reach bound (m)."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(robot.tool_frame)
    L = robot._reach if math.isfinite(robot._reach) else 1.0
    J = np.empty((Q.shape[0], 6, robot.nq))
    for k, q in enumerate(Q):
        J[k] = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    J[:, :3] /= L
    return np.linalg.svd(J, compute_uv=False)[:, -1]


class PathIK:
    """IK solver of one robot for dense paths (base class: the Robot's DLS)."""

    name = "DLS"
    wrist_joint: int | None = None

    def __init__(self, robot) -> None:
        self.robot = robot

    def solve_one(self, T: np.ndarray, q_ref: np.ndarray | None, what: str) -> np.ndarray:
        """One pose (e.g. a start or a joint move's target), nearest ``q_ref``."""
        r = self.robot
        res = r.ik(T) if q_ref is None else r.ik_closest(T, q0=q_ref)
        if not res.success:
            raise IKError(f"{what}: no IK solution within the joint limits ({res.message})")
        return res.q

    def walk(self, T: np.ndarray, q_start: np.ndarray, where) -> np.ndarray:
        """Joint values ``(m, nq)`` for the poses ``T (m, 4, 4)``, starting at ``q_start``
        (``T[0]`` is its pose). ``where(k)`` describes sample k for messages."""
        r = self.robot
        Q = np.empty((T.shape[0], r.nq))
        Q[0] = q_start
        for k in range(1, T.shape[0]):
            res = r.ik(T[k], q0=Q[k - 1], restarts=0, max_iter=60, max_step=0.2)
            if not res.success:
                raise IKError(
                    f"{where(k)}: the tool leaves the reach of {r.name} or the joint limits "
                    f"(DLS IK from the previous sample: {res.message})"
                )
            Q[k] = res.q
        return Q


class OPWPathIK(PathIK):
    """Closed-form IK of the IRB 2600 (``"irb2600"`` ABB axes or ``"irb2600-paper"``)."""

    name = "OPW"
    wrist_joint = 4

    def __init__(self, robot, paper: bool) -> None:
        super().__init__(robot)
        self.paper = paper

    def all_solutions(self, T: np.ndarray) -> np.ndarray:
        """``(m, 8, 6)`` solutions in the robot's convention (NaN: branch does not exist)."""
        if self.paper:
            return opw.irb2600_ik_paper(T)
        return opw.irb2600_ik_abb(T)

    def _pick(self, S: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, bool]:
        lo, hi = self.robot.lower, self.robot.upper
        C = opw.shift_into_limits(S, lo, hi, ref=ref)
        ok = opw.in_limits(C, lo, hi)
        if not ok.any():
            d = np.linalg.norm(np.nan_to_num(C - ref, nan=1e9), axis=1)
            return C[int(np.argmin(d))], False
        d = np.where(ok, np.linalg.norm(np.nan_to_num(C - ref, nan=1e9), axis=1), np.inf)
        return C[int(np.argmin(d))], True

    def solve_one(self, T, q_ref, what):
        S = self.all_solutions(np.asarray(T, dtype=float)[None])[0]
        if np.isnan(S).all():
            raise IKError(f"{what}: the pose is out of the reach of {self.robot.name}")
        if q_ref is None:
            q_ref = 0.5 * (np.maximum(self.robot.lower, -math.pi)
                           + np.minimum(self.robot.upper, math.pi))  # fmt: skip
        q, ok = self._pick(S, np.asarray(q_ref, dtype=float))
        if not ok:
            raise IKError(f"{what}: no IK solution within the joint limits of {self.robot.name}")
        return q

    def walk(self, T, q_start, where):
        S = self.all_solutions(T)
        Q = np.empty((T.shape[0], 6))
        Q[0] = q_start
        lo, hi = self.robot.lower, self.robot.upper
        for k in range(1, T.shape[0]):
            if np.isnan(S[k]).all():
                raise IKError(
                    f"{where(k)}: the tool leaves the reach of {self.robot.name} (no IK solution)"
                )
            q, ok = self._pick(S[k], Q[k - 1])
            if not ok:
                bad = [j for j in range(6) if not lo[j] - 1e-9 <= q[j] <= hi[j] + 1e-9]
                j = bad[0] if bad else 0
                raise IKError(
                    f"{where(k)}: joint {j + 1} leaves its range ({math.degrees(q[j]):.1f} deg; "
                    f"range {math.degrees(lo[j]):.0f}..{math.degrees(hi[j]):.0f} deg) on the arm "
                    "configuration being followed"
                )
            Q[k] = q
        return Q


def path_ik_for(robot) -> PathIK:
    """OPW for the IRB 2600 models, the Robot's DLS IK for any other robot."""
    if robot.name == "irb2600":
        return OPWPathIK(robot, paper=False)
    if robot.name == "irb2600-paper":
        return OPWPathIK(robot, paper=True)
    return PathIK(robot)


def _check_path(robot, solver: PathIK, Q: np.ndarray, where) -> tuple[float, float | None]:
    """Refuse jumps and singularities along ``Q``; returns (min sigma, min |q5| deg)."""
    if Q.shape[0] > 1:
        jump = np.abs(np.diff(Q, axis=0))
        k, j = np.unravel_index(int(np.argmax(jump)), jump.shape)
        if jump[k, j] > JUMP_RAD:
            raise IKError(
                f"{where(k + 1)}: the arm crosses a singularity (joint {j + 1} jumps "
                f"{math.degrees(jump[k, j]):.1f} deg between neighbouring samples: the arm "
                "configuration changes)"
            )
    wrist = None
    if solver.wrist_joint is not None:
        a = np.degrees(np.abs(Q[:, solver.wrist_joint]))
        k = int(np.argmin(a))
        wrist = float(a[k])
        if wrist < WRIST_SINGULARITY_DEG:
            raise IKError(
                f"{where(k)}: the arm crosses the wrist singularity (joint 5 at "
                f"{Q[k, solver.wrist_joint] * 180 / math.pi:.2f} deg, within "
                f"{WRIST_SINGULARITY_DEG:g} deg of 0: joints 4 and 6 in line)"
            )
    sig = jacobian_sigma(robot, Q)
    k = int(np.argmin(sig))
    if sig[k] < SIGMA_MIN:
        raise IKError(
            f"{where(k)}: the arm crosses a singularity (smallest scaled Jacobian singular "
            f"value {sig[k]:.2g} < {SIGMA_MIN:g})"
        )
    return float(sig[k]), wrist


def chain_ik(robot, solver: PathIK, chain: CartesianChain, q_start: np.ndarray,
             step: float = STEP_M, angle_step: float = ANGLE_STEP_RAD) -> IKPath:  # fmt: skip
    """Dense IK along a Cartesian chain from ``q_start (nq,)`` (whose pose is the chain's start;
    checked to 1e-6 m)."""
    s = chain.sample_positions(step, angle_step)
    T = chain.poses(s)
    T0 = robot.fk(q_start)
    err = float(np.linalg.norm(T0[:3, 3] - T[0, :3, 3]))
    if err > 1e-6:
        raise InputError(
            f"move {chain.moves[0]}: the robot's tool is {err * 1e3:.3f} mm from the move's start"
        )
    moves = chain.move_at(s)
    P = T[:, :3, 3]

    def where(k: int) -> str:
        return (
            f"move {int(moves[k])} ({chain.pieces[chain.piece_index(s[k])[0]].kind}) at "
            f"{np.round(P[k] * 1e3, 1).tolist()} mm"
        )

    Q = solver.walk(T, q_start, where)
    sig, wrist = _check_path(robot, solver, Q, where)
    return IKPath("cartesian", s, Q, moves, chain.in_zone(s), chain, sig, wrist)


def joint_ik(robot, solver: PathIK, q0: np.ndarray, q1: np.ndarray, move: int,
             samples: int = 64) -> IKPath:  # fmt: skip
    """The straight joint-space path of a joint move (``s`` = joint distance, rad)."""
    d = float(np.linalg.norm(q1 - q0))
    if d < 1e-9:
        raise InputError(f"move {move} (joint): the target is the start configuration")
    lam = np.linspace(0.0, 1.0, samples)
    Q = q0 + lam[:, None] * (q1 - q0)
    return IKPath(
        "joint", lam * d, Q, np.full(samples, move), np.zeros(samples, dtype=bool), None,
        float(jacobian_sigma(robot, Q).min()), None,
    )  # fmt: skip


def tool_pose_of(robot, q: np.ndarray) -> np.ndarray:
    """The tool pose ``(4, 4)`` of ``q`` (through Pinocchio)."""
    return np.asarray(robot.fk(q))
