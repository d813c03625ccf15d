"""The N-waypoint polynomial family: 3-5-...-5-3 (N >= 4), 4-4 (N = 3), one quintic (N = 2).

One joint passes through ``N >= 2`` waypoints ``x_0 .. x_{N-1}`` (rad) with segment durations
``d_1 .. d_{N-1} > 0`` (s), at rest (velocity and acceleration zero) at both ends, every
waypoint hit at its knot. Each piece is written in its own LOCAL time ``tau in [0, d_p]``;
coefficient arrays are ``(..., N-1, 6)``: piece, then ascending powers of ``tau`` (lower-degree
pieces have zeros in the top slots). All joints of a trajectory share the knot times (or have
their own, per joint).

* ``N >= 4``: a cubic, ``N - 3`` quintics, a cubic. Position, velocity and acceleration are
  continuous at every inner knot, jerk and snap at each knot joining two quintics: a square
  system of ``8 + 6 (N - 3)`` conditions (:func:`linear_system`). For ``N = 4`` it is the
  paper's 3-5-3 (:mod:`planner.trajectory.poly353`).
* ``N = 3``: two quartics (4-4), the same end and continuity conditions (10 x 10).
* ``N = 2``: the rest-to-rest quintic ``x0 + (x1 - x0) (10 s^3 - 15 s^4 + 6 s^5)``, ``s = tau/d``.

How it is solved (:func:`coefficients`, the hot path; see docs/method.md):

1. The first cubic is fixed by its own four conditions, ``x0 + (x1 - x0) (tau / d1)^3``; it
   ends at knot 1 with velocity ``3 D1 / d1`` and acceleration ``6 D1 / d1^2`` (``D_p`` the
   step of segment p). The last cubic likewise, mirrored: at knot ``N - 2`` velocity
   ``3 D_{N-1} / d_{N-1}``, acceleration ``-6 D_{N-1} / d_{N-1}^2``.
2. Each quintic is the Hermite quintic between its two knot states ``(x, v, a)``.
3. The unknowns are the velocity and acceleration ``z_i = (v_i, a_i)`` at the ``N - 4`` knots
   ``i = 2 .. N-3`` that join two quintics. Snap and jerk continuity there read
   ``L_i z_{i-1} + D_i z_i + U_i z_{i+1} = r_i`` with 2 x 2 blocks: a block-tridiagonal system,
   symmetric positive definite (it is, up to a factor 2, the Hessian of the integrated squared
   jerk in these unknowns: the family is the minimum-jerk interpolant of its shape). It is
   solved by block elimination (block Cholesky / Thomas), vectorised over any batch of
   candidates and joints: ``O(N)`` work, ~30 array operations per knot.

The dense system (:func:`linear_system`, :func:`solve_linear`) is kept as the test oracle.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PPoly
from scipy.linalg import solveh_banded

from planner.errors import InputError
from planner.trajectory.peaks import (
    _PRUNE_MARGIN,
    QUANTITIES,
    Peaks,
    _cubic_candidates,
    _halves_hull,
    _halves_upper,
    _quintic_pruned,
    _quintic_qd_exact,
    _quintic_qdd_exact,
    _range_bracketed,
    check_which,
    peaks_353,
    piece_peaks,
)
from planner.trajectory.samples import MAX_SAMPLES, PieceSamples, Samples, sample_times

__all__ = [
    "MAX_SAMPLES",
    "family_name",
    "piece_degrees",
    "coefficients",
    "linear_system",
    "solve_linear",
    "compute_peaks",
    "scale_factors",
    "sample_pieces",
    "validate_waypoints",
    "validate_durations",
    "PolyTrajectory",
]

_Arr = NDArray[np.float64]


#: Largest number of (candidate, joint, piece) triples :func:`compute_peaks` builds at once.
_PEAK_CHUNK = 65_536


# --------------------------------------------------------------------------------------------
# The family's shape
# --------------------------------------------------------------------------------------------


def _check_count(n_waypoints: int) -> int:
    if isinstance(n_waypoints, bool) or int(n_waypoints) != n_waypoints or n_waypoints < 2:
        raise InputError(
            f"the number of waypoints must be an integer >= 2 (a trajectory needs a start and "
            f"an end point), got {n_waypoints!r}"
        )
    return int(n_waypoints)


def piece_degrees(n_waypoints: int) -> tuple[int, ...]:
    """Degrees of the ``N - 1`` pieces: ``(5,)``, ``(4, 4)``, ``(3, 5, 3)``, ``(3, 5, 5, 3)``..."""
    n_w = _check_count(n_waypoints)
    if n_w == 2:
        return (5,)
    if n_w == 3:
        return (4, 4)
    return (3,) + (5,) * (n_w - 3) + (3,)


def family_name(n_waypoints: int) -> str:
    """Name of the family for ``N`` waypoints.

    ``"quintic"`` (N = 2), ``"4-4"`` (3), ``"3-5-3"`` (4), ``"3-5-5-3"`` (5), and for
    ``N >= 6`` the count of quintics: ``"3-5x3-3"`` (6), ``"3-5x4-3"`` (7), ...
    """
    n_w = _check_count(n_waypoints)
    if n_w == 2:
        return "quintic"
    if n_w == 3:
        return "4-4"
    k = n_w - 3
    return "-".join(["3"] + ["5"] * k + ["3"]) if k <= 2 else f"3-5x{k}-3"


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _row_lengths(rows) -> list[int | None] | None:
    """Lengths of the rows of a nested sequence (None for a scalar row), or None."""
    try:
        seq = list(rows)
    except TypeError:
        return None
    out: list[int | None] = []
    for r in seq:
        try:
            out.append(len(r))
        except TypeError:
            out.append(None)
    return out


def validate_waypoints(waypoints: ArrayLike, name: str = "waypoints") -> _Arr:
    """Return ``waypoints`` as a float array of shape ``(N, n)`` (rad): ``N >= 2`` points
    (rows) of ``n >= 1`` joints (columns), all finite; a ``(N,)`` array is one joint.

    Raises :class:`planner.errors.InputError` naming the bad value otherwise (a ragged row, a
    wrong number of dimensions, fewer than 2 points, NaN or inf).
    """
    try:
        w = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        lengths = _row_lengths(waypoints)
        if lengths and lengths[0] is not None:
            first = lengths[0]
            i = next((i for i, k in enumerate(lengths) if k != first), None)
            if i is not None:
                got = "a single value" if lengths[i] is None else f"{lengths[i]} values"
                raise InputError(
                    f"{name} row {i} has {got}, expected {first} (one per joint, like row 0)"
                ) from None
        raise InputError(
            f"{name} must be an (N, n) array of numbers (N points x n joints, rad), got "
            f"{waypoints!r:.80}"
        ) from None
    if w.ndim == 1:
        w = w[:, None]
    if w.ndim != 2:
        raise InputError(
            f"{name} must be a 2-D array (N points x n joints, rad), got shape {w.shape}"
        )
    if w.shape[0] < 2:
        raise InputError(
            f"{name} must have at least 2 rows (points: a start and an end, N x n joints, rad), "
            f"got {w.shape[0]}"
        )
    if w.shape[1] < 1:
        raise InputError(f"{name} must have at least 1 column (joint), got shape {w.shape}")
    finite = np.isfinite(w)
    if not finite.all():
        i, j = (int(v[0]) for v in np.nonzero(~finite))
        raise InputError(
            f"{name} must be finite (rad), got {float(w[i, j])!r} at row {i} (point), "
            f"column {j} (joint)"
        )
    return w


def validate_durations(durations: ArrayLike, n_segments: int, name: str = "durations") -> _Arr:
    """Return ``durations`` (s) as a float array whose last axis has ``n_segments`` entries
    (one per segment between ``n_segments + 1`` waypoints), every entry finite and > 0.

    Raises :class:`planner.errors.InputError` naming the bad value otherwise.
    """
    try:
        d = np.asarray(durations, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be an array of numbers (s) with {n_segments} entries on its last "
            f"axis, got {durations!r:.80}"
        ) from None
    if d.ndim < 1 or d.shape[-1] != n_segments:
        got = f"shape {d.shape}" if d.ndim != 1 else f"{d.shape[0]} entries"
        raise InputError(
            f"{name} must have {n_segments} entries on its last axis (one per segment between "
            f"{n_segments + 1} waypoints, s), got {got}"
        )
    ok = np.isfinite(d) & (d > 0)
    if not ok.all():
        where = tuple(int(v[0]) for v in np.nonzero(~ok))
        bad = float(d[where])
        raise InputError(
            f"{name} must be finite and > 0 s, got {bad!r} (segment {where[-1] + 1} of "
            f"{n_segments}" + (f", at index {where}" if d.ndim > 1 else "") + ")"
        )
    return d


# --------------------------------------------------------------------------------------------
# Coefficients (hot path)
# --------------------------------------------------------------------------------------------


def _hermite(p0, v0, a0, p1, v1, a1, h):
    """Local-time coefficients ``c3, c4, c5`` of the quintic from ``(p0, v0, a0)`` at 0 to
    ``(p1, v1, a1)`` at ``h`` (``c0 = p0``, ``c1 = v0``, ``c2 = a0 / 2``)."""
    dd = p1 - p0
    ih = 1.0 / h
    ih2 = ih * ih
    ih3 = ih2 * ih
    c3 = (10.0 * dd * ih - (6.0 * v0 + 4.0 * v1)) * ih2 - (1.5 * a0 - 0.5 * a1) * ih
    c4 = (-15.0 * dd * ih + (8.0 * v0 + 7.0 * v1)) * ih3 + (1.5 * a0 - a1) * ih2
    c5 = (6.0 * dd * ih - 3.0 * (v0 + v1)) * ih3 * ih - 0.5 * (a0 - a1) * ih3
    return c3, c4, c5


def _knot_states(
    dx: _Arr, ds: _Arr, v_first: _Arr, a_first: _Arr, v_last: _Arr, a_last: _Arr
) -> tuple[_Arr, _Arr]:
    """Velocity and acceleration ``(K, R, B)`` at the ``K = N - 4`` quintic-quintic knots.

    ``ds`` ``(P, 1, B)`` durations (s) of B candidates (``P = N - 1``), ``dx`` ``(P, R, B)``
    segment steps (rad) of R right-hand sides per candidate (e.g. the joints sharing those
    durations); ``(v_first, a_first)`` ``(R, B)`` the state at knot 1, ``(v_last, a_last)`` at
    knot ``N - 2``.

    Per knot ``i`` two rows, minus the snap jump and the jerk jump, in the unknowns
    ``(v_i, a_i)``: a symmetric positive definite block-tridiagonal matrix with 2 x 2 blocks,
    i.e. a band matrix with 3 sub-diagonals, which depends on the durations only. The B
    matrices are stacked into ONE band matrix of order ``2 K B`` (a block diagonal of band
    matrices is a band matrix) and factored once by a banded Cholesky, then solved for the R
    right-hand sides (LAPACK ``pbsv`` via :func:`scipy.linalg.solveh_banded`): ``O(K B (1 + R))``
    work and no Python loop over knots, candidates or joints. A candidate with a non-finite or
    non-positive duration gets NaN states (the others are unaffected).
    """
    n_p, _, b_n = ds.shape
    r_n = dx.shape[1]
    k_n = n_p - 3
    d2 = ds[:, 0, :]  # (P, B)
    good = np.all(np.isfinite(d2) & (d2 > 0.0), axis=0)
    if not good.all():
        d2 = np.where(good, d2, 1.0)
    i1 = 1.0 / d2
    i2 = i1 * i1
    i3 = i2 * i1
    i4 = i2 * i2
    # knot i = k + 2 (k = 0 .. K-1) joins quintic pieces k + 1 (left) and k + 2 (right);
    # piece p couples its left knot's rows to its right knot's unknowns (v, a) through
    # U_p = [[168 / h^3, -24 / h^2], [24 / h^2, -3 / h]], and the right knot's rows to the
    # left knot's unknowns through U_p^T
    lo, hi = slice(1, n_p - 2), slice(2, n_p - 1)
    nx = slice(2, n_p - 2)  # piece k + 2 for k = 0 .. K-2 (couples knot k to knot k + 1)
    ab = np.zeros((4, b_n, k_n, 2))  # lower band form: ab[i - j, j] = A[i, j]
    ab[0, :, :, 0] = (192.0 * (i3[lo] + i3[hi])).T  # A[v_k, v_k]
    ab[0, :, :, 1] = (9.0 * (i1[lo] + i1[hi])).T  # A[a_k, a_k]
    ab[1, :, :, 0] = (36.0 * (i2[hi] - i2[lo])).T  # A[a_k, v_k]
    ab[1, :, :-1, 1] = (24.0 * i2[nx]).T  # A[v_{k+1}, a_k] = U[1, 0]
    ab[2, :, :-1, 0] = (168.0 * i3[nx]).T  # A[v_{k+1}, v_k] = U[0, 0]
    ab[2, :, :-1, 1] = (-3.0 * i1[nx]).T  # A[a_{k+1}, a_k] = U[1, 1]
    ab[3, :, :-1, 0] = (-24.0 * i2[nx]).T  # A[a_{k+1}, v_k] = U[0, 1]
    j1, j2, j3, j4 = (v[:, None, :] for v in (i1, i2, i3, i4))  # (P, 1, B)
    rhs = np.empty((k_n, 2, r_n, b_n))
    rhs[:, 0] = 360.0 * (dx[lo] * j4[lo] + dx[hi] * j4[hi])
    rhs[:, 1] = 60.0 * (dx[hi] * j3[hi] - dx[lo] * j3[lo])
    # the known states at knots 1 and N-2 move to the right-hand side
    rhs[0, 0] -= 168.0 * j3[1] * v_first + 24.0 * j2[1] * a_first
    rhs[0, 1] -= -24.0 * j2[1] * v_first - 3.0 * j1[1] * a_first
    e = n_p - 2
    rhs[-1, 0] -= 168.0 * j3[e] * v_last - 24.0 * j2[e] * a_last
    rhs[-1, 1] -= 24.0 * j2[e] * v_last - 3.0 * j1[e] * a_last
    band = ab.reshape(4, b_n * 2 * k_n)
    vec = rhs.transpose(3, 0, 1, 2).reshape(b_n * 2 * k_n, r_n)
    try:  # (band is kept intact for the fallback: no overwrite_ab)
        z = solveh_banded(band, vec, lower=True, overwrite_b=True, check_finite=False)
    except np.linalg.LinAlgError:  # pragma: no cover - needs a numerically singular candidate
        z = _solve_one_by_one(band, rhs.transpose(3, 0, 1, 2).reshape(vec.shape), b_n)
    z = z.reshape(b_n, k_n, 2, r_n)
    v = z[:, :, 0, :].transpose(1, 2, 0)  # (K, R, B)
    a = z[:, :, 1, :].transpose(1, 2, 0)
    if not good.all():
        v = np.where(good, v, np.nan)
        a = np.where(good, a, np.nan)
    return v, a


def _solve_one_by_one(band: _Arr, vec: _Arr, b_n: int) -> _Arr:
    """Fallback of :func:`_knot_states`: each candidate's band system alone, NaN where its
    Cholesky factorisation fails (a matrix not numerically positive definite). ``band``
    ``(4, B S)`` lower band form of B systems of order S, ``vec`` ``(B S, R)``."""
    size = vec.shape[0] // b_n
    out = np.full(vec.shape, np.nan)
    for b in range(b_n):
        sl = slice(b * size, (b + 1) * size)
        try:
            out[sl] = solveh_banded(band[:, sl], vec[sl], lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            pass
    return out


def _layout(shape: tuple[int, ...], d_shape: tuple[int, ...]) -> tuple[list[int], list[int]]:
    """Split the batch axes of ``shape`` into those along which the durations vary (one
    matrix each) and those along which only the waypoints vary (right-hand sides)."""
    pad = (1,) * (len(shape) - len(d_shape)) + tuple(d_shape)
    rhs_axes = [i for i, (s, t) in enumerate(zip(shape, pad, strict=True)) if t == 1 and s > 1]
    mat_axes = [i for i in range(len(shape)) if i not in rhs_axes]
    return mat_axes, rhs_axes


def coefficients(x: ArrayLike, durations: ArrayLike) -> _Arr:
    """Coefficients of the family through ``N`` waypoints, broadcast over leading axes.

    Parameters
    ----------
    x:
        ``(..., N)`` waypoints of one joint along the last axis (rad), e.g. ``(n, N)`` for n
        joints (the transpose of a ``(N, n)`` waypoint array).
    durations:
        ``(..., N-1)`` segment durations (s), e.g. ``(m, 1, N-1)`` for m candidates shared by
        all joints (then the result is ``(m, n, N-1, 6)``). Not validated (hot path): finite
        and > 0 (see :func:`validate_durations`); a candidate with a bad duration gets NaN or
        inf coefficients, the others are unaffected.

    Returns
    -------
    ``(..., N-1, 6)`` coefficients: piece, then ascending powers of the piece's local time
    ``tau`` (s); the pieces' degrees are :func:`piece_degrees`, the unused top slots are zero.

    Durations shared along an axis (size 1 there, e.g. by all joints) are factored once: the
    knot-state system depends on the durations only, the waypoints enter its right-hand side.
    """
    xa = np.asarray(x, dtype=float)
    da = np.asarray(durations, dtype=float)
    n_w = xa.shape[-1] if xa.ndim else 0
    if n_w < 2 or da.ndim < 1 or da.shape[-1] != n_w - 1:
        raise InputError(
            f"coefficients needs x (..., N) with N >= 2 and durations (..., N-1), got shapes "
            f"{xa.shape} and {da.shape}"
        )
    n_p = n_w - 1
    shape = np.broadcast_shapes(xa.shape[:-1], da.shape[:-1])
    nd = len(shape)
    mat_axes, rhs_axes = _layout(shape, da.shape[:-1])
    s_mat = tuple(shape[i] for i in mat_axes)
    s_rhs = tuple(shape[i] for i in rhs_axes)
    b_n, r_n = math.prod(s_mat), math.prod(s_rhs)
    # internal layout: points / pieces first, right-hand sides, then candidates (contiguous):
    # xs (N, R, B), ds (P, 1, B); elementwise numpy then broadcasts along an outer axis only
    perm = [nd, *rhs_axes, *mat_axes]
    xb = np.broadcast_to(xa, (*shape, n_w)).transpose(perm)
    xs = np.ascontiguousarray(xb).reshape(n_w, r_n, b_n)
    dpad = da.reshape((1,) * (nd + 1 - da.ndim) + da.shape)
    db = np.broadcast_to(dpad, (*tuple(1 if i in rhs_axes else shape[i] for i in range(nd)), n_p))
    ds = np.ascontiguousarray(db.transpose(perm)).reshape(n_p, 1, b_n)
    dx = xs[1:] - xs[:-1]  # (P, R, B)
    out = np.zeros((n_p, 6, r_n, b_n))
    if n_w == 2:
        h = ds[0]
        ih3 = 1.0 / (h * h * h)
        out[0, 0] = xs[0]
        out[0, 3] = 10.0 * dx[0] * ih3
        out[0, 4] = -15.0 * dx[0] * ih3 / h
        out[0, 5] = 6.0 * dx[0] * ih3 / (h * h)
    elif n_w == 3:
        _coefficients_44(xs, ds, dx, out)
    else:
        _coefficients_353(xs, ds, dx, out)
    # back to the caller's axes: (P, 6, *s_rhs, *s_mat) -> (*shape, P, 6)
    arr = out.reshape((n_p, 6, *s_rhs, *s_mat))
    pos = {ax: 2 + j for j, ax in enumerate(rhs_axes)}
    pos.update({ax: 2 + len(rhs_axes) + i for i, ax in enumerate(mat_axes)})
    return np.ascontiguousarray(arr.transpose([pos[i] for i in range(nd)] + [0, 1]))


def _end_states(xs: _Arr, ds: _Arr, dx: _Arr) -> tuple[_Arr, _Arr]:
    """N >= 4: velocity and acceleration ``(P - 1, R, B)`` at the knots 1 .. N-2 (the end
    cubics fix knots 1 and N-2, the banded solve the others). Arguments as
    :func:`_coefficients_353`."""
    n_p = ds.shape[0]
    h0, hl = ds[0], ds[n_p - 1]
    dl = dx[n_p - 1]
    v = np.empty((n_p - 1, *dx.shape[1:]))
    a = np.empty_like(v)
    v[0] = 3.0 * dx[0] / h0
    a[0] = 6.0 * dx[0] / (h0 * h0)
    v[-1] = 3.0 * dl / hl
    a[-1] = -6.0 * dl / (hl * hl)
    if n_p > 3:
        v[1:-1], a[1:-1] = _knot_states(dx, ds, v[0], a[0], v[-1], a[-1])
    return v, a


def _coefficients_353(xs: _Arr, ds: _Arr, dx: _Arr, out: _Arr) -> None:
    """N >= 4 into ``out`` ``(P, 6, R, B)``: the two cubics, the knot states (banded solve),
    the Hermite quintics. ``xs`` ``(N, R, B)``, ``ds`` ``(P, 1, B)``, ``dx`` ``(P, R, B)``."""
    n_p = ds.shape[0]
    # first cubic x0 + D1 (tau/d1)^3, last cubic x_{N-1} - D_P ((d_P - tau)/d_P)^3
    h0, hl = ds[0], ds[n_p - 1]
    dl = dx[n_p - 1]
    out[0, 0] = xs[0]
    out[0, 3] = dx[0] / (h0 * h0 * h0)
    out[n_p - 1, 0] = xs[n_p - 1]
    out[n_p - 1, 1] = 3.0 * dl / hl
    out[n_p - 1, 2] = -3.0 * dl / (hl * hl)
    out[n_p - 1, 3] = dl / (hl * hl * hl)
    v, a = _end_states(xs, ds, dx)  # (v, a) at knots 1 .. N-2
    q = slice(1, n_p - 1)  # the quintic pieces 1 .. P-2, from knot p to knot p + 1
    out[q, 0] = xs[q]
    out[q, 1] = v[:-1]
    out[q, 2] = 0.5 * a[:-1]
    out[q, 3], out[q, 4], out[q, 5] = _hermite(
        xs[q], v[:-1], a[:-1], xs[2:n_p], v[1:], a[1:], ds[q]
    )


def _coefficients_44(xs: _Arr, ds: _Arr, dx: _Arr, out: _Arr) -> None:
    """N = 3 into ``out`` ``(2, 6, R, B)``: two quartics. In normalised time the first is
    ``x0 + A s^3 + B s^4`` (rest at 0, ``A + B = D1``), the second ``x2 - C u^3 - E u^4`` with
    ``u = 1 - s`` (rest at the end, ``C + E = D2``); velocity and acceleration continuity at
    knot 1 give ``B = (2 D2 d1^2 / d2 - D1 (3 d1 + d2)) / (d1 + d2)`` and
    ``E = -D2 - (D1 + B) d2^2 / d1^2``."""
    h1, h2 = ds[0], ds[1]
    d1, d2 = dx[0], dx[1]
    bq = (2.0 * d2 * h1 * h1 / h2 - d1 * (3.0 * h1 + h2)) / (h1 + h2)
    aq = d1 - bq
    eq = -d2 - (d1 + bq) * (h2 * h2) / (h1 * h1)
    cq = d2 - eq
    out[0, 0] = xs[0]
    out[0, 3] = aq / h1**3
    out[0, 4] = bq / h1**4
    # x2 - C (1-s)^3 - E (1-s)^4 = x1 + (3C + 4E) s - (3C + 6E) s^2 + (C + 4E) s^3 - E s^4
    out[1, 0] = xs[1]
    out[1, 1] = (3.0 * cq + 4.0 * eq) / h2
    out[1, 2] = -(3.0 * cq + 6.0 * eq) / h2**2
    out[1, 3] = (cq + 4.0 * eq) / h2**3
    out[1, 4] = -eq / h2**4


# --------------------------------------------------------------------------------------------
# The dense linear system (oracle)
# --------------------------------------------------------------------------------------------


def _monomial_row(deg: int, tau: float, order: int) -> list[float]:
    """Derivative ``order`` of ``tau^k`` (k = 0 .. deg) at ``tau``."""
    row = []
    for k in range(deg + 1):
        if k < order:
            row.append(0.0)
        else:
            row.append(math.factorial(k) / math.factorial(k - order) * tau ** (k - order))
    return row


def linear_system(x: ArrayLike, durations: ArrayLike) -> tuple[_Arr, _Arr]:
    """The dense square system ``A c = b`` of the family for one joint (the test oracle).

    Unknowns: the pieces' coefficients, ascending powers of local time, concatenated
    (``deg + 1`` per piece, degrees :func:`piece_degrees`). Rows, in order: ``q_1(0) = x_0``,
    ``q_1'(0) = 0``, ``q_1''(0) = 0``; then for every piece ``p``: ``q_p(d_p) = x_p`` and, at
    an inner knot, ``q_{p+1}(0) = x_p`` and ``q_p^(r)(d_p) - q_{p+1}^(r)(0) = 0`` for
    ``r = 1, 2`` (and ``r = 3, 4`` when both pieces are quintics); last ``q_P'(d_P) = 0``,
    ``q_P''(d_P) = 0``. For ``N = 4`` this is the paper's 14 x 14 system in the same order.

    Parameters: ``x`` ``(N,)`` waypoints (rad), ``durations`` ``(N-1,)`` (s).
    Returns ``(A (u, u), b (u,))`` with ``u = 8 + 6 (N - 3)`` for ``N >= 4`` (10 for N = 3, 6
    for N = 2).
    """
    xv = np.asarray(x, dtype=float)
    if xv.ndim != 1:
        raise InputError(f"x must have shape (N,) (one joint, rad), got shape {xv.shape}")
    xv = validate_waypoints(xv[:, None], "x")[:, 0]
    n_w = xv.shape[0]
    h = validate_durations(durations, n_w - 1)
    if h.ndim != 1:
        raise InputError(f"durations must have shape ({n_w - 1},) (s), got shape {h.shape}")
    degs = piece_degrees(n_w)
    offs = np.concatenate([[0], np.cumsum([dg + 1 for dg in degs])])
    size = int(offs[-1])
    rows: list[np.ndarray] = []
    rhs: list[float] = []

    def add(terms: list[tuple[int, float, int, float]], value: float) -> None:
        row = np.zeros(size)
        for p, tau, order, sign in terms:
            row[offs[p] : offs[p + 1]] += sign * np.asarray(_monomial_row(degs[p], tau, order))
        rows.append(row)
        rhs.append(value)

    add([(0, 0.0, 0, 1.0)], xv[0])
    add([(0, 0.0, 1, 1.0)], 0.0)
    add([(0, 0.0, 2, 1.0)], 0.0)
    n_p = n_w - 1
    for p in range(n_p):
        add([(p, float(h[p]), 0, 1.0)], xv[p + 1])
        if p < n_p - 1:
            add([(p + 1, 0.0, 0, 1.0)], xv[p + 1])
            orders = (1, 2, 3, 4) if degs[p] == degs[p + 1] == 5 else (1, 2)
            for r in orders:
                add([(p, float(h[p]), r, 1.0), (p + 1, 0.0, r, -1.0)], 0.0)
    add([(n_p - 1, float(h[-1]), 1, 1.0)], 0.0)
    add([(n_p - 1, float(h[-1]), 2, 1.0)], 0.0)
    a = np.array(rows)
    if a.shape != (size, size):  # pragma: no cover - a bug in the row list
        raise AssertionError(f"linear_system built {a.shape} rows for {size} unknowns")
    return a, np.array(rhs)


def solve_linear(x: ArrayLike, durations: ArrayLike) -> _Arr:
    """Solve :func:`linear_system` densely (``numpy.linalg.solve``) for one joint.

    Parameters: ``x`` ``(N,)`` (rad), ``durations`` ``(N-1,)`` (s).
    Returns ``(N-1, 6)`` coefficients in the layout of :func:`coefficients`.
    """
    a, b = linear_system(x, durations)
    sol = np.linalg.solve(a, b)
    degs = piece_degrees(np.asarray(x).shape[0])
    out = np.zeros((len(degs), 6))
    o = 0
    for p, dg in enumerate(degs):
        out[p, : dg + 1] = sol[o : o + dg + 1]
        o += dg + 1
    return out


# --------------------------------------------------------------------------------------------
# Batched peaks and samples
# --------------------------------------------------------------------------------------------


def _batch_durations(d: _Arr, n: int, n_p: int) -> _Arr:
    """Durations ``(P,)``, ``(m, P)`` or ``(m, n, P)`` -> ``(m, 1 or n, P)``."""
    if d.ndim == 1:
        return d[None, None, :]
    if d.ndim == 2:
        return d[:, None, :]
    if d.ndim == 3 and d.shape[1] in (1, n):
        return d
    raise InputError(
        f"durations must have shape ({n_p},), (m, {n_p}) or (m, {n}, {n_p}) (s), got shape "
        f"{d.shape}"
    )


def compute_peaks(
    waypoints: ArrayLike,
    durations: ArrayLike,
    which: Iterable[str] = QUANTITIES,
    per_piece: bool = False,
    validate: bool = True,
    pos_bounds: tuple[ArrayLike, ArrayLike] | None = None,
) -> Peaks:
    """Exact peaks of the family for a batch of duration vectors; no sampling.

    Parameters
    ----------
    waypoints:
        ``(N, n)`` (rad), rows are points.
    durations:
        ``(N-1,)``, ``(m, N-1)`` (one vector per candidate, shared by all joints) or
        ``(m, n, N-1)`` (per joint) (s).
    which:
        names among ``("q", "qd", "qdd", "qddd")``; the other fields come back None.
    per_piece:
        return ``(m, n, N-1)`` arrays (one value per piece) instead of ``(m, n)``.
    validate:
        check the inputs (set False on a hot path whose inputs are known to be good).
    pos_bounds:
        ``(lower (n,), upper (n,))`` position range (rad, ``-inf`` / ``inf`` allowed): a
        quintic's ``q_min`` / ``q_max`` are then exact only where its Bernstein hull leaves the
        range (elsewhere the hull, a bound that proves the range check passes).

    Returns
    -------
    :class:`Peaks` of ``(m, n)`` arrays (``m = 1`` for ``(N-1,)`` durations). ``N = 4`` goes
    through the tuned 3-5-3 kernel (:func:`planner.trajectory.peaks.peaks_353`), any other ``N``
    through :func:`coefficients` and :func:`planner.trajectory.peaks.piece_peaks`.
    """
    names = check_which(which)
    if validate:
        w = validate_waypoints(waypoints)
        d = validate_durations(durations, w.shape[0] - 1)
    else:
        w = np.asarray(waypoints, dtype=float)
        d = np.asarray(durations, dtype=float)
    n_w, n = w.shape
    n_p = n_w - 1
    d = _batch_durations(d, n, n_p)
    bounds = None
    if pos_bounds is not None:
        bounds = tuple(np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in pos_bounds)
    if n_w == 4:
        return peaks_353(w.T, d, set(names), per_piece, bounds)
    x = w.T  # (n, N)
    m = d.shape[0]
    step = max(1, _PEAK_CHUNK // (n * n_p))

    def kernel(db: _Arr) -> Peaks:
        if n_w >= 5 and not per_piece:  # reduced: the fused kernel, no coefficients
            return _family_peaks(x, db, names, bounds)
        return piece_peaks(coefficients(x, db), db, names, per_piece, bounds)

    parts = [kernel(db) for db in (d[i : i + step] for i in range(0, m, step))]
    if len(parts) == 1:
        return parts[0]
    cat = lambda f: (  # noqa: E731
        None
        if getattr(parts[0], f) is None
        else np.concatenate([getattr(pp, f) for pp in parts], axis=0)
    )
    return Peaks(cat("q_min"), cat("q_max"), cat("qd"), cat("qdd"), cat("qddd"))


#: The quintic from its end states in normalised time, ``(p0, p1, V0, V1, A0, A1)`` (``V = h v``,
#: ``A = h^2 a``) -> power coefficients ``b0 .. b5`` (the Hermite form).
_HERMITE5 = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.5, 0.0],
        [-10.0, 10.0, -6.0, -4.0, -1.5, 0.5],
        [15.0, -15.0, 8.0, 7.0, 1.5, -1.0],
        [-6.0, 6.0, -3.0, -3.0, -0.5, 0.5],
    ]
)


class _FamilySetup:
    """What :func:`_family_peaks` and :func:`scale_factors` share for ``N >= 5``: the
    quintics' normalised coefficients from the knot states, laid out ``(piece, R, B)`` flat
    (``R`` = joints and ``B`` = candidates for shared durations; ``R = 1``, ``B`` = candidate
    x joint for per-joint ones), the end cubics' closed-form peaks and the position bounds."""

    __slots__ = ("b", "h", "q_n", "r_n", "b_n", "shared", "ends", "bb", "xs", "n_w", "knots")

    def __init__(
        self,
        x: _Arr,
        d: _Arr,
        names: frozenset[str],
        bounds: tuple[_Arr, _Arr] | None,
        power: bool = True,
    ) -> None:
        n, n_w = x.shape
        n_p = n_w - 1
        m = d.shape[0]
        shared = d.shape[1] == 1
        if shared:  # right-hand sides = joints, matrices = candidates
            xs = np.ascontiguousarray(x.T)[:, :, None]  # (N, n, 1)
            ds = np.ascontiguousarray(d[:, 0, :].T)[:, None, :]  # (P, 1, m)
        else:  # one matrix per (candidate, joint), flat index i n + j
            xs = np.tile(x.T, (1, m))[:, None, :]  # (N, 1, m n)
            ds = np.ascontiguousarray(d.reshape(m * n, n_p).T)[:, None, :]  # (P, 1, m n)
        r_n, b_n = xs.shape[1], ds.shape[2]
        xs = np.broadcast_to(xs, (n_w, r_n, b_n))
        dx = xs[1:] - xs[:-1]  # (P, R, B)
        v, a = _end_states(xs, ds, dx)  # (P - 1, R, B)
        q_n = n_p - 2
        h = ds[1 : n_p - 1]  # (Q, 1, B)
        rb = r_n * b_n
        self.h = np.broadcast_to(h, (q_n, r_n, b_n)).reshape(-1)
        self.b: _Arr | None = None
        self.knots: _Arr | None = None
        if power:
            # normalised coefficients b_k = c_k h^k of the quintics 1 .. P-2 (knot p to knot
            # p + 1), with the arithmetic of coefficients() + piece_peaks() (the same bits as
            # the per-piece path: the reduced and per-piece peaks then agree to the pruning's
            # rounding)
            c3, c4, c5 = _hermite(xs[1 : n_p - 1], v[:-1], a[:-1], xs[2:n_p], v[1:], a[1:], h)
            bq = np.empty((6, q_n, r_n, b_n))
            bq[0] = xs[1 : n_p - 1]
            hk = h
            np.multiply(v[:-1], hk, out=bq[1])
            hk = hk * h
            np.multiply(0.5 * a[:-1], hk, out=bq[2])
            for j, cj in ((3, c3), (4, c4), (5, c5)):
                hk = hk * h
                np.multiply(cj, hk, out=bq[j])
            self.b = bq.reshape(6, q_n * rb)
        else:
            # the knot states in normalised time, flat per piece: positions, h v, h^2 a at
            # both ends (what the Bernstein form and the Hermite coefficients are built from)
            h2 = h * h
            kn = np.empty((6, q_n, r_n, b_n))
            kn[0] = xs[1 : n_p - 1]
            kn[1] = xs[2:n_p]
            np.multiply(v[:-1], h, out=kn[2])
            np.multiply(v[1:], h, out=kn[3])
            np.multiply(a[:-1], h2, out=kn[4])
            np.multiply(a[1:], h2, out=kn[5])
            self.knots = kn.reshape(6, -1)
        # the end cubics, per (joint or 1, candidate): (R B,)
        ad0 = np.abs(dx[0]).reshape(rb)
        adl = np.abs(dx[n_p - 1]).reshape(rb)
        h0 = np.broadcast_to(ds[0], (r_n, b_n)).reshape(rb)
        hl = np.broadcast_to(ds[n_p - 1], (r_n, b_n)).reshape(rb)
        ends: dict[str, _Arr] = {}
        if "qd" in names:
            ends["qd"] = np.maximum(3.0 * ad0 / h0, 3.0 * adl / hl)
        if "qdd" in names:
            ends["qdd"] = np.maximum(6.0 * ad0 / (h0 * h0), 6.0 * adl / (hl * hl))
        if "qddd" in names:
            ends["qddd"] = np.maximum(6.0 * ad0 / (h0 * h0 * h0), 6.0 * adl / (hl * hl * hl))
        bb = None
        if bounds is not None and "q" in names:
            if shared:
                bb = tuple(
                    np.broadcast_to(u[None, :, None], (q_n, r_n, b_n)).reshape(-1)
                    for u in bounds
                )
            else:
                bb = tuple(np.tile(u, q_n * m) for u in bounds)
        self.q_n, self.r_n, self.b_n, self.shared = q_n, r_n, b_n, shared
        self.ends, self.bb, self.xs, self.n_w = ends, bb, xs, n_w

    def power(self, idx: NDArray[np.intp]) -> _Arr:
        """``(6, k)`` normalised power coefficients of the pieces ``idx`` (flat) from the knot
        states (``power=False``): the quintic Hermite form in normalised time."""
        return _HERMITE5 @ np.take(self.knots, idx, axis=1)

    def positions(self, q_min: _Arr, q_max: _Arr) -> tuple[_Arr, _Arr]:
        """Per ``(R, B)`` entry (flat) the range over all pieces, from the quintics' ``q_min``,
        ``q_max`` (flat per piece) and the end cubics (monotone: their knot values)."""
        n_p, rb = self.n_w - 1, self.r_n * self.b_n
        xf = self.xs.reshape(self.n_w, rb)
        lo_c = np.minimum(np.minimum(xf[0], xf[1]), np.minimum(xf[n_p - 1], xf[n_p]))
        hi_c = np.maximum(np.maximum(xf[0], xf[1]), np.maximum(xf[n_p - 1], xf[n_p]))
        return (
            np.minimum(q_min.reshape(self.q_n, rb).min(axis=0), lo_c),
            np.maximum(q_max.reshape(self.q_n, rb).max(axis=0), hi_c),
        )


