"""The constraint hook of the pipeline (planner.case.hooks): discovery, the task-file entry, a
hook planned with by both families and reported, and the animation's legend.

The hook used here is a real one defined in the test: a tighter velocity limit of joint 1 (a
VelocityLimit, the real constraint). The plans are checked against an independent dense
sampling of the returned trajectories, not against the code path that made them.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import pytest
import tomllib

from planner import Robot
from planner._io import robots_dir
from planner.case import hooks as hooks_mod
from planner.case.hooks import PlanConstraint, case_hooks, hook_classes
from planner.case.plan import case_constraints, case_from_spec, plan_case
from planner.case.waypoints import parse_waypoints
from planner.constraints import VelocityLimit
from planner.errors import FileFormatError
from planner.report.json import report_dict
from planner.report.markdown import report_md
from planner.viz.animation import static_page

#: robots/tasks/ur5_4.toml (4 joint waypoints, v/a/j limits)
UR5_DOC = tomllib.loads((robots_dir() / "tasks" / "ur5_4.toml").read_text(encoding="utf-8"))
CAP = 0.6  # rad/s on joint 1 (its plan without the hook peaks near 1 rad/s)


class JointOneCap(PlanConstraint):
    """A real hook: ``[limits] joint1_cap_rad_s`` caps joint 1's speed."""

    key: ClassVar[str] = "joint1_cap"
    title: ClassVar[str] = "Joint 1 cap"
    order: ClassVar[int] = 50
    limit_keys: ClassVar[frozenset[str]] = frozenset({"joint1_cap_rad_s"})
    in_pareto: ClassVar[bool] = True
    slow_down_repairs: ClassVar[bool] = True

    @classmethod
    def parse_limits(cls, source: str, table: dict[str, Any]) -> float:
        v = table["joint1_cap_rad_s"]
        if not isinstance(v, (int, float)) or v <= 0:
            raise FileFormatError(f"{source}: [limits] joint1_cap_rad_s: expected > 0, got {v!r}")
        return float(v)

    def constraints(self) -> list:
        if not hasattr(self, "_c"):
            lim = np.full(self.case.n, np.inf)
            lim[0] = self.spec
            self._c = VelocityLimit(lim)
        return [self._c]

    def after_jerk_limited(self, res, ctx) -> None:
        from dataclasses import replace

        from planner.trajectory.scaled import TimeScaledTrajectory

        if res.jerk_limited is not None:
            pk = float(res.jerk_limited.trajectory.peaks().qd[0])
            if pk > self.spec:
                tr = TimeScaledTrajectory(res.jerk_limited.trajectory, pk / self.spec * (1 + 1e-9))
                res.jerk_limited = replace(res.jerk_limited, trajectory=tr,
                                           total_s=float(tr.duration))  # fmt: skip

    def finish(self, res, ctx) -> dict:
        return {"peak": float(np.abs(res.samples.qd[:, 0]).max())}

    def report_md(self, res, report) -> list[str]:
        return ["", "## Joint 1 cap", "", f"peak {report['peak']:.4f} rad/s"]

    def report_json(self, res, report) -> dict:
        return dict(report)

    def legend(self, res, report) -> list[str]:
        return [f"joint 1 <= {self.spec} rad/s"]


@pytest.fixture()
def with_cap(monkeypatch):
    classes = hook_classes()
    monkeypatch.setattr(hooks_mod, "_CLASSES", (*classes, JointOneCap))
    yield


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


def test_builtin_hooks_are_found_in_order():
    keys = [c.key for c in hook_classes()]
    assert {"clearance", "torque"} <= set(keys)
    orders = [c.order for c in hook_classes()]
    assert orders == sorted(orders)
    assert keys.index("clearance") < keys.index("torque")


def test_a_hook_owns_its_task_file_keys(with_cap, ur5):
    doc = {**UR5_DOC, "limits": {**UR5_DOC["limits"], "joint1_cap_rad_s": CAP}}
    spec = parse_waypoints(doc)
    assert spec.constraint_specs == {"joint1_cap": CAP}
    case = case_from_spec(ur5, spec)
    assert [h.key for h in case_hooks(case)] == ["joint1_cap"]
    assert [c.kind for c in case_constraints(case)] == ["velocity"]
    bad = {**UR5_DOC, "limits": {**UR5_DOC["limits"], "joint1_cap_rad_s": -1}}
    with pytest.raises(FileFormatError, match="joint1_cap_rad_s: expected > 0, got -1"):
        parse_waypoints(bad)


def test_unknown_limit_key_is_still_refused():
    doc = {**UR5_DOC, "limits": {**UR5_DOC["limits"], "joint1_cap_rad_s": CAP}}
    with pytest.raises(FileFormatError, match="unknown key"):
        parse_waypoints(doc)  # no such hook registered here


@pytest.mark.parametrize("method", ["353", "jerk-limited"])
def test_both_families_plan_with_the_hook_and_report_it(with_cap, ur5, method):
    doc = {**UR5_DOC, "limits": {**UR5_DOC["limits"], "joint1_cap_rad_s": CAP}}
    case = case_from_spec(ur5, parse_waypoints(doc))
    res = plan_case(case, method=method, runs=0, n_jobs=1, toppra=False, max_fes=600,
                    dynamics=False)  # fmt: skip
    assert res.family == method
    # independent: a dense sampling of the returned plan
    _, _, qd, _, _ = res.trajectory.sample(0.0005)
    assert np.abs(qd[:, 0]).max() <= CAP * (1 + 1e-6)
    assert "joint1_cap" in res.constraint_reports
    rd = report_dict(res)
    assert rd["constraints"]["joint1_cap"]["peak"] == pytest.approx(np.abs(qd[:, 0]).max(),
                                                                    rel=1e-3)  # fmt: skip
    assert "## Joint 1 cap" in report_md(res, rd, "test")


def test_legend_is_escaped_html():
    html = static_page([], title="t", legend=["TCP <= 0.5 m/s", "a & b"])
    assert '<div id="planner-legend"' in html
    assert "<div>TCP &lt;= 0.5 m/s</div><div>a &amp; b</div>" in html
    assert "planner-legend" not in static_page([], title="t")
