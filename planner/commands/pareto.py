"""``planner pareto``: the Pareto front of time / energy / smoothness and its knee, planned.

With no ``--waypoints`` it uses the paper's IRB 2600 case (``--limits paper|datasheet``, as
``planner plan``); with ``--waypoints FILE.toml`` any robot the planner loads (``--robot``,
else the file's ``robot = ...``). Outputs (atomic, :mod:`planner.report.pareto_report`):
front.csv, report.md, report.json, figures/front.png, figures/knee_joints.png, and the knee
point's trajectory.csv and animation.html.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from planner.errors import InputError
from planner.families import PARETO_CHOICES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``planner pareto``."""
    from planner.commands._common import (
        add_force,
        add_out_dir,
        add_quiet,
        add_route_arguments,
        add_seed,
    )

    parser.add_argument(
        "--robot", default=None,
        help="robot name or URDF file (default: the waypoint file's `robot`, or irb2600-paper "
        "for the paper's case)",
    )  # fmt: skip
    parser.add_argument(
        "--waypoints", type=Path, default=None,
        help="waypoint TOML file (default: the paper's IRB 2600 case)",
    )  # fmt: skip
    parser.add_argument(
        "--limits", choices=("paper", "datasheet"), default=None,
        help="IRB 2600 case only: the paper's 80 deg/s (default) or the ABB datasheet speeds "
        "with assumed acceleration/jerk limits",
    )  # fmt: skip
    parser.add_argument(
        "--objectives", default="time,energy",
        help="comma list of >= 2 of: time, energy (mechanical, J), thermal (integral of "
        "torque^2), jerk (integrated squared jerk), peak-jerk (peak jerk / limit); default "
        "time,energy",
    )  # fmt: skip
    parser.add_argument(
        "--family", choices=PARETO_CHOICES, default=None,
        help="trajectory family: 353 (the 3-5-...-5-3 polynomials; decision = segment "
        "durations), jerk-limited (ruckig segments; decision = knot states) or auto (default, "
        "as `planner plan`: the task file's method, else jerk-limited when the case gives "
        "acceleration and jerk limits; 353 for 2 waypoints (no free knot state) or the "
        "peak-jerk objective); a [[moves]] task (the cartesian family) has no front",
    )  # fmt: skip
    parser.add_argument(
        "--algorithm", default=None,
        help="pymoo method: nsga2, nsga3, smsemoa (default: nsga2 for 2 objectives, nsga3 for 3+)",
    )  # fmt: skip
    parser.add_argument("--fes", type=int, default=5000,
                        help="evaluations of each front (default 5000)")  # fmt: skip
    parser.add_argument("--pop", type=int, default=50,
                        help="pymoo population = most front points (default 50)")  # fmt: skip
    add_seed(parser)
    parser.add_argument(
        "--weighted-sum", default="tfho",
        help="our algorithms whose weighted-sum sweeps are compared at the same budget, comma "
        "list (e.g. tfho,pso; 'none' for no comparison; default tfho)",
    )  # fmt: skip
    parser.add_argument("--ws-weights", type=int, default=10,
                        help="weight vectors of each sweep (default 10)")  # fmt: skip
    parser.add_argument("--ws-pop", type=int, default=20,
                        help="population of each weighted-sum run (default 20)")  # fmt: skip
    parser.add_argument(
        "--ref-point", default=None,
        help="reference point of the hypervolumes, one number per objective in its unit "
        "(e.g. 12,400); default: the nadir of all fronts plus 10 %% of their range",
    )  # fmt: skip
    parser.add_argument(
        "--no-torque-check", action="store_true",
        help="do not limit the joint torques (default: the robot's effort limits when it has "
        "inertias and effort limits)",
    )  # fmt: skip
    parser.add_argument(
        "--samples", type=int, default=16,
        help="samples per piece of the energy and torque evaluation (default 16)",
    )  # fmt: skip
    add_out_dir(parser, "default out/pareto-<case>")
    add_force(parser)

    add_route_arguments(parser, "the front passes through them (every front point is then "
                        "certified against the margin)")
    parser.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    add_quiet(parser)


def _case(args: argparse.Namespace):
    """The planning case of the arguments (the paper's, or a task file's)."""
    from planner.commands._common import case_from_args

    return case_from_args(args.robot, args.waypoints, args.limits, prog="planner pareto")


def _refuse_family_without_front(waypoints: Path | None) -> None:
    """A task whose family has no Pareto adapter (:attr:`planner.families.Family.has_pareto`:
    a ``[[moves]]`` program) is refused in one line saying what ``planner pareto`` takes."""
    if waypoints is None:
        return
    from planner.cartesian.cli import is_moves_file
    from planner.families import TASK_KINDS, families_for, family_for_task

    if not is_moves_file(waypoints):
        return
    fam = family_for_task(None, "moves")
    if fam.has_pareto:
        return
    fronts = ", ".join(f.name for f in families_for("waypoints") if f.has_pareto)
    raise InputError(
        f"{waypoints} is {TASK_KINDS[fam.task]} (family {fam.name}), which has no Pareto front; "
        f"planner pareto searches the front of joint-space waypoint tasks (families {fronts}); "
        "plan the "
        f"program with: planner plan --waypoints {waypoints}"
    )


