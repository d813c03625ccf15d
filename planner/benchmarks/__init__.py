"""Benchmark functions and statistics of the paper's Section 4.1 (uses only planner.optimize).

- :mod:`planner.benchmarks.functions`: ``FUNCTIONS`` ("F1".."F9" of Table 2) and ``SHIFTED``.
- :mod:`planner.benchmarks.statistics`: best/mean/std, the two AUC definitions, Wilcoxon.
- :mod:`planner.benchmarks.study`: the study runner behind ``scripts/benchmark_functions.py``.
"""

from __future__ import annotations

from planner.benchmarks.functions import FUNCTIONS, SHIFTED, Benchmark, get

__all__ = ["FUNCTIONS", "SHIFTED", "Benchmark", "get"]
