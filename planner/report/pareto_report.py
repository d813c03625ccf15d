"""The output folder of a Pareto planning run (:class:`planner.case.pareto.ParetoPlan`).

:func:`write_pareto_outputs` writes, atomically (:func:`planner._io.atomic_dir`: a failed or
interrupted run leaves nothing, a rerun replaces the folder whole):

* ``front.csv`` -- one row per front point: ``point, knee, <objective>_<unit>..., total_s,
  d1..d{N-1}`` (segment durations, s) and, for the jerk-limited family, ``x1..x{dim}`` (the
  normalised knot states), plus ``torque_ratio`` when torques were checked;
* ``report.json`` (:func:`pareto_report_dict`) and ``report.md`` (:func:`pareto_report_md`,
  one function per section);
* ``figures/front.png`` (2 objectives: the front; 3+: pairwise panels; the knee marked, the
  weighted-sum fronts beside it) and ``figures/knee_joints.png``;
* ``trajectory.csv`` and ``animation.html`` of the knee point (the same formats as
  ``planner plan``: :func:`planner.report.write.trajectory_csv`,
  :func:`planner.viz.animation.write_animation`).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import atomic_dir
from planner.case.pareto import CHECK_DT, ParetoPlan
from planner.families import FAMILIES, POLYNOMIAL, family
from planner.report.markdown import md_table

__all__ = [
    "PARETO_FILES",
    "front_csv",
    "pareto_report_dict",
    "pareto_report_md",
    "write_pareto_outputs",
]

#: Files every run writes (animation.html unless asked not to).
PARETO_FILES = (
    "report.md",
    "report.json",
    "front.csv",
    "trajectory.csv",
    "figures/front.png",
    "figures/knee_joints.png",
)

#: family name -> "label (decision: ...)" for the report
_FAMILY = {f.name: f"{f.label} (decision: {f.decision})" for f in FAMILIES}


def _list(a: Any) -> Any:
    return None if a is None else np.asarray(a, dtype=float).tolist()


def front_csv(plan: ParetoPlan) -> str:
    """The text of front.csv (header and one row per front point, in front order)."""
    F, X = plan.front.F, plan.front.X
    p = F.shape[0]
    D = plan.segment_durations
    cols = ["point", "knee"] + [s.column for s in plan.objectives] + ["total_s"]
    cols += [f"d{i + 1}" for i in range(D.shape[1])]
    parts = [np.arange(p)[:, None], (np.arange(p) == plan.knee.index)[:, None].astype(float),
             F, D.sum(axis=1)[:, None], D]  # fmt: skip
    if family(plan.family) is not POLYNOMIAL:  # the knot states are the decision, not D
        cols += [f"x{i + 1}" for i in range(X.shape[1])]
        parts.append(X)
    if plan.torque_ratio is not None:
        cols.append("torque_ratio")
        parts.append(plan.torque_ratio.max(axis=1)[:, None])
    data = np.hstack(parts)
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    fmt = ["%d", "%d"] + ["%.12g"] * (data.shape[1] - 2)
    np.savetxt(buf, data, delimiter=",", fmt=fmt)
    return buf.getvalue()


def _comparison_rows(plan: ParetoPlan) -> list[dict[str, Any]]:
    base = plan.comparisons[0].hypervolume
    out = []
    for c in plan.comparisons:
        ratio = base / c.hypervolume if c.hypervolume > 0 else None
        out.append({
            "front": c.label,
            "n_points": c.n_points,
            "hypervolume": c.hypervolume,
            "pymoo_over_this": ratio,
            "nfev": int(c.result.nfev),
            "wall_s": c.wall_s,
            "removed_by_torque_check": c.removed,
            "F": c.result.F.tolist(),
        })  # fmt: skip
    return out


def pareto_report_dict(plan: ParetoPlan, command: str = "") -> dict[str, Any]:
    """report.json's content (plain Python, SI units in the key names)."""
    case = plan.case
    lim = case.limits
    kn = plan.knee
    front = plan.front
    return {
        "command": command,
        "case": {
            "name": case.name,
            "robot": case.robot_name,
            "source": case.source,
            "n_joints": case.n,
            "n_waypoints": case.n_points,
            "waypoints_rad": case.waypoints.tolist(),
            "limits": {
                "velocity_rad_s": _list(lim.velocity),
                "acceleration_rad_s2": _list(lim.acceleration),
                "jerk_rad_s3": _list(lim.jerk),
                "lower_rad": _list(lim.lower),
                "upper_rad": _list(lim.upper),
            },
            "duration_box_s": case.bounds.tolist(),
        },
        "family": plan.family,
        "objectives": [
            {"name": s.name, "label": s.label, "unit": s.unit, "column": s.column,
             "description": s.description}
            for s in plan.objectives
        ],  # fmt: skip
        "settings": {
            "algorithm": plan.algorithm,
            "seed": plan.seed,
            "max_fes": plan.max_fes,
            "pop_size": plan.pop_size,
            "samples_per_piece": plan.samples_per_piece,
            "weighted_sum": [c.label for c in plan.comparisons[1:]],
            "weighted_sum_weights": plan.weighted_sum_weights,
            "weighted_sum_pop": plan.weighted_sum_pop,
            "torque_check_dt_s": CHECK_DT,
        },
        "ref_point": plan.ref_point.tolist(),
        "ref_point_given": plan.ref_point_given,
        "hypervolume": plan.hypervolume,
        "front": {
            "n_points": front.n_points,
            "F": front.F.tolist(),
            "X": front.X.tolist(),
            "segment_durations_s": plan.segment_durations.tolist(),
            "torque_ratio": _list(plan.torque_ratio),
            "nfev": int(front.nfev),
            "n_gen": int(front.n_gen),
            "message": front.message,
            "history": {
                "nfev": front.history.nfev.tolist(),
                "n_points": front.history.n_points.tolist(),
            },
        },
        "comparison": _comparison_rows(plan),
        "knee": {
            "index": kn.index,
            "objectives": {s.name: float(v) for s, v in zip(plan.objectives, kn.objectives,
                                                             strict=True)},
            "total_s": kn.total_s,
            "segment_durations_s": kn.segment_durations.tolist(),
            "x": kn.x.tolist(),
            "peak_velocity_rad_s": _list(kn.peaks.qd),
            "peak_acceleration_rad_s2": _list(kn.peaks.qdd),
            "peak_jerk_rad_s3": _list(kn.peaks.qddd),
            "velocity_ratio": _list(kn.velocity_ratio),
            "acceleration_ratio": _list(kn.acceleration_ratio),
            "jerk_ratio": _list(kn.jerk_ratio),
            "torque_ratio": _list(kn.torque_ratio),
            "energy": None if kn.energy is None else kn.energy.to_dict(),
        },
        "time_optimum_s": plan.time_optimum_s,
        "torque_limits_Nm": _list(plan.torque_limits),
        "torque_source": plan.torque_source,
        "timings_s": dict(plan.timings),
        "notes": list(plan.notes),
        "route": _route(plan),
    }


