"""The reference solver is never beaten (issue 10).

On cases with acceleration and jerk limits (the IRB 2600 with the datasheet preset, UR5, Panda;
N = 4, 6, 10) its total is <= the best of TFHO, PSO and scipy's differential evolution over 5
seeds each (within 1e-6 s), and its timing passes an independent dense check.

The 135 competitor runs (9 cases x 3 algorithms x 5 seeds, 15,000 evaluations each) take about
6 minutes of CPU, too long for every CI run: their feasible totals are stored in
``tests/data/reference_competitors.json``, written by
``PYTHONPATH=. python tests/test_reference.py --write``
(the same ``_competitor_runs`` below). The reference solver runs in full in every test; a second
test re-runs every algorithm's seed 0 on two cases and asserts that the stored totals are what
the competitors still give, so that the file cannot silently go stale (to 1e-9 relative on a
machine of the kind that wrote the file, to 1e-5 on others: tests/machine_kind.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import differential_evolution

from planner import Robot
from planner._io import robots_dir
from planner.case import case_from_spec, load_paper_case, load_waypoints
from planner.optimize import minimize
from planner.timing import DurationProblem, reference_optimum
from planner.timing.problem import poly_trajectory

TASKS = ("ur5_4", "ur5_6", "ur5_10", "panda_4", "panda_6", "panda_10", "irb2600_6", "irb2600_10")
CASES = ("irb2600-datasheet", *TASKS)
SEEDS = range(5)
BUDGET = 15000
ALGORITHMS = ("tfho", "pso", "differential evolution")
DATA_FILE = Path(__file__).parent / "data" / "reference_competitors.json"
#: cases whose seed-0 runs are re-run by the staleness check (the two cheapest families of cases)
RECHECK = ("irb2600-datasheet", "ur5_6")


def _case(name: str):
    if name == "irb2600-datasheet":
        return load_paper_case("datasheet")
    spec = load_waypoints(robots_dir() / "tasks" / f"{name}.toml")
    return case_from_spec(Robot.load(spec.robot), spec)


def _dense_ok(case, durations: np.ndarray) -> bool:
    """Independent check: the trajectory sampled at 20,000 points per segment, every limited
    quantity within its limit (1e-9 relative) and inside the joint ranges."""
    traj = poly_trajectory(case.waypoints, durations)
    kn = traj.knots
    t = np.concatenate([np.linspace(a, b, 20_000) for a, b in zip(kn[:-1], kn[1:], strict=True)])
    lim = case.limits
    for order, limit in ((1, lim.velocity), (2, lim.acceleration), (3, lim.jerk)):
        if limit is not None and np.any(np.abs(traj.evaluate(t, order)) > limit * (1 + 1e-9)):
            return False
    q = traj.evaluate(t, 0)
    return bool(np.all(q >= lim.lower - 1e-12) and np.all(q <= lim.upper + 1e-12))


def _problem(case) -> DurationProblem:
    return DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")


def _competitor_run(problem: DurationProblem, alg: str, seed: int) -> float | None:
    """Total (s) of one competitor run's decoded timing, or ``None`` when it is infeasible."""
    if alg == "differential evolution":
        de = differential_evolution(
            lambda X: problem(X.T),
            bounds=[tuple(b) for b in problem.bounds],
            vectorized=True,
            updating="deferred",
            popsize=15,
            maxiter=BUDGET // (15 * problem.dim),
            seed=seed,
            polish=True,
        )
        x = de.x
    else:
        x = minimize(problem, problem.bounds, algorithm=alg, max_fes=BUDGET, seed=seed).x
    d = problem.decode(x)
    return float(d.sum()) if problem.is_feasible(d[None, :])[0] else None


def _competitor_runs(name: str, seeds=SEEDS) -> dict[str, list[float | None]]:
    problem = _problem(_case(name))
    return {alg: [_competitor_run(problem, alg, s) for s in seeds] for alg in ALGORITHMS}


def _stored() -> dict:
    return json.loads(DATA_FILE.read_text(encoding="utf-8"))


@pytest.mark.parametrize("name", CASES)
def test_reference_is_never_beaten(name):
    case = _case(name)
    assert case.limits.acceleration is not None and case.limits.jerk is not None
    problem = _problem(case)
    ref = reference_optimum(problem)
    assert ref.feasible
    assert _dense_ok(case, ref.durations)
    data = _stored()
    assert data["budget"] == BUDGET and data["seeds"] == list(SEEDS)
    runs = data["cases"][name]
    best = {
        alg: min(t for t in runs[alg] if t is not None)
        for alg in ALGORITHMS
        if any(t is not None for t in runs[alg])
    }
    assert best, "no competitor found a feasible timing"
    winner = min(best, key=best.get)
    assert ref.total_s <= best[winner] + 1e-6, (
        f"{name}: reference {ref.total_s:.9f} s beaten by {winner} {best[winner]:.9f} s"
    )


#: Relative tolerance of the stored totals on a machine of another kind than the one that wrote
#: them, and on the same kind. A seeded run's path follows the machine's last bits
#: (tests/machine_kind.py): between an Intel Xeon @ 2.0 GHz and an AVX2 AMD EPYC, seed 0 of the two
#: rechecked cases differed by up to 2.2e-7 relative; other cases and seeds by up to 3.2e-3,
#: where the paths part early (ur5_10 and irb2600_6 TFHO), so those are not rechecked.
OTHER_KIND_RTOL = 1e-5
SAME_KIND_RTOL = 1e-9


@pytest.mark.parametrize("name", RECHECK)
def test_stored_competitor_totals_are_what_the_competitors_give(name):
    from machine_kind import machine_kind

    data = _stored()
    same_kind = data.get("machine") == machine_kind()
    rtol = SAME_KIND_RTOL if same_kind else OTHER_KIND_RTOL
    stored = data["cases"][name]
    fresh = _competitor_runs(name, seeds=[0])
    for alg in ALGORITHMS:
        a, b = fresh[alg][0], stored[alg][0]
        assert (a is None) == (b is None), f"{name}/{alg}: feasibility changed ({a} vs {b})"
        if a is not None:
            assert a == pytest.approx(b, rel=rtol, abs=rtol), (
                f"{name}/{alg} seed 0: {a!r} s now, {b!r} s stored (by {data.get('machine')}, "
                f"this machine {machine_kind()}, rtol {rtol:g}): rerun "
                "`PYTHONPATH=. python tests/test_reference.py --write`"
            )


def _write(jobs: int) -> None:
    from joblib import Parallel, delayed
    from machine_kind import machine_kind

    results = Parallel(n_jobs=jobs)(delayed(_competitor_runs)(n) for n in CASES)
    data = {
        "what": "feasible totals (s) of TFHO, PSO and scipy's differential evolution on the "
        "scaled coupled timing problem (null: infeasible), per seed; written by "
        "`PYTHONPATH=. python tests/test_reference.py --write` on a machine of the kind "
        "`machine` (tests/machine_kind.py)",
        "machine": machine_kind(),
        "budget": BUDGET,
        "seeds": list(SEEDS),
        "cases": dict(zip(CASES, results, strict=True)),
    }
    DATA_FILE.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    for n, r in data["cases"].items():
        best = min((t for v in r.values() for t in v if t is not None), default=None)
        print(f"{n:18s} best competitor {best}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="rewrite tests/data/reference_competitors.json")
    ap.add_argument("--write", action="store_true", required=True)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    _write(a.jobs)
