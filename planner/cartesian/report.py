"""Outputs of a planned ``[[moves]]`` program: report.md, report.json, trajectory.csv,
figures/tcp_speed.png, figures/tcp_path.png and animation.html, written atomically.

``trajectory.csv`` has the format of joint plans (``t,q1..qn,qd1..,qdd1..,qddd1..``, step
<= 10 ms with every segment boundary), so ``planner export`` and ``planner animate`` read it.
The tool path is checked by FK (Pinocchio) of the plan sampled every millisecond: its distance
from the programmed line or arc outside the zones and from the programmed corner inside them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from planner._io import atomic_dir
from planner.cartesian.plan import MovesPlan

__all__ = ["CHECK_DT", "moves_report_dict", "tool_check", "write_moves_outputs"]

#: Sample step of the report's tool path check (s).
CHECK_DT = 1e-3


def tool_check(plan: MovesPlan, dt: float = CHECK_DT) -> dict[str, Any]:
    """Tool positions and speeds of the plan every ``dt`` (FK and frame Jacobian, Pinocchio),
    their deviation from the programmed path (m) and per-move summaries."""
    t = np.union1d(np.arange(0.0, plan.duration, dt), plan.offsets)
    q, qd, _, _ = plan.evaluate(t)
    robot = plan.robot
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(robot.tool_frame)
    P = np.empty((t.size, 3))
    V = np.empty(t.size)
    for k in range(t.size):
        pin.forwardKinematics(model, data, q[k])
        P[k] = pin.updateFramePlacement(model, data, fid).translation
        J = pin.computeFrameJacobian(model, data, q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        V[k] = np.linalg.norm(J[:3] @ qd[k])
    seg, s, _ = plan.path_position(t)
    dev = np.full(t.size, np.nan)
    zone = np.zeros(t.size, dtype=bool)
    move = np.zeros(t.size, dtype=int)
    limit = np.full(t.size, np.inf)
    for k, sg in enumerate(plan.segments):
        m = seg == k
        move[m] = np.interp(s[m], sg.ik.s, sg.ik.moves).round().astype(int)
        ch = sg.ik.chain
        if ch is not None:
            dev[m] = ch.deviation(P[m], s[m])
            zone[m] = ch.in_zone(s[m])
            move[m] = ch.move_at(s[m])
        fn = plan.tcp_speed[k]
        if fn is not None:
            limit[m] = fn(s[m])
    return {"t": t, "P": P, "speed": V, "deviation": dev, "in_zone": zone, "move": move,
            "limit": limit, "segment": seg}  # fmt: skip


def _max(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else None


def moves_report_dict(plan: MovesPlan, check: dict[str, Any]) -> dict[str, Any]:
    """report.json's content (SI units; deviations also in mm)."""
    dev, zone = check["deviation"], check["in_zone"]
    moves = []
    for mv in plan.task.moves:
        m = check["move"] == mv.index
        lim = mv.tcp_speed if mv.tcp_speed is not None else plan.task.tcp_speed
        out = m & ~zone
        moves.append(
            {
                "move": mv.index,
                "kind": mv.kind,
                "zone_m": mv.zone,
                "tcp_speed_limit_m_s": lim,
                "max_tcp_speed_m_s": _max(check["speed"][m]),
                "max_deviation_outside_zones_mm": None
                if mv.kind == "joint" or _max(dev[out]) is None
                else _max(dev[out]) * 1e3,
                "max_deviation_in_zone_mm": None
                if _max(dev[m & zone]) is None
                else _max(dev[m & zone]) * 1e3,
            }
        )
    ratio = check["speed"] / check["limit"]
    segs = [
        {
            "kind": sg.ik.kind,
            "moves": sorted(set(sg.ik.moves.tolist())),
            "duration_s": sg.duration,
            "toppra_duration_s": sg.toppra_duration,
            "gap_percent": 100.0 * (sg.duration / sg.toppra_duration - 1.0),
            "knots": int(sg.knots_s.size),
            "repairs": sg.repairs,
            "uniform_slowdown": sg.slowdown,
            "worst_ratio": sg.worst,
            "ik_samples": int(sg.ik.s.size),
            "min_jacobian_sigma": sg.ik.sigma_min,
            "min_wrist_deg": sg.ik.min_wrist_deg,
        }
        for sg in plan.segments
    ]
    return {
        "name": plan.task.name,
        "robot": plan.robot.name,
        "ik_solver": plan.solver,
        "duration_s": plan.duration,
        "toppra_duration_s": plan.toppra_duration,
        "gap_to_toppra_percent": 100.0 * plan.gap,
        "max_deviation_outside_zones_mm": (_max(dev[~zone]) or 0.0) * 1e3,
        "max_deviation_in_zones_mm": None if _max(dev[zone]) is None else _max(dev[zone]) * 1e3,
        "max_tcp_speed_ratio": _max(ratio[np.isfinite(ratio)])
        if np.isfinite(ratio).any()
        else None,
        "limits": {
            "velocity_rad_s": plan.limits.velocity.tolist(),
            "acceleration_rad_s2": plan.limits.acceleration.tolist(),
            "jerk_rad_s3": plan.limits.jerk.tolist(),
            "torque_Nm": None if plan.limits.torque is None else plan.limits.torque.tolist(),
            "tcp_speed_m_s": plan.task.tcp_speed,
        },
        "segments": segs,
        "moves": moves,
        "notes": list(plan.notes),
        "compute_s": dict(plan.compute_s),
    }


