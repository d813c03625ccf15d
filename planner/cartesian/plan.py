"""Plan a ``[[moves]]`` program: geometry, dense IK, TOPP-RA bound and jerk-limited timing.

``plan_moves(task, robot)`` walks the program: consecutive line/arc moves joined by zones form
one *chain* (:mod:`planner.cartesian.path`), a joint move is a straight joint-space segment; a
fine point (zone 0, a joint move, the end) ends a segment, where the robot stops. Each segment
is solved by dense IK (:mod:`planner.cartesian.ik_path`) and timed
(:mod:`planner.cartesian.timing`); the plan is the segments one after the other.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planner.cartesian.ik_path import IKPath, chain_ik, joint_ik, path_ik_for
from planner.cartesian.moves import Move, MoveTask
from planner.cartesian.path import build_chains
from planner.cartesian.timing import PathLimits, SegmentPlan, time_segment
from planner.errors import InputError

__all__ = ["MovesPlan", "MovesSettings", "plan_moves", "limits_for"]


@dataclass(frozen=True)
class MovesSettings:
    """Settings of :func:`plan_moves`.

    step_m, angle_step_deg: IK sample spacing along the tool path (m, deg).
    torque: ``"file"`` (the task's torque limits, if any), ``"robot"`` (the robot's effort
        limits) or ``"off"``.
    """

    step_m: float = 0.002
    angle_step_deg: float = 0.5
    torque: str = "file"


@dataclass
class MovesPlan:
    """A planned program.

    Attributes:
        task, robot: what was planned; limits: the joint limits used.
        segments: one :class:`SegmentPlan` per rest-to-rest segment; offsets ``(S + 1,)``:
            their start times (s), the last = the duration.
        solver: ``"OPW"`` or ``"DLS"``; notes: shortened zones, fine points made of zones.
        tcp_speed: per segment, the tool speed limit function (or ``None``).
        compute_s: wall time per stage (``ik``, ``toppra``, ``jerk_limited``, ``total``).
    """

    task: MoveTask
    robot: object
    limits: PathLimits
    segments: list[SegmentPlan]
    offsets: np.ndarray
    solver: str
    notes: list[str] = field(default_factory=list)
    tcp_speed: list[Callable | None] = field(default_factory=list)
    compute_s: dict[str, float] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """The jerk-limited plan's duration (s)."""
        return float(self.offsets[-1])

    @property
    def toppra_duration(self) -> float:
        """TOPP-RA's duration on the same paths (s): the kinematic bound (no jerk limit)."""
        return float(sum(sg.toppra_duration for sg in self.segments))

    @property
    def gap(self) -> float:
        """Relative excess of the plan over the TOPP-RA bound (0.05 = 5 %)."""
        return self.duration / self.toppra_duration - 1.0

    def segment_of(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment holding each time ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.clip(np.searchsorted(self.offsets, t, side="right") - 1, 0,
                       len(self.segments) - 1)  # fmt: skip

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """``q, qd, qdd, qddd`` ``(T, nq)`` at times ``t (T,)`` (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        idx = self.segment_of(t)
        n = self.robot.nq
        out = [np.empty((t.size, n)) for _ in range(4)]
        for k in np.unique(idx):
            m = idx == k
            vals = self.segments[k].evaluate(t[m] - self.offsets[k])
            for o in range(4):
                out[o][m] = vals[o]
        return tuple(out)

    def path_position(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment index, path position ``s`` and path speed ``sd`` at times ``t``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        idx = self.segment_of(t)
        s = np.empty(t.size)
        sd = np.empty(t.size)
        for k in np.unique(idx):
            m = idx == k
            a, b, *_ = self.segments[k].s_of_t(t[m] - self.offsets[k])
            s[m], sd[m] = a, b
        return idx, s, sd

    def sample_times(self, dt: float = 0.01) -> np.ndarray:
        """Times with a step <= ``dt`` (s), every segment boundary included."""
        parts = []
        for a, b in zip(self.offsets[:-1], self.offsets[1:], strict=True):
            n = max(1, math.ceil((b - a) / dt))
            parts.append(np.linspace(a, b, n + 1)[:-1])
        parts.append(np.array([self.offsets[-1]]))
        return np.concatenate(parts)


def limits_for(task: MoveTask, robot, torque_mode: str = "file") -> PathLimits:
    """The joint limits of a task: its ``[limits]``, else the robot's own."""
    arr = task.limit_arrays(robot.nq)
    vel = arr["velocity"] if arr["velocity"] is not None else robot.velocity_limits
    acc = arr["acceleration"] if arr["acceleration"] is not None else robot.acceleration_limits
    jerk = arr["jerk"] if arr["jerk"] is not None else robot.jerk_limits
    for name, val in (("velocity", vel), ("acceleration", acc), ("jerk", jerk)):
        if val is None or not np.all(np.isfinite(val)) or np.any(np.asarray(val) <= 0):
            raise InputError(
                f"{task.source}: Cartesian moves need {name} limits for every joint; robot "
                f"{robot.name!r} has none: give [limits] {name}_* (e.g. {name}_deg_s"
                f"{'' if name == 'velocity' else '2' if name == 'acceleration' else '3'})"
            )
    torque = None
    if torque_mode not in ("file", "robot", "off"):
        raise InputError(f"torque mode {torque_mode!r}; expected file, robot or off")
    if torque_mode == "robot" or (torque_mode == "file" and isinstance(task.torque, str)):
        torque = robot.effort_limits
        if torque is None:
            raise InputError(f'robot {robot.name!r} has no effort limits (torque = "robot")')
    elif torque_mode == "file":
        torque = task.torque_array(robot.nq)
    if torque is not None:
        robot.require_inertias("torque limits")
    return PathLimits(np.asarray(vel, float), np.asarray(acc, float), np.asarray(jerk, float),
                      robot, None if torque is None else np.asarray(torque, float))  # fmt: skip


def _start_q(task: MoveTask, robot, solver) -> np.ndarray:
    if task.start_joints is not None:
        q = np.asarray(task.start_joints, dtype=float)
        if q.shape != (robot.nq,):
            raise InputError(
                f"{task.source}: [start] has {q.size} joint values; robot {robot.name!r} has "
                f"{robot.nq} joints"
            )
        if not robot.within_limits(q, tol=1e-9):
            j = int(np.argmax((q < robot.lower) | (q > robot.upper)))
            raise InputError(
                f"{task.source}: [start] joint {j + 1} = {math.degrees(q[j]):.2f} deg is outside "
                f"its range {math.degrees(robot.lower[j]):.1f}..{math.degrees(robot.upper[j]):.1f}"
                " deg"
            )
        return q
    T = np.eye(4)
    T[:3, :3] = task.start_rot
    T[:3, 3] = task.start_xyz
    seed = task.start_seed
    if seed is not None and np.asarray(seed).shape != (robot.nq,):
        raise InputError(f"{task.source}: [start] seed has {np.size(seed)} values, not {robot.nq}")
    return solver.solve_one(T, seed, f"{task.source}: [start]")


def _tcp_function(limit_default: float | None, chain=None, move: Move | None = None):
    if chain is not None:
        has_any = limit_default is not None or any(p.tcp_speed for p in chain.pieces)
        if not has_any:
            return None
        return lambda s: chain.tcp_speed_limit(s, limit_default)
    v = move.tcp_speed if move.tcp_speed is not None else limit_default
    if v is None:
        return None
    if move.tcp_speed is not None and limit_default is not None:
        v = min(v, limit_default)
    return lambda s: np.full(np.atleast_1d(s).size, v)


def plan_moves(task: MoveTask, robot, settings: MovesSettings | None = None,
               progress: Callable[[str], None] | None = None) -> MovesPlan:  # fmt: skip
    """Plan a program of moves on ``robot`` (a :class:`planner.Robot`).

    Raises:
        InputError: bad task values (limits missing, start outside the ranges, degenerate arcs).
        IKError: a move leaves the reach or the joint ranges, or crosses a singularity (the
            message names the move and the tool position).
        InfeasibleError: no motion satisfies the limits (e.g. torque limits below gravity).
    """
    settings = settings or MovesSettings()
    t_all = time.perf_counter()
    limits = limits_for(task, robot, settings.torque)
    solver = path_ik_for(robot)
    q = _start_q(task, robot, solver)
    notes: list[str] = []
    iks: list[IKPath] = []
    tcps: list[Callable | None] = []
    moves = list(task.moves)
    i = 0
    t_ik = time.perf_counter()
    while i < len(moves):
        mv = moves[i]
        if mv.kind == "joint":
            if mv.zone > 0:
                notes.append(f"{mv.label}: a zone at a joint move is a fine point")
            if mv.to_joints is not None:
                q1 = np.asarray(mv.to_joints, dtype=float)
                if q1.shape != (robot.nq,):
                    raise InputError(
                        f"{task.source}: {mv.label}: {q1.size} joint values; robot has {robot.nq}"
                    )
                if not robot.within_limits(q1, tol=1e-9):
                    raise InputError(
                        f"{task.source}: {mv.label}: the target joints are out of range"
                    )
            else:
                T = robot.fk(q).copy()
                if mv.to_rot is not None:
                    T[:3, :3] = mv.to_rot
                T[:3, 3] = mv.to_xyz
                q1 = solver.solve_one(T, q, f"{mv.label}")
            iks.append(joint_ik(robot, solver, q, q1, mv.index))
            tcps.append(_tcp_function(task.tcp_speed, move=mv))
            q = q1
            i += 1
            continue
        j = i
        while j < len(moves) and moves[j].kind != "joint":
            j += 1
        group = moves[i:j]
        if moves[j - 1].zone > 0 and j < len(moves):
            notes.append(f"{moves[j - 1].label}: a zone into a joint move is a fine point")
        T0 = robot.fk(q)
        chains, chain_notes = build_chains(group, T0[:3, 3], T0[:3, :3])
        notes.extend(chain_notes)
        for ch in chains:
            if progress:
                progress(f"IK along moves {ch.moves[0]}..{ch.moves[-1]}")
            ik = chain_ik(robot, solver, ch, q, settings.step_m,
                          math.radians(settings.angle_step_deg))  # fmt: skip
            iks.append(ik)
            tcps.append(_tcp_function(task.tcp_speed, chain=ch))
            q = ik.q[-1]
        i = j
    ik_s = time.perf_counter() - t_ik
    segments: list[SegmentPlan] = []
    for k, (ik, tcp) in enumerate(zip(iks, tcps, strict=True)):
        if progress:
            progress(f"timing segment {k + 1}/{len(iks)}")
        segments.append(time_segment(ik, limits, tcp))
    offsets = np.concatenate([[0.0], np.cumsum([sg.duration for sg in segments])])
    compute = {
        "ik": ik_s,
        "toppra": float(sum(sg.bound.compute_s for sg in segments)),
        "jerk_limited": float(sum(sg.compute_s for sg in segments)),
        "total": time.perf_counter() - t_all,
    }
    return MovesPlan(task, robot, limits, segments, offsets, solver.name, notes, tcps, compute)
