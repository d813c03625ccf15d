"""A tiny benchmark study end to end: outputs exist, parse, and carry the paper's values."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from planner._io import REPO_ROOT
from planner.benchmarks.study import StudyConfig, load_paper_values, run_study, write_outputs
from planner.errors import InputError


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    cfg = StudyConfig(runs=2, functions=("F1", "F9", "F1s"), max_iter=4, max_fes=300,
                      cv_repeats=3)
    res = run_study(cfg, n_jobs=1, progress=False)
    out = tmp_path_factory.mktemp("study") / "bench"
    write_outputs(res, out)
    return cfg, res, out


def test_outputs_exist(tiny):
    _, _, out = tiny
    for name in ("report.md", "results.json", "fig4_cv.png", "fig6_convergence_iterations.png",
                 "fig6_convergence_fes.png", "fig6_convergence_shifted_fes.png",
                 "fig7_auc_iterations.png", "fig7_auc_fes.png"):
        p = out / name
        assert p.is_file() and p.stat().st_size > 0, name
    assert (out / "fig4_cv.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.parent.glob(".bench.*"))  # no temporary folders left


def test_results_content(tiny):
    cfg, res, out = tiny
    data = json.loads((out / "results.json").read_text())
    cells = data["cells"]
    assert len(cells) == 2 * len(cfg.entries) * 3
    for c in cells:
        assert len(c["final"]) == 2 and len(c["auc_log"]) == 2
        if c["budget"] == "fes":
            assert all(n == 300 for n in c["nfev"])
    t3 = data["analysis"]["fes"]["table3"]
    assert set(t3["F1"]) == {e.label for e in cfg.entries}
    assert t3["F9"]["TFHO"]["best"] >= 0.998003837794
    # same seeds -> same numbers, regardless of process layout
    again = run_study(StudyConfig(runs=2, functions=("F1",), budgets=("fes",), max_fes=300,
                                  max_iter=4, cv_repeats=3), n_jobs=1, progress=False)
    mine = [c for c in res["cells"] if c["function"] == "F1" and c["budget"] == "fes"]
    assert [c["final"] for c in again["cells"]] == [c["final"] for c in mine]


def test_report_has_tables_beside_paper(tiny):
    _, _, out = tiny
    text = (out / "report.md").read_text()
    for needle in ("Table 3 (iterations)", "Table 3 (fes)", "Table 4", "Table 5",
                   "Figure 4", "Shifted functions", "500 iterations", "15,000 evaluations",
                   "9.333e-90", "-1.964"):
        assert needle in text, needle


def test_paper_values_file():
    pv = load_paper_values()
    assert pv["table3"]["F1"]["mean"][0] == 4.0586e-77
    assert pv["table5"]["z"] == [-1.964, -4.103, -2.705, -3.918]
    assert np.isclose(pv["cv"]["tent"][0], 0.3846)


def test_config_validation():
    with pytest.raises(InputError, match="runs"):
        StudyConfig(runs=1).validate()
    with pytest.raises(InputError, match="budget"):
        StudyConfig(budgets=("weeks",)).validate()
    with pytest.raises(InputError, match="F42"):
        StudyConfig(functions=("F42",)).validate()


@pytest.mark.parametrize("args", [["--runs", "1"], ["--budget", "forever"], ["--jobs", "x"],
                                  ["--functions", "F42", "--runs", "2"]])
def test_script_bad_arguments_exit_2(args, tmp_path):
    p = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "benchmark_functions.py"),
                        *args, "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
