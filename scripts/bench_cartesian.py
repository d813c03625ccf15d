"""Benchmark: the 6-move IRB 2600 program (robots/tasks/irb2600_moves.toml) planned as
Cartesian moves: the jerk-limited duration against TOPP-RA on the same path (target: within
10 %) and the compute time (IK, TOPP-RA, jerk-limited timing, total; best of ``--repeats``).

    PYTHONPATH=. python scripts/bench_cartesian.py [--repeats 3] [--task FILE] [--bounds]
        [--write-docs]

Prints a table; ``--bounds`` adds, per rest-to-rest segment, what a jerk-limited motion can
reach at best (:func:`bounds`): every joint's own time-optimal rest-to-rest move under its
velocity, acceleration and jerk limits (ruckig, checked against the closed form of the pure
jerk-limited profile ``T = (32 D / J)^(1/3)`` where that applies; a bound for ANY motion between
the segment's end poses, on the path or not), the 1-DOF rest-to-rest profile of the path
parameter with the loosest joint-derived bounds anywhere on the path (``V`` = TOPP-RA's top
speed, ``A_s = min_j A_j / |q_j'(s)|`` and ``J_s = min_j J_j / |q_j'(s)|`` at their largest;
exact for a joint move, whose ``q'`` is constant; the path curvature terms neglected for a
Cartesian one) and, for the segments under 1 s, a direct numerical optimum of ``s(t)`` (SLSQP
over 40 constant-jerk pieces, every joint's velocity, acceleration and full jerk
``q' sddd + 3 q'' sd sdd + q^(3) sd^3`` and the TCP speed at 4 samples per piece, with the
plan's own margins; then the plan's own dense check of the result). ``--write-docs`` replaces
the block between ``<!-- bench_cartesian:begin -->`` and ``<!-- bench_cartesian:end -->`` in
docs/cartesian.md. The machine is shared (2 cores, other jobs running): the times are
pessimistic.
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
from planner.cartesian.timing import (  # noqa: E402
    CHECK_DT,
    LIMIT_MARGIN,
    TCP_MARGIN,
    _eval_phases,
    _joint_derivatives,
    _tcp_scale,
)

#: Constant-jerk pieces and constraint samples per piece of the numerical optimum.
OCP_PIECES, OCP_SAMPLES = 40, 4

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


def rest_to_rest(D: float, V: float, A: float, J: float) -> float:
    """Duration (s) of ruckig's time-optimal 1-DOF rest-to-rest move over ``|D|``."""
    from ruckig import InputParameter, Ruckig, Trajectory

    if abs(D) < 1e-12:
        return 0.0
    otg, inp, out = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [abs(D)]
    inp.current_velocity = inp.current_acceleration = [0.0]
    inp.target_velocity = inp.target_acceleration = [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [V], [A], [J]
    otg.calculate(inp, out)
    return float(out.duration)


def pure_jerk(D: float, V: float, A: float, J: float) -> float | None:
    """The closed form ``T = (32 |D| / J)^(1/3)`` of the rest-to-rest move whose jerk is +-J
    throughout (four phases of T/4), or ``None`` when its peak acceleration ``J T / 4`` or peak
    speed ``J T^2 / 16`` would exceed ``A`` or ``V``."""
    T = (32.0 * abs(D) / J) ** (1.0 / 3.0)
    return T if J * T / 4.0 <= A and J * T * T / 16.0 <= V else None


def _ocp(plan, k: int) -> tuple[float, float, bool]:
    """Direct numerical optimum of segment ``k``'s ``s(t)`` (module docstring): its duration
    (s), the largest ratio to a limit in a dense check (0.5 ms and both sides of every jerk
    step) and whether SLSQP converged."""
    import numpy as np
    from scipy.optimize import minimize

    sg, lim, robot = plan.segments[k], plan.limits, plan.robot
    path, L, tcp = sg.path, sg.path.length, plan.tcp_speed[k]
    grid = np.linspace(0.0, L, 201)
    scale = _tcp_scale(path, robot, grid)
    keep, N, M = 1.0 - LIMIT_MARGIN, OCP_PIECES, OCP_SAMPLES

    def cap(s):
        if tcp is None:
            return np.full(np.size(s), np.inf)
        return tcp(s) / np.maximum(np.interp(s, grid, scale), 1e-12)

    def phases(x):
        h = x[0] / N
        p0, v0, a0 = np.zeros(N), np.zeros(N), np.zeros(N)
        s = v = a = 0.0
        for i, j in enumerate(x[1:]):
            p0[i], v0[i], a0[i] = s, v, a
            s, v, a = (s + v * h + a * h * h / 2 + j * h**3 / 6, v + a * h + j * h * h / 2,
                       a + j * h)  # fmt: skip
        return (np.arange(N) * h, p0, v0, a0, np.asarray(x[1:], float), np.full(N, h)), (s, v, a)

    def ratios(x, t):
        ph, _ = phases(x)
        s, sd, sdd, sddd = _eval_phases(ph, t)
        s = np.clip(s, 0.0, L)
        _q, qd, qdd, qddd = _joint_derivatives(path, s, sd, sdd, sddd)
        r = np.concatenate([
            (np.abs(qd) / (lim.velocity * keep)).ravel(),
            (np.abs(qdd) / (lim.acceleration * keep)).ravel(),
            (np.abs(qddd) / (lim.jerk * keep)).ravel(),
            sd / (cap(s) * (1 - TCP_MARGIN)),
        ])  # fmt: skip
        return r, sd

    def samples(x):  # inside every piece, just after its start and just before its end
        h = x[0] / N
        u = np.linspace(0.0, 1.0, M + 1)
        u[0], u[-1] = 1e-9, 1.0 - 1e-9
        return ((np.arange(N)[:, None] + u[None, :]) * h).ravel()

    def ineq(x):
        r, sd = ratios(x, samples(x))
        return np.concatenate([1.0 - r, sd + 1e-9])

    def eq(x):
        _, (s, v, a) = phases(x)
        return np.array([s / L - 1.0, v, 0.1 * a])

    t = (np.arange(N) + 0.5) * sg.duration / N
    x0 = np.concatenate([[sg.duration], sg.s_of_t(t)[3]])
    cons = [{"type": "ineq", "fun": ineq}, {"type": "eq", "fun": eq}]
    res = minimize(lambda x: x[0], x0, method="SLSQP", constraints=cons,
                   options={"maxiter": 500, "ftol": 1e-10})  # fmt: skip
    x = res.x
    dense = np.union1d(np.linspace(0.0, x[0], int(np.ceil(x[0] / CHECK_DT)) + 1), samples(x))
    worst = float(ratios(x, dense)[0].max() * keep)  # against the limits themselves
    return float(x[0]), worst, bool(res.success)


def bounds(plan) -> list[dict]:
    """Per segment: what a jerk-limited motion can reach at best (module docstring)."""
    import numpy as np

    lim, out = plan.limits, []
    for k, sg in enumerate(plan.segments):
        p, L = sg.path, sg.path.length
        s = np.linspace(0.0, L, 2001)
        q1 = np.maximum(np.abs(p(s, 1)), 1e-12)
        A_s = np.min(lim.acceleration / q1, axis=1)
        J_s = np.min(lim.jerk / q1, axis=1)
        dq = p(np.array([L]))[0] - p(np.array([0.0]))[0]
        joint = [rest_to_rest(d, v, a, j) for d, v, a, j in
                 zip(dq, lim.velocity, lim.acceleration, lim.jerk, strict=True)]  # fmt: skip
        jb = int(np.argmax(joint))
        V = float(sg.bound.sd.max())
        out.append({
            "segment": k, "joint_bound": max(joint), "joint": jb + 1,
            "joint_closed": pure_jerk(dq[jb], lim.velocity[jb], lim.acceleration[jb],
                                      lim.jerk[jb]),
            "path_bound": rest_to_rest(L, V, float(A_s.max()), float(J_s.max())),
            "J_s": (float(J_s.min()), float(J_s.max())), "V": V,
            "ocp": _ocp(plan, k) if sg.duration < 1.0 else None,
        })  # fmt: skip
    return out


def bounds_table(plan, rows: list[dict]) -> str:
    """The markdown table of :func:`bounds` (durations in s, gaps to TOPP-RA in %)."""

    def pc(x: float, ref: float) -> str:
        return f"{x:.4f} ({100 * (x / ref - 1):+.1f} %)"

    lines = [
        "| segment (moves) | TOPP-RA | each joint alone, jerk-limited (any motion) | path "
        "parameter, loosest bounds | numerical optimum (dense check) | delivered |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        sg = plan.segments[r["segment"]]
        ref = sg.toppra_duration
        mv = ", ".join(map(str, sorted(set(sg.ik.moves.tolist()))))
        cf = r["joint_closed"]
        jt = pc(r["joint_bound"], ref) + f", joint {r['joint']}"
        if cf is not None:
            jt += f" (closed form {cf:.4f})"
        ocp = "-"
        if r["ocp"] is not None:
            T, w, ok = r["ocp"]
            ocp = pc(T, ref) + f" ({w:.4f} x limit{'' if ok else ', NOT converged'})"
        lines.append(
            f"| {mv} ({sg.ik.kind}) | {ref:.4f} | {jt} | {pc(r['path_bound'], ref)}, J_s "
            f"{r['J_s'][0]:.0f}-{r['J_s'][1]:.0f}, V {r['V']:.3f} | {ocp} | "
            f"{pc(sg.duration, ref)} |"
        )
    return "\n".join(lines)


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
    ap.add_argument("--bounds", action="store_true",
                    help="add the bounds of a jerk-limited motion per segment (a minute or two)")
    ap.add_argument("--write-docs", action="store_true", help="update docs/cartesian.md")
    args = ap.parse_args()
    plan, best = run(args.task, max(1, args.repeats))
    text = table(plan, best, args.task.resolve())
    if args.bounds:
        text += "\n\nWhat a jerk-limited motion can reach per segment (s; gap to TOPP-RA):\n\n"
        text += bounds_table(plan, bounds(plan))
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
