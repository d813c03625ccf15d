"""Outputs of a planning run: report.md, report.json, trajectory.csv, figures/, animation.html.

The output folder is written atomically (:func:`planner._io.atomic_dir`): on an error or Ctrl-C
nothing of a partial run is left, and a rerun into an existing folder replaces it whole.

``report.json`` (SI units) has at least: ``robot``, ``limits_preset``, ``seed``, ``plan`` (the
plan in trajectory.csv, ``"synchronized_coupled"``), ``waypoints_rad`` (4 x n), ``ik``
{``max_position_error_m``, ``max_orientation_error_rad``, ``max_deviation_from_table8_rad``},
``per_joint`` {``durations_s`` (n x 3), ``totals_s`` (n), ``reference_optimum_s`` (n)},
``synchronized_max`` and ``synchronized_coupled`` {``durations_s`` (3), ``total_s``,
``feasible``}, ``manual`` {``durations_s``, ``total_s``, ``feasible``}, ``toppra``
{``same_path_total_s``, ``spline_path_total_s``, ``acceleration_limits_rad_s2`` (n)},
``ablation`` {``runs``, ``max_fes``, ``pop_size``, ``joint``, and ``FHO``, ``Tent-FHO``,
``TFHO`` each {``best``, ``mean``, ``std``}}, ``timings_s`` {per phase}.

``trajectory.csv``: header ``t,q1..qn,qd1..qdn,qdd1..qddn,qddd1..qdddn``, a step of at most
10 ms with the knots included (rad, rad/s, rad/s^2, rad/s^3).
"""

from __future__ import annotations

import io
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import atomic_dir
from planner.case import figures
from planner.case.pipeline import ABLATION_ALGORITHMS, PlanResult
from planner.trajectory.limits import compute_peaks

__all__ = ["REPORT_FILES", "csv_header", "report_dict", "write_outputs"]

#: Files every run writes (animation.html only when planner.viz.animation is importable).
REPORT_FILES = (
    "report.md",
    "report.json",
    "trajectory.csv",
    "figures/joints.png",
    "figures/ee_path.png",
    "figures/ablation.png",
    "figures/toppra.png",
)

_RAD2DEG = 180.0 / math.pi


def csv_header(n: int) -> list[str]:
    """``["t", "q1", ..., "qn", "qd1", ..., "qddd1", ..., "qdddn"]``."""
    cols = ["t"]
    for p in ("q", "qd", "qdd", "qddd"):
        cols += [f"{p}{j + 1}" for j in range(n)]
    return cols


def _f(x: float | None, nd: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}f}"


def _limit_ratios(res: PlanResult) -> dict[str, float | None]:
    """Max over the samples of trajectory.csv of |value| / limit, per limited quantity."""
    lim = res.case.limits
    s = res.samples
    out: dict[str, float | None] = {}
    for key, arr, limv in (
        ("velocity", s["qd"], lim.velocity),
        ("acceleration", s["qdd"], lim.acceleration),
        ("jerk", s["qddd"], lim.jerk),
    ):
        out[key] = None if limv is None else float(np.max(np.abs(arr) / limv))
    if lim.has_position:
        lo = lim.lower if lim.lower is not None else -np.inf
        up = lim.upper if lim.upper is not None else np.inf
        out["position_excess_rad"] = float(
            np.max(np.maximum(np.maximum(lo - s["q"], s["q"] - up), 0.0))
        )
    return out


def _knot_error(res: PlanResult) -> float:
    """Max |q(knot) - waypoint| over the four knots (rad)."""
    traj = res.trajectory
    q = traj.evaluate(traj.knots, 0)
    return float(np.max(np.abs(q - res.case.waypoints)))


