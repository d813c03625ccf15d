"""Outputs never destroy user files (issue 15): the output-folder rules, checked before any work.

Every case of the "found when tried" list: ``--out DIR`` with a user's files, ``--out FILE``,
``--out .``, a read-only parent, SIGTERM; and the same mechanism for ``animate``, ``urdf``,
``export`` (files) and ``scripts/benchmark_functions.py`` (folder).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner._io import (
    MARKER_NAME,
    REPO_ROOT,
    atomic_dir,
    is_planner_output,
    prepare_output_dir,
    prepare_output_file,
)
from planner.cli import main
from planner.errors import InputError

#: the checkout under test comes first for every subprocess (scripts included)
ENV = dict(os.environ, PYTHONPATH=str(REPO_ROOT), MPLBACKEND="Agg")


def _cli(args: list[str], cwd: Path, timeout: float = 120, prefix: tuple[str, ...] = ()):
    return subprocess.run(
        [*prefix, sys.executable, "-m", "planner", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=ENV,
        timeout=timeout,
    )


def _users_folder(root: Path) -> Path:
    """A folder with a user's work in it: a file and a subfolder."""
    d = root / "thesis"
    (d / "chapters").mkdir(parents=True)
    (d / "thesis.tex").write_text("\\documentclass{article}\n", encoding="utf-8")
    (d / "chapters" / "intro.tex").write_text("Intro\n", encoding="utf-8")
    return d


def _snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------------ prepare_output_dir
def test_new_empty_and_marked_folders_are_accepted(tmp_path):
    assert prepare_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    (tmp_path / "empty").mkdir()
    prepare_output_dir(tmp_path / "empty")
    with atomic_dir(tmp_path / "marked", command="planner plan --out marked") as tmp:
        (tmp / "report.md").write_text("x", encoding="utf-8")
    assert is_planner_output(tmp_path / "marked")
    marker = (tmp_path / "marked" / MARKER_NAME).read_text(encoding="utf-8")
    assert 'tool = "planner"' in marker and "planner plan --out marked" in marker
    prepare_output_dir(tmp_path / "marked")
    # a rerun replaces the marked folder whole (what was there is gone, the marker is back)
    (tmp_path / "marked" / "stale.txt").write_text("old", encoding="utf-8")
    with atomic_dir(tmp_path / "marked") as tmp:
        (tmp / "report.md").write_text("y", encoding="utf-8")
    assert sorted(p.name for p in (tmp_path / "marked").iterdir()) == [MARKER_NAME, "report.md"]
    assert list(tmp_path.glob(".marked.*")) == []


def test_users_folder_is_refused_and_untouched(tmp_path):
    d = _users_folder(tmp_path)
    before = _snapshot(d)
    with pytest.raises(InputError, match=r"not empty and is not a planner output.*--force"):
        prepare_output_dir(d)
    # atomic_dir (what write_outputs uses) refuses it too, before creating anything
    with pytest.raises(InputError, match=r"not a planner output"):
        with atomic_dir(d):
            pytest.fail("the body must not run")
    assert _snapshot(d) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]


def test_force_replaces_an_unmarked_folder(tmp_path):
    d = _users_folder(tmp_path)
    prepare_output_dir(d, force=True)
    with atomic_dir(d) as tmp:
        (tmp / "report.md").write_text("z", encoding="utf-8")
    assert sorted(p.name for p in d.iterdir()) == [MARKER_NAME, "report.md"]
    # the approval is used once: a new unmarked folder at the same path is refused again
    shutil.rmtree(d)
    _users_folder(tmp_path)
    with pytest.raises(InputError, match="not a planner output"):
        with atomic_dir(d):
            pass


@pytest.mark.parametrize("force", [False, True])
def test_a_file_is_never_replaced_by_a_folder(tmp_path, force):
    f = tmp_path / "notes.txt"
    f.write_text("keep me", encoding="utf-8")
    with pytest.raises(InputError, match="is a file, not a folder"):
        prepare_output_dir(f, force=force)
    assert f.read_text(encoding="utf-8") == "keep me"