def _fmt(v: float | None, nd: int = 3) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def moves_report_md(plan: MovesPlan, rd: dict[str, Any], command: str = "") -> str:
    """report.md of a program."""
    lines = [
        f"# {rd['name'] or 'Cartesian moves'}: {rd['robot']}",
        "",
        f"Command: `{command}`" if command else "",
        "",
        f"**{rd['duration_s']:.4f} s** jerk-limited (joint velocity, acceleration, jerk"
        f"{', torque' if plan.limits.torque is not None else ''} and tool speed limits); "
        f"TOPP-RA on the same path (no jerk limit, the kinematic bound): "
        f"{rd['toppra_duration_s']:.4f} s, gap **{rd['gap_to_toppra_percent']:.1f} %**. "
        f"IK: {rd['ik_solver']}.",
        "",
        "Tool path against the programmed lines and arcs (FK every "
        f"{CHECK_DT * 1e3:g} ms): max deviation **{rd['max_deviation_outside_zones_mm']:.4f} mm** "
        f"outside the zones, {_fmt(rd['max_deviation_in_zones_mm'], 2)} mm inside them (the "
        "corner cut by the blend).",
        "",
        "| move | kind | zone (mm) | TCP limit (m/s) | max TCP speed (m/s) | deviation outside "
        "zones (mm) | in zone (mm) |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in rd["moves"]:
        lim = m["tcp_speed_limit_m_s"]
        lines.append(
            f"| {m['move']} | {m['kind']} | {m['zone_m'] * 1e3:g} | "
            f"{'-' if lim is None else f'{lim:g}'} | {_fmt(m['max_tcp_speed_m_s'])} | "
            f"{_fmt(m['max_deviation_outside_zones_mm'], 4)} | "
            f"{_fmt(m['max_deviation_in_zone_mm'], 2)} |"
        )
    lines += [
        "",
        "## Segments (rest to rest)",
        "",
        "| moves | kind | plan (s) | TOPP-RA (s) | gap (%) | knots | repairs | worst ratios |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sg in rd["segments"]:
        worst = ", ".join(f"{k} {v:.3f}" for k, v in sg["worst_ratio"].items())
        lines.append(
            f"| {', '.join(map(str, sg['moves']))} | {sg['kind']} | {sg['duration_s']:.4f} | "
            f"{sg['toppra_duration_s']:.4f} | {sg['gap_percent']:.1f} | {sg['knots']} | "
            f"{sg['repairs']} | {worst} |"
        )
    if rd["notes"]:
        lines += ["", "Notes:", ""] + [f"- {n}" for n in rd["notes"]]
    c = rd["compute_s"]
    lines += [
        "",
        f"Compute: IK {c['ik']:.3f} s, TOPP-RA {c['toppra']:.3f} s, jerk-limited timing "
        f"{c['jerk_limited']:.3f} s, total {c['total']:.3f} s.",
        "",
        "![TCP speed](figures/tcp_speed.png)",
        "",
        "*The tool's speed (frame Jacobian of the plan) against each move's TCP speed limit "
        "(dashed; grey lines: the stops between segments). Where it rides the limit the tool "
        "speed sets the time; the dips are where the joints do (the blends, the arc's ends).*",
        "",
        "![TCP path](figures/tcp_path.png)",
        "",
        "*The tool path (FK of the plan) over the programmed lines and arcs (dashed). It leaves "
        "the dashed path only inside the zones, where the blend cuts the corner.*",
        "",
    ]
    return "\n".join(lines)


def _figures(plan: MovesPlan, check: dict[str, Any], folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(check["t"], check["speed"], label="TCP speed (FK Jacobian)")
    lim = np.where(np.isfinite(check["limit"]), check["limit"], np.nan)
    ax.plot(check["t"], lim, "--", label="TCP speed limit")
    for off in plan.offsets[1:-1]:
        ax.axvline(off, color="0.7", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m/s")
    ax.set_title(f"TCP speed: {plan.duration:.3f} s (TOPP-RA bound {plan.toppra_duration:.3f} s)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(folder / "tcp_speed.png", dpi=110)
    plt.close(fig)

    fig = plt.figure(figsize=(7, 6))
    ax3 = fig.add_subplot(projection="3d")
    P = check["P"]
    ax3.plot(P[:, 0], P[:, 1], P[:, 2], lw=1.5, label="TCP (FK of the plan)")
    prog = programmed_polyline(plan)
    ax3.plot(prog[:, 0], prog[:, 1], prog[:, 2], "k--", lw=0.8, label="programmed path")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(folder / "tcp_path.png", dpi=110)
    plt.close(fig)


def programmed_polyline(plan: MovesPlan, step: float = 0.005) -> np.ndarray:
    """Points ``(k, 3)`` along the programmed lines and arcs (no blends; joint moves as the
    straight connection of their ends), for figures and the animation."""
    pts: list[np.ndarray] = []
    for sg in plan.segments:
        ch = sg.ik.chain
        if ch is None:
            ends = np.stack([plan.robot.fk(sg.ik.q[0])[:3, 3], plan.robot.fk(sg.ik.q[-1])[:3, 3]])
            pts.append(ends)
            continue
        for prim in ch.primitives:
            n = max(2, math.ceil(prim.length / step) + 1)
            pts.append(prim.point(np.linspace(0.0, prim.length, n)))
    return np.concatenate(pts)


def move_targets(plan: MovesPlan) -> np.ndarray:
    """Tool positions ``(k, 3)`` of the program's start and every move's end (m)."""
    pts = [plan.robot.fk(plan.segments[0].ik.q[0])[:3, 3]]
    pts += [plan.robot.fk(sg.ik.q[-1])[:3, 3] for sg in plan.segments]
    for mv in plan.task.moves:
        if mv.to_xyz is not None:
            pts.append(np.asarray(mv.to_xyz, dtype=float))
    return np.unique(np.round(np.array(pts), 9), axis=0)


def write_moves_outputs(plan: MovesPlan, out_dir: str | Path, command: str = "",
                        animation: bool = True) -> dict[str, Any]:  # fmt: skip
    """Write every output of ``plan`` into ``out_dir`` atomically; return report.json's dict."""
    from planner.report.write import trajectory_csv

    check = tool_check(plan)
    rd = moves_report_dict(plan, check)
    with atomic_dir(out_dir, command) as tmp:
        tmp = Path(tmp)
        t = plan.sample_times(0.01)
        q, qd, qdd, qddd = plan.evaluate(t)
        (tmp / "trajectory.csv").write_text(trajectory_csv(t, q, qd, qdd, qddd), encoding="utf-8")
        fig_dir = tmp / "figures"
        fig_dir.mkdir(parents=True, exist_ok=True)
        _figures(plan, check, fig_dir)
        if animation:
            from planner.viz.animation import write_animation

            write_animation(
                plan.robot, t, q, tmp / "animation.html", waypoints=move_targets(plan),
                programmed_path=programmed_polyline(plan),
            )  # fmt: skip
        (tmp / "report.json").write_text(json.dumps(rd, indent=2) + "\n", encoding="utf-8")
        (tmp / "report.md").write_text(moves_report_md(plan, rd, command), encoding="utf-8")
        folder = tmp
        folder.chmod(0o755)
        for p in folder.rglob("*"):
            p.chmod(0o755 if p.is_dir() else 0o644)
    return rd