def _family_peaks(
    x: _Arr, d: _Arr, names: frozenset[str], bounds: tuple[_Arr, _Arr] | None
) -> Peaks:
    """Reduced exact peaks ``(m, n)`` of the family for ``N >= 5``, without the coefficients.

    ``x`` ``(n, N)`` (rad), ``d`` ``(m, 1, P)`` shared or ``(m, n, P)`` per joint (s). The end
    cubics have closed-form peaks (``x0 + D (tau/h)^3``: velocity ``3|D|/h``, acceleration
    ``6|D|/h^2``, jerk ``6|D|/h^3``, a monotone position; the last cubic mirrored). The
    quintics' normalised coefficients come straight from the knot states (the Hermite form in
    normalised time), laid out ``(piece, joint or 1, candidate)``, and go through
    :func:`planner.trajectory.peaks._quintic_pruned`, which skips the velocity and
    acceleration roots where a piece's bound cannot reach the peak of its (candidate, joint).
    """
    n = x.shape[0]
    m = d.shape[0]
    st = _FamilySetup(x, d, names, bounds)
    q_n, rb, ends = st.q_n, st.r_n * st.b_n, st.ends

    def lead_max(f: str, vals: _Arr) -> _Arr:
        best = vals.reshape(q_n, rb).max(axis=0)
        np.maximum(best, ends[f], out=best)
        return np.tile(best, q_n)

    got = _quintic_pruned(st.b, st.h, names, st.bb, lead_max)
    fields: dict[str, _Arr | None] = dict.fromkeys(("q_min", "q_max", "qd", "qdd", "qddd"))
    for f in ("qd", "qdd", "qddd"):
        if f in names:
            fields[f] = np.maximum(got[f].reshape(q_n, rb).max(axis=0), ends[f])
    if "q" in names:
        fields["q_min"], fields["q_max"] = st.positions(got["q_min"], got["q_max"])
    for f, val in fields.items():
        if val is not None:
            fields[f] = val.reshape(n, m).T if st.shared else val.reshape(m, n)
    return Peaks(**fields)


