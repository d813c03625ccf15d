"""``planner plan``: plan a time-optimal trajectory through N waypoints and write the report
folder.

With no ``--waypoints`` it runs the paper's IRB 2600 case (Section 4.2); with ``--waypoints
FILE.toml`` it plans any robot the planner loads, by name or URDF path (``--robot``, else the
file's own ``robot = ...``; format: :mod:`planner.case.waypoints`). Outputs (atomic): report.md,
report.json, trajectory.csv, figures/, animation.html.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from planner._io import data_path, prepare_output_dir
from planner.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``planner plan`` (also used by ``scripts/plan_irb2600.py``)."""
    from planner.commands._common import (
        add_family,
        add_force,
        add_jobs,
        add_model_error,
        add_no_toppra,
        add_out_dir,
        add_quiet,
        add_seed,
    )

    parser.add_argument(
        "--robot",
        default=None,
        help="robot name or URDF file (default: the waypoint file's `robot`, or irb2600-paper "
        "for the paper's case)",
    )
    parser.add_argument(
        "--waypoints",
        type=data_path,
        default=None,
        help="waypoint TOML file (required unless the robot is an IRB 2600; robots/... paths "
        "also resolve to the installed data)",
    )
    add_out_dir(parser, "default out/irb2600 or out/<robot>")
    add_force(parser)
    add_family(
        parser, None, "the task file's method, else auto; the paper's case: 353",
        method_alias=True,
    )  # fmt: skip
    parser.add_argument(
        "--per-joint",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also solve every joint's own problem and the paper's max-synchronisation "
        "(default: for the paper's case only)",
    )
    add_seed(parser)
    parser.add_argument(
        "--limits",
        choices=("paper", "datasheet"),
        default=None,
        help="IRB 2600 case only: the paper's 80 deg/s (default) or the ABB "
        "datasheet speeds with assumed acceleration/jerk limits",
    )
    parser.add_argument(
        "--algorithm",
        default="tfho",
        help="optimizer: tfho (default), fho, tent-fho, pso, gwo, woa",
    )
    parser.add_argument(
        "--fes", type=int, default=15000, help="evaluations per optimisation (default 15000)"
    )
    parser.add_argument("--pop", type=int, default=30, help="population size (default 30)")
    parser.add_argument(
        "--runs",
        type=int,
        default=None,
        help="runs per algorithm of the optimizer ablation, the paper's Table 9 study (default: "
        "30 for the paper's case, 0 (none) for a task file; 0 skips it)",
    )
    parser.add_argument(
        "--objective",
        choices=("scaled", "penalty"),
        default="scaled",
        help="timing objective of the plan: scaled (default) or the paper's penalty form",
    )
    parser.add_argument(
        "--ablation-objective",
        choices=("penalty", "scaled"),
        default="penalty",
        help="objective of the ablation: the paper's penalty form (default) or scaled",
    )
    add_jobs(parser, "the ablation")
    parser.add_argument(
        "--torque-limits",
        choices=("file", "robot", "off"),
        default="file",
        help="torque limits of the plan: file (default: the task file's [limits] torque_nm or "
        "torque = \"robot\"; none for the paper's case), robot (the robot's effort limits "
        "from its URDF / DH file) or off",
    )
    loop = parser.add_mutually_exclusive_group()
    loop.add_argument(
        "--closed-loop",
        dest="closed_loop",
        action="store_const",
        const=True,
        default=None,
        help="simulate the plans in closed loop for the report (default: when the robot has "
        "inertias and the motions last at most 40 s in all)",
    )
    loop.add_argument(
        "--no-closed-loop", dest="closed_loop", action="store_const", const=False,
        help="do not simulate the plans",
    )  # fmt: skip
    add_model_error(parser, old_alias=True)
    add_no_toppra(parser)
    from planner.commands._common import add_route_arguments

    add_route_arguments(parser)
    parser.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    add_quiet(parser)


#: Runs per algorithm of the ablation for the paper's case (its Table 9: 30 runs).
PAPER_RUNS = 30


def ablation_runs(runs: int | None, case: object) -> int:
    """The ablation's runs per algorithm: ``runs`` when given (``--runs N``), else
    :data:`PAPER_RUNS` for the paper's case and 0 for a user's task (the ablation is the
    paper's study; a task file plans, checks and compares, nothing more)."""
    if runs is not None:
        return int(runs)
    return PAPER_RUNS if getattr(case, "paper", None) is not None else 0


