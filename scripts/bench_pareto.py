#!/usr/bin/env python
"""Pareto fronts at the same budget: pymoo (NSGA-II / NSGA-III) beside weighted sums of ours.

Usage::

    python scripts/bench_pareto.py [--fes 20000] [--points 50] [--seeds 3]
        [--cases zdt1,zdt2,dtlz2,bent] [--ws-pop 20] [--figures DIR] [--write-docs]

For each case (ZDT1: convex front, 30 variables; ZDT2: concave front, 30 variables; DTLZ2: 3
objectives, spherical front, 12 variables; "bent": 5 variables, a front convex for f1 < 0.5
and concave after) it runs, at the same total budget ``--fes``:

- ``minimize_pareto`` with its default method (NSGA-II for 2 objectives, NSGA-III for 3) and a
  population of ``--points`` (the front has at most that many points);
- ``weighted_sum_front`` with TFHO and with PSO, ``--points`` weight vectors (3 objectives:
  the largest simplex lattice with at most that many), each run ``fes / points`` evaluations
  with a population of ``--ws-pop``; the front is the runs' bests (``points="bests"``);
- the same TFHO weighted sums with ``points="all"`` (every evaluated point archived), to show
  how much of the gap is the method and how much the search.

It prints, per method, the median over ``--seeds`` seeds of: the wall time of the run (the
"time to a front of --points points"), the number of front points, the hypervolume over the
true front's (closed form; reference point 1.1 in every objective), the hypervolume ratio
pymoo / that method, the number of front points inside the concave part of the front (ZDT2:
0.02 < f1 < 0.98; bent: from the tangent point of the convex hull to 0.98), and the
evaluations after which the run's hypervolume first reached 99 % of its final value.
``--figures DIR`` writes one PNG per case (seed 0: pymoo's front, TFHO's weighted sums, the
true front). ``--write-docs`` writes the table into the "Benchmark" section of docs/pareto.md
(between its ``bench_pareto`` markers). The host is shared: times are indicative; the load
average is printed with them.

``--planning`` benchmarks planning fronts instead (:func:`planner.case.pareto.plan_pareto`):
time vs mechanical energy of the IRB 2600 paper case (3-5-3 durations, estimated inertias:
ASSUMPTION) and of the 6-waypoint UR5 task (``robots/tasks/ur5_6.toml``; ``ur5-6-jl``: its
jerk-limited family), pymoo with a population of ``--points`` beside the weighted sums of
TFHO and PSO (``--ws-weights`` weight vectors, population ``--ws-pop``), all at the same
budget ``--fes`` and one reference point per case and seed. It prints the time to the front
(wall of the pymoo run), the front points, the hypervolume ratio pymoo / each weighted sum
and the evaluations to 99 % of the final hypervolume. With ``--write-docs`` it writes that
table into docs/performance.md (``bench_pareto_planning`` markers), the paper case's front
into docs/pareto.md (``pareto_paper`` markers) and its figure to docs/pareto-irb2600.png::

    python scripts/bench_pareto.py --planning [--fes 5000] [--points 50] [--seeds 3]
        [--planning-cases paper,ur5-6,ur5-6-jl] [--ws-weights 10] [--ws-pop 20] [--write-docs]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner._io import REPO_ROOT, write_text_atomic
from planner._machine import cpu_model, nproc


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


BENT_A = 0.15


def _bent_h(f: np.ndarray) -> np.ndarray:
    return 1.0 - f - BENT_A * np.sin(2.0 * np.pi * f)


def bent(X: np.ndarray) -> np.ndarray:
    """``(m, dim) -> (m, 2)``: f1 = x1, f2 = g h(x1), h = 1 - f - 0.15 sin(2 pi f).

    The front (g = 1 at x_i = 0.5 for i >= 2) is convex for f1 < 0.5, concave after;
    hypervolume to (1.1, 1.1) in closed form: 1.1 - 1/2 + 0.1 * 1.1 = 0.71.
    """
    g = 1.0 + 9.0 / (X.shape[1] - 1) * ((X[:, 1:] - 0.5) ** 2).sum(axis=1)
    return np.column_stack([X[:, 0], g * _bent_h(X[:, 0])])


def _bent_tangent() -> float:
    from scipy.optimize import brentq

    def dh(f: float) -> float:
        return -1.0 - 2.0 * np.pi * BENT_A * np.cos(2.0 * np.pi * f)

    return float(brentq(lambda f: _bent_h(f) + dh(f) * (1.0 - f), 1e-3, 0.5))


@dataclass(frozen=True)
class Case:
    """A benchmark problem with a front known in closed form."""

    name: str
    func: object
    bounds: np.ndarray
    k: int
    true_hv: float
    concave: tuple[float, float] | None  # f1 range of the unsupported (concave) part
    truth: np.ndarray  # (q, k) points of the true front, for figures
    note: str


def cases() -> dict[str, Case]:
    from pymoo.problems import get_problem

    from planner.optimize import simplex_lattice

    f = np.linspace(0.0, 1.0, 400)
    out = {}
    for name, integral, h, concave, note in (
        ("zdt1", 1 / 3, lambda f: 1 - np.sqrt(f), None, "convex front, 30 variables"),
        ("zdt2", 2 / 3, lambda f: 1 - f**2, (0.02, 0.98), "concave front, 30 variables"),
    ):
        p = get_problem(name, n_var=30)
        out[name] = Case(name, p.evaluate, np.column_stack([p.xl, p.xu]), 2,
                         1.1 - integral + 0.1 * 1.1, concave, np.c_[f, h(f)], note)
    p = get_problem("dtlz2", n_var=12)
    W = simplex_lattice(3, 30)
    out["dtlz2"] = Case("dtlz2", p.evaluate, np.column_stack([p.xl, p.xu]), 3,
                        1.1**3 - math.pi / 6, None, W / np.linalg.norm(W, axis=1, keepdims=True),
                        "3 objectives, spherical front, 12 variables")
    t = _bent_tangent()
    out["bent"] = Case("bent", bent, np.array([[0.0, 1.0]] * 5), 2, 1.1 - 0.5 + 0.11,
                       (t + 0.02, 0.98), np.c_[f, _bent_h(f)],
                       f"convex then concave front (unsupported for f1 > {t:.3f}), 5 variables")
    return out


@dataclass
class Row:
    method: str
    times: list[float]
    points: list[int]
    hv: list[float]
    concave: list[int]
    to99: list[int]


def _to99(res) -> int:
    hv = res.history.hypervolume
    if res.hypervolume <= 0:
        return int(res.nfev)
    return int(res.history.nfev[int(np.argmax(hv >= 0.99 * res.hypervolume))])


def run_case(case: Case, fes: int, points: int, seeds: int, ws_pop: int, fig_dir: Path | None):
    from planner.optimize import minimize_pareto, weighted_sum_front

    ref = np.full(case.k, 1.1)
    methods = [
        ("pymoo", lambda s: minimize_pareto(case.func, case.bounds, pop_size=points,
                                            max_fes=fes, seed=s, ref_point=ref, strict=False)),
        ("ws-tfho", lambda s: weighted_sum_front(case.func, case.bounds, "tfho", points, fes, s,
                                                 ref_point=ref, pop_size=ws_pop, strict=False)),
        ("ws-pso", lambda s: weighted_sum_front(case.func, case.bounds, "pso", points, fes, s,
                                                ref_point=ref, pop_size=ws_pop, strict=False)),
        ("ws-tfho all", lambda s: weighted_sum_front(case.func, case.bounds, "tfho", points,
                                                     fes, s, ref_point=ref, pop_size=ws_pop,
                                                     points="all", strict=False)),
    ]
    rows, first = [], {}
    for label, fn in methods:
        row = Row(label, [], [], [], [], [])
        for s in range(seeds):
            t = time.perf_counter()
            res = fn(s)
            row.times.append(time.perf_counter() - t)
            row.points.append(res.n_points)
            row.hv.append(res.hypervolume)
            if case.concave is not None:
                lo, hi = case.concave
                row.concave.append(int(np.sum((res.F[:, 0] > lo) & (res.F[:, 0] < hi))))
            row.to99.append(_to99(res))
            if s == 0:
                first[label] = res
        name = res.algorithm if label == "pymoo" else label
        row.method = name if label != "pymoo" else f"{name} (pymoo)"
        rows.append(row)
    if fig_dir is not None:
        from planner.report.pareto_figures import plot_front

        plot_front(first["pymoo"], fig_dir / f"{case.name}.png", knee=True,
                   others=[("weighted sums, TFHO", first["ws-tfho"])], true_front=case.truth,
                   title=f"{case.name}: {fes:,} evaluations each")
    return rows


def _ratio(a: Row, b: Row) -> str:
    """Median hypervolume of ``a`` over ``b``'s ("inf" when ``b``'s front misses the box)."""
    hb = float(np.median(b.hv))
    return f"{float(np.median(a.hv)) / hb:.2f}" if hb > 0 else "inf"


def table(case: Case, rows: list[Row], fes: int, points: int, seeds: int) -> list[str]:
    med = np.median
    lines = [
        f"**{case.name}** ({case.note}; true hypervolume {case.true_hv:.4f} to "
        f"{[1.1] * case.k}); {fes:,} evaluations per method, {points} points, median of "
        f"{seeds} seed(s):",
        "",
        "| method | wall (s) | front points | HV / true | pymoo HV / this | points in the "
        "concave part | evaluations to 99 % of final HV |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        hv = med(r.hv)
        ratio = "-" if r is rows[0] else _ratio(rows[0], r)
        conc = f"{med(r.concave):.0f}" if r.concave else "-"
        lines.append(
            f"| {r.method} | {med(r.times):.2f} | {med(r.points):.0f} | {hv / case.true_hv:.4f} "
            f"| {ratio} | {conc} | {med(r.to99):,.0f} |"
        )
    return lines


def write_docs(text: str) -> None:
    path = REPO_ROOT / "docs" / "pareto.md"
    old = path.read_text(encoding="utf-8")
    pat = re.compile(r"(<!-- bench_pareto:start -->\n).*?(<!-- bench_pareto:end -->)", re.S)
    if not pat.search(old):
        raise SystemExit("docs/pareto.md has no <!-- bench_pareto:start/end --> markers")
    new = pat.sub(lambda m: m.group(1) + text.strip() + "\n" + m.group(2), old, count=1)
    write_text_atomic(path, new)


PLANNING_CASES = ("paper", "ur5-6", "ur5-6-jl")


def planning_case(name: str):
    """``(Case, family, label)`` of a planning benchmark case."""
    from planner.case import case_from_spec, load_paper_case
    from planner.case.waypoints import load_waypoints
    from planner.kinematics.robot import Robot

    if name == "paper":
        return load_paper_case("paper"), "353", "IRB 2600 paper case (3-5-3)"
    spec = load_waypoints(REPO_ROOT / "robots" / "tasks" / "ur5_6.toml")
    case = case_from_spec(Robot.load("ur5"), spec)
    if name == "ur5-6":
        return case, "353", "UR5, 6 waypoints (3-5-5-5-5-3)"
    return case, "jerk-limited", "UR5, 6 waypoints (jerk-limited)"


def run_planning(name: str, args) -> tuple[list[str], object, list[str]]:
    """The table lines of one planning case, the seed-0 plan and the median hypervolume
    ratios pymoo / each weighted sum."""
    case, family, label = planning_case(name)
    rows: dict[str, dict[str, list]] = {}
    first = None
    for s in range(args.seeds):
        from planner.case.pareto import plan_pareto

        plan = plan_pareto(
            case, ("time", "energy"), family, max_fes=args.fes, pop_size=args.points, seed=s,
            weighted_sum=("tfho", "pso"), ws_weights=args.ws_weights, ws_pop=args.ws_pop,
            reference=s == 0,
        )  # fmt: skip
        if s == 0:
            first = plan
        base = plan.comparisons[0].hypervolume
        for c in plan.comparisons:
            r = rows.setdefault(c.label, {"wall": [], "points": [], "ratio": [], "to99": []})
            r["wall"].append(c.wall_s)
            r["points"].append(c.n_points)
            r["ratio"].append(base / c.hypervolume if c.hypervolume > 0 else math.inf)
            r["to99"].append(_to99(c.result))
        print(f"  {name} seed {s}: " + ", ".join(
            f"{c.label} {c.n_points} points HV {c.hypervolume:.5g} ({c.wall_s:.1f} s)"
            for c in plan.comparisons), flush=True)  # fmt: skip
    med = np.median
    ratios = [f"{med(r['ratio']):.3f}" for r in list(rows.values())[1:]]
    lines = [
        f"**{label}** (time vs mechanical energy; {args.fes:,} evaluations per front, pymoo "
        f"population {args.points}, weighted sums {args.ws_weights} weights x population "
        f"{args.ws_pop}; median of {args.seeds} seed(s)):",
        "",
        "| front | wall (s) | front points | pymoo HV / this | evaluations to 99 % of final HV |",
        "|---|---|---|---|---|",
    ]
    for i, (lab, r) in enumerate(rows.items()):
        ratio = "-" if i == 0 else f"{med(r['ratio']):.3f}"
        lines.append(f"| {lab} | {med(r['wall']):.1f} | {med(r['points']):.0f} | {ratio} | "
                     f"{med(r['to99']):,.0f} |")  # fmt: skip
    return lines, first, ratios


def paper_section(plan) -> str:
    """The paper case's front for docs/pareto.md: extremes, knee, hypervolumes."""
    F = plan.front.F
    kn = plan.knee
    rows = [("fastest", int(np.argmin(F[:, 0]))), ("knee", kn.index),
            ("least energy", int(np.argmin(F[:, 1])))]  # fmt: skip
    lines = [
        f"Front of {plan.front.n_points} points ({plan.algorithm}, {plan.max_fes:,} evaluations, "
        f"seed {plan.seed}; torque check: {plan.torque_source}, ASSUMPTION):",
        "",
        "| point | total time (s) | mechanical energy (J) | segment durations (s) |",
        "|---|---|---|---|",
    ]
    for what, i in rows:
        d = " + ".join(f"{v:.3f}" for v in plan.segment_durations[i])
        lines.append(f"| {what} | {F[i, 0]:.4f} | {F[i, 1]:.1f} | {d} |")
    lines.append("")
    if plan.time_optimum_s is not None:
        lines.append(f"The minimum time under the paper's 80 deg/s is {plan.time_optimum_s:.4f} "
                     "s (the reference solver).")  # fmt: skip
    hv = ", ".join(f"{c.label} {c.hypervolume:.5g} ({c.n_points} points)"
                   for c in plan.comparisons)  # fmt: skip
    lines.append(f"Hypervolumes at the common reference point "
                 f"{np.round(plan.ref_point, 3).tolist()} (s, J): {hv}.")  # fmt: skip
    lines += ["", "![IRB 2600 paper case: time vs energy](pareto-irb2600.png)"]
    return "\n".join(lines)