# ------------------------------------------------------------------------------------------
# report.md, one function per section
# ------------------------------------------------------------------------------------------
def _g(x: float | None, nd: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}g}"


def section_header(plan: ParetoPlan, rd: dict[str, Any], command: str) -> list[str]:
    """Title, command, case, family, objectives, settings."""
    case = plan.case
    names = ", ".join(s.name for s in plan.objectives)
    L = [f"# Pareto front: {case.name} ({names})", ""]
    if command:
        L += [f"Command: `{command}`", ""]
    L += [
        f"Robot `{case.robot_name}`, {case.n} joints, {case.n_points} waypoints; family: "
        f"{_FAMILY[plan.family]}.",
        "",
        md_table(["objective", "unit", "what"],
                 [[s.label, s.unit, s.description] for s in plan.objectives]),  # fmt: skip
        "",
        f"Front: pymoo `{plan.algorithm}`, population {plan.pop_size}, {plan.max_fes:,} "
        f"evaluations, seed {plan.seed}. Energy and torques from RNEA at "
        f"{plan.samples_per_piece} samples per piece during the search; every front point "
        f"re-checked on a {CHECK_DT * 1e3:g} ms grid. Torque check: {plan.torque_source}.",
        "",
    ]
    return L


def section_front(plan: ParetoPlan, rd: dict[str, Any]) -> list[str]:
    """The front: one row per point (the knee marked)."""
    F = plan.front.F
    D = plan.segment_durations
    head = ["point"] + [s.axis for s in plan.objectives]
    if "time" not in plan.names:
        head.append("total time (s)")
    if plan.torque_ratio is not None:
        head.append("peak torque / limit")
    rows = []
    for i in range(F.shape[0]):
        r = [f"{i}{' (knee)' if i == plan.knee.index else ''}"]
        r += [_g(float(v), 5) for v in F[i]]
        if "time" not in plan.names:
            r.append(_g(float(D[i].sum()), 5))
        if plan.torque_ratio is not None:
            r.append(f"{plan.torque_ratio[i].max():.3f}")
        rows.append(r)
    L = ["## The front", "",
         f"{F.shape[0]} non-dominated feasible points (sorted by {plan.objectives[0].label}); "
         "all columns in `front.csv` with the decision vectors.", "",
         md_table(head, rows), "", "![front](figures/front.png)", ""]  # fmt: skip
    return L


