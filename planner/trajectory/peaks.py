"""Exact peaks of batched polynomial pieces (degree <= 5), no sampling.

A piece is a polynomial of degree <= 5 in its own LOCAL time ``tau in [0, h]`` (s), given by
six ascending coefficients. On ``[0, h]`` the extreme values of ``q`` and of ``|qd|``, ``|qdd|``,
``|qddd|`` lie at the end points or at the real roots (inside the piece) of the next derivative.
Everything is computed in normalised time ``s = tau / h`` (``b_k = c_k h^k``, then
``q^(r)(tau) = p^(r)(s) / h^r``), vectorised over any batch of pieces:

=========  ===========================  ==============================  =======================
quantity   quintic piece                quartic piece                   cubic (or lower) piece
=========  ===========================  ==============================  =======================
``qddd``   vertex of the quadratic      ends (linear)                   constant
``qdd``    roots of the quadratic       vertex of the quadratic         ends (linear)
           ``p'''`` (stable formula)
``qd``     roots of the cubic ``p''``   roots of the quadratic ``p''``  vertex of the quadratic
           (closed form) + roots of
           ``p'''``
``q``      roots of the quartic ``p'``  roots of the cubic ``p'``       roots of the quadratic
           (companion + Newton;
           Bernstein hull first when
           ``pos_bounds`` is given)
=========  ===========================  ==============================  =======================

Every candidate point lies in ``[0, 1]``, so an imprecise or spurious candidate can never
over-estimate a peak, and the end points are always candidates.

:func:`piece_peaks` is the general kernel (any number of pieces of any degree <= 5, e.g. the
N-point family of :mod:`planner.trajectory.piecewise`). :func:`peaks_353` is the tuned kernel of
the paper's 3-5-3 trajectory (four waypoints), which exploits its closed form; both agree (see
``tests/test_peaks.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = ["Peaks", "QUANTITIES", "check_which", "piece_peaks", "peaks_353"]

_Arr = NDArray[np.float64]

#: The quantities a peak computation can be asked for: position range, |velocity|,
#: |acceleration|, |jerk|.
QUANTITIES = ("q", "qd", "qdd", "qddd")


def check_which(which: Iterable[str]) -> frozenset[str]:
    """``which`` as a frozenset of names from :data:`QUANTITIES`; InputError otherwise."""
    if isinstance(which, str):
        which = (which,)
    try:
        names = frozenset(which)
    except TypeError:
        raise InputError(
            f"which must be an iterable of names among {QUANTITIES}, got {which!r}"
        ) from None
    bad = sorted(str(w) for w in names - set(QUANTITIES))
    if bad:
        raise InputError(f"which must name quantities among {QUANTITIES}, got {bad[0]!r}")
    return names


# --------------------------------------------------------------------------------------------
# Peaks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Peaks:
    """Exact extreme values of a batch of trajectories (or of polynomial pieces).

    Arrays have shape ``(..., n)`` (e.g. ``(m, n)``: batch, joints), or ``(..., n, P)`` per
    piece when computed with ``per_piece=True``. ``q_min``, ``q_max`` (rad) are signed;
    ``qd`` (rad/s), ``qdd`` (rad/s^2), ``qddd`` (rad/s^3) are peaks of absolute values. A field
    not requested is None.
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
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and math.isfinite(d)):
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

    A few entries (the usual case) go one by one through :func:`_near_quadratic_scalar` in
    plain floats (cheaper than the vectorised path's ~100 numpy calls up to ~16 entries);
    more take the vectorised quadratic's roots + Newton steps.
    """
    if a.size <= 16:
        rows = [
            _near_quadratic_scalar(*v)
            for v in zip(a.tolist(), b.tolist(), c.tolist(), d.tolist(), strict=True)
        ]
        return np.array(rows, dtype=float).T.reshape(3, a.size)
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


_BERN = np.array(
    [[math.comb(j, k) / math.comb(5, k) if k <= j else 0.0 for k in range(6)] for j in range(6)]
)


def _quintic_range(
    b0,
    b1,
    b2,
    b3,
    b4,
    b5,
    extra: _Arr | Callable[[NDArray[np.intp]], _Arr] | None,
    pos_bounds: tuple[_Arr, _Arr] | None = None,
    hull: tuple[_Arr, _Arr] | None = None,
) -> tuple[_Arr, _Arr]:
    """Min and max of ``p(s) = sum b_k s^k`` on ``[0, 1]``, broadcast shape ``(m, n)``.

    ``extra``: the roots of ``p''`` in ``[0, 1]`` (every caller has them): the roots of the
    quartic ``p'`` are then found in the brackets they make (:func:`_range_bracketed`);
    without ``extra``, from batched companion matrices polished by Newton steps
    (:func:`_range_exact`). ``extra`` may also be a function of the flat indices
    of the entries that need exact roots returning their ``(c, k)`` candidates (so that it is
    computed only there). With ``pos_bounds = (lower (n,), upper (n,))`` the
    Bernstein hull (min / max of the Bernstein coefficients of the two halves ``[0, 1/2]``,
    ``[1/2, 1]``, which bounds ``p``) is computed first, and the exact roots only where the
    hull leaves ``[lower, upper]``; elsewhere the returned values are the hull (a bound that
    already proves the range check passes). ``hull``: that hull ``(lo, hi)`` (flat) when
    the caller has it already.
    """
    shape = np.broadcast_shapes(*(np.shape(v) for v in (b0, b1, b2, b3, b4, b5)))
    bs_full = [np.broadcast_to(v, shape).ravel() for v in (b0, b1, b2, b3, b4, b5)]
    if hull is None:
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
    else:
        hull_lo, hull_hi = hull
    if pos_bounds is None:
        sel = np.arange(hull_lo.shape[0])
    else:
        lo = np.broadcast_to(pos_bounds[0], shape).ravel()
        up = np.broadcast_to(pos_bounds[1], shape).ravel()
        sel = np.nonzero((hull_lo < lo) | (hull_hi > up))[0]
    out_lo = hull_lo.copy()
    out_hi = hull_hi.copy()
    if sel.size == 0:
        return out_lo.reshape(shape), out_hi.reshape(shape)
    bs = [v[sel] for v in bs_full]
    if callable(extra):
        extra = extra(sel)
    elif extra is not None:
        extra = extra.reshape(extra.shape[0], -1)[:, sel]
    if extra is None:
        out_lo[sel], out_hi[sel] = _range_exact(bs, None)
    else:  # extra holds the roots of p'': the brackets of the roots of p'
        out_lo[sel], out_hi[sel] = _range_bracketed(bs, extra)
    return out_lo.reshape(shape), out_hi.reshape(shape)


def _range_exact(bs: list[_Arr], extra: _Arr | None) -> tuple[_Arr, _Arr]:
    """Exact ``(min, max)`` ``(k,)`` on ``[0, 1]`` of the quintics ``sum bs[i] s^i`` (``bs``
    six ``(k,)`` arrays): the roots of ``p'`` (batched companion eigenvalues + Newton polish),
    the end points and the ``extra`` ``(c, k)`` candidates (see :func:`_quintic_range`)."""
    k = bs[0].shape[0]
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
    return vals.min(axis=1), vals.max(axis=1)


def _range_bracketed(bs: list[_Arr], crit: _Arr) -> tuple[_Arr, _Arr]:
    """As :func:`_range_exact` (exact ``(min, max)`` ``(k,)`` on ``[0, 1]`` of the quintics
    ``sum bs[i] s^i``), without eigenvalues: ``crit`` ``(c, k)`` are the roots of ``p''`` in
    ``[0, 1]`` (:func:`_cubic_candidates`), so ``p'`` is monotone between consecutive ones and
    each of those intervals where ``p'`` changes sign holds exactly one root of ``p'``, found
    by Newton steps kept inside the shrinking bracket (bisection when a step leaves it) until
    the step or the bracket is below 1e-12 (at most 40 steps: the bracket alone is then below
    1e-12). The
    candidates are the end points, ``crit`` and those roots; a value's error is quadratic in
    its root's (~1e-24 relative)."""
    k = bs[0].shape[0]
    e0, e1, e2, e3, e4 = bs[1], 2.0 * bs[2], 3.0 * bs[3], 4.0 * bs[4], 5.0 * bs[5]
    knots = np.sort(np.concatenate([np.zeros((1, k)), crit, np.ones((1, k))]), axis=0)
    lo, hi = knots[:-1], knots[1:]  # (c + 1, k)

    def dp(s, c0, c1, c2, c3, c4):
        return c0 + s * (c1 + s * (c2 + s * (c3 + s * c4)))

    flo = dp(lo, e0, e1, e2, e3, e4)
    fhi = dp(hi, e0, e1, e2, e3, e4)
    roots = lo.copy()
    ii = np.nonzero(flo * fhi < 0.0)
    if ii[0].size:
        cols = ii[1]
        c = [v[cols] for v in (e0, e1, e2, e3, e4)]
        a, b, fa = lo[ii], hi[ii], flo[ii]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = a - fa * (b - a) / (fhi[ii] - fa)  # secant start, inside the bracket
            s = np.where((s > a) & (s < b), s, 0.5 * (a + b))
            for _ in range(40):
                f = dp(s, *c)
                left = (f > 0.0) == (fa > 0.0)
                a = np.where(left, s, a)
                fa = np.where(left, f, fa)
                b = np.where(left, b, s)
                fp = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * 4.0 * c[4]))
                step = f / fp
                # converged: the Newton step (or the bracket) is below 1e-12 (NaN stops too)
                done = ~(np.abs(step) > 1e-12) | ~(b - a > 1e-12)
                sn = s - step
                sn = np.where((sn > a) & (sn < b), sn, 0.5 * (a + b))
                s = np.where(done, s, sn)
                if done.all():
                    break
        roots[ii] = s
    allc = np.concatenate([knots, roots])  # (2 c + 3, k)
    c0, c1, c2, c3, c4, c5 = bs
    vals = c0 + allc * (c1 + allc * (c2 + allc * (c3 + allc * (c4 + allc * c5))))
    return vals.min(axis=0), vals.max(axis=0)


