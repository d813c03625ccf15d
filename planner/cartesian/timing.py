"""Time-optimal timing along a fixed joint path: the TOPP-RA bound and a jerk-limited plan.

The joint path of a rest-to-rest segment is the cubic spline ``q(s)`` through the IK samples
(C2 in the path parameter ``s``: tool arc length in m, or joint distance in rad for a joint
move). Its motion ``q(t) = q(s(t))`` has

    qd = q' sd,   qdd = q' sdd + q'' sd^2,   qddd = q' sddd + 3 q'' sd sdd + q''' sd^3

and the tool speed ``|J_v(q) q'(s)| sd``.

* **TOPP-RA** (toppra 0.6, constant-acceleration parametrisation) gives the time-optimal
  ``sd(s)`` under the joint velocity and acceleration limits, the tool speed limit (a bound on
  ``sd`` added to toppra's velocity constraint: ``sd <= v_tcp(s) / |J_v q'|``) and, when the
  task has them, joint torques (toppra's ``JointTorqueConstraint`` on Pinocchio's RNEA). It has
  no jerk limit: it is the kinematic lower bound of the duration.
* **The delivered plan** is jerk-limited: ``s(t)`` is a chain of ruckig 1-DOF segments
  between *knots* of the path parameter, placed at the significant local minima of the TOPP-RA
  profile (where the path's speed must dip: corners, zones, tight arcs). Each segment runs
  from ``(s_k, v_k, 0)`` to ``(s_{k+1}, v_{k+1}, 0)`` under its own limits ``(V_k, A_k, J_k)``
  on ``sd, sdd, sddd``: ``V_k`` the TOPP-RA profile's maximum in the interval, ``A_k`` its
  largest ``|sdd|`` there (at least the joint accelerations over ``|q'|``), ``J_k`` the joint
  jerk limits over ``|q'|``. Knot velocities start at the TOPP-RA profile and are made
  reachable by a backward and a forward pass (the distance a jerk-limited speed change needs).
  Then a dense check (every 0.5 ms, every phase end and both sides of every spline knot
  passed) of every joint's velocity, acceleration, jerk, the tool speed and the torques. Each
  violated interval is repaired by what dominates its worst sample: ``A_k`` or ``J_k`` for the
  profile terms, else a new knot there with a lower speed (a long interval) or a time scaling
  of the whole interval (a short one), until nothing is violated. A final uniform slow-down
  guarantees termination. Everything holds in the dense check to ``1e-9`` with
  :data:`LIMIT_MARGIN` below the joint limits.

Units: s (path), m or rad; t in s.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import toppra.algorithm as talgo
import toppra.constraint as tconstraint
from ruckig import InputParameter, Result, Ruckig, RuckigError
from ruckig import Trajectory as RuckigTrajectory
from scipy.interpolate import CubicSpline

from planner.baseline.toppra import PPolyPath
from planner.cartesian.ik_path import IKPath
from planner.errors import InfeasibleError, InputError
from planner.trajectory.jerk_limited import _phase_table

__all__ = [
    "CHECK_DT",
    "PathLimits",
    "SegmentPlan",
    "ToppraBound",
    "time_segment",
]

logging.getLogger("toppra").setLevel(logging.ERROR)

#: Step of the dense limit check of the jerk-limited plan (s).
CHECK_DT = 5e-4
#: Grid spacing of TOPP-RA along the path (m of tool travel or rad of joint distance), and
#: the grid sizes allowed.
GRID_STEP = 0.003
GRID_MIN, GRID_MAX = 200, 1500
#: Hysteresis of the knot search: a dip counts when the profile rises again by this fraction
#: of its maximum.
KNOT_HYSTERESIS = 0.02
#: A significant maximum of the TOPP-RA profile gets a knot when the path-derived limits
#: (``A_k`` or ``J_k``) of its two sides differ by more than this factor.
MAXIMUM_KNOT_GAIN = 1.05
#: Iterations of the repair loop before the uniform slow-down.
MAX_REPAIRS = 80
#: Relative tolerance of the dense check.
CHECK_TOL = 1e-9
#: The plan keeps this relative margin below the tool speed limit (its Jacobian norm along the
#: path is interpolated from 201 points).
TCP_MARGIN = 1e-4
#: The plan keeps this relative margin below the joint limits in its dense check (the jerk
#: changes between the check's samples where the spline's third derivative steps).
LIMIT_MARGIN = 2e-3


@dataclass(frozen=True)
class PathLimits:
    """Limits of a timing problem along a path.

    velocity, acceleration, jerk: ``(n,)`` rad/s, rad/s^2, rad/s^3 (symmetric).
    torque: ``(n,)`` N m or ``None``. robot: the Robot (Jacobians; RNEA when torque is given).
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    robot: object
    torque: np.ndarray | None = None


