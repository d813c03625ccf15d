"""A wheel that works anywhere (issue 15).

- ``pyproject.toml`` lists every package of the source tree, and ``robots/`` ships inside the
  package as ``planner/robots`` (found through importlib.resources after an install).
- The wheel, built with ``pip wheel --no-deps`` and installed ``--no-deps`` (non-editable) into a
  fresh venv, runs the paper case, ``--robot irb2600``, ``Robot.load("irb2600-paper")``,
  ``planner export`` and ``scripts/benchmark_functions.py`` from a folder outside the checkout:
  outputs land in that folder, nothing is written into site-packages.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from planner._io import MARKER_NAME, REPO_ROOT, data_path, robots_dir

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

#: what a build needs from the checkout
_SOURCES = ("pyproject.toml", "README.md", "planner", "robots")


def _robot_files() -> list[str]:
    """Every data file under robots/, relative to it (caches and hidden files aside)."""
    root = REPO_ROOT / "robots"
    return sorted(
        str(p.relative_to(root))
        for p in root.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and not p.name.startswith(".")
    )


def test_pyproject_lists_every_package_and_maps_robots():
    cfg = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    st = cfg["tool"]["setuptools"]
    assert st["package-dir"] == {"planner.robots": "robots"}
    want = {
        ".".join(p.parent.relative_to(REPO_ROOT).parts)
        for p in (REPO_ROOT / "planner").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    want.add("planner.robots")
    want |= {
        "planner.robots." + ".".join(d.relative_to(REPO_ROOT / "robots").parts)
        for d in (REPO_ROOT / "robots").rglob("*")
        if d.is_dir() and "__pycache__" not in d.parts
    }
    listed = set(st["packages"])
    assert listed == want, (
        f"pyproject.toml [tool.setuptools] packages: add {sorted(want - listed)}, "
        f"remove {sorted(listed - want)}"
    )
    data = cfg["tool"]["setuptools"]["package-data"]
    for pkg in want:
        if pkg.startswith("planner.robots"):
            assert data.get(pkg) == ["*"], f"package-data of {pkg} must be ['*']"


def test_documented_robots_paths_resolve_from_any_folder(tmp_path, monkeypatch):
    """``robots/...`` on the command line: the local file if there is one, else the data."""
    monkeypatch.chdir(tmp_path)
    rel = "robots/examples/ur5_waypoints.toml"
    assert data_path(rel) == robots_dir() / "examples" / "ur5_waypoints.toml"
    (tmp_path / "robots" / "examples").mkdir(parents=True)
    (tmp_path / rel).write_text("# mine\n", encoding="utf-8")
    assert data_path(rel) == Path(rel)  # a file of the current folder wins
    assert data_path("robots/none.toml") == Path("robots/none.toml")  # reported as given
    assert data_path(str(tmp_path / "x.toml")) == tmp_path / "x.toml"


def _share_dependencies(py: Path) -> None:
    """Give the venv of ``py`` the running interpreter's installed packages, below its own.

    ``venv --system-site-packages`` would give the *base* interpreter's site, which is not where
    the dependencies are when the tests run from a venv (issue 19): the wheel's pinocchio, toppra,
    ruckig, ... come from the interpreter that runs the tests instead, through one ``.pth`` file
    (``site.addsitedir``, so their own ``.pth`` files, such as cmeel's for pinocchio, apply). The
    venv's own site-packages stays first on ``sys.path``, so the installed wheel is the
    ``planner`` that is imported; the running interpreter's editable ``planner`` (a meta-path
    finder appended after the path finder) is shadowed by it.
    """
    import site
    import sysconfig

    dirs = list(dict.fromkeys([*site.getsitepackages(), sysconfig.get_paths()["purelib"],
                               sysconfig.get_paths()["platlib"]]))
    r = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                       capture_output=True, text=True, check=True, timeout=60)
    own = Path(r.stdout.strip())
    lines = "".join(f"import site; site.addsitedir({d!r})\n" for d in dirs if Path(d).is_dir())
    (own / "zz_parent_site.pth").write_text(lines, encoding="utf-8")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, Path]:
    """The wheel built from a copy of the checkout and installed into a fresh venv."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    for name in _SOURCES:
        p = REPO_ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(p, src / name)
    dist = base / "dist"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(src)],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (wheel,) = dist.glob("planner-*.whl")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    _share_dependencies(py)
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--ignore-installed",
         str(wheel)],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    work = base / "elsewhere"  # a folder outside any checkout
    work.mkdir()
    return {"wheel": wheel, "venv": venv, "python": py, "planner": venv / "bin" / "planner",
            "work": work}