# --------------------------------------------------------------------------------------------
# The 3-5-3 kernel (four waypoints, closed form)
# --------------------------------------------------------------------------------------------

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


def peaks_353(
    x: _Arr,
    t: _Arr,
    which: set[str],
    per_piece: bool,
    pos_bounds: tuple[_Arr, _Arr] | None = None,
) -> Peaks:
    """Exact peaks of 3-5-3 trajectories (paper case, four waypoints), the tuned kernel.

    Parameters
    ----------
    x:
        ``(n, 4)`` waypoints of the ``n`` joints (rad), one row per joint.
    t:
        ``(m, 1, 3)`` duration triples shared by all joints or ``(m, n, 3)`` per joint (s);
        not validated (hot path).
    which:
        names from :data:`QUANTITIES` to compute (the others come back None).
    per_piece:
        return ``(m, n, 3)`` arrays (cubic, quintic, cubic) instead of ``(m, n)``.
    pos_bounds:
        ``(lower (n,), upper (n,))`` (rad): the quintic's position range is then exact only
        where its Bernstein hull leaves the range, elsewhere the (outer) hull is returned.

    Works in blocks of at most ``_BLOCK`` (candidate, joint) pairs; the quintic is taken in
    normalised time, as a linear map (``_KB``) of five features of the waypoints and durations.
    """
    m = t.shape[0]
    step = max(1, _BLOCK // x.shape[0])
    if m <= step:
        return _peaks_353_block(x, t[..., 0], t[..., 1], t[..., 2], which, per_piece, pos_bounds)
    parts = [
        _peaks_353_block(x, tb[..., 0], tb[..., 1], tb[..., 2], which, per_piece, pos_bounds)
        for tb in (t[i : i + step] for i in range(0, m, step))
    ]
    cat = lambda name: (  # noqa: E731
        None
        if getattr(parts[0], name) is None
        else np.concatenate([getattr(pp, name) for pp in parts], axis=0)
    )
    return Peaks(cat("q_min"), cat("q_max"), cat("qd"), cat("qdd"), cat("qddd"))


def _peaks_353_block(
    x: _Arr,
    t1: _Arr,
    t2: _Arr,
    t3: _Arr,
    which: set[str],
    per_piece: bool,
    pos_bounds: tuple[_Arr, _Arr] | None = None,
) -> Peaks:
    """One block of :func:`peaks_353`: ``x`` ``(n, 4)``, durations broadcast to ``(m, n)``."""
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
    rows = 12 if which & {"qdd", "qddd"} else 9  # the third derivative's rows only if asked
    g = (_KD[:rows] @ feat.reshape(5, -1)).reshape((rows, *shape))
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


# --------------------------------------------------------------------------------------------
# The general kernel (any pieces of degree <= 5)
# --------------------------------------------------------------------------------------------

#: Largest number of pieces :func:`piece_peaks` handles in one block (keeps the working set,
#: about 30 arrays of this length, in cache).
_PIECE_BLOCK = 8192


def _poly_at(coefs: tuple[_Arr, ...], s: _Arr) -> _Arr:
    """``sum_k coefs[k] s^k`` by Horner; ``coefs`` ``(L,)`` each, ``s`` ``(c, L)``."""
    r = coefs[-1] * np.ones_like(s)
    for ck in coefs[-2::-1]:
        r = r * s + ck
    return r


def _ends(s_list: list[_Arr], length: int) -> _Arr:
    """Stack candidate rows ``(c_i, L)`` after the two end points 0 and 1: ``(c, L)``."""
    return np.concatenate([np.zeros((1, length)), np.ones((1, length)), *s_list], axis=0)


def _linear_root(a1: _Arr, a0: _Arr) -> _Arr:
    """Root of ``a0 + a1 s`` clipped to ``[0, 1]`` (0 where there is none): ``(1, L)``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.fmin(np.fmax(-a0 / a1, 0.0), 1.0)  # fmax / fmin map NaN to 0
    return r[None, :]


def _kernel_quintic(b: _Arr, h: _Arr, names: frozenset[str], bounds) -> dict[str, _Arr]:
    """Peaks of quintic pieces: ``b`` ``(6, L)`` normalised coefficients, ``h`` ``(L,)`` (s)."""
    b0, b1, b2, b3, b4, b5 = b
    L = h.shape[0]
    out: dict[str, _Arr] = {}
    j = (6.0 * b3, 24.0 * b4, 60.0 * b5)  # p''' = j0 + j1 s + j2 s^2
    a = (2.0 * b2, 6.0 * b3, 12.0 * b4, 20.0 * b5)  # p''
    v = (b1, 2.0 * b2, 3.0 * b3, 4.0 * b4, 5.0 * b5)  # p'
    if "qddd" in names:
        with np.errstate(divide="ignore", invalid="ignore"):
            sv = np.fmin(np.fmax(-0.5 * j[1] / j[2], 0.0), 1.0)
        jv = np.maximum(
            np.maximum(np.abs(j[0]), np.abs(j[0] + j[1] + j[2])),
            np.abs(j[0] + (j[1] + j[2] * sv) * sv),
        )
        out["qddd"] = jv / (h * h * h)
    s_j = s_a = None
    if names & {"qdd", "qd"}:
        s_j = _quadratic_candidates(j[2], j[1], j[0])  # (2, L) roots of p'''
    if "qdd" in names:
        out["qdd"] = np.abs(_poly_at(a, _ends([s_j], L))).max(axis=0) / (h * h)
    if names & {"qd", "q"}:
        s_a = _cubic_candidates(a[3], a[2], a[1], a[0], newton=False)  # (3, L) roots of p''
    if "qd" in names:
        # the roots of p''' are extra candidates: a close pair of roots of p'' cannot be lost
        out["qd"] = np.abs(_poly_at(v, _ends([s_a, s_j], L))).max(axis=0) / h
    if "q" in names:
        out["q_min"], out["q_max"] = _quintic_range(b0, b1, b2, b3, b4, b5, s_a, bounds)
    return out


def _bernstein_matrix(deg: int) -> _Arr:
    """``(deg + 1, deg + 1)``: power coefficients on ``[0, 1]`` -> Bernstein coefficients."""
    return np.array(
        [
            [math.comb(j, k) / math.comb(deg, k) if k <= j else 0.0 for k in range(deg + 1)]
            for j in range(deg + 1)
        ]
    )


def _split_halves(rows: _Arr) -> _Arr:
    """Bernstein rows ``(d + 1, c)`` -> ``(2 d + 2, c)``: the Bernstein coefficients of the two
    halves ``[0, 1/2]`` then ``[1/2, 1]`` (one de Casteljau split; linear maps stay linear)."""
    cur = list(rows)
    left, right = [cur[0]], [cur[-1]]
    for _ in range(len(rows) - 1):
        cur = [0.5 * (u + v) for u, v in zip(cur[:-1], cur[1:], strict=True)]
        left.append(cur[0])
        right.append(cur[-1])
    return np.array(left + right[::-1])


def _derivative_matrix(order: int) -> _Arr:
    """``(6 - order, 6)``: quintic power coefficients -> those of the ``order``-th derivative."""
    out = np.zeros((6 - order, 6))
    for k in range(6 - order):
        out[k, k + order] = math.factorial(k + order) / math.factorial(k)
    return out


#: Linear maps of the normalised quintic coefficients ``b (6,)`` to the Bernstein coefficients
#: of the two halves of ``p`` (12 rows), ``p'`` (10) and ``p''`` (8). In each, row 0 is the
#: value at 0, row ``d`` (= row ``d + 1``) the value at 1/2 and the last row the value at 1.
_HALVES = {r: _split_halves(_bernstein_matrix(5 - r) @ _derivative_matrix(r)) for r in (0, 1, 2)}


_STACKED: dict[tuple[int, ...], _Arr] = {}


def _stacked_halves(orders: tuple[int, ...]) -> _Arr:
    """The rows of :data:`_HALVES` for ``orders``, stacked (cached)."""
    mat = _STACKED.get(orders)
    if mat is None:
        mat = _STACKED[orders] = np.ascontiguousarray(np.concatenate([_HALVES[r] for r in orders]))
    return mat


def _quintic_qd_exact(b: _Arr, h: _Arr) -> _Arr:
    """Exact ``max |q'|`` (rad/s) of quintic pieces, as :func:`_kernel_quintic` computes it."""
    L = h.shape[0]
    j = (6.0 * b[3], 24.0 * b[4], 60.0 * b[5])
    s_j = _quadratic_candidates(j[2], j[1], j[0])
    s_a = _cubic_candidates(20.0 * b[5], 12.0 * b[4], 6.0 * b[3], 2.0 * b[2], newton=False)
    v = (b[1], 2.0 * b[2], 3.0 * b[3], 4.0 * b[4], 5.0 * b[5])
    return np.abs(_poly_at(v, _ends([s_a, s_j], L))).max(axis=0) / h


def _quintic_qdd_exact(b: _Arr, h: _Arr) -> _Arr:
    """Exact ``max |q''|`` (rad/s^2) of quintic pieces, as :func:`_kernel_quintic`."""
    L = h.shape[0]
    s_j = _quadratic_candidates(60.0 * b[5], 24.0 * b[4], 6.0 * b[3])
    a = (2.0 * b[2], 6.0 * b[3], 12.0 * b[4], 20.0 * b[5])
    return np.abs(_poly_at(a, _ends([s_j], L))).max(axis=0) / (h * h)


#: Relative margin of the pruning test (a piece is skipped only when its bound is below the
#: entry's lower bound by this much: rounding cannot make a skipped piece the peak).
_PRUNE_MARGIN = 1e-12

#: Fewest quintic pieces for which the velocity / acceleration bounds are computed first
#: (below, every piece's roots: fewer numpy calls).
_PRUNE_MIN = 256

#: Columns per ``(30, 6) x (6, K)`` product: small enough for OpenBLAS's single-threaded path
#: (at K = 8192 it went multi-threaded and was measured 20x slower on the busy 2-core machine).
_PRODUCT_BLOCK = 2048


def _quintic_bounds(
    b: _Arr,
    h: _Arr,
    names: frozenset[str],
    derivs: list[tuple[str, int]],
) -> tuple[dict[str, _Arr], dict[str, _Arr], dict[str, _Arr], tuple[_Arr, _Arr] | None]:
    """Cheap per-piece bounds of quintic pieces, one small matrix product per block.

    ``b`` ``(6, L)`` normalised coefficients, ``h`` ``(L,)`` (s). Returns ``(lower, upper,
    exact, hull)``: for each ``(f, r)`` of ``derivs`` (``("qd", 1)``, ``("qdd", 2)``) a lower
    bound of ``max |p^(r)|`` on ``[0, 1]`` (its absolute value at 0, 1/2 and 1) and an upper
    bound (the largest absolute Bernstein coefficient of ``p^(r)`` on the two halves), both in
    normalised units (divide by ``h^r`` for physical ones); ``exact["qddd"]`` the exact jerk
    peak (rad/s^3, closed form) when ``"qddd"`` is in ``names``; ``hull`` the Bernstein hull of
    ``p`` on the two halves ``(lo, hi)`` when ``"q"`` is in ``names`` (else None).

    Works in blocks of :data:`_PRODUCT_BLOCK` pieces (small temporaries stay in cache and in
    the allocator's heap, and the product on OpenBLAS's single-threaded path).
    """
    total = h.shape[0]
    orders = ([0] if "q" in names else []) + [r for _, r in derivs]
    mat = _stacked_halves(tuple(orders)) if orders else None
    offs = dict(zip(orders, np.cumsum([0] + [_HALVES[r].shape[0] for r in orders]), strict=False))
    lower = {f: np.empty(total) for f, _ in derivs}
    upper = {f: np.empty(total) for f, _ in derivs}
    exact: dict[str, _Arr] = {}
    if "qddd" in names:
        exact["qddd"] = np.empty(total)
    hull = (np.empty(total), np.empty(total)) if "q" in names else None
    for a0 in range(0, total, _PRODUCT_BLOCK):
        sl = slice(a0, min(a0 + _PRODUCT_BLOCK, total))
        bl, hl = b[:, sl], h[sl]
        if "qddd" in names:
            j0, j1, j2 = 6.0 * bl[3], 24.0 * bl[4], 60.0 * bl[5]
            with np.errstate(divide="ignore", invalid="ignore"):
                sv = np.fmin(np.fmax(-0.5 * j1 / j2, 0.0), 1.0)
            jv = np.maximum(
                np.maximum(np.abs(j0), np.abs(j0 + j1 + j2)), np.abs(j0 + (j1 + j2 * sv) * sv)
            )
            np.divide(jv, hl * hl * hl, out=exact["qddd"][sl])
        if mat is None:
            continue
        rows = mat @ bl
        for f, r in derivs:
            o, nr = int(offs[r]), _HALVES[r].shape[0]
            beta = rows[o : o + nr]
            lo_f = lower[f][sl]  # the values at 0, 1 and 1/2
            np.maximum(np.abs(beta[0]), np.abs(beta[nr - 1]), out=lo_f)
            np.maximum(lo_f, np.abs(beta[nr // 2]), out=lo_f)
            np.maximum(beta.max(axis=0), -beta.min(axis=0), out=upper[f][sl])
        if hull is not None:
            o = int(offs[0])
            rows[o : o + 12].min(axis=0, out=hull[0][sl])
            rows[o : o + 12].max(axis=0, out=hull[1][sl])
    return lower, upper, exact, hull


def _quintic_exact(b: _Arr, h: _Arr, r: int, idx: NDArray[np.intp]) -> _Arr:
    """Exact ``max |p^(r)|`` (physical units) of the pieces ``idx`` (r = 1: rad/s, 2: rad/s^2),
    in blocks of :data:`_PRODUCT_BLOCK`."""
    exact = _quintic_qd_exact if r == 1 else _quintic_qdd_exact
    out = np.empty(idx.size)
    for i0 in range(0, idx.size, _PRODUCT_BLOCK):
        ib = idx[i0 : i0 + _PRODUCT_BLOCK]
        out[i0 : i0 + ib.size] = exact(np.take(b, ib, axis=1), h[ib])
    return out


def _halves_upper(b: _Arr, r: int) -> _Arr:
    """``(k,)`` the largest absolute Bernstein coefficient of ``p^(r)`` on the two halves
    ``[0, 1/2]``, ``[1/2, 1]`` of the quintics ``b`` ``(6, k)`` (normalised units): an upper
    bound of ``max |p^(r)|`` tighter than the whole interval's."""
    rows = _HALVES[r] @ b
    return np.maximum(rows.max(axis=0), -rows.min(axis=0))


def _halves_hull(b: _Arr) -> tuple[_Arr, _Arr]:
    """``(lo (k,), hi (k,))`` the Bernstein hull of the quintics ``b`` ``(6, k)`` on the two
    halves (bounds of ``p`` on ``[0, 1]``)."""
    rows = _HALVES[0] @ b
    return rows.min(axis=0), rows.max(axis=0)


def _quintic_positions(b: _Arr, bounds, hull: tuple[_Arr, _Arr]) -> tuple[_Arr, _Arr]:
    """``(q_min, q_max)`` ``(L,)`` of quintic pieces from their hull: exact (roots of ``p'``,
    the roots of ``p''`` as extra candidates) where the hull leaves ``bounds``."""

    def extra(sel: NDArray[np.intp]) -> _Arr:
        bs = np.take(b, sel, axis=1)
        return _cubic_candidates(20.0 * bs[5], 12.0 * bs[4], 6.0 * bs[3], 2.0 * bs[2], newton=False)

    return _quintic_range(*b, extra, bounds, hull=hull)


def _quintic_pruned(
    b: _Arr,
    h: _Arr,
    names: frozenset[str],
    bounds,
    lead_max: Callable[[str, _Arr], _Arr],
) -> dict[str, _Arr]:
    """Quintic pieces whose results are only REDUCED over the pieces of each batch entry.

    ``b`` ``(6, L)`` normalised coefficients, ``h`` ``(L,)`` (s), ``bounds`` as
    :func:`_kernel_quintic`. ``qd`` and ``qdd``: per piece first a lower bound of its peak
    and an upper bound (:func:`_quintic_bounds`); ``lead_max(f, lower)`` returns, per piece,
    the largest lower bound of its batch entry (over these pieces and the exact values of the
    entry's other pieces). A piece whose upper bound does not exceed it (nor its own lower
    bound) cannot hold the entry's peak and keeps its lower bound; the others get the exact
    value (:func:`_quintic_qd_exact`, :func:`_quintic_qdd_exact`). The maximum over an entry's
    pieces is therefore the exact peak (to rounding, ~1e-15 relative), while the per-piece
    values are not all exact. ``qddd`` and ``q`` are exact per piece as in
    :func:`_kernel_quintic` (``q`` with the same hull shortcut when ``bounds`` is given; the
    roots of ``p''`` only for the entries that need roots). Below :data:`_PRUNE_MIN` pieces
    every piece gets its exact value (no bounds).
    """
    total = h.shape[0]
    out: dict[str, _Arr] = {}
    every = [(f, r) for f, r in (("qd", 1), ("qdd", 2)) if f in names]
    # a small batch: the bounds would cost more numpy calls than the roots they save
    derivs = every if total >= _PRUNE_MIN else []
    lower, upper, exact, hull = _quintic_bounds(b, h, names, derivs)
    out.update(exact)
    for f, r in every:
        if not derivs:
            out[f] = (_quintic_qd_exact if r == 1 else _quintic_qdd_exact)(b, h)
            continue
        hr = h if r == 1 else h * h
        vals = lower[f] / hr
        thr = lead_max(f, vals)
        thr *= hr
        thr *= 1.0 - _PRUNE_MARGIN
        np.maximum(thr, lower[f], out=thr)
        idx = np.flatnonzero(upper[f] > thr)
        vals[idx] = _quintic_exact(b, h, r, idx)
        out[f] = vals
    if hull is not None:
        # the hull leaves the range for a few pieces only: their exact roots in one batch
        out["q_min"], out["q_max"] = _quintic_positions(b, bounds, hull)
    return out


def _kernel_quartic(b: _Arr, h: _Arr, names: frozenset[str], bounds) -> dict[str, _Arr]:
    """Peaks of pieces of degree <= 4 (``b[5]`` ignored); arguments as :func:`_kernel_quintic`.
    The position range is always exact (``bounds`` unused)."""
    b0, b1, b2, b3, b4 = b[:5]
    L = h.shape[0]
    out: dict[str, _Arr] = {}
    j = (6.0 * b3, 24.0 * b4)
    a = (2.0 * b2, 6.0 * b3, 12.0 * b4)
    v = (b1, 2.0 * b2, 3.0 * b3, 4.0 * b4)
    if "qddd" in names:
        out["qddd"] = np.maximum(np.abs(j[0]), np.abs(j[0] + j[1])) / (h * h * h)
    s_j = _linear_root(j[1], j[0])  # vertex of p''
    if "qdd" in names:
        out["qdd"] = np.abs(_poly_at(a, _ends([s_j], L))).max(axis=0) / (h * h)
    s_a = _quadratic_candidates(a[2], a[1], a[0]) if names & {"qd", "q"} else None
    if "qd" in names:
        out["qd"] = np.abs(_poly_at(v, _ends([s_a, s_j], L))).max(axis=0) / h
    if "q" in names:
        s_v = _cubic_candidates(v[3], v[2], v[1], v[0], newton=True)  # (3, L) roots of p'
        vals = _poly_at((b0, b1, b2, b3, b4), _ends([s_v, s_a], L))
        out["q_min"], out["q_max"] = vals.min(axis=0), vals.max(axis=0)
    return out


def _kernel_cubic(b: _Arr, h: _Arr, names: frozenset[str], bounds) -> dict[str, _Arr]:
    """Peaks of pieces of degree <= 3 (``b[4:]`` ignored); arguments as :func:`_kernel_quintic`.
    The position range is always exact (``bounds`` unused)."""
    b0, b1, b2, b3 = b[:4]
    L = h.shape[0]
    out: dict[str, _Arr] = {}
    if "qddd" in names:
        out["qddd"] = np.abs(6.0 * b3) / (h * h * h)
    if "qdd" in names:
        out["qdd"] = np.maximum(np.abs(2.0 * b2), np.abs(2.0 * b2 + 6.0 * b3)) / (h * h)
    v = (b1, 2.0 * b2, 3.0 * b3)
    s_a = _linear_root(6.0 * b3, 2.0 * b2)  # vertex of p'
    if "qd" in names:
        out["qd"] = np.abs(_poly_at(v, _ends([s_a], L))).max(axis=0) / h
    if "q" in names:
        s_v = _quadratic_candidates(v[2], v[1], v[0])  # (2, L) roots of p'
        vals = _poly_at((b0, b1, b2, b3), _ends([s_v, s_a], L))
        out["q_min"], out["q_max"] = vals.min(axis=0), vals.max(axis=0)
    return out


_KERNELS = {3: _kernel_cubic, 4: _kernel_quartic, 5: _kernel_quintic}
_FIELDS = ("q_min", "q_max", "qd", "qdd", "qddd")


def piece_peaks(
    coeffs: ArrayLike,
    durations: ArrayLike,
    which: Iterable[str] = QUANTITIES,
    per_piece: bool = False,
    pos_bounds: tuple[ArrayLike, ArrayLike] | None = None,
) -> Peaks:
    """Exact peaks of batched polynomial pieces, reduced over the pieces.

    Parameters
    ----------
    coeffs:
        ``(..., P, 6)`` coefficients of ``P`` pieces, ascending powers of each piece's local
        time ``tau`` (s); e.g. ``(m, n, P, 6)`` for m candidates of n joints. Pieces of lower
        degree have zeros in the top slots: a piece index whose top slots are zero over the
        whole batch goes through a cheaper kernel (cubic, quartic).
    durations:
        ``(..., P)`` piece durations (s), broadcast against ``coeffs[..., 0]`` (e.g.
        ``(m, 1, P)`` shared by all joints). Not validated (hot path): finite and > 0.
    which:
        names from :data:`QUANTITIES` (``"q"``, ``"qd"``, ``"qdd"``, ``"qddd"``); the fields of
        the others come back None.
    per_piece:
        return ``(..., P)`` arrays (one value per piece) instead of reducing over the pieces
        (min for ``q_min``, max for the others).
    pos_bounds:
        ``(lower, upper)`` (rad), each broadcast against the leading shape ``(...)`` (e.g.
        ``(n,)`` joint ranges for ``(m, n)``). A quintic piece's range is then computed exactly
        only where its Bernstein hull (two halves) leaves ``[lower, upper]``; elsewhere
        ``q_min`` / ``q_max`` are that hull, an outer bound that already proves the range check
        passes. Pieces of degree <= 4 are always exact.

    Returns
    -------
    :class:`Peaks` with ``(...)`` arrays (``(..., P)`` with ``per_piece``): ``q_min``, ``q_max``
    (rad), ``qd`` (rad/s), ``qdd`` (rad/s^2), ``qddd`` (rad/s^3).
    """
    names = check_which(which)
    c = np.asarray(coeffs, dtype=float)
    h = np.asarray(durations, dtype=float)
    if c.ndim < 2 or c.shape[-1] != 6:
        raise InputError(
            f"coeffs must have shape (..., P, 6) (pieces x 6 ascending coefficients), got "
            f"shape {c.shape}"
        )
    try:
        shape = np.broadcast_shapes(c.shape[:-1], h.shape)
    except ValueError:
        raise InputError(
            f"durations of shape {h.shape} do not broadcast against coeffs of shape {c.shape} "
            "(expected (..., P))"
        ) from None
    lead, n_pieces = shape[:-1], shape[-1]
    k = math.prod(lead)
    cf = np.broadcast_to(c, (*shape, 6)).reshape(k, n_pieces, 6)
    hf = np.broadcast_to(h, shape).reshape(k, n_pieces)
    bounds = None
    if pos_bounds is not None and "q" in names:
        bounds = tuple(
            np.broadcast_to(np.asarray(v, dtype=float), lead).reshape(k) for v in pos_bounds
        )
    # degree of each piece index over the whole batch (exact zeros in the top slots)
    top = np.any(cf[:, :, 4:] != 0.0, axis=0)  # (P, 2)
    deg = np.where(top[:, 1], 5, np.where(top[:, 0], 4, 3))
    want = [f for f in _FIELDS if (f[0:2] == "q_" and "q" in names) or f in names]
    res = {f: np.empty((k, n_pieces)) for f in want}
    # reduced over the pieces: the quintic pieces prune their velocity / acceleration roots
    # against the exact values of the other pieces, so they come last
    prune = not per_piece and names & {"qd", "qdd"} and bool(np.any(deg == 5))
    order = (3, 4, 5)
    for dg in order:
        cols = np.nonzero(deg == dg)[0]
        if cols.size == 0:
            continue
        pc = cols.size
        if cols[-1] - cols[0] + 1 == pc:  # a range of pieces (the usual case): a view
            cols = slice(int(cols[0]), int(cols[-1]) + 1)
        total = k * pc
        hh = hf[:, cols].reshape(total)
        cc = cf[:, cols, :].reshape(total, 6)
        # normalised coefficients b_k = c_k h^k, one contiguous row per power: (6, L)
        b = np.empty((6, total))
        b[0] = cc[:, 0]
        hk = hh
        for j in range(1, 6):
            np.multiply(cc[:, j], hk, out=b[j])
            if j < 5:
                hk = hk * hh
        bb = None if bounds is None else tuple(np.repeat(v, pc) for v in bounds)
        if dg == 5 and prune:
            other = np.delete(np.arange(n_pieces), cols)

            def lead_max(f: str, ends: _Arr, pc=pc, other=other) -> _Arr:
                best = ends.reshape(k, pc).max(axis=1)
                if other.size:
                    np.maximum(best, res[f][:, other].max(axis=1), out=best)
                return np.repeat(best, pc)

            got = _quintic_pruned(b, hh, names, bb, lead_max)
            for f in want:
                res[f][:, cols] = got[f].reshape(k, pc)
            continue
        kernel = _KERNELS[dg]
        parts: dict[str, list[_Arr]] = {f: [] for f in want}
        for a0 in range(0, total, _PIECE_BLOCK):
            sl = slice(a0, min(a0 + _PIECE_BLOCK, total))
            got = kernel(
                b[:, sl],
                hh[sl],
                names,
                None if bb is None else (bb[0][sl], bb[1][sl]),
            )
            for f in want:
                parts[f].append(got[f])
        for f in want:
            res[f][:, cols] = (
                parts[f][0] if len(parts[f]) == 1 else np.concatenate(parts[f])
            ).reshape(k, pc)
    fields: dict[str, _Arr | None] = dict.fromkeys(_FIELDS)
    for f in want:
        r = res[f]
        if per_piece:
            fields[f] = r.reshape(*lead, n_pieces)
        else:
            red = r.min(axis=1) if f == "q_min" else r.max(axis=1)
            fields[f] = red.reshape(lead)
    return Peaks(**fields)