#: What the user reads beside each phase's bar.
PHASE_LABELS: dict[str, str] = {
    "reference": "reference optima",
    "per_joint": "per-joint optima",
    "synchronize": "shared timing",
    "toppra": "TOPP-RA",
    "jerk_limited": "jerk-limited plan",
    "dynamics": "torques, closed loop",
    "write": "writing outputs",
    "ablation": "ablation (alongside)",
    "clearance": "clearance rounds",
    "torque": "torque stages",
    "route": "routing blocked segments (OMPL)",
    # planner pareto
    "front": "Pareto front (evaluations)",
    "front_torque": "dense torque check (fronts)",
    "front_clearance": "certified clearance (fronts)",
    "knee": "knee point, planned in full",
}


def phase_label(phase: str) -> str:
    """What the user reads beside ``phase``'s bar (:data:`PHASE_LABELS`; a weighted-sum
    sweep ``weighted_sum/NAME`` of planner pareto as ``weighted sums NAME (evaluations)``)."""
    if phase.startswith("weighted_sum/"):
        return f"weighted sums {phase.split('/', 1)[1]} (evaluations)"
    return PHASE_LABELS.get(phase, phase)


def counted_label(phase: str) -> str:
    """The label of a phase counted without a total, with its stated maximum (the clearance
    rounds: at most :data:`planner.timing.lazy.MAX_ROUNDS` more per polynomial timing,
    :data:`planner.timing.knot_states.LAZY_ROUNDS` per jerk-limited one)."""
    if phase == "clearance":
        from planner.timing.knot_states import LAZY_ROUNDS
        from planner.timing.lazy import MAX_ROUNDS

        return (f"clearance rounds (at most {MAX_ROUNDS} per polynomial timing, "
                f"{LAZY_ROUNDS} per jerk-limited one)")  # fmt: skip
    return phase_label(phase)


class _LineBar:
    """A phase's progress where stderr is not a terminal (a file, a pipe): counted like a tqdm
    bar, written once, as one line in tqdm's format (:meth:`tqdm.tqdm.format_meter`), when the
    phase reaches its total or ends, so the log holds each phase's final count and no cursor
    movement, carriage return or line of spaces."""

    def __init__(self, desc: str, total: int | None, bar_format: str | None) -> None:
        self.desc, self.total, self.bar_format = desc, total, bar_format
        self.n = 0
        self._t0 = time.monotonic()
        self._closed = False

    def update(self, n: int = 1) -> None:
        self.n += n
        if self.total is not None and self.n >= self.total:
            self.close()  # the phase is done: its line now, with its own elapsed time

    def refresh(self) -> None:
        """Nothing: the line is written when the phase ends."""

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        from tqdm import tqdm

        line = tqdm.format_meter(self.n, self.total, time.monotonic() - self._t0, ncols=100,
                                 prefix=self.desc, bar_format=self.bar_format)  # fmt: skip
        print(line, file=sys.stderr, flush=True)


class Progress:
    """tqdm bars on stderr with known totals: one per phase the user waits for, one after the
    other on the first line, and the phases that run alongside them
    (:data:`planner.case.progress.PARALLEL_PHASES`: the ablation's worker processes) on a line
    of their own below. Called from the planning thread and the ablation's result thread.
    ``enabled=False`` (``--quiet``) shows nothing."""

    def __init__(self, enabled: bool, totals: dict[str, int] | None = None) -> None:
        import threading

        self.enabled = enabled
        self.totals = dict(totals or {})
        self.bars: dict = {}
        self._current: str | None = None
        self._lock = threading.RLock()

    def _bar(self, phase: str, total: int | None, announced: bool) -> Any:
        from tqdm import tqdm

        from planner.case.progress import NESTED_PHASES, PARALLEL_PHASES

        if phase in PARALLEL_PHASES:
            position = 1
        elif announced and phase not in NESTED_PHASES:  # in sequence: the one before is done
            position = 0
            if self._current is not None and self._current in self.bars:
                self.bars.pop(self._current).close()
            self._current = phase
        else:  # a phase inside another (routing, clearance rounds): a line of its own
            position = 2
        desc = phase_label(phase) if total is not None else counted_label(phase)
        fmt = None if total is not None else "{desc}: {n_fmt} [{elapsed}]"
        if not bool(getattr(sys.stderr, "isatty", lambda: False)()):
            # into a file or a pipe: one line per phase when it ends, no cursor movement
            bar = _LineBar(desc, total, fmt)
            self.bars[phase] = bar
            return bar
        bar = tqdm(
            total=total,
            desc=desc,
            file=sys.stderr,
            leave=False,
            dynamic_ncols=True,
            position=position,
            mininterval=0.2 if position == 1 else 0.0,  # a phase in sequence: a few long steps
            bar_format=fmt,
        )
        self.bars[phase] = bar
        return bar

    def start(self, phase: str, total: int) -> None:
        """A phase of ``total`` steps begins (:func:`planner.case.progress.start_phase`)."""
        if not self.enabled:
            return
        with self._lock:
            if phase in self.bars:
                self.bars.pop(phase).close()
            self._bar(phase, total, announced=True)

    def __call__(self, phase: str, steps: int) -> None:
        if not self.enabled:
            return
        with self._lock:
            bar = self.bars.get(phase)  # (a tqdm without a total has no truth value)
            if bar is None:
                bar = self._bar(phase, self.totals.get(phase), False)
            bar.update(steps)
            if bar.total is not None and bar.n >= bar.total:
                bar.refresh()  # the last step is shown before the bar goes

    def close(self) -> None:
        with self._lock:
            for bar in self.bars.values():
                bar.close()
            self.bars.clear()


