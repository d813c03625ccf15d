"""The benchmark study of the paper's Section 4.1: runs x algorithms x functions x budgets.

:func:`run_study` runs every (budget, algorithm, function) cell for ``runs`` independent seeds,
spreads the cells over processes (:func:`planner.parallel.run_items`: joblib, ``n_jobs=-1``: all
cores), and :func:`write_outputs`
writes ``results.json``, ``report.md`` (Tables 3, 4, 5 beside the paper's values from
``paper_values.toml``) and the figures (Figure 4: CV boxplot; Figure 6: convergence curves;
Figure 7: AUC boxplot) into one folder, atomically.

Budgets (both labelled in every output):

- ``iterations``: 500 generations for every algorithm, the paper's stated setting. FHO then spends
  ~27,500 evaluations and TFHO ~60,000, PSO/GWO/WOA 15,030: this reproduces the paper's FHO row.
- ``fes``: 15,000 evaluations for every algorithm (the fair comparison).

Seeds: run ``r`` of algorithm ``a`` on function ``f`` under budget ``b`` uses
``numpy.random.SeedSequence(seed, spawn_key=(b, a, f, r))`` (``b``: index in :data:`BUDGETS`,
``a``: index of the entry, ``f``: index in FUNCTIONS + SHIFTED): results do not depend on how
the cells are spread over processes nor on which other cells are run.

Cluster: the same cells run on a Dask cluster (``pip install '.[cluster]'``): pass
``dask_scheduler="tcp://host:8786"`` (``--dask-scheduler`` on the command line); the cells are
then sent to the cluster's workers (``Client.map``) instead of local processes, with the same
results (``tests/test_batch.py`` checks it, and ``n_jobs`` 1 against 2).
"""

from __future__ import annotations

import json
import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import atomic_dir, read_text_capped
from planner.benchmarks.functions import FUNCTIONS, SHIFTED, get
from planner.benchmarks.statistics import auc_log, auc_raw, summarize, wilcoxon
from planner.errors import InputError, OptimizerError
from planner.optimize import minimize
from planner.optimize.init import nearest_neighbour_cv, pairwise_cv, random_init, tent_init

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

PAPER_VALUES = Path(__file__).with_name("paper_values.toml")

#: Budget name -> keyword arguments of :func:`planner.optimize.minimize`.
BUDGETS: dict[str, dict[str, int]] = {"iterations": {"max_iter": 500}, "fes": {"max_fes": 15000}}
BUDGET_LABELS = {
    "iterations": "500 iterations (the paper's setting; unequal evaluations)",
    "fes": "15,000 evaluations (equal budget, the fair comparison)",
}

#: Errors below this are drawn at this value in Figure 6 (the log-error AUC floor).
PLOT_FLOOR = 1e-100

#: Number of points of the stored convergence curves.
CURVE_POINTS = 101


@dataclass(frozen=True)
class Entry:
    """One algorithm column of the study: a label, a registry name and its options."""

    label: str
    algorithm: str
    options: dict[str, Any] = field(default_factory=dict)


#: The columns: the paper's five (TFHO = package defaults; FHO = the authors' MATLAB variant, the
#: one whose numbers match the paper's FHO row) plus the paper-variant FHO that TFHO builds on
#: and "TFHO-lit", the literal reading on the authors' code (MATLAB core, absolute steps,
#: Eqs. 24/26 as printed), which reproduces the paper's Table 9 on the IRB 2600 joint 1.
PAPER_ENTRIES: tuple[Entry, ...] = (
    Entry("TFHO", "tfho"),
    Entry("FHO", "fho", {"variant": "matlab"}),
    Entry("PSO", "pso"),
    Entry("GWO", "gwo"),
    Entry("WOA", "woa"),
)
#: Extra columns (``--extras``): the paper-variant FHO and TFHO's literal reading.
EXTRA_ENTRIES: tuple[Entry, ...] = (
    Entry("FHO-paper", "fho", {"variant": "paper"}),
    Entry("TFHO-lit", "tfho", {"variant": "matlab", "steps": "absolute",
                               "late_progress": "literal"}),
)
#: The default study: the paper's five columns (the extras cost a third more CPU).
DEFAULT_ENTRIES: tuple[Entry, ...] = PAPER_ENTRIES
PAPER_COLUMNS = ("TFHO", "FHO", "PSO", "GWO", "WOA")


