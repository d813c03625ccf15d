"""report.md sections of the dynamics: torque limits, torques and energy of every plan, and the
closed loop. Each ``(result, report_dict) -> lines``, fed by the typed results of
:mod:`planner.case.torque` and :mod:`planner.case.dynamics` (listed in
:data:`planner.report.markdown.SECTIONS`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.case.results import PlanResult
from planner.report.captions import figure_md

__all__ = ["section_closed_loop", "section_energy", "section_torque"]


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _g(x: float | None, nd: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.{nd}g}"


def section_torque(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """How the plans keep the torque limits (only when the case has torque limits)."""
    tq = res.torque
    if tq is None:
        return []
    c = tq.check
    L = ["", "## Torque limits", ""]
    L.append(
        "Limits " + ", ".join(f"{v:.4g}" for v in tq.limits) + f" N m ({tq.source}). The "
        "constraint asks `|tau_j(t)| <= limit_j` with `tau = RNEA(q, qd, qdd)` and also "
        "`|g_j(q(t))| <= limit_j` (every point of the path can be held at rest), so that slowing "
        "down by `k` moves the torque to `g + (tau - g) / k^2` and the smallest feasible `k` is "
        f"closed form. In the search it is evaluated at {tq.search_samples} samples per piece "
        f"with a cubic Hermite refinement (x{tq.upsample}; torques and their time derivatives at "
        f"each sample), the final polish at {tq.fine_samples} samples per piece."
    )
    L.append("")
    if not getattr(tq, "polynomial_feasible", True):
        L.append(
            f"No polynomial timing keeps the limits: the polynomial entry of the comparison is "
            f"the kinematic optimum ({tq.total_s:.4f} s), **infeasible** (joint {tq.check.joint} "
            f"at {tq.check.max_ratio:.4f} x its limit); the jerk-limited family plans."
        )
    elif tq.binds:
        L.append(
            f"The limits bind: the polynomial plan takes **{tq.total_s:.4f} s** against "
            f"{tq.kinematic_total_s:.4f} s for the kinematic optimum "
            f"({100 * (tq.total_s / tq.kinematic_total_s - 1):+.2f} %), where joint "
            f"{tq.kinematic_check.joint} needed {tq.kinematic_check.max_ratio:.4f} x its limit; "
            f"planned by {tq.planned_by}."
        )
    else:
        L.append(
            f"The limits do not bind at the kinematic optimum ({tq.kinematic_total_s:.4f} s, peak "
            f"{tq.kinematic_check.max_ratio:.4f} x limit at joint {tq.kinematic_check.joint}), "
            "so it is the torque-limited optimum too and the search stayed kinematic."
        )
    L += [
        "",
        f"Dense re-check of the returned plan (independent sampling every {c.dt * 1e3:.3g} ms, "
        f"{c.samples} samples, RNEA per sample): peak {c.max_ratio:.6f} x limit (joint "
        f"{c.joint} at t = {c.time_s:.4f} s); what that sampling can miss is at most "
        f"{np.max(c.miss_bound):.3g} N m (`dt^2/8 max|tau''|`), so at most "
        f"{c.bounded_max_ratio:.6f} x limit: "
        + ("**passes**" if c.certified else "**FAILS**")
        + (
            f"; the plan was slowed by {tq.fix_factor:.9f} after it."
            if tq.fix_factor != 1.0
            else "."
        ),
    ]
    for label, sp in (
        ("the jerk-limited plan", tq.jerk_limited),
        ("ruckig stopping at every waypoint", tq.ruckig_stop),
    ):
        if sp is None:
            continue
        how = (
            f"then slowed down per segment (factors "
            f"{', '.join(f'{f:.4f}' for f in sp.segment_factors)}; {sp.kinematic_total_s:.4f} s "
            f"-> {sp.total_s:.4f} s, uniformly {sp.uniform_total_s:.4f} s): every ruckig segment "
            "re-planned with its own slowed limits stays within the kinematic limits"
            if getattr(sp, "method", "uniform") != "uniform"
            else f"then slowed down uniformly by {sp.factor:.6f} ({sp.kinematic_total_s:.4f} s -> "
            f"{sp.total_s:.4f} s): a uniformly slowed jerk-limited trajectory stays within its "
            "kinematic limits"
            if sp.factor != 1.0
            else f"and keeps the torque limits as it is ({sp.total_s:.4f} s)"
        )
        L += [
            "",
            f"{label[0].upper()}{label[1:]} was planned kinematically {how}; dense check "
            f"{sp.check.max_ratio:.6f} x limit (joint {sp.check.joint}).",
        ]
    tp = tq.toppra
    if tp is not None:
        L += [
            "",
            "TOPP-RA on the same path under the same velocity"
            + (" and acceleration" if res.case.limits.acceleration is not None else "")
            + f" limits and the torque limits (`JointTorqueConstraint`, Pinocchio RNEA): "
            f"{tp.duration:.4f} s (sampled torque {tp.torque_ratio:.4f} x limit). For this "
            f"path it is the time-optimal bound; the polynomial plan takes "
            f"{tq.total_s / tp.duration:.3f} x its time (its timing law is a polynomial, with "
            "bounded jerk).",
        ]
    for note in tq.notes:
        L += ["", f"Note: {note}"]
    return L


def section_energy(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """Torques and energy of every motion of the comparison."""
    dyn = res.dynamics
    if dyn is None:
        return []
    L = ["", "## Torques and energy", ""]
    if not dyn.available:
        return L + [f"Not computed: {dyn.reason}."]
    kind = dyn.limit_kind or "limit"
    L.append(
        "Torques by RNEA on every motion (sampled every 1 ms; TOPP-RA: its own samples); "
        "mechanical energy `sum_j integral |tau_j qd_j| dt` (J, braking counted as spent), "
        "thermal proxy `sum_j integral tau_j^2 dt` (N^2 m^2 s, proportional to the copper "
        f"losses), peak torque over the {kind}, peak `|dtau/dt|` between samples (a motion "
        "whose acceleration jumps, like TOPP-RA's, has torque jumps: its figure grows as the "
        "step shrinks)."
    )
    L.append("")
    rows = []
    for m in dyn.motions:
        ratio = (
            "n/a"
            if m.max_torque_ratio is None
            else f"{m.max_torque_ratio:.3f} (joint {m.binding_joint})"
        )
        rows.append([
            m.label, f"{m.duration_s:.4f}", _g(m.mechanical_energy_J), _g(m.thermal_proxy_N2m2s),
            ratio, _g(float(np.max(m.peak_torque_rate))),
        ])  # fmt: skip
    L.append(
        _table(
            ["method", "duration (s)", "mechanical energy (J)", "thermal proxy (N^2 m^2 s)",
             f"peak torque / {kind}", "peak dtau/dt (N m/s)"],
            rows,
        )
    )  # fmt: skip
    L += figure_md("torques.png")
    return L


def section_closed_loop(res: PlanResult, rd: dict[str, Any]) -> list[str]:
    """The plans tracked by the same controller: what their smoothness does."""
    dyn = res.dynamics
    if dyn is None or not dyn.available:
        return []
    L = ["", "## Closed-loop tracking", ""]
    cl = dyn.closed_loop
    if cl is None:
        return L + [f"Not simulated: {dyn.closed_loop_reason}."]
    s = cl.settings
    sat = (
        "torques saturated at the robot's effort limits"
        if s["saturate"]
        else "no saturation (the robot has no effort limits)"
    )
    L.append(
        f"Every motion tracked by the same computed-torque controller on the Pinocchio model "
        f"(`planner.simulate`): wn = {s['natural_frequency']:g} rad/s, zeta = {s['damping']:g}, "
        f"{s['method'].upper()} at {1 / s['dt']:g} Hz with zero-order hold, {sat}, model error "
        f"{100 * s['model_error']:g} %, {s['hold']:g} s hold after the end (settling to "
        f"{s['settle_tol']:g} rad)."
    )
    L.append("")
    rows = [
        [
            e.label, f"{e.duration_s:.4f}", f"{e.rms_error_rad:.3e}", f"{e.max_error_rad:.3e}",
            _g(1e3 * e.tool_max_error_m, 3), _g(e.peak_torque_ratio, 3),
            _g(e.peak_torque_rate), _g(e.settling_time_s, 3), f"{e.saturation_time_s:.3f}",
        ]
        for e in cl.entries
    ]  # fmt: skip
    L.append(
        _table(
            ["method", "duration (s)", "RMS error (rad)", "max error (rad)", "tool max error (mm)",
             "peak torque / effort", "peak applied dtau/dt (N m/s)", "settling (s)",
             "saturated (s)"],
            rows,
        )
    )  # fmt: skip
    by = {e.key: e for e in cl.entries}
    poly, tp = by.get("poly"), by.get("toppra_same_path")
    if poly is not None and tp is not None and poly.peak_torque_rate > 0 and poly.max_error_rad > 0:
        rate = tp.peak_torque_rate / poly.peak_torque_rate
        L += [
            "",
            "What smoothness does here: TOPP-RA's constant-acceleration retiming of the same path "
            f"makes the controller change its torque up to {rate:.3g} x "
            f"faster than for the polynomial plan ({_g(tp.peak_torque_rate)} vs "
            f"{_g(poly.peak_torque_rate)} N m/s) and is tracked with a "
            f"{tp.max_error_rad / poly.max_error_rad:.3g} x larger maximum error "
            f"({tp.max_error_rad:.2e} vs {poly.max_error_rad:.2e} rad).",
        ]
    for note in cl.notes:
        L += ["", f"Note: {note}"]
    if cl.entries:
        L += figure_md("closed_loop.png")
    return L
