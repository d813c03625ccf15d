"""Joint limits and exact limit checks of 3-5-3 trajectories (paper Eq. 9).

Peaks are exact: on every piece the extreme values of ``q``, ``qd``, ``qdd`` and ``qddd`` are
taken over the piece's end points and the real roots (inside the piece) of the next derivative,
found in closed form and vectorised over a batch of duration triples and over joints; nothing is
sampled.

* The cubics are simple: ``q1 = x0 + d1 (tau/t1)^3`` is monotone, ``|qd|`` and ``|qdd|`` peak at
  the inner knot (``3|d1|/t1``, ``6|d1|/t1^2``) and the jerk is constant ``6|d1|/t1^3``; the
  last cubic is the mirror image.
* The quintic (normalised time ``s in [0, 1]``): ``|qddd|`` peaks at the vertex of a quadratic,
  ``|qdd|`` at the roots of the quadratic ``qddd`` (stable quadratic formula), ``|qd|`` at the
  roots of the cubic ``qdd`` (Cardano / trigonometric closed form, three Newton polishing steps,
  plus the roots of ``qddd`` as extra candidates so that close root pairs cannot be lost), and
  ``q`` at the roots of the quartic ``qd``: a Bernstein-hull bound first, and only for the
  candidates whose hull leaves the position range, the companion-matrix roots polished by
  Newton steps. Closed-form cubics were measured ~20x faster than ``numpy.linalg.eigvals`` on a
  batch of 3 x 3 companion matrices (see ``scripts/bench_trajectory.py``).

Eq. 9 writes the position limit as ``|theta| <= S``; here it is read as the range check
``lower <= q <= upper`` (what a joint's axis range means); the peaks ``q_min``, ``q_max`` are
exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError
from planner.trajectory.poly353 import validate_durations, validate_waypoints

__all__ = [
    "JointLimits",
    "Peaks",
    "FeasibilityReport",
    "compute_peaks",
    "check_feasibility",
]

_Arr = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# Limits
# --------------------------------------------------------------------------------------------


def _as_limit(value, n: int | None, name: str, positive: bool) -> _Arr | None:
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        if n is None:
            a = a.reshape(1)
        else:
            a = np.full(n, float(a))
    if a.ndim != 1:
        raise InputError(f"{name} must be a scalar or a (n,) array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(f"{name} must have {n} entries (one per joint), got {a.shape[0]}")
    if np.any(np.isnan(a)):
        raise InputError(f"{name} must not contain NaN, got {a.tolist()}")
    if positive and np.any(a <= 0):
        bad = a[a <= 0][0]
        raise InputError(f"{name} limits must be > 0 (use inf for no limit), got {bad!r}")
    return a.copy()


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Per-joint limits, each optional (``None`` = not limited).

    Attributes (all ``(n,)`` arrays or ``None``): ``lower``, ``upper`` position range (rad,
    ``-inf`` / ``inf`` allowed per joint), ``velocity`` (rad/s), ``acceleration`` (rad/s^2),
    ``jerk`` (rad/s^3), the latter three > 0 (``inf`` = unlimited joint). ``n`` is the number of
    joints; it is inferred from the arrays when not given. Scalars are broadcast to ``n``.
    """

    lower: _Arr | None = None
    upper: _Arr | None = None
    velocity: _Arr | None = None
    acceleration: _Arr | None = None
    jerk: _Arr | None = None
    n: int | None = field(default=None)

    def __post_init__(self) -> None:
        n = self.n
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            v = getattr(self, name)
            if n is None and v is not None and np.ndim(v) == 1:
                n = len(v)
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            a = _as_limit(getattr(self, name), n, name, positive=name not in ("lower", "upper"))
            if a is not None and n is None:
                n = a.shape[0]
            object.__setattr__(self, name, a)
        if n is None:
            raise InputError("JointLimits needs n (number of joints) when every limit is None")
        if int(n) != n or n < 1:
            raise InputError(f"n (number of joints) must be a positive integer, got {n!r}")
        object.__setattr__(self, "n", int(n))
        lo, up = self.lower, self.upper
        if lo is not None and up is not None and np.any(lo > up):
            j = int(np.argmax(lo > up))
            raise InputError(
                f"lower must be <= upper, got lower={lo[j]!r} > upper={up[j]!r} for joint {j}"
            )

    # ---- constructors ---------------------------------------------------------------------
    @classmethod
    def uniform(
        cls,
        n: int,
        velocity: float | None = None,
        acceleration: float | None = None,
        jerk: float | None = None,
        lower: float | None = None,
        upper: float | None = None,
    ) -> JointLimits:
        """The same limits on all ``n`` joints (SI units: rad, rad/s, rad/s^2, rad/s^3)."""
        return cls(
            lower=lower, upper=upper, velocity=velocity, acceleration=acceleration, jerk=jerk, n=n
        )

    @classmethod
    def from_robot(cls, robot) -> JointLimits:
        """Limits of a robot object (duck-typed).

        Uses ``robot.lower``, ``robot.upper`` (rad), ``robot.velocity_limits`` (rad/s),
        ``robot.acceleration_limits``, ``robot.jerk_limits`` (each may be missing or ``None``).
        """
        get = lambda name: getattr(robot, name, None)  # noqa: E731
        n = getattr(robot, "nq", None)
        return cls(
            lower=get("lower"),
            upper=get("upper"),
            velocity=get("velocity_limits"),
            acceleration=get("acceleration_limits"),
            jerk=get("jerk_limits"),
            n=n,
        )

    def subset(self, joints) -> JointLimits:
        """Limits of the selected joints (an index, a list of indices or a boolean mask)."""
        idx = np.atleast_1d(np.arange(self.n)[joints])
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        return JointLimits(
            lower=pick(self.lower),
            upper=pick(self.upper),
            velocity=pick(self.velocity),
            acceleration=pick(self.acceleration),
            jerk=pick(self.jerk),
            n=len(idx),
        )

    @property
    def has_position(self) -> bool:
        """True when any finite position bound is set."""
        return any(a is not None and np.any(np.isfinite(a)) for a in (self.lower, self.upper))

    @property
    def limited(self) -> tuple[str, ...]:
        """The quantities that have a limit, in the order ``q``, ``qd``, ``qdd``, ``qddd``."""
        flags = (
            self.has_position,
            self.velocity is not None,
            self.acceleration is not None,
            self.jerk is not None,
        )
        return tuple(w for w, f in zip(("q", "qd", "qdd", "qddd"), flags, strict=True) if f)


