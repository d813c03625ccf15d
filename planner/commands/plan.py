"""``planner plan``: plan a time-optimal 3-5-3 trajectory and write the report folder.

With no ``--waypoints`` and an IRB 2600 robot it runs the paper's case (Section 4.2); with
``--waypoints FILE.toml`` it plans any robot the planner loads (format:
:mod:`planner.case.waypoints`). Outputs (atomic): report.md, report.json, trajectory.csv,
figures/, animation.html.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from planner._io import data_path, prepare_output_dir
from planner.errors import InputError

PAPER_ROBOTS = ("irb2600-paper", "irb2600")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``planner plan`` (also used by ``scripts/plan_irb2600.py``)."""
    parser.add_argument(
        "--robot",
        default="irb2600-paper",
        help="robot name (default irb2600-paper: the paper's model)",
    )
    parser.add_argument(
        "--waypoints",
        type=data_path,
        default=None,
        help="waypoint TOML file (required unless the robot is an IRB 2600; robots/... paths "
        "also resolve to the installed data)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default out/irb2600 or out/<robot>); replaced whole, so it must be "
        "new, empty or an earlier planner output (see --force)",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace --out even if it is a non-empty folder the planner did not write",
    )
    parser.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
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
        "--runs", type=int, default=30, help="ablation runs per algorithm (default 30; 0 skips it)"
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
    parser.add_argument(
        "--jobs", type=int, default=2, help="processes for the ablation (default 2)"
    )
    parser.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    parser.add_argument("--quiet", action="store_true", help="no progress bars, no summary")


class _Progress:
    """tqdm bars on stderr, one per phase."""

    def __init__(self, totals: dict[str, int], enabled: bool) -> None:
        self.totals = totals
        self.enabled = enabled
        self.bars: dict = {}

    def __call__(self, phase: str, steps: int) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        if phase not in self.bars:
            for bar in self.bars.values():  # one bar at a time: the previous phase is done
                bar.close()
            self.bars[phase] = tqdm(
                total=self.totals.get(phase),
                desc=phase,
                file=sys.stderr,
                leave=False,
                dynamic_ncols=True,
            )
        self.bars[phase].update(steps)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


def _summary(rd: dict, out: Path, wall: float) -> str:
    lines = []
    pj = rd["per_joint"]
    lines.append(f"{'joint':>5} {'t1':>8} {'t2':>8} {'t3':>8} {'total':>8} {'ref.opt':>8}")
    for j, (d, ref) in enumerate(zip(pj["durations_s"], pj["reference_optimum_s"], strict=True)):
        lines.append(f"{j + 1:>5} {d[0]:8.4f} {d[1]:8.4f} {d[2]:8.4f} {sum(d):8.4f} {ref:8.4f}")
    for key, label in (
        ("synchronized_max", "max-sync"),
        ("synchronized_coupled", "coupled"),
        ("manual", "manual"),
    ):
        s = rd[key]
        d = s["durations_s"]
        lines.append(
            f"{label:>8}: {d[0]:.4f} + {d[1]:.4f} + {d[2]:.4f} = {s['total_s']:.4f} s "
            f"({'feasible' if s['feasible'] else 'INFEASIBLE'})"
        )
    lines.append(f"reduction vs manual: {rd['reduction_vs_manual_percent']:.2f} %")
    tp = rd["toppra"]
    if tp.get("same_path_total_s") is not None:
        lines.append(
            f"TOPP-RA: same path {tp['same_path_total_s']:.4f} s, cubic spline "
            f"{tp['spline_path_total_s']:.4f} s"
        )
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
    # the output folder is checked before any work (planner._io.prepare_output_dir)
    default = "irb2600" if args.waypoints is None else str(args.robot)
    prepare_output_dir(args.out or Path("out") / default, force=getattr(args, "force", False))
    from planner.case.pipeline import (
        ABLATION_ALGORITHMS,
        case_from_spec,
        load_paper_case,
        plan_case,
    )

    if args.fes < 1:
        raise InputError(f"--fes must be >= 1 evaluation, got {args.fes}")
    if args.pop < 3:
        raise InputError(f"--pop must be >= 3, got {args.pop}")
    if args.runs < 0:
        raise InputError(f"--runs must be >= 0, got {args.runs}")
    if args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    if args.waypoints is None:
        if args.robot not in PAPER_ROBOTS:
            from planner.kinematics.robot import robot_names

            if args.robot not in robot_names():
                raise InputError(
                    f"unknown robot {args.robot!r}; valid names: {', '.join(robot_names())}"
                )
            raise InputError(
                f"--waypoints FILE.toml is required for robot {args.robot!r} (only the IRB 2600 "
                "has a built-in case)"
            )
        preset = args.limits or ("datasheet" if args.robot == "irb2600" else "paper")
        case = load_paper_case(preset)
        out = args.out or Path("out") / "irb2600"
    else:
        if args.limits is not None:
            raise InputError(
                "--limits applies to the built-in IRB 2600 case only; the limits of "
                f"{args.waypoints} come from its [limits] table"
            )
        from planner.case.waypoints import load_waypoints
        from planner.kinematics.robot import Robot

        robot = Robot.load(args.robot)
        spec = load_waypoints(args.waypoints)
        case = case_from_spec(robot, spec, robot_name=args.robot)
        out = args.out or Path("out") / args.robot
    progress = _Progress(
        {
            "reference": case.n,
            "per_joint": case.n,
            "ablation": len(ABLATION_ALGORITHMS) * args.runs,
        },
        enabled=not args.quiet,
    )
    try:
        res = plan_case(
            case,
            algorithm=args.algorithm,
            max_fes=args.fes,
            pop_size=args.pop,
            runs=args.runs,
            seed=args.seed,
            objective=args.objective,
            ablation_objective=args.ablation_objective,
            n_jobs=args.jobs,
            progress=progress,
            defer_ablation=True,  # it keeps running while the outputs are made
        )
        try:
            # imported here: matplotlib and meshcat load while the ablation workers compute
            from planner.case.report import write_outputs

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