@pytest.mark.parametrize("force", [False, True])
def test_cwd_its_parents_home_repo_and_git_repos_are_refused(tmp_path, monkeypatch, force):
    work = tmp_path / "home" / "user" / "project"
    work.mkdir(parents=True)
    (work / "data.csv").write_text("1\n", encoding="utf-8")
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home" / "user"))
    for path, why in (
        (".", "is the current folder"),
        (str(work), "is the current folder"),
        ("..", "contains the current folder"),
        (str(tmp_path), "contains the current folder"),
        ("/", "file system root"),
        (str(REPO_ROOT), "repository"),
    ):
        with pytest.raises(InputError, match=why) as exc:
            prepare_output_dir(path, force=force)
        assert "--force does not override" in str(exc.value)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="is the home folder"):
        prepare_output_dir(tmp_path / "home" / "user", force=force)
    repo = tmp_path / "other-repo"
    (repo / ".git").mkdir(parents=True)
    with pytest.raises(InputError, match="git repository"):
        prepare_output_dir(repo, force=force)
    assert (work / "data.csv").read_text(encoding="utf-8") == "1\n"


def test_symlink_and_a_file_as_parent_are_refused(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(InputError, match="symbolic link"):
        prepare_output_dir(tmp_path / "link", force=True)
    (tmp_path / "afile").write_text("x", encoding="utf-8")
    with pytest.raises(InputError, match="is a file, not a folder"):
        prepare_output_dir(tmp_path / "afile" / "out")


def test_output_file_rules(tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        prepare_output_file(tmp_path, suffixes=(".html",))
    doc = tmp_path / "thesis.tex"
    doc.write_text("mine", encoding="utf-8")
    with pytest.raises(InputError, match=r"not a \.html file.*--force"):
        prepare_output_file(doc, suffixes=(".html",))
    assert prepare_output_file(doc, force=True, suffixes=(".html",)) == doc
    (tmp_path / "old.html").write_text("<html>", encoding="utf-8")
    prepare_output_file(tmp_path / "old.html", suffixes=(".html",))  # a rerun overwrites
    prepare_output_file(tmp_path / "new.anything", suffixes=(".html",))  # a new name: any
    if Path("/dev/null").exists():
        with pytest.raises(InputError, match="not a regular file"):
            prepare_output_file("/dev/null", force=True)
    assert doc.read_text(encoding="utf-8") == "mine"


# ------------------------------------------------------------------------ planner plan
def test_plan_refuses_a_users_folder_before_any_work(tmp_path):
    d = _users_folder(tmp_path)
    before = _snapshot(d)
    t0 = time.perf_counter()
    r = _cli(["plan", "--out", str(d), "--runs", "0", "--no-animation", "--quiet"], tmp_path)
    elapsed = time.perf_counter() - t0
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "not a planner output" in r.stderr and "--force" in r.stderr
    assert _snapshot(d) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]  # no .tmp / .old left
    # refused upfront: far less than the ~10 s the plan itself takes (indicative, loaded host)
    assert elapsed < 60


def test_plan_refuses_file_and_dot_upfront(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "report.md"
    f.write_text("mine", encoding="utf-8")
    for out, why in ((str(f), "is a file, not a folder"), (".", "is the current folder")):
        for extra in ([], ["--force"]):
            assert main(["plan", "--out", out, *extra, "--runs", "0", "--quiet"]) == 2
            err = capsys.readouterr().err
            assert why in err and len(err.strip().splitlines()) == 1, err
    assert f.read_text(encoding="utf-8") == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_plan_refuses_a_read_only_parent_upfront(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    prefix: tuple[str, ...] = ()
    if os.geteuid() == 0:  # root ignores permission bits: drop that power for the child
        setpriv = shutil.which("setpriv")
        if setpriv is None:
            pytest.skip("running as root without setpriv: cannot make a folder read-only")
        prefix = (setpriv, "--bounding-set=-dac_override,-dac_read_search")
    try:
        r = _cli(["plan", "--out", str(ro / "out"), "--runs", "0", "--quiet"], tmp_path,
                 prefix=prefix)
        assert r.returncode == 2, r.stderr
        assert "cannot create anything in" in r.stderr and str(ro) in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_plan_force_in_process(tmp_path, monkeypatch, capsys):
    """The paper case into a user's folder: refused, then replaced with --force (and marked)."""
    monkeypatch.chdir(tmp_path)
    d = _users_folder(tmp_path)
    args = ["plan", "--runs", "0", "--fes", "300", "--no-animation", "--quiet", "--out", str(d)]
    assert main(args) == 2
    assert "not a planner output" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0
    assert is_planner_output(d) and not (d / "thesis.tex").exists()
    assert (d / "report.json").is_file() and (d / "trajectory.csv").is_file()
    marker = (d / MARKER_NAME).read_text(encoding="utf-8")
    assert "version" in marker and "command" in marker
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]
    prepare_output_dir(d)  # now a planner output: a rerun needs no --force (test_plan_e2e reruns)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigterm_leaves_no_temporary_folders(tmp_path):
    """SIGTERM while the outputs are being written (the ablation runs meanwhile): exit 143,
    no ``.out.*.tmp`` folder, no output folder, no traceback."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "planner", "plan", "--out", str(out), "--quiet", "--runs", "6",
         "--jobs", "1"],
        cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not list(tmp_path.glob(".out.*.tmp")):
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    saw_tmp = bool(list(tmp_path.glob(".out.*.tmp")))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert saw_tmp, f"the run ended before writing its outputs: {err[-500:]}"
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == [], f"left behind: {list(tmp_path.iterdir())}"


# ------------------------------------------------------------------------ animate, urdf, scripts
def test_animate_and_urdf_check_the_output_before_any_work(tmp_path, capsys):
    doc = tmp_path / "thesis.tex"
    doc.write_text("mine", encoding="utf-8")
    dh = REPO_ROOT / "robots" / "irb2600" / "paper.dh.toml"
    assert main(["urdf", str(dh), "-o", str(doc)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["urdf", str(dh), "-o", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    # the trajectory does not exist: the output is checked first, so that is what is reported
    missing = tmp_path / "missing.csv"
    assert main(["animate", "--robot", "irb2600-paper", "--trajectory", str(missing),
                 "-o", str(doc)]) == 2
    assert "not a .html/.htm file" in capsys.readouterr().err
    assert doc.read_text(encoding="utf-8") == "mine"
    assert main(["urdf", str(dh), "-o", str(tmp_path / "a.urdf")]) == 0
    assert main(["urdf", str(dh), "-o", str(tmp_path / "a.urdf")]) == 0  # rerun overwrites
    assert main(["urdf", str(dh), "-o", str(doc), "--force"]) == 0
    assert doc.read_text(encoding="utf-8").startswith("<?xml")


def test_benchmark_script_defaults_to_the_callers_folder_and_refuses_users_folders(tmp_path):
    """Without --out the study goes to ./out/benchmarks of the CALLER (never next to the
    package); a user's folder is refused before the study runs."""
    script = str(REPO_ROOT / "scripts" / "benchmark_functions.py")
    results = str(REPO_ROOT / "tests" / "data" / "study_small.json")
    r = subprocess.run([sys.executable, script, "--from-results", results], cwd=tmp_path,
                       env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out" / "benchmarks"
    assert (out / "report.md").is_file() and is_planner_output(out)
    d = _users_folder(tmp_path)
    before = _snapshot(d)
    r = subprocess.run([sys.executable, script, "--runs", "2", "--functions", "F1",
                        "--out", str(d)], cwd=tmp_path, env=ENV, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and "not a planner output" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert _snapshot(d) == before
