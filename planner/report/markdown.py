"""``report.md``: one function per section, each fed by the typed results (and, for the paper's
case, by the paper's own numbers from ``paper_case.toml``; nothing of the paper is typed in here).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from planner.case.ablation import ABLATION_ALGORITHMS, TABLE9_ROWS
from planner.case.results import PlanResult, TimingCheck
from planner.families import POLYNOMIAL
from planner.report.captions import FIGURE_CAPTIONS, figure_md
from planner.report.dynamics_md import section_closed_loop, section_energy, section_torque
from planner.report.route import section_route
from planner.trajectory.piecewise import compute_peaks, family_name

__all__ = ["SECTIONS", "md_table", "report_md"]

_RAD2DEG = 180.0 / math.pi
#: Segment columns shown in a table before the durations are folded into one cell.
MAX_SEGMENT_COLUMNS = 6


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _f(x: float | None, nd: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}f}"


def _seg_header(n_seg: int) -> list[str]:
    if n_seg <= MAX_SEGMENT_COLUMNS:
        return [f"t{i + 1}" for i in range(n_seg)]
    return ["durations (s)"]


def _seg_cells(d: Sequence[float]) -> list[str]:
    if len(d) <= MAX_SEGMENT_COLUMNS:
        return [f"{v:.4f}" for v in d]
    return [", ".join(f"{v:.3f}" for v in d)]


def _durations_text(d: Sequence[float]) -> str:
    return " + ".join(f"{v:.4f}" for v in d)


# ------------------------------------------------------------------------------------------
# Sections
# ------------------------------------------------------------------------------------------
def section_header(res: PlanResult, rd: dict[str, Any], command: str) -> list[str]:
    """Title, command, settings, limits, notes."""
    case = res.case
    L = [f"# Planning report: {case.name}", "", f"Command: `{command}`", ""]
    L.append(
        f"Robot `{case.robot_name}`, limits preset `{case.limits_preset}`, {case.n_points} "
        f"waypoints, optimizer `{res.algorithm}` ({res.max_fes} evaluations, population "
        f"{res.pop_size}), objective `{res.objective}`, seed {res.seed}. Units: rad, rad/s, "
        "rad/s^2, s."
    )
    lim = case.limits
    parts = []
    for arr, label, unit in (
        (lim.velocity, "velocity", "deg/s"),
        (lim.acceleration, "acceleration", "deg/s^2"),
        (lim.jerk, "jerk", "deg/s^3"),
    ):
        if arr is not None:
            parts.append(f"{label} " + ", ".join(f"{v * _RAD2DEG:.4g}" for v in arr) + f" {unit}")
    if lim.has_position:
        parts.append("joint position ranges of the robot")
    b = case.bounds
    box = (
        f"[{b[0, 0]:g}, {b[0, 1]:g}] s"
        if np.all(b == b[0])
        else "[" + ", ".join(f"[{lo:g}, {hi:.4g}]" for lo, hi in b) + "] s per segment"
    )
    L += ["", f"Limits: {'; '.join(parts)}. Duration box {box}."]
    if res.objective == "scaled":
        L += [
            "",
            "Objective `scaled`: every candidate timing is evaluated at its smallest feasible "
            "multiple k (t1, ..., tN-1): velocity, acceleration and jerk peaks scale as 1/k, "
            "1/k^2, 1/k^3 under a uniform time scaling, so k is known in closed form. It has the "
            "same minimiser as the paper's penalty formulation (`--objective penalty`), without "
            "the penalty cliff at the optimum "
            + ("(see the ablation section)." if res.ablation.rows else
               "(`--runs 30` measures both in an optimizer ablation)."),
        ]
    for note in list(case.notes) + list(res.notes):
        L += ["", f"Note: {note}"]
    return L


def section_plan(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Which family planned, why, and how long the plan is."""
    L = ["", "## The plan", ""]
    fam = res.family if res.family != POLYNOMIAL.name else family_name(res.case.n_points)
    L.append(
        f"**{fam} plan, {res.plan_total_s:.4f} s** (`report.json` -> `plan` = "
        f"`{res.plan_name}`; trajectory.csv, the figures and animation.html show it). Why: "
        f"{res.method_reason}."
    )
    jl = res.jerk_limited
    if jl is not None:
        stop = res.ruckig_stop.total_s if res.ruckig_stop is not None else jl.stop_total_s
        poly = float(res.poly_trajectory.duration)
        L += [
            "",
            f"Jerk-limited family (ruckig segments between waypoint states, the inner knots' "
            f"velocities and accelerations searched by `{jl.algorithm}` and polished): "
            f"{jl.total_s:.4f} s = {jl.total_s / poly:.3f} x the {family_name(res.case.n_points)} "
            f"plan ({poly:.4f} s) and {jl.total_s / stop:.3f} x ruckig stopping at every "
            f"waypoint ({stop:.4f} s); found by {jl.stage} in {jl.compute_s:.2f} s "
            f"({jl.nfev} chains, {jl.segments} ruckig segments). Its limits: "
            f"{res.jerk_limits_source}.",
            "",
            "Starts tried: "
            + ", ".join(f"{st.name} {_f(st.total_s, 4)} s" for st in jl.starts)
            + ".",
        ]
        for note in jl.notes:
            L += ["", f"Note: {note}"]
    L += figure_md("joints.png") + figure_md("ee_path.png")
    return L


