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


def test_final_stderr_is_clean_in_a_file(tmp_path):
    """Into a file (not a terminal) every phase is one line with its final count: no cursor
    movement, carriage return or line of spaces left when the plan (ablation included) ends."""
    res = _plan("--out", str(tmp_path / "o"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "\x1b" not in res.stderr and "\r" not in res.stderr
    lines = res.stderr.splitlines()
    assert lines and all(line.strip() for line in lines), repr(res.stderr[-300:])
    assert _final_counts(res.stderr)["ablation (alongside)"] == (12, 12)


def test_pareto_progress_is_bars_with_totals_and_quiet_silences_it(tmp_path):
    task = str(robots_dir() / "tasks" / "ur5_3.toml")
    argv = [sys.executable, "-m", "planner", "pareto", "--waypoints", task, "--fes", "400",
            "--pop", "20", "--ws-weights", "2", "--ws-pop", "10", "--no-animation"]
    res = subprocess.run([*argv, "--out", str(tmp_path / "p")], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)  # fmt: skip
    assert res.returncode == 0, res.stderr
    bars = _final_counts(res.stderr)
    # the budgets of the command line: 400 evaluations per front, 2 fronts checked, 1 knee
    assert bars == {
        "Pareto front (evaluations)": (400, 400),
        "weighted sums tfho (evaluations)": (400, 400),
        "dense torque check (fronts)": (2, 2),
        "knee point, planned in full": (1, 1),
    }, bars
    # besides the bars, one note says which family (no text lines of progress)
    notes = [ln for ln in res.stderr.splitlines() if not re.search(r"\d+/\d+ \[", ln)]
    assert notes == ["planner pareto: family jerk-limited (auto: the case gives acceleration "
                     "and jerk limits, as `plan`)"], notes  # fmt: skip
    quiet = subprocess.run([*argv, "--out", str(tmp_path / "q"), "--quiet"],
                           capture_output=True, text=True, cwd=tmp_path, timeout=600)  # fmt: skip
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stderr == "" and quiet.stdout == ""


def test_nested_phases_keep_the_outer_bar_and_state_their_totals(capsys):
    """Routing (announced with its segments) and the clearance rounds (counted, their maximum
    stated) run inside another phase: the outer bar goes on, not restarted."""
    from planner.commands.plan import Progress
    from planner.timing.knot_states import LAZY_ROUNDS
    from planner.timing.lazy import MAX_ROUNDS

    p = Progress(enabled=True)
    p.start("reference", 2)
    p("reference", 1)
    p.start("route", 3)
    p("route", 3)
    p("clearance", 1)
    p("clearance", 1)
    p("reference", 1)
    p.close()
    err = capsys.readouterr().err
    assert _final_counts(err) == {"reference optima": (2, 2),
                                  "routing blocked segments (OMPL)": (3, 3)}  # fmt: skip
    assert err.count("reference optima") == 1
    assert re.search(
        rf"clearance rounds \(at most {MAX_ROUNDS} per polynomial timing, {LAZY_ROUNDS} per "
        r"jerk-limited one\): 2 \[", err), err  # fmt: skip
    assert not re.search(r": 0it ", err)
    quiet = Progress(enabled=False)
    quiet.start("route", 1)
    quiet("clearance", 1)
    quiet.close()
    assert capsys.readouterr().err == ""


def _screen(text: str) -> list[str]:
    """The rows a terminal shows after ``text`` (carriage return, line feed, cursor up and
    printable characters: what tqdm writes), rows without trailing spaces."""
    rows: list[list[str]] = [[]]
    r = c = 0
    i = 0
    while i < len(text):
        if text.startswith("\x1b[A", i):
            r, i = max(r - 1, 0), i + 3
            continue
        ch = text[i]
        i += 1
        if ch == "\r":
            c = 0
        elif ch == "\n":
            r += 1
            while len(rows) <= r:
                rows.append([])
        elif ch >= " ":
            row = rows[r]
            row.extend(" " * (c + 1 - len(row)))
            row[c] = ch
            c += 1
    return ["".join(x).rstrip() for x in rows]


def test_terminal_is_clean_when_the_plan_ends(tmp_path):
    """On a terminal (a pty of 100 columns) the bars, the ablation's line below included, are
    gone when the plan ends: every row of the screen is blank."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    task = str(robots_dir() / "tasks" / "ur5_3.toml")
    proc = subprocess.Popen(
        [sys.executable, "-m", "planner", "plan", "--waypoints", task, "--fes", "600",
         "--no-animation", "--runs", "2", "--jobs", "2", "--out", str(tmp_path / "o")],
        stdout=subprocess.DEVNULL, stderr=slave, cwd=tmp_path,
    )  # fmt: skip
    os.close(slave)
    out = b""
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        out += data
    os.close(master)
    assert proc.wait(timeout=900) == 0
    text = out.decode("utf-8", errors="replace")
    assert "ablation (alongside)" in text and "writing outputs" in text  # bars were shown
    assert all(row == "" for row in _screen(text)), _screen(text)