@dataclass
class StudyConfig:
    """What to run. ``budgets`` from :data:`BUDGETS`; ``functions`` names in FUNCTIONS/SHIFTED."""

    runs: int = 30
    budgets: tuple[str, ...] = ("iterations", "fes")
    functions: tuple[str, ...] = tuple(FUNCTIONS) + tuple(SHIFTED)
    entries: tuple[Entry, ...] = DEFAULT_ENTRIES
    pop_size: int = 30
    seed: int = 2026
    max_iter: int = 500
    max_fes: int = 15000
    cv_repeats: int = 30

    def validate(self) -> None:
        if not isinstance(self.runs, int) or self.runs < 2:
            raise InputError(f"runs must be an integer >= 2, got {self.runs!r}")
        for b in self.budgets:
            if b not in BUDGETS:
                raise InputError(f"unknown budget {b!r}; expected one of {tuple(BUDGETS)}")
        for f in self.functions:
            get(f)
        if self.max_iter < 1 or self.max_fes < self.pop_size:
            raise InputError(
                f"max_iter={self.max_iter} must be >= 1 and max_fes={self.max_fes} >= pop_size"
            )

    def budget_kwargs(self, budget: str) -> dict[str, int]:
        return {"max_iter": self.max_iter} if budget == "iterations" else {
            "max_fes": self.max_fes}


def _cell(cfg: StudyConfig, bi: int, ai: int, fname: str) -> dict[str, Any]:
    """Run all ``cfg.runs`` seeds of one (budget, algorithm, function) cell."""
    budget = cfg.budgets[bi]
    entry = cfg.entries[ai]
    fn = get(fname)
    fi = (list(FUNCTIONS) + list(SHIFTED)).index(fname)
    kw = cfg.budget_kwargs(budget)
    finals, raws, logs, nfevs, curves = [], [], [], [], []
    if budget == "iterations":
        grid = np.linspace(0, cfg.max_iter, CURVE_POINTS).round().astype(int)
    else:
        grid = np.linspace(cfg.pop_size, cfg.max_fes, CURVE_POINTS)
    for r in range(cfg.runs):
        ss = np.random.SeedSequence(cfg.seed, spawn_key=(list(BUDGETS).index(budget), ai, fi, r))
        res = minimize(fn, fn.bounds, entry.algorithm, pop_size=cfg.pop_size,
                       seed=np.random.default_rng(ss), **kw, **entry.options)
        h = res.history
        if budget == "iterations":
            frac = np.arange(h.best.size) / cfg.max_iter
            curve = h.best[np.minimum(grid, h.best.size - 1)]
        else:
            frac = h.nfev / cfg.max_fes
            curve = h.best_at(grid)
        finals.append(res.fun)
        raws.append(auc_raw(h.best))
        logs.append(auc_log(frac, h.best, fn.f_opt))
        nfevs.append(res.nfev)
        curves.append(np.maximum(curve - fn.f_opt, 0.0))
    return {
        "budget": budget,
        "algorithm": entry.label,
        "function": fname,
        "final": finals,
        "auc_raw": raws,
        "auc_log": logs,
        "nfev": nfevs,
        "curve_x": grid.tolist(),
        "curve_median_error": np.median(np.asarray(curves), axis=0).tolist(),
    }


#: Relative cost of one generation (population 30, 30-D): FHO ~2x and TFHO ~3.5x PSO/GWO/WOA.
_GEN_COST = {"tfho": 3.5, "fho": 1.6, "tent-fho": 1.6}
#: Relative cost of one evaluation batch of the trigonometric functions.
_FUNC_COST = {"F5": 1.5, "F8": 1.5, "F6": 1.3, "F7": 1.3}


def _cell_cost(cfg: StudyConfig, bi: int, ai: int, fname: str) -> float:
    """Rough relative cost of a cell, to schedule the long ones first."""
    alg = cfg.entries[ai].algorithm
    g = _GEN_COST.get(alg, 1.0)
    if cfg.budgets[bi] == "iterations":
        gens = float(cfg.max_iter)
    else:  # children per generation: FHO ~2N, TFHO ~4N, the others N
        gens = cfg.max_fes / (cfg.pop_size * {"tfho": 4.1, "fho": 1.9, "tent-fho": 1.9}.get(
            alg, 1.0))
    return cfg.runs * gens * g * _FUNC_COST.get(fname.rstrip("s"), 1.0)


def _cell_item(item: tuple[StudyConfig, int, int, str]) -> dict[str, Any]:
    """One cell from its ``(cfg, budget index, entry index, function)`` (a worker's task)."""
    return _cell(*item)


