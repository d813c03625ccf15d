"""3-5-3 piecewise polynomials (paper Section 2.2, Eqs. 4-7, Appendix A).

A 3-5-3 trajectory of one joint through four waypoints ``x0, x1, x2, x3`` (rad) with segment
durations ``t1, t2, t3`` (s) is a cubic, a quintic and a cubic, each written in its own LOCAL time
``tau`` (every piece starts at ``tau = 0``). The 14 conditions are: rest (velocity and acceleration
zero) at both ends, the four waypoints hit (two conditions at each inner knot, one from each
side) and velocity and acceleration continuous at the two inner knots.

The first cubic is fully fixed by its own four conditions, ``q(tau) = x0 + (x1 - x0) (tau/t1)^3``,
and the last one likewise, mirrored: ``q(tau) = x3 - (x3 - x2) ((t3 - tau)/t3)^3``. The quintic
is then the Hermite quintic that takes the cubics' end velocity and acceleration at its ends.
:func:`coefficients` builds all three pieces in closed form, vectorised (the hot path);
:func:`solve_353_linear` solves the paper's 14 x 14 system and is kept as the reference.

Note (erratum of the paper): the jerk of these trajectories is NOT zero at the boundaries; at
``t = 0`` it is ``6 (x1 - x0) / t1^3`` and at the end ``6 (x3 - x2) / t3^3``.

Coefficient arrays have shape ``(..., 3, 6)``: piece (cubic, quintic, cubic), then ascending
powers of the local time (the cubics have zeros in the two highest slots).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PPoly

from planner.errors import InputError
from planner.trajectory.samples import Samples, sample_times

__all__ = [
    "coefficients",
    "quintic_normalized",
    "solve_353_linear",
    "Trajectory353",
    "validate_waypoints",
    "validate_durations",
]


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------



def validate_waypoints(waypoints: ArrayLike, name: str = "waypoints") -> NDArray[np.float64]:
    """Return ``waypoints`` as a float array of shape ``(4,)`` or ``(4, n)`` (rad).

    Raises :class:`planner.errors.InputError` for a wrong shape or non-finite entries.
    """
    w = np.asarray(waypoints, dtype=float)
    if w.ndim not in (1, 2) or w.shape[0] != 4 or (w.ndim == 2 and w.shape[1] < 1):
        raise InputError(
            f"{name} must have shape (4,) or (4, n) (4 points x n joints, rad), got shape {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        bad = w[~np.isfinite(w)][0]
        raise InputError(f"{name} must be finite, got {bad!r} in {w.tolist()}")
    return w


def validate_durations(durations: ArrayLike, name: str = "durations") -> NDArray[np.float64]:
    """Return ``durations`` (s) as a float array whose last axis has length 3.

    Every entry must be finite and > 0; raises :class:`planner.errors.InputError` otherwise.
    """
    d = np.asarray(durations, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise InputError(
            f"{name} must have a last axis of length 3 (t1, t2, t3 in s), got shape {d.shape}"
        )
    ok = np.isfinite(d) & (d > 0)
    if not np.all(ok):
        bad = d[~ok].ravel()[0]
        raise InputError(
            f"{name} must be finite and > 0 s, got {bad!r}"
            + (f" in {d.tolist()}" if d.size <= 30 else "")
        )
    return d


# --------------------------------------------------------------------------------------------
# Closed form (hot path)
# --------------------------------------------------------------------------------------------


def quintic_normalized(
    x: NDArray[np.float64], t1: ArrayLike, t2: ArrayLike, t3: ArrayLike
) -> tuple[NDArray[np.float64], ...]:
    """Coefficients ``b0..b5`` of the middle quintic in NORMALISED time ``s = tau / t2``.

    ``x`` has shape ``(..., 4)`` (waypoints along the last axis, rad); ``t1, t2, t3`` (s)
    broadcast against ``x[..., 0]``. The quintic is ``p(s) = sum_k b_k s^k`` on ``[0, 1]`` and the
    joint angle is ``q(tau) = p(tau / t2)``; derivatives are ``q^(k) = p^(k)(s) / t2^k``.
    With ``V0, A0`` (``V1, A1``) the first cubic's end (last cubic's start) velocity and
    acceleration scaled to normalised time, the Hermite quintic is::

        b0 = x1, b1 = V0, b2 = A0 / 2,
        b3 =  10 D - 6 V0 - 4 V1 - 1.5 A0 + 0.5 A1,
        b4 = -15 D + 8 V0 + 7 V1 + 1.5 A0 -     A1,
        b5 =   6 D - 3 V0 - 3 V1 - 0.5 A0 + 0.5 A1,   D = x2 - x1.
    """
    x0, x1, x2, x3 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    d1 = x1 - x0
    d3 = x3 - x2
    dd = x2 - x1
    r1 = t2 / t1
    r3 = t2 / t3
    v0 = 3.0 * d1 * r1
    a0 = 6.0 * d1 * r1 * r1
    v1 = 3.0 * d3 * r3
    a1 = -6.0 * d3 * r3 * r3
    b0 = x1 + 0.0 * r1
    b1 = v0
    b2 = 0.5 * a0
    b3 = 10.0 * dd - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1
    b4 = -15.0 * dd + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1
    b5 = 6.0 * dd - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1
    return b0, b1, b2, b3, b4, b5


def coefficients(waypoints: ArrayLike, durations: ArrayLike) -> NDArray[np.float64]:
    """Closed-form 3-5-3 coefficients, broadcast over any leading axes.

    Parameters
    ----------
    waypoints:
        ``(..., 4)`` joint values at the four points (rad), e.g. ``(n, 4)`` for n joints.
    durations:
        ``(..., 3)`` segment durations ``t1, t2, t3`` (s), e.g. ``(m, 1, 3)`` for a batch of m
        triples shared by all joints. Not validated here (hot path); see
        :func:`validate_durations`.

    Returns
    -------
    ``(..., 3, 6)`` coefficients: piece (cubic, quintic, cubic), ascending powers of the local
    time ``tau`` (s) of that piece; the cubics' two highest slots are zero.
    """
    x = np.asarray(waypoints, dtype=float)
    t = np.asarray(durations, dtype=float)
    t1, t2, t3 = t[..., 0], t[..., 1], t[..., 2]
    shape = np.broadcast_shapes(x.shape[:-1], t.shape[:-1])
    out = np.zeros((*shape, 3, 6))
    x0, x1, x2, x3 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    # first cubic: x0 + d1 (tau/t1)^3
    out[..., 0, 0] = x0
    out[..., 0, 3] = (x1 - x0) / t1**3
    # last cubic: x3 - d3 ((t3 - tau)/t3)^3 = x2 + 3 d3 tau/t3 - 3 d3 tau^2/t3^2 + d3 tau^3/t3^3
    d3 = x3 - x2
    out[..., 2, 0] = x2
    out[..., 2, 1] = 3.0 * d3 / t3
    out[..., 2, 2] = -3.0 * d3 / t3**2
    out[..., 2, 3] = d3 / t3**3
    b = quintic_normalized(x, t1, t2, t3)
    for k in range(6):
        out[..., 1, k] = b[k] / t2**k
    return out


# --------------------------------------------------------------------------------------------
# The paper's 14 x 14 linear system (reference)
# --------------------------------------------------------------------------------------------


def linear_system_353(
    waypoints: ArrayLike, durations: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The 14 x 14 system ``A a = theta`` of Eqs. 5-7 (Appendix A), with the typos fixed.

    Unknowns ``a`` (ascending, local time per piece):
    ``[a10, a11, a12, a13, a20, ..., a25, a30, a31, a32, a33]``. Rows: ``q1(0) = x0``,
    ``q1'(0) = 0``, ``q1''(0) = 0``, ``q1(t1) = x1``, ``q2(0) = x1``, ``q1'(t1) = q2'(0)``,
    ``q1''(t1) = q2''(0)``, ``q2(t2) = x2``, ``q3(0) = x2``, ``q2'(t2) = q3'(0)``,
    ``q2''(t2) = q3''(0)``, ``q3(t3) = x3``, ``q3'(t3) = 0``, ``q3''(t3) = 0``.

    The paper prints the same matrix with descending powers but misplaces entries in rows 1-6
    and gives a 13-entry right-hand side (Eq. 6) for 14 unknowns; this is the consistent form.

    Parameters: ``waypoints`` ``(4,)`` (rad), ``durations`` ``(3,)`` (s).
    Returns ``(A (14, 14), theta (14,))``.
    """
    x = validate_waypoints(waypoints)
    if x.ndim != 1:
        raise InputError(f"waypoints must have shape (4,) for one joint, got shape {x.shape}")
    t1, t2, t3 = validate_durations(durations).reshape(3)
    a = np.zeros((14, 14))
    th = np.zeros(14)

    def row_pos(t: float) -> list[float]:
        return [t**k for k in range(6)]

    def row_vel(t: float) -> list[float]:
        return [k * t ** (k - 1) if k >= 1 else 0.0 for k in range(6)]

    def row_acc(t: float) -> list[float]:
        return [k * (k - 1) * t ** (k - 2) if k >= 2 else 0.0 for k in range(6)]

    c1, c2, c3 = slice(0, 4), slice(4, 10), slice(10, 14)
    a[0, c1] = row_pos(0.0)[:4]
    th[0] = x[0]
    a[1, c1] = row_vel(0.0)[:4]
    a[2, c1] = row_acc(0.0)[:4]
    a[3, c1] = row_pos(t1)[:4]
    th[3] = x[1]
    a[4, c2] = row_pos(0.0)
    th[4] = x[1]
    a[5, c1] = row_vel(t1)[:4]
    a[5, c2] = -np.asarray(row_vel(0.0))
    a[6, c1] = row_acc(t1)[:4]
    a[6, c2] = -np.asarray(row_acc(0.0))
    a[7, c2] = row_pos(t2)
    th[7] = x[2]
    a[8, c3] = row_pos(0.0)[:4]
    th[8] = x[2]
    a[9, c2] = row_vel(t2)
    a[9, c3] = -np.asarray(row_vel(0.0)[:4])
    a[10, c2] = row_acc(t2)
    a[10, c3] = -np.asarray(row_acc(0.0)[:4])
    a[11, c3] = row_pos(t3)[:4]
    th[11] = x[3]
    a[12, c3] = row_vel(t3)[:4]
    a[13, c3] = row_acc(t3)[:4]
    return a, th