def write_between(path: Path, key: str, text: str) -> None:
    """Replace the text between ``<!-- key:start -->`` and ``<!-- key:end -->`` in ``path``."""
    old = path.read_text(encoding="utf-8")
    pat = re.compile(rf"(<!-- {key}:start -->\n).*?(<!-- {key}:end -->)", re.S)
    if not pat.search(old):
        raise SystemExit(f"{path.name} has no <!-- {key}:start/end --> markers")
    new = pat.sub(lambda m: m.group(1) + text.strip() + "\n" + m.group(2), old, count=1)
    write_text_atomic(path, new)


def main_planning(args, p) -> int:
    names = [c.strip() for c in args.planning_cases.split(",") if c.strip()]
    bad = [c for c in names if c not in PLANNING_CASES]
    if bad or not names:
        p.error(f"--planning-cases: unknown {bad or names}; expected a comma list of "
                f"{list(PLANNING_CASES)}")  # fmt: skip
    la = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines: list[str] = []
    paper = None
    summary = []
    try:
        for name in names:
            tab, plan, ratios = run_planning(name, args)
            lines += tab + [""]
            print("\n".join(tab) + "\n", flush=True)
            summary.append(f"{name} {' / '.join(ratios)}")
            if name == "paper":
                paper = plan
    except Exception as exc:  # one line, exit 2 (planner errors are ValueErrors)
        if isinstance(exc, ValueError):
            print(f"bench_pareto.py: error: {exc}", file=sys.stderr)
            return 2
        raise
    lb = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines += [
        "Hypervolume ratio pymoo / weighted-sum TFHO / weighted-sum PSO at the same budget: "
        + "; ".join(summary) + ".",
        "",
        f"Measured by `python scripts/bench_pareto.py --planning --fes {args.fes} --points "
        f"{args.points} --seeds {args.seeds} --planning-cases {','.join(names)} --ws-weights "
        f"{args.ws_weights} --ws-pop {args.ws_pop}` on {cpu_model()} ({nproc()} CPUs, "
        f"{platform.python_version()}), load average {la:.1f} -> {lb:.1f} (a shared host: "
        "wall times are indicative).",
    ]
    print("\n".join(lines[-3:]))
    if args.write_docs:
        write_between(REPO_ROOT / "docs" / "performance.md", "bench_pareto_planning",
                      "\n".join(lines))  # fmt: skip
        print("\nwrote the Pareto planning section of docs/performance.md")
        if paper is not None:
            from planner.report.pareto_figures import plot_front

            others = [(c.label, c.result) for c in paper.comparisons[1:] if c.n_points]
            plot_front(paper.front, REPO_ROOT / "docs" / "pareto-irb2600.png",
                       labels=[s.axis for s in paper.objectives], others=others,
                       title=(f"IRB 2600 paper case (estimated inertias: ASSUMPTION): "
                              f"{paper.max_fes:,} evaluations per front"))  # fmt: skip
            write_between(REPO_ROOT / "docs" / "pareto.md", "pareto_paper", paper_section(paper))
            print("wrote docs/pareto-irb2600.png and the paper case's front in docs/pareto.md")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = _Parser(prog="bench_pareto.py", description=__doc__.splitlines()[0])
    p.add_argument("--fes", type=int, default=None,
                   help="evaluation budget per method (default 20000; with --planning 5000)")
    p.add_argument("--points", type=int, default=50, help="population / weight vectors")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--cases", default="zdt1,zdt2,dtlz2,bent")
    p.add_argument("--ws-pop", type=int, default=20, help="population of each weighted run")
    p.add_argument("--figures", type=Path, default=None, help="folder for one PNG per case")
    p.add_argument("--write-docs", action="store_true")
    p.add_argument("--planning", action="store_true",
                   help="benchmark planning fronts (the paper case, a UR5 task) instead")
    p.add_argument("--planning-cases", default=",".join(PLANNING_CASES),
                   help=f"with --planning: comma list of {list(PLANNING_CASES)}")
    p.add_argument("--ws-weights", type=int, default=10,
                   help="with --planning: weight vectors of each weighted-sum front")
    args = p.parse_args(argv)
    if args.fes is None:
        args.fes = 5000 if args.planning else 20000
    if args.planning:
        if args.seeds < 1 or args.points < 4 or args.ws_pop < 4 or args.ws_weights < 2:
            p.error("--seeds must be >= 1, --points and --ws-pop >= 4, --ws-weights >= 2")
        return main_planning(args, p)
    known = cases()
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in names if c not in known]
    if bad or not names:
        p.error(f"--cases: unknown {bad or names}; expected a comma list of {sorted(known)}")
    if args.seeds < 1 or args.points < 4 or args.ws_pop < 4:
        p.error(f"--seeds must be >= 1, --points and --ws-pop >= 4, got {args.seeds}, "
                f"{args.points}, {args.ws_pop}")
    if args.fes < args.points * args.ws_pop:
        p.error(f"--fes {args.fes} is below --points x --ws-pop = {args.points * args.ws_pop} "
                "(each weighted run needs one population)")
    la = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = []
    summary = []
    try:
        for name in names:
            case = known[name]
            rows = run_case(case, args.fes, args.points, args.seeds, args.ws_pop, args.figures)
            lines += table(case, rows, args.fes, args.points, args.seeds) + [""]
            summary.append(f"{name} {_ratio(rows[0], rows[1])} / {_ratio(rows[0], rows[2])}")
            print("\n".join(lines[-(len(rows) + 5):]), flush=True)
    except Exception as exc:  # one line, exit 2 (planner errors are ValueErrors)
        if isinstance(exc, ValueError):
            print(f"bench_pareto.py: error: {exc}", file=sys.stderr)
            return 2
        raise
    lb = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines += [
        "Hypervolume ratio pymoo / weighted-sum TFHO / weighted-sum PSO at the same budget: "
        + "; ".join(summary) + ".",
        "",
        f"Measured by `python scripts/bench_pareto.py --fes {args.fes} --points {args.points} "
        f"--seeds {args.seeds} --cases {','.join(names)}` on {cpu_model()} ({nproc()} CPUs, "
        f"{platform.python_version()}), load average {la:.1f} -> {lb:.1f} (a shared host: "
        "wall times are indicative).",
    ]
    print("\n".join(lines[-3:]))
    if args.write_docs:
        write_docs("\n".join(lines))
        print("\nwrote the benchmark section of docs/pareto.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