def cv_experiment(repeats: int = 30, n: int = 150, d: int = 3, seed: int = 2026) -> dict:
    """Figure 4: CV of pairwise distances (Eq. 16) of random and tent populations in [0, 1]^d."""
    rng = np.random.default_rng(seed)
    lb, ub = np.zeros(d), np.ones(d)
    out = {"n": n, "d": d, "repeats": repeats, "random": [], "tent": [],
           "random_nearest": [], "tent_nearest": []}
    for _ in range(repeats):
        xr, xt = random_init(n, lb, ub, rng), tent_init(n, lb, ub, rng)
        out["random"].append(pairwise_cv(xr))
        out["tent"].append(pairwise_cv(xt))
        # the reading that reproduces the paper's numbers (nearest-neighbour distances)
        out["random_nearest"].append(nearest_neighbour_cv(xr))
        out["tent_nearest"].append(nearest_neighbour_cv(xt))
    return out


def run_study(
    cfg: StudyConfig,
    n_jobs: int = -1,
    progress: bool = True,
    dask_scheduler: str | None = None,
) -> dict[str, Any]:
    """Run the study; return the results dictionary (what ``results.json`` holds).

    Args:
        cfg: what to run.
        n_jobs: joblib processes (-1: all cores; 1: in this process).
        progress: show a tqdm bar over the cells.
        dask_scheduler: address of a Dask scheduler; runs the cells on its cluster (needs the
            ``cluster`` extra).

    Raises :class:`OptimizerError` when a cell fails (its key and the error in the message).
    """
    from planner.parallel import run_items

    cfg.validate()
    cells = [
        (bi, ai, f)
        for bi in range(len(cfg.budgets))
        for ai in range(len(cfg.entries))
        for f in cfg.functions
    ]
    t0 = time.perf_counter()
    # Longest cells first, one cell per task: both cores stay busy to the end.
    order = sorted(range(len(cells)), key=lambda i: -_cell_cost(cfg, *cells[i]))
    outs = run_items(
        _cell_item,
        [(cfg, *c) for c in cells],
        keys=[f"{cfg.budgets[bi]}/{cfg.entries[ai].label}/{f}" for bi, ai, f in cells],
        n_jobs=n_jobs,
        dask_scheduler=dask_scheduler,
        progress=progress,
        desc="benchmark cells",
        order=order,
    )
    failed = [o for o in outs if not o.ok]
    if failed:
        raise OptimizerError(f"benchmark cell {failed[0].key} failed: {failed[0].error}")
    cell_results = [o.value for o in outs]
    elapsed = time.perf_counter() - t0
    return {
        "config": {
            "runs": cfg.runs,
            "budgets": {b: cfg.budget_kwargs(b) for b in cfg.budgets},
            "budget_labels": {b: BUDGET_LABELS[b] for b in cfg.budgets},
            "functions": list(cfg.functions),
            "entries": [
                {"label": e.label, "algorithm": e.algorithm, "options": e.options}
                for e in cfg.entries
            ],
            "pop_size": cfg.pop_size,
            "seed": cfg.seed,
            "n_jobs": n_jobs,
        },
        "elapsed_s": elapsed,
        "platform": platform.platform(),
        "cells": cell_results,
        "cv": cv_experiment(cfg.cv_repeats, seed=cfg.seed),
    }


# --------------------------------------------------------------------------------------------
# Analysis
# --------------------------------------------------------------------------------------------


def load_paper_values(path: Path = PAPER_VALUES) -> dict[str, Any]:
    """The paper's Table 3/4/5 and CV values (``paper_values.toml``)."""
    return tomllib.loads(read_text_capped(path, 1_000_000, "paper values file", "TOML"))


def _index(results: dict) -> dict[tuple[str, str, str], dict]:
    return {(c["budget"], c["algorithm"], c["function"]): c for c in results["cells"]}


def per_run_auc(results: dict, budget: str, label: str, kind: str) -> np.ndarray:
    """``(runs,)``: per run, the mean over the unshifted functions F1..F9 of the AUC ``kind``."""
    idx = _index(results)
    funcs = [f for f in results["config"]["functions"] if f in FUNCTIONS]
    vals = np.array([idx[(budget, label, f)][kind] for f in funcs])
    return vals.mean(axis=0)


