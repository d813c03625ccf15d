"""The paper's IRB 2600 case (Section 4.2): ``robots/irb2600/paper_case.toml``.

:func:`load_paper_case` solves the four Table 7 targets (full poses: FK of Table 8) by DLS IK
seeded from Table 8, cross-checks them with the analytic OPW solutions, and returns a
:class:`planner.case.results.Case` with either the paper's limits (80 deg/s on every joint, the
paper's model) or the ABB datasheet preset (the same arm poses mapped to the ABB joint
convention, the real axis ranges and speeds, ASSUMED acceleration and jerk limits).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from planner._io import read_toml, robots_dir
from planner.case.results import Case, IKSummary, PaperReference
from planner.constraints.limits import JointLimits
from planner.errors import IKError, InfeasibleError, InputError

__all__ = ["PAPER_ROBOTS", "load_paper_case", "solve_ik_chain"]

#: Robots the paper case can be planned for (the paper's model and the ABB-convention one).
PAPER_ROBOTS = ("irb2600-paper", "irb2600")


def _paper_reference(doc: dict) -> PaperReference:
    t9 = {k: {kk: float(vv) for kk, vv in v.items()} for k, v in doc["table9"].items()}
    return PaperReference(
        table7_m=np.asarray(doc["table7"]["positions_mm"], dtype=float) * 1e-3,
        table8_rad=np.asarray(doc["table8"]["joints_rad"], dtype=float),
        table9=t9,
        table10_s=np.asarray(doc["table10"]["durations_s"], dtype=float),
        total_s=float(doc["table10"]["total_s"]),
        manual_total_s=float(doc["table10"]["manual_total_s"]),
        reduction_percent=float(doc["table10"]["reduction_percent"]),
    )


def _paper_poses(doc: dict, robot, ref: PaperReference, notes: list[str]) -> np.ndarray:
    """Target tool poses ``(4, 4, 4)`` of the four points (m)."""
    poses = doc.get("poses")
    if poses and "rotations" in poses:
        R = np.asarray(poses["rotations"], dtype=float)
        p = np.asarray(poses.get("positions_mm", doc["table7"]["positions_mm"]), float) * 1e-3
    else:  # the data file predates its [poses] table: FK of Table 8 gives the orientations
        fk = np.array([robot.fk(q) for q in ref.table8_rad])
        R, p = fk[:, :3, :3], fk[:, :3, 3]
        notes.append("Target orientations are FK of Table 8 (paper_case.toml has no [poses]).")
    T = np.tile(np.eye(4), (4, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return T


def solve_ik_chain(
    robot, targets: list, seeds: list[np.ndarray | None], position_only: bool
) -> tuple[np.ndarray, list]:
    """DLS IK of each target, seeded from ``seeds[k]`` or the previous solution."""
    sols, results = [], []
    prev = None
    for k, target in enumerate(targets):
        q0 = seeds[k] if seeds[k] is not None else prev
        res = robot.ik(
            target,
            q0=q0,
            position_only=position_only,
            closest=q0 is not None,
            restarts=20,
            seed=k,
        )
        if not res.success:
            raise IKError(f"waypoint {k + 1} is unreachable: {res.message}")
        sols.append(res.q)
        results.append(res)
        prev = res.q
    return np.asarray(sols), results


def load_paper_case(limits: str = "paper") -> Case:
    """The paper's IRB 2600 case (``robots/irb2600/paper_case.toml``), IK included.

    ``limits="paper"``: the paper model (``irb2600-paper``) and the paper's only limit, 80 deg/s
    on every joint. ``limits="datasheet"``: the same arm poses planned for the ABB-convention
    model (``irb2600``): the paper -> ABB joint mapping applied to the waypoints, the real axis
    ranges and speeds, and the ASSUMED acceleration and jerk limits of ``abb.dh.toml``.
    """
    from planner.kinematics.robot import Robot

    if limits not in ("paper", "datasheet"):
        raise InputError(f"limits preset must be 'paper' or 'datasheet', got {limits!r}")
    t0 = time.perf_counter()
    path = robots_dir() / "irb2600" / "paper_case.toml"
    doc = read_toml(path, "paper case file")
    ref = _paper_reference(doc)
    robot = Robot.load(str(doc.get("robot", "irb2600-paper")))
    notes: list[str] = []
    T = _paper_poses(doc, robot, ref, notes)
    # DLS IK, each point seeded from its Table 8 row (one consistent arm configuration)
    q_ik, results = solve_ik_chain(robot, list(T), list(ref.table8_rad), position_only=False)
    fk = np.array([robot.fk(q) for q in q_ik])
    pos_err = np.linalg.norm(fk[:, :3, 3] - T[:, :3, 3], axis=1)
    rot_err = np.array([r.orientation_error for r in results])
    from planner.kinematics.opw import irb2600_ik_paper, nearest_solution

    sols = irb2600_ik_paper(T)  # (4, 8, 6)
    near = nearest_solution(sols, q_ik)
    opw_diff = float(np.nanmax(np.abs(near - q_ik)))
    if opw_diff > 1e-6:
        raise IKError(f"DLS and OPW IK disagree by {opw_diff:.3g} rad on the paper case")
    ik = IKSummary(
        method="DLS (Pinocchio), seeded from Table 8",
        max_position_error_m=float(pos_err.max()),
        max_orientation_error_rad=float(rot_err.max()),
        max_deviation_from_table8_rad=float(np.abs(q_ik - ref.table8_rad).max()),
        max_deviation_from_table7_m=float(
            np.linalg.norm(fk[:, :3, 3] - ref.table7_m, axis=1).max()
        ),
        opw_max_difference_rad=opw_diff,
        opw_solutions_per_point=tuple(int(np.sum(~np.isnan(s).any(axis=1))) for s in sols),
    )
    box = doc.get("search", {})
    lower, upper = float(box.get("lower_s", 0.1)), float(box.get("upper_s", 4.0))
    manual = np.asarray(box.get("manual_durations_s", [4.0, 4.0, 4.0]), dtype=float)
    bounds = np.tile([lower, upper], (q_ik.shape[0] - 1, 1))
    # shared by both presets; ``ik`` and ``notes`` are filled further below for the datasheet
    common = {"bounds": bounds, "manual": manual, "paper": ref, "notes": notes,
              "source": str(path)}
    if limits == "paper":
        v = math.radians(float(doc["limits"]["velocity_deg_s"]))
        lim = JointLimits.uniform(6, velocity=v)
        case = Case(
            name=str(doc.get("name", "irb2600-paper-case")),
            robot=robot,
            robot_name=robot.name,
            limits_preset="paper",
            waypoints=q_ik,
            limits=lim,
            targets=T[:, :3, 3].copy(),
            ik=ik,
            **common,
        )
    else:
        from planner.kinematics.irb2600 import abb_range_report, paper_to_abb

        abb = Robot.load("irb2600")
        w_abb = paper_to_abb(q_ik)
        rep = abb_range_report(q_ik)
        if rep.violations:
            raise InfeasibleError(f"paper waypoints outside the IRB 2600 axis ranges: {rep}")
        lim = JointLimits.from_robot(abb)
        fk_abb = np.array([abb.fk(q) for q in w_abb])
        notes.append(
            "Datasheet preset: ABB-convention model `irb2600`, waypoints mapped with q_abb = "
            "(q1, q2 - 90 deg, q3, q4 + 180 deg, -q5, q6 - 90 deg); real axis ranges and speeds "
            "(175, 175, 175, 360, 360, 500 deg/s)."
        )
        if abb.acceleration_limits is not None or abb.jerk_limits is not None:
            notes.append(
                "The acceleration and jerk limits are ASSUMPTIONS (abb.dh.toml): ABB publishes "
                "none."
            )
        ik = replace(
            ik,
            max_mapped_tool_position_difference_m=float(
                np.linalg.norm(fk_abb[:, :3, 3] - fk[:, :3, 3], axis=1).max()
            ),
        )
        case = Case(
            name=str(doc.get("name", "irb2600-paper-case")) + "-datasheet",
            robot=abb,
            robot_name=abb.name,
            limits_preset="datasheet",
            waypoints=w_abb,
            limits=lim,
            targets=fk_abb[:, :3, 3].copy(),
            waypoints_paper_convention=q_ik,
            ik=ik,
            **common,
        )
    case.timings["ik"] = time.perf_counter() - t0
    return case
