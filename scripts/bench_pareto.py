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


def main(argv: list[str] | None = None) -> int:
    p = _Parser(prog="bench_pareto.py", description=__doc__.splitlines()[0])
    p.add_argument("--fes", type=int, default=20000, help="evaluation budget per method")
    p.add_argument("--points", type=int, default=50, help="population / weight vectors")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--cases", default="zdt1,zdt2,dtlz2,bent")
    p.add_argument("--ws-pop", type=int, default=20, help="population of each weighted run")
    p.add_argument("--figures", type=Path, default=None, help="folder for one PNG per case")
    p.add_argument("--write-docs", action="store_true")
    args = p.parse_args(argv)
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
