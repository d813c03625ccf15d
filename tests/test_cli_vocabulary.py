"""One vocabulary across the subcommands (issue 24): the parsers are walked, every shared
option has the same meaning and default wherever it appears, the deprecated spellings still work
with a warning on stderr, and ``planner --version`` prints the package version."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

import planner
from planner._io import REPO_ROOT
from planner.cli import build_parser, main
from planner.commands._common import DEFAULT_JOBS, DEFAULT_SEED, DeprecatedAlias
from planner.families import PARETO_CHOICES, PLAN_CHOICES

#: subcommands that write a folder / one file
FOLDER_COMMANDS = ("plan", "simulate", "pareto", "batch")
FILE_COMMANDS = ("urdf", "animate", "export")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _options(p: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {s: a for a in p._actions for s in a.option_strings}


def test_every_subcommand_speaks_the_shared_vocabulary():
    subs = _subparsers()
    assert set(FOLDER_COMMANDS + FILE_COMMANDS) <= set(subs)
    for name, p in subs.items():
        opts = _options(p)
        # --family is the trajectory family wherever it exists, with auto; its choices come from
        # the registry (pareto: the families with a Pareto adapter)
        if "--family" in opts:
            want = PARETO_CHOICES if name == "pareto" else PLAN_CHOICES
            assert tuple(opts["--family"].choices) == want, name
        # --method is never a current option: only the deprecated alias (of --family, or of
        # simulate's --integrator)
        if "--method" in opts:
            assert isinstance(opts["--method"], DeprecatedAlias), name
            assert opts["--method"].dest == ("integrator" if name == "simulate" else "family")
        for flag, default in (("--jobs", DEFAULT_JOBS), ("--seed", DEFAULT_SEED)):
            if flag in opts:
                assert opts[flag].default == default, (name, flag)
        if "--model-error" in opts:
            assert opts["--model-error"].default == 0.0
        assert "--closed-loop-model-error" not in opts or isinstance(
            opts["--closed-loop-model-error"], DeprecatedAlias
        )
        if name in FOLDER_COMMANDS:  # -o/--out is the output folder
            assert opts["-o"] is opts["--out"], name
            assert opts["--out"].dest == "out" and opts["--out"].metavar == "DIR", name
        if name in FILE_COMMANDS:  # one file: --file (-o too), --output deprecated
            assert opts["--file"] is opts["-o"] and opts["--file"].metavar == "FILE", name
            assert isinstance(opts["--output"], DeprecatedAlias), name
        if name in FOLDER_COMMANDS + FILE_COMMANDS:
            assert "--force" in opts, name
    for name in ("plan", "batch", "pareto"):
        assert "--family" in _options(subs[name]), name
    for name in ("plan", "batch"):
        assert "--no-toppra" in _options(subs[name]), name
    assert "--integrator" in _options(subs["simulate"])
    assert "--model-error" in _options(subs["plan"]) and "--model-error" in _options(
        subs["simulate"]
    )
    # the report's closed loop and `planner simulate` hold the end point equally long
    from planner.case.dynamics import CLOSED_LOOP_SETTINGS

    assert _options(subs["simulate"])["--hold"].default == CLOSED_LOOP_SETTINGS["hold"]


def test_deprecated_spellings_work_and_warn(capsys):
    subs = _subparsers()
    for name, argv, dest, value in (
        ("plan", ["--method", "353"], "family", "353"),
        ("batch", ["x.toml", "--out", "o", "--method", "jerk-limited"], "family", "jerk-limited"),
        ("plan", ["--closed-loop-model-error", "0.1"], "model_error", 0.1),
        ("simulate", ["--robot", "ur5", "--trajectory", "t.csv", "-o", "o", "--method", "euler"],
         "integrator", "euler"),
        ("urdf", ["x.dh.toml", "--output", "x.urdf"], "output", "x.urdf"),
    ):  # fmt: skip
        args = subs[name].parse_args(argv)
        assert str(getattr(args, dest)) == str(value), (name, argv)
        err = capsys.readouterr().err
        assert "deprecated" in err and argv[-2] in err, (name, err)
    # the new spellings are silent
    args = subs["plan"].parse_args(["--family", "353", "--model-error", "0.1", "-o", "x"])
    assert (args.family, args.model_error, str(args.out)) == ("353", 0.1, "x")
    assert capsys.readouterr().err == ""


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"planner {planner.__version__}"


def test_benchmark_script_help_shows_defaults():
    r = subprocess.run(
        [sys.executable, str(REPO_ROOT / "scripts" / "benchmark_functions.py"), "--help"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "(default: 30)" in r.stdout and "(default: 2026)" in r.stdout


def test_batch_force_replaces_a_task_folder_the_planner_did_not_write(tmp_path):
    """batch's --out is kept and resumed; --force means what it means elsewhere: a task folder
    the planner did not write is refused before any planning, and replaced with --force."""
    task = REPO_ROOT / "robots" / "tasks" / "irb2600_moves.toml"  # a fast task (~1 s)
    out = tmp_path / "b"
    mine = out / "irb2600_moves"
    mine.mkdir(parents=True)
    (mine / "notes.txt").write_text("mine\n")
    (out / "other.txt").write_text("kept\n")
    argv = [sys.executable, "-m", "planner", "batch", str(task), "--out", str(out),
            "--no-animation", "--quiet"]
    r = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert "irb2600_moves" in line and "--force" in line
    assert (mine / "notes.txt").read_text() == "mine\n" and not (out / "summary.csv").exists()
    r = subprocess.run([*argv, "--force"], capture_output=True, text=True, cwd=tmp_path,
                       timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert not (mine / "notes.txt").exists() and (mine / "report.json").is_file()
    assert (out / "other.txt").read_text() == "kept\n"  # the batch folder itself is kept
    # now a planner output: the same command resumes it without --force
    r = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    assert ",resumed," in (out / "summary.csv").read_text()
