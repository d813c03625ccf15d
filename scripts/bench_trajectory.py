"""Benchmark of the trajectory engine (planner.trajectory): exact checks and objective calls.

Measures, on the paper's IRB 2600 case (Table 8 waypoints, 80 deg/s):

* feasibility checks per second for batches of 4,096 duration triples, per joint (target
  >= 1,000,000 per second per joint on one core);
* the time of one objective call on a population of 100 (target <= 100 us);
* closed-form cubic roots vs ``numpy.linalg.eigvals`` on a batch of 3 x 3 companion matrices;
* closed-form coefficients vs the 14 x 14 linear system; the reference solver per problem.

Peers measured in the same run: the exact velocity check beside a naive dense-sampling check of
the same 4,096 candidates (1,000 samples per piece, vectorised numpy; its rate and how many
candidates it misclassifies), and the per-joint objective beside the same objective built from
a ``scipy.interpolate.PPoly`` per candidate (a Python loop; values cross-checked).

Both wall-clock and process CPU time are reported: the machine is shared, so wall-clock figures
are pessimistic when others are busy (the load average is printed). The figures are written to
the section "Trajectory engine" of docs/performance.md (other sections are kept).

The N-waypoint family (``planner.trajectory.piecewise``) is measured by ``--family`` alone
(printed only, nothing written): for N = 4, 10, 20, 50, exact checks of all four quantities
(position with the Bernstein-hull shortcut, velocity, acceleration, jerk) per second and per
joint on 4,096 duration vectors, the cost of ``compute_peaks`` and of ``coefficients`` on a
population of 100 for 6 joints, and the dense oracle (one ``numpy.linalg.solve`` per joint) for
comparison.

``--plans`` measures the whole coupled plan of a 6-joint arm (UR5 limits: URDF speeds, assumed
accelerations and jerks; a seeded random walk of N waypoints) for N = 4, 10, 20, 50, as
``planner plan`` does it: the default optimizer and budget (TFHO, 15,000 evaluations, population
30) and the local polish, with the gap to the reference solver and the reference solver's own
time beside it, and the objective call on a population of 100.

Everything is printed; docs/performance.md is rewritten only with ``--write-docs``.

Usage: ``python scripts/bench_trajectory.py [--repeat N] [--family] [--plans] [--write-docs]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from importlib.metadata import version as _version
from pathlib import Path

import numpy as np
from scipy.interpolate import PPoly

from planner._io import robots_dir, write_text_atomic
from planner._machine import (
    MMAP_THRESHOLD,
    TRIM_THRESHOLD,
    cpu_model,
    keep_freed_memory,
    nproc,
    one_blas_thread,
)
from planner.constraints.limits import JointLimits, check_feasibility
from planner.objectives.time_penalty import VIOLATION_CAP as _VIOLATION_CAP
from planner.timing import (
    CoupledTimingProblem,
    JointTimingProblem,
    reference_optimum,
)
from planner.trajectory.peaks import _cubic_candidates
from planner.trajectory.poly353 import coefficients, solve_353_linear

#: The repository this script belongs to (docs/ is written here, never site-packages).
REPO = Path(__file__).resolve().parent.parent

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

SECTION = "## Trajectory engine"


def _timeit(fn, repeat: int) -> tuple[float, float]:
    """Best-of-5 mean wall and CPU time of ``fn`` (s per call)."""
    fn()
    walls, cpus = [], []
    for _ in range(5):
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(repeat):
            fn()
        walls.append((time.perf_counter() - w0) / repeat)
        cpus.append((time.process_time() - c0) / repeat)
    return min(walls), min(cpus)


def _case():
    with open(robots_dir() / "irb2600" / "paper_case.toml", "rb") as fh:
        data = tomllib.load(fh)
    w = np.array(data["table8"]["joints_rad"], dtype=float)
    return w, JointLimits.uniform(6, velocity=np.deg2rad(data["limits"]["velocity_deg_s"]))


def sampled_velocity_peak(w1, t, samples: int = 1000, chunk: int = 512) -> np.ndarray:
    """Naive peer: ``(m,)`` largest |velocity| (rad/s) over ``samples`` evenly spaced instants
    of each piece (ends included) of one joint's 3-5-3 for ``(m, 3)`` durations (s); the check
    is ``peak <= vmax``."""
    c = coefficients(w1, t)  # (m, 3, 6)
    dc = c[..., 1:] * np.arange(1, 6)  # velocity coefficients (m, 3, 5)
    s = np.linspace(0.0, 1.0, samples)
    peak = np.empty(t.shape[0])
    for a in range(0, t.shape[0], chunk):
        tau = t[a : a + chunk, :, None] * s  # (k, 3, samples)
        v = dc[a : a + chunk, :, 4, None]
        for k in (3, 2, 1, 0):
            v = v * tau + dc[a : a + chunk, :, k, None]
        peak[a : a + chunk] = np.abs(v).max(axis=(1, 2))
    return peak


def ppoly_objective(problem: JointTimingProblem, t: np.ndarray) -> np.ndarray:
    """Peer objective: the per-joint penalised total (velocity limit, box) of ``(m, 3)``
    durations, each candidate built as a scipy ``PPoly`` and its peak speed taken at the
    roots of the acceleration and the breakpoints (a Python loop over candidates)."""
    w1 = problem.waypoints[:, 0]
    vmax = float(problem.limits.velocity[0])
    lb, ub = problem.bounds[:, 0], problem.bounds[:, 1]
    width = ub - lb
    out = np.empty(t.shape[0])
    for i, ti in enumerate(t):
        c = coefficients(w1, ti)[:, ::-1].T  # (6, 3), descending powers
        pp = PPoly(c, np.concatenate([[0.0], np.cumsum(ti)]))
        vel = pp.derivative()
        at = np.concatenate([vel.derivative().roots(extrapolate=False), pp.x])
        peak = float(np.abs(vel(at)).max())
        v = max(peak - vmax, 0.0) / vmax
        v += float(((np.maximum(lb - ti, 0.0) + np.maximum(ti - ub, 0.0)) / width).sum())
        total = float(ti.sum())
        if v > 0.0:
            total += 1e3 + 1e3 * min(v, _VIOLATION_CAP)  # the paper box's P0, P1
        out[i] = total
    return out


def _targets_text(facts: dict, compared: bool) -> str:
    """The paragraph on the 1 M/s and 100 us targets, from the measured numbers."""
    v, f, c = facts["rates"]
    ok = lambda x, t: "met" if x >= t else "missed"  # noqa: E731
    kept = (
        f"({facts['default_rate']:.2f} M/s measured first, with glibc's malloc defaults: "
        "between calls glibc gives the check's ~1.3 MB of temporaries back to the system and "
        "page-faults them in again; `planner` keeps them, see `planner._machine."
        "keep_freed_memory`)"
        if facts.get("kept")
        else "(glibc's malloc settings were not changed: not glibc, or MALLOC_* set)"
    )
    return (
        f"Targets on this machine (CPU): velocity-limit checks {v:.2f} M/s per joint "
        f"({ok(v, 1.0)}) {kept}, all four limits {f:.2f} M/s ({ok(f, 1.0)}), the coupled "
        f"6-joint check {c:.2f} M/s ({ok(c, 1.0)}); the per-joint objective on a population of "
        f"100 {facts['objective_us']:.0f} us ({ok(100.0, facts['objective_us'])} against "
        "round 1's 100 us). The round-1 figures (10.1, 1.24, 7.5 M/s, 80 us) were measured in "
        "round 1, on that session's machine; "
        + (
            "the table below measured the round-1 code (commit c451d18) on this machine, in "
            "the same run, alternately with this code, both in fresh processes with the same "
            "malloc settings. The reference solver is slower by design: round 1's refined a "
            "grid of the three durations, issue 10's is a deterministic multi-start search "
            "for any N that no metaheuristic beats (tests/test_reference.py). The ratios move "
            "from run to run with this VM's speed: over four runs in session 5, velocity "
            "0.81-1.15x, all four 1.47-1.80x, coupled 0.90-1.09x, the per-joint objective "
            "0.73-0.92x."
            if compared
            else "`--round1 CHECKOUT` measures the round-1 code beside this one."
        )
        + (
            " All four limits stay below 1 M/s here: many pieces of these random triples leave "
            "the joint range, and their position extremes need roots."
            if f < 1.0
            else ""
        )
        + "\n"
    )


def _plans_text(rows: list[tuple[str, str, str, str]]) -> str:
    """The targets of the whole coupled plans (N = 10, 20, 50), from the measured rows."""
    out = []
    for n_w, tgt in ((10, 1.0), (20, 3.0), (50, 15.0)):
        for what, wall, _cpu, _note in rows:
            if what.startswith(f"N={n_w}: whole coupled plan"):
                v = float(wall.split()[0])
                out.append(f"N = {n_w} {v:.2f} s ({'met' if v <= tgt else 'missed'}, <= {tgt:g} s)")
    if not out:
        return ""
    return (
        "Targets (wall clock, one run each): " + ", ".join(out) + ". The plan runs as "
        "`planner plan` runs it: with one BLAS thread (`planner._machine.one_blas_thread`, "
        "threadpoolctl) and glibc keeping freed memory (`planner._machine.keep_freed_memory`), "
        "TFHO's 15,000 evaluations, then the SLSQP polish. This VM's speed drifts with its "
        "host: the same unchanged code ran up to ~1.6x slower from one minute to the next "
        "during session 4 (the N = 10 plan took 0.78-1.27 s over ten runs), so compare rows of "
        "one run, or instruction counts.\n"
    )


def run(repeat: int, facts: dict | None = None) -> list[tuple[str, str, str, str]]:
    """Run all measurements; rows of (what, wall, cpu, target). ``facts`` (if given) receives
    the peer comparisons: CPU-time ratios and the sampled check's misclassifications."""
    facts = {} if facts is None else facts
    w, lim = _case()
    rng = np.random.default_rng(0)
    t4096 = rng.uniform(0.1, 4.0, (4096, 3))
    t100 = rng.uniform(0.1, 4.0, (100, 3))
    rows = []

    def rate(fn, count, label, target="", rep=None):
        wall, cpu = _timeit(fn, rep or repeat)
        rows.append(
            (label, f"{count / wall / 1e6:.2f} M/s", f"{count / cpu / 1e6:.2f} M/s", target)
        )
        return cpu

    def per_call(fn, label, target="", rep=None):
        wall, cpu = _timeit(fn, rep or repeat)
        rows.append((label, f"{wall * 1e6:.0f} us", f"{cpu * 1e6:.0f} us", target))
        return cpu

    w1, l1 = w[:, 0], lim.subset(0)
    # first as a fresh process with glibc's malloc defaults, then as `planner` runs
    default_cpu = rate(
        lambda: check_feasibility(w1, t4096, l1, validate=False),
        4096,
        "checks/s per joint, 4096 triples, velocity limit, malloc defaults",
    )
    facts["kept"] = keep_freed_memory()
    exact_cpu = rate(
        lambda: check_feasibility(w1, t4096, l1, validate=False),
        4096,
        "checks/s per joint, 4096 triples, velocity limit",
        ">= 1 M/s",
    )
    facts["default_rate"] = 4096 / default_cpu / 1e6
    vmax = float(l1.velocity[0])
    sampled_cpu = rate(
        lambda: sampled_velocity_peak(w1, t4096) <= vmax,
        4096,
        "peer: dense sampling, same 4096 triples (1000/piece)",
        rep=max(1, repeat // 100),
    )
    facts["sampled_ratio"] = sampled_cpu / max(exact_cpu, 1e-12)
    rep_exact = check_feasibility(w1, t4096, l1)
    exact = rep_exact.feasible
    peak_s = sampled_velocity_peak(w1, t4096)
    sampled = peak_s <= vmax
    peak_x = rep_exact.peaks.qd[:, 0]
    facts["peak_gap"] = float(((peak_x - peak_s) / peak_x).max())
    wrong = int((exact != sampled).sum())
    facts["misclassified"] = wrong
    facts["false_feasible"] = int((sampled & ~exact).sum())
    rows.append(
        (
            "peer: sampled vs exact verdicts, 4096 triples",
            f"{wrong} misclassified",
            f"{int((sampled & ~exact).sum())} false feasible",
            f"{int(exact.sum())} exactly feasible",
        )
    )
    full = JointLimits(
        lower=[-np.pi], upper=[np.pi], velocity=[1.4], acceleration=[5.0], jerk=[50.0]
    )
    full_cpu = rate(
        lambda: check_feasibility(w1, t4096, full, validate=False),
        4096,
        "checks/s per joint, 4096 triples, pos+vel+acc+jerk",
        ">= 1 M/s",
    )
    coupled_cpu = rate(
        lambda: check_feasibility(w, t4096, lim, validate=False),
        4096 * 6,
        "checks/s per joint, 4096 triples x 6 joints (coupled)",
        ">= 1 M/s",
    )
    facts["rates"] = (4096 / exact_cpu / 1e6, 4096 / full_cpu / 1e6, 4096 * 6 / coupled_cpu / 1e6)
    p1 = JointTimingProblem(w1, l1)
    obj_cpu = per_call(lambda: p1(t100), "objective call, per-joint problem, pop 100", "<= 100 us")
    facts["objective_us"] = obj_cpu * 1e6
    facts["ppoly_ratio"] = per_call(
        lambda: ppoly_objective(p1, t100),
        "peer: scipy PPoly per candidate, same pop 100",
        rep=max(1, repeat // 20),
    ) / max(obj_cpu, 1e-12)
    dev = float(np.abs(ppoly_objective(p1, t100) - p1(t100)).max())
    facts["ppoly_dev"] = dev
    rows.append(("peer: max abs difference PPoly vs ours, pop 100", f"{dev:.1e}", "", ""))
    pc = CoupledTimingProblem(w, lim)
    per_call(lambda: pc(t100), "objective call, coupled 6 joints, pop 100")
    # cubic roots: closed form vs batched companion eigenvalues (4096 cubics)
    coef = rng.normal(size=(4, 4096))
    per_call(lambda: _cubic_candidates(*coef), "4096 cubics: closed form roots")

    def eig():
        comp = np.zeros((4096, 3, 3))
        comp[:, 0, :] = -(coef[1:] / coef[0]).T
        comp[:, 1, 0] = 1.0
        comp[:, 2, 1] = 1.0
        return np.linalg.eigvals(comp)

    per_call(eig, "4096 cubics: eigvals of 3x3 companions")
    per_call(lambda: coefficients(w.T, t4096[:, None, :]), "closed-form coefficients 4096 x 6")
    per_call(
        lambda: [solve_353_linear(w1, t) for t in t4096[:64]],
        "14x14 system, 64 triples (reference)",
        rep=max(1, repeat // 10),
    )
    per_call(lambda: reference_optimum(p1), "reference optimum, joint 1", "< 1 s", rep=1)
    per_call(lambda: reference_optimum(pc), "reference optimum, coupled 6 joints", "< 1 s", rep=1)
    return rows


def run_family(repeat: int) -> list[tuple[str, str, str, str]]:
    """The N-waypoint family for N = 4, 10, 20, 50: rows of (what, wall, cpu, note).

    Waypoints are random (seeded) steps of up to 1 rad per joint, durations uniform in
    [0.1, 4] s; N = 4 goes through the tuned 3-5-3 kernel, the other N through the banded
    coefficients and the general kernel (:func:`planner.trajectory.peaks.piece_peaks`).
    """
    from planner.trajectory import piecewise

    rng = np.random.default_rng(0)
    rows = []
    all4 = ("q", "qd", "qdd", "qddd")
    bounds1 = (np.array([-np.pi]), np.array([np.pi]))
    bounds6 = (np.full(6, -np.pi), np.full(6, np.pi))
    for n_w in (4, 10, 20, 50):
        w = np.cumsum(rng.uniform(-1.0, 1.0, (n_w, 6)), axis=0)
        w -= w.mean(axis=0)
        d4096 = rng.uniform(0.1, 4.0, (4096, n_w - 1))
        d100 = rng.uniform(0.1, 4.0, (100, n_w - 1))
        w1 = w[:, :1]
        rep = max(1, repeat // (10 * n_w))

        def check(w1=w1, d=d4096):
            return piecewise.compute_peaks(w1, d, all4, validate=False, pos_bounds=bounds1)

        wall, cpu = _timeit(check, rep)
        rows.append(
            (
                f"N={n_w}: checks/s per joint, 4096 vectors, pos+vel+acc+jerk",
                f"{4096 / wall / 1e6:.3f} M/s",
                f"{4096 / cpu / 1e6:.3f} M/s",
                f"{n_w - 1} pieces",
            )
        )
        wall, cpu = _timeit(
            lambda w=w, d=d100: piecewise.compute_peaks(
                w, d, all4, validate=False, pos_bounds=bounds6
            ),
            rep,
        )
        rows.append(
            (f"N={n_w}: compute_peaks, pop 100 x 6 joints, all four", f"{wall * 1e3:.2f} ms",
             f"{cpu * 1e3:.2f} ms", "")
        )
        wall, cpu = _timeit(
            lambda w=w, d=d100: piecewise.compute_peaks(w, d, ("qd",), validate=False), rep
        )
        rows.append(
            (f"N={n_w}: compute_peaks, pop 100 x 6 joints, velocity only", f"{wall * 1e3:.2f} ms",
             f"{cpu * 1e3:.2f} ms", "")
        )
        wall, cpu = _timeit(lambda w=w, d=d100: piecewise.coefficients(w.T, d[:, None, :]), rep)
        rows.append(
            (f"N={n_w}: coefficients (banded), pop 100 x 6 joints", f"{wall * 1e3:.2f} ms",
             f"{cpu * 1e3:.2f} ms", "")
        )
        wall, cpu = _timeit(
            lambda w=w, d=d100: [piecewise.solve_linear(w[:, j], d[0]) for j in range(6)],
            max(1, rep // 4),
        )
        rows.append(
            (f"N={n_w}: peer: dense system, 1 candidate x 6 joints", f"{wall * 1e3:.2f} ms",
             f"{cpu * 1e3:.2f} ms", "x 100 for the population")
        )
    return rows


def run_plans(sizes=(4, 10, 20, 50)) -> list[tuple[str, str, str, str]]:
    """The coupled plan for N waypoints on a 6-joint arm: rows of (what, wall, cpu, note)."""
    from planner.optimize import minimize
    from planner.timing import DurationProblem
    from planner.timing.reference import polish_timing

    lo = np.array([-6.283, -6.283, -3.142, -6.283, -6.283, -6.283])
    lim = JointLimits(
        lower=lo, upper=-lo, velocity=[3.15, 3.15, 3.15, 3.2, 3.2, 3.2],
        acceleration=[8.0, 8.0, 8.0, 12.0, 12.0, 12.0], jerk=[80.0, 80.0, 80.0, 150, 150, 150],
    )  # fmt: skip
    targets = {10: 1.0, 20: 3.0, 50: 15.0}
    keep_freed_memory()  # as plan_case does
    rows = []
    for n_w in sizes:
        rng = np.random.default_rng(n_w)
        steps = rng.uniform(0.25, 0.9, (n_w - 1, 6)) * rng.choice([-1.0, 1.0], (n_w - 1, 6))
        w = np.vstack([np.zeros(6), np.cumsum(steps, axis=0)])
        w = np.clip(w - w.mean(axis=0), -2.5, 2.5)
        p = DurationProblem(w, lim, box=None, objective="scaled")
        pop = rng.uniform(0.2, 2.0, (100, n_w - 1))
        wall, cpu = _timeit(lambda p=p, pop=pop: p(pop), 20)
        rows.append((f"N={n_w}: objective call, population 100", f"{wall * 1e3:.2f} ms",
                     f"{cpu * 1e3:.2f} ms", ""))  # fmt: skip

        def plan(p=p):
            res = minimize(p, p.bounds, algorithm="tfho", pop_size=30, max_fes=15000, seed=0)
            d = p.decode(res.x)
            return polish_timing(p, d)[0]

        # as planner plan runs it (plan_case): one BLAS thread
        with one_blas_thread():
            t0, c0 = time.perf_counter(), time.process_time()
            d = plan()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            t0, c0 = time.perf_counter(), time.process_time()
            ref = reference_optimum(p)
            rwall, rcpu = time.perf_counter() - t0, time.process_time() - c0
        tgt = targets.get(n_w)
        rows.append(
            (
                f"N={n_w}: whole coupled plan (TFHO 15,000 + polish), 6 joints",
                f"{wall:.2f} s",
                f"{cpu:.2f} s",
                (f"<= {tgt:g} s; " if tgt else "")
                + f"total {d.sum():.4f} s, gap to the reference {d.sum() - ref.total_s:+.1e} s",
            )
        )
        rows.append(
            (
                f"N={n_w}: reference solver ({'global' if ref.global_search else 'local'})",
                f"{rwall:.2f} s",
                f"{rcpu:.2f} s",
                f"total {ref.total_s:.4f} s",
            )
        )
    return rows


_CHILD = (
    "import json, sys; sys.path[:0] = [sys.argv[1], sys.argv[1] + '/scripts']; "
    "import bench_trajectory as b; print(json.dumps(b.run(int(sys.argv[2]))))"
)


def run_checkout(path: Path, repeat: int) -> list[list[str]]:
    """:func:`run` of the checkout at ``path`` (its own ``scripts/bench_trajectory.py`` and
    ``planner``), in a fresh process with the malloc settings of
    :func:`planner._machine.keep_freed_memory` given as glibc's environment variables."""
    env = {
        **os.environ,
        "PYTHONPATH": str(path),
        "MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD),
        "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD),
    }
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), str(repeat)],
        capture_output=True, text=True, env=env, cwd=path, check=False,
    )  # fmt: skip
    if out.returncode != 0:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"bench_trajectory: the checkout {path} failed: {tail}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cpu_value(cell: str) -> tuple[float, bool] | None:
    """``"1.97 M/s"`` -> (1.97, True: a rate), ``"313 us"`` -> (313.0, False: a time)."""
    parts = cell.split()
    if len(parts) != 2 or parts[1] not in ("M/s", "us"):
        return None
    try:
        return float(parts[0]), parts[1] == "M/s"
    except ValueError:
        return None


def compare_round1(path: Path, repeat: int, rounds: int = 2) -> list[tuple[str, str, str, str]]:
    """This checkout's and the round-1 checkout's :func:`run`, in fresh processes, alternately
    ``rounds`` times; the best CPU figure of each row, and how many times faster this code is."""
    best: dict[str, dict[str, tuple[float, bool]]] = {"this": {}, "round 1": {}}
    order: list[str] = []
    for _ in range(rounds):
        for who, where in (("this", REPO), ("round 1", path)):
            for what, _wall, cpu, _target in run_checkout(where, repeat):
                v = _cpu_value(cpu)
                if v is None:
                    continue
                if who == "this" and what not in order:
                    order.append(what)
                old = best[who].get(what)
                better = old is None or (v[0] > old[0] if v[1] else v[0] < old[0])
                best[who][what] = v if better else old
    rows = []
    for what in order:
        if what not in best["round 1"]:
            continue
        (a, rate), (b, _) = best["this"][what], best["round 1"][what]
        speed = (a / b) if rate else (b / a)
        cells = [f"{x:.2f} M/s" if rate else f"{x:.0f} us" for x in (a, b)]
        rows.append((what, cells[0], cells[1], f"{speed:.2f}x"))
    return rows


def machine() -> str:
    """One line describing the machine and the library versions."""
    return (
        f"{nproc()} CPUs (`nproc`), {cpu_model()} ({platform.machine()}), "
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy {_version('scipy')}"
    )


#: The columns of the comparison with the round-1 code (:func:`compare_round1`).
COMPARE_COLUMNS = (
    "measurement (CPU, best of the runs)", "this code", "round-1 code", "speed vs round 1"
)


def _table(rows, columns=("measurement", "wall clock", "CPU time", "target")) -> str:
    head = "| " + " | ".join(columns) + " |\n" + "|---" * len(columns) + "|\n"
    return head + "".join(f"| {a} | {b} | {c} | {d} |\n" for a, b, c, d in rows)


def write_section(text: str, section: str | None = None) -> None:
    """Replace (or append) a section (default "Trajectory engine") of docs/performance.md."""
    SECTION_ = section or SECTION
    path = REPO / "docs" / "performance.md"
    old = path.read_text(encoding="utf-8") if path.exists() else "# Performance\n"
    lines = old.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.strip() == SECTION_), None)
    if start is None:
        new = old.rstrip("\n") + "\n\n" + text
    else:
        end = next(
            (i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines)
        )
        new = "".join(lines[:start]) + text + ("\n" if end < len(lines) else "")
        new += "".join(lines[end:])
    write_text_atomic(path, new)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200, help="calls per timing (default 200)")
    ap.add_argument(
        "--write-docs", action="store_true", help="rewrite the sections of docs/performance.md"
    )
    ap.add_argument(
        "--family",
        action="store_true",
        help="measure only the N-waypoint family (N = 4, 10, 20, 50)",
    )
    ap.add_argument(
        "--plans",
        action="store_true",
        help="measure only the whole coupled plan for N = 4, 10, 20, 50 waypoints",
    )
    ap.add_argument(
        "--round1",
        type=Path,
        metavar="CHECKOUT",
        help="also measure the engine rows with the round-1 code (a checkout of commit c451d18, "
        "e.g. `git worktree add /tmp/r1 c451d18`), alternately with this code, in fresh processes",
    )
    args = ap.parse_args(argv)
    if args.round1 is not None and not (args.round1 / "scripts" / "bench_trajectory.py").is_file():
        print(f"bench_trajectory: --round1 {args.round1}: no scripts/bench_trajectory.py there "
              "(expected a checkout of commit c451d18)", file=sys.stderr)  # fmt: skip
        return 2
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    if args.family or args.plans:
        rows = (run_family(args.repeat) if args.family else []) + (
            run_plans() if args.plans else []
        )
        table = _table(rows)
        print(table)
        end = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"load average (1 min): {load:.2f} at the start, {end:.2f} at the end, on "
              f"{nproc()} CPUs")  # fmt: skip
        print(f"machine: {machine()}")
        if args.write_docs:
            title = "## N-waypoint plans" if args.plans else "## N-waypoint family"
            write_section(
                f"{title}\n\nMeasured by `python scripts/bench_trajectory.py "
                f"{'--plans' if args.plans else '--family'} --write-docs`: {machine()}. Load "
                f"average {load:.1f} at the start, {end:.1f} at the end (wall-clock figures are "
                "pessimistic when the machine is shared; CPU time is this process's own).\n\n"
                + table
                + ("\n" + _plans_text(rows) if args.plans else ""),
                title,
            )
            print("updated docs/performance.md")
        return 0
    facts: dict = {}
    rows = run(args.repeat, facts)
    table = _table(rows)
    print(table)
    compare = ""
    if args.round1 is not None:
        compare = _table(
            compare_round1(args.round1.resolve(), args.repeat), COMPARE_COLUMNS
        )
        print(compare)
    print(f"load average (1 min) during the run: {load:.2f} on {nproc()} CPUs")
    print(f"machine: {machine()}")
    if args.write_docs:
        text = (
            f"{SECTION}\n\n"
            "Measured by `python scripts/bench_trajectory.py` on the shared machine: "
            f"{machine()}. Load average {load:.1f} at the start (wall-clock figures are "
            "pessimistic when the machine is shared; CPU time is this process's own). One "
            "thread, numpy vectorised, paper case (Table 8 waypoints, 80 deg/s). A check is "
            "one duration triple of one joint, with exact peaks (no sampling). Rows marked "
            "*peer* are the comparison measured in the same run.\n\n"
            + table
            + "\n"
            "Peers. The naive check samples each piece's velocity at 1,000 instants (ends "
            "included; vectorised numpy, Horner, chunks of 512 candidates): on the same 4,096 "
            f"triples it costs {facts['sampled_ratio']:.0f}x the exact check's CPU time and "
            f"gives {facts['misclassified']} verdict(s) different from the exact one "
            f"({facts['false_feasible']} called feasible that are not; sampling can only miss "
            "a peak between samples, so it errs towards feasible; its peaks fall short of the "
            f"exact ones by up to {facts['peak_gap']:.1e} relative here). The PPoly peer "
            "builds one `scipy.interpolate.PPoly` per candidate and takes the peak speed at "
            "the roots of its acceleration and at the breakpoints (a Python loop): the same "
            f"objective values (max difference {facts['ppoly_dev']:.1e}) at "
            f"{facts['ppoly_ratio']:.0f}x the CPU time of the batched call.\n\n"
            + _targets_text(facts, bool(compare))
            + ("\n" + compare if compare else "")
        )
        write_section(text)
        print("updated docs/performance.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