#: Order of the derivative each limited peak is (velocity 1, acceleration 2, jerk 3).
_ORDER = {"qd": 1, "qdd": 2, "qddd": 3}


def _root(r: _Arr, order: int) -> _Arr:
    return r if order == 1 else (np.sqrt(r) if order == 2 else np.cbrt(r))


def scale_factors(
    waypoints: _Arr,
    durations: _Arr,
    limits: dict[str, _Arr],
    pos_bounds: tuple[_Arr, _Arr] | None = None,
) -> tuple[_Arr, Peaks | None]:
    """The smallest uniform slow-down of each candidate that meets its derivative limits.

    ``k_i = max over the limited f of (max_j peak_f[i, j] / limit_f[j])^(1/order_f)`` (velocity
    order 1, acceleration 2, jerk 3), exactly as the per-limit
    :meth:`planner.constraints.DerivativeLimit.min_scale` reduced over the limits, but computed
    in one pass for ``N >= 5`` waypoints: the exact roots of a quintic piece are found only
    where its upper bound (:func:`planner.trajectory.peaks._quintic_bounds`), scaled like its
    limit, can exceed the candidate's best lower bound over ALL joints, pieces and limits (the
    end cubics' and the jerk's closed forms, the pieces' values at 0, 1/2 and 1). A few pieces
    per candidate then need roots where :func:`compute_peaks` needs some on every joint.

    Parameters
    ----------
    waypoints: ``(N, n)`` (rad), ``N >= 5``.
    durations: ``(m, N-1)`` shared by all joints (s), valid (not checked).
    limits: ``{"qd" | "qdd" | "qddd": (n,) limit}`` (rad/s, rad/s^2, rad/s^3; ``inf`` for an
        unlimited joint).
    pos_bounds: ``(lower (n,), upper (n,))`` (rad): also return the positions' range (exact
        where a quintic's hull leaves it, as :func:`compute_peaks` with ``pos_bounds``).

    Returns
    -------
    ``(k (m,), peaks)``: ``peaks`` holds ``q_min``, ``q_max`` ``(m, n)`` when ``pos_bounds`` is
    given (else None). ``k`` is NaN for a candidate whose peaks are NaN.
    """
    w = np.asarray(waypoints, dtype=float)
    if w.shape[0] < 5:
        raise InputError(f"scale_factors needs N >= 5 waypoints, got {w.shape[0]}")
    x = w.T
    n = x.shape[0]
    d = np.asarray(durations, dtype=float)[:, None, :]
    m = d.shape[0]
    lim = {f: np.broadcast_to(np.asarray(v, dtype=float), (n,)) for f, v in limits.items()}
    lim = {f: v for f, v in lim.items() if np.isfinite(v).any()}
    names = frozenset(lim) | ({"q"} if pos_bounds is not None else frozenset())
    bounds = None
    if pos_bounds is not None:
        bounds = tuple(np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in pos_bounds)
    st = _FamilySetup(x, d, names, bounds, power=False)
    q_n = st.q_n
    derivs = [(f, r) for f, r in (("qd", 1), ("qdd", 2)) if f in lim]
    # whole-interval bounds of every piece first (straight from the knot states); the halves'
    # bounds and then the exact roots only for the pieces they cannot settle
    lower, upper, jerk, hull = _bernstein_bounds(st.knots, st.h, names)
    pk = (q_n, n, m)
    best: dict[str, _Arr] = {}  # per limit: (m,) largest known peak / limit

    def reduce(f: str, per_piece: _Arr) -> _Arr:
        r = (per_piece.reshape(pk) / lim[f][None, :, None]).max(axis=(0, 1))
        e = (st.ends[f].reshape(n, m) / lim[f][:, None]).max(axis=0)
        return np.maximum(r, e)

    if jerk is not None:
        best["qddd"] = reduce("qddd", jerk)
    hr = {"qd": st.h, "qdd": st.h * st.h}
    vals = {}
    for f, _ in derivs:
        vals[f] = lower[f] / hr[f]
        best[f] = reduce(f, vals[f])

    def k_now() -> _Arr:
        k = np.zeros(m)
        for f, r in best.items():
            k = np.maximum(k, _root(r, _ORDER[f]))
        return k

    for f, r in derivs:
        # a piece can hold the candidate's factor only if its peak / h^r / limit >= k^r
        k = k_now()
        thr = hr[f].reshape(pk) * lim[f][None, :, None]
        thr *= k**r
        thr = thr.reshape(-1)
        thr *= 1.0 - _PRUNE_MARGIN
        idx = np.flatnonzero(upper[f] > thr)
        if idx.size:
            b = st.power(idx)
            keep = _halves_upper(b, r) > thr[idx]
            idx, b = idx[keep], b[:, keep]
        if idx.size:
            exact = _quintic_qd_exact if r == 1 else _quintic_qdd_exact
            vals[f][idx] = exact(b, st.h[idx])
            best[f] = reduce(f, vals[f])
    k = k_now()
    peaks = None
    if hull is not None:
        q_min, q_max = hull
        lo_b, up_b = st.bb
        sel = np.flatnonzero((q_min < lo_b) | (q_max > up_b))
        if sel.size:
            b = st.power(sel)
            h_lo, h_hi = _halves_hull(b)
            q_min[sel], q_max[sel] = h_lo, h_hi
            keep = (h_lo < lo_b[sel]) | (h_hi > up_b[sel])
            sel, b = sel[keep], b[:, keep]
        if sel.size:
            extra = _cubic_candidates(
                20.0 * b[5], 12.0 * b[4], 6.0 * b[3], 2.0 * b[2], newton=False
            )
            q_min[sel], q_max[sel] = _range_bracketed(list(b), extra)
        lo, hi = st.positions(q_min, q_max)
        peaks = Peaks(lo.reshape(n, m).T, hi.reshape(n, m).T, None, None, None)
    return k, peaks


