"""Benchmark the dynamics: closed-loop simulation speed, RNEA per sample, batch torque rates.

    python scripts/bench_dynamics.py [--robot irb2600-paper] [--seconds 10] [--reps 3]

Prints, for a 6-joint arm (default the IRB 2600 in the paper's convention with its 12 kg rated
payload):

* simulating ``--seconds`` s of the paper's 3-5-3 motion (slowed to that length) at 1 kHz
  with ``planner.simulate.simulate`` (RK4 and semi-implicit Euler), beside the bare integrator
  (``passive_motion``, no controller, no metrics) of the same length;
* RNEA per sample through ``Robot.inverse_dynamics`` on a batch, beside a bare
  ``pinocchio.rnea`` loop; CRBA and ABA per sample;
* the batch torque evaluation rate of ``joint_torques`` on (m, P, k, n) candidate samples and
  of the closed-form ``min_time_scale_for_torque``.

Target: 10 s at 1 kHz simulated in <= 1 s. Wall-clock medians of ``--reps`` runs and the
process CPU time are printed with the load average: on a loaded machine the wall times are
pessimistic.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from importlib.metadata import version as _version

import numpy as np
import pinocchio as pin

from planner import Robot
from planner._machine import cpu_model, nproc
from planner.kinematics.dynamics import gravity_torques, joint_torques, min_time_scale_for_torque
from planner.simulate import passive_motion, simulate
from planner.trajectory.poly353 import Trajectory353

TABLE8 = np.array(
    [
        [-0.1974, 2.6103, -1.4271, -0.0014, -0.1634, 1.2424],
        [0.2113, 2.7113, -1.4272, -0.0608, -0.1603, 1.8252],
        [1.7682, 3.6742, -1.4272, -0.0764, -0.1623, 0.5747],
        [2.6180, 3.8563, -1.4272, -0.0005, -0.1668, 1.5479],
    ]
)
DURATIONS = np.array([2.6945, 3.7020, 3.4843])


def _time(fn, reps: int) -> tuple[float, float]:
    """Median wall time and median process CPU time (s) of ``reps`` calls of fn."""
    wall, cpu = [], []
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="irb2600-paper")
    parser.add_argument("--payload-kg", type=float, default=12.0)
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time (s)")
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args(argv)

    robot = Robot.load(args.robot, payload_kg=args.payload_kg or None)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(
        f"machine: {cpu_model()}, {nproc()} CPUs, load average {load[0]:.2f} {load[1]:.2f} "
        f"{load[2]:.2f}; Python {platform.python_version()}, pinocchio {_version('pin')}"
    )
    print(f"robot: {robot.name} (nq = {robot.nq}), payload {robot.payload_kg:g} kg\n")

    # ---- closed-loop simulation
    if robot.nq == 6 and args.robot.startswith("irb2600-paper"):
        ref = Trajectory353(TABLE8, DURATIONS * args.seconds / DURATIONS.sum())
    else:
        rng = np.random.default_rng(0)
        lo, hi = np.maximum(robot.lower, -2.0), np.minimum(robot.upper, 2.0)
        ref = Trajectory353(rng.uniform(lo, hi, (4, robot.nq)), np.full(3, args.seconds / 3))
    steps = int(round(args.seconds / 1e-3))
    print(f"simulation of {args.seconds:g} s at 1 kHz ({steps} steps), median of {args.reps}:")
    for method in ("rk4", "euler"):
        wall, cpu = _time(lambda m=method: simulate(robot, ref, method=m, hold=0.0), args.reps)
        print(
            f"  simulate(method={method!r}): {wall:.3f} s wall, {cpu:.3f} s CPU "
            f"({1e6 * wall / steps:.1f} us/step)  target <= 1 s"
        )
    q0 = ref.evaluate([0.0], 0)[0]
    wall, cpu = _time(lambda: passive_motion(robot, q0, duration=args.seconds), args.reps)
    print(f"  peer: bare RK4 integration, no controller: {wall:.3f} s wall, {cpu:.3f} s CPU")

    # ---- per-sample dynamics
    m = 20000
    rng = np.random.default_rng(1)
    Q = rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi), (m, robot.nq))
    V = rng.normal(size=(m, robot.nq))
    A = rng.normal(size=(m, robot.nq))
    print(f"\nper sample (batch of {m}):")
    wall, _ = _time(lambda: robot.inverse_dynamics(Q, V, A), args.reps)
    print(f"  Robot.inverse_dynamics (RNEA): {1e6 * wall / m:.2f} us/sample")
    model, data = robot.model, robot.model.createData()

    def bare():
        for k in range(m):
            pin.rnea(model, data, Q[k], V[k], A[k])

    wall, _ = _time(bare, args.reps)
    print(f"  peer: bare pinocchio.rnea loop: {1e6 * wall / m:.2f} us/sample")
    wall, _ = _time(lambda: robot.mass_matrix(Q[:5000]), args.reps)
    print(f"  Robot.mass_matrix (CRBA): {1e6 * wall / 5000:.2f} us/sample")
    wall, _ = _time(lambda: robot.forward_dynamics(Q[:5000], V[:5000], A[:5000]), args.reps)
    print(f"  Robot.forward_dynamics (ABA): {1e6 * wall / 5000:.2f} us/sample")

    # ---- batch torque evaluation (a population of timing candidates)
    pop, pieces, k = 30, 3, 50
    shape = (pop, pieces, k, robot.nq)
    Qb, Vb, Ab = (x[: pop * pieces * k].reshape(shape) for x in (Q, V, A))
    n_samples = pop * pieces * k
    wall, _ = _time(lambda: joint_torques(robot, Qb, Vb, Ab), args.reps)
    print(
        f"\nbatch torques joint_torques{shape}: {1e3 * wall:.1f} ms "
        f"({n_samples / wall:,.0f} samples/s, {pop / wall:,.0f} candidates/s)"
    )
    tau = joint_torques(robot, Qb, Vb, Ab)
    g = gravity_torques(robot, Qb)
    limit = robot.effort_limits if robot.effort_limits is not None else np.full(robot.nq, 100.0)
    reps_k = 200
    wall, _ = _time(
        lambda: [min_time_scale_for_torque(tau, g, limit) for _ in range(reps_k)], args.reps
    )
    print(
        f"min_time_scale_for_torque{shape}: {1e6 * wall / reps_k:.0f} us per population "
        f"({n_samples * reps_k / wall:,.0f} samples/s); a time-scaled candidate needs no new "
        "RNEA: tau_k = g + (tau - g) / k^2"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