def solve_353_linear(waypoints: ArrayLike, durations: ArrayLike) -> NDArray[np.float64]:
    """Reference solution of the 14 x 14 system (Eq. 7, ``a = A^-1 theta``) for one joint.

    Parameters: ``waypoints`` ``(4,)`` (rad), ``durations`` ``(3,)`` (s).
    Returns ``(3, 6)`` coefficients in the layout of :func:`coefficients`.
    """
    a, th = linear_system_353(waypoints, durations)
    sol = np.linalg.solve(a, th)
    out = np.zeros((3, 6))
    out[0, :4] = sol[0:4]
    out[1, :] = sol[4:10]
    out[2, :4] = sol[10:14]
    return out


# --------------------------------------------------------------------------------------------
# Polynomial helpers
# --------------------------------------------------------------------------------------------

_FACT = np.array([math.factorial(k) for k in range(6)], dtype=float)


def _deriv_coeffs(c: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Ascending coefficients ``(..., 6)`` -> ascending coefficients of the ``order``-th
    derivative, still padded to length 6."""
    if order == 0:
        return c
    out = np.zeros_like(c)
    for k in range(order, 6):
        out[..., k - order] = c[..., k] * (_FACT[k] / _FACT[k - order])
    return out


def _horner(c: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """Evaluate ascending coefficients ``(..., 6)`` at ``tau`` (broadcast with ``c[..., 0]``)."""
    r = c[..., 5] * np.ones_like(tau)
    for k in range(4, -1, -1):
        r = r * tau + c[..., k]
    return r


def _taylor_shift(c: NDArray[np.float64], tau0: NDArray[np.float64]) -> NDArray[np.float64]:
    """Re-expand ascending coefficients ``(..., 6)`` about ``tau0``: ``p(tau0 + u)`` in ``u``."""
    out = np.empty_like(c)
    for k in range(6):
        out[..., k] = _horner(_deriv_coeffs(c, k), tau0) / _FACT[k]
    return out


# --------------------------------------------------------------------------------------------
# Trajectory object
# --------------------------------------------------------------------------------------------


class Trajectory353:
    """A 3-5-3 joint trajectory of ``n`` joints in global time.

    Parameters
    ----------
    waypoints:
        ``(4, n)`` joint values at the four points (rad); rows are points, as in the paper's
        Table 8. ``(4,)`` is accepted for a single joint.
    durations:
        ``(3,)`` segment durations shared by all joints (s), or ``(n, 3)`` one triple per joint.

    With per-joint durations every joint has its own knots and its own total time; the
    trajectory's :attr:`duration` is the LONGEST total, and a joint that finishes earlier holds
    its final value (zero velocity, acceleration and jerk) until then.

    Note: the jerk is not zero at the ends (``6 (x1 - x0) / t1^3`` at ``t = 0``), contrary to a
    claim of the paper.
    """

    def __init__(self, waypoints: ArrayLike, durations: ArrayLike) -> None:
        w = validate_waypoints(waypoints)
        if w.ndim == 1:
            w = w[:, None]
        self._waypoints = w
        n = w.shape[1]
        d = validate_durations(durations)
        if d.shape == (3,):
            self._shared = True
            d = np.broadcast_to(d, (n, 3)).copy()
        elif d.shape == (n, 3):
            self._shared = False
            d = d.copy()
        else:
            raise InputError(
                f"durations must have shape (3,) (shared) or ({n}, 3) (per joint, s), got shape "
                f"{d.shape}"
            )
        self._durations = d
        self._coeffs = coefficients(w.T, d)  # (n, 3, 6)
        starts = np.concatenate([np.zeros((n, 1)), np.cumsum(d, axis=1)], axis=1)  # (n, 4)
        self._knots = starts

    # ---- properties -----------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return self._waypoints.shape[1]

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints (4)."""
        return 4

    @property
    def waypoints(self) -> NDArray[np.float64]:
        """``(4, n)`` waypoints (rad)."""
        return self._waypoints.copy()

    @property
    def shared(self) -> bool:
        """True when all joints share one duration triple."""
        return self._shared

    @property
    def durations(self) -> NDArray[np.float64]:
        """``(n, 3)`` segment durations of every joint (s) (identical rows when shared)."""
        return self._durations.copy()

    @property
    def segment_durations(self) -> NDArray[np.float64]:
        """Segment durations (s), the :class:`planner.trajectory.protocols.Trajectory` name:
        ``(3,)`` when shared, ``(n, 3)`` per joint (:attr:`durations` keeps its ``(n, 3)``)."""
        return self._durations[0].copy() if self._shared else self._durations.copy()

    @property
    def joint_durations(self) -> NDArray[np.float64]:
        """``(n,)`` total time of every joint (s)."""
        return self._knots[:, 3].copy()

    @property
    def duration(self) -> float:
        """Total time of the motion (s): the longest joint total (all equal when shared)."""
        return float(self._knots[:, 3].max())

    @property
    def knots(self) -> NDArray[np.float64]:
        """Knot times (s): ``(4,)`` ``[0, t1, t1 + t2, T]`` when shared, ``(n, 4)`` per joint."""
        return self._knots[0].copy() if self._shared else self._knots.copy()

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """``(n, 3, 6)`` coefficients, ascending powers of each piece's local time."""
        return self._coeffs.copy()

    # ---- evaluation -----------------------------------------------------------------------
    def evaluate(self, t: ArrayLike, order: int = 0) -> NDArray[np.float64]:
        """Joint values or derivatives at global times ``t`` (s).

        ``order``: 0 position (rad), 1 velocity (rad/s), 2 acceleration (rad/s^2),
        3 jerk (rad/s^3). Returns ``(len(t), n)``. Before 0 and after a joint's end the joint
        holds its start / final value and all derivatives are zero. Jerk is discontinuous at
        the knots; at a knot the right-hand piece is used (the left one at the very end).
        """
        if order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1:
            raise InputError(f"t must be a 1-D array of times (s), got shape {tt.shape}")
        if not np.all(np.isfinite(tt)):
            raise InputError("t must be finite (s)")
        tcol = tt[:, None]  # (T, 1)
        kn = self._knots  # (n, 4)
        # piece index per (time, joint): 0, 1, 2
        idx = (tcol >= kn[None, :, 1]).astype(int) + (tcol >= kn[None, :, 2]).astype(int)
        jj = np.arange(self.n_joints)[None, :]
        tau = tcol - kn[jj, idx]
        c = _deriv_coeffs(self._coeffs, order)  # (n, 3, 6)
        cj = c[jj, idx]  # (T, n, 6)
        seg_len = self._durations[jj, idx]  # (T, n)
        tau_c = np.clip(tau, 0.0, seg_len)
        val = _horner(cj, tau_c)
        before = tcol < 0.0
        after = tcol > kn[None, :, 3]
        if order == 0:
            val = np.where(before, self._waypoints[0][None, :], val)
            val = np.where(after, self._waypoints[3][None, :], val)
        else:
            val = np.where(before | after, 0.0, val)
        return val

    def sample(self, dt: float = 0.01) -> Samples:
        """Sample on a grid with step <= ``dt`` (s) that contains every knot.

        Returns :class:`planner.trajectory.samples.Samples` ``(t (T,), q, qd, qdd, qddd)``
        (a named tuple: unpacks as before), each of the last four ``(T, n)``.
        """
        times = sample_times(self._knots, dt)
        return Samples(
            times,
            self.evaluate(times, 0),
            self.evaluate(times, 1),
            self.evaluate(times, 2),
            self.evaluate(times, 3),
        )

    def to_ppoly(self) -> PPoly:
        """The trajectory as a :class:`scipy.interpolate.PPoly` in global time (s).

        Breakpoints are the union of all joints' knots (for shared durations simply
        ``[0, t1, t1 + t2, T]``); the values are ``(n,)`` per time. Per-joint durations are
        supported: each joint's pieces are re-expanded about the union breakpoints, and a joint
        that has finished holds its final value. Use it on ``[0, duration]`` only (outside, the
        end pieces are extrapolated).
        """
        bps = np.unique(self._knots.ravel())
        n = self.n_joints
        starts = bps[:-1]
        mids = 0.5 * (bps[:-1] + bps[1:])
        c = np.zeros((6, len(starts), n))
        for j in range(n):
            kn = self._knots[j]
            for i, (s0, mid) in enumerate(zip(starts, mids, strict=True)):
                if mid > kn[3]:
                    c[5, i, j] = self._waypoints[3, j]
                    continue
                p = int(mid >= kn[1]) + int(mid >= kn[2])
                shifted = _taylor_shift(self._coeffs[j, p], np.asarray(s0 - kn[p]))
                c[:, i, j] = shifted[::-1]
        return PPoly(c, bps)

    def peaks(self):  # -> planner.trajectory.peaks.Peaks
        """Exact per-joint peaks over the whole motion (see :func:`limits.compute_peaks`).

        Returns a :class:`planner.trajectory.peaks.Peaks` with ``(n,)`` arrays ``q_min``,
        ``q_max`` (rad), ``qd`` (rad/s), ``qdd`` (rad/s^2), ``qddd`` (rad/s^3) of absolute values.
        """
        from planner.trajectory.piecewise import compute_peaks

        p = compute_peaks(self._waypoints, self._durations[None, :, :])
        return p.squeeze_batch()

    def __repr__(self) -> str:
        kind = "shared" if self._shared else "per-joint"
        return f"Trajectory353(n={self.n_joints}, {kind} durations, duration={self.duration:.6g} s)"