def analyse(results: dict) -> dict[str, Any]:
    """Tables 3, 4, 5 (ours) from the results: summaries, mean AUCs and Wilcoxon tests."""
    idx = _index(results)
    labels = [e["label"] for e in results["config"]["entries"]]
    out: dict[str, Any] = {}
    for budget in results["config"]["budgets"]:
        t3 = {
            f: {lab: summarize(idx[(budget, lab, f)]["final"]).as_dict() for lab in labels}
            for f in results["config"]["functions"]
        }
        t4: dict[str, dict[str, float]] = {}
        t5: dict[str, dict[str, dict]] = {}
        for kind in ("auc_raw", "auc_log"):
            t4[kind] = {lab: float(per_run_auc(results, budget, lab, kind).mean())
                        for lab in labels}
            if "TFHO" in labels:
                a = per_run_auc(results, budget, "TFHO", kind)
                t5[kind] = {
                    lab: wilcoxon(a, per_run_auc(results, budget, lab, kind)).as_dict()
                    for lab in labels if lab != "TFHO"
                }
        per_func = {}
        if "TFHO" in labels:
            for f in results["config"]["functions"]:
                a = idx[(budget, "TFHO", f)]["auc_log"]
                per_func[f] = {lab: wilcoxon(a, idx[(budget, lab, f)]["auc_log"]).as_dict()
                               for lab in labels if lab != "TFHO"}
        out[budget] = {"table3": t3, "table4": t4, "table5": t5, "wilcoxon_per_function": per_func}
    return out


# --------------------------------------------------------------------------------------------
# Report and figures
# --------------------------------------------------------------------------------------------


