"""Stage 5 of :func:`planner.case.plan_case`: the family that plans (``result.trajectory``,
``plan_name``, ``method_reason``) and the comparison of every method that ran
(``result.comparison``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.case.results import ComparisonEntry, PlanResult
from planner.case.stages.context import StageContext, plan_samples
from planner.families import JERK_LIMITED, POLYNOMIAL
from planner.trajectory.piecewise import family_name

__all__ = ["choose_family", "comparison"]


def choose_family(sc: StageContext) -> None:
    """The jerk-limited plan becomes the plan when that family is wanted and planned (else the
    polynomial plan stays); the reason in ``method_reason``; then :func:`comparison`."""
    res, method = sc.res, sc.method
    if sc.want_jl and res.jerk_limited is None:
        res.method_reason = (
            "auto: the case gives acceleration and jerk limits, but no jerk-limited plan keeps "
            "the clearance (see the notes), so the polynomial family plans"
        )
    elif sc.want_jl and res.jerk_limited is not None:
        res.trajectory = res.jerk_limited.trajectory
        res.samples = plan_samples(sc.case, res.trajectory)
        res.plan_name = JERK_LIMITED.plan_name
        res.method_reason = (
            "--family jerk-limited"
            if method == JERK_LIMITED.name
            else "auto: the case gives acceleration and jerk limits, so the jerk-limited family "
            "(bounded jerk, continuous acceleration, shorter) plans"
        )
    else:
        res.method_reason = (
            "--family 353"
            if method == POLYNOMIAL.name
            else "auto: the case gives no acceleration and jerk limits (the jerk-limited family "
            "needs both), so the polynomial family plans"
        )
    res.comparison = comparison(res, res.timings)


def _ratio(peaks: np.ndarray | None, limit: np.ndarray | None) -> float | None:
    if peaks is None or limit is None:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.isfinite(limit), np.asarray(peaks) / limit, 0.0)
    return float(np.nanmax(r))


def comparison(res: PlanResult, timings: dict[str, float]) -> list[ComparisonEntry]:
    """The methods of the comparison on this case (those that ran), ratios to the limits of the
    comparison (the jerk-limited plan's when it ran, else the case's)."""
    lim = res.jerk_limits if res.jerk_limits is not None else res.case.limits
    pk = res.poly_trajectory.peaks()
    out = [
        ComparisonEntry(
            key="poly",
            label=f"{family_name(res.case.n_points)} plan (ours)",
            total_s=float(res.poly_trajectory.duration),
            velocity_ratio=_ratio(pk.qd, lim.velocity),
            acceleration_ratio=_ratio(pk.qdd, lim.acceleration),
            jerk_ratio=_ratio(pk.qddd, lim.jerk),
            max_acceleration_jump=0.0,
            jerk_bounded=True,
            compute_s=float(timings.get("synchronize", 0.0)),
            feasible=res.coupled.feasible,
        )
    ]
    for key, label, plan, compute in (
        ("jerk_limited", "jerk-limited plan (ours: ruckig segments, knot states searched)",
         res.jerk_limited, timings.get("jerk_limited", 0.0)),
        ("ruckig_stop", "ruckig, stopping at every waypoint", res.ruckig_stop,
         timings.get("ruckig_stop", 0.0)),
    ):  # fmt: skip
        if plan is None:
            continue
        jp = plan.trajectory.peaks()
        out.append(
            ComparisonEntry(
                key=key,
                label=label,
                total_s=float(plan.total_s),
                velocity_ratio=_ratio(jp.qd, lim.velocity),
                acceleration_ratio=_ratio(jp.qdd, lim.acceleration),
                jerk_ratio=_ratio(jp.qddd, lim.jerk),
                max_acceleration_jump=_acc_jump(plan.trajectory),
                jerk_bounded=True,
                compute_s=float(compute),
            )
        )
    tp = res.toppra
    if tp is not None:
        for key, label, r, cs in (
            ("toppra_same_path", "TOPP-RA, same path", tp.same_path, tp.same_path_compute_s),
            (
                "toppra_spline",
                "TOPP-RA, cubic spline (chord-length knots)",
                tp.spline_path,
                tp.spline_compute_s,
            ),
        ):
            if r is None:
                continue
            out.append(
                ComparisonEntry(
                    key=key,
                    label=label,
                    total_s=float(r.duration),
                    velocity_ratio=_ratio(r.peak_velocity, lim.velocity),
                    acceleration_ratio=_ratio(r.peak_acceleration, tp.acceleration_limits),
                    jerk_ratio=_ratio(r.peak_jerk, lim.jerk),
                    max_acceleration_jump=float(r.max_acceleration_jump),
                    jerk_bounded=False,
                    compute_s=float(cs),
                    note="acceleration limits: " + tp.acceleration_source,
                )
            )
    return out


def _acc_jump(traj: Any) -> float:
    """Largest jump of joint acceleration at the knots (rad/s^2): left and right limits."""
    kn = np.asarray(traj.knots, dtype=float)
    if kn.size < 3:
        return 0.0
    eps = 1e-9 * max(float(kn[-1]), 1.0)
    inner = kn[1:-1]
    left = traj.evaluate(inner - eps, 2)
    right = traj.evaluate(inner + eps, 2)
    return float(np.max(np.abs(right - left))) if inner.size else 0.0