def section_comparison(plan: ParetoPlan, rd: dict[str, Any]) -> list[str]:
    """Hypervolumes of the pymoo front and of the weighted sums at one reference point."""
    rows = []
    for c in rd["comparison"]:
        ratio = c["pymoo_over_this"]
        rows.append([
            f"`{c['front']}`", str(c["n_points"]), _g(c["hypervolume"], 6),
            "-" if c is rd["comparison"][0] else ("inf" if ratio is None else f"{ratio:.3f}"),
            f"{c['nfev']:,}", f"{c['wall_s']:.2f}", str(c["removed_by_torque_check"]),
        ])  # fmt: skip
    how = "given" if plan.ref_point_given else "the nadir of all fronts plus 10 % of their range"
    L = ["## Comparison at the same budget", "",
         f"Hypervolume at the reference point {np.round(plan.ref_point, 6).tolist()} ({how}); "
         "larger is better. The weighted sums run one optimisation per weight vector on the "
         "augmented weighted sum of the normalised objectives, the budget split between them "
         "(docs/pareto.md).", "",
         md_table(["front", "points", "hypervolume", "pymoo HV / this", "evaluations",
                   "wall (s)", "removed by the torque check"], rows), ""]  # fmt: skip
    return L


def section_knee(plan: ParetoPlan, rd: dict[str, Any]) -> list[str]:
    """The knee point planned in full."""
    kn = plan.knee
    n = plan.case.n
    vals = ", ".join(f"{s.label} {_g(float(v), 6)} {s.unit if s.unit != '1' else ''}".rstrip()
                     for s, v in zip(plan.objectives, kn.objectives, strict=True))  # fmt: skip
    L = ["## The knee point", "",
         f"Point {kn.index}: {vals}. Duration {kn.total_s:.4f} s, segments "
         + " + ".join(f"{d:.4f}" for d in kn.segment_durations) + " s. `trajectory.csv` and "
         "`animation.html` are this motion.", ""]  # fmt: skip
    head = ["joint", "peak velocity / limit", "peak acceleration / limit", "peak jerk / limit"]
    ratios = [kn.velocity_ratio, kn.acceleration_ratio, kn.jerk_ratio]
    if kn.torque_ratio is not None:
        head.append("peak torque / limit")
        ratios.append(kn.torque_ratio)
    if kn.energy is not None:
        head.append("energy (J)")
    rows = []
    for j in range(n):
        r = [str(j + 1)] + [("n/a" if a is None else f"{a[j]:.4f}") for a in ratios]
        if kn.energy is not None:
            r.append(f"{kn.energy.mechanical_energy_per_joint[j]:.2f}")
        rows.append(r)
    L += [md_table(head, rows), ""]
    if kn.energy is not None:
        e = kn.energy
        L += [f"On the {CHECK_DT * 1e3:g} ms grid: mechanical energy {e.mechanical_energy:.2f} J, "
              f"thermal proxy {e.thermal_proxy:.4g} N^2 m^2 s, peak torque "
              + ", ".join(f"{v:.1f}" for v in e.peak_torque) + " N m.", ""]  # fmt: skip
    L += ["![knee joints](figures/knee_joints.png)", ""]
    return L


