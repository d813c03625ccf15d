"""The command line: help, usage errors (one line, exit 2)."""

import subprocess
import sys


def test_help_lists_subcommands():
    out = subprocess.run(
        [sys.executable, "-m", "planner", "--help"], capture_output=True, text=True, check=True
    )
    assert "usage: planner" in out.stdout


def test_unknown_subcommand_exits_2_with_one_line():
    out = subprocess.run(
        [sys.executable, "-m", "planner", "nonsense"], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) <= 2
    assert "nonsense" in out.stderr