class JointPath:
    """The cubic spline ``q(s)`` of an :class:`IKPath` and its derivatives."""

    def __init__(self, ik: IKPath) -> None:
        self.ik = ik
        self.spline = CubicSpline(ik.s, ik.q, bc_type="not-a-knot")
        self.d = [self.spline] + [self.spline.derivative(k) for k in (1, 2, 3)]
        self.length = ik.length

    def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        return self.d[order](np.clip(s, 0.0, self.length))


class _ScaledVelocity(tconstraint.JointVelocityConstraint):
    """toppra's joint velocity constraint with an extra bound ``sd <= cap(s)`` (the tool
    speed), folded into the same ``sd^2`` bounds."""

    def __init__(self, vlim: np.ndarray, cap) -> None:
        super().__init__(np.column_stack([-vlim, vlim]))
        self._cap = cap

    def compute_constraint_params(self, path, gridpoints):
        out = list(super().compute_constraint_params(path, gridpoints))
        xb = out[-1]
        cap = self._cap(np.asarray(gridpoints, dtype=float))
        xb[:, 1] = np.minimum(xb[:, 1], np.where(np.isfinite(cap), cap**2, np.inf))
        return tuple(out)


@dataclass
class ToppraBound:
    """TOPP-RA's time-optimal profile: grid ``ss`` (N,), ``sd`` (N,), ``sdd`` (N-1,),
    duration (s) and compute time (s)."""

    ss: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    duration: float
    compute_s: float


