"""The reference solver is never beaten (issue 10).

On cases with acceleration and jerk limits (the IRB 2600 with the datasheet preset, UR5, Panda;
N = 4, 6, 10) its total is <= the best of TFHO, PSO and scipy's differential evolution over 5
seeds each (within 1e-6 s), and its timing passes an independent dense check.
"""

from __future__ import annotations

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
SEEDS = range(5)
BUDGET = 15000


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


def _competitors(problem: DurationProblem) -> dict[str, float]:
    best: dict[str, float] = {}
    for seed in SEEDS:
        for alg in ("tfho", "pso"):
            r = minimize(problem, problem.bounds, algorithm=alg, max_fes=BUDGET, seed=seed)
            d = problem.decode(r.x)
            if problem.is_feasible(d[None, :])[0]:
                best[alg] = min(best.get(alg, np.inf), float(d.sum()))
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
        d = problem.decode(de.x)
        if problem.is_feasible(d[None, :])[0]:
            best["differential evolution"] = min(
                best.get("differential evolution", np.inf), float(d.sum())
            )
    return best


@pytest.mark.parametrize("name", ["irb2600-datasheet", *TASKS])
def test_reference_is_never_beaten(name):
    case = _case(name)
    assert case.limits.acceleration is not None and case.limits.jerk is not None
    problem = DurationProblem(case.waypoints, case.limits, case.bounds, objective="scaled")
    ref = reference_optimum(problem)
    assert ref.feasible
    assert _dense_ok(case, ref.durations)
    best = _competitors(problem)
    assert best, "no competitor found a feasible timing"
    winner = min(best, key=best.get)
    assert ref.total_s <= best[winner] + 1e-6, (
        f"{name}: reference {ref.total_s:.9f} s beaten by {winner} {best[winner]:.9f} s"
    )
