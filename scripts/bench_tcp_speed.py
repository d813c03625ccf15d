"""Benchmark of the TCP speed limit: what slowing down where the tool is fast saves against a
uniform slow-down, for both families (docs/tcp-speed.md).

For every task (robots/tasks/<name>.toml) and family: the plan without the limit (its total and
its dense TCP peak), that plan slowed down uniformly onto the limit (total x peak / limit), and
the plan with ``[limits] tcp_speed_m_s`` (its total, its dense peak, its compute time).

    python scripts/bench_tcp_speed.py                       # ur5_4, ur5_6, ur5_10 at 0.5 m/s
    python scripts/bench_tcp_speed.py --tasks ur5_4 --limit 0.3
    python scripts/bench_tcp_speed.py --write-docs          # also the table in docs/tcp-speed.md
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- bench_tcp_speed:begin -->", "<!-- bench_tcp_speed:end -->"


def measure(task: str, limit: float, fes: int) -> list[dict]:
    """One row per family of ``task`` (see the module docstring)."""
    from planner import Robot
    from planner.case.plan import case_from_spec, plan_case
    from planner.case.waypoints import load_waypoints
    from planner.constraints.tcp_speed import TcpSpeedLimit

    spec = load_waypoints(ROOT / "robots" / "tasks" / f"{task}.toml")
    robot = Robot.load(spec.robot)
    rows = []
    for family in ("353", "jerk-limited"):
        free = case_from_spec(robot, spec)
        kw = dict(method=family, runs=0, n_jobs=1, toppra=False, max_fes=fes, dynamics=False)
        plain = plan_case(free, **kw)
        tcp = TcpSpeedLimit(robot, limit)
        c0 = tcp.check(plain.trajectory)
        # as the task file's [limits] tcp_speed_m_s would give it
        limited = case_from_spec(robot, replace(spec, constraint_specs={"tcp_speed": _spec(limit)}))
        t0 = time.perf_counter()
        res = plan_case(limited, **kw)
        wall = time.perf_counter() - t0
        c1 = tcp.check(res.trajectory)
        uniform = plain.plan_total_s * max(c0.ratio, 1.0)
        rows.append(dict(
            task=task, family=family, free_s=plain.plan_total_s, free_peak=c0.peak,
            uniform_s=uniform, ours_s=res.plan_total_s, ours_peak=c1.peak, wall_s=wall,
        ))  # fmt: skip
    return rows


def _spec(limit: float):
    from planner.case.hooks.tcp_speed import TcpSpeedSpec

    return TcpSpeedSpec(limit)


def table(rows: list[dict], limit: float) -> str:
    head = (
        f"| task | family | no limit (s) | its TCP peak (m/s) | uniform slow-down onto {limit:g} "
        "m/s (s) | with the limit (s) | its TCP peak (m/s) | saved vs uniform | compute (s) |"
    )
    L = [head, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(
            f"| {r['task']} | {r['family']} | {r['free_s']:.4f} | {r['free_peak']:.4f} | "
            f"{r['uniform_s']:.4f} ({r['uniform_s'] / r['free_s']:.2f} x) | {r['ours_s']:.4f} "
            f"({r['ours_s'] / r['free_s']:.2f} x) | {r['ours_peak']:.4f} | "
            f"{(1 - r['ours_s'] / r['uniform_s']) * 100:.1f} % | {r['wall_s']:.1f} |"
        )
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["ur5_4", "ur5_6", "ur5_10"])
    ap.add_argument("--limit", type=float, default=0.5, help="TCP speed limit (m/s)")
    ap.add_argument("--fes", type=int, default=15000, help="optimizer budget (evaluations)")
    ap.add_argument("--write-docs", action="store_true", help="write the table into the docs")
    args = ap.parse_args(argv)
    rows = [r for t in args.tasks for r in measure(t, args.limit, args.fes)]
    text = table(rows, args.limit)
    print(text)
    if args.write_docs:
        doc = ROOT / "docs" / "tcp-speed.md"
        s = doc.read_text(encoding="utf-8")
        i, j = s.index(BEGIN) + len(BEGIN), s.index(END)
        note = (f"\n\nMeasured with `python scripts/bench_tcp_speed.py --write-docs` (limit "
                f"{args.limit:g} m/s, --fes {args.fes}; compute times on a shared 2-core VM under "
                "load).\n\n")  # fmt: skip
        doc.write_text(s[:i] + note + text + "\n\n" + s[j:], encoding="utf-8")
        print(f"wrote {doc.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
