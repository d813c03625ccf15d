"""The summary of a batch (:func:`planner.case.batch.run_batch`): ``summary.csv`` and
``summary.md``, one row per task (task, method, total time, feasible, compute time, error),
written atomically.

CSV columns: ``task,source,status,method,total_s,feasible,compute_s,cpu_s,n_points,n_joints,
error`` (empty cells for values a task does not have; times in s).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

from planner._io import write_text_atomic
from planner.report.markdown import md_table

if TYPE_CHECKING:  # annotations only: planner.case.batch calls this module (no import circle)
    from planner.case.batch import BatchResult, BatchRow

__all__ = ["SUMMARY_COLUMNS", "summary_csv", "summary_md", "write_summary"]

#: Columns of summary.csv.
SUMMARY_COLUMNS = (
    "task", "source", "status", "method", "total_s", "feasible", "compute_s", "cpu_s",
    "n_points", "n_joints", "error",
)  # fmt: skip


def _cell(v: object, nd: int = 6) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.{nd}f}" if math.isfinite(v) else ""
    return str(v)


def summary_csv(rows: tuple[BatchRow, ...] | list[BatchRow]) -> str:
    """The text of summary.csv."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for r in rows:
        d = r.to_dict()
        w.writerow([_cell(d[c], 6 if c == "total_s" else 3) for c in SUMMARY_COLUMNS])
    return buf.getvalue()


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def summary_md(result: BatchResult) -> str:
    """The text of summary.md: settings, one table, the failures."""
    s = result.settings
    rows = result.rows
    counts = {k: sum(r.status == k for r in rows) for k in ("planned", "resumed", "failed",
                                                          "not run")}
    L = ["# Batch summary", ""]
    if s.command:
        L += [f"Command: `{s.command}`", ""]
    L.append(
        f"{len(rows)} task(s): {counts['planned']} planned, {counts['resumed']} resumed "
        f"(finished earlier, not planned again), {counts['failed']} failed, "
        f"{counts['not run']} not run. Layout: {result.layout}; this run took "
        f"{result.wall_s:.1f} s wall."
    )
    L.append("")
    L.append(
        f"Settings: method {s.method or 'per task (default auto)'}, algorithm {s.algorithm}, "
        f"{s.max_fes} evaluations, population {s.pop_size}, seed {s.seed}, objective "
        f"{s.objective}, ablation runs {s.runs}, TOPP-RA {'on' if s.toppra else 'off'}."
    )
    L.append("")
    table = []
    for r in rows:
        table.append([
            r.task,
            r.method or "",
            _cell(r.total_s, 4),
            _cell(r.feasible),
            _cell(r.compute_s, 2),
            _cell(r.cpu_s, 2),
            r.status,
            _md_escape(r.error or ""),
        ])  # fmt: skip
    L.append(md_table(["task", "method", "total (s)", "feasible", "compute (s)", "CPU (s)",
                       "status", "error"], table))  # fmt: skip
    L.append("")
    L.append(
        "Each planned task has its folder `<task>/` (report.md, report.json, trajectory.csv, "
        "figures/, animation.html, batch.json = the completion marker); a failed task's folder "
        "holds error.txt. Rerunning the same command plans only the tasks without a matching "
        "marker. Compute time: wall-clock of planning and making the outputs in the worker; "
        "CPU time: of that worker thread."
    )
    return "\n".join(L) + "\n"


def write_summary(result: BatchResult) -> tuple[Path, Path]:
    """Write ``summary.csv`` and ``summary.md`` into ``result.out_dir`` (atomically)."""
    out = Path(result.out_dir)
    a = write_text_atomic(out / "summary.csv", summary_csv(result.rows))
    b = write_text_atomic(out / "summary.md", summary_md(result))
    return a, b