def _summary(rd: dict, out: Path, wall: float) -> str:
    from planner.report.captions import plan_label

    lines = []
    pj = rd["per_joint"]
    n_seg = len(rd["synchronized_coupled"]["durations_s"])
    show = n_seg <= 6
    if pj is not None:
        segs = "".join(f" {'t' + str(i + 1):>8}" for i in range(n_seg)) if show else ""
        lines.append(f"{'joint':>5}{segs} {'total':>8} {'ref.opt':>8}")
        for j, (d, ref) in enumerate(
            zip(pj["durations_s"], pj["reference_optimum_s"], strict=True)
        ):
            cells = "".join(f" {v:8.4f}" for v in d) if show else ""
            lines.append(f"{j + 1:>5}{cells} {sum(d):8.4f} {ref:8.4f}")
    for key, label in (
        ("synchronized_max", "max-sync"),
        ("synchronized_coupled", "coupled"),
        ("manual", "manual"),
    ):
        s = rd[key]
        if s is None:
            continue
        d = s["durations_s"]
        terms = " + ".join(f"{v:.4f}" for v in d) if show else f"{len(d)} segments"
        lines.append(
            f"{label:>8}: {terms} = {s['total_s']:.4f} s "
            f"({'feasible' if s['feasible'] else 'INFEASIBLE'})"
        )
    lines.append(
        f"    plan: {plan_label(rd['plan'], rd['n_waypoints'])} {rd['plan_total_s']:.4f} s "
        f"({rd.get('method_reason')}); polynomial timing from {rd.get('planned_by')}"
    )
    if rd["reduction_vs_manual_percent"] is not None:
        lines.append(f"reduction vs manual: {rd['reduction_vs_manual_percent']:.2f} % shorter")
    for c in rd.get("comparison", [])[1:]:
        lines.append(f"{c['label']}: {c['total_s']:.4f} s")
    ro = rd.get("route")
    if ro:
        segs = ", ".join(
            f"segment {s['segment']}: {len(s['via_points_rad'])} via point(s) in "
            f"{s['route_s']:.2f} s"
            for s in ro["segments"]
        )
        lines.append(f"   route: OMPL {ro['planner']} added {ro['n_added']} via point(s) ({segs})")
    cl = rd.get("clearance")
    if cl:
        p = cl["plan"]
        lines.append(
            f"clearance: keeps {cl['margin_m'] * 1e3:.4g} mm (closest "
            f"{p['min_distance_m'] * 1e3:.1f} mm, {' - '.join(p['closest_pair'])} at t = "
            f"{p['time_of_closest_approach_s']:.3f} s,"
            f" certified >= {p['certified_lower_bound_m'] * 1e3:.1f} mm)"
        )
    tq = rd.get("torque")
    if tq:
        jl = tq.get("jerk_limited")
        if not tq.get("polynomial_feasible", True):
            poly = (f"polynomial plan infeasible under them (its kinematic timing "
                    f"{tq['total_s']:.4f} s: {tq['check']['max_ratio']:.4f} x limit)")  # fmt: skip
        else:
            poly = (f"plan {tq['total_s']:.4f} s (kinematic {tq['kinematic_total_s']:.4f} s), "
                    f"dense check {tq['check']['max_ratio']:.4f} x limit")  # fmt: skip
        if jl:
            poly += (f"; jerk-limited {jl['total_s']:.4f} s, dense check "
                     f"{jl['check']['max_ratio']:.4f} x limit")  # fmt: skip
        lines.append(f" torque: {'binding' if tq['binds'] else 'not binding'}, {poly}")
    ab = rd["ablation"]
    if ab["runs"]:
        stats = ", ".join(
            f"{n} {ab[n]['mean']:.6f}+-{ab[n]['std']:.1e}"
            for n in ("FHO", "Tent-FHO", "TFHO", "PSO")
            if n in ab and ab[n]["mean"] is not None
        )
        lines.append(f"ablation (joint {ab['joint']}, {ab['runs']} runs): {stats}")
    lines.append(f"wrote {out} in {wall:.1f} s")
    return "\n".join(lines)


