"""Outputs of the comparison suite (:func:`planner.case.compare.run_suite`): ``results.md``
(one table per task and the summary tables), ``results.json`` and ``figure.png``, written
atomically into one folder (:func:`write_suite`).

``results.json`` keys: ``command``, ``settings``, ``layout``, ``wall_s``, ``cpu_s``,
``load_average``, ``machine``, ``tasks`` (per task: ``task``, ``source``, ``robot``,
``n_points``, ``n_joints``, ``limits_source``, ``methods`` (one
:meth:`ComparisonEntry.to_dict` per method, with ``ratio_to_jerk_limited``), ``plan_wall_s``,
``plan_cpu_s``, ``jerk_limited_wall_s``, ``jerk_limited_cpu_s``, ``jerk_limited_stage``,
``notes``, ``targets``), ``failures``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import atomic_dir, atomic_path
from planner.case.compare import (
    METHOD_KEYS,
    METHOD_NAMES,
    POLY_RATIO_TARGET,
    SuiteResult,
    TargetCheck,
    TaskComparison,
    check_targets,
)
from planner.report.markdown import md_table

__all__ = [
    "SUITE_FILES",
    "plot_suite",
    "suite_dict",
    "suite_from_dict",
    "suite_md",
    "update_docs",
    "write_suite",
]

#: Files :func:`write_suite` writes.
SUITE_FILES = ("results.md", "results.json", "figure.png")


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _task_dict(tc: TaskComparison) -> dict[str, Any]:
    methods = []
    for e in tc.entries:
        d = e.to_dict()
        d["ratio_to_jerk_limited"] = _num(tc.ratio(e.key))
        methods.append(d)
    return {
        "task": tc.task,
        "source": tc.source,
        "robot": tc.robot,
        "n_points": tc.n_points,
        "n_joints": tc.n_joints,
        "limits_source": tc.limits_source,
        "methods": methods,
        "plan_wall_s": tc.plan_wall_s,
        "plan_cpu_s": tc.plan_cpu_s,
        "jerk_limited_wall_s": tc.jerk_limited_wall_s,
        "jerk_limited_cpu_s": tc.jerk_limited_cpu_s,
        "jerk_limited_stage": tc.jerk_limited_stage,
        "poly_planned_by": tc.poly_planned_by,
        "notes": list(tc.notes),
        "targets": asdict(check_targets(tc)),
    }


def suite_dict(res: SuiteResult, command: str = "") -> dict[str, Any]:
    """What results.json holds (see the module docstring)."""
    return {
        "command": command,
        "settings": asdict(res.settings),
        "layout": res.layout,
        "wall_s": res.wall_s,
        "cpu_s": res.cpu_s,
        "load_average": list(res.load_average),
        "machine": dict(res.machine),
        "tasks": [_task_dict(t) for t in res.tasks],
        "failures": [asdict(f) for f in res.failures],
    }


def _f(x: float | None, nd: int = 3) -> str:
    if x is None or not math.isfinite(float(x)):
        return "-"
    return f"{x:.{nd}f}"


def _yes(flag: bool | None) -> str:
    return "-" if flag is None else ("yes" if flag else "**NO**")


def _summary_tables(res: SuiteResult) -> list[str]:
    keys = [k for k in METHOD_KEYS if any(t.entry(k) for t in res.tasks)]
    L = ["## Summary", ""]
    L.append(
        "Duration of each method over the jerk-limited plan's (1 = as fast; above 1 slower), "
        "per task:"
    )
    L.append("")
    header = ["task", "N", "n", "jerk-limited (s)"] + [
        METHOD_NAMES[k] for k in keys if k != "jerk_limited"
    ]
    rows = []
    for t in res.tasks:
        jl = t.entry("jerk_limited")
        rows.append(
            [t.task, str(t.n_points), str(t.n_joints), _f(jl.total_s if jl else None, 4)]
            + [_f(t.ratio(k)) for k in keys if k != "jerk_limited"]
        )
    L += [md_table(header, rows), ""]
    L.append(
        "Per method over the tasks: duration ratio to the jerk-limited plan (geometric mean, "
        "range), smoothness (largest acceleration jump at a knot, largest peak jerk over its "
        "limit; TOPP-RA's jerk is unbounded where its acceleration jumps) and compute time "
        "(mean wall-clock per task, in the worker; for the 3-5-...-5-3 plan its coupled timing "
        "optimisation and polish: the reference optimum that `plan_case` solves first, most of "
        "its time, is not counted):"
    )
    L.append("")
    rows = []
    for k in keys:
        es = [(t, t.entry(k)) for t in res.tasks if t.entry(k) is not None]
        ratios = [t.ratio(k) for t, _ in es if t.ratio(k) is not None]
        jumps = [e.max_acceleration_jump for _, e in es]
        jerks = [e.jerk_ratio for _, e in es if e.jerk_ratio is not None]
        comp = [e.compute_s for _, e in es]
        gm = float(np.exp(np.mean(np.log(ratios)))) if ratios else None
        rows.append([
            METHOD_NAMES.get(k, k),
            str(len(es)),
            _f(gm),
            f"{_f(min(ratios))} - {_f(max(ratios))}" if ratios else "-",
            _f(max(jumps) if jumps else None, 2),
            "yes" if all(e.jerk_bounded for _, e in es) else "no",
            _f(max(jerks) if jerks else None, 2)
            if all(e.jerk_bounded for _, e in es) else "unbounded",
            _f(float(np.mean(comp)) if comp else None, 3),
        ])  # fmt: skip
    L += [md_table(["method", "tasks", "ratio (geo. mean)", "ratio range",
                    "max acc. jump (rad/s^2)", "jerk bounded", "max jerk / limit",
                    "compute (s)"], rows), ""]  # fmt: skip
    return L


def _time_cell(c: TargetCheck) -> str:
    if c.time_target_s is None:
        return "-"
    return f"<= {c.time_target_s:g} s: wall {_yes(c.time_ok_wall)}, CPU {_yes(c.time_ok_cpu)}"


def _targets_table(res: SuiteResult) -> list[str]:
    L = ["## Targets of the jerk-limited planner", ""]
    L.append(
        f"Every task: the jerk-limited plan no slower than ruckig stopping at every waypoint and "
        f"at most {POLY_RATIO_TARGET} x the 3-5-...-5-3 plan. The paper's case: at most 6.40 s, "
        "found in at most 1 s; N = 10: planned in at most 5 s. Planner time = "
        "`plan_jerk_limited` alone inside `plan_case` (wall-clock and CPU of its worker; with "
        "several tasks at once on a shared machine the wall-clock is pessimistic, CPU time is "
        "what an idle core would take)."
    )
    L.append("")
    rows = []
    for t, c in zip(res.tasks, res.targets, strict=True):
        jl = t.entry("jerk_limited")
        rows.append([
            t.task,
            _f(jl.total_s if jl else None, 4),
            _yes(c.vs_stop),
            f"{_f(c.poly_ratio)} {_yes(c.vs_poly)}",
            "-" if c.total_target_s is None else f"<= {c.total_target_s:.2f}: {_yes(c.total_ok)}",
            _f(t.jerk_limited_wall_s, 2),
            _f(t.jerk_limited_cpu_s, 2),
            _time_cell(c),
            t.jerk_limited_stage or "-",
        ])  # fmt: skip
    L += [md_table(["task", "jerk-limited (s)", "<= stop", "/ 3-5-3 (<= 0.7)", "total target",
                    "planner wall (s)", "planner CPU (s)", "time target", "found by"], rows)]
    met = sum(c.met for c in res.targets)
    L += ["", f"Targets met on {met} of {len(res.tasks)} task(s) (times judged on CPU time).", ""]
    return L


def _task_section(t: TaskComparison) -> list[str]:
    L = [f"### {t.task}", ""]
    L.append(
        f"`{t.source}`: robot {t.robot}, {t.n_points} waypoints, {t.n_joints} joints. "
        f"Acceleration and jerk limits of the jerk-limited methods: {t.limits_source}. "
        f"plan_case took {t.plan_wall_s:.2f} s wall, {t.plan_cpu_s:.2f} s CPU."
    )
    L.append("")
    rows = []
    for e in t.entries:
        rows.append([
            METHOD_NAMES.get(e.key, e.label),
            _f(e.total_s, 4),
            _f(t.ratio(e.key)),
            _f(e.velocity_ratio),
            _f(e.acceleration_ratio),
            _f(e.jerk_ratio) if e.jerk_bounded else "unbounded",
            _f(e.max_acceleration_jump, 2),
            _f(e.compute_s, 3),
            "yes" if e.feasible else "**NO**",
        ])  # fmt: skip
    L.append(md_table(["method", "total (s)", "/ jerk-limited", "peak vel. / limit",
                       "peak acc. / limit", "peak jerk / limit", "max acc. jump (rad/s^2)",
                       "compute (s)", "feasible"], rows))  # fmt: skip
    notes = [e.note for e in t.entries if e.note]
    for n in dict.fromkeys(notes + list(t.notes)):
        L += ["", f"- {n}"]
    L.append("")
    return L


def suite_md(res: SuiteResult, command: str = "") -> str:
    """The text of results.md."""
    s = res.settings
    L = ["# Comparison suite: the planners on every task", ""]
    if command:
        L += [f"Command: `{command}`", ""]
    la = res.load_average
    load = ("-" if la[0] is None else f"{la[0]:.2f}") + " -> " + (
        "-" if la[1] is None else f"{la[1]:.2f}")
    L.append(
        f"{len(res.tasks)} task(s) compared, {len(res.failures)} failed. Layout: {res.layout}; "
        f"wall {res.wall_s:.1f} s, CPU {res.cpu_s:.1f} s summed over the tasks; machine "
        f"{res.machine.get('cpu', '?')}, {res.machine.get('cpus', '?')} CPUs, load average "
        f"{load}. Settings: 3-5-3 timing by {s.algorithm} ({s.max_fes} evaluations, population "
        f"{s.pop_size}, objective {s.objective}), seed {s.seed}; the jerk-limited planner with "
        "its defaults; no ablation."
    )
    L += ["", "![duration ratios and compute times](figure.png)", ""]
    L += _summary_tables(res)
    L += _targets_table(res)
    L += ["## Tasks", ""]
    for t in res.tasks:
        L += _task_section(t)
    if res.failures:
        L += ["## Failures", ""]
        L.append(md_table(["task", "source", "error"],
                          [[f.task, f.source, f.error.replace("|", "\\|")]
                           for f in res.failures]))  # fmt: skip
        L.append("")
    return "\n".join(L)


def plot_suite(res: SuiteResult, path: str | Path) -> Path:
    """``figure.png``: per task, each method's duration over the jerk-limited plan's (bars) and
    each method's compute time (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in METHOD_KEYS if any(t.entry(k) for t in res.tasks)]
    names = [t.task for t in res.tasks]
    x = np.arange(len(names))
    w = 0.8 / max(len(keys), 1)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 8), sharex=True)
    for i, k in enumerate(keys):
        r = [t.ratio(k) if t.ratio(k) is not None else np.nan for t in res.tasks]
        c = [t.entry(k).compute_s if t.entry(k) else np.nan for t in res.tasks]
        off = (i - (len(keys) - 1) / 2) * w
        ax1.bar(x + off, r, w, label=METHOD_NAMES.get(k, k))
        ax2.bar(x + off, c, w, label=METHOD_NAMES.get(k, k))
    ax1.axhline(1.0, color="k", lw=0.8)
    top = max((t.ratio(k) or 0.0 for t in res.tasks for k in keys), default=1.0)
    ax1.set_ylim(0.0, 1.35 * max(top, 1.0))  # room for the legend above the bars
    ax1.set_ylabel("duration / jerk-limited plan")
    ax1.set_title("Duration of each method relative to the jerk-limited plan (lower is faster)")
    ax1.legend(loc="upper left", fontsize=8, ncols=3)
    ax2.set_yscale("log")
    ax2.set_ylabel("compute time (s)")
    ax2.set_title("Compute time per method and task (worker wall-clock)")
    ax2.set_xticks(x, names, rotation=30, ha="right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return Path(path)


def write_suite(res: SuiteResult, out_dir: str | Path, command: str = "") -> dict[str, Any]:
    """Write results.md, results.json and figure.png into ``out_dir`` (replaced whole,
    atomically); return results.json's dict."""
    d = suite_dict(res, command)
    with atomic_dir(out_dir) as tmp:
        tmp = Path(tmp)
        (tmp / "results.json").write_text(json.dumps(d, indent=2) + "\n", encoding="utf-8")
        (tmp / "results.md").write_text(suite_md(res, command), encoding="utf-8")
        plot_suite(res, tmp / "figure.png")
        tmp.chmod(0o755)
        for p in tmp.iterdir():
            p.chmod(0o644)
    return d



#: Markers of the measured section of docs/comparison.md (``--write-docs``).
DOC_BEGIN = "<!-- suite-results:begin (scripts/compare_planners.py --write-docs) -->"
DOC_END = "<!-- suite-results:end -->"


def docs_section(res: SuiteResult, command: str = "") -> str:
    """The measured section of docs/comparison.md: the summary, the targets and one table per
    task, headings one level down, the figure as ``comparison.png``."""
    md = suite_md(res, command)
    body = md.split("\n", 1)[1].replace("](figure.png)", "](comparison.png)")
    out = []
    for line in body.splitlines():
        out.append("#" + line if line.startswith("#") else line)
    return "\n".join(out).strip() + "\n"


def update_docs(res: SuiteResult, command: str = "", docs_dir: str | Path | None = None) -> Path:
    """Rewrite the section between :data:`DOC_BEGIN` and :data:`DOC_END` of
    ``docs/comparison.md`` and the figure ``docs/comparison.png`` (atomically). Raises
    :class:`planner.errors.FileFormatError` when the markers are missing."""
    from planner._io import REPO_ROOT, write_text_atomic
    from planner.errors import FileFormatError

    folder = Path(docs_dir) if docs_dir is not None else REPO_ROOT / "docs"
    path = folder / "comparison.md"
    text = path.read_text(encoding="utf-8")
    if DOC_BEGIN not in text or DOC_END not in text:
        raise FileFormatError(f"{path}: the markers {DOC_BEGIN!r} and {DOC_END!r} are missing")
    head, rest = text.split(DOC_BEGIN, 1)
    _, tail = rest.split(DOC_END, 1)
    plot_suite(res, folder / "comparison.png")
    write_text_atomic(path, head + DOC_BEGIN + "\n" + docs_section(res, command) + DOC_END + tail)
    return path


def suite_from_dict(d: dict[str, Any]) -> SuiteResult:
    """The :class:`SuiteResult` back from results.json's dict (to rewrite the outputs or the
    docs without planning again)."""
    from planner.case.compare import SuiteFailure, SuiteSettings
    from planner.case.results import ComparisonEntry

    tasks = []
    for t in d["tasks"]:
        entries = tuple(
            ComparisonEntry(
                key=m["method"], label=m["label"], total_s=m["total_s"],
                velocity_ratio=m["peak_velocity_ratio"],
                acceleration_ratio=m["peak_acceleration_ratio"], jerk_ratio=m["peak_jerk_ratio"],
                max_acceleration_jump=m["max_acceleration_jump_rad_s2"],
                jerk_bounded=m["jerk_bounded"], compute_s=m["compute_s"], feasible=m["feasible"],
                note=m["note"],
            )  # fmt: skip
            for m in t["methods"]
        )
        tasks.append(TaskComparison(
            task=t["task"], source=t["source"], robot=t["robot"], n_points=t["n_points"],
            n_joints=t["n_joints"], limits_source=t["limits_source"], entries=entries,
            plan_wall_s=t["plan_wall_s"], plan_cpu_s=t["plan_cpu_s"],
            jerk_limited_wall_s=t["jerk_limited_wall_s"],
            jerk_limited_cpu_s=t["jerk_limited_cpu_s"],
            jerk_limited_stage=t["jerk_limited_stage"], poly_planned_by=t["poly_planned_by"],
            notes=tuple(t["notes"]),
        ))  # fmt: skip
    la = d.get("load_average") or [None, None]
    return SuiteResult(
        tasks=tuple(tasks),
        failures=tuple(SuiteFailure(**f) for f in d.get("failures", [])),
        settings=SuiteSettings(**d["settings"]),
        layout=d["layout"], wall_s=d["wall_s"], cpu_s=d["cpu_s"],
        load_average=(la[0], la[1]), machine=dict(d.get("machine", {})),
    )  # fmt: skip
