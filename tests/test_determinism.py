"""Reproducibility and clean outputs (issue 7).

- The same command with the same seed gives byte-identical ``report.json`` (timing fields aside),
  ``trajectory.csv`` and ``animation.html``, for the IRB 2600 case and for the benchmark study.
- An interrupted run (SIGINT = Ctrl-C) leaves no output folder and no temporary files.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner._io import REPO_ROOT


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    res = subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )
    assert res.returncode == 0, res.stderr
    return res


def _strip_timings(obj):
    """Drop every key that measures wall time (``timings_s``, ``*wall*``, ``seconds``...)."""
    if isinstance(obj, dict):
        return {
            k: _strip_timings(v)
            for k, v in obj.items()
            if not (
                k in ("timings_s", "command", "elapsed_s", "compute_s", "cpu_s", "wall_s")
                or "wall" in k
                or k.endswith("_seconds")
            )
        }
    if isinstance(obj, list):
        return [_strip_timings(v) for v in obj]
    return obj


def test_irb2600_case_is_byte_identical_for_the_same_seed(tmp_path):
    script = str(REPO_ROOT / "scripts" / "plan_irb2600.py")
    outs = []
    for name in ("a", "b"):
        out = tmp_path / name
        _run([script, "--out", str(out), "--runs", "2", "--fes", "3000", "--seed", "7", "--quiet"],
             tmp_path)
        outs.append(out)
    a, b = outs
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()
    assert (a / "animation.html").read_bytes() == (b / "animation.html").read_bytes()
    ja = _strip_timings(json.loads((a / "report.json").read_text(encoding="utf-8")))
    jb = _strip_timings(json.loads((b / "report.json").read_text(encoding="utf-8")))
    assert json.dumps(ja, sort_keys=True) == json.dumps(jb, sort_keys=True)
    assert ja["seed"] == 7


def test_benchmark_study_is_identical_for_the_same_seed(tmp_path):
    script = str(REPO_ROOT / "scripts" / "benchmark_functions.py")
    res = []
    for name in ("a", "b"):
        out = tmp_path / name
        _run(
            [script, "--runs", "2", "--budget", "fes", "--functions", "F1,F9,F1s",
             "--jobs", "2", "--out", str(out), "--quiet"],
            tmp_path,
        )
        res.append(json.loads((out / "results.json").read_text(encoding="utf-8")))
    assert json.dumps(_strip_timings(res[0]), sort_keys=True) == json.dumps(
        _strip_timings(res[1]), sort_keys=True
    )


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT delivery differs on Windows")
def test_interrupted_run_leaves_no_partial_outputs(tmp_path):
    out = tmp_path / "irb2600"
    proc = subprocess.Popen(
        [sys.executable, str(REPO_ROOT / "scripts" / "plan_irb2600.py"), "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    # interrupt inside the planning, not during the imports (a third-party module's bare
    # ``except:`` around an import may swallow a KeyboardInterrupt there): wait for the first
    # progress line on stderr, which the planner prints once it has started planning
    seen = b""
    deadline = time.monotonic() + 120
    while b"reference" not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 1.0)
        if ready:
            chunk = os.read(proc.stderr.fileno(), 4096)
            if not chunk:
                break
            seen += chunk
    assert b"reference" in seen, f"no progress line before the deadline: {seen[-500:]!r}"
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=120)
    err = (seen + rest).decode("utf-8", "replace")
    assert proc.returncode != 0, "the run finished before it was interrupted"
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [], f"left behind: {list(tmp_path.iterdir())}"
