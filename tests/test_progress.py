"""Progress on stderr (issue 24): every phase the user waits for has a bar with a known total
that reaches it, the ablation's bar moves while the other phases run, ``--quiet`` shows
nothing; the ablation's background result thread gives the same numbers as one process."""

from __future__ import annotations

import re
import subprocess
import sys
import time

from planner._io import robots_dir
from planner.case import ablation as ab
from planner.case import load_paper_case


def _plan(*args: str, cwd) -> subprocess.CompletedProcess:
    task = str(robots_dir() / "tasks" / "ur5_3.toml")
    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--waypoints", task, "--fes", "600",
         "--no-animation", "--runs", "2", "--jobs", "2", *args],
        capture_output=True, text=True, cwd=cwd, timeout=900,
    )  # fmt: skip


def _final_counts(stderr: str) -> dict[str, tuple[int, int]]:
    """The last ``done/total`` each bar showed, by its label."""
    out = {}
    for line in re.split(r"[\r\n]", stderr):
        m = re.match(r"\s*(.+?):\s+\d+%\|.*?\|\s*(\d+)/(\d+) ", line)
        if m:
            out[m.group(1)] = (int(m.group(2)), int(m.group(3)))
    return out


def test_progress_bars_move_to_their_totals_and_quiet_silences_them(tmp_path):
    res = _plan("--out", str(tmp_path / "loud"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    bars = _final_counts(res.stderr)
    for label in ("reference optima", "shared timing", "TOPP-RA", "jerk-limited plan",
                  "torques, closed loop", "writing outputs", "ablation (alongside)"):
        assert label in bars, (label, sorted(bars))
    # every bar has a total (no "0it") and reached it; the ablation's is its 6 x 2 runs
    assert all(done == total > 0 for done, total in bars.values()), bars
    assert bars["ablation (alongside)"] == (12, 12)
    assert bars["reference optima"] == (2, 2)  # the coupled problem and the ablation's joint
    assert not re.search(r": 0it ", res.stderr)  # a bar without a total

    quiet = _plan("--quiet", "--out", str(tmp_path / "quiet"), cwd=tmp_path)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stderr == "" and quiet.stdout == ""


def test_ablation_results_thread_gives_the_same_numbers():
    case = load_paper_case("paper")
    expect = ab.AblationRunner(case, "penalty", 2, 20, 600, 3, 1).collect()
    steps = []
    runner = ab.AblationRunner(case, "penalty", 2, 20, 600, 3, 2)
    got = runner.start(lambda phase, k: steps.append((phase, k))).collect()
    assert steps == [("ablation", 1)] * len(runner.jobs)
    for name, row in expect.rows.items():
        assert got.rows[name].values == row.values, name


def test_terminating_idle_ablation_workers_never_hangs():
    """Pool.terminate on workers idle on the task queue, with the CLI's SIGTERM handler
    installed (the workers inherit it): each returns at once (it hung in ~1 of 8 before the
    workers reset SIGTERM to its default)."""
    from planner.cli import sigterm_as_interrupt

    case = load_paper_case("paper")
    with sigterm_as_interrupt():
        for _ in range(6):
            runner = ab.AblationRunner(case, "penalty", 1, 10, 60, 3, 2)
            runner.start(lambda phase, k: None)
            deadline = time.monotonic() + 60
            while runner._pending and time.monotonic() < deadline:
                time.sleep(0.05)
            pool = runner._pool
            t0 = time.monotonic()
            pool.terminate()  # what close() does after a stall or on Ctrl-C
            pool.join()
            assert time.monotonic() - t0 < 10
            runner._pool = None
            runner.close()
