"""The pipeline's layout (issue 20): plan_case is a short orchestrator over one file per stage,
and each family's registry entry names the stage that plans it."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from planner.families import FAMILIES

ROOT = Path(__file__).resolve().parents[1] / "planner" / "case"
FILES = [ROOT / "plan.py", *sorted((ROOT / "stages").glob("*.py"))]


@pytest.mark.parametrize("fam", FAMILIES, ids=lambda f: f.name)
def test_every_family_names_its_stage_in_planner_case_stages(fam):
    mod, _, attr = fam.planner.partition(":")
    assert mod.startswith("planner.case.stages.")
    fn = getattr(importlib.import_module(mod), attr)
    assert callable(fn)
    # the stage takes the one StageContext (planner.case.stages.StageContext)
    assert fn.__code__.co_argcount == 1


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_plan_and_stage_files_stay_small(path):
    src = path.read_text()
    assert len(src.splitlines()) < 600
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            assert node.end_lineno - node.lineno + 1 <= 120, f"{path.name}:{node.name}"


def test_plan_result_stores_the_plans_and_its_attributes_are_views_of_them():
    import dataclasses
    import pickle

    import numpy as np

    from planner.case import case_from_spec, parse_waypoints, plan_case
    from planner.families import JERK_LIMITED, POLYNOMIAL
    from planner.kinematics.robot import load_robot
    from planner.timing.problem import poly_trajectory

    spec = parse_waypoints(
        {"name": "ur5-3", "robot": "ur5",
         "waypoints": {"joints_deg": [[0, -90, 90, -90, -90, 0], [40, -40, 40, -90, -90, 0],
                                      [-20, -100, 100, -80, -90, 10]]},
         "limits": {"velocity_rad_s": 3.15, "acceleration_rad_s2": 8.0, "jerk_rad_s3": 80.0}},
    )  # fmt: skip
    res = plan_case(case_from_spec(load_robot("ur5"), spec), runs=0, toppra=False,
                    dynamics=False)  # fmt: skip
    from planner.case.results import PlanResult

    assert "plans" in {f.name for f in dataclasses.fields(PlanResult)}
    assert list(res.plans) == [POLYNOMIAL.name, JERK_LIMITED.name]
    poly = res.plans[POLYNOMIAL.name]
    assert poly.detail is res.coupled and poly.trajectory is res.poly_trajectory
    # the polynomial plan is the 3-5-3 of its own durations (rebuilt independently)
    d = np.asarray(res.coupled.durations)
    assert poly.total_s == pytest.approx(float(d.sum()), abs=1e-12)
    again = poly_trajectory(res.case.waypoints, d)
    t = np.linspace(0.0, float(d.sum()), 41)
    np.testing.assert_allclose(poly.trajectory.evaluate(t, 0), again.evaluate(t, 0), atol=1e-12)
    jl = res.plans[JERK_LIMITED.name]
    assert jl.detail is res.jerk_limited and jl.total_s == float(res.jerk_limited.total_s)
    # the views write the store
    back = pickle.loads(pickle.dumps(res))
    assert list(back.plans) == list(res.plans)
    res.jerk_limited = None
    assert JERK_LIMITED.name not in res.plans and res.jerk_limited is None
    res.jerk_limited = back.jerk_limited
    assert res.plans[JERK_LIMITED.name].detail is back.jerk_limited


def test_the_plan_result_views_use_the_registry_names():
    from planner.families import JERK_LIMITED, POLYNOMIAL

    assert (POLYNOMIAL.name, JERK_LIMITED.name) == ("353", "jerk-limited")
