"""The benchmark study's analysis on a small FIXED results file (tests/data/study_small.json).

The file holds hand-made numbers (5 runs, TFHO and FHO, F1 and F2, budget "fes"); every expected
value below is computed by hand from them (the arithmetic is in the comments), never by the code
under test:

- Table 3: best, mean, sample std (ddof = 1) of the final values per function;
- Table 4: per run, the mean over F1..F9 (here F1, F2) of each AUC, then the mean over runs;
- Table 5: Wilcoxon signed-rank of those per-run means, TFHO vs FHO: zero differences dropped,
  W = min(W+, W-), Z = (W - n(n+1)/4) / sqrt(n(n+1)(2n+1)/24), p = erfc(|Z| / sqrt 2);
- the per-function Wilcoxon of the log AUC.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from planner.benchmarks.statistics import auc_log, auc_raw
from planner.benchmarks.study import analyse, write_outputs

DATA = Path(__file__).parent / "data" / "study_small.json"


@pytest.fixture(scope="module")
def results() -> dict:
    return json.loads(DATA.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def analysis(results) -> dict:
    return analyse(results)["fes"]


def _p(z: float) -> float:
    return math.erfc(abs(z) / math.sqrt(2.0))


def test_table3_best_mean_sample_std(analysis):
    t3 = analysis["table3"]
    # F1 TFHO final 1..5: mean 3, squared deviations 4+1+0+1+4 = 10, / (5-1) = 2.5
    assert t3["F1"]["TFHO"] == {"best": 1.0, "mean": 3.0, "std": pytest.approx(math.sqrt(2.5))}
    # F1 FHO final 2,4,..,10: mean 6, squared deviations 16+4+0+4+16 = 40, / 4 = 10
    assert t3["F1"]["FHO"] == {"best": 2.0, "mean": 6.0, "std": pytest.approx(math.sqrt(10.0))}
    assert t3["F2"]["TFHO"] == {"best": 0.0, "mean": 0.0, "std": 0.0}
    assert t3["F2"]["FHO"] == {"best": 1.0, "mean": 1.0, "std": 0.0}


def test_table4_mean_auc_over_functions_then_runs(analysis):
    t4 = analysis["table4"]
    # raw, per run (F1 + F2) / 2: TFHO (10+0)/2 .. (50+0)/2 = 5, 10, 15, 20, 25 -> mean 15
    #                             FHO  (12+2)/2 .. (60+2)/2 = 7, 10, 19, 23, 31 -> 90/5 = 18
    assert t4["auc_raw"] == {"TFHO": pytest.approx(15.0), "FHO": pytest.approx(18.0)}
    # log: TFHO (-1-100)/2 .. (-5-100)/2 = -50.5 .. -52.5 -> -51.5
    #      FHO  (-1-2)/2 .. (-1-4)/2 = -1.5, -1.75, -2, -2.25, -2.5 -> -2
    assert t4["auc_log"] == {"TFHO": pytest.approx(-51.5), "FHO": pytest.approx(-2.0)}


def test_table5_wilcoxon_by_hand(analysis):
    raw = analysis["table5"]["auc_raw"]["FHO"]
    # TFHO - FHO per run: -2, 0, -4, -3, -6; the zero is dropped: n = 4; |d| 2,4,3,6 have ranks
    # 1,3,2,4, all on negative differences: W+ = 0, W- = 10, W = 0
    # Z = (0 - 4*5/4) / sqrt(4*5*9/24) = -5 / sqrt(7.5)
    z = -5.0 / math.sqrt(7.5)
    assert (raw["n"], raw["W"], raw["W+"], raw["W-"]) == (4, 0.0, 0.0, 10.0)
    assert raw["Z"] == pytest.approx(z, rel=1e-12)
    assert raw["p"] == pytest.approx(_p(z), rel=1e-9)  # 0.0679: not significant at 5 %
    assert raw["median_diff"] == -3.0 and raw["a_lower"] is True
    log = analysis["table5"]["auc_log"]["FHO"]
    # per run: -50.5+1.5 = -49, -49.25, -49.5, -49.75, -50: n = 5, all negative, W = 0
    # Z = (0 - 5*6/4) / sqrt(5*6*11/24) = -7.5 / sqrt(13.75)
    z = -7.5 / math.sqrt(13.75)
    assert (log["n"], log["W"], log["W-"]) == (5, 0.0, 15.0)
    assert log["Z"] == pytest.approx(z, rel=1e-12)
    assert log["p"] == pytest.approx(_p(z), rel=1e-9)  # 0.0431: significant at 5 %
    assert log["median_diff"] == -49.5


def test_per_function_wilcoxon_by_hand(analysis):
    per = analysis["wilcoxon_per_function"]
    # F1 log AUC: TFHO - FHO = 0, -1, -2, -3, -4 -> n = 4, W = 0, Z = -5 / sqrt(7.5)
    f1 = per["F1"]["FHO"]
    assert (f1["n"], f1["W"]) == (4, 0.0)
    assert f1["Z"] == pytest.approx(-5.0 / math.sqrt(7.5), rel=1e-12)
    assert f1["median_diff"] == -2.0
    # F2: -100 - (-2, -2.5, -3, -3.5, -4) = -98 .. -96, distinct: n = 5, W = 0
    f2 = per["F2"]["FHO"]
    assert (f2["n"], f2["W"]) == (5, 0.0)
    assert f2["Z"] == pytest.approx(-7.5 / math.sqrt(13.75), rel=1e-12)
    assert f2["median_diff"] == -97.0


def test_auc_definitions_by_hand():
    # raw: trapezoids over generations: (8+4)/2 + (4+4)/2 + (4+1)/2 = 6 + 4 + 2.5
    assert auc_raw([8.0, 4.0, 4.0, 1.0]) == pytest.approx(12.5)
    # log: step function over the budget fraction, the first value before the first entry:
    # error 100 (log 2) on [0, 0.5), 0.01 (log -2) on [0.5, 1]: 2 * 0.5 - 2 * 0.5 = 0
    assert auc_log([0.25, 0.5], [100.0, 0.01]) == pytest.approx(0.0)
    # f_opt = 1 is subtracted; one entry holds over the whole budget: error 10 (log 1) -> 1
    assert auc_log([0.2], [11.0], f_opt=1.0) == pytest.approx(1.0)
    # error 10 (log 1) on [0, 0.2), 1e-3 (log -3) on [0.2, 1]
    assert auc_log([0.0, 0.2], [11.0, 1.001], f_opt=1.0) == pytest.approx(0.2 - 3 * 0.8)


def test_report_from_the_fixed_file(results, tmp_path):
    out = write_outputs(results, tmp_path / "bench")
    text = (out / "report.md").read_text(encoding="utf-8")
    # Table 4 rows and Table 5 Z / p, formatted as the report does (3 significant digits)
    assert "| ours, auc_raw | 1.500e+01 | 1.800e+01 |" in text
    assert "| ours, auc_log | -5.150e+01 | -2.000e+00 |" in text
    z_raw, z_log = -5.0 / math.sqrt(7.5), -7.5 / math.sqrt(13.75)
    assert f"| FHO | {z_raw:.3f} | {_p(z_raw):.3e} | {z_log:.3f} | {_p(z_log):.3e} |" in text
    saved = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert saved["analysis"]["fes"]["table4"]["auc_raw"]["FHO"] == pytest.approx(18.0)
