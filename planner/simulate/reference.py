"""Reference trajectories for the simulation: sampled arrays and trajectory.csv.

A reference is anything with ``duration`` (s) and ``evaluate(t, order) -> (T, n)`` (the
trajectory contract of docs/round2-contracts.md). Sampled values ``(t, q, qd, qdd)`` become a
:class:`SampledTrajectory`: on each sample interval the quintic that matches position,
velocity and acceleration at both ends (C2 everywhere, and exact for the 3-5-3 family when the
samples include its knots, because each of its pieces has degree <= 5).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import FileFormatError, InputError

__all__ = [
    "MAX_CSV_BYTES",
    "SampledTrajectory",
    "TrajectoryLike",
    "as_reference",
    "read_trajectory_samples",
]

#: Largest trajectory CSV read (bytes).
MAX_CSV_BYTES = 200_000_000


class TrajectoryLike(Protocol):
    """What the simulation needs of a trajectory."""

    @property
    def duration(self) -> float: ...  # noqa: D102

    def evaluate(self, t: ArrayLike, order: int = 0) -> NDArray[np.float64]: ...  # noqa: D102


class SampledTrajectory:
    """Piecewise-quintic (Hermite) trajectory through sampled positions, velocities, accelerations.

    Parameters
    ----------
    t: sample times (s), ``(T,)``, strictly increasing, ``T >= 2``; ``t[0]`` is time 0 of
        the reference (the simulation starts there).
    q, qd, qdd: ``(T, n)`` rad, rad/s, rad/s^2.

    Before ``t[0]`` and after ``t[-1]`` the joints hold their end positions (zero derivatives).
    """

    def __init__(self, t: ArrayLike, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> None:
        tt = np.asarray(t, dtype=float)
        arrays = [np.asarray(x, dtype=float) for x in (q, qd, qdd)]
        if tt.ndim != 1 or tt.size < 2:
            raise InputError(f"t must be a 1-D array of at least 2 times (s), got {tt.shape}")
        shape = arrays[0].shape
        if len(shape) != 2 or shape[0] != tt.size or any(a.shape != shape for a in arrays):
            raise InputError(
                f"q, qd, qdd must all have shape ({tt.size}, n), got {[a.shape for a in arrays]}"
            )
        if not (np.isfinite(tt).all() and all(np.isfinite(a).all() for a in arrays)):
            raise InputError("sampled reference contains NaN or infinite values")
        if np.any(np.diff(tt) <= 0):
            k = int(np.flatnonzero(np.diff(tt) <= 0)[0]) + 1
            raise InputError(f"t[{k}] = {tt[k]:g} s is not after t[{k - 1}] = {tt[k - 1]:g} s")
        self._t = tt - tt[0]
        self._q0, self._q1 = arrays[0][0].copy(), arrays[0][-1].copy()
        h = np.diff(self._t)[:, None]  # (T-1, 1)
        p0, p1 = arrays[0][:-1], arrays[0][1:]
        v0, v1 = h * arrays[1][:-1], h * arrays[1][1:]
        a0, a1 = h * h * arrays[2][:-1], h * h * arrays[2][1:]
        dp = p1 - p0
        c = np.empty((h.shape[0], 6, shape[1]))  # ascending powers of s = (t - t_i) / h_i
        c[:, 0] = p0
        c[:, 1] = v0
        c[:, 2] = 0.5 * a0
        c[:, 3] = 10 * dp - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
        c[:, 4] = -15 * dp + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
        c[:, 5] = 6 * dp - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
        self._c = c
        self._h = h[:, 0]

    @property
    def duration(self) -> float:
        """Total time (s)."""
        return float(self._t[-1])

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self._c.shape[2])

    def evaluate(self, t: ArrayLike, order: int = 0) -> NDArray[np.float64]:
        """Derivative ``order`` (0..3) at times ``t`` (s): ``(len(t), n)``."""
        if order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1 or not np.isfinite(tt).all():
            raise InputError("t must be a 1-D array of finite times (s)")
        i = np.clip(np.searchsorted(self._t, tt, side="right") - 1, 0, len(self._h) - 1)
        h = self._h[i]
        s = np.clip((tt - self._t[i]) / h, 0.0, 1.0)
        c = self._c[i]  # (T, 6, n)
        for _ in range(order):  # differentiate in s
            c = c[:, 1:] * np.arange(1, c.shape[1])[None, :, None]
        val = c[:, -1]
        for k in range(c.shape[1] - 2, -1, -1):
            val = val * s[:, None] + c[:, k]
        val = val / (h**order)[:, None]
        before, after = tt < 0.0, tt > self._t[-1]
        if order == 0:
            val[before] = self._q0
            val[after] = self._q1
        else:
            val[before | after] = 0.0
        return val


def as_reference(reference: Any, n: int) -> TrajectoryLike:
    """A trajectory object, or sampled ``(t, q, qd, qdd[, qddd])`` as a SampledTrajectory.

    Raises:
        InputError: neither form, or not ``n`` joints.
    """
    if hasattr(reference, "evaluate") and hasattr(reference, "duration"):
        traj = reference
    elif isinstance(reference, (tuple, list)) and len(reference) in (4, 5):
        traj = SampledTrajectory(*reference[:4])
    else:
        raise InputError(
            "reference must have evaluate(t, order) and duration, or be sampled arrays "
            f"(t, q, qd, qdd); got {type(reference).__name__}"
        )
    duration = float(traj.duration)
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"reference duration = {duration!r} s; expected > 0")
    q0 = np.asarray(traj.evaluate(np.array([0.0]), 0))
    if q0.shape != (1, n):
        raise InputError(f"the reference has {q0.shape[-1]} joints, the robot has {n} joints")
    return traj


def read_trajectory_samples(
    path: str | Path, nq: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Read ``t, q, qd, qdd`` from a trajectory CSV (header ``t,q1..qn,qd1..qdn,qdd1..qddn``,
    optionally followed by ``qddd1..qdddn``; s, rad, rad/s, rad/s^2).

    Returns:
        ``(t (T,), q, qd, qdd (T, n))``.

    Raises:
        FileFormatError: missing file, bad header, missing velocity/acceleration columns, a
            non-numeric or short row.
        InputError: wrong number of joints, NaN/inf, times not strictly increasing.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise FileFormatError(f"{p}: trajectory file not found") from None
    if p.is_dir():
        raise FileFormatError(f"{p}: is a folder, expected a trajectory CSV file")
    if size > MAX_CSV_BYTES:
        raise FileFormatError(f"{p}: {size} bytes, larger than {MAX_CSV_BYTES} bytes")
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            rows = [(i + 1, r) for i, r in enumerate(csv.reader(fh)) if any(c.strip() for c in r)]
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except csv.Error as exc:
        raise FileFormatError(f"{p}: not a valid CSV file: {exc}") from None
    if not rows:
        raise FileFormatError(f"{p}: empty file; expected a header 't,q1..qn,qd1..qdn,qdd1..qddn'")
    line0, header = rows[0]
    header = [h.strip() for h in header]
    header[0] = header[0].lstrip("#").strip()
    n = 0
    while n + 1 < len(header) and header[n + 1] == f"q{n + 1}":
        n += 1
    expect = ["t"] + [f"{k}{j}" for k in ("q", "qd", "qdd") for j in range(1, n + 1)]
    if n == 0 or header[: len(expect)] != expect:
        raise FileFormatError(
            f"{p}: line {line0}: header {','.join(header[:8])}...; expected "
            f"t,q1..qn,qd1..qdn,qdd1..qddn (positions, velocities and accelerations)"
        )
    if nq is not None and n != nq:
        raise InputError(f"{p}: {n} joint columns (q1..q{n}), but the robot has nq = {nq} joints")
    if len(rows) < 3:
        raise FileFormatError(f"{p}: fewer than 2 data rows after the header (file truncated?)")
    width = len(header)
    values = np.empty((len(rows) - 1, 1 + 3 * n))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) != width:
            raise FileFormatError(
                f"{p}: line {line} has {len(row)} fields; expected {width} as in the header"
            )
        try:
            values[k] = [float(v) for v in row[: 1 + 3 * n]]
        except ValueError:
            raise FileFormatError(f"{p}: line {line}: a value is not a number: {row}") from None
    if not np.isfinite(values).all():
        k = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise InputError(f"{p}: line {rows[k + 1][0]}: NaN or infinite value")
    t = values[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(
            f"{p}: line {rows[k + 1][0]}: t = {t[k]:g} s is not after t = {t[k - 1]:g} s; "
            "times must be strictly increasing"
        )
    q, qd, qdd = (values[:, 1 + i * n : 1 + (i + 1) * n] for i in range(3))
    return t, q.copy(), qd.copy(), qdd.copy()