def section_ik(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Waypoints and inverse kinematics (Table 8 for the paper's case)."""
    case = res.case
    p = case.paper
    n = case.n
    L = ["", "## Waypoints and inverse kinematics" + (" (Table 8)" if p else ""), ""]
    W = case.waypoints
    Wp = case.waypoints_paper_convention if case.waypoints_paper_convention is not None else W
    header = ["point"] + [f"joint {j + 1}" for j in range(n)]
    rows = []
    for k in range(W.shape[0]):
        rows.append([f"P{k + 1} ours"] + [f"{v:.4f}" for v in Wp[k]])
        if p is not None and k < p.table8_rad.shape[0]:
            rows.append([f"P{k + 1} paper"] + [f"{v:.4f}" for v in p.table8_rad[k]])
    L.append(md_table(header, rows))
    if case.waypoints_paper_convention is not None:
        L += ["", "Planned in the ABB convention (mapped from the rows above):", ""]
        L.append(
            md_table(
                header,
                [[f"P{k + 1} ABB"] + [f"{v:.4f}" for v in W[k]] for k in range(W.shape[0])],
            )
        )
    ik = case.ik
    L.append("")
    if ik is None:
        L.append("Joint-space waypoints: no IK needed.")
        return L
    txt = (
        f"IK ({ik.method}): max position error {ik.max_position_error_m:.2e} m, max "
        f"orientation error {ik.max_orientation_error_rad:.2e} rad"
    )
    if ik.max_deviation_from_table8_rad is not None:
        txt += f", max deviation from Table 8 {ik.max_deviation_from_table8_rad:.2e} rad"
    if ik.opw_max_difference_rad is not None:
        txt += (
            f"; the analytic OPW solution nearest the DLS one differs by "
            f"{ik.opw_max_difference_rad:.2e} rad (OPW solutions per point: "
            f"{list(ik.opw_solutions_per_point or ())})"
        )
    L.append(txt + ".")
    if p is not None and ik.max_deviation_from_table7_m is not None:
        L += [
            "",
            f"The targets are the full poses of `paper_case.toml` [poses] (FK of Table 8; the "
            f"paper gives positions only). Their positions differ from Table 7 by at most "
            f"{ik.max_deviation_from_table7_m * 1e3:.3f} mm: Table 7 is rounded to 0.1 mm.",
        ]
    return L


def _paper_timing_ratio(res: PlanResult, durations: np.ndarray, j: int) -> float | None:
    """Peak |qd| / limit of joint j for a given (paper) timing on our waypoints."""
    lim = res.case.limits
    if lim.velocity is None or res.case.n_points != 4:
        return None
    pk = compute_peaks(res.case.waypoints[:, j], np.asarray(durations)[None, :], which=("qd",))
    return float(pk.qd[0, 0] / lim.velocity[j])


def section_per_joint(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Per-joint minimum times (Table 10 for the paper's case)."""
    case = res.case
    p = case.paper
    pj = res.per_joint
    if pj is None:
        return []
    n_seg = case.n_points - 1
    L = ["", "## Per-joint minimum times" + (" (Table 10)" if p else ""), ""]
    hdr = ["joint"] + _seg_header(n_seg) + ["total", "reference optimum", "gap"]
    use_paper = p is not None and p.table10_s.shape[1] == n_seg
    if use_paper:
        hdr += [f"paper t{i + 1}" for i in range(n_seg)] + ["paper total", "ours - paper"]
    rows, diffs = [], []
    for j in range(case.n):
        d = pj.durations[j]
        tot = float(d.sum())
        ref = float(pj.reference_totals[j])
        row = [str(j + 1)] + _seg_cells(d) + [f"{tot:.4f}", f"{ref:.4f}", f"{tot - ref:.1e}"]
        if use_paper and j < p.table10_s.shape[0]:
            pt = p.table10_s[j]
            row += [f"{v:.4f}" for v in pt] + [f"{pt.sum():.4f}", f"{tot - pt.sum():+.4f}"]
            diffs.append((j, tot - float(pt.sum()), pt))
        rows.append(row)
    L.append(md_table(hdr, rows))
    if diffs:
        L.append("")
        for j, dd, pt in diffs:
            L.append(_paper_joint_sentence(res, j, dd, pt))
    jj = [j for j in range(case.n) if np.allclose(pj.durations[j], case.bounds[:, 0])]
    if jj:
        L.append(
            f"- Joints {', '.join(str(j + 1) for j in jj)} barely move: every segment sits at "
            f"the lower bound of the box" + (", as in the paper." if p else ".")
        )
    return L


def _paper_joint_sentence(res: PlanResult, j: int, dd: float, pt: np.ndarray) -> str:
    case = res.case
    ratio = _paper_timing_ratio(res, pt, j)
    rtxt = "" if ratio is None else f" (its peak velocity is {ratio:.4f} x the limit)"
    if abs(dd) <= 1e-3:
        return f"- Joint {j + 1}: ours agrees with the paper within 1 ms ({dd:+.4f} s)."
    if dd < 0:
        if np.allclose(pt, case.lower):
            why = "the paper's timing is the box minimum"
        elif ratio is not None and ratio > 0.999:
            why = (
                "the paper's timing is on the velocity limit" + rtxt + " but splits the time "
                "less well over the three segments: the paper's optimizer stopped near, not at, "
                "the optimum"
            )
        else:
            why = (
                "the paper's timing is not on the velocity limit" + rtxt + ", so it could simply "
                "be scaled down: the paper's optimizer stopped short"
            )
        gap = abs(res.per_joint.totals[j] - res.per_joint.reference_totals[j])
        return (
            f"- Joint {j + 1}: ours is {-dd:.4f} s shorter than the paper's; {why}. Our value "
            f"is within {gap:.1e} s of the reference optimum."
        )
    return (
        f"- Joint {j + 1}: ours is {dd:.4f} s LONGER than the paper's{rtxt}; the paper's timing "
        "for this joint violates or touches the limit with our waypoints."
    )


def section_sync(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Synchronisation, the plan's total time, the manual baseline and the sample check."""
    case = res.case
    p = case.paper
    n_seg = case.n_points - 1
    sm, sc, man = res.sync_max, res.coupled, res.manual
    title = "Synchronisation, total time and the manual baseline"
    if man is None:
        title = "Synchronisation and total time"
    L = ["", f"## {title}", ""]
    hdr = ["timing"] + _seg_header(n_seg) + ["total (s)", "feasible"]
    if p is not None:
        hdr.append("paper")
    ref = TimingCheck(
        durations=sc.reference_durations if sc.reference_durations is not None else np.full(
            n_seg, math.nan
        ),
        total_s=sc.reference_total_s if sc.reference_total_s is not None else math.nan,
        feasible=True,
    )
    rows = []
    for label, tc, paper_val in (
        ("max per segment (the paper's)", sm, p.total_s if p else None),
        ("coupled (the polynomial plan)", sc, None),
        ("coupled, reference optimum", ref, None),
        ("manual", man, p.manual_total_s if p else None),
    ):
        if tc is None:  # no per-joint phase: no max-synchronisation
            continue
        r = [label] + _seg_cells(tc.durations) + [
            f"{tc.total_s:.4f}",
            "yes" if tc.feasible else "NO",
        ]
        if p is not None:
            r.append("n/a" if paper_val is None else f"{paper_val:.2f}")
        rows.append(r)
    L.append(md_table(hdr, rows))
    L += [
        "",
        f"The plan's timing comes from: {sc.planned_by} (the optimizer's own best "
        f"{_f(sc.optimizer_total_s, 6)} s; the reference solver's {_f(sc.reference_total_s, 6)} "
        f"s; the plan {sc.total_s:.6f} s, gap {sc.gap_to_reference_s:+.1e} s).",
    ]
    red = rd["reduction_vs_manual_percent"]
    if man is not None:
        red_max = None if sm is None else 100.0 * (man.total_s - sm.total_s) / man.total_s
        # the paper gives the change of total time (negative: shorter); we give the reduction
        paper_txt = (
            f" (the paper: {p.reduction_percent:.2f} % shorter, {p.total_s:.2f} s)." if p else "."
        )
        L += [
            "",
            f"Reduction against the manual {man.total_s:.2f} s: {red:.2f} % shorter with the plan"
            + ("" if red_max is None else f", {red_max:.2f} % with the max-synchronised timing")
            + paper_txt,
        ]
    L.append("")
    if sm is None:
        L.append(
            "No per-joint phase (a task file; `--per-joint` adds it): the coupled problem is "
            "solved directly, which is never slower than the paper's max-synchronisation."
        )
    elif not sm.feasible:
        L.append(
            "The max-synchronised timing violates a limit for some joint (a longer segment can "
            "raise another joint's peak): it is not a valid plan; the coupled one is."
        )
    else:
        diff = sm.total_s - sc.total_s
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
    if sc.binding:
        L += ["", "Binding at the plan: " + "; ".join(sc.binding) + "."]
    if p is not None and sm is not None and p.table10_s.shape[1] == n_seg:
        mx = float(p.table10_s.max(axis=0).sum())
        L += [
            "",
            f"The paper's {p.total_s:.2f} s is the max-synchronised sum of its Table 10 "
            f"({mx:.4f} s, joint {int(np.argmax(p.table10_s.sum(axis=1))) + 1} binding); ours is "
            f"{sm.total_s:.4f} s ({sm.total_s - mx:+.4f} s).",
        ]
    chk = rd["checks"]
    ratios = chk["max_limit_ratio"]
    parts = [
        f"{k} {v:.6f} x limit"
        for k, v in ratios.items()
        if v is not None and k != "position_excess_rad"
    ]
    if ratios.get("position_excess_rad") is not None:
        parts.append(f"position excess {ratios['position_excess_rad']:.2e} rad")
    L += [
        "",
        f"Check of trajectory.csv ({chk['samples']} samples, step <= {chk['sample_step_s']:.4f} "
        f"s, knots included): max {', '.join(parts)}; waypoints hit at the knots to "
        f"{chk['max_knot_error_rad']:.1e} rad.",
    ]
    if sc.peak_acceleration is not None and sc.peak_jerk is not None:
        L += [
            "",
            "Peak acceleration of the plan per joint (rad/s^2): "
            + ", ".join(f"{v:.4g}" for v in sc.peak_acceleration)
            + "; peak jerk (rad/s^3): "
            + ", ".join(f"{v:.4g}" for v in sc.peak_jerk)
            + ". The jerk is not zero at the ends (6 (x1 - x0)/t1^3 at t = 0), contrary to the "
            "paper's claim.",
        ]
    return L


def section_ablation(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """The optimizer ablation (Table 9, Figure 8 for the paper's case)."""
    p = res.case.paper
    ab = res.ablation
    L = ["", "## Ablation" + (" (Table 9, Figure 8)" if p else ""), ""]
    if not ab.rows:
        L.append(
            "Skipped (`--runs 0`)."
            if p is not None
            else "Not run: the optimizer ablation is the paper's study (`--runs 30` adds it)."
        )
        return L
    ref = ab.reference_optimum_s
    L += [
        f"Joint {ab.joint}, {ab.runs} runs each, {ab.max_fes} evaluations, population "
        f"{ab.pop_size}, objective `{ab.objective}`; reference optimum {_f(ref, 6)} s. Values: "
        "the total time of the best feasible timing of each run (s).",
    ]
    L += figure_md("ablation.png") + [""]
    hdr = ["algorithm", "mean", "std", "best", "infeasible runs"]
    if p is not None:
        hdr += ["paper mean", "paper std", "paper best"]
    rows = []
    for name in ABLATION_ALGORITHMS:
        st = ab.rows[name]
        std = st.std
        r = [
            name,
            _f(st.mean, 6),
            f"{std:.2e}" if std is not None and std < 1e-4 else _f(std, 6),
            _f(st.best, 6),
            str(st.infeasible_runs),
        ]
        if p is not None and name in p.table9:
            pt = p.table9[name]
            r += [f"{pt['mean']:.6f}", f"{pt['std']:.4f}", f"{pt['best']:.6f}"]
        elif p is not None:
            r += ["n/a"] * 3
        rows.append(r)
    L.append(md_table(hdr, rows))
    L += [
        "",
        "Rows: "
        + "; ".join(
            f"{name} = `{row.algorithm}`"
            + (
                " with " + ", ".join(f"{k}={o!r}" for k, o in row.options.items())
                if row.options
                else " (defaults)"
            )
            for name, row in ab.rows.items()
        )
        + ". TFHO's options are the paper's literal reading: absolute mutation steps in "
        "seconds, Eqs. 24/26 as printed (their scale passes through zero at 60 % of the budget) "
        "and, as Table 1 says, the mutants *added* to the population (the current individuals "
        "stay in the selection pool). 'TFHO (parents replaced)' drops that last point (the "
        "children pool alone is kept, as in FHO); 'TFHO (resolved defaults)' uses the defaults "
        "of docs/optimizers.md (relative steps, late-phase progress shifted to give 0.10 -> "
        "0.05). PSO is not in the paper's Table 9: it is a labelled extra baseline.",
        "",
    ]
    tf = ab.rows["TFHO"]
    if p is not None and tf.mean is not None and "TFHO" in p.table9:
        pm, ps = p.table9["TFHO"]["mean"], p.table9["TFHO"]["std"]
        ok = tf.mean <= pm and tf.std is not None and tf.std <= ps
        L += [
            f"TFHO: mean {tf.mean:.6f} s, std {tf.std:.2e} s "
            + ("(within" if ok else "(NOT within")
            + f" the paper's {pm:.6f} s / {ps:.4f} s).",
            "",
        ]
    speed = [
        f"{name} {ab.rows[name].evaluations_to_optimum:.0f}"
        for name in ABLATION_ALGORITHMS
        if ab.rows[name].evaluations_to_optimum is not None
    ]
    if speed:
        L += [
            f"Median evaluations until a run is within {ab.reach_tolerance_s:g} s of the "
            "reference optimum: " + ", ".join(speed) + ".",
            "",
        ]
    if ref is None:
        return L
    gaps = {
        name: ab.rows[name].mean - ref
        for name in ABLATION_ALGORITHMS
        if ab.rows[name].mean is not None
    }
    if gaps and max(gaps.values()) < 1e-6:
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
        if name not in TABLE9_ROWS and tf.mean is not None and gaps[name] < tf.mean - ref - 1e-9
    ]
    if better:
        L += [
            "",
            "Not every claim holds: "
            + ", ".join(
                f"{m} (mean {ab.rows[m].mean:.6f} s, std {ab.rows[m].std:.2e} s)" for m in better
            )
            + f" beats TFHO (mean {tf.mean:.6f} s) on this problem.",
        ]
    fho_m, tent_m = ab.rows["FHO"].mean, ab.rows["Tent-FHO"].mean
    if fho_m is not None and tent_m is not None:
        verdict = (
            "does not help here"
            if tent_m > fho_m + 1e-9
            else f"improves the mean by {fho_m - tent_m:.4f} s here"
        )
        paper_txt = ""
        if p is not None and "FHO" in p.table9 and "Tent-FHO" in p.table9:
            a, b = p.table9["FHO"]["mean"], p.table9["Tent-FHO"]["mean"]
            paper_txt = f" (the paper: {a:.3f} s -> {b:.3f} s, {a - b:.3f} s)"
        L += [
            "",
            f"The Tent start alone {verdict}: Tent-FHO mean {tent_m:.6f} s against FHO "
            f"{fho_m:.6f} s{paper_txt}; the spread over runs is of the same size, so other seeds "
            "can reverse the order.",
        ]
    if p is not None and fho_m is not None and "FHO" in p.table9:
        L += [
            "",
            f"Our FHO (mean {fho_m:.6f} s, std {ab.rows['FHO'].std:.4f} s) is far closer to the "
            f"optimum than the paper's FHO row ({p.table9['FHO']['mean']:.6f} s, std "
            f"{p.table9['FHO']['std']:.4f} s); the paper's FHO code and settings for this problem "
            "are not published, so that row cannot be traced.",
        ]
    if ab.objective == "penalty":
        L += [
            "",
            "Penalty objective (the paper's procedure): the optimum lies on the velocity limit "
            "and every infeasible neighbour costs > 1000 s, so a run's result is how close it "
            "gets to that boundary. Steps of a fixed fraction of the box (the resolved TFHO "
            "defaults: 0.05-0.15 x 3.9 s) are too coarse to settle there; the literal schedule "
            "with absolute steps shrinks them to zero late in the run. With "
            "`--ablation-objective scaled` every variant reaches the reference optimum "
            "(docs/reproduction.md).",
        ]
    if p is not None and "TFHO" in p.table9:
        L += [
            "",
            f"The paper's best TFHO value {p.table9['TFHO']['best']:.6f} s is "
            f"{p.table9['TFHO']['best'] - ref:+.6f} s from our reference optimum: close, so the "
            "waypoints and the limit are the same problem.",
        ]
    return L


def section_toppra(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """The TOPP-RA reference."""
    tp = res.toppra
    if tp is None:
        return []
    L = ["", "## TOPP-RA reference", ""]
    L.append(
        "toppra 0.6.10, Interpolation discretisation, ParametrizeConstAccel; velocity limits as "
        f"above; acceleration limits = {tp.acceleration_source}: "
        + ", ".join(f"{v:.4g}" for v in tp.acceleration_limits)
        + " rad/s^2. The paper has no TOPP-RA comparison."
    )
    for note in tp.notes:
        L += ["", f"Note: {note}"]
    L.append("")
    rows = [
        [
            f"{rd['comparison'][0]['label']} (coupled)" if rd.get("comparison") else "plan",
            f"{res.poly_trajectory.duration:.4f}",
            f"{tp.plan_peak_velocity.max():.4f}",
            f"{tp.plan_peak_acceleration.max():.4f}",
            f"{tp.plan_peak_jerk.max():.4g}",
        ]
    ]
    for label, r in (
        ("TOPP-RA, same path", tp.same_path),
        ("TOPP-RA, cubic spline", tp.spline_path),
    ):
        if r is None:
            continue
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
        md_table(
            ["trajectory", "duration (s)", "max peak velocity", "max peak acceleration",
             "max peak jerk"],
            rows,
        )
    )  # fmt: skip
    sp = tp.same_path
    if sp is not None:
        dur = res.poly_trajectory.duration
        spl = tp.spline_path
        spline_txt = (
            ""
            if spl is None
            else f", spline {spl.velocity_ratio:.4f} / {spl.acceleration_ratio:.4f}"
        )
        L += [
            "",
            f"Retiming the plan's own path is {dur - sp.duration:.3f} s "
            f"({100 * (1 - sp.duration / dur):.1f} %) faster than the polynomial timing under the "
            "same velocity and acceleration limits: the fair lower bound for that path. The "
            "price is smoothness: the constant-acceleration parametrisation jumps in acceleration "
            f"at grid points (largest jump {sp.max_acceleration_jump:.3g} rad/s^2; jerk "
            "unbounded), whereas the polynomial plan has continuous acceleration. The reported "
            "TOPP-RA jerk is inside the grid intervals only. The cubic spline is a different "
            "path through the same waypoints. Samples were checked against the limits "
            f"(tolerance 1 %): same path {sp.velocity_ratio:.4f} / {sp.acceleration_ratio:.4f}"
            f"{spline_txt} x the velocity / acceleration limit.",
        ]
    L += figure_md("toppra.png")
    return L


def section_comparison(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Every method on the same waypoints and limits, side by side."""
    if len(res.comparison) < 2:
        return []
    L = ["", "## Comparison of methods", ""]
    base = res.comparison[0].total_s
    lim_src = res.jerk_limits_source or "the case's limits"
    L += [
        "Every method on the same waypoints; ratios are peak / limit, max over joints, with "
        f"the limits of the comparison ({lim_src}). TOPP-RA's acceleration limits: "
        + (res.toppra.acceleration_source if res.toppra is not None else "n/a")
        + ". A constant-acceleration TOPP-RA retiming has unbounded jerk and jumps in "
        "acceleration at its grid points; the polynomial and jerk-limited plans have "
        "continuous acceleration.",
        "",
    ]

    def r(x: float | None) -> str:
        return "n/a" if x is None else f"{x:.3f}"

    rows = [
        [
            c.label,
            f"{c.total_s:.4f}",
            f"{c.total_s / base:.3f}",
            r(c.velocity_ratio),
            r(c.acceleration_ratio),
            r(c.jerk_ratio) if c.jerk_bounded else "unbounded",
            f"{c.max_acceleration_jump:.3g}",
            f"{c.compute_s:.3f}",
        ]
        for c in res.comparison
    ]
    L.append(
        md_table(
            ["method", "duration (s)", "x first row", "peak v / limit", "peak a / limit",
             "peak jerk / limit", "max acceleration jump (rad/s^2)", "compute (s)"],
            rows,
        )
    )  # fmt: skip
    L += figure_md("methods.png")
    return L


def section_clearance(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Obstacles, the margin, the certified clearance of the plan and of the other methods."""
    c = res.clearance
    if c is None:
        return []
    p = c.plan.result
    L = ["", "## Clearance", ""]
    obs = ", ".join(
        f"`{o.name}` ({o.shape} {' x '.join(f'{v * 1e3:.0f}' for v in o.size)} mm at "
        f"[{', '.join(f'{v:.3f}' for v in o.centre)}] m)"
        for o in c.obstacles
    )
    L.append(
        f"Obstacles: {obs or 'none'}; margin {c.margin * 1e3:.4g} mm from every obstacle, "
        f"self-collision {'checked' if c.self_collision else 'not checked'} ({c.n_pairs} "
        f"pairs, {c.n_self_pairs} of them self pairs). Constraint: {c.constraint}."
    )
    L += [
        "",
        f"**The plan keeps the margin (certified).** Closest approach "
        f"{p.min_distance * 1e3:.1f} mm between `{p.pair[0]}` and `{p.pair[1]}` at "
        f"t = {p.time:.3f} s (closest points "
        + " and ".join("[" + ", ".join(f"{v:.3f}" for v in pt) + "] m" for pt in p.points)
        + f"); certified lower bound over every instant {p.lower_bound * 1e3:.1f} mm "
        f"(`{p.lower_bound_pair[0]}` - `{p.lower_bound_pair[1]}`), i.e. clearance above the "
        f"margin >= {p.clearance_lower_bound * 1e3:.1f} mm; {p.n_samples} configurations "
        f"checked, sample step <= {p.max_step * 1e3:.2f} ms.",
    ]
    if c.unconstrained is not None:
        u = c.unconstrained
        if c.active:
            d = u.min_distance * 1e3
            where = (
                f"put `{u.pair[0]}` {-d:.1f} mm inside `{u.pair[1]}`"
                if d < 0
                else f"bring `{u.pair[0]}` within {d:.1f} mm of `{u.pair[1]}`"
            )
            L += [
                "",
                f"Without the clearance constraint the polynomial plan would take "
                f"{c.unconstrained_total_s:.4f} s and {where} (t = {u.time:.3f} s): the "
                f"constraint costs {res.poly_trajectory.duration - c.unconstrained_total_s:+.4f}"
                " s on the polynomial plan.",
            ]
        else:
            L += ["", "The kinematically fastest timing already keeps the margin: the "
                  "constraint is inactive."]  # fmt: skip
    rows = []
    for ch in (c.plan, *c.methods):
        r = ch.result
        rows.append(
            [
                ch.label + (" (the plan)" if ch is c.plan else ""),
                "yes" if r.clear else ("NO (violated)" if r.violated else "not certified"),
                f"{r.min_distance * 1e3:.1f}",
                f"`{r.pair[0]}` - `{r.pair[1]}`",
                f"{r.time:.3f}",
                f"{r.lower_bound * 1e3:.1f}",
                "exact peaks" if ch.certified else "from samples",
            ]
        )
    L += [
        "",
        md_table(
            ["method", "keeps the margin", "closest (mm)", "closest pair", "at t (s)",
             "lower bound (mm)", "speed bound"],
            rows,
        ),
    ]  # fmt: skip
    for note in c.notes:
        L += ["", note]
    return L


def section_constraints(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """The section of every constraint hook that reported on the plan
    (:mod:`planner.case.hooks`; torque and clearance have their own sections above)."""
    from planner.case.hooks import reported

    L: list[str] = []
    for hook, report in reported(res):
        L += hook.report_md(res, report)
    return L


def section_timings(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Wall time per phase, and which phases overlap."""
    from planner.case.progress import PARALLEL_PHASES

    t = rd["timings_s"]
    rows = [
        [k, f"{v:.3f}", "alongside the others" if k in PARALLEL_PHASES else "in sequence"]
        for k, v in t.items()
    ]
    seq = sum(v for k, v in t.items() if k not in PARALLEL_PHASES)
    rows.append(["**phases in sequence, total**", f"{seq:.3f}", ""])
    L = ["", "## Timings (s)", "", md_table(["phase", "seconds", "runs"], rows)]
    if any(k in t for k in PARALLEL_PHASES):
        ab = res.ablation
        L += [
            "",
            "The phases run one after the other, except the ablation: its runs go to worker "
            "processes when the reference phase starts and run alongside every later phase "
            "(its row is its own wall time, from that start until its last run was back), so "
            "the rows add up to more than the wall time. `ablation_wait` is the part of it the "
            f"plan waited for after writing the outputs ({ab.runs} runs x "
            f"{len(ab.rows)} algorithms).",
        ]
    return L


#: The sections of report.md, in order (each ``(result, report_dict) -> lines``).
SECTIONS: tuple[Callable[[PlanResult, dict[str, Any]], list[str]], ...] = (
    section_plan,
    section_ik,
    section_per_joint,
    section_sync,
    section_comparison,
    section_torque,
    section_energy,
    section_closed_loop,
    section_ablation,
    section_toppra,
    section_clearance,
    section_route,
    section_constraints,
    section_timings,
)


def _figure_order(name: str) -> tuple[int, str]:
    keys = list(FIGURE_CAPTIONS)
    return (keys.index(name) if name in keys else len(keys), name)


def section_other_figures(lines: Sequence[str], figures: Sequence[str]) -> list[str]:
    """The figures of ``figures/`` that no section embedded (each with its caption)."""
    text = "\n".join(lines)
    missing = [f for f in figures if f"](figures/{f})" not in text]
    if not missing:
        return []
    L = ["", "## Other figures"]
    for name in missing:
        L += figure_md(name)
    return L


def report_md(
    res: PlanResult, rd: dict[str, Any], command: str, figures: Sequence[str] | None = None
) -> str:
    """The whole report.md. ``figures``: the file names in ``figures/`` (every one is embedded
    with its caption; those no section shows go to a last section)."""
    lines = section_header(res, rd, command)
    for section in SECTIONS:
        lines += section(res, rd)
    if figures is not None:
        lines += section_other_figures(lines, sorted(figures, key=_figure_order))
    lines.append("")
    return "\n".join(lines)