def _command_line() -> str:
    """The command that was run, for the report (``python -m planner`` shown as ``planner``)."""
    argv0 = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "planner"
    if argv0 in ("__main__.py", "planner", "-c", ""):
        return shlex.join(["planner", *sys.argv[1:]])
    return shlex.join(
        ["python", f"scripts/{argv0}" if argv0.endswith(".py") else argv0, *sys.argv[1:]]
    )


def run(args: argparse.Namespace) -> int:
    """Run the pipeline; bad input raises (the CLI turns it into one line, exit 2)."""
    t_start = time.perf_counter()
    # an explicit output folder is checked before anything is read or planned
    if args.out is not None:
        prepare_output_dir(args.out, force=getattr(args, "force", False))
    if args.waypoints is not None:  # a [[moves]] program: planner.cartesian
        from planner.cartesian.cli import is_moves_file, run_moves

        if is_moves_file(args.waypoints):
            from planner.families import family_for_task

            family_for_task(args.family, "moves")  # 353 / jerk-limited: one line, exit 2
            return run_moves(args, command=_command_line())
    if args.family is not None:  # cartesian on a waypoint task: one line, exit 2
        from planner.families import family_for_task

        family_for_task(args.family, "waypoints", what="--family")
    from planner.case import plan_case

    if args.fes < 1:
        raise InputError(f"--fes must be >= 1 evaluation, got {args.fes}")
    if args.pop < 3:
        raise InputError(f"--pop must be >= 3, got {args.pop}")
    if args.runs is not None and args.runs < 0:
        raise InputError(f"--runs must be >= 0, got {args.runs}")
    if args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    e = args.model_error
    if not (-1.0 < e <= 10.0):
        raise InputError(f"--model-error must be in (-1, 10], got {e!r}")
    from planner.commands._common import case_from_args
    from planner.commands._common import route_settings as _route_settings

    route_settings = _route_settings(args)

    case = case_from_args(args.robot, args.waypoints, args.limits, prog="planner plan")
    if args.waypoints is None:
        out = args.out or Path("out") / "irb2600"
    else:
        out = args.out or Path("out") / Path(case.robot.name).stem
    if args.out is None:  # the default folder, checked before the planning starts
        prepare_output_dir(out, force=getattr(args, "force", False))
    from planner.case.torque import apply_torque_mode

    apply_torque_mode(case, args.torque_limits)
    runs = ablation_runs(args.runs, case)
    progress = Progress(enabled=not args.quiet)
    try:
        res = plan_case(
            case,
            algorithm=args.algorithm,
            max_fes=args.fes,
            pop_size=args.pop,
            runs=runs,
            seed=args.seed,
            objective=args.objective,
            method=args.family,
            per_joint=args.per_joint,
            closed_loop=args.closed_loop,
            closed_loop_model_error=args.model_error,
            toppra=not args.no_toppra,
            ablation_objective=args.ablation_objective,
            n_jobs=args.jobs,
            progress=progress,
            defer_ablation=True,  # it keeps running while the outputs are made
            route=args.route,
            route_settings=route_settings,
        )
        from planner.case.plan import sample_step_note

        note = sample_step_note(res)
        if note is not None:  # what is written differs from the documented 10 ms: always said
            print(f"planner plan: note: {note}", file=sys.stderr)
        try:
            # imported here: matplotlib and meshcat load while the ablation workers compute
            from planner.report.write import write_outputs

            rd = write_outputs(
                res,
                out,
                command=_command_line(),
                animation=not args.no_animation,
                progress=progress,
            )
        finally:
            res.close()
    finally:
        progress.close()
    if not args.quiet:
        print(_summary(rd, out, time.perf_counter() - t_start))
    return 0