def report_dict(res: PlanResult) -> dict[str, Any]:
    """The content of report.json (SI units)."""
    case = res.case
    ik = dict(case.ik) if case.ik else {}
    for k in ("max_position_error_m", "max_orientation_error_rad", "max_deviation_from_table8_rad"):
        ik.setdefault(k, None)
    tp = res.toppra
    toppra: dict[str, Any] = {
        "same_path_total_s": None,
        "spline_path_total_s": None,
        "acceleration_limits_rad_s2": None,
    }
    if tp:
        toppra = {
            "same_path_total_s": float(tp["same_path"].duration),
            "spline_path_total_s": float(tp["spline_path"].duration),
            "acceleration_limits_rad_s2": tp["acceleration_limits_rad_s2"],
            "velocity_limits_rad_s": tp["velocity_limits_rad_s"],
            "acceleration_source": tp["acceleration_source"],
            "same_path": tp["same_path"].summary(),
            "spline_path": tp["spline_path"].summary(),
            "plan": {
                "duration_s": float(res.trajectory.duration),
                "peak_velocity_rad_s": tp["plan_peak_velocity_rad_s"],
                "peak_acceleration_rad_s2": tp["plan_peak_acceleration_rad_s2"],
                "peak_jerk_rad_s3": tp["plan_peak_jerk_rad_s3"],
            },
        }
    abl = {k: v for k, v in res.ablation.items() if k != "curves"}
    for name in ABLATION_ALGORITHMS:
        if isinstance(abl.get(name), dict):
            abl[name] = dict(abl[name])
    lim = case.limits
    manual_total = float(res.manual["total_s"])
    plan_total = float(res.sync_coupled["total_s"])
    d: dict[str, Any] = {
        "robot": case.robot_name,
        "case": case.name,
        "limits_preset": case.limits_preset,
        "seed": res.seed,
        "algorithm": res.algorithm,
        "objective": res.objective,
        "max_fes": res.max_fes,
        "pop_size": res.pop_size,
        "plan": res.plan_name,
        "plan_total_s": plan_total,
        "reduction_vs_manual_percent": 100.0 * (manual_total - plan_total) / manual_total,
        "waypoints_rad": case.waypoints.tolist(),
        "ik": ik,
        "limits": {
            "velocity_rad_s": None if lim.velocity is None else lim.velocity.tolist(),
            "acceleration_rad_s2": None if lim.acceleration is None else lim.acceleration.tolist(),
            "jerk_rad_s3": None if lim.jerk is None else lim.jerk.tolist(),
            "lower_rad": None if lim.lower is None else lim.lower.tolist(),
            "upper_rad": None if lim.upper is None else lim.upper.tolist(),
            "box_s": [case.lower, case.upper],
        },
        "per_joint": {
            "durations_s": res.per_joint_durations.tolist(),
            "totals_s": res.per_joint_totals.tolist(),
            "reference_optimum_s": res.per_joint_reference.tolist(),
            "reference_durations_s": res.per_joint_reference_durations.tolist(),
            "gap_to_reference_s": (res.per_joint_totals - res.per_joint_reference).tolist(),
        },
        "synchronized_max": res.sync_max,
        "synchronized_coupled": res.sync_coupled,
        "manual": res.manual,
        "toppra": toppra,
        "ablation": abl,
        "checks": {
            "sample_step_s": float(np.max(np.diff(res.samples["t"]))),
            "samples": int(len(res.samples["t"])),
            "max_limit_ratio": _limit_ratios(res),
            "max_knot_error_rad": _knot_error(res),
        },
        "timings_s": {k: float(v) for k, v in res.timings.items()},
        "notes": list(case.notes),
    }
    if case.waypoints_paper_convention is not None:
        d["waypoints_paper_convention_rad"] = case.waypoints_paper_convention.tolist()
    if case.paper is not None:
        p = case.paper
        d["paper"] = {
            "table8_rad": p.table8_rad.tolist(),
            "table9": p.table9,
            "table10_s": p.table10_s.tolist(),
            "total_s": p.total_s,
            "manual_total_s": p.manual_total_s,
            "reduction_percent": p.reduction_percent,
        }
    return d


