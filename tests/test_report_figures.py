"""Every figure an output folder holds is shown in its report.md (issue 24).

A plan of a task file (with the dynamics figures: the UR5 has inertias), of a [[moves]] program
and of the paper's case with an ablation, and the benchmark report rewritten from
``tests/data/study_small.json``: every PNG in the folder is embedded (``![...](path)``) in
report.md, each with a caption line, and every embedded figure exists.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from planner._io import REPO_ROOT, robots_dir

_EMBED = re.compile(r"!\[[^\]]*\]\(([^)]+\.png)\)")


def _check_folder(folder: Path) -> set[str]:
    md = (folder / "report.md").read_text(encoding="utf-8")
    pngs = {p.relative_to(folder).as_posix() for p in folder.rglob("*.png")}
    assert pngs, f"no figure in {folder}"
    lines = md.splitlines()
    embedded = {}
    for i, line in enumerate(lines):
        for m in _EMBED.finditer(line):
            embedded[m.group(1)] = i
    assert pngs <= set(embedded), f"not shown in report.md: {sorted(pngs - set(embedded))}"
    assert set(embedded) <= pngs, f"shown but not written: {sorted(set(embedded) - pngs)}"
    for name, i in embedded.items():  # a one-line caption follows each figure
        caption = next(x for x in lines[i + 1 :] if x.strip())
        assert caption.startswith("*") and caption.endswith("*") and len(caption) > 40, name
    return pngs


def _plan(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", "--no-animation", *args],
        capture_output=True, text=True, cwd=cwd, timeout=900,
    )  # fmt: skip


def test_every_plan_figure_is_in_report_md(tmp_path):
    out = tmp_path / "ur5"
    task = robots_dir() / "tasks" / "ur5_3.toml"
    res = _plan("--waypoints", str(task), "--fes", "600", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    pngs = _check_folder(out)
    for name in ("joints", "ee_path", "methods", "toppra", "torques", "closed_loop"):
        assert f"figures/{name}.png" in pngs, name


@pytest.mark.parametrize("runs", ["2"])
def test_every_figure_of_the_paper_case_is_in_report_md(tmp_path, runs):
    out = tmp_path / "irb"
    res = _plan("--runs", runs, "--fes", "600", "--jobs", "1", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "figures/ablation.png" in _check_folder(out)


def test_every_benchmark_figure_is_in_report_md(tmp_path):
    out = tmp_path / "bench"
    res = subprocess.run(
        [sys.executable, str(REPO_ROOT / "scripts" / "benchmark_functions.py"),
         "--from-results", str(REPO_ROOT / "tests" / "data" / "study_small.json"),
         "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    pngs = _check_folder(out)
    assert "fig4_cv.png" in pngs and any(p.startswith("fig6_convergence") for p in pngs)


def test_every_figure_of_a_moves_program_is_in_report_md(tmp_path):
    out = tmp_path / "moves"
    task = robots_dir() / "tasks" / "irb2600_moves.toml"
    res = _plan("--waypoints", str(task), "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert {"figures/tcp_speed.png", "figures/tcp_path.png"} <= _check_folder(out)
