"""End to end: `planner plan` on the paper's IRB 2600 case and on a UR5 waypoint file.

Runs the real command (few ablation runs) into tmp_path and checks every output of issue 5,
the consistency between report.json and trajectory.csv, the limits at every sample, the
waypoints at the knots, the paper's totals, and the bad-input contract (exit 2, one line, no
output folder).
"""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner._io import REPO_ROOT, atomic_dir

TABLE10_SUMS = np.array([4.1330, 1.5112, 0.3000, 0.6496, 0.3000, 9.8808])
V80 = math.radians(80.0)


def _plan(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "planner", "plan", "--quiet", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("irb")
    out = tmp / "irb2600"
    res = _plan("--out", str(out), "--runs", "3", cwd=tmp)
    assert res.returncode == 0, res.stderr
    rows = list(csv.reader((out / "trajectory.csv").open(encoding="utf-8")))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    return out, report, header, data


def test_every_output_exists(paper_run):
    out, _, _, _ = paper_run
    for name in ("report.md", "report.json", "trajectory.csv", "animation.html"):
        assert (out / name).is_file(), name
    for name in ("joints.png", "ee_path.png", "ablation.png", "toppra.png"):
        png = (out / "figures" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000, name
    html = (out / "animation.html").read_text(encoding="utf-8")
    assert "<html" in html.lower()
    assert not list(out.parent.glob(".irb2600.*")), "temporary folders left behind"


def test_report_json_has_the_contract_keys(paper_run):
    _, rep, _, _ = paper_run
    assert rep["robot"] == "irb2600-paper"
    assert rep["limits_preset"] == "paper"
    assert rep["seed"] == 0
    assert rep["plan"] == "synchronized_coupled"
    assert np.shape(rep["waypoints_rad"]) == (4, 6)
    for k in ("max_position_error_m", "max_orientation_error_rad", "max_deviation_from_table8_rad"):
        assert rep["ik"][k] is not None
    assert rep["ik"]["max_position_error_m"] < 1e-6
    assert rep["ik"]["max_deviation_from_table8_rad"] < 1e-4
    pj = rep["per_joint"]
    assert np.shape(pj["durations_s"]) == (6, 3)
    assert len(pj["totals_s"]) == 6 and len(pj["reference_optimum_s"]) == 6
    for key in ("synchronized_max", "synchronized_coupled", "manual"):
        assert len(rep[key]["durations_s"]) == 3
        assert set(rep[key]) >= {"durations_s", "total_s", "feasible"}
    tp = rep["toppra"]
    assert len(tp["acceleration_limits_rad_s2"]) == 6
    assert tp["same_path_total_s"] > 0 and tp["spline_path_total_s"] > 0
    ab = rep["ablation"]
    assert (ab["runs"], ab["max_fes"], ab["pop_size"], ab["joint"]) == (3, 15000, 30, 1)
    for name in ("FHO", "Tent-FHO", "TFHO"):
        assert set(ab[name]) >= {"best", "mean", "std"}
    assert set(rep["timings_s"]) >= {"ik", "per_joint", "synchronize", "ablation", "toppra"}


def test_paper_numbers(paper_run):
    _, rep, _, _ = paper_run
    totals = np.array(rep["per_joint"]["totals_s"])
    assert np.all(totals <= TABLE10_SUMS + 0.001)
    # no per-joint result is worse than the deterministic reference optimum
    assert np.all(totals <= np.array(rep["per_joint"]["reference_optimum_s"]) + 1e-6)
    # joint 1: the optimum found by an independent search (scipy, dense check) is 4.12952 s
    assert totals[0] == pytest.approx(4.12952, abs=2e-5)
    for key in ("synchronized_max", "synchronized_coupled"):
        assert rep[key]["feasible"]
        assert rep[key]["total_s"] <= 9.881
    assert rep["synchronized_coupled"]["total_s"] <= rep["synchronized_max"]["total_s"] + 1e-9
    assert rep["manual"]["total_s"] == 12.0 and rep["manual"]["feasible"]
    assert round(rep["reduction_vs_manual_percent"], 2) == 17.66
    tfho = rep["ablation"]["TFHO"]
    assert tfho["mean"] <= 4.1331 and tfho["std"] <= 0.0023
    # TOPP-RA on the same path is the lower bound for that path under the same limits
    assert rep["toppra"]["same_path_total_s"] <= rep["synchronized_coupled"]["total_s"]


#: What may differ from the round-1 report, and by how much (everything else to 1e-12 relative):
#: the plan now takes the polished / reference timing (the optimum's valley is flat along the
#: durations, so they move by microseconds while the total moves by 1e-9 s); the reference
#: solver is new; TOPP-RA's acceleration limits are the plan's own peaks, so it follows them.
_ROUND1_TOLERANCES = (
    ("plan_total_s", 0.0, 1e-8),
    ("reduction_vs_manual_percent", 0.0, 1e-6),
    ("synchronized_coupled/total_s", 0.0, 1e-8),
    ("synchronized_coupled/reference_total_s", 0.0, 1e-8),
    ("synchronized_coupled/gap_to_reference_s", 0.0, 1e-8),
    ("synchronized_coupled/", 0.0, 5e-6),
    ("per_joint/reference_", 0.0, 5e-6),
    ("per_joint/gap_to_reference_s", 0.0, 1e-8),
    ("ablation/reference_optimum_s", 0.0, 1e-8),
    ("toppra/", 1e-4, 0.0),
    ("checks/max_knot_error_rad", 0.0, 1e-12),
    ("checks/", 1e-6, 0.0),
)


#: Seeded metaheuristic runs (and what is computed from them): reproducible to the bit on a
#: machine of the same kind only (tests/machine_kind.py). On a machine kind with no round-1 copy,
#: they are compared to this relative tolerance (2.2e-6 measured between two kinds).
_SEEDED_PATHS = (
    "ablation/FHO/",
    "ablation/Tent-FHO/",
    "ablation/TFHO/",
    "ablation/PSO/",
    "per_joint/durations_s/",
    "per_joint/totals_s/",
    "synchronized_max/",
)
_SEEDED_RTOL = 1e-4


def _round1_tolerance(path: str, other_kind: bool = False) -> tuple[float, float]:
    if other_kind and path.startswith(_SEEDED_PATHS):
        return _SEEDED_RTOL, 0.0
    for prefix, rtol, atol in _ROUND1_TOLERANCES:
        if path.startswith(prefix):
            return rtol, atol
    return 1e-12, 0.0


def _round1_problems(ref: dict, rep: dict, other_kind: bool = False) -> list[str]:
    """Differences of ``rep`` from the round-1 report ``ref`` beyond the tolerances."""
    problems: list[str] = []

    def walk(a, b, path):
        if isinstance(a, dict):
            for k, v in a.items():
                if not isinstance(b, dict) or k not in b:
                    problems.append(f"{path}{k}: missing")
                else:
                    walk(v, b[k], f"{path}{k}/")
        elif isinstance(a, list):
            if not isinstance(b, list) or len(a) != len(b):
                problems.append(f"{path}: {b!r} is not a list of {len(a)}")
                return
            for i, (u, v) in enumerate(zip(a, b, strict=True)):
                walk(u, v, f"{path}{i}/")
        elif isinstance(a, float) and isinstance(b, (int, float)):
            rtol, atol = _round1_tolerance(path, other_kind)
            if not math.isclose(a, b, rel_tol=rtol, abs_tol=atol):
                problems.append(f"{path}: {b!r} != round 1 {a!r} (rtol {rtol}, atol {atol})")
        elif a != b and path.rstrip("/") != "notes":
            problems.append(f"{path}: {b!r} != round 1 {a!r}")

    walk({k: v for k, v in ref.items() if not k.startswith("_")}, rep, "")
    return problems


def test_report_matches_round_1(paper_run):
    """N = 4 stays the paper's 3-5-3: report.json agrees key by key with a report of the round-1
    planner (commit c451d18, before the N-waypoint layout; tests/data/irb2600_report_round1*.json).

    Each copy was written by that commit's ``planner plan --runs 3`` on one kind of machine
    (``_machine``, see tests/machine_kind.py). On a machine of a copy's kind, everything must
    agree to the tolerances above (1e-12 relative unless listed); elsewhere, the report must agree
    so with one of the copies, or, if it agrees with none, the seeded metaheuristics' results to
    1e-4 relative (their paths follow the machine's last bits). A copy for a new kind: check out
    c451d18 in a worktree, run ``PYTHONPATH=. python -m planner plan --runs 3 --out X`` there and
    keep the keys of the first copy.
    """
    from machine_kind import machine_kind

    _, rep, _, _ = paper_run
    copies = {
        path.name: json.loads(path.read_text())
        for path in sorted((REPO_ROOT / "tests" / "data").glob("irb2600_report_round1*.json"))
    }
    assert len(copies) >= 2
    kind = machine_kind()
    same = [name for name, ref in copies.items() if ref.get("_machine") == kind]
    if same:
        problems = _round1_problems(copies[same[0]], rep)
        assert not problems, f"{same[0]} ({kind}):\n" + "\n".join(problems[:20])
        return
    strict = {name: _round1_problems(ref, rep) for name, ref in copies.items()}
    if any(not p for p in strict.values()):
        return
    loose = {name: _round1_problems(ref, rep, other_kind=True) for name, ref in copies.items()}
    assert any(not p for p in loose.values()), "\n".join(
        f"{name} (made on {copies[name].get('_machine')}; this machine: {kind}):\n"
        + "\n".join(p[:10])
        for name, p in loose.items()
    )


def test_trajectory_csv_matches_report(paper_run):
    _, rep, header, data = paper_run
    n = 6
    expect = ["t"] + [f"{p}{j}" for p in ("q", "qd", "qdd", "qddd") for j in range(1, n + 1)]
    assert header == expect
    t = data[:, 0]
    q, qd, qdd = data[:, 1:7], data[:, 7:13], data[:, 13:19]
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 0.01 + 1e-12
    d = np.array(rep["synchronized_coupled"]["durations_s"])
    knots = np.concatenate([[0.0], np.cumsum(d)])
    assert t[-1] == pytest.approx(rep["synchronized_coupled"]["total_s"], abs=1e-9)
    W = np.array(rep["waypoints_rad"])
    for k, tk in enumerate(knots):
        i = int(np.argmin(np.abs(t - tk)))
        assert abs(t[i] - tk) < 1e-9, f"knot {k} missing"
        np.testing.assert_allclose(q[i], W[k], atol=1e-9)
    # rest at both ends
    assert np.max(np.abs(qd[[0, -1]])) < 1e-9 and np.max(np.abs(qdd[[0, -1]])) < 1e-9
    # limits at every sample (the plan's only limit: 80 deg/s)
    assert np.max(np.abs(qd)) <= V80 * (1 + 1e-9)
    assert rep["checks"]["samples"] == len(t)
    # peaks in report.json agree with the samples
    pv = np.array(rep["synchronized_coupled"]["peak_velocity_rad_s"])
    assert np.all(np.max(np.abs(qd), axis=0) <= pv + 1e-9)
    np.testing.assert_allclose(np.max(np.abs(qd), axis=0), pv, rtol=1e-3, atol=1e-6)


def test_report_md_names_the_paper_tables(paper_run):
    out, _, _, _ = paper_run
    md = (out / "report.md").read_text(encoding="utf-8")
    for s in ("Table 8", "Table 9", "Table 10", "9.88", "17.66", "TOPP-RA", "paper"):
        assert s in md, s


def _bad(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    out = tmp_path / "out"
    res = _plan("--out", str(out), "--runs", "0", "--fes", "600", *args, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not out.exists()
    assert not list(tmp_path.glob(".out.*"))
    return res


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "wp.toml"
    p.write_text(text, encoding="utf-8")
    return p


JOINTS = "joints_deg = [[0,-90,90,0,90,0],[20,-80,80,0,90,0],[40,-70,70,0,90,0],[60,-60,60,0,90,0]]"


def test_unknown_robot_exits_2(tmp_path):
    res = _bad(tmp_path, "--robot", "no-such-robot", "--waypoints", "x.toml")
    assert "no-such-robot" in res.stderr


def test_malformed_waypoint_file_exits_2(tmp_path):
    wp = _write(tmp_path, f"[waypoints]\n{JOINTS}\n[limits]\nvelocity_deg_s = 'fast'\n")
    res = _bad(tmp_path, "--robot", "ur5", "--waypoints", str(wp))
    assert "velocity_deg_s" in res.stderr


def test_unreachable_cartesian_waypoint_exits_2(tmp_path):
    wp = _write(
        tmp_path,
        "[waypoints]\npositions_m = [[0.4,0.1,0.4],[0.4,0.2,0.4],[5.0,5.0,5.0],[0.3,0.3,0.4]]\n"
        "[limits]\nvelocity_deg_s = 90.0\n",
    )
    res = _bad(tmp_path, "--robot", "ur5", "--waypoints", str(wp))
    assert "waypoint 3" in res.stderr and "unreachable" in res.stderr


SLOW = "[limits]\nvelocity_deg_s = 1.0\n[search]\nupper_s = 4.0\n"


def test_limits_with_no_feasible_timing_exit_2(tmp_path):
    wp = _write(tmp_path, f"[waypoints]\n{JOINTS}\n{SLOW}")
    res = _bad(tmp_path, "--robot", "ur5", "--waypoints", str(wp))
    # the message names the box, the binding joint limit and the smallest violation
    assert "no timing" in res.stderr and "binding: joint 1 velocity" in res.stderr


def test_slow_limits_plan_in_the_default_box(tmp_path):
    """Without upper_s the box grows with the distance: 1 deg/s plans (about a minute per
    segment) instead of failing, and the plan is on the limit."""
    wp = _write(tmp_path, f"[waypoints]\n{JOINTS}\n[limits]\nvelocity_deg_s = 1.0\n")
    out = tmp_path / "slow"
    res = _plan("--robot", "ur5", "--waypoints", str(wp), "--runs", "0", "--fes", "1500",
                "--no-animation", "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["synchronized_coupled"]["feasible"] and rep["plan_total_s"] > 60.0
    assert rep["checks"]["max_limit_ratio"]["velocity"] == pytest.approx(1.0, abs=1e-3)


def test_any_robot_from_a_file_and_rerun_replaces_the_folder(tmp_path):
    out = tmp_path / "ur5"
    with atomic_dir(out) as earlier:  # an earlier planner output (marked): replaced whole
        (earlier / "stale.txt").write_text("old", encoding="utf-8")
    wp = REPO_ROOT / "robots" / "examples" / "ur5_waypoints.toml"
    res = _plan(
        "--robot",
        "ur5",
        "--waypoints",
        str(wp),
        "--out",
        str(out),
        "--runs",
        "0",
        "--fes",
        "3000",
        "--no-animation",
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    assert not (out / "stale.txt").exists()
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["robot"] == "ur5" and rep["synchronized_coupled"]["feasible"]
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    lim = rep["limits"]
    assert np.max(np.abs(data[:, 7:13]) / np.array(lim["velocity_rad_s"])) <= 1 + 1e-9
    assert np.max(np.abs(data[:, 13:19]) / np.array(lim["acceleration_rad_s2"])) <= 1 + 1e-9
    np.testing.assert_allclose(data[-1, 1:7], np.array(rep["waypoints_rad"])[3], atol=1e-9)
    # a failing run leaves the previous folder as it was
    bad = _write(tmp_path, f"[waypoints]\n{JOINTS}\n{SLOW}")
    res2 = _plan("--robot", "ur5", "--waypoints", str(bad), "--out", str(out), cwd=tmp_path)
    assert res2.returncode == 2
    assert (out / "report.json").is_file()


# ---- library level (fast) -------------------------------------------------------------------


def test_scaled_objective_lands_on_the_limit_and_matches_the_penalty_form():
    from planner.constraints.limits import JointLimits, check_feasibility
    from planner.timing import DurationProblem, JointTimingProblem

    W = np.array(
        [
            [-0.1974, 2.6103, -1.4271, -0.0014, -0.1634, 1.2424],
            [0.2113, 2.7113, -1.4272, -0.0608, -0.1603, 1.8252],
            [1.7682, 3.6742, -1.4272, -0.0764, -0.1623, 0.5747],
            [2.6180, 3.8563, -1.4272, -0.0005, -0.1668, 1.5479],
        ]
    )
    lim = JointLimits.uniform(1, velocity=V80, acceleration=0.3)
    obj = DurationProblem(W[:, :1], lim, (0.1, 4.0), objective="scaled")
    pen = JointTimingProblem(W[:, 0], lim, (0.1, 4.0))
    X = np.random.default_rng(1).uniform(0.1, 4.0, (200, 3))
    T = obj.decode_batch(X)
    f = obj(X)
    inside = T.max(axis=1) <= 4.0
    rep = check_feasibility(W[:, :1], T[inside], lim)
    assert rep.feasible.all()
    # scaled timings sit on a limit: the peak of velocity or acceleration equals it
    ratio = np.maximum(rep.peaks.qd[:, 0] / V80, np.sqrt(rep.peaks.qdd[:, 0] / 0.3))
    at_box = np.isclose(T[inside].min(axis=1), 0.1)
    assert np.allclose(ratio[~at_box], 1.0, rtol=1e-9)
    # the value is the total of the scaled timing, equal to the penalty form's value there
    np.testing.assert_allclose(f[inside], T[inside].sum(axis=1))
    np.testing.assert_allclose(pen(T[inside]), T[inside].sum(axis=1))
    assert np.all(f[~inside] > 1000.0)


def test_datasheet_case_maps_the_waypoints_into_the_abb_ranges():
    from planner.case import load_paper_case
    from planner.kinematics.irb2600 import ABB_LOWER, ABB_UPPER, paper_to_abb

    case = load_paper_case("datasheet")
    assert case.robot_name == "irb2600" and case.limits_preset == "datasheet"
    np.testing.assert_allclose(case.waypoints, paper_to_abb(case.waypoints_paper_convention))
    assert np.all((case.waypoints >= ABB_LOWER) & (case.waypoints <= ABB_UPPER))
    # the same tool positions in both conventions (the tool frames differ by Rz(90 deg) only)
    assert case.ik.max_mapped_tool_position_difference_m < 1e-9
    np.testing.assert_allclose(case.limits.velocity, np.radians([175, 175, 175, 360, 360, 500]))
    assert case.limits.acceleration is not None
    assert any("ASSUMPTIONS" in n for n in case.notes)


def test_ablation_tfho_reaches_the_papers_table9_row():
    """Table 9 with the full budget: TFHO (the Table 1 reading) over 30 runs of 15,000
    evaluations, population 30, the paper's penalty objective: mean <= 4.1331 s and std <=
    0.0023 s (the paper: 4.133064 s, 0.0023 s)."""
    from planner.case import load_paper_case
    from planner.case.ablation import ABLATION_ALGORITHMS, AblationRunner

    case = load_paper_case("paper")
    runner = AblationRunner(case, "penalty", 30, 30, 15000, 0, 2)
    runner.jobs = [job for job in runner.jobs if job[0] == "TFHO"]
    assert ABLATION_ALGORITHMS["TFHO"][1]["keep_parents"] is True
    tfho = runner.start().collect().rows["TFHO"]
    assert tfho.infeasible_runs == 0
    assert tfho.mean <= 4.1331
    assert tfho.std <= 0.0023
    assert tfho.best >= 4.12952 - 1e-6  # never below the reference optimum


def _ablation_with_bad_workers(monkeypatch, in_a_worker, stall_timeout_s=None):
    """Run a small ablation in 2 forked workers where every run first calls ``in_a_worker()``
    (in the workers only); return (runner, its result, the seconds it took, the result of
    the same ablation in one process)."""
    import time as _time

    from planner.case import ablation as ab
    from planner.case import load_paper_case

    case = load_paper_case("paper")
    expect = ab.AblationRunner(case, "penalty", 2, 20, 600, 3, 1).collect()
    parent = os.getpid()
    real = ab.run_once

    def run_once(*args):
        if os.getpid() != parent:
            in_a_worker()
        return real(*args)

    monkeypatch.setattr(ab, "run_once", run_once)
    if stall_timeout_s is not None:
        monkeypatch.setattr(ab, "STALL_TIMEOUT_S", stall_timeout_s)
    runner = ab.AblationRunner(case, "penalty", 2, 20, 600, 3, 2)
    t0 = _time.perf_counter()
    got = runner.start().collect()
    return runner, got, _time.perf_counter() - t0, expect


def test_stalled_ablation_workers_are_replaced_by_runs_in_this_process(monkeypatch):
    """A forked worker that never answers (a real stall: the worker sleeps) does not hang the
    plan: after STALL_TIMEOUT_S the workers are stopped and the runs not yet back are done in
    this process, giving the numbers of a one-process ablation."""
    import time as _time

    runner, got, took, expect = _ablation_with_bad_workers(
        monkeypatch, lambda: _time.sleep(60), stall_timeout_s=1.0
    )
    assert took < 30
    assert runner.stalled_runs == len(runner.jobs)
    for name, row in expect.rows.items():
        assert got.rows[name].values == row.values, name


def test_a_crashed_ablation_worker_is_noticed_at_once(monkeypatch):
    """A worker that dies in the middle of a run (os._exit: its result never comes) is seen
    within seconds, not after STALL_TIMEOUT_S, and its runs are done in this process."""
    from planner.case import ablation as ab

    runner, got, took, expect = _ablation_with_bad_workers(monkeypatch, lambda: os._exit(3))
    assert took < ab.STALL_TIMEOUT_S / 4
    assert runner.stalled_runs >= 1
    for name, row in expect.rows.items():
        assert got.rows[name].values == row.values, name