# --------------------------------------------------------------------------------------------
# Closed-form roots on [0, 1] (vectorised)
# --------------------------------------------------------------------------------------------


def _quadratic_candidates(a: _Arr, b: _Arr, c: _Arr) -> _Arr:
    """Candidate points in ``[0, 1]`` for the real roots of ``a s^2 + b s + c``.

    Returns ``(2, ...)``. Stable formula; a complex pair gives its real part (the place of a
    near-double root); a degenerate quadratic gives the linear root. Any point returned lies in
    ``[0, 1]``; entries with no meaningful root are 0 (an end point, always a candidate anyway).
    """
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.abs(disc))
    qq = -0.5 * (b + np.copysign(sq, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(disc >= 0, qq / a, -0.5 * b / a)
        r2 = np.where(disc >= 0, c / qq, -0.5 * b / a)
        lin = -c / b
        small = np.abs(a) <= 1e-14 * (np.abs(b) + np.abs(c))
        r1 = np.where(small, lin, r1)
        r2 = np.where(small, lin, r2)
    out = np.stack([r1, r2])
    out = np.where(np.isfinite(out), out, 0.0)
    return np.clip(out, 0.0, 1.0)


_TWO_PI_3 = 2.0 * math.pi / 3.0


def _cubic_candidates(a: _Arr, b: _Arr, c: _Arr, d: _Arr, newton: bool = True) -> _Arr:
    """Candidate points in ``[0, 1]`` for the real roots of ``a s^3 + b s^2 + c s + d``.

    Returns ``(3, ...)``. Where ``|a| >= 1e-2 max(|b|, |c|, |d|)`` the closed form is used:
    trigonometric when there are three real roots, the cancellation-free Cardano form when there
    is one (then repeated in all three slots), then (``newton=True``) one guarded Newton step
    (root locations to ~1e-12; without it ~1e-7, which still gives peak VALUES to ~1e-14
    because a peak's error is quadratic in the location error). The (rare)
    remaining entries, where the cubic is nearly quadratic and the monic form would be
    ill-conditioned, take the roots of the
    quadratic part polished by six Newton steps on the full cubic (each kept only where it
    lowers ``|f|``). All points returned are in ``[0, 1]``; any point there is a valid
    candidate, so an imprecise or spurious one can never over-estimate a peak.
    """
    big = np.maximum(np.maximum(np.abs(b), np.abs(c)), np.abs(d))
    cub = np.abs(a) >= 1e-2 * big
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ia = 1.0 / a
        b3 = b * ia * (1.0 / 3.0)
        cc = c * ia
        bb = b3 * b3
        p3 = cc * (1.0 / 3.0) - bb  # p / 3 of the depressed cubic y^3 + p y + q
        q = (2.0 * bb - cc) * b3 + d * ia
        disc = 0.25 * q * q + p3 * p3 * p3
        # one real root (disc > 0): y = u - p / (3 u), u = cbrt(-q/2 - sign(q) sqrt(disc))
        u = np.cbrt(-0.5 * q - np.copysign(np.sqrt(np.abs(disc)), q))
        y1 = u - p3 / u
        # three real roots (disc <= 0, p <= 0): y_k = 2 r cos(phi - 2 pi k / 3), r^2 = -p / 3
        ap3 = np.abs(p3)
        r = np.sqrt(ap3)
        phi = np.arccos(np.fmin(np.fmax(-0.5 * q / (r * ap3), -1.0), 1.0)) * (1.0 / 3.0)
        y3 = (2.0 * r) * np.cos(phi - _OFF3.reshape((3,) + (1,) * np.ndim(phi)))
        y = np.where(disc > 0, y1, y3)
        # fmax / fmin map NaN to the end point 0 and clip to [0, 1]
        s = np.fmin(np.fmax(y - b3, 0.0), 1.0)
        if newton:
            # one Newton step, kept where it lowers |f| (a large b / a costs some digits)
            f = ((a * s + b) * s + c) * s + d
            sn = np.fmin(np.fmax(s - f / ((3.0 * a * s + 2.0 * b) * s + c), 0.0), 1.0)
            s = np.where(np.abs(((a * sn + b) * sn + c) * sn + d) < np.abs(f), sn, s)
    if not cub.all():
        shp = s.shape[1:]
        bad = np.nonzero(~np.broadcast_to(cub, shp))
        s[(slice(None), *bad)] = _near_quadratic(
            *((v if v.shape == shp else np.broadcast_to(v, shp))[bad] for v in (a, b, c, d))
        )
    return s


_OFF3 = np.array([0.0, _TWO_PI_3, -_TWO_PI_3])


def _near_quadratic_scalar(a: float, b: float, c: float, d: float) -> list[float]:
    """Scalar version of :func:`_near_quadratic` (plain floats, for a handful of entries)."""
    if not all(math.isfinite(v) for v in (a, b, c, d)):
        return [0.0, 0.0, 0.0]
    if abs(b) <= 1e-14 * (abs(c) + abs(d)):
        roots = [-d / c if c != 0 else 0.0]
    else:
        disc = c * c - 4.0 * b * d
        if disc >= 0:
            q = -0.5 * (c + math.copysign(math.sqrt(disc), c))
            roots = [q / b, d / q if q != 0 else 0.0]
        else:
            roots = [-0.5 * c / b]
    out = []
    for r in roots:
        s = min(max(r, 0.0), 1.0)
        for _ in range(6):
            f = ((a * s + b) * s + c) * s + d
            fp = (3.0 * a * s + 2.0 * b) * s + c
            if fp == 0:
                break
            sn = min(max(s - f / fp, 0.0), 1.0)
            if abs(((a * sn + b) * sn + c) * sn + d) >= abs(f):
                break
            s = sn
        out.append(s)
    return (out + [out[0]] * 3)[:3]


def _near_quadratic(a: _Arr, b: _Arr, c: _Arr, d: _Arr) -> _Arr:
    """Roots in ``[0, 1]`` of a cubic whose leading coefficient is small: ``(3, k)``.

    A few entries (the usual case) go through ``numpy.roots`` one by one (cheaper than the
    vectorised path's fixed overhead); more take the quadratic's roots + Newton steps.
    """
    if a.size <= 8:
        out = np.zeros((3, a.size))
        for i in range(a.size):
            out[:, i] = _near_quadratic_scalar(float(a[i]), float(b[i]), float(c[i]), float(d[i]))
        return out
    quad = _quadratic_candidates(b, c, d)
    s = np.stack([quad[0], quad[1], quad[0]])
    for _ in range(6):
        f = ((a * s + b) * s + c) * s + d
        fp = (3.0 * a * s + 2.0 * b) * s + c
        with np.errstate(divide="ignore", invalid="ignore"):
            sn = np.clip(s - f / fp, 0.0, 1.0)
        sn = np.where(np.isfinite(sn), sn, s)
        fn = ((a * sn + b) * sn + c) * sn + d
        s = np.where(np.abs(fn) < np.abs(f), sn, s)
    return s


# --------------------------------------------------------------------------------------------
# Peaks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Peaks:
    """Exact extreme values of a batch of 3-5-3 trajectories.

    Arrays have shape ``(m, n)`` (batch, joints), or ``(m, n, 3)`` per piece when computed with
    ``per_piece=True``. ``q_min``, ``q_max`` (rad) are signed; ``qd`` (rad/s), ``qdd``
    (rad/s^2), ``qddd`` (rad/s^3) are peaks of absolute values. A field not requested is None.
    """

    q_min: _Arr | None
    q_max: _Arr | None
    qd: _Arr | None
    qdd: _Arr | None
    qddd: _Arr | None

    def squeeze_batch(self) -> Peaks:
        """Drop the leading batch axis of length 1: ``(1, n) -> (n,)``."""
        f = lambda a: None if a is None else a[0]  # noqa: E731
        return Peaks(f(self.q_min), f(self.q_max), f(self.qd), f(self.qdd), f(self.qddd))


def _prepare(waypoints: ArrayLike, durations: ArrayLike, validate: bool):
    """Waypoints -> ``(n, 4)``; durations -> ``(m, 1, 3)`` (shared) or ``(m, n, 3)``."""
    if validate:
        w = validate_waypoints(waypoints)
        t = validate_durations(durations)
    else:
        w = np.asarray(waypoints, dtype=float)
        t = np.asarray(durations, dtype=float)
    x = w[:, None] if w.ndim == 1 else w
    x = x.T  # (n, 4)
    n = x.shape[0]
    if t.ndim == 1:
        t = t[None, None, :]
    elif t.ndim == 2:
        t = t[:, None, :]
    elif t.ndim == 3:
        if t.shape[1] not in (1, n):
            raise InputError(
                f"per-joint durations must have shape (m, {n}, 3), got shape {t.shape}"
            )
    else:
        raise InputError(f"durations must have shape (3,), (m, 3) or (m, n, 3), got {t.shape}")
    return x, t


def compute_peaks(
    waypoints: ArrayLike,
    durations: ArrayLike,
    which: tuple[str, ...] = ("q", "qd", "qdd", "qddd"),
    per_piece: bool = False,
    validate: bool = True,
) -> Peaks:
    """Exact peaks for a batch of duration triples.

    Parameters
    ----------
    waypoints:
        ``(4,)`` or ``(4, n)`` (rad).
    durations:
        ``(3,)``, ``(m, 3)`` (one triple per candidate, shared by all joints) or ``(m, n, 3)``
        (s).
    which:
        subset of ``("q", "qd", "qdd", "qddd")`` to compute (others come back None).
    per_piece:
        return ``(m, n, 3)`` arrays, one value per piece, instead of ``(m, n)``.
    validate:
        check the inputs (set False on a hot path whose inputs are known to be good).
    """
    x, t = _prepare(waypoints, durations, validate)
    return _peaks_batched(x, t, set(which), per_piece)


# The normalised quintic is linear in the features F = [D, d1 r1, d1 r1^2, d3 r3, d3 r3^2]
# (D = x2 - x1, d1 = x1 - x0, d3 = x3 - x2, r1 = t2 / t1, r3 = t2 / t3); rows b1..b5.
_KB = np.array(
    [
        [0.0, 3.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 3.0, 0.0, 0.0],
        [10.0, -18.0, -9.0, -12.0, -3.0],
        [-15.0, 24.0, 9.0, 21.0, 6.0],
        [6.0, -9.0, -3.0, -9.0, -3.0],
    ]
)
_B1, _B2, _B3, _B4, _B5 = (_KB[i] for i in range(5))
#: Rows: first derivative (b1, 2 b2, 3 b3, 4 b4, 5 b5), second (2 b2, 6 b3, 12 b4, 20 b5),
#: third (6 b3, 24 b4, 60 b5) of the normalised quintic, as linear maps of the features.
_KD = np.stack(
    [
        _B1, 2 * _B2, 3 * _B3, 4 * _B4, 5 * _B5,
        2 * _B2, 6 * _B3, 12 * _B4, 20 * _B5,
        6 * _B3, 24 * _B4, 60 * _B5,
    ]
)  # fmt: skip


#: Largest number of (candidate, joint) pairs handled in one block: keeps the working set in
#: cache and the (12, 5) x (5, K) product on the single-threaded BLAS path (multi-threaded
#: BLAS on a small product was measured 400x slower on a busy machine).
_BLOCK = 4096


def _peaks_batched(
    x: _Arr,
    t: _Arr,
    which: set[str],
    per_piece: bool,
    pos_bounds: tuple[_Arr, _Arr] | None = None,
) -> Peaks:
    """:func:`_peaks` over ``t`` ``(m, 1 or n, 3)`` in blocks of at most ``_BLOCK`` pairs."""
    m = t.shape[0]
    step = max(1, _BLOCK // x.shape[0])
    if m <= step:
        return _peaks(x, t[..., 0], t[..., 1], t[..., 2], which, per_piece, pos_bounds)
    parts = [
        _peaks(x, tb[..., 0], tb[..., 1], tb[..., 2], which, per_piece, pos_bounds)
        for tb in (t[i : i + step] for i in range(0, m, step))
    ]
    cat = lambda name: (  # noqa: E731
        None
        if getattr(parts[0], name) is None
        else np.concatenate([getattr(pp, name) for pp in parts], axis=0)
    )
    return Peaks(cat("q_min"), cat("q_max"), cat("qd"), cat("qdd"), cat("qddd"))


def _peaks(
    x: _Arr,
    t1: _Arr,
    t2: _Arr,
    t3: _Arr,
    which: set[str],
    per_piece: bool,
    pos_bounds: tuple[_Arr, _Arr] | None = None,
) -> Peaks:
    """Kernel of :func:`compute_peaks`: ``x`` ``(n, 4)``, durations broadcast to ``(m, n)``."""
    x0, x1, x2, x3 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    d1 = x1 - x0
    d3 = x3 - x2
    ad1 = np.abs(d1)
    ad3 = np.abs(d3)
    h = t2
    r1 = h / t1
    r3 = h / t3
    f1 = d1 * r1
    f3 = d3 * r3
    shape = f1.shape if f1.shape == f3.shape else np.broadcast_shapes(f1.shape, f3.shape)
    feat = np.empty((5, *shape))
    feat[0] = x2 - x1
    feat[1] = f1
    feat[2] = f1 * r1
    feat[3] = f3
    feat[4] = f3 * r3
    g = (_KD @ feat.reshape(5, -1)).reshape((12, *shape))
    qd = qdd = qddd = q_min = q_max = None
    if "qddd" in which:
        j0, j1, j2 = g[9], g[10], g[11]  # third derivative = j0 + j1 s + j2 s^2
        with np.errstate(divide="ignore", invalid="ignore"):
            sv = np.fmin(np.fmax(-0.5 * j1 / j2, 0.0), 1.0)
        jv = np.maximum(
            np.maximum(np.abs(j0), np.abs(j0 + j1 + j2)), np.abs(j0 + (j1 + j2 * sv) * sv)
        )
        jq = jv / (h * h * h)
        c1 = 6.0 * ad1 / (t1 * t1 * t1)
        c3 = 6.0 * ad3 / (t3 * t3 * t3)
        if per_piece:
            qddd = np.stack(np.broadcast_arrays(c1, jq, c3), axis=-1)
        else:
            qddd = np.maximum(np.maximum(c1, c3), jq)
    s_acc = None
    if "qdd" in which:
        # interior extrema of the second derivative at the roots of the third; its end values
        # are the cubics' knot values
        s_acc = _quadratic_candidates(g[11], g[10], g[9])
        s = s_acc
        val = np.abs(g[5] + (g[6] + (g[7] + g[8] * s) * s) * s).max(axis=0)
        aq = val / (h * h)
        c1 = 6.0 * ad1 / (t1 * t1)
        c3 = 6.0 * ad3 / (t3 * t3)
        if per_piece:
            ends = np.maximum(np.abs(g[5]), np.abs(g[5] + g[6] + g[7] + g[8])) / (h * h)
            qdd = np.stack(np.broadcast_arrays(c1, np.maximum(aq, ends), c3), axis=-1)
        else:
            qdd = np.maximum(np.maximum(c1, c3), aq)
    s_vel = None
    if "qd" in which or "q" in which:
        s_vel = _cubic_candidates(g[8], g[7], g[6], g[5], newton=False)
    if "qd" in which:
        # interior extrema of the velocity at the roots of the second derivative; its end
        # values are the cubics' knot values 3 d1 / t1 and 3 d3 / t3
        s = s_vel if s_acc is None else np.concatenate([s_vel, s_acc])
        val = np.abs(g[0] + (g[1] + (g[2] + (g[3] + g[4] * s) * s) * s) * s).max(axis=0)
        vq = val / h
        c1 = 3.0 * ad1 / t1
        c3 = 3.0 * ad3 / t3
        if per_piece:
            qd = np.stack(np.broadcast_arrays(c1, np.maximum(vq, np.maximum(c1, c3)), c3), -1)
        else:
            qd = np.maximum(np.maximum(c1, c3), vq)
    if "q" in which:
        b0 = np.broadcast_to(x1, shape)
        bs = [b0] + [np.tensordot(_KB[i], feat, axes=1) for i in range(5)]
        qmin5, qmax5 = _quintic_range(*bs, s_vel, pos_bounds)
        lo1 = np.broadcast_to(np.minimum(x0, x1), shape)
        hi1 = np.broadcast_to(np.maximum(x0, x1), shape)
        lo3 = np.broadcast_to(np.minimum(x2, x3), shape)
        hi3 = np.broadcast_to(np.maximum(x2, x3), shape)
        if per_piece:
            q_min = np.stack([lo1, qmin5, lo3], axis=-1)
            q_max = np.stack([hi1, qmax5, hi3], axis=-1)
        else:
            q_min = np.minimum(np.minimum(lo1, lo3), qmin5)
            q_max = np.maximum(np.maximum(hi1, hi3), qmax5)
    return Peaks(q_min, q_max, qd, qdd, qddd)


_BERN = np.array(
    [[math.comb(j, k) / math.comb(5, k) if k <= j else 0.0 for k in range(6)] for j in range(6)]
)


def _quintic_range(
    b0, b1, b2, b3, b4, b5, extra: _Arr | None, pos_bounds: tuple[_Arr, _Arr] | None = None
) -> tuple[_Arr, _Arr]:
    """Min and max of ``p(s) = sum b_k s^k`` on ``[0, 1]``, broadcast shape ``(m, n)``.

    Roots of the quartic ``p'`` from batched companion matrices, polished by Newton steps;
    ``extra`` candidate points (e.g. roots of ``p''``) are added (harmless, any point of
    ``[0, 1]`` is a valid candidate). With ``pos_bounds = (lower (n,), upper (n,))`` the
    Bernstein hull (min / max of the Bernstein coefficients of the two halves ``[0, 1/2]``,
    ``[1/2, 1]``, which bounds ``p``) is computed first, and the exact roots only where the
    hull leaves ``[lower, upper]``; elsewhere the returned values are the hull (a bound that
    already proves the range check passes).
    """
    shape = np.broadcast_shapes(*(np.shape(v) for v in (b0, b1, b2, b3, b4, b5)))
    bs_full = [np.broadcast_to(v, shape).ravel() for v in (b0, b1, b2, b3, b4, b5)]
    bern = _BERN @ np.stack(bs_full)  # (6, K) Bernstein coefficients, contiguous rows
    # one de Casteljau split at s = 1/2: the two halves' hulls are much tighter
    rows = list(bern)
    pts = [rows[0], rows[5]]
    for _ in range(5):
        rows = [0.5 * (u + v) for u, v in zip(rows[:-1], rows[1:], strict=True)]
        pts.extend((rows[0], rows[-1]))
    halves = np.stack(pts)  # (12, K)
    hull_lo = halves.min(axis=0)
    hull_hi = halves.max(axis=0)
    if pos_bounds is None:
        sel = np.arange(bern.shape[1])
    else:
        lo = np.broadcast_to(pos_bounds[0], shape).ravel()
        up = np.broadcast_to(pos_bounds[1], shape).ravel()
        sel = np.nonzero((hull_lo < lo) | (hull_hi > up))[0]
    out_lo = hull_lo.copy()
    out_hi = hull_hi.copy()
    if sel.size == 0:
        return out_lo.reshape(shape), out_hi.reshape(shape)
    bs = [v[sel] for v in bs_full]
    if extra is not None:
        extra = extra.reshape(extra.shape[0], -1)[:, sel]
    k = sel.size
    # derivative coefficients, ascending: p'(s) = sum_{k=0}^{4} e_k s^k
    e = np.stack([bs[1], 2 * bs[2], 3 * bs[3], 4 * bs[4], 5 * bs[5]], axis=1)  # (k, 5)
    scale = np.abs(e).max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    en = e / scale[:, None]
    cands = [np.zeros(k), np.ones(k)]
    if extra is not None:
        cands.extend(list(extra))
    # companion matrices for the leading non-negligible degree (4, 3, 2, 1)
    deg = np.full(k, 0)
    for dg in (1, 2, 3, 4):
        deg = np.where(np.abs(en[:, dg]) > 1e-12, dg, deg)
    roots = np.zeros((k, 4))
    for dg in (1, 2, 3, 4):
        idx = np.nonzero(deg == dg)[0]
        if idx.size == 0:
            continue
        lead = en[idx, dg]
        comp = np.zeros((idx.size, dg, dg))
        comp[:, 0, :] = -en[idx, dg - 1 :: -1][:, :dg] / lead[:, None]
        if dg > 1:
            comp[:, np.arange(1, dg), np.arange(dg - 1)] = 1.0
        roots[idx, :dg] = np.linalg.eigvals(comp).real
    roots = np.clip(np.where(np.isfinite(roots), roots, 0.0), 0.0, 1.0)
    e0, e1, e2, e3, e4 = (en[:, i, None] for i in range(5))

    def dp(r):
        return e0 + r * (e1 + r * (e2 + r * (e3 + r * e4)))

    for _ in range(3):  # Newton polish on p', each step kept only where it lowers |p'|
        f = dp(roots)
        fp = e1 + roots * (2.0 * e2 + roots * (3.0 * e3 + roots * 4.0 * e4))
        with np.errstate(divide="ignore", invalid="ignore"):
            rn = np.clip(roots - f / fp, 0.0, 1.0)
        rn = np.where(np.isfinite(rn), rn, roots)
        roots = np.where(np.abs(dp(rn)) < np.abs(f), rn, roots)
    allc = np.concatenate([np.stack(cands, axis=1), roots], axis=1)  # (k, c)
    c0, c1, c2, c3, c4, c5 = (v[:, None] for v in bs)
    vals = c0 + allc * (c1 + allc * (c2 + allc * (c3 + allc * (c4 + allc * c5))))
    out_lo[sel] = vals.min(axis=1)
    out_hi[sel] = vals.max(axis=1)
    return out_lo.reshape(shape), out_hi.reshape(shape)


# --------------------------------------------------------------------------------------------
# Feasibility
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FeasibilityReport:
    """Result of :func:`check_feasibility` for ``m`` candidates and ``n`` joints.

    Attributes
    ----------
    feasible: ``(m,)`` bool, every limit of every joint satisfied.
    excess_position: ``(m, n)`` rad outside ``[lower, upper]`` (0 when inside or no limit).
    excess_velocity, excess_acceleration, excess_jerk: ``(m, n)`` peak minus limit in rad/s,
        rad/s^2, rad/s^3 (0 when within the limit or no limit).
    violation: ``(m,)`` sum over joints and limits of the RELATIVE excess (excess / limit;
        position excess / (upper - lower), or / 1 rad when the range is open); 0 iff feasible.
    peaks: the exact :class:`Peaks` (``(m, n)``) of the limited quantities. For speed,
        ``q_min`` / ``q_max`` of a quintic whose Bernstein hull already lies inside the range
        are that hull (a bound); wherever the range check could fail they are exact, so
        ``excess_position`` is always exact.
    """

    feasible: NDArray[np.bool_]
    excess_position: _Arr
    excess_velocity: _Arr
    excess_acceleration: _Arr
    excess_jerk: _Arr
    violation: _Arr
    peaks: Peaks


def check_feasibility(
    waypoints: ArrayLike,
    durations: ArrayLike,
    limits: JointLimits,
    validate: bool = True,
) -> FeasibilityReport:
    """Check every limit exactly for a batch of duration triples.

    Parameters
    ----------
    waypoints: ``(4,)`` or ``(4, n)`` (rad).
    durations: ``(m, 3)`` triples shared by all joints, ``(m, n, 3)`` per joint, or ``(3,)``
        (s).
    limits: :class:`JointLimits` of the ``n`` joints.
    validate: check the inputs (the timing problems pass False on their hot path).
    """
    x, t = _prepare(waypoints, durations, validate)
    n = x.shape[0]
    if limits.n != n:
        raise InputError(f"limits are for {limits.n} joints but waypoints have {n} joints")
    which = list(limits.limited)
    lo = limits.lower if limits.lower is not None else np.full(n, -np.inf)
    up = limits.upper if limits.upper is not None else np.full(n, np.inf)
    pk = _peaks_batched(x, t, set(which), False, (lo, up))
    m = t.shape[0]
    zeros = np.zeros((m, n))
    viol = np.zeros(m)

    def exceed(peak, lim):
        ex = np.maximum(peak - lim, 0.0)
        with np.errstate(invalid="ignore"):
            rel = np.where(np.isfinite(lim), ex / lim, 0.0)
        return ex, rel.sum(axis=1)

    ev = ea = ej = ep = zeros
    if pk.qd is not None:
        ev, r = exceed(pk.qd, limits.velocity)
        viol = viol + r
    if pk.qdd is not None:
        ea, r = exceed(pk.qdd, limits.acceleration)
        viol = viol + r
    if pk.qddd is not None:
        ej, r = exceed(pk.qddd, limits.jerk)
        viol = viol + r
    if pk.q_min is not None:
        ep = np.maximum(np.maximum(lo - pk.q_min, pk.q_max - up), 0.0)
        span = up - lo
        span = np.where(np.isfinite(span) & (span > 0), span, 1.0)
        viol = viol + (ep / span).sum(axis=1)
    viol = np.where(np.isnan(viol), np.inf, viol)
    return FeasibilityReport(
        feasible=viol <= 0.0,
        excess_position=ep,
        excess_velocity=ev,
        excess_acceleration=ea,
        excess_jerk=ej,
        violation=viol,
        peaks=pk,
    )
