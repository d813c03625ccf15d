"""Test session set-up and shared fixtures.

Subprocesses import the checkout under test: tests run ``python -m planner ...`` and
``python scripts/...`` in temporary folders; without the PYTHONPATH set-up below those child
processes would import whatever ``planner`` is installed (e.g. an editable install of another
checkout), not the code being tested.

``dask_scheduler``: a ``distributed.LocalCluster`` with a scheduler and two worker processes
(one thread each) on 127.0.0.1, started once per session when a test asks for it; its address.
``arm2_tasks``: a folder with ``tests/data/arm2.urdf`` (a planar 2-joint arm) and task files for
it (3 waypoints with acceleration and jerk limits; 2 and 4 waypoints with velocity limits only;
one whose waypoint is outside the joint range).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

_ROOT = str(Path(__file__).resolve().parent.parent)
_paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
if _ROOT not in _paths:
    os.environ["PYTHONPATH"] = os.pathsep.join([_ROOT, *_paths])

DATA = Path(__file__).parent / "data"

ARM2_TASKS = {
    "a3": """name = "arm2-a3"
robot = "arm2.urdf"
[waypoints]
joints_rad = [[0.0, 0.0], [0.6, -0.4], [1.2, 0.3]]
[limits]
velocity_rad_s = [2.0, 2.5]
acceleration_rad_s2 = [6.0, 8.0]
jerk_rad_s3 = [60.0, 80.0]
""",
    "b2": """name = "arm2-b2"
robot = "arm2.urdf"
[waypoints]
joints_rad = [[0.0, 0.0], [-0.5, 0.7]]
[limits]
velocity_rad_s = [2.0, 2.5]
""",
    "c4": """name = "arm2-c4"
robot = "arm2.urdf"
[waypoints]
joints_rad = [[0.0, 0.0], [0.5, 0.4], [1.0, -0.2], [0.4, -0.6]]
[limits]
velocity_rad_s = [2.0, 2.5]
""",
    "bad": """name = "arm2-bad"
robot = "arm2.urdf"
[waypoints]
joints_rad = [[0.0, 0.0], [0.5, 2.9]]
[limits]
velocity_rad_s = [2.0, 2.5]
""",
}


@pytest.fixture(scope="session")
def arm2_tasks(tmp_path_factory) -> Path:
    """Folder with arm2.urdf and the task files ``a3.toml``, ``b2.toml``, ``c4.toml``,
    ``bad.toml`` (joint 2 at 2.9 rad, outside its range [-2.5, 2.5])."""
    folder = tmp_path_factory.mktemp("arm2")
    shutil.copy(DATA / "arm2.urdf", folder / "arm2.urdf")
    for name, text in ARM2_TASKS.items():
        (folder / f"{name}.toml").write_text(text, encoding="utf-8")
    return folder


@pytest.fixture(scope="session")
def dask_scheduler():
    """Address of a real Dask cluster on localhost: a scheduler and two worker processes."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=40,
    ) as cluster:
        yield cluster.scheduler_address
