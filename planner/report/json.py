"""``report.json``: the typed results of a plan as JSON (SI units).

Keys (at least): ``robot``, ``case``, ``limits_preset``, ``seed``, ``algorithm``, ``objective``,
``plan`` (the key of the chosen plan's entry: ``"synchronized_coupled"`` for the polynomial
family), ``plan_total_s``, ``planned_by``, ``waypoints_rad`` (N x n), ``ik``, ``limits``,
``per_joint`` {``durations_s`` (n x (N-1)), ``totals_s``, ``reference_optimum_s``, ...},
``synchronized_max`` and ``synchronized_coupled`` and ``manual`` {``durations_s`` (N-1),
``total_s``, ``feasible``, peaks; ``manual`` and ``reduction_vs_manual_percent`` are ``null``
for a task file without a hand-picked baseline}, ``toppra`` {``same_path_total_s``,
``spline_path_total_s``, ...}, ``comparison`` (one entry per method: total time, peak ratios
to the limits, largest acceleration jump, compute time), ``ablation`` {``runs``, ..., one
entry per algorithm with ``best``, ``mean``, ``std``}, ``checks`` (an independent re-check of
trajectory.csv), ``torque`` (the torque-limited planning and the dense torque re-check of the plan,
:class:`planner.case.torque.TorquePlan`;
``null`` without torque limits), ``dynamics`` (torques, energy and closed-loop tracking of
every plan, :class:`planner.case.dynamics.DynamicsReport`),
``timings_s``, ``notes``, ``clearance`` (``None`` without obstacles: margin, obstacles, the
certified re-check of the plan and of the other methods, the unconstrained optimum's clearance),
and for the paper's case ``paper``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.case.results import PlanResult, TimingCheck

__all__ = [
    "clearance_dict",
    "constraints_dict",
    "clearance_result_dict",
    "limit_ratios",
    "report_dict",
    "timing_dict",
]


def _list(a: Any) -> Any:
    return None if a is None else np.asarray(a, dtype=float).tolist()


def timing_dict(tc: TimingCheck) -> dict[str, Any]:
    """A :class:`TimingCheck` as JSON."""
    d: dict[str, Any] = {
        "durations_s": [float(v) for v in tc.durations],
        "total_s": float(tc.total_s),
        "feasible": bool(tc.feasible),
    }
    if tc.peak_velocity is not None:
        d["peak_velocity_rad_s"] = tc.peak_velocity.tolist()
    if tc.peak_acceleration is not None:
        d["peak_acceleration_rad_s2"] = tc.peak_acceleration.tolist()
    if tc.peak_jerk is not None:
        d["peak_jerk_rad_s3"] = tc.peak_jerk.tolist()
    d["binding"] = list(tc.binding)
    if tc.reference_total_s is not None:
        d["reference_total_s"] = float(tc.reference_total_s)
        d["gap_to_reference_s"] = tc.gap_to_reference_s
        d["reference_durations_s"] = _list(tc.reference_durations)
    if tc.optimizer_total_s is not None:
        d["optimizer_total_s"] = float(tc.optimizer_total_s)
    if tc.planned_by is not None:
        d["planned_by"] = tc.planned_by
    if tc.note:
        d["note"] = tc.note
    return d


def limit_ratios(res: PlanResult) -> dict[str, float | None]:
    """Max over the samples of trajectory.csv of |value| / limit, per limited quantity (an
    independent check of the written samples, not of the exact peaks)."""
    lim = res.case.limits
    s = res.samples
    out: dict[str, float | None] = {}
    for key, arr, limv in (
        ("velocity", s.qd, lim.velocity),
        ("acceleration", s.qdd, lim.acceleration),
        ("jerk", s.qddd, lim.jerk),
    ):
        out[key] = None if limv is None else float(np.max(np.abs(arr) / limv))
    if lim.has_position:
        lo = lim.lower if lim.lower is not None else -np.inf
        up = lim.upper if lim.upper is not None else np.inf
        out["position_excess_rad"] = float(
            np.max(np.maximum(np.maximum(lo - s.q, s.q - up), 0.0))
        )
    return out


def _knot_error(res: PlanResult) -> float:
    """Max |q(knot) - waypoint| over the knots (rad)."""
    traj = res.trajectory
    q = traj.evaluate(traj.knots, 0)
    return float(np.max(np.abs(q - res.case.waypoints)))


def _toppra(res: PlanResult) -> dict[str, Any]:
    tp = res.toppra
    if tp is None:
        return {
            "same_path_total_s": None,
            "spline_path_total_s": None,
            "acceleration_limits_rad_s2": None,
        }
    return {
        "same_path_total_s": None if tp.same_path is None else float(tp.same_path.duration),
        "spline_path_total_s": None if tp.spline_path is None else float(tp.spline_path.duration),
        "acceleration_limits_rad_s2": tp.acceleration_limits.tolist(),
        "velocity_limits_rad_s": tp.velocity_limits.tolist(),
        "acceleration_source": tp.acceleration_source,
        "same_path": None if tp.same_path is None else tp.same_path.summary(),
        "spline_path": None if tp.spline_path is None else tp.spline_path.summary(),
        "plan": {
            "duration_s": float(res.trajectory.duration),
            "peak_velocity_rad_s": tp.plan_peak_velocity.tolist(),
            "peak_acceleration_rad_s2": tp.plan_peak_acceleration.tolist(),
            "peak_jerk_rad_s3": tp.plan_peak_jerk.tolist(),
        },
        "notes": list(tp.notes),
    }


def _ablation(res: PlanResult) -> dict[str, Any]:
    ab = res.ablation
    d: dict[str, Any] = {
        "runs": ab.runs,
        "max_fes": ab.max_fes,
        "pop_size": ab.pop_size,
        "joint": ab.joint,
        "objective": ab.objective,
        "algorithms": {
            name: {"algorithm": row.algorithm, "options": dict(row.options)}
            for name, row in ab.rows.items()
        },
    }
    for name, row in ab.rows.items():
        d[name] = {
            "best": row.best,
            "mean": row.mean,
            "std": row.std,
            "infeasible_runs": row.infeasible_runs,
            "values": list(row.values),
            "evaluations_to_optimum": row.evaluations_to_optimum,
        }
    if ab.rows:
        d["reference_optimum_s"] = ab.reference_optimum_s
        d["reach_tolerance_s"] = ab.reach_tolerance_s
    return d


def _jerk_limited(res: PlanResult) -> dict[str, Any] | None:
    if res.jerk_limited is None:
        return None
    jl = res.jerk_limits
    d = res.jerk_limited.to_dict()
    pk = res.jerk_limited.trajectory.peaks()
    d["limits"] = {
        "velocity_rad_s": _list(jl.velocity),
        "acceleration_rad_s2": _list(jl.acceleration),
        "jerk_rad_s3": _list(jl.jerk),
        "source": res.jerk_limits_source,
    }
    d["peak_velocity_rad_s"] = _list(pk.qd)
    d["peak_acceleration_rad_s2"] = _list(pk.qdd)
    d["peak_jerk_rad_s3"] = _list(pk.qddd)
    d["q_min_rad"] = _list(pk.q_min)
    d["q_max_rad"] = _list(pk.q_max)
    d["knot_times_s"] = np.asarray(res.jerk_limited.trajectory.knots).tolist()
    return d


def clearance_result_dict(r: Any) -> dict[str, Any]:
    """A :class:`planner.kinematics.collision.ClearanceResult` as JSON (m, s)."""
    return {
        "keeps_margin": bool(r.clear),
        "violated": bool(r.violated),
        "min_distance_m": float(r.min_distance),
        "closest_pair": list(r.pair),
        "time_of_closest_approach_s": float(r.time),
        "closest_points_m": np.asarray(r.points, dtype=float).tolist(),
        "certified_lower_bound_m": float(r.lower_bound),
        "lower_bound_pair": list(r.lower_bound_pair),
        "lower_bound_interval_s": [float(v) for v in r.lower_bound_interval],
        "margin_m": float(r.margin),
        "min_clearance_m": float(r.min_clearance),
        "clearance_lower_bound_m": float(r.clearance_lower_bound),
        "samples": int(r.n_samples),
        "max_step_s": float(r.max_step),
        "speed_bound_m_s": float(r.speed_bound),
        "summary": r.summary(),
    }


def clearance_dict(res: PlanResult) -> dict[str, Any] | None:
    """The ``clearance`` entry of report.json (``None`` when the case has no obstacles)."""
    c = res.clearance
    if c is None:
        return None

    def check(ch: Any) -> dict[str, Any]:
        return {
            "method": ch.key,
            "label": ch.label,
            "certified": ch.certified,
            "compute_s": ch.compute_s,
            **clearance_result_dict(ch.result),
        }

    return {
        "margin_m": c.margin,
        "self_collision": c.self_collision,
        "obstacles": [
            {
                "name": o.name,
                "shape": o.shape,
                "size_m": list(o.size),
                "xyz_m": o.centre.tolist(),
                "pose": np.asarray(o.pose).tolist(),
            }
            for o in c.obstacles
        ],
        "pairs": c.n_pairs,
        "self_pairs": c.n_self_pairs,
        "constraint": c.constraint,
        "constraint_active": c.active,
        "plan": check(c.plan),
        "methods": [check(m) for m in c.methods],
        "unconstrained": None
        if c.unconstrained is None
        else {"total_s": c.unconstrained_total_s, **clearance_result_dict(c.unconstrained)},
        "constrained_reference_s": c.constraint_s,
        "notes": list(c.notes),
    }


def constraints_dict(res: PlanResult) -> dict[str, Any]:
    """report.json's ``constraints``: hook key -> the entry of every constraint hook that
    reported on the plan and has one (:mod:`planner.case.hooks`)."""
    from planner.case.hooks import reported

    out: dict[str, Any] = {}
    for hook, report in reported(res):
        entry = hook.report_json(res, report)
        if entry is not None:
            out[hook.key] = entry
    return out


def report_dict(res: PlanResult) -> dict[str, Any]:
    """The content of report.json (SI units)."""
    case = res.case
    lim = case.limits
    man = res.manual
    plan_total = float(res.plan_total_s)
    ik = case.ik.to_dict() if case.ik is not None else {
        "max_position_error_m": None,
        "max_orientation_error_rad": None,
        "max_deviation_from_table8_rad": None,
    }
    pj = res.per_joint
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
        "planned_by": res.coupled.planned_by,
        "method_reason": res.method_reason,
        "reduction_vs_manual_percent": None
        if man is None
        else 100.0 * (man.total_s - plan_total) / man.total_s,
        "n_waypoints": case.n_points,
        "waypoints_rad": case.waypoints.tolist(),
        "ik": ik,
        "limits": {
            "velocity_rad_s": _list(lim.velocity),
            "acceleration_rad_s2": _list(lim.acceleration),
            "jerk_rad_s3": _list(lim.jerk),
            "lower_rad": _list(lim.lower),
            "upper_rad": _list(lim.upper),
            "box_s": [case.lower, case.upper],
            "box_per_segment_s": case.bounds.tolist(),
        },
        "per_joint": None
        if pj is None
        else {
            "durations_s": pj.durations.tolist(),
            "totals_s": pj.totals.tolist(),
            "reference_optimum_s": pj.reference_totals.tolist(),
            "reference_durations_s": pj.reference_durations.tolist(),
            "gap_to_reference_s": (pj.totals - pj.reference_totals).tolist(),
        },
        "synchronized_max": None if res.sync_max is None else timing_dict(res.sync_max),
        "synchronized_coupled": timing_dict(res.coupled),
        "manual": None if man is None else timing_dict(man),
        "toppra": _toppra(res),
        "comparison": [c.to_dict() for c in res.comparison],
        "ablation": _ablation(res),
        "checks": {
            "sample_step_s": res.samples.step_s,
            "samples": int(len(res.samples.t)),
            "max_limit_ratio": limit_ratios(res),
            "max_knot_error_rad": _knot_error(res),
        },
        "timings_s": {k: float(v) for k, v in res.timings.items()},
        "notes": list(case.notes) + list(res.notes),
    }
    d["method_reason"] = res.method_reason
    d["jerk_limited"] = _jerk_limited(res)
    d["ruckig_stop"] = (
        None
        if res.ruckig_stop is None
        else {
            "total_s": float(res.ruckig_stop.total_s),
            "segment_durations_s": res.ruckig_stop.segment_durations.tolist(),
        }
    )
    d["limits"]["torque_Nm"] = _list(case.torque_limits)
    d["limits"]["torque_source"] = case.torque_source or None
    d["torque"] = None if res.torque is None else res.torque.to_dict()
    d["dynamics"] = None if res.dynamics is None else res.dynamics.to_dict()
    d["clearance"] = clearance_dict(res)
    from planner.report.route import route_dict

    d["route"] = route_dict(res)
    hooks = constraints_dict(res)
    if hooks:  # only with a constraint hook beyond torque and clearance (planner.case.hooks)
        d["constraints"] = hooks
    for key, value in res.extras.items():
        d[key] = value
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
