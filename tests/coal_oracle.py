"""An independent clearance oracle for the tests: coal spheres built from a task file's raw TOML.

It shares nothing with the planner's :class:`planner.kinematics.collision.CollisionChecker` but
the robot's collision geometry: its own ``pin.GeometryModel`` copy, its own pairs (every robot
body against every obstacle, no pair selection, no hull tier, no certified bounds) and plain
``pin.computeDistances`` per configuration.
"""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import tomllib

from planner import Robot


class SphereOracle:
    """Smallest robot-obstacle distance (m) per configuration, from the raw TOML's spheres."""

    def __init__(self, robot: Robot, task: Path) -> None:
        doc = tomllib.loads(Path(task).read_text(encoding="utf-8"))
        self.margin = float(doc["clearance"]["margin_m"])
        self.model, self.data = robot.model, robot.model.createData()
        gm = robot.collision_model.copy()
        gm.removeAllCollisionPairs()
        n_robot = len(gm.geometryObjects)
        for ob in doc["obstacles"]:
            assert ob["shape"] == "sphere"
            place = pin.SE3(np.eye(3), np.array(ob["xyz_m"], dtype=float))
            gm.addGeometryObject(
                pin.GeometryObject(ob["name"], 0, 0, place, coal.Sphere(float(ob["radius_m"])))
            )
        for a in range(n_robot):
            for o in range(n_robot, len(gm.geometryObjects)):
                gm.addCollisionPair(pin.CollisionPair(a, o))
        self.gm, self.gd = gm, pin.GeometryData(gm)

    def distances(self, Q: np.ndarray) -> np.ndarray:
        """``(m,)`` smallest distances (m) of the ``(m, nq)`` configurations ``Q``."""
        out = np.empty(len(Q))
        for i, q in enumerate(Q):
            pin.computeDistances(self.model, self.data, self.gm, self.gd, q)
            out[i] = min(r.min_distance for r in self.gd.distanceResults)
        return out

    def line(self, qa: np.ndarray, qb: np.ndarray, n: int = 1001) -> float:
        """Smallest distance (m) on the straight joint-space line ``qa -> qb`` (``n`` samples)."""
        s = np.linspace(0.0, 1.0, n)[:, None]
        return float(self.distances(qa + s * (qb - qa)).min())

    def along(self, traj, dt: float = 5e-4, hermite: bool = False) -> float:
        """Smallest distance (m) along ``traj`` sampled every ``dt`` s; with ``hermite``, also at
        1/3 and 2/3 of every interval by cubic Hermite interpolation of the samples."""
        t = np.linspace(0.0, traj.duration, int(math.ceil(traj.duration / dt)) + 1)
        q = traj.evaluate(t, 0)
        pts = [q]
        if hermite:
            qd = traj.evaluate(t, 1)
            h = np.diff(t)[:, None]
            for s in (1.0 / 3.0, 2.0 / 3.0):
                h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
                h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
                pts.append(h00 * q[:-1] + h10 * h * qd[:-1] + h01 * q[1:] + h11 * h * qd[1:])
        return float(self.distances(np.concatenate(pts)).min())