def _tcp_scale(path: JointPath, robot, s: np.ndarray) -> np.ndarray:
    """``|J_v(q(s)) q'(s)|`` (m per unit of s) at ``s (m,)``."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(robot.tool_frame)
    Q, Qs = path(s, 0), path(s, 1)
    out = np.empty(s.size)
    for k in range(s.size):
        J = pin.computeFrameJacobian(model, data, Q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        out[k] = np.linalg.norm(J[:3] @ Qs[k])
    return out


def _grid(path: JointPath) -> np.ndarray:
    n = int(np.clip(math.ceil(path.length / GRID_STEP), GRID_MIN, GRID_MAX))
    g = np.linspace(0.0, path.length, n + 1)
    chain = path.ik.chain
    if chain is not None:
        edges = np.array([p.s0 for p in chain.pieces[1:]])
        g = np.union1d(g, edges)
        keep = np.concatenate([[True], np.diff(g) > 1e-7])
        g = g[keep]
        g[-1] = path.length
    return g


def toppra_bound(path: JointPath, limits: PathLimits, tcp_cap) -> ToppraBound:
    """TOPP-RA along ``path`` from rest to rest; ``tcp_cap(s) -> (m,)`` bounds ``sd``."""
    import time

    t0 = time.perf_counter()
    robot = limits.robot
    cons = [
        _ScaledVelocity(limits.velocity, tcp_cap),
        tconstraint.JointAccelerationConstraint(
            np.column_stack([-limits.acceleration, limits.acceleration]),
            discretization_scheme=tconstraint.DiscretizationType.Interpolation,
        ),
    ]
    if limits.torque is not None:
        model = robot.model
        data = model.createData()

        def inv_dyn(q, qd, qdd):
            return np.array(pin.rnea(model, data, q, qd, qdd))

        cons.append(
            tconstraint.JointTorqueConstraint(
                inv_dyn,
                np.column_stack([-limits.torque, limits.torque]),
                np.zeros(robot.nq),
                discretization_scheme=tconstraint.DiscretizationType.Interpolation,
            )
        )
    tp = PPolyPath(path.spline)
    grid = _grid(path)
    inst = talgo.TOPPRA(cons, tp, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    sdd, sd, _ = inst.compute_parameterization(0.0, 0.0)
    if sd is None or np.any(~np.isfinite(sd)):
        raise InfeasibleError(
            f"TOPP-RA found no motion along move(s) {sorted(set(path.ik.moves.tolist()))} "
            f"(toppra return code {inst.problem_data.return_code})"
        )
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    ds = np.diff(grid)
    vsum = sd[:-1] + sd[1:]
    if np.any(vsum <= 0):
        raise InfeasibleError("TOPP-RA returned a zero path speed inside the path")
    duration = float(np.sum(2.0 * ds / vsum))
    return ToppraBound(grid, sd, np.asarray(sdd, dtype=float), duration,
                       time.perf_counter() - t0)  # fmt: skip


# --------------------------------------------------------------------------------------------
# jerk-limited s(t)
# --------------------------------------------------------------------------------------------
def _change_distance(v0: float, v1: float, A: float, J: float) -> float:
    """Distance a jerk-limited speed change from v0 to v1 needs (zero acceleration at both
    ends, symmetric acceleration pulse)."""
    dv = abs(v1 - v0)
    T = dv / A + A / J if dv >= A * A / J else 2.0 * math.sqrt(dv / J)
    return 0.5 * (v0 + v1) * T


def _reach(v0: float, D: float, A: float, J: float, vcap: float) -> float:
    """Largest v1 <= vcap (>= v0) reachable from v0 within distance D."""
    if vcap <= v0:
        return vcap
    if _change_distance(v0, vcap, A, J) <= D:
        return vcap
    lo, hi = v0, vcap
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _change_distance(v0, mid, A, J) <= D:
            lo = mid
        else:
            hi = mid
    return lo * (1.0 - 1e-6) if lo > v0 else lo


def _knot_indices(sd: np.ndarray) -> list[int]:
    """Grid indices of the start, the significant local minima of ``sd`` (both ends of a flat
    minimum) and the end."""
    tol = KNOT_HYSTERESIS * float(sd.max())
    flat = 2e-3 * float(sd.max())
    knots: list[int] = [0]
    up = True
    ext = first = 0
    for j in range(1, sd.size - 1):
        if up:
            if sd[j] >= sd[ext]:
                ext = j
            elif sd[ext] - sd[j] > tol:
                up, ext, first = False, j, j
        else:
            if sd[j] < sd[ext] - flat:
                ext = first = j
            elif sd[j] <= sd[ext] + flat:
                ext = j
            elif sd[j] - sd[ext] > tol:
                if ext - first > 4 and first > knots[-1]:
                    knots.append(first)
                if ext > knots[-1]:
                    knots.append(ext)
                up, ext = True, j
    if knots[-1] != sd.size - 1:
        knots.append(sd.size - 1)
    return knots


def _with_maxima(sd: np.ndarray, knots: list[int], differs) -> list[int]:
    """``knots`` plus the middle of the highest part of every significant hump between two of
    them (its top :data:`KNOT_HYSTERESIS` of the maximum above both ends) where
    ``differs(a, m, b)``: the path-derived limits of ``[a, m]`` and ``[m, b]`` differ. There
    the profile's acceleration is naturally zero, as at every knot; the speed-up and the
    slow-down then get limits ``A_k``, ``J_k`` of their own part of the path instead of the
    most restrictive point of both (a joint move, whose ``q'`` is constant, is left alone)."""
    tol = KNOT_HYSTERESIS * float(sd.max())
    flat = 2e-3 * float(sd.max())
    out = [knots[0]]
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        seg = sd[a : b + 1]
        top = float(seg.max())
        if top - max(float(sd[a]), float(sd[b])) > tol:
            high = np.flatnonzero(seg >= top - flat)
            m = a + int(high[high.size // 2])
            if m - a >= 4 and b - m >= 4 and differs(a, m, b):
                out.append(m)
        out.append(b)
    return out


@dataclass
class _Interval:
    s0: float
    s1: float
    i0: int
    i1: int
    V: float
    A: float
    J: float


@dataclass
class SegmentPlan:
    """The timed motion of one rest-to-rest segment.

    Attributes:
        ik: the IK samples; path: their spline; bound: the TOPP-RA profile.
        duration: the jerk-limited plan's duration (s); toppra_duration: the bound's (s).
        knots_s, knots_v: the s(t) knots (path positions, path speeds).
        phases: ``(start, p0, v0, a0, jerk, length)`` arrays of the constant-jerk phases of
            ``s(t)``.
        repairs: iterations of the repair loop; slowdown: the final uniform slow-down (1 none).
        compute_s: wall time of the jerk-limited part (s).
        worst: the largest ratio to the limit in the dense check per kind
            (``velocity``, ``acceleration``, ``jerk``, ``tcp_speed``, ``torque``).
    """

    ik: IKPath
    path: JointPath
    bound: ToppraBound
    duration: float
    knots_s: np.ndarray
    knots_v: np.ndarray
    phases: tuple[np.ndarray, ...] = field(repr=False)
    repairs: int = 0
    slowdown: float = 1.0
    compute_s: float = 0.0
    worst: dict[str, float] = field(default_factory=dict)

    @property
    def toppra_duration(self) -> float:
        """TOPP-RA's duration on the same path (s)."""
        return self.bound.duration

    def s_of_t(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """``s, sd, sdd, sddd`` at times ``t (T,)`` (clipped to [0, duration])."""
        return _eval_phases(self.phases, np.clip(np.asarray(t, dtype=float), 0, self.duration))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """Joint ``q, qd, qdd, qddd`` ``(T, n)`` at times ``t (T,)`` (s)."""
        s, sd, sdd, sddd = self.s_of_t(t)
        return _joint_derivatives(self.path, s, sd, sdd, sddd)


def _eval_phases(ph: tuple[np.ndarray, ...], t: np.ndarray) -> tuple[np.ndarray, ...]:
    start, p0, v0, a0, jj, length = ph
    idx = np.clip(np.searchsorted(start, t, side="right") - 1, 0, start.size - 1)
    tau = np.clip(t - start[idx], 0.0, length[idx])
    p, v, a, j = p0[idx], v0[idx], a0[idx], jj[idx]
    s = p + tau * (v + tau * (0.5 * a + tau * j / 6.0))
    sd = v + tau * (a + 0.5 * tau * j)
    sdd = a + tau * j
    return s, sd, sdd, j.copy()


def _joint_derivatives(path: JointPath, s, sd, sdd, sddd):
    q1, q2, q3 = path(s, 1), path(s, 2), path(s, 3)
    sd_, sdd_, sddd_ = sd[:, None], sdd[:, None], sddd[:, None]
    qd = q1 * sd_
    qdd = q1 * sdd_ + q2 * sd_**2
    qddd = q1 * sddd_ + 3.0 * q2 * sd_ * sdd_ + q3 * sd_**3
    return path(s, 0), qd, qdd, qddd


class _Planner:
    """The repair loop of one segment (see the module docstring)."""

    def __init__(self, path: JointPath, limits: PathLimits, bound: ToppraBound, tcp_cap,
                 tcp_scale, tcp_speed) -> None:  # fmt: skip
        self.path, self.limits, self.bound, self.tcp_cap = path, limits, bound, tcp_cap
        self.tcp_scale, self.tcp_speed = tcp_scale, tcp_speed
        self.otg = Ruckig(1)
        self.inp = InputParameter(1)
        self.out = RuckigTrajectory(1)
        sd = bound.sd

        def differs(a: int, m: int, b: int) -> bool:
            x, y = self._interval(a, m), self._interval(m, b)
            return max(x.J, y.J) > MAXIMUM_KNOT_GAIN * min(x.J, y.J) or max(
                x.A, y.A) > MAXIMUM_KNOT_GAIN * min(x.A, y.A)  # fmt: skip

        idx = _with_maxima(sd, _knot_indices(sd), differs)
        self.knot_i = idx
        self.intervals = [self._interval(a, b) for a, b in zip(idx[:-1], idx[1:], strict=True)]
        self.v = np.array([0.0, *(sd[i] * 0.999 for i in idx[1:-1]), 0.0])
        self.lowered: set[int] = set()
        self._knots = np.asarray(path.spline.x, dtype=float)

    def _interval(self, i0: int, i1: int) -> _Interval:
        b, p, lim = self.bound, self.path, self.limits
        V = float(b.sd[i0 : i1 + 1].max()) * (1.0 - 2.0 * TCP_MARGIN)
        s = np.linspace(b.ss[i0], b.ss[i1], 16)
        q1 = np.abs(p(s, 1)).max(axis=0)
        # TOPP-RA's largest |sdd| here, but at least what the joint accelerations allow with
        # the path's own curvature terms ignored (a plateau of the profile has sdd = 0)
        A_joint = 0.8 * float(np.min(lim.acceleration / np.maximum(q1, 1e-12)))
        A = max(float(np.abs(b.sdd[i0:i1]).max()) if i1 > i0 else 0.0, A_joint)
        J = float(np.min(lim.jerk / np.maximum(q1, 1e-12)))
        return _Interval(float(b.ss[i0]), float(b.ss[i1]), i0, i1, max(V, 1e-9),
                         max(A, 1e-9), max(J, 1e-9))  # fmt: skip

    def cap_at(self, s: np.ndarray) -> np.ndarray:
        return np.interp(s, self.bound.ss, self.bound.sd)

    def passes(self) -> None:
        v, iv = self.v, self.intervals
        for k in range(len(iv)):
            v[k] = min(v[k], iv[k].V, iv[k - 1].V if k else math.inf)
        v[-1] = 0.0
        for k in range(len(iv) - 1, -1, -1):  # backward: decelerations fit
            it = iv[k]
            v[k] = min(v[k], _reach(v[k + 1], it.s1 - it.s0, it.A, it.J, max(v[k], v[k + 1])))
        for k in range(len(iv)):  # forward: accelerations fit
            it = iv[k]
            v[k + 1] = min(v[k + 1], _reach(v[k], it.s1 - it.s0, it.A, it.J, max(v[k], v[k + 1])))

    def profile(self) -> tuple[tuple[np.ndarray, ...], float, list[tuple[float, float]]]:
        """Ruckig segments of every interval: the phase table, duration and interval times."""
        inp, out = self.inp, self.out
        cols: list[list[float]] = [[], [], [], [], []]
        ends: list[float] = []
        times: list[tuple[float, float]] = []
        t = 0.0
        for k, it in enumerate(self.intervals):
            inp.current_position = [0.0]
            inp.current_velocity = [float(self.v[k])]
            inp.current_acceleration = [0.0]
            inp.target_position = [it.s1 - it.s0]
            inp.target_velocity = [float(self.v[k + 1])]
            inp.target_acceleration = [0.0]
            inp.max_velocity = [max(it.V, float(self.v[k]), float(self.v[k + 1]))]
            inp.max_acceleration = [it.A]
            inp.max_jerk = [it.J]
            try:
                res = self.otg.calculate(inp, out)
            except (RuckigError, ValueError) as exc:
                raise InfeasibleError(f"ruckig refused a path interval: {exc}") from None
            if res not in (Result.Working, Result.Finished):
                raise InfeasibleError(f"ruckig refused a path interval ({res})")
            ts, ps, vs, as_, js = _phase_table(out.profiles[0][0], t)
            cols[0] += ts
            cols[1] += [p + it.s0 for p in ps]
            cols[2] += vs
            cols[3] += as_
            cols[4] += js
            t_end = t + out.duration
            ends += [*ts[1:], t_end]
            times.append((t, t_end))
            t = t_end
        start = np.array(cols[0])
        length = np.maximum(np.array(ends) - start, 0.0)
        return (start, *(np.array(c) for c in cols[1:]), length), t, times

    def check(self, phases, times, dt: float = CHECK_DT):
        """Per interval, the worst ratio per kind and the worst sample's data."""
        lim = self.limits
        results = []
        for k, (ta, tb) in enumerate(times):
            n = max(24, math.ceil((tb - ta) / dt))
            t = np.linspace(ta, tb, n + 1)
            st = phases[0]
            inner = st[(st > ta) & (st < tb)]
            t = np.union1d(t, inner)
            s, sd, sdd, sddd = _eval_phases(phases, t)
            # both sides of every spline knot passed (the path's third derivative steps there)
            xk = self._knots[(self._knots > s[0]) & (self._knots < s[-1])]
            if xk.size and s[-1] > s[0]:
                tk = np.interp(xk, s, t)
                eps = 1e-7 * max(tb - ta, 1e-3)
                t = np.union1d(t, np.clip(np.concatenate([tk - eps, tk + eps]), ta, tb))
                s, sd, sdd, sddd = _eval_phases(phases, t)
            q, qd, qdd, qddd = _joint_derivatives(self.path, s, sd, sdd, sddd)
            keep = 1.0 - LIMIT_MARGIN
            r = {
                "velocity": np.abs(qd) / (lim.velocity * keep),
                "acceleration": np.abs(qdd) / (lim.acceleration * keep),
                "jerk": np.abs(qddd) / (lim.jerk * keep),
            }
            if self.tcp_speed is not None:
                v_tcp = np.abs(sd) * self.tcp_scale(s)
                r["tcp_speed"] = (v_tcp / (self.tcp_speed(s) * (1.0 - TCP_MARGIN)))[:, None]
            if lim.torque is not None:
                model = lim.robot.model
                data = model.createData()
                tau = np.array([pin.rnea(model, data, q[i], qd[i], qdd[i]) for i in range(t.size)])
                r["torque"] = np.abs(tau) / (lim.torque * keep)
            results.append((k, t, s, sd, sdd, sddd, r))
        return results

    def repair(self, k: int, s, sd, sdd, sddd, r: dict) -> bool:
        """Split interval k at its worst sample, or lower its limits; True when it changed.

        A violation inside a long interval gets a knot there, its path speed lowered by the
        ratio (to the power 1, 1/2, 1/3 for velocity, acceleration/torque, jerk); near the ends
        of an interval, or in a short one, the term that dominates the worst sample is lowered
        (``V``, ``A`` or ``J``), and the knot at that end too.
        """
        it = self.intervals[k]
        worst = {key: float(val.max()) for key, val in r.items()}
        key = max(worst, key=worst.get)
        rho = worst[key]
        if rho <= 1.0 + CHECK_TOL:
            return False
        i, j = np.unravel_index(int(np.argmax(r[key])), r[key].shape)
        fac = rho * 1.002
        power = {"velocity": 1.0, "tcp_speed": 1.0, "acceleration": 0.5, "torque": 0.5}.get(
            key, 1.0 / 3.0
        )
        g = fac**power
        si = float(s[i])
        p = self.path
        ss = np.array([si])
        # which term of the worst sample dominates: a profile limit (A, J: lowered on the whole
        # interval) or the path speed (local: a knot there, or the knot at the near end)
        speed_term = True
        if key in ("acceleration", "torque"):
            t1 = abs(p(ss, 1)[0, j] * sdd[i])
            t2 = abs(p(ss, 2)[0, j] * sd[i] ** 2)
            if t1 >= t2:
                it.A /= fac
                speed_term = False
        elif key == "jerk":
            t1 = abs(p(ss, 1)[0, j] * sddd[i])
            t2 = abs(3.0 * p(ss, 2)[0, j] * sd[i] * sdd[i])
            t3 = abs(p(ss, 3)[0, j] * sd[i] ** 3)
            if t1 >= max(t2, t3):
                it.J /= fac
                speed_term = False
            elif t2 >= t3:
                it.A /= math.sqrt(fac)
                speed_term = False
        if not speed_term:
            return True
        if it.i1 - it.i0 >= 8:  # a knot there (near an end: a short interval next to it)
            return self.split(k, si, float(sd[i]) / g)
        if it.i1 - it.i0 < 8:
            # a short interval: slow it down as a whole (time scaling by g: speeds / g,
            # accelerations / g^2, jerks / g^3), both of its knots included
            it.V /= g
            it.A /= g * g
            it.J /= g**3
            for kv in (k, k + 1):
                if kv not in self.lowered:
                    self.lowered.add(kv)
                    self.v[kv] /= g
            return True
        near_start = abs(si - it.s0) <= abs(it.s1 - si)
        kv = k if near_start else k + 1
        if key in ("velocity", "tcp_speed") and abs(sdd[i]) <= 1e-3 * it.A:
            it.V = min(it.V, float(sd[i]) / g)  # cruising too fast
        if kv not in self.lowered:  # a knot's sample is in both its intervals: lower it once
            self.lowered.add(kv)
            self.v[kv] = min(self.v[kv] / g, it.V)
        return True

    def split(self, k: int, s_new: float, v_new: float) -> bool:
        it = self.intervals[k]
        i_new = int(np.clip(np.searchsorted(self.bound.ss, s_new), it.i0 + 3, it.i1 - 3))
        a = self._interval(it.i0, i_new)
        b = self._interval(i_new, it.i1)
        for x in (a, b):  # keep what was learnt about this interval
            x.A, x.J = min(x.A, it.A), min(x.J, it.J)
            x.V = min(x.V, it.V)
        v_knot = min(v_new, float(self.cap_at(np.array([self.bound.ss[i_new]]))[0]) * 0.999)
        self.intervals[k : k + 1] = [a, b]
        self.v = np.concatenate([self.v[: k + 1], [v_knot], self.v[k + 1 :]])
        return True

    def slow_down(self, lam: float) -> None:
        for it in self.intervals:
            it.V /= lam
            it.A /= lam**2
            it.J /= lam**3
        self.v /= lam


def time_segment(ik: IKPath, limits: PathLimits, tcp_speed=None) -> SegmentPlan:
    """TOPP-RA bound and jerk-limited plan of one rest-to-rest segment.

    Args:
        ik: the dense IK samples of the segment.
        limits: joint limits (and torque, robot).
        tcp_speed: ``(s (m,)) -> (m,)`` tool speed limit (m/s, ``inf`` where none), or ``None``.

    Raises:
        InfeasibleError: TOPP-RA finds no motion (e.g. torque limits below gravity).
    """
    import time

    for name in ("velocity", "acceleration", "jerk"):
        arr = getattr(limits, name)
        if arr is None or not np.all(np.isfinite(arr)) or np.any(np.asarray(arr) <= 0):
            raise InputError(
                f"Cartesian moves need {name} limits for every joint (finite, > 0); give "
                f"[limits] {name}_* in the task file (the robot has none)"
            )
    path = JointPath(ik)
    robot = limits.robot
    scale_grid = np.linspace(0.0, path.length, 201)
    scale = _tcp_scale(path, robot, scale_grid)

    def tcp_cap(s: np.ndarray) -> np.ndarray:
        """Bound on sd from the tool speed limit (inf where none)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if tcp_speed is None:
            return np.full(s.size, np.inf)
        g = np.maximum(np.interp(s, scale_grid, scale), 1e-12)
        return tcp_speed(s) / g

    bound = toppra_bound(path, limits, tcp_cap)
    t0 = time.perf_counter()
    pl = _Planner(path, limits, bound, tcp_cap, lambda s: np.interp(s, scale_grid, scale),
                  tcp_speed)  # fmt: skip
    repairs = 0
    lam_total = 1.0
    while True:
        pl.passes()
        phases, duration, times = pl.profile()
        if duration > 50.0 * bound.duration + 10.0:
            raise InfeasibleError(
                f"the jerk-limited timing along move(s) {sorted(set(ik.moves.tolist()))} did not "
                f"converge ({duration:.3g} s against TOPP-RA's {bound.duration:.3g} s)"
            )
        results = pl.check(phases, times)
        worst_all: dict[str, float] = {}
        reverse = False
        for _k, _t, _s, sd, _a, _j, r in results:
            for key, val in r.items():
                worst_all[key] = max(worst_all.get(key, 0.0), float(val.max()))
            reverse |= float(sd.min()) < -1e-9
        if max(worst_all.values()) <= 1.0 + CHECK_TOL and not reverse:
            break
        changed = False
        pl.lowered = set()
        if repairs < MAX_REPAIRS:
            for k, _t, s, sd, sdd, sddd, r in reversed(results):  # reversed: splits keep indices
                if float(sd.min()) < -1e-9:
                    pl.v[k : k + 2] *= 0.98
                    changed = True
                elif pl.repair(k, s, sd, sdd, sddd, r):
                    changed = True
        if not changed:
            lam = max(1.01, max(worst_all.values()))
            pl.slow_down(lam)
            lam_total *= lam
            if lam_total > 1e3:
                raise InfeasibleError("the jerk-limited timing along the path did not converge")
        repairs += 1
    return SegmentPlan(
        ik=ik,
        path=path,
        bound=bound,
        duration=duration,
        knots_s=np.array([pl.intervals[0].s0] + [it.s1 for it in pl.intervals]),
        knots_v=pl.v.copy(),
        phases=phases,
        repairs=repairs,
        slowdown=lam_total,
        compute_s=time.perf_counter() - t0,
        worst={
            k: v * (1.0 - (TCP_MARGIN if k == "tcp_speed" else LIMIT_MARGIN))
            for k, v in worst_all.items()
        },  # fmt: skip
    )