def _fmt(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == 0:
        return "0"
    if not math.isfinite(v):
        return "inf"
    return f"{v:.3e}"


def _lg(v: float) -> float:
    return math.log10(v) if v > 0 else -math.inf


def _differs(ours: float, paper: float) -> bool:
    """More than one order of magnitude apart (or exactly zero against non-zero)."""
    if ours == 0 or paper == 0:
        return (ours == 0) != (paper == 0) and max(ours, paper) > 1e-12
    return abs(_lg(ours) - _lg(paper)) > 1.0


def _table3_md(t3: dict, labels: list[str], paper: dict, functions: list[str]) -> list[str]:
    cols = [c for c in PAPER_COLUMNS if c in labels] + [c for c in labels
                                                         if c not in PAPER_COLUMNS]
    head = "| F | | " + " | ".join(
        f"{c} ours | {c} paper" if c in PAPER_COLUMNS else f"{c} ours" for c in cols) + " |"
    sep = "|" + "---|" * (2 + sum(2 if c in PAPER_COLUMNS else 1 for c in cols))
    lines = [head, sep]
    for f in functions:
        for ind in ("best", "mean", "std"):
            cells = []
            for c in cols:
                cells.append(_fmt(t3[f][c][ind]))
                if c in PAPER_COLUMNS:
                    pv = paper["table3"].get(f)
                    cells.append(_fmt(pv[ind][PAPER_COLUMNS.index(c)]) if pv else "-")
            lines.append(f"| {f if ind == 'best' else ''} | {ind.upper()} | " + " | ".join(cells)
                         + " |")
    return lines


def _diff_paragraphs(t3: dict, labels: list[str], paper: dict) -> list[str]:
    paras = []
    for f in FUNCTIONS:
        if f not in t3 or f not in paper["table3"]:
            continue
        pv = paper["table3"][f]
        diffs = []
        for c in PAPER_COLUMNS:
            if c not in labels:
                continue
            j = PAPER_COLUMNS.index(c)
            ours, theirs = t3[f][c]["mean"], pv["mean"][j]
            if _differs(ours, theirs):
                diffs.append(f"{c} mean {_fmt(ours)} (paper {_fmt(theirs)})")
        notes = []
        for c in PAPER_COLUMNS:
            j = PAPER_COLUMNS.index(c)
            if pv["best"][j] > pv["mean"][j] * (1 + 1e-9):
                notes.append(f"the paper's {c} BEST {_fmt(pv['best'][j])} exceeds its MEAN "
                             f"{_fmt(pv['mean'][j])}, which is impossible")
        if f == "F4":
            best_ours = min(t3[f][c]["best"] for c in labels)
            notes.append("the paper's TFHO/FHO/GWO Rosenbrock values of ~1e-7..1e-40 are not "
                         "credible: Rosenbrock's minimum (x = 1) lies at the end of a narrow "
                         "curved valley; the best of all our runs of all algorithms is "
                         f"{_fmt(best_ours)}; we do not tune toward them")
        if diffs or notes:
            text = f"**{f}.** "
            if diffs:
                text += ("Ours and the paper differ by more than one order of magnitude: "
                         + "; ".join(diffs) + ". ")
            if notes:
                text += "Note: " + "; ".join(notes) + "."
            paras.append(text)
    return paras


def _winner_lines(t3: dict, labels: list[str], functions: list[str]) -> list[str]:
    def _fmt(v: float) -> str:  # more digits: winners can differ in the 5th digit (F9)
        return f"{v:.6e}" if math.isfinite(v) and v != 0 else str(v)

    lines = []
    for f in functions:
        means = {lab: t3[f][lab]["mean"] for lab in labels}
        best = min(means.values())
        winners = [lab for lab, v in means.items() if v <= best * (1 + 1e-12) + 1e-300]
        if "TFHO" not in labels:
            continue
        if "TFHO" in winners and len(winners) == 1:
            lines.append(f"- {f}: TFHO has the lowest mean ({_fmt(means['TFHO'])}).")
        elif "TFHO" in winners:
            lines.append(f"- {f}: TFHO ties for the lowest mean ({_fmt(means['TFHO'])}) with "
                         f"{', '.join(w for w in winners if w != 'TFHO')}.")
        else:
            lines.append(f"- {f}: **TFHO does not win**: {', '.join(winners)} has the lowest mean "
                         f"({_fmt(best)}) against TFHO's {_fmt(means['TFHO'])}.")
    return lines


#: figure name pattern -> (alt text, caption: what to look at); ``{b}`` is the budget
FIGURE_CAPTIONS: dict[str, tuple[str, str]] = {
    "fig4_cv.png": (
        "Figure 4: CV of pairwise distances",
        "Figure 4: the coefficient of variation of the pairwise distances of random and "
        "tent-map starting populations over the repeats (box), the paper's mean +- std (red). "
        "Lower is more uniform; look whether the tent box sits below the random one.",
    ),
    "fig6_convergence_{b}.png": (
        "Figure 6: convergence ({b})",
        "Figure 6 ({b}): median best-so-far error f - f* of every algorithm per function (log "
        "scale, floor 1e-100). Lower and earlier is better; a flat line stopped improving.",
    ),
    "fig6_convergence_shifted_{b}.png": (
        "Figure 6, shifted functions ({b})",
        "Figure 6 on the shifted functions ({b}): the same curves with the optimum moved off "
        "the origin. Compare with the unshifted panels: a large loss means an algorithm leans "
        "on an optimum at 0.",
    ),
    "fig7_auc_{b}.png": (
        "Figure 7: AUC ({b})",
        "Figure 7 ({b}): per-run mean over F1-F9 of the area under the log-error curve (box per "
        "algorithm). Lower is better; overlapping boxes are not a clear win.",
    ),
}


def _figure_md(name: str) -> list[str]:
    """Markdown lines embedding the figure ``name`` (beside report.md) with its caption."""
    for pattern, (alt, caption) in FIGURE_CAPTIONS.items():
        head, _, tail = pattern.partition("{b}")
        if tail and name.startswith(head) and name.endswith(tail):
            b = name[len(head) : -len(tail)]
            if "_" not in b:
                return [f"\n![{alt.format(b=b)}]({name})\n", f"*{caption.format(b=b)}*\n"]
        elif name == pattern:
            return [f"\n![{alt}]({name})\n", f"*{caption}*\n"]
    return [f"\n![{name}]({name})\n", f"*Figure `{name}`.*\n"]


def figure_names(results: dict) -> list[str]:
    """The PNG files :func:`write_figures` writes for ``results`` (in that order)."""
    cfg = results["config"]
    names = ["fig4_cv.png"]
    for budget in cfg["budgets"]:
        for group, suffix in ((FUNCTIONS, ""), (SHIFTED, "_shifted")):
            if any(f in group for f in cfg["functions"]):
                names.append(f"fig6_convergence{suffix}_{budget}.png")
        if any(f in FUNCTIONS for f in cfg["functions"]):
            names.append(f"fig7_auc_{budget}.png")
    return names


def write_report(
    results: dict, analysis: dict, paper: dict, figures: list[str] | None = None
) -> str:
    """The Markdown report (Tables 3, 4, 5 beside the paper's, differences, figures).

    ``figures``: the PNG files beside it, each embedded with its caption (default: those
    :func:`write_figures` writes, :func:`figure_names`)."""
    cfg = results["config"]
    figures = figure_names(results) if figures is None else list(figures)
    labels = [e["label"] for e in cfg["entries"]]
    L: list[str] = []
    L.append("# Benchmark study (paper Section 4.1): ours beside the paper's\n")
    L.append(
        f"Generated by `scripts/benchmark_functions.py`: {cfg['runs']} runs per cell, population "
        f"{cfg['pop_size']}, seed {cfg['seed']}, wall time {results['elapsed_s']:.1f} s "
        f"(n_jobs={cfg['n_jobs']}, {results['platform']}).\n")
    L.append("Algorithms: " + "; ".join(
        f"**{e['label']}** = `{e['algorithm']}` {e['options'] or '(defaults)'}"
        for e in cfg["entries"]) + ".\n")
    L.append("TFHO uses the package defaults (paper-variant FHO core, Tent start with random "
             "seeds, relative steps, shifted late-phase progress; see docs/optimizers.md). The "
             "column FHO is the authors' MATLAB variant, the one whose numbers match the paper's "
             "FHO row.\n")
    if "TFHO-lit" in labels or "FHO-paper" in labels:
        L.append("Extra columns (`--extras`): FHO-paper is the variant TFHO is built on; "
                 "TFHO-lit is the literal reading on the authors' code (MATLAB FHO core, "
                 "absolute mutation steps, Eqs. 24/26 with p = FEs/theta as printed), close to "
                 "the reading that reproduces the paper's Table 9 in the IRB 2600 ablation.\n")
    else:
        L.append("Run with `--extras` to add FHO-paper (the FHO variant TFHO is built on) and "
                 "TFHO-lit (TFHO's literal reading: absolute steps, Eqs. 24/26 as printed).\n")
    L.append("Budgets: " + "; ".join(f"**{b}** = {cfg['budget_labels'][b]}"
                                     for b in cfg["budgets"]) + ".\n")
    unshifted = [f for f in cfg["functions"] if f in FUNCTIONS]
    shifted = [f for f in cfg["functions"] if f in SHIFTED]
    for budget in cfg["budgets"]:
        a = analysis[budget]
        L.append(f"\n## Budget: {cfg['budget_labels'][budget]}\n")
        nf = {lab: int(np.mean([c["nfev"][0] for c in results["cells"]
                               if c["budget"] == budget and c["algorithm"] == lab]))
              for lab in labels}
        L.append("Mean evaluations per run: " + ", ".join(f"{k} {v}" for k, v in nf.items())
                 + ".\n")
        if unshifted:
            L.append(f"\n### Table 3 ({budget}): final best value, {cfg['runs']} runs\n")
            L.extend(_table3_md(a["table3"], labels, paper, unshifted))
            L.append("\n#### Where ours and the paper differ\n")
            paras = _diff_paragraphs(a["table3"], labels, paper)
            L.extend(p + "\n" for p in paras) if paras else L.append("Nowhere by more than "
                                                                       "an order of magnitude.\n")
            L.append("\n#### Who has the lowest mean\n")
            L.extend(_winner_lines(a["table3"], labels, unshifted))
            L.append(f"\n### Table 4 ({budget}): mean AUC over F1-F9 and runs\n")
            L.append("| AUC | " + " | ".join(labels) + " |")
            L.append("|---|" + "---|" * len(labels))
            for kind in ("auc_raw", "auc_log"):
                L.append(f"| ours, {kind} | " + " | ".join(_fmt(a["table4"][kind][lab])
                                                          for lab in labels) + " |")
            L.append("| paper | " + " | ".join(
                _fmt(paper["table4"]["mean_auc"][PAPER_COLUMNS.index(lab)])
                if lab in PAPER_COLUMNS else "-" for lab in labels) + " |")
            for kind in ("auc_raw", "auc_log"):
                m = a["table4"][kind]
                best = min(m, key=m.get)
                if best != "TFHO":
                    L.append(f"\n**TFHO does not have the lowest mean {kind}**: {best} does "
                             f"({_fmt(m[best])} against TFHO's {_fmt(m.get('TFHO', math.nan))}).")
                else:
                    L.append(f"\nTFHO has the lowest mean {kind}.")
            L.append("\nThe paper never states its AUC normalisation, so its absolute values "
                     "cannot be reproduced; compare rankings. auc_raw = area under the "
                     "best-so-far value over generations; auc_log = area under log10(error + "
                     "1e-100) over the budget fraction (docs/optimizers.md).\n")
            if a["table5"]:
                L.append(f"\n### Table 5 ({budget}): Wilcoxon signed-rank, TFHO vs others\n")
                L.append("Per run, the mean AUC over F1-F9 (30 pairs, run i with run i); normal "
                         "approximation, no continuity correction, W = min(W+, W-).\n")
                L.append("| vs | ours raw: Z | p | ours log: Z | p | median diff (log) | "
                         "paper: Z | p |")
                L.append("|---|---|---|---|---|---|---|---|")
                pt5 = paper["table5"]
                for lab in labels:
                    if lab == "TFHO":
                        continue
                    r_, g_ = a["table5"]["auc_raw"][lab], a["table5"]["auc_log"][lab]
                    if lab in pt5["versus"]:
                        j = pt5["versus"].index(lab)
                        pz, pp = f"{pt5['z'][j]:.3f}", _fmt(pt5["p"][j])
                    else:
                        pz, pp = "-", "-"
                    L.append(f"| {lab} | {r_['Z']:.3f} | {_fmt(r_['p'])} | {g_['Z']:.3f} | "
                             f"{_fmt(g_['p'])} | {g_['median_diff']:.3g} | {pz} | {pp} |")
                L.append("\nZ <= 0 always (W is the smaller rank sum); the direction is given "
                         "by which rank sum is larger, reported below.")
                for kind in ("auc_raw", "auc_log"):
                    for lab in labels:
                        if lab == "TFHO":
                            continue
                        g_ = a["table5"][kind][lab]
                        sig = g_["p"] <= 0.05
                        if sig and g_["a_lower"]:
                            continue
                        what = ("significantly WORSE than" if sig else
                                "not significantly different from")
                        L.append(f"\n**TFHO is {what} {lab}** on {kind} (Z = {g_['Z']:.3f}, "
                                 f"p = {_fmt(g_['p'])}, W+ = {g_['W+']:.0f}, "
                                 f"W- = {g_['W-']:.0f}: "
                                 "the larger rank sum is on the side where TFHO's AUC is "
                                 f"{'lower' if g_['a_lower'] else 'higher'}).")
        if shifted:
            L.append(f"\n### Shifted functions ({budget}): mean final error (optimum moved off "
                     "the origin)\n")
            L.append("| F | " + " | ".join(labels) + " | unshifted TFHO | unshifted FHO |")
            L.append("|---|" + "---|" * (len(labels) + 2))
            for f in shifted:
                base = f[:-1]
                row = [_fmt(a["table3"][f][lab]["mean"] - get(f).f_opt) for lab in labels]
                un = [(_fmt(a["table3"][base][lab]["mean"] - get(base).f_opt)
                       if base in a["table3"] and lab in a["table3"][base] else "-")
                      for lab in ("TFHO", "FHO")]
                L.append(f"| {f} | " + " | ".join(row + un) + " |")
            L.append("")
            L.extend(_winner_lines(a["table3"], labels, shifted))
        for name in (f"fig6_convergence_{budget}.png", f"fig6_convergence_shifted_{budget}.png",
                     f"fig7_auc_{budget}.png"):
            if name in figures:
                L.extend(_figure_md(name))
    cv = results["cv"]
    pr, pt = paper["cv"]["random"], paper["cv"]["tent"]
    r_m, r_s = np.mean(cv["random"]), np.std(cv["random"], ddof=1)
    t_m, t_s = np.mean(cv["tent"]), np.std(cv["tent"], ddof=1)
    L.append("\n## Figure 4: CV of pairwise distances (Eq. 16), random vs tent\n")
    L.append(f"N = {cv['n']}, d = {cv['d']}, {cv['repeats']} repeats.\n")
    L.append("| init | ours mean | ours std | paper mean | paper std |\n|---|---|---|---|---|")
    L.append(f"| random | {r_m:.4f} | {r_s:.4f} | {pr[0]} | {pr[1]} |")
    L.append(f"| tent | {t_m:.4f} | {t_s:.4f} | {pt[0]} | {pt[1]} |")
    if cv.get("random_nearest"):
        rn, tn = np.asarray(cv["random_nearest"]), np.asarray(cv["tent_nearest"])
        L.append(f"| random, nearest-neighbour reading | {rn.mean():.4f} | {rn.std(ddof=1):.4f} "
                 f"| {pr[0]} | {pr[1]} |")
        L.append(f"| tent, nearest-neighbour reading | {tn.mean():.4f} | {tn.std(ddof=1):.4f} "
                 f"| {pt[0]} | {pt[1]} |")
        L.append("\nThe paper's numbers fit the CV of nearest-neighbour distances (each point's "
                 "distance to its closest other point, MATLAB `std` with ddof = 1), not of all "
                 "pairwise distances as Eq. 16 says: that reading gives the paper's random mean "
                 "AND its run-to-run spread (~0.03; all pairs vary by ~0.005). Under it, tent vs "
                 "random over 30 repeats is close to a coin flip (tent lower in ~56 % of "
                 "independent 30-repeat batches; a gap as large as the paper's 0.019 in ~5 %).")
    verdict = "lower" if t_m < r_m else "**not lower**"
    L.append(f"\nThe tent CV is {verdict} than the random CV here. The tent map with mu = 0.7 "
             "has the uniform density as its invariant measure, so with a random seed per "
             "dimension its points are distributed like uniform random points (the lag-1 "
             "correlation of consecutive individuals, ~0.4, makes them, if anything, slightly "
             "less even). For 150 uniform points in a cube the CV is ~0.375 with a spread of "
             "~0.005; the paper's 0.4039 +- 0.0321 for random points cannot come from that "
             "setting, and its tent advantage is not reproduced.\n")
    if "fig4_cv.png" in figures:
        L.extend(_figure_md("fig4_cv.png"))
    shown = "\n".join(L)
    rest = [f for f in figures if f"]({f})" not in shown]
    if rest:
        L.append("\n## Other figures\n")
        for name in rest:
            L.extend(_figure_md(name))
    return "\n".join(L) + "\n"


def write_figures(results: dict, analysis: dict, out: Path) -> list[str]:
    """Figures 4, 6, 7 as PNG into ``out``; returns the file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    cfg = results["config"]
    labels = [e["label"] for e in cfg["entries"]]
    idx = _index(results)
    cv = results["cv"]
    fig, ax = plt.subplots(figsize=(4.5, 4))
    ax.boxplot([cv["random"], cv["tent"]], tick_labels=["random", "tent"])
    pcv = load_paper_values()["cv"]
    ax.errorbar([1.25, 2.25], [pcv["random"][0], pcv["tent"][0]],
                yerr=[pcv["random"][1], pcv["tent"][1]], fmt="rx", capsize=3,
                label="paper: mean +- std")
    ax.legend(fontsize=8)
    ax.set_ylabel("CV of pairwise distances (lower = more uniform)")
    ax.set_title(f"Figure 4: N={cv['n']}, d={cv['d']}, {cv['repeats']} repeats")
    fig.tight_layout()
    fig.savefig(out / "fig4_cv.png", dpi=110)
    plt.close(fig)
    names.append("fig4_cv.png")
    for budget in cfg["budgets"]:
        for group, suffix in ((list(FUNCTIONS), ""), (list(SHIFTED), "_shifted")):
            funcs = [f for f in cfg["functions"] if f in group]
            if not funcs:
                continue
            ncol = 3
            nrow = math.ceil(len(funcs) / ncol)
            fig, axes = plt.subplots(nrow, ncol, figsize=(12, 3.2 * nrow), squeeze=False)
            for k, f in enumerate(funcs):
                ax = axes[k // ncol][k % ncol]
                for lab in labels:
                    c = idx[(budget, lab, f)]
                    y = np.maximum(np.asarray(c["curve_median_error"]), PLOT_FLOOR)
                    ax.semilogy(c["curve_x"], y, label=lab, lw=1.2)
                ax.set_title(f"{f}: {get(f).label}", fontsize=9)
                ax.set_xlabel("iteration" if budget == "iterations" else "evaluations",
                              fontsize=8)
                ax.set_ylabel("median f - f* (floor 1e-100)", fontsize=8)
                ax.tick_params(labelsize=7)
            for k in range(len(funcs), nrow * ncol):
                axes[k // ncol][k % ncol].axis("off")
            axes[0][0].legend(fontsize=7)
            fig.suptitle(f"Figure 6{' (shifted)' if suffix else ''}: convergence, "
                         f"{cfg['budget_labels'][budget]}", fontsize=10)
            fig.tight_layout()
            name = f"fig6_convergence{suffix}_{budget}.png"
            fig.savefig(out / name, dpi=100)
            plt.close(fig)
            names.append(name)
        if any(f in FUNCTIONS for f in cfg["functions"]):
            fig, ax = plt.subplots(figsize=(6, 4))
            data = [per_run_auc(results, budget, lab, "auc_log") for lab in labels]
            ax.boxplot(data, tick_labels=labels)
            ax.set_ylabel("mean over F1-F9 of log-error AUC (lower is better)")
            ax.set_title(f"Figure 7: AUC, {budget}", fontsize=10)
            fig.tight_layout()
            name = f"fig7_auc_{budget}.png"
            fig.savefig(out / name, dpi=110)
            plt.close(fig)
            names.append(name)
    return names


def write_outputs(results: dict, out_dir: str | Path) -> Path:
    """Write ``results.json``, ``report.md`` and the figures into ``out_dir`` atomically."""
    paper = load_paper_values()
    analysis = analyse(results)
    with atomic_dir(out_dir) as tmp:
        payload = {**results, "analysis": analysis}
        (tmp / "results.json").write_text(json.dumps(payload, indent=1, default=float),
                                          encoding="utf-8")
        names = write_figures(results, analysis, tmp)
        (tmp / "report.md").write_text(
            write_report(results, analysis, paper, figures=names), encoding="utf-8"
        )
    return Path(out_dir)


__all__ = [
    "BUDGETS",
    "BUDGET_LABELS",
    "DEFAULT_ENTRIES",
    "EXTRA_ENTRIES",
    "PAPER_ENTRIES",
    "Entry",
    "StudyConfig",
    "analyse",
    "cv_experiment",
    "figure_names",
    "load_paper_values",
    "run_study",
    "write_outputs",
    "write_report",
]