def resolve_pareto_family(method: str | None, case, objectives) -> tuple[str, str]:
    """The family of the front and why: ``method`` (``--family``; ``None``: the task file's
    ``method``) resolved as ``planner plan`` resolves it
    (:func:`planner.families.resolve_family`: jerk-limited when the case gives acceleration and
    jerk limits, else 353), except that ``auto`` falls back to 353 where the jerk-limited front
    has nothing to search (2 waypoints: no free knot state) or the objective is meaningless
    there (peak-jerk: 1 for every jerk-limited motion)."""
    from planner.families import JERK_LIMITED, POLYNOMIAL, resolve_family

    asked = case.method if method is None else method
    fam = resolve_family(asked, case.limits)
    if asked not in (None, "auto"):
        if method is not None:
            return fam.name, f"--family {fam.name}"
        return fam.name, f"the task file's method = \"{asked}\""
    if fam is not JERK_LIMITED:
        return POLYNOMIAL.name, "auto: no acceleration and jerk limits, so the 353 family"
    if case.n_points < 3:
        return POLYNOMIAL.name, (
            "auto: acceleration and jerk limits, but 2 waypoints leave the jerk-limited family "
            "no knot state to search, so the 353 family"
        )
    if "peak-jerk" in objectives:
        return POLYNOMIAL.name, (
            "auto: the peak-jerk objective is 1 for every jerk-limited motion, so the 353 family"
        )
    return JERK_LIMITED.name, "auto: the case gives acceleration and jerk limits, as `plan`"


def _summary(rd: dict, out: Path, wall: float) -> str:
    objs = rd["objectives"]
    kn = rd["knee"]
    lines = [
        f"front: {rd['front']['n_points']} points ({rd['settings']['algorithm']}, "
        f"{rd['front']['nfev']:,} evaluations), hypervolume {rd['hypervolume']:.6g} at "
        f"{[round(v, 6) for v in rd['ref_point']]}",
    ]
    for c in rd["comparison"][1:]:
        r = c["pymoo_over_this"]
        lines.append(
            f"  {c['front']}: {c['n_points']} points, hypervolume {c['hypervolume']:.6g} "
            f"(pymoo / this = {'inf' if r is None else f'{r:.3f}'})"
        )
    vals = ", ".join(f"{o['name']} {kn['objectives'][o['name']]:.6g} {o['unit']}" for o in objs)
    lines.append(f"knee: point {kn['index']}: {vals}; {kn['total_s']:.4f} s")
    lines.append(f"wrote {out} in {wall:.1f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Plan the front and write the folder; bad input raises (one line, exit 2, by the CLI)."""
    t_start = time.perf_counter()
    if args.out is not None:  # an explicit output folder is checked before any work
        from planner._io import prepare_output_dir

        prepare_output_dir(args.out, force=args.force)
    from planner.case.pareto import parse_objectives, parse_ref_point, plan_pareto
    from planner.commands._common import route_settings
    from planner.commands.plan import _command_line

    names = parse_objectives(args.objectives)  # bad names fail before any loading
    ref = parse_ref_point(args.ref_point, len(names))
    ws_text = args.weighted_sum.strip()
    ws = () if ws_text.lower() in ("", "none") else tuple(ws_text.split(","))
    if args.fes < 1:
        raise InputError(f"--fes must be >= 1 evaluation, got {args.fes}")
    if args.pop < 4:
        raise InputError(f"--pop must be >= 4, got {args.pop}")
    _refuse_family_without_front(args.waypoints)
    case = _case(args)
    out = args.out or Path("out") / f"pareto-{Path(case.name).stem}"
    fam, why = resolve_pareto_family(args.family, case, names)
    if not args.quiet:  # which family, and why: a note before the bars
        print(f"planner pareto: family {fam} ({why})", file=sys.stderr)
    from planner.commands.plan import Progress

    progress = Progress(enabled=not args.quiet)  # tqdm bars with totals; --quiet: nothing
    try:
        plan = plan_pareto(
            case, names, family=fam, algorithm=args.algorithm, max_fes=args.fes,
            pop_size=args.pop, seed=args.seed, weighted_sum=ws, ws_weights=args.ws_weights,
            ws_pop=args.ws_pop, ref_point=ref,
            torque_limits=False if args.no_torque_check else None,
            samples_per_piece=args.samples, progress=progress, route=args.route,
            route_settings=route_settings(args),
        )  # fmt: skip
        from planner.report.pareto_report import write_pareto_outputs

        rd = write_pareto_outputs(plan, out, command=_command_line(),
                                  animation=not args.no_animation)  # fmt: skip
    finally:
        progress.close()
    if not args.quiet:
        print(_summary(rd, out, time.perf_counter() - t_start))
    return 0
