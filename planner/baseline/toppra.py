"""TOPP-RA reference: time-optimal retiming of a fixed geometric path (toppra 0.6.10).

Two paths are retimed under the same joint velocity and acceleration limits:

(a) the planned 3-5-3 path itself (:class:`PPolyPath`, path parameter ``s`` = the original time
    of the plan), the fair lower bound for *that* geometric path;
(b) a cubic spline through the waypoints (:func:`toppra.SplineInterpolator`), a different path.

Settings follow the pitfalls measured in ``reference.md`` section 3: the Interpolation
discretisation, explicit grid points that include the path's knots, and
``ParametrizeConstAccel`` as the parametrizer (the default spline parametrizer overshoots the
acceleration limits by ~20%). ``compute_trajectory`` returning ``None`` raises
:class:`planner.errors.InfeasibleError` with toppra's return code.

The constant-acceleration parametrisation has a piecewise-constant path acceleration ``sdd``:
joint acceleration jumps at every grid point, so its jerk is unbounded in the strict sense. The
reported ``peak_jerk`` is the largest jerk *inside* the grid intervals
(``q_sss sd^3 + 3 q_ss sd sdd``); ``max_acceleration_jump`` reports the jumps separately.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import toppra
import toppra.algorithm as talgo
import toppra.constraint as tconstraint
from scipy.interpolate import PPoly

from planner.errors import InfeasibleError, InputError

#: Relative tolerance allowed on the limits when the retimed trajectory is checked by dense
#: sampling (the Interpolation scheme enforces the constraints at the grid points; between them
#: the constant-acceleration pieces can exceed them slightly).
LIMIT_TOLERANCE = 0.01

__all__ = [
    "DEFAULT_GRIDS",
    "LIMIT_TOLERANCE",
    "PPolyPath",
    "Straightened353Path",
    "StraightenedEndsPath",
    "ToppraResult",
    "retime_path",
    "retime_ppoly",
    "retime_spline",
]

logging.getLogger("toppra").setLevel(logging.ERROR)


class PPolyPath(toppra.interpolator.AbstractGeometricPath):
    """A toppra geometric path wrapping a vector-valued :class:`scipy.interpolate.PPoly`.

    Parameters
    ----------
    ppoly:
        Piecewise polynomial ``q(s)`` with values of shape ``(dof,)`` (``ppoly.c`` of shape
        ``(k, m, dof)``); ``s`` is the path parameter (for a 3-5-3 plan: its time in s).
    """

    def __init__(self, ppoly: PPoly) -> None:
        c = np.asarray(ppoly.c)
        if c.ndim != 3:
            raise InputError(
                f"PPolyPath needs a vector-valued PPoly with c of shape (k, m, dof), got {c.shape}"
            )
        self._pp = [ppoly]
        for _ in range(3):
            self._pp.append(self._pp[-1].derivative())
        self._dof = int(c.shape[2])
        self._interval = np.array([float(ppoly.x[0]), float(ppoly.x[-1])])

    def __call__(self, path_positions: float | np.ndarray, order: int = 0) -> np.ndarray:
        """Evaluate derivative ``order`` (0..3) at ``path_positions``: ``(N, dof)``/``(dof,)``."""
        if order not in (0, 1, 2, 3):
            raise InputError(f"PPolyPath order must be 0..3, got {order}")
        s = np.clip(np.asarray(path_positions, dtype=float), *self._interval)
        return np.asarray(self._pp[order](s))

    @property
    def dof(self) -> int:
        """Degrees of freedom of the path."""
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        """``[s_start, s_end]``, shape ``(2,)``."""
        return self._interval.copy()

    @property
    def knots(self) -> np.ndarray:
        """Breakpoints of the piecewise polynomial, shape ``(m + 1,)``."""
        return np.asarray(self._pp[0].x, dtype=float)


class StraightenedEndsPath(toppra.interpolator.AbstractGeometricPath):
    """The geometric path of a polynomial-family plan, with its straight end pieces
    re-parametrised linearly.

    With rest at both ends, the first and last cubics of a 3-5-...-5-3 plan (and the single
    quintic of a 2-waypoint plan) are straight lines in joint space traversed as
    ``x0 + (x1 - x0) (s/t1)^3`` (mirrored at the end). Their tangent vanishes to second order at
    the end points, which makes toppra's seidel solver return NaN controllable sets on many
    grids. This path traverses the *same* straight lines linearly, with lengths ``t1/3`` and
    ``t_last/3`` so that the tangent is continuous at the inner knots (a whole straight single
    piece has length 1); the interior pieces keep the plan's own time as their parameter. The
    joint-space path is exactly the plan's; only its parametrisation (which TOPP-RA replaces
    anyway) differs.

    Parameters
    ----------
    ppoly: the plan's vector-valued PPoly with P >= 1 pieces (breakpoints = the knots) whose
        first and last pieces are straight lines (checked).
    """

    def __init__(self, ppoly: PPoly) -> None:
        c = np.asarray(ppoly.c, dtype=float)
        x = np.asarray(ppoly.x, dtype=float)
        if c.ndim != 3:
            raise InputError(f"a path PPoly has vector values, got c of shape {c.shape}")
        P = c.shape[1]
        self._P = P
        self._pts = ppoly(x)  # (P + 1, dof) the waypoints
        self._dof = int(c.shape[2])
        self._x0 = float(x[0])
        d = np.diff(x)
        straight = [0] if P == 1 else [0, P - 1]
        for seg in straight:
            s = np.linspace(x[seg], x[seg + 1], 7)
            q = ppoly(s)
            a, b = self._pts[seg], self._pts[seg + 1]
            dd = b - a
            lam = (q - a) @ dd / max(float(dd @ dd), 1e-300)
            if np.max(np.abs(q - (a + lam[:, None] * dd))) > 1e-9 * (1.0 + np.max(np.abs(dd))):
                raise InputError("the end pieces of this PPoly are not straight lines")
        if P == 1:
            lengths = np.array([1.0])
        else:
            lengths = d.copy()
            lengths[0] = d[0] / 3.0
            lengths[-1] = d[-1] / 3.0
        self._r = np.concatenate([[0.0], np.cumsum(lengths)])
        self._len = lengths
        self._t_start = x  # the plan's time at each breakpoint
        self._mid = None
        if P > 2:
            self._mid = [PPoly(c[:, 1 : P - 1, :], x[1:P])]
            for _ in range(3):
                self._mid.append(self._mid[-1].derivative())

    def __call__(self, path_positions: float | np.ndarray, order: int = 0) -> np.ndarray:
        """Evaluate derivative ``order`` (0..3): ``(T, dof)`` for arrays, ``(dof,)`` for
        scalars."""
        if order not in (0, 1, 2, 3):
            raise InputError(f"path order must be 0..3, got {order}")
        r_in = np.asarray(path_positions, dtype=float)
        r = np.clip(np.atleast_1d(r_in), self._r[0], self._r[-1])
        out = np.empty((r.size, self._dof))
        P = self._P
        seg = np.clip(np.searchsorted(self._r, r, side="right") - 1, 0, P - 1)
        for k in {0, P - 1}:
            m = seg == k
            if not np.any(m):
                continue
            a, b = self._pts[k], self._pts[k + 1]
            length = self._len[k]
            if order == 0:
                lam = (r[m] - self._r[k]) / length
                out[m] = a + lam[:, None] * (b - a)
            elif order == 1:
                out[m] = (b - a) / length
            else:
                out[m] = 0.0
        m = (seg > 0) & (seg < P - 1)
        if np.any(m) and self._mid is not None:
            s = r[m] - self._r[1] + self._t_start[1]
            out[m] = self._mid[order](s)
        return out[0] if r_in.ndim == 0 else out

    @property
    def dof(self) -> int:
        """Degrees of freedom of the path."""
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        """``[0, length]``, shape ``(2,)``."""
        return np.array([self._r[0], self._r[-1]])

    @property
    def knots(self) -> np.ndarray:
        """Path positions of the waypoints, shape ``(P + 1,)``."""
        return self._r.copy()


#: The 3-piece case of :class:`StraightenedEndsPath` (round-1 name).
Straightened353Path = StraightenedEndsPath


@dataclass
class ToppraResult:
    """A TOPP-RA retiming, sampled.

    Attributes
    ----------
    name: which path was retimed (``"same_path"`` or ``"spline_path"``).
    duration: total time of the retimed trajectory (s).
    times: sample times ``(T,)`` (s).
    q, qd, qdd, qddd: sampled joint positions / velocities / accelerations / jerks ``(T, dof)``
        (rad, rad/s, rad/s^2, rad/s^3; jerk inside the grid intervals).
    peak_velocity, peak_acceleration, peak_jerk: per-joint peaks of ``|qd|``, ``|qdd|``,
        ``|qddd|`` over the samples, ``(dof,)``.
    max_acceleration_jump: largest jump of joint acceleration at a grid point (rad/s^2).
    velocity_ratio, acceleration_ratio: max over joints and samples of peak / limit (<= 1 +
        :data:`LIMIT_TOLERANCE` is accepted).
    gridpoints: the path positions used as the TOPP-RA grid.
    path_velocities: the path velocity ``ds/dt`` at the grid points (``(G,)``; constant path
        acceleration in between), the parametrisation itself.
    """

    name: str
    duration: float
    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray
    peak_velocity: np.ndarray
    peak_acceleration: np.ndarray
    peak_jerk: np.ndarray
    max_acceleration_jump: float
    velocity_ratio: float
    acceleration_ratio: float
    gridpoints: np.ndarray = field(repr=False)
    path_velocities: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    def summary(self) -> dict:
        """JSON-friendly summary (SI units)."""
        return {
            "duration_s": float(self.duration),
            "peak_velocity_rad_s": self.peak_velocity.tolist(),
            "peak_acceleration_rad_s2": self.peak_acceleration.tolist(),
            "peak_jerk_rad_s3": self.peak_jerk.tolist(),
            "max_acceleration_jump_rad_s2": float(self.max_acceleration_jump),
            "velocity_ratio": float(self.velocity_ratio),
            "acceleration_ratio": float(self.acceleration_ratio),
        }


def _as_limits(values: float | np.ndarray, dof: int, what: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(values, dtype=float), (dof,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(
            f"{what} limits must be finite and > 0 for every joint, got {arr.tolist()}"
        )
    return arr


def _grid(path: toppra.interpolator.AbstractGeometricPath, n_grid: int) -> np.ndarray:
    s0, s1 = (float(v) for v in path.path_interval)
    grid = np.linspace(s0, s1, n_grid)
    knots = getattr(path, "knots", None)
    if knots is None:
        wp = path.waypoints
        knots = None if wp is None else np.asarray(wp[0], dtype=float)
    if knots is not None:
        grid = np.union1d(grid, np.asarray(knots, dtype=float))
    # drop points closer than 1e-9 of each other (knots that coincide with the uniform grid)
    keep = np.concatenate([[True], np.diff(grid) > 1e-9 * max(1.0, s1 - s0)])
    grid = grid[keep]
    grid[-1] = s1
    return grid


#: Grid sizes tried in turn: toppra's seidel solver fails ("not controllable") or leaves a
#: larger overshoot between grid points on some grids; the first grid that succeeds and passes
#: the sampled limit check is kept.
DEFAULT_GRIDS = (2000, 2500, 3000, 1500, 1200, 1000, 800)


def retime_path(
    path: toppra.interpolator.AbstractGeometricPath,
    velocity: float | np.ndarray,
    acceleration: float | np.ndarray,
    *,
    name: str = "path",
    n_grid: int | tuple[int, ...] = DEFAULT_GRIDS,
    dt: float = 0.002,
    check: bool = True,
) -> ToppraResult:
    """Time-optimal retiming of ``path`` under joint velocity and acceleration limits.

    Parameters
    ----------
    path: a toppra path (``__call__(s, order)``, ``dof``, ``path_interval``); orders up to 2 are
        needed, order 3 (if supported) gives the jerk.
    velocity: symmetric joint velocity limits (rad/s), scalar or ``(dof,)``.
    acceleration: symmetric joint acceleration limits (rad/s^2), scalar or ``(dof,)``.
    name: label stored in the result.
    n_grid: number of uniform grid points (the path's knots are added), or several to try in
        turn (see :data:`DEFAULT_GRIDS`).
    dt: sample step of the returned arrays (s); the end point is always included.
    check: require every sampled velocity and acceleration within its limit times
        ``1 + LIMIT_TOLERANCE``; a grid that fails the check is replaced by the next one, and
        :class:`InfeasibleError` is raised when none passes.

    Returns
    -------
    ToppraResult (its ``gridpoints`` tell which grid was kept).
    """
    dof = int(path.dof)
    vlim = _as_limits(velocity, dof, "velocity")
    alim = _as_limits(acceleration, dof, "acceleration")
    grids = (n_grid,) if isinstance(n_grid, int) else tuple(n_grid)
    if not grids or any(int(n) < 2 for n in grids):
        raise InputError(f"n_grid must be >= 2 grid points, got {n_grid}")
    pc_vel = tconstraint.JointVelocityConstraint(np.column_stack([-vlim, vlim]))
    pc_acc = tconstraint.JointAccelerationConstraint(
        np.column_stack([-alim, alim]),
        discretization_scheme=tconstraint.DiscretizationType.Interpolation,
    )
    errors: list[str] = []
    for n in grids:
        grid = _grid(path, int(n))
        instance = talgo.TOPPRA(
            [pc_vel, pc_acc], path, gridpoints=grid, parametrizer="ParametrizeConstAccel"
        )
        traj = instance.compute_trajectory(0.0, 0.0)
        if traj is None:
            errors.append(f"grid {n}: toppra return code {instance.problem_data.return_code}")
            continue
        ss = np.asarray(instance.problem_data.gridpoints, dtype=float)
        sd = np.asarray(instance.problem_data.sd_vec, dtype=float)
        try:
            return _sample(path, ss, sd, vlim, alim, name=name, dt=dt, check=check)
        except InfeasibleError as exc:
            errors.append(f"grid {n}: {exc}")
    raise InfeasibleError(f"TOPP-RA could not retime the {name}: " + "; ".join(errors))


def _sample(
    path: toppra.interpolator.AbstractGeometricPath,
    ss: np.ndarray,
    sd: np.ndarray,
    vlim: np.ndarray,
    alim: np.ndarray,
    *,
    name: str,
    dt: float,
    check: bool,
) -> ToppraResult:
    """Sample the constant-acceleration parametrisation given by grid ``ss`` and ``sd``."""
    sd = np.maximum(sd, 0.0)
    ds = np.diff(ss)
    vsum = sd[:-1] + sd[1:]
    if np.any(vsum <= 0):
        raise InfeasibleError(f"TOPP-RA returned a zero path velocity inside the {name}")
    dts = 2.0 * ds / vsum
    ts = np.concatenate([[0.0], np.cumsum(dts)])
    us = 0.5 * (sd[1:] ** 2 - sd[:-1] ** 2) / ds
    duration = float(ts[-1])
    from planner.trajectory.samples import MAX_STEP_SAMPLES

    n = max(2, min(int(np.ceil(duration / dt)) + 1, MAX_STEP_SAMPLES))
    times = np.linspace(0.0, duration, n)
    idx = np.clip(np.searchsorted(ts, times, side="right") - 1, 0, len(us) - 1)
    tau = times - ts[idx]
    u = us[idx]
    v = sd[idx] + tau * u
    v = np.maximum(v, 0.0)
    s = np.minimum(ss[idx] + tau * sd[idx] + 0.5 * tau**2 * u, ss[-1])
    q = path(s, 0)
    qs = path(s, 1)
    qss = path(s, 2)
    qd = qs * v[:, None]
    qdd = qss * (v**2)[:, None] + qs * u[:, None]
    try:
        qsss = path(s, 3)
        qddd = qsss * (v**3)[:, None] + 3.0 * qss * (v * u)[:, None]
    except Exception:  # noqa: BLE001 - a path that has no third derivative (toppra's spline)
        qddd = np.gradient(qdd, times, axis=0)
    # acceleration jumps at the interior grid points (u changes, qs stays)
    qs_grid = path(ss[1:-1], 1)
    jumps = np.abs(qs_grid * np.diff(us)[:, None]) if len(ss) > 2 else np.zeros((1, path.dof))
    peak_v = np.max(np.abs(qd), axis=0)
    peak_a = np.max(np.abs(qdd), axis=0)
    peak_j = np.max(np.abs(qddd), axis=0)
    v_ratio = float(np.max(peak_v / vlim))
    a_ratio = float(np.max(peak_a / alim))
    if check and (v_ratio > 1 + LIMIT_TOLERANCE or a_ratio > 1 + LIMIT_TOLERANCE):
        raise InfeasibleError(
            f"TOPP-RA result for the {name} exceeds its limits: velocity {v_ratio:.4f} x limit, "
            f"acceleration {a_ratio:.4f} x limit (tolerance {LIMIT_TOLERANCE})"
        )
    return ToppraResult(
        name=name,
        duration=duration,
        times=times,
        q=q,
        qd=qd,
        qdd=qdd,
        qddd=qddd,
        peak_velocity=peak_v,
        peak_acceleration=peak_a,
        peak_jerk=peak_j,
        max_acceleration_jump=float(np.max(jumps)) if jumps.size else 0.0,
        velocity_ratio=v_ratio,
        acceleration_ratio=a_ratio,
        gridpoints=ss,
        path_velocities=sd,
    )


def retime_ppoly(
    ppoly: PPoly,
    velocity: float | np.ndarray,
    acceleration: float | np.ndarray,
    **kwargs,
) -> ToppraResult:
    """Retime the path of a vector-valued PPoly (e.g. a planned 3-5-3 trajectory's ``to_ppoly()``).

    A PPoly whose end pieces are straight lines (any shared-duration 3-5-...-5-3 plan, or a
    2-waypoint quintic) is retimed through :class:`StraightenedEndsPath`; any other through
    :class:`PPolyPath`.

    Keyword arguments go to :func:`retime_path`; ``name`` defaults to ``"same_path"``.
    """
    kwargs.setdefault("name", "same_path")
    try:
        path: toppra.interpolator.AbstractGeometricPath = StraightenedEndsPath(ppoly)
    except InputError:
        path = PPolyPath(ppoly)
    return retime_path(path, velocity, acceleration, **kwargs)


def retime_spline(
    waypoints: np.ndarray,
    velocity: float | np.ndarray,
    acceleration: float | np.ndarray,
    *,
    ss_waypoints: np.ndarray | None = None,
    bc_type: str = "clamped",
    **kwargs,
) -> ToppraResult:
    """Retime a cubic spline through ``waypoints`` (``(m, dof)``, rad).

    ``ss_waypoints`` are the spline's path positions of the waypoints (default: ``0..1`` spaced
    by the cumulative joint-space distance); ``bc_type="clamped"`` gives zero path slope at both
    ends. Keyword arguments go to :func:`retime_path`; ``name`` defaults to ``"spline_path"``.
    """
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[0] < 2 or not np.all(np.isfinite(wp)):
        raise InputError(f"waypoints must be a finite (m >= 2, dof) array, got shape {wp.shape}")
    if ss_waypoints is None:
        seg = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        if np.any(seg < 1e-9):
            raise InputError("consecutive waypoints coincide; a spline path cannot be built")
        ss_waypoints = np.concatenate([[0.0], np.cumsum(seg)]) / np.sum(seg)
    path = toppra.SplineInterpolator(np.asarray(ss_waypoints, dtype=float), wp, bc_type=bc_type)
    kwargs.setdefault("name", "spline_path")
    return retime_path(path, velocity, acceleration, **kwargs)


# ------------------------------------------------------------------------------------------
# Torque limits (JointTorqueConstraint with Pinocchio's RNEA)
# ------------------------------------------------------------------------------------------
#: Grid sizes tried in turn for a torque-limited retiming (the first that passes the check).
DEFAULT_TORQUE_GRIDS = (1000, 1500, 800, 2000, 600)


@dataclass
class ToppraTorqueResult(ToppraResult):
    """A TOPP-RA retiming under joint torque limits, sampled (see :class:`ToppraResult`).

    Extra attributes
    ----------------
    tau: RNEA torques of the sampled motion ``(T, dof)`` (N m), recomputed from the samples
        (not the constraint's own numbers).
    torque_limits: ``(dof,)`` N m (symmetric).
    peak_torque: ``(dof,)`` max ``|tau|`` over the samples (N m).
    torque_ratio: max over joints and samples of ``|tau| / limit``.
    """

    tau: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))
    torque_limits: np.ndarray = field(default_factory=lambda: np.zeros(0))
    peak_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_ratio: float = 0.0

    def summary(self) -> dict:
        """JSON-friendly summary (SI units), with the torque figures."""
        out = super().summary()
        out.update(
            {
                "peak_torque_Nm": self.peak_torque.tolist(),
                "torque_limits_Nm": self.torque_limits.tolist(),
                "torque_ratio": float(self.torque_ratio),
            }
        )
        return out


def retime_path_torque(
    path: toppra.interpolator.AbstractGeometricPath,
    robot,
    torque: float | np.ndarray | None = None,
    velocity: float | np.ndarray | None = None,
    acceleration: float | np.ndarray | None = None,
    *,
    name: str = "path",
    n_grid: int | tuple[int, ...] = DEFAULT_TORQUE_GRIDS,
    dt: float = 5e-4,
    check: bool = True,
    discretization: str = "interpolation",
) -> ToppraTorqueResult:
    """Time-optimal retiming of ``path`` under joint torque (and velocity/acceleration) limits.

    The torque constraint is toppra's ``JointTorqueConstraint`` with the inverse dynamics of
    ``robot`` (Pinocchio RNEA, the same model as :meth:`Robot.inverse_dynamics`); no friction.
    The retimed motion is sampled every ``dt`` and its torques recomputed by RNEA from the
    samples: with ``check`` a grid whose sampled torques (or velocities, accelerations) exceed
    their limits by more than :data:`LIMIT_TOLERANCE` is replaced by the next grid, and
    :class:`InfeasibleError` is raised when none passes. (Measured: the ``"interpolation"``
    discretisation keeps the torques at the limits; ``"collocation"`` overshot by 41 % between
    grid points.)

    Parameters
    ----------
    path: a toppra path (``__call__(s, order)``, ``dof``, ``path_interval``).
    robot: a :class:`planner.kinematics.robot.Robot` with inertias, ``robot.nq == path.dof``.
    torque: symmetric torque limits (N m), scalar or ``(dof,)``; default ``robot.effort_limits``.
    velocity: joint velocity limits (rad/s); default ``robot.velocity_limits``.
    acceleration: joint acceleration limits (rad/s^2), or ``None`` for none.
    name, n_grid, check: as in :func:`retime_path`.
    dt: sample step of the returned arrays and of the torque check (s).
    discretization: ``"interpolation"`` or ``"collocation"`` (for the torque constraint).

    Returns
    -------
    ToppraTorqueResult.
    """
    import pinocchio as pin

    dof = int(path.dof)
    if robot.nq != dof:
        raise InputError(f"the path has {dof} joints, robot {robot.name!r} has {robot.nq}")
    robot.require_inertias("a torque-limited retiming")
    if torque is None:
        torque = robot.effort_limits
        if torque is None:
            raise InputError(
                f"robot {robot.name!r} has no effort limits; give the torque limits (N m)"
            )
    tlim = np.broadcast_to(np.asarray(torque, dtype=float), (dof,)).copy()
    if np.isnan(tlim).any() or np.any(tlim <= 0):
        raise InputError(f"torque limits must be > 0 for every joint (N m), got {tlim.tolist()}")
    tlim = np.where(np.isfinite(tlim), tlim, 1e12)
    vlim = _as_limits(robot.velocity_limits if velocity is None else velocity, dof, "velocity")
    alim = None if acceleration is None else _as_limits(acceleration, dof, "acceleration")
    schemes = {
        "interpolation": tconstraint.DiscretizationType.Interpolation,
        "collocation": tconstraint.DiscretizationType.Collocation,
    }
    if discretization not in schemes:
        raise InputError(f"discretization = {discretization!r}; expected one of {list(schemes)}")
    grids = (n_grid,) if isinstance(n_grid, int) else tuple(n_grid)
    if not grids or any(int(n) < 2 for n in grids):
        raise InputError(f"n_grid must be >= 2 grid points, got {n_grid}")

    model = robot.model
    data = model.createData()

    def inv_dyn(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return np.array(pin.rnea(model, data, q, qd, qdd))

    constraints = [
        tconstraint.JointVelocityConstraint(np.column_stack([-vlim, vlim])),
        tconstraint.JointTorqueConstraint(
            inv_dyn,
            np.column_stack([-tlim, tlim]),
            np.zeros(dof),
            discretization_scheme=schemes[discretization],
        ),
    ]
    if alim is not None:
        constraints.append(
            tconstraint.JointAccelerationConstraint(
                np.column_stack([-alim, alim]),
                discretization_scheme=tconstraint.DiscretizationType.Interpolation,
            )
        )
    a_check = alim if alim is not None else np.full(dof, np.inf)
    errors: list[str] = []
    for n in grids:
        grid = _grid(path, int(n))
        instance = talgo.TOPPRA(
            constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel"
        )
        traj = instance.compute_trajectory(0.0, 0.0)
        if traj is None:
            errors.append(f"grid {n}: toppra return code {instance.problem_data.return_code}")
            continue
        ss = np.asarray(instance.problem_data.gridpoints, dtype=float)
        sd = np.asarray(instance.problem_data.sd_vec, dtype=float)
        try:
            res = _sample(path, ss, sd, vlim, a_check, name=name, dt=dt, check=check)
        except InfeasibleError as exc:
            errors.append(f"grid {n}: {exc}")
            continue
        tau = robot.inverse_dynamics(res.q, res.qd, res.qdd)
        peak = np.abs(tau).max(axis=0)
        ratio = float(np.max(peak / tlim))
        if check and ratio > 1 + LIMIT_TOLERANCE:
            j = int(np.argmax(peak / tlim))
            errors.append(
                f"grid {n}: sampled torque of joint {j + 1} is {peak[j]:.4g} N m, "
                f"{ratio:.4f} x its limit {tlim[j]:.4g} N m"
            )
            continue
        fields = {k: getattr(res, k) for k in ToppraResult.__dataclass_fields__}
        return ToppraTorqueResult(
            **fields, tau=tau, torque_limits=tlim, peak_torque=peak, torque_ratio=ratio
        )
    raise InfeasibleError(
        f"TOPP-RA could not retime the {name} under torque limits: " + "; ".join(errors)
    )


def retime_ppoly_torque(
    ppoly: PPoly,
    robot,
    torque: float | np.ndarray | None = None,
    velocity: float | np.ndarray | None = None,
    acceleration: float | np.ndarray | None = None,
    **kwargs,
) -> ToppraTorqueResult:
    """:func:`retime_path_torque` of a vector-valued PPoly's path (as :func:`retime_ppoly`)."""
    kwargs.setdefault("name", "same_path")
    try:
        path: toppra.interpolator.AbstractGeometricPath = Straightened353Path(ppoly)
    except InputError:
        path = PPolyPath(ppoly)
    return retime_path_torque(path, robot, torque, velocity, acceleration, **kwargs)


__all__ += [
    "DEFAULT_TORQUE_GRIDS",
    "ToppraTorqueResult",
    "retime_path_torque",
    "retime_ppoly_torque",
]
