"""Benchmark: the 6-move IRB 2600 program (robots/tasks/irb2600_moves.toml) planned as
Cartesian moves: the jerk-limited duration against TOPP-RA on the same path (target: within
10 %) and the compute time (IK, TOPP-RA, jerk-limited timing, total; best of ``--repeats``).

    PYTHONPATH=. python scripts/bench_cartesian.py [--repeats 3] [--task FILE] [--write-docs]

Prints a table; ``--write-docs`` replaces the block between ``<!-- bench_cartesian:begin -->``
and ``<!-- bench_cartesian:end -->`` in docs/cartesian.md. The machine is shared (2 cores, other
jobs running): the times are pessimistic.
"""

from __future__ import annotations

import argparse
import platform
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner import Robot  # noqa: E402
from planner._io import write_text_atomic  # noqa: E402
from planner.cartesian.moves import load_moves  # noqa: E402
from planner.cartesian.plan import plan_moves  # noqa: E402

DOC = ROOT / "docs" / "cartesian.md"
BEGIN, END = "<!-- bench_cartesian:begin -->", "<!-- bench_cartesian:end -->"


def run(task_path: Path, repeats: int) -> tuple[object, dict[str, float]]:
    """Plan ``repeats`` times; the last plan and the best compute time per stage (s)."""
    task = load_moves(task_path)
    robot = Robot.load(task.robot or "irb2600")
    best: dict[str, float] = {}
    plan = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = plan_moves(task, robot)
        wall = time.perf_counter() - t0
        for k, v in {**plan.compute_s, "wall": wall}.items():
            best[k] = min(best.get(k, float("inf")), v)
    return plan, best


def table(plan, best: dict[str, float], task_path: Path) -> str:
    rows = [
        f"Program `{task_path.relative_to(ROOT) if task_path.is_relative_to(ROOT) else task_path}`"
        f" ({len(plan.task.moves)} moves, {len(plan.segments)} rest-to-rest segments, IK "
        f"{plan.solver}); measured {time.strftime('%Y-%m-%d')} on {platform.machine()} "
        "(shared 2-core machine, under load).",
        "",
        "| segment (moves) | jerk-limited (s) | TOPP-RA (s) | gap |",
        "|---|---|---|---|",
    ]
    for sg in plan.segments:
        mv = ", ".join(map(str, sorted(set(sg.ik.moves.tolist()))))
        rows.append(
            f"| {mv} ({sg.ik.kind}) | {sg.duration:.4f} | {sg.toppra_duration:.4f} | "
            f"{100 * (sg.duration / sg.toppra_duration - 1):.1f} % |"
        )
    ok = "met" if plan.gap <= 0.10 else "NOT met"
    rows += [
        f"| **program** | **{plan.duration:.4f}** | **{plan.toppra_duration:.4f}** | "
        f"**{100 * plan.gap:.1f} %** (target 10 %: {ok}) |",
        "",
        f"Compute (best of the repeats): IK {best['ik']:.3f} s, TOPP-RA {best['toppra']:.3f} s, "
        f"jerk-limited timing {best['jerk_limited']:.3f} s, plan_moves total {best['wall']:.3f} s.",
    ]
    return "\n".join(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--task", type=Path, default=ROOT / "robots" / "tasks" / "irb2600_moves.toml")
    ap.add_argument("--write-docs", action="store_true", help="update docs/cartesian.md")
    args = ap.parse_args()
    plan, best = run(args.task, max(1, args.repeats))
    text = table(plan, best, args.task.resolve())
    print(text)
    if args.write_docs:
        doc = DOC.read_text(encoding="utf-8")
        if BEGIN not in doc or END not in doc:
            print(f"{DOC}: no {BEGIN} ... {END} block", file=sys.stderr)
            return 2
        new = re.sub(
            re.escape(BEGIN) + r".*?" + re.escape(END),
            lambda _m: f"{BEGIN}\n{text}\n{END}",
            doc,
            flags=re.S,
        )
        write_text_atomic(DOC, new)
        print(f"updated {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