def _bernstein_bounds(
    knots: _Arr, h: _Arr, names: frozenset[str]
) -> tuple[dict[str, _Arr], dict[str, _Arr], _Arr | None, tuple[_Arr, _Arr] | None]:
    """Whole-interval bounds of quintic pieces straight from their knot states (no power
    coefficients, no matrix product).

    ``knots`` ``(6, L)`` = ``(p0, p1, h v0, h v1, h^2 a0, h^2 a1)`` (normalised time), ``h``
    ``(L,)`` (s). The Bernstein coefficients of ``p`` on ``[0, 1]`` are ``p0, p0 + V0/5,
    p0 + 2 V0/5 + A0/20, p1 - 2 V1/5 + A1/20, p1 - V1/5, p1`` (``V = h v``, ``A = h^2 a``); those
    of the derivatives are their scaled differences. Returns ``(lower, upper, jerk, hull)``:
    for ``"qd"`` / ``"qdd"`` in ``names`` a lower bound of ``max |p^(r)|`` (the absolute values
    at 0, 1/2 and 1) and an upper bound (the largest absolute Bernstein coefficient) in
    normalised units; ``jerk`` the exact peak of the third derivative (rad/s^3, the closed form
    of a quadratic) when ``"qddd"`` is in ``names``; ``hull`` the range of the Bernstein
    coefficients of ``p`` when ``"q"`` is in ``names``.
    """
    p0, p1, v0, v1, a0, a1 = knots
    lower: dict[str, _Arr] = {}
    upper: dict[str, _Arr] = {}
    # Bernstein coefficients of p' (degree 4): v0, d1, d2, d3, v1
    d1 = v0 + 0.25 * a0
    d3 = v1 - 0.25 * a1
    d2 = 5.0 * (p1 - p0) - 2.0 * (v0 + v1) + 0.25 * (a1 - a0)
    if "qd" in names:
        ad0, ad4 = np.abs(v0), np.abs(v1)
        up = np.maximum(np.maximum(ad0, ad4), np.maximum(np.abs(d1), np.abs(d3)))
        upper["qd"] = np.maximum(up, np.abs(d2))
        mid = (v0 + v1 + 4.0 * (d1 + d3) + 6.0 * d2) * (1.0 / 16.0)
        lower["qd"] = np.maximum(np.maximum(ad0, ad4), np.abs(mid))
    # of p'' (degree 3): a0, e1, e2, a1
    e1 = 4.0 * (d2 - d1)
    e2 = 4.0 * (d3 - d2)
    if "qdd" in names:
        ae0, ae3 = np.abs(a0), np.abs(a1)
        upper["qdd"] = np.maximum(np.maximum(ae0, ae3), np.maximum(np.abs(e1), np.abs(e2)))
        mid = (a0 + a1 + 3.0 * (e1 + e2)) * 0.125
        lower["qdd"] = np.maximum(np.maximum(ae0, ae3), np.abs(mid))
    jerk = None
    if "qddd" in names:
        # third derivative (degree 2) = g0 (1-s)^2 + 2 g1 s (1-s) + g2 s^2 = g0 + j1 s + j2 s^2
        g0 = 3.0 * (e1 - a0)
        g1 = 3.0 * (e2 - e1)
        g2 = 3.0 * (a1 - e2)
        j1 = 2.0 * (g1 - g0)
        j2 = (g0 + g2) - 2.0 * g1
        with np.errstate(divide="ignore", invalid="ignore"):
            sv = np.fmin(np.fmax(-0.5 * j1 / j2, 0.0), 1.0)
        jv = np.maximum(np.maximum(np.abs(g0), np.abs(g2)), np.abs(g0 + (j1 + j2 * sv) * sv))
        jerk = jv / (h * h * h)
    hull = None
    if "q" in names:
        b1 = p0 + 0.2 * v0
        b2 = b1 + (0.2 * v0 + 0.05 * a0)
        b4 = p1 - 0.2 * v1
        b3 = b4 - (0.2 * v1 - 0.05 * a1)
        hull = (
            np.minimum(np.minimum(np.minimum(p0, p1), np.minimum(b1, b4)), np.minimum(b2, b3)),
            np.maximum(np.maximum(np.maximum(p0, p1), np.maximum(b1, b4)), np.maximum(b2, b3)),
        )
    return lower, upper, jerk, hull


