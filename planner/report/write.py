"""The output folder of a planning run: report.md, report.json, trajectory.csv, figures/,
animation.html, written atomically (:func:`planner._io.atomic_dir`): on an error or Ctrl-C
nothing of a partial run is left, and a rerun into an existing output folder replaces it whole.

``trajectory.csv``: header ``t,q1..qn,qd1..qdn,qdd1..qddn,qddd1..qdddn``, a step of at most
10 ms with the knots included (rad, rad/s, rad/s^2, rad/s^3).
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import atomic_dir
from planner.case.progress import start_phase, step
from planner.case.results import PlanResult
from planner.report import figures
from planner.report.captions import plan_label
from planner.report.json import report_dict
from planner.report.markdown import report_md
from planner.trajectory.samples import capped_step

__all__ = ["REPORT_FILES", "csv_header", "trajectory_csv", "write_outputs"]

#: Files every run writes (animation.html unless asked not to; figures/ablation.png when the
#: ablation ran, the dynamics figures when the robot has inertias).
REPORT_FILES = (
    "report.md",
    "report.json",
    "trajectory.csv",
    "figures/joints.png",
    "figures/ee_path.png",
    "figures/toppra.png",
    "figures/methods.png",
)


def csv_header(n: int) -> list[str]:
    """``["t", "q1", ..., "qn", "qd1", ..., "qddd1", ..., "qdddn"]``."""
    cols = ["t"]
    for p in ("q", "qd", "qdd", "qddd"):
        cols += [f"{p}{j + 1}" for j in range(n)]
    return cols


def trajectory_csv(t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   qddd: np.ndarray) -> str:  # fmt: skip
    """The text of trajectory.csv for samples ``t (T,)``, ``q, qd, qdd, qddd (T, n)``."""
    n = q.shape[1]
    data = np.column_stack([t, q, qd, qdd, qddd])
    buf = io.StringIO()
    buf.write(",".join(csv_header(n)) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.12g")
    return buf.getvalue()


def _n_figures(res: PlanResult) -> int:
    """How many figures :func:`_figures` writes with ``ablation=False``."""
    dyn = res.dynamics
    n = 4
    if dyn is not None and dyn.available and dyn.motions:
        n += 1 + bool(dyn.closed_loop is not None and dyn.closed_loop.entries)
    return n


def _figures(res: PlanResult, folder: Path, ablation: bool, progress: Any = None) -> None:
    """The ablation figure (``ablation=True``) or the others (one ``"write"`` step each)."""
    s = res.samples
    case = res.case
    fig_dir = folder / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    vel = case.limits.velocity
    if ablation:
        ab = res.ablation
        if not ab.rows:  # the ablation did not run
            return
        figures.plot_ablation(
            fig_dir / "ablation.png",
            ab.curves,
            ab.max_fes,
            reference=ab.reference_optimum_s,
            title=f"Ablation on joint {ab.joint} ({ab.runs} runs, objective {ab.objective})",
        )
        return
    figures.plot_joints(
        fig_dir / "joints.png",
        s.t,
        s.q,
        s.qd,
        s.qdd,
        res.trajectory.knots,
        title=f"{case.name}: joint trajectories of the "
        f"{plan_label(res.plan_name, case.n_points)} ({res.trajectory.duration:.3f} s)",
        velocity_limits=vel,
    )
    step(progress, "write")
    figures.plot_ee_path(
        fig_dir / "ee_path.png",
        s.ee,
        s.ee_knots,
        title=f"{case.name}: end-effector path",
        targets=case.targets,
    )
    step(progress, "write")
    vel_profiles, acc_profiles = _profiles(res)
    figures.plot_toppra(
        fig_dir / "toppra.png",
        vel_profiles,
        vel if vel is not None else np.full(case.n, np.inf),
        title="Joint velocities: the plans vs TOPP-RA",
    )
    step(progress, "write")
    lim = res.jerk_limits if res.jerk_limits is not None else case.limits
    acc = lim.acceleration if lim.acceleration is not None else np.full(case.n, np.inf)
    figures.plot_profiles(
        fig_dir / "methods.png",
        acc_profiles,
        acc,
        "acceleration (rad/s^2)",
        "Joint accelerations: continuous for the polynomial and jerk-limited plans, jumps for "
        "TOPP-RA",
    )
    step(progress, "write")
    from planner.report.dynamics_figures import write_dynamics_figures

    step(progress, "write", len(write_dynamics_figures(res, fig_dir)))


def _profiles(res: PlanResult) -> tuple[dict, dict]:
    """Velocity and acceleration samples of every motion of the comparison."""
    vel: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    acc: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    poly = res.poly_trajectory
    label = res.comparison[0].label if res.comparison else "polynomial plan"
    t, _, qd, qdd, _ = (
        (res.samples.t, None, res.samples.qd, res.samples.qdd, None)
        if res.trajectory is poly
        else poly.sample(capped_step(poly.duration, 0.01))
    )
    vel[f"{label} ({poly.duration:.2f} s)"] = (t, qd)
    acc[f"{label} ({poly.duration:.2f} s)"] = (t, qdd)
    if res.jerk_limited is not None:
        jt = res.jerk_limited.trajectory
        t, _, qd, qdd, _ = jt.sample(capped_step(jt.duration, 0.01))
        vel[f"jerk-limited plan ({jt.duration:.2f} s)"] = (t, qd)
        acc[f"jerk-limited plan ({jt.duration:.2f} s)"] = (t, qdd)
    if res.toppra is not None:
        for name, r in (
            ("TOPP-RA same path", res.toppra.same_path),
            ("TOPP-RA cubic spline", res.toppra.spline_path),
        ):
            if r is not None:
                vel[f"{name} ({r.duration:.2f} s)"] = (r.times, r.qd)
                if name.endswith("same path"):
                    acc[f"{name} ({r.duration:.2f} s)"] = (r.times, r.qdd)
    return vel, acc


def write_outputs(
    res: PlanResult,
    out_dir: str | Path,
    command: str = "",
    animation: bool = True,
    progress: Any = None,
) -> dict[str, Any]:
    """Write every output of ``res`` into ``out_dir`` atomically; return report.json's dict.

    ``animation``: also write ``animation.html``. A deferred ablation (``plan_case(...,
    defer_ablation=True)``) is waited for after the other files are made, so that writing
    overlaps it; ``progress`` is its progress callback.
    """
    t0 = time.perf_counter()
    try:
        with atomic_dir(out_dir) as tmp:
            tmp = Path(tmp)
            s = res.samples
            # trajectory.csv, the figures, animation.html, report.json + report.md
            start_phase(progress, "write", 1 + _n_figures(res) + bool(animation) + 1)
            (tmp / "trajectory.csv").write_text(
                trajectory_csv(s.t, s.q, s.qd, s.qdd, s.qddd), encoding="utf-8"
            )
            step(progress, "write")
            _figures(res, tmp, ablation=False, progress=progress)
            if animation:
                from planner.viz.animation import write_animation

                write_animation(
                    res.case.robot, s.t, s.q, tmp / "animation.html", **_animation_points(res),
                    **_animation_clearance(res),
                )  # fmt: skip
                step(progress, "write")
            t_wait = time.perf_counter()
            waited = res.finish_ablation(progress).rows
            t_wait = time.perf_counter() - t_wait
            if waited:
                res.timings["ablation_wait"] = t_wait
            _figures(res, tmp, ablation=True)
            res.timings["write"] = time.perf_counter() - t0 - t_wait
            rd = report_dict(res)
            (tmp / "report.json").write_text(json.dumps(rd, indent=2) + "\n", encoding="utf-8")
            figs = [f.name for f in (tmp / "figures").glob("*.png")]
            (tmp / "report.md").write_text(
                report_md(res, rd, command, figures=figs), encoding="utf-8"
            )
            step(progress, "write")
            _make_readable(tmp)
    finally:
        res.close()
    return rd


def _animation_points(res: PlanResult) -> dict[str, Any]:
    """The user's waypoints and (routed plans) the added via points, drawn distinct."""
    route = res.case.route
    if route is None:
        return {"waypoints": res.case.waypoints}
    return {"waypoints": route.user_waypoints, "via_points": route.waypoints[route.is_via]}


def _animation_clearance(res: PlanResult) -> dict[str, Any]:
    """The obstacles and the closest approach of the plan for the animation (none without),
    and the legend lines of the constraint hooks that reported (:mod:`planner.case.hooks`)."""
    from planner.case.hooks import legend_lines

    out: dict[str, Any] = {}
    if res.clearance is not None:
        out = {"obstacles": res.clearance.obstacles, "closest": res.clearance.plan.result}
    legend = legend_lines(res)
    if legend:
        out["legend"] = legend
    return out


def _make_readable(folder: Path) -> None:
    """Give the folder and its files the usual modes (temporary files are created 0600)."""
    folder.chmod(0o755)
    for p in folder.rglob("*"):
        p.chmod(0o755 if p.is_dir() else 0o644)