def _trajectory_csv(res: PlanResult) -> str:
    s = res.samples
    n = res.case.n
    data = np.column_stack([s["t"], s["q"], s["qd"], s["qdd"], s["qddd"]])
    buf = io.StringIO()
    buf.write(",".join(csv_header(n)) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.12g")
    return buf.getvalue()


# ------------------------------------------------------------------------------------------
# report.md
# ------------------------------------------------------------------------------------------
def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _paper_timing_ratio(res: PlanResult, durations: np.ndarray, j: int) -> float | None:
    """Peak |qd| / limit of joint j for a given timing (our waypoints)."""
    lim = res.case.limits
    if lim.velocity is None:
        return None
    pk = compute_peaks(res.case.waypoints[:, j], np.asarray(durations)[None, :], which=("qd",))
    return float(pk.qd[0, 0] / lim.velocity[j])


def _report_md(res: PlanResult, rd: dict[str, Any], command: str) -> str:
    case = res.case
    p = case.paper
    n = case.n
    L: list[str] = []
    L.append(f"# Planning report: {case.name}")
    L.append("")
    L.append(f"Command: `{command}`")
    L.append("")
    L.append(
        f"Robot `{case.robot_name}`, limits preset `{case.limits_preset}`, optimizer "
        f"`{res.algorithm}` ({res.max_fes} evaluations, population {res.pop_size}), objective "
        f"`{res.objective}`, seed {res.seed}. Units: rad, rad/s, rad/s^2, s."
    )
    lim = case.limits
    lim_txt = []
    if lim.velocity is not None:
        lim_txt.append(
            "velocity " + ", ".join(f"{v * _RAD2DEG:.4g}" for v in lim.velocity) + " deg/s"
        )
    if lim.acceleration is not None:
        lim_txt.append(
            "acceleration "
            + ", ".join(f"{v * _RAD2DEG:.4g}" for v in lim.acceleration)
            + " deg/s^2"
        )
    if lim.jerk is not None:
        lim_txt.append("jerk " + ", ".join(f"{v * _RAD2DEG:.4g}" for v in lim.jerk) + " deg/s^3")
    if lim.has_position:
        lim_txt.append("joint position ranges of the robot")
    L.append("")
    L.append(f"Limits: {'; '.join(lim_txt)}. Duration box [{case.lower}, {case.upper}] s.")
    if res.objective == "scaled":
        L.append("")
        L.append(
            "Objective `scaled`: every candidate (t1, t2, t3) is evaluated at its smallest "
            "feasible multiple k (t1, t2, t3): velocity, acceleration and jerk peaks of a 3-5-3 "
            "scale as 1/k, 1/k^2, 1/k^3 under a uniform time scaling, so k is known in closed "
            "form. It has the same minimiser as the paper's penalty formulation "
            "(`--objective penalty`), without the penalty cliff at the optimum (see the "
            "ablation section)."
        )
    for note in case.notes:
        L.append("")
        L.append(f"Note: {note}")

    # ---- IK / Table 8
    L.append("")
    L.append("## Waypoints and inverse kinematics" + (" (Table 8)" if p else ""))
    L.append("")
    W = case.waypoints
    Wp = case.waypoints_paper_convention if case.waypoints_paper_convention is not None else W
    header = ["point"] + [f"joint {j + 1}" for j in range(n)]
    rows = []
    for k in range(4):
        rows.append([f"P{k + 1} ours"] + [f"{v:.4f}" for v in Wp[k]])
        if p is not None:
            rows.append([f"P{k + 1} paper"] + [f"{v:.4f}" for v in p.table8_rad[k]])
    L.append(_md_table(header, rows))
    if case.waypoints_paper_convention is not None:
        L.append("")
        L.append("Planned in the ABB convention (mapped from the rows above):")
        L.append("")
        L.append(
            _md_table(header, [[f"P{k + 1} ABB"] + [f"{v:.4f}" for v in W[k]] for k in range(4)])
        )
    ik = rd["ik"]
    if case.ik:
        L.append("")
        dev8 = ik.get("max_deviation_from_table8_rad")
        txt = (
            f"IK ({ik.get('method', 'DLS')}): max position error "
            f"{ik['max_position_error_m']:.2e} m, max orientation error "
            f"{ik['max_orientation_error_rad']:.2e} rad"
        )
        if dev8 is not None:
            txt += f", max deviation from Table 8 {dev8:.2e} rad"
        if ik.get("opw_max_difference_rad") is not None:
            txt += (
                f"; the analytic OPW solution nearest the DLS one differs by "
                f"{ik['opw_max_difference_rad']:.2e} rad (OPW solutions per point: "
                f"{ik.get('opw_solutions_per_point')})"
            )
        L.append(txt + ".")
        if p is not None and ik.get("max_deviation_from_table7_m") is not None:
            L.append("")
            L.append(
                f"The targets are the full poses of `paper_case.toml` [poses] (FK of Table 8; the "
                f"paper gives positions only). Their positions differ from Table 7 by at most "
                f"{ik['max_deviation_from_table7_m'] * 1e3:.3f} mm: Table 7 is rounded to 0.1 mm."
            )
    else:
        L.append("")
        L.append("Joint-space waypoints: no IK needed.")

    # ---- per joint / Table 10
    L.append("")
    L.append("## Per-joint minimum times" + (" (Table 10)" if p else ""))
    L.append("")
    hdr = ["joint", "t1", "t2", "t3", "total", "reference optimum", "gap"]
    if p is not None:
        hdr += ["paper t1", "paper t2", "paper t3", "paper total", "ours - paper"]
    rows = []
    diffs = []
    for j in range(n):
        d = res.per_joint_durations[j]
        tot = float(d.sum())
        ref = float(res.per_joint_reference[j])
        row = (
            [str(j + 1)]
            + [f"{v:.4f}" for v in d]
            + [f"{tot:.4f}", f"{ref:.4f}", f"{tot - ref:.1e}"]
        )
        if p is not None and j < p.table10_s.shape[0]:
            pt = p.table10_s[j]
            row += [f"{v:.4f}" for v in pt] + [f"{pt.sum():.4f}", f"{tot - pt.sum():+.4f}"]
            diffs.append((j, tot - float(pt.sum()), pt))
        rows.append(row)
    L.append(_md_table(hdr, rows))
    if diffs:
        L.append("")
        for j, dd, pt in diffs:
            ratio = _paper_timing_ratio(res, pt, j)
            rtxt = "" if ratio is None else f" (its peak velocity is {ratio:.4f} x the limit)"
            if abs(dd) <= 1e-3:
                L.append(f"- Joint {j + 1}: ours agrees with the paper within 1 ms ({dd:+.4f} s).")
            elif dd < 0:
                if np.allclose(pt, case.lower):
                    why = "the paper's timing is the box minimum"
                elif ratio is not None and ratio > 0.999:
                    why = (
                        "the paper's timing is on the velocity limit" + rtxt + " but splits "
                        "the time less well over the three segments: the paper's optimizer "
                        "stopped near, not at, the optimum"
                    )
                else:
                    why = (
                        "the paper's timing is not on the velocity limit" + rtxt + ", so it "
                        "could simply be scaled down: the paper's optimizer stopped short"
                    )
                L.append(
                    f"- Joint {j + 1}: ours is {-dd:.4f} s shorter than the paper's; {why}. Our "
                    "value is within "
                    f"{abs(res.per_joint_totals[j] - res.per_joint_reference[j]):.1e} s of the "
                    "reference optimum."
                )
            else:
                L.append(
                    f"- Joint {j + 1}: ours is {dd:.4f} s LONGER than the paper's{rtxt}; "
                    "the paper's timing for this joint violates or touches the limit with our "
                    "waypoints."
                )
        jj = [j for j in range(n) if np.allclose(res.per_joint_durations[j], case.lower)]
        if jj:
            L.append(
                f"- Joints {', '.join(str(j + 1) for j in jj)} barely move: every segment sits at "
                f"the lower bound {case.lower} s of the box, as in the paper."
            )

    # ---- synchronisation
    L.append("")
    L.append("## Synchronisation, total time and the manual baseline")
    L.append("")
    sm, sc, man = res.sync_max, res.sync_coupled, res.manual
    hdr = ["timing", "t1", "t2", "t3", "total (s)", "feasible"]
    if p is not None:
        hdr.append("paper")
    rows = []
    for label, sd, paper_val in (
        ("max per segment (the paper's)", sm, p.total_s if p else None),
        ("coupled (the plan)", sc, None),
        (
            "coupled, reference optimum",
            {
                "durations_s": sc.get("reference_durations_s", [math.nan] * 3),
                "total_s": sc.get("reference_total_s", math.nan),
                "feasible": True,
            },
            None,
        ),
        ("manual", man, p.manual_total_s if p else None),
    ):
        r = (
            [label]
            + [f"{v:.4f}" for v in sd["durations_s"]]
            + [f"{sd['total_s']:.4f}", "yes" if sd["feasible"] else "NO"]
        )
        if p is not None:
            r.append("n/a" if paper_val is None else f"{paper_val:.2f}")
        rows.append(r)
    L.append(_md_table(hdr, rows))
    red = rd["reduction_vs_manual_percent"]
    red_max = 100.0 * (man["total_s"] - sm["total_s"]) / man["total_s"]
    L.append("")
    L.append(
        f"Reduction against the manual {man['total_s']:.2f} s: {red:.2f} % with the coupled plan, "
        f"{red_max:.2f} % with the max-synchronised timing"
        + (f" (paper: -{p.reduction_percent:.2f} %, {p.total_s:.2f} s)." if p else ".")
    )
    if not sm["feasible"]:
        L.append("")
        L.append(
            "The max-synchronised timing violates a limit for some joint (a longer segment can "
            "raise another joint's peak): it is not a valid plan; the coupled one is."
        )
    else:
        diff = sm["total_s"] - sc["total_s"]
        L.append("")
        if abs(diff) < 1e-6:
            rel = "the coupled optimum equals it (within 1e-6 s): one joint binds every segment"
        elif diff > 0:
            rel = f"the coupled optimum is {diff:.4f} s shorter"
        else:
            rel = (
                f"the coupled result of the optimizer is {-diff:.2e} s longer (optimizer "
                "tolerance; the coupled reference optimum is never longer)"
            )
        L.append(f"The max-synchronised timing passes the exact re-check for every joint; {rel}.")
    if p is not None:
        L.append("")
        L.append(
            f"The paper's 9.88 s is the max-synchronised sum of its Table 10 "
            f"({p.table10_s.max(axis=0).sum():.4f} s, joint 6 binding); ours is "
            f"{sm['total_s']:.4f} s ({sm['total_s'] - p.table10_s.max(axis=0).sum():+.4f} s): "
            "joint 6 is at its velocity limit in both."
        )
    chk = rd["checks"]
    L.append("")
    ratios = chk["max_limit_ratio"]
    parts = [
        f"{k} {v:.6f} x limit"
        for k, v in ratios.items()
        if v is not None and k != "position_excess_rad"
    ]
    if ratios.get("position_excess_rad") is not None:
        parts.append(f"position excess {ratios['position_excess_rad']:.2e} rad")
    L.append(
        f"Check of trajectory.csv ({chk['samples']} samples, step <= {chk['sample_step_s']:.4f} s, "
        f"knots included): max {', '.join(parts)}; waypoints hit at the knots to "
        f"{chk['max_knot_error_rad']:.1e} rad."
    )
    if res.toppra:
        pk_a = np.asarray(res.toppra["plan_peak_acceleration_rad_s2"])
        pk_j = np.asarray(res.toppra["plan_peak_jerk_rad_s3"])
        L.append("")
        L.append(
            "Peak acceleration of the plan per joint (rad/s^2): "
            + ", ".join(f"{v:.4g}" for v in pk_a)
            + "; peak jerk (rad/s^3): "
            + ", ".join(f"{v:.4g}" for v in pk_j)
            + ". The jerk is not zero at the ends (6 (x1 - x0)/t1^3 at t = 0), contrary to the "
            "paper's claim."
        )

    # ---- ablation
    L.append("")
    L.append("## Ablation" + (" (Table 9, Figure 8)" if p else ""))
    L.append("")
    ab = res.ablation
    if ab["runs"] > 0:
        L.append(
            f"Joint {ab['joint']}, {ab['runs']} runs each, {ab['max_fes']} evaluations, "
            f"population {ab['pop_size']}, objective `{ab['objective']}`; reference optimum "
            f"{ab['reference_optimum_s']:.6f} s. Values: the total time t1 + t2 + t3 of the "
            "best feasible timing of each run (s)."
        )
        L.append("")
        hdr = ["algorithm", "mean", "std", "best", "infeasible runs"]
        if p is not None:
            hdr += ["paper mean", "paper std", "paper best"]
        rows = []
        for name in ABLATION_ALGORITHMS:
            st = ab[name]
            std = st["std"]
            r = [
                name,
                _f(st["mean"], 6),
                f"{std:.2e}" if std is not None and std < 1e-4 else _f(std, 6),
                _f(st["best"], 6),
                str(st.get("infeasible_runs", 0)),
            ]
            if p is not None and name in p.table9:
                pt = p.table9[name]
                r += [f"{pt['mean']:.6f}", f"{pt['std']:.4f}", f"{pt['best']:.6f}"]
            elif p is not None:
                r += ["n/a"] * 3
            rows.append(r)
        L.append(_md_table(hdr, rows))
        L.append("")
        algs = ab.get("algorithms", {})
        if algs:
            L.append(
                "Rows: "
                + "; ".join(
                    f"{name} = `{v['algorithm']}`"
                    + (
                        " with " + ", ".join(f"{k}={o!r}" for k, o in v["options"].items())
                        if v["options"]
                        else " (defaults)"
                    )
                    for name, v in algs.items()
                )
                + ". TFHO's options are the paper's literal reading: absolute mutation steps in "
                "seconds, Eqs. 24/26 as printed (their scale passes through zero at 60 % of the "
                "budget) and, as Table 1 says, the mutants *added* to the population (the current "
                "individuals stay in the selection pool). 'TFHO (parents replaced)' drops that "
                "last point (the children pool alone is kept, as in FHO); 'TFHO (resolved "
                "defaults)' uses the defaults of docs/optimizers.md (relative steps, late-phase "
                "progress shifted to give 0.10 -> 0.05). PSO is not in the paper's Table 9: it is "
                "a labelled extra baseline."
            )
            L.append("")
        tf = ab["TFHO"]
        if p is not None and tf["mean"] is not None:
            ok = tf["mean"] <= 4.1331 and tf["std"] <= 0.0023
            L.append(
                f"TFHO: mean {tf['mean']:.6f} s, std {tf['std']:.2e} s "
                + (
                    "(within the paper's 4.133064 s / 0.0023 s)."
                    if ok
                    else "(NOT within the paper's 4.133064 s / 0.0023 s)."
                )
            )
            L.append("")
        speed = [
            f"{name} {ab[name]['evaluations_to_optimum']:.0f}"
            for name in ABLATION_ALGORITHMS
            if ab[name].get("evaluations_to_optimum") is not None
        ]
        if speed:
            L.append(
                "Median evaluations until a run is within 1e-6 s of the reference optimum: "
                + ", ".join(speed)
                + "."
            )
            L.append("")
        ref = ab["reference_optimum_s"]
        gaps = {
            name: ab[name]["mean"] - ref
            for name in ABLATION_ALGORITHMS
            if ab[name].get("mean") is not None
        }
        all_there = bool(gaps) and max(gaps.values()) < 1e-6
        if all_there:
            L.append(
                "Every variant reaches the reference optimum (mean gaps "
                + ", ".join(f"{k} {v:.1e} s" for k, v in gaps.items())
                + "), so this ablation does not separate them."
            )
        else:
            L.append(
                "Mean gaps to the reference optimum: "
                + ", ".join(f"{k} {v:.4f} s" for k, v in gaps.items())
                + "."
            )
        better = [
            name
            for name in gaps
            if name not in ("FHO", "Tent-FHO", "TFHO")
            and tf["mean"] is not None
            and gaps[name] < tf["mean"] - ref - 1e-9
        ]
        if better:
            L.append("")
            L.append(
                "Not every claim holds: "
                + ", ".join(
                    f"{n} (mean {ab[n]['mean']:.6f} s, std {ab[n]['std']:.2e} s)" for n in better
                )
                + f" beats TFHO (mean {tf['mean']:.6f} s) on this problem."
            )
        fho_m, tent_m = ab["FHO"]["mean"], ab["Tent-FHO"]["mean"]
        if fho_m is not None and tent_m is not None:
            L.append("")
            verdict = (
                "does not help here"
                if tent_m > fho_m + 1e-9
                else f"improves the mean by {fho_m - tent_m:.4f} s here"
            )
            L.append(
                f"The Tent start alone {verdict}: Tent-FHO mean {tent_m:.6f} s against FHO "
                f"{fho_m:.6f} s (the paper: 4.407 s -> 4.306 s, 0.101 s); the spread over runs "
                "is of the same size, so other seeds can reverse the order."
            )
        if p is not None and ab["FHO"]["mean"] is not None:
            L.append("")
            L.append(
                f"Our FHO (mean {ab['FHO']['mean']:.6f} s, std {ab['FHO']['std']:.4f} s) is far "
                f"closer to the optimum than the paper's FHO row ({p.table9['FHO']['mean']:.6f} "
                f"s, std {p.table9['FHO']['std']:.4f} s); the paper's FHO code and settings for "
                "this problem are not published, so that row cannot be traced."
            )
        if ab["objective"] == "penalty":
            L.append("")
            L.append(
                "Penalty objective (the paper's procedure): the optimum lies on the velocity "
                "limit and every infeasible neighbour costs > 1000 s, so a run's result is how "
                "close it gets to that boundary. Steps of a fixed fraction of the box (the "
                "resolved TFHO defaults: 0.05-0.15 x 3.9 s) are too coarse to settle there; the "
                "literal schedule with absolute steps shrinks them to zero late in the run. "
                "With `--ablation-objective scaled` every variant reaches the reference "
                "optimum (docs/reproduction.md)."
            )
        if p is not None:
            L.append("")
            L.append(
                f"The paper's best TFHO value {p.table9['TFHO']['best']:.6f} s is "
                f"{p.table9['TFHO']['best'] - ab['reference_optimum_s']:+.6f} s from our "
                "reference optimum: close, so the waypoints and the limit are the same problem."
            )
    else:
        L.append("Skipped (`--runs 0`).")

    # ---- TOPP-RA
    if res.toppra:
        tp = res.toppra
        L.append("")
        L.append("## TOPP-RA reference")
        L.append("")
        L.append(
            f"toppra 0.6.10, Interpolation discretisation, ParametrizeConstAccel; velocity "
            f"limits as above; acceleration limits = {tp['acceleration_source']}: "
            + ", ".join(f"{v:.4g}" for v in tp["acceleration_limits_rad_s2"])
            + " rad/s^2. The paper has no TOPP-RA comparison."
        )
        L.append("")
        rows = []
        plan_pk = (
            np.asarray(tp["plan_peak_velocity_rad_s"]),
            np.asarray(tp["plan_peak_acceleration_rad_s2"]),
            np.asarray(tp["plan_peak_jerk_rad_s3"]),
        )
        rows.append(
            [
                "3-5-3 plan (coupled)",
                f"{res.trajectory.duration:.4f}",
                f"{plan_pk[0].max():.4f}",
                f"{plan_pk[1].max():.4f}",
                f"{plan_pk[2].max():.4g}",
            ]
        )
        for label, r in (
            ("TOPP-RA, same path", tp["same_path"]),
            ("TOPP-RA, cubic spline", tp["spline_path"]),
        ):
            rows.append(
                [
                    label,
                    f"{r.duration:.4f}",
                    f"{r.peak_velocity.max():.4f}",
                    f"{r.peak_acceleration.max():.4f}",
                    f"{r.peak_jerk.max():.4g}",
                ]
            )
        L.append(
            _md_table(
                [
                    "trajectory",
                    "duration (s)",
                    "max peak velocity",
                    "max peak acceleration",
                    "max peak jerk",
                ],
                rows,
            )
        )
        sp = tp["same_path"]
        L.append("")
        L.append(
            f"Retiming the plan's own path is {res.trajectory.duration - sp.duration:.3f} s "
            f"({100 * (1 - sp.duration / res.trajectory.duration):.1f} %) faster than the "
            "3-5-3 timing under the same velocity and acceleration limits: the fair lower bound "
            "for that path. The price is smoothness: the constant-acceleration parametrisation "
            f"jumps in acceleration at grid points (largest jump {sp.max_acceleration_jump:.3g} "
            "rad/s^2; jerk unbounded), whereas the 3-5-3 plan has continuous acceleration. The "
            "reported TOPP-RA jerk is inside the grid intervals only. The cubic spline is a "
            "different path through the same waypoints. Samples were checked against the limits "
            f"(tolerance 1 %): same path {sp.velocity_ratio:.4f} / {sp.acceleration_ratio:.4f}, "
            f"spline {tp['spline_path'].velocity_ratio:.4f} / "
            f"{tp['spline_path'].acceleration_ratio:.4f} x the velocity / acceleration limit."
        )

    # ---- timings
    L.append("")
    L.append("## Timings (s)")
    L.append("")
    L.append(_md_table(["phase", "seconds"], [[k, f"{v:.3f}"] for k, v in rd["timings_s"].items()]))
    L.append("")
    return "\n".join(L)


# ------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------
def _figures(res: PlanResult, folder: Path, ablation: bool) -> None:
    """The ablation figure (``ablation=True``) or the three others."""
    s = res.samples
    case = res.case
    fig_dir = folder / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    vel = case.limits.velocity
    if ablation:
        ab = res.ablation
        figures.plot_ablation(
            fig_dir / "ablation.png",
            ab.get("curves", {}),
            ab["max_fes"],
            reference=ab.get("reference_optimum_s"),
            title=f"Ablation on joint {ab['joint']} ({ab['runs']} runs, objective "
            f"{ab['objective']})",
        )
        return
    figures.plot_joints(
        fig_dir / "joints.png",
        s["t"],
        s["q"],
        s["qd"],
        s["qdd"],
        res.trajectory.knots,
        title=f"{case.name}: joint trajectories ({res.plan_name}, {res.trajectory.duration:.3f} s)",
        velocity_limits=vel,
    )
    figures.plot_ee_path(
        fig_dir / "ee_path.png",
        s["ee"],
        s["ee_knots"],
        title=f"{case.name}: end-effector path",
        targets=case.targets,
    )
    profiles = {"3-5-3 plan": (s["t"], s["qd"])}
    if res.toppra:
        for label, key in (
            ("TOPP-RA same path", "same_path"),
            ("TOPP-RA cubic spline", "spline_path"),
        ):
            r = res.toppra[key]
            profiles[f"{label} ({r.duration:.2f} s)"] = (r.times, r.qd)
    figures.plot_toppra(
        fig_dir / "toppra.png",
        profiles,
        vel if vel is not None else np.full(case.n, np.inf),
        title="Joint velocities: 3-5-3 plan vs TOPP-RA",
    )


def write_outputs(
    res: PlanResult,
    out_dir: str | Path,
    command: str = "",
    animation: bool = True,
    progress: Any = None,
) -> dict[str, Any]:
    """Write every output of ``res`` into ``out_dir`` atomically; return report.json's dict.

    ``animation``: also write ``animation.html`` through :mod:`planner.viz.animation` (skipped,
    with a note in the report, when that module is missing). A deferred ablation
    (``plan_case(..., defer_ablation=True)``) is waited for after the other files are made, so
    that writing overlaps it; ``progress`` is its progress callback.
    """
    t0 = time.perf_counter()
    try:
        with atomic_dir(out_dir) as tmp:
            tmp = Path(tmp)
            (tmp / "trajectory.csv").write_text(_trajectory_csv(res), encoding="utf-8")
            _figures(res, tmp, ablation=False)
            if animation:
                try:
                    from planner.viz.animation import write_animation
                except ImportError as exc:
                    res.case.notes.append(f"animation.html not written: {exc}")
                else:
                    s = res.samples
                    write_animation(
                        res.case.robot,
                        s["t"],
                        s["q"],
                        tmp / "animation.html",
                        waypoints=res.case.waypoints,
                    )
            t_wait = time.perf_counter()
            res.finish_ablation(progress)
            t_wait = time.perf_counter() - t_wait
            _figures(res, tmp, ablation=True)
            res.timings["write"] = time.perf_counter() - t0 - t_wait
            rd = report_dict(res)
            (tmp / "report.json").write_text(json.dumps(rd, indent=2) + "\n", encoding="utf-8")
            (tmp / "report.md").write_text(_report_md(res, rd, command), encoding="utf-8")
            _make_readable(tmp)
    finally:
        res.close()
    return rd


def _make_readable(folder: Path) -> None:
    """Give the folder and its files the usual modes (temporary files are created 0600)."""
    folder.chmod(0o755)
    for p in folder.rglob("*"):
        p.chmod(0o755 if p.is_dir() else 0o644)