_FACT = np.array([math.factorial(k) for k in range(6)], dtype=float)


def _deriv(c: _Arr, order: int) -> _Arr:
    """Ascending coefficients ``(..., 6)`` of the ``order``-th derivative (padded to 6)."""
    if order == 0:
        return c
    out = np.zeros_like(c)
    out[..., : 6 - order] = c[..., order:] * (_FACT[order:] / _FACT[: 6 - order])
    return out


def _horner(c: _Arr, tau: _Arr) -> _Arr:
    """``sum_k c[..., k] tau^k`` (``tau`` broadcast against ``c[..., 0]``)."""
    r = c[..., 5] * np.ones_like(tau)
    for k in range(4, -1, -1):
        r = r * tau + c[..., k]
    return r


def sample_pieces(waypoints: ArrayLike, durations: ArrayLike, k: int) -> PieceSamples:
    """``k`` samples per piece for a batch of duration vectors shared by all joints.

    Parameters
    ----------
    waypoints: ``(N, n)`` (rad).
    durations: ``(m, N-1)`` (or ``(N-1,)``, then ``m = 1``) segment durations (s).
    k: points per piece (>= 2), equally spaced in the piece's local time, both ends included.

    Returns
    -------
    :class:`PieceSamples` with ``t (m, P, k)`` global times (s) and ``q, qd, qdd, qddd
    (m, P, k, n)`` (rad, rad/s, rad/s^2, rad/s^3), ``P = N - 1``.
    """
    w = validate_waypoints(waypoints)
    n_p = w.shape[0] - 1
    d = validate_durations(durations, n_p)
    if d.ndim == 1:
        d = d[None, :]
    if d.ndim != 2:
        raise InputError(
            f"durations must have shape ({n_p},) or (m, {n_p}) (s), got shape {d.shape}"
        )
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2:
        raise InputError(f"k must be an integer >= 2 (points per piece, ends included), got {k!r}")
    c = coefficients(w.T, d[:, None, :])  # (m, n, P, 6)
    c = np.ascontiguousarray(np.swapaxes(c, 1, 2))[:, :, None, :, :]  # (m, P, 1, n, 6)
    tau = d[:, :, None] * np.linspace(0.0, 1.0, int(k))  # (m, P, k)
    starts = np.concatenate([np.zeros((d.shape[0], 1)), np.cumsum(d, axis=1)[:, :-1]], axis=1)
    t = starts[:, :, None] + tau
    tt = tau[..., None]  # (m, P, k, 1)
    vals = [_horner(_deriv(c, r), tt) for r in range(4)]
    return PieceSamples(t, *vals)