def _run(cmd: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PLANNER_ROBOTS_DIR")}
    env["MPLBACKEND"] = "Agg"
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def test_wheel_ships_the_robot_data(installed):
    with zipfile.ZipFile(installed["wheel"]) as zf:
        names = set(zf.namelist())
    missing = [f for f in _robot_files() if f"planner/robots/{f}" not in names]
    assert not missing, f"robots/ files missing from the wheel: {missing}"
    assert not any(n.startswith("robots/") for n in names)  # no top-level 'robots' package


@pytest.mark.slow
def test_installed_wheel_runs_everything_outside_the_checkout(installed):
    py, planner, work = str(installed["python"]), str(installed["planner"]), installed["work"]
    # the installed copy is the one imported, and its data is found through importlib.resources
    r = _run([py, "-c", "import planner, planner._io as io; from planner import Robot; "
              "r = Robot.load('irb2600-paper'); print(planner.__file__); print(io.robots_dir()); "
              "print(r.urdf_path); print(r.nq); a = Robot.load('irb2600'); "
              "print(a.acceleration_limits is not None)"], work)
    assert r.returncode == 0, r.stderr
    pkg_file, robots, urdf, nq, abb_has_dh_limits = r.stdout.split()
    assert abb_has_dh_limits == "True"  # abb.dh.toml was found beside the URDF
    site = Path(pkg_file).parent.parent
    assert Path(pkg_file).is_relative_to(installed["venv"]), pkg_file
    assert Path(robots) == site / "planner" / "robots"
    assert Path(urdf).is_relative_to(site) and nq == "6"
    before = sorted(str(p) for p in site.joinpath("planner").rglob("*") if "__pycache__" not in
                    p.parts)

    # the paper case with its defaults: ./out/irb2600 of the caller
    r = _run([planner, "plan", "--runs", "0", "--fes", "1500", "--quiet", "--no-animation"], work)
    assert r.returncode == 0, r.stderr
    out = work / "out" / "irb2600"
    assert (out / "report.json").is_file() and (out / "trajectory.csv").is_file()
    assert (out / MARKER_NAME).is_file()
    # --robot irb2600 (the datasheet case) used to stop at "paper_case.toml: file not found":
    # its case loads from the installed data (planning it is the same code as above)
    r = _run([py, "-c", "from planner.case import load_paper_case; "
              "c = load_paper_case('datasheet'); print(c.robot.name, c.n)"], work)
    assert r.returncode == 0 and r.stdout.split() == ["irb2600", "6"], r.stderr
    r = _run([planner, "export", "--trajectory", str(out / "trajectory.csv"), "--robot",
              "irb2600-paper", "-o", "t.yaml"], work)
    assert r.returncode == 0, r.stderr
    assert (work / "t.yaml").read_text(encoding="utf-8").startswith("header:")
    # documented commands with robots/... paths work here too (the data of the package)
    r = _run([planner, "urdf", "robots/irb2600/paper.dh.toml", "-o", "paper.urdf"], work)
    assert r.returncode == 0, r.stderr
    assert (work / "paper.urdf").read_text(encoding="utf-8").startswith("<?xml")
    # a script of the checkout run with the installed package: ./out/benchmarks of the caller
    r = _run([py, str(REPO_ROOT / "scripts" / "benchmark_functions.py"), "--from-results",
              str(REPO_ROOT / "tests" / "data" / "study_small.json")], work)
    assert r.returncode == 0, r.stderr
    assert (work / "out" / "benchmarks" / "report.md").is_file()
    # nothing was written into the installed package
    after = sorted(str(p) for p in site.joinpath("planner").rglob("*") if "__pycache__" not in
                   p.parts)
    assert after == before
    assert not (site / "out").exists() and not (site / "robots").exists()
