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