# --------------------------------------------------------------------------------------------
# Trajectory object
# --------------------------------------------------------------------------------------------


class PolyTrajectory:
    """A trajectory of the N-waypoint polynomial family for ``n`` joints, in global time.

    Parameters
    ----------
    waypoints:
        ``(N, n)`` joint values at the ``N >= 2`` points (rad); rows are points.
    durations:
        ``(N-1,)`` segment durations shared by all joints (s), or ``(n, N-1)`` one vector per
        joint.

    With per-joint durations every joint has its own knots and total time; :attr:`duration`
    is the LONGEST total, and a joint that finishes earlier holds its final value (zero
    velocity, acceleration and jerk) until then. The jerk is discontinuous at the two knots
    next to the end cubics (and jumps from 0 at the ends), continuous (with snap) elsewhere.
    """

    def __init__(self, waypoints: ArrayLike, durations: ArrayLike) -> None:
        w = validate_waypoints(waypoints)
        n_w, n = w.shape
        d = validate_durations(durations, n_w - 1)
        if d.ndim == 1:
            self._shared = True
            dj = np.broadcast_to(d, (n, n_w - 1)).copy()
        elif d.shape == (n, n_w - 1):
            self._shared = False
            dj = d.copy()
        else:
            raise InputError(
                f"durations must have shape ({n_w - 1},) (shared) or ({n}, {n_w - 1}) (per "
                f"joint, s), got shape {d.shape}"
            )
        self._waypoints = w.copy()
        self._durations = dj  # (n, P)
        self._coeffs = coefficients(w.T, dj)  # (n, P, 6)
        self._knots = np.concatenate([np.zeros((n, 1)), np.cumsum(dj, axis=1)], axis=1)

    # ---- properties -----------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of joints ``n``."""
        return self._waypoints.shape[1]

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints ``N``."""
        return self._waypoints.shape[0]

    @property
    def family(self) -> str:
        """The family's name, e.g. ``"3-5-5-3"`` (see :func:`family_name`)."""
        return family_name(self.n_waypoints)

    @property
    def waypoints(self) -> _Arr:
        """``(N, n)`` waypoints (rad)."""
        return self._waypoints.copy()

    @property
    def shared(self) -> bool:
        """True when all joints share one duration vector."""
        return self._shared

    @property
    def durations(self) -> _Arr:
        """Segment durations (s): ``(N-1,)`` when shared, ``(n, N-1)`` per joint."""
        return self._durations[0].copy() if self._shared else self._durations.copy()

    @property
    def segment_durations(self) -> _Arr:
        """Segment durations (s), the :class:`planner.trajectory.protocols.Trajectory` name:
        ``(N-1,)`` when shared, ``(n, N-1)`` per joint (the same as :attr:`durations`, kept)."""
        return self.durations

    @property
    def joint_durations(self) -> _Arr:
        """``(n,)`` total time of every joint (s)."""
        return self._knots[:, -1].copy()

    @property
    def duration(self) -> float:
        """Total time of the motion (s): the longest joint total (all equal when shared)."""
        return float(self._knots[:, -1].max())

    @property
    def knots(self) -> _Arr:
        """Knot times (s), knot i where waypoint i is hit: ``(N,)`` when shared, ``(n, N)``
        per joint."""
        return self._knots[0].copy() if self._shared else self._knots.copy()

    @property
    def coefficients(self) -> _Arr:
        """``(n, N-1, 6)`` coefficients, ascending powers of each piece's local time."""
        return self._coeffs.copy()

    # ---- evaluation -----------------------------------------------------------------------
    def evaluate(self, t: ArrayLike, order: int = 0) -> _Arr:
        """Joint values or derivatives at global times ``t`` (s).

        ``order``: 0 position (rad), 1 velocity (rad/s), 2 acceleration (rad/s^2), 3 jerk
        (rad/s^3). Returns ``(T, n)``. Before 0 and after a joint's end the joint holds its
        start / final value and every derivative is zero. At a knot the right-hand piece is
        used (the left one at the very end), which matters only for the jerk where it jumps.
        """
        if isinstance(order, bool) or order not in (0, 1, 2, 3):
            raise InputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1:
            raise InputError(f"t must be a 1-D array of times (s), got shape {tt.shape}")
        if not np.all(np.isfinite(tt)):
            raise InputError("t must be finite (s)")
        n, n_p = self._durations.shape
        c = _deriv(self._coeffs, order)  # (n, P, 6)
        out = np.empty((tt.shape[0], n))
        groups = (
            [(slice(None), self._knots[0])]
            if self._shared
            else [(j, self._knots[j]) for j in range(n)]
        )
        for cols, kn in groups:
            idx = np.clip(np.searchsorted(kn, tt, side="right") - 1, 0, n_p - 1)
            rows = self._durations[0 if self._shared else cols]
            tau = np.clip(tt - kn[idx], 0.0, rows[idx])
            if self._shared:
                out[:] = _horner(np.swapaxes(c[:, idx, :], 0, 1), tau[:, None])
            else:
                out[:, cols] = _horner(c[cols, idx, :], tau)
        before = tt[:, None] < 0.0
        after = tt[:, None] > self._knots[None, :, -1]
        if order == 0:
            out = np.where(before, self._waypoints[0][None, :], out)
            out = np.where(after, self._waypoints[-1][None, :], out)
        else:
            out = np.where(before | after, 0.0, out)
        return out

    def sample(self, dt: float = 0.01) -> Samples:
        """Sample on a grid with step <= ``dt`` (s) that contains every knot (of every joint).

        Returns :class:`Samples` ``(t (T,), q, qd, qdd, qddd (T, n))``. Refuses (InputError)
        a grid of more than :data:`MAX_SAMPLES` points.
        """
        times = sample_times(self._knots, dt)
        return Samples(times, *(self.evaluate(times, r) for r in range(4)))

    def to_ppoly(self) -> PPoly:
        """The trajectory as a :class:`scipy.interpolate.PPoly` in global time (s).

        Breakpoints are the knots (the union of all joints' knots when per joint); values are
        ``(n,)`` per time. With per-joint durations each joint's pieces are re-expanded about
        the union breakpoints, and a finished joint holds its final value. Use it on
        ``[0, duration]`` (outside, the end pieces are extrapolated).
        """
        n, n_p = self._durations.shape
        if self._shared:
            c = np.transpose(self._coeffs[:, :, ::-1], (2, 1, 0))  # (6, P, n), descending
            return PPoly(np.ascontiguousarray(c), self._knots[0].copy())
        bps = np.unique(self._knots.ravel())
        starts = bps[:-1]
        mids = 0.5 * (bps[:-1] + bps[1:])
        c = np.zeros((6, starts.size, n))
        for j in range(n):
            kn = self._knots[j]
            done = mids > kn[-1]
            p = np.clip(np.searchsorted(kn, mids, side="right") - 1, 0, n_p - 1)
            cj = self._coeffs[j, p]  # (I, 6)
            tau0 = starts - kn[p]
            shifted = np.stack(
                [_horner(_deriv(cj, r), tau0) / _FACT[r] for r in range(6)], axis=1
            )  # (I, 6) ascending about the interval start
            shifted[done] = 0.0
            shifted[done, 0] = self._waypoints[-1, j]
            c[:, :, j] = shifted[:, ::-1].T
        return PPoly(c, bps)

    def peaks(self) -> Peaks:
        """Exact per-joint peaks over the whole motion (see :func:`compute_peaks`).

        Returns :class:`Peaks` with ``(n,)`` arrays ``q_min``, ``q_max`` (rad), ``qd`` (rad/s),
        ``qdd`` (rad/s^2), ``qddd`` (rad/s^3) (absolute values but the signed range).
        """
        d = self._durations[:1] if self._shared else self._durations[None]
        return compute_peaks(self._waypoints, d, validate=False).squeeze_batch()

    def __repr__(self) -> str:
        kind = "shared" if self._shared else "per-joint"
        return (
            f"PolyTrajectory(family={self.family!r}, N={self.n_waypoints}, n={self.n_joints}, "
            f"{kind} durations, duration={self.duration:.6g} s)"
        )