def _route(plan: ParetoPlan) -> dict[str, Any] | None:
    """report.json's ``route`` (the plan's format, :func:`planner.report.route.route_dict`; the
    "after" clearance of the knee point's motion), ``None`` for an unrouted case."""
    if getattr(plan.case, "route", None) is None:
        return None
    from types import SimpleNamespace

    from planner.report.route import route_dict

    return route_dict(SimpleNamespace(case=plan.case, trajectory=plan.knee.trajectory))


def section_route(plan: ParetoPlan, rd: dict[str, Any]) -> list[str]:
    """The plan report's Route section (the knee point is "the plan"); nothing unrouted."""
    from planner.report.route import section_route as route_section

    return route_section(None, rd)  # type: ignore[arg-type]


def section_notes(plan: ParetoPlan, rd: dict[str, Any]) -> list[str]:
    """Notes, timings."""
    L = ["## Notes", ""]
    notes = [*plan.notes, *plan.case.notes]
    L += [f"- {s}" for s in notes] if notes else ["- none"]
    L += ["", "Timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in plan.timings.items())
          + " (a shared host: indicative).", ""]  # fmt: skip
    return L


#: The sections of report.md, in order.
SECTIONS = (section_front, section_comparison, section_knee, section_route, section_notes)


def pareto_report_md(plan: ParetoPlan, rd: dict[str, Any], command: str = "") -> str:
    """report.md's text."""
    L = section_header(plan, rd, command)
    for sec in SECTIONS:
        L += sec(plan, rd)
    return "\n".join(L).rstrip() + "\n"


# ------------------------------------------------------------------------------------------
# The folder
# ------------------------------------------------------------------------------------------
def _figures(plan: ParetoPlan, folder: Path) -> None:
    from planner.report import figures
    from planner.report.pareto_figures import plot_front

    fig_dir = folder / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    others = [(c.label, c.result) for c in plan.comparisons[1:] if c.n_points]
    plot_front(
        plan.front, fig_dir / "front.png", labels=[s.axis for s in plan.objectives], knee=True,
        others=others,
        title=(f"{plan.case.name}: {plan.family} family, {plan.algorithm} "
               f"({plan.front.n_points} points, HV {plan.hypervolume:.4g}), "
               f"{plan.max_fes:,} evaluations per front"),
    )  # fmt: skip
    s = plan.knee.samples
    figures.plot_joints(
        fig_dir / "knee_joints.png", s.t, s.q, s.qd, s.qdd, plan.knee.trajectory.knots,
        title=f"{plan.case.name}: the knee point ({plan.knee.total_s:.3f} s)",
        velocity_limits=plan.case.limits.velocity,
    )  # fmt: skip


def write_pareto_outputs(
    plan: ParetoPlan, out_dir: str | Path, command: str = "", animation: bool = True
) -> dict[str, Any]:
    """Write every output of ``plan`` into ``out_dir`` atomically; return report.json's dict."""
    from planner.report.write import trajectory_csv

    with atomic_dir(out_dir) as tmp:
        tmp = Path(tmp)
        s = plan.knee.samples
        (tmp / "front.csv").write_text(front_csv(plan), encoding="utf-8")
        (tmp / "trajectory.csv").write_text(
            trajectory_csv(s.t, s.q, s.qd, s.qdd, s.qddd), encoding="utf-8"
        )
        _figures(plan, tmp)
        if animation:
            from planner.viz.animation import write_animation

            route = getattr(plan.case, "route", None)
            shown = ({"waypoints": plan.case.waypoints} if route is None else
                     {"waypoints": route.user_waypoints,
                      "via_points": route.waypoints[route.is_via]})  # fmt: skip
            write_animation(plan.case.robot, s.t, s.q, tmp / "animation.html", **shown)
        rd = pareto_report_dict(plan, command)
        (tmp / "report.json").write_text(json.dumps(rd, indent=2) + "\n", encoding="utf-8")
        (tmp / "report.md").write_text(pareto_report_md(plan, rd, command), encoding="utf-8")
        tmp.chmod(0o755)
        for p in tmp.rglob("*"):
            p.chmod(0o755 if p.is_dir() else 0o644)
    return rd
