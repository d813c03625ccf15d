"""Exact peaks of polynomial pieces (planner.trajectory.peaks) against independent numbers.

* The general kernel ``piece_peaks`` on random and near-degenerate pieces of degree <= 5
  against a second implementation: numpy's companion-matrix roots of each derivative, one
  piece at a time.
* The family's peaks (``piecewise.compute_peaks``) against 10,000 samples per piece (numpy's
  own polynomial evaluation in local time): never below the samples, and within 1e-9 of the
  value scale of the sampled maximum refined by a bounded scalar maximiser, for random N and
  durations and near-degenerate cases (a joint that does not move, a dwell, very short and
  very long pieces).
* The general kernel agrees with the tuned 3-5-3 kernel (``peaks_353``) for N = 4, with and
  without position bounds (Bernstein-hull shortcut).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly
from scipy.optimize import minimize_scalar

from planner.errors import InputError
from planner.trajectory import peaks, piecewise
from planner.trajectory.peaks import Peaks, peaks_353, piece_peaks

FIELDS = ("q_min", "q_max", "qd", "qdd", "qddd")


# ======================================================================= oracle: numpy roots
def _oracle_piece(c: np.ndarray, h: float) -> dict[str, float]:
    """Peaks of one piece ``c`` (6 ascending coefficients, local time) on ``[0, h]`` from
    numpy's roots of each next derivative (near-real roots kept as candidates too)."""
    out = {}
    for r, name in ((0, "q"), (1, "qd"), (2, "qdd"), (3, "qddd")):
        f = npoly.polyder(c, r) if r else c
        g = npoly.polyder(f, 1)
        g = np.trim_zeros(g, "b")
        cand = [0.0, h]
        if g.size > 1:
            roots = npoly.polyroots(g)
            keep = np.abs(roots.imag) <= 1e-6 * max(1.0, h)
            cand += [float(np.clip(z.real, 0.0, h)) for z in roots[keep]]
        vals = npoly.polyval(np.array(cand), f)
        if name == "q":
            out["q_min"], out["q_max"] = float(vals.min()), float(vals.max())
        else:
            out[name] = float(np.abs(vals).max())
    return out


def _random_pieces(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` pieces of degrees 0..5 with random, clustered and repeated roots."""
    c = np.zeros((count, 6))
    h = rng.choice([1e-3, 0.1, 1.0, 7.0, 1e3], size=count)
    for i in range(count):
        kind = i % 6
        deg = int(rng.integers(0, 6))
        s = rng.uniform(-0.2, 1.2, 5) * h[i]
        if kind == 0:  # plain random, degree deg
            c[i, : deg + 1] = rng.normal(size=deg + 1) / h[i] ** np.arange(deg + 1)
        elif kind == 1:  # double root of the velocity inside the piece
            c[i, :6] = npoly.polyint(npoly.polyfromroots([s[0], s[0], s[1], s[2]]))[:6]
        elif kind == 2:  # double root of the acceleration
            c[i, :6] = npoly.polyint(npoly.polyfromroots([s[0], s[0], s[3]]), 2)[:6]
        elif kind == 3:  # two close roots of the velocity
            c[i, :6] = npoly.polyint(npoly.polyfromroots([s[1], s[1] + 1e-7 * h[i], s[3], s[4]]))
        elif kind == 4:  # a constant (a joint that does not move) or a straight line
            c[i, 0] = rng.normal()
            c[i, 1] = 0.0 if rng.random() < 0.5 else rng.normal()
        else:  # huge or tiny magnitudes
            c[i, : deg + 1] = rng.normal(size=deg + 1) * 10.0 ** rng.integers(-8, 9)
        c[i] *= 10.0 ** rng.integers(-3, 4)
    return c, h


def test_piece_peaks_equal_numpy_roots_oracle():
    rng = np.random.default_rng(20)
    c, h = _random_pieces(rng, 600)
    # one batch entry per piece, one piece each (degrees mixed within the batch)
    pk = piece_peaks(c[:, None, :], h[:, None])
    for i in range(c.shape[0]):
        ref = _oracle_piece(c[i], float(h[i]))
        scale = max(abs(ref["q_min"]), abs(ref["q_max"]))
        for f in FIELDS:
            got = float(getattr(pk, f)[i])
            sc = scale if f.startswith("q_") else ref[f]
            assert abs(got - ref[f]) <= 1e-10 * sc + 1e-300, (i, f, got, ref[f])


def test_piece_peaks_by_degree_kernels_agree_with_the_quintic_kernel():
    """Pieces whose top coefficients are zero across the batch go through the cubic / quartic
    kernels; forcing them through the quintic kernel (one quintic entry in the column) gives
    the same values."""
    rng = np.random.default_rng(21)
    for deg in (0, 1, 2, 3, 4):
        c = np.zeros((200, 6))
        c[:, : deg + 1] = rng.normal(size=(200, deg + 1))
        h = rng.uniform(0.1, 3.0, 200)
        cheap = piece_peaks(c[:, None, :], h[:, None])
        c2 = np.vstack([c, [[0, 0, 0, 0, 0, 1.0]]])  # one quintic in the same piece column
        full = piece_peaks(c2[:, None, :], np.append(h, 1.0)[:, None])
        for f in FIELDS:
            a, b = getattr(cheap, f), getattr(full, f)[:-1]
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max(), err_msg=f)


def test_piece_peaks_shapes_and_subsets():
    rng = np.random.default_rng(22)
    c = rng.normal(size=(5, 3, 4, 6))  # (m, n, P, 6)
    d = rng.uniform(0.5, 2, (5, 1, 4))  # shared by the joints
    pk = piece_peaks(c, d, which=("qd",))
    assert pk.qd.shape == (5, 3)
    assert pk.q_min is None and pk.qdd is None and pk.qddd is None
    pp = piece_peaks(c, d, which={"q", "qddd"}, per_piece=True)
    assert pp.q_min.shape == pp.qddd.shape == (5, 3, 4) and pp.qd is None
    np.testing.assert_array_equal(pp.q_min.min(axis=-1), piece_peaks(c, d, ["q"]).q_min)
    np.testing.assert_array_equal(pp.qddd.max(axis=-1), piece_peaks(c, d, ["qddd"]).qddd)
    # the blocks of _PIECE_BLOCK pieces give the same result as one block
    big_c = rng.normal(size=(3000, 4, 6))
    big_d = rng.uniform(0.5, 2.0, (3000, 4))
    whole = piece_peaks(big_c, big_d)
    parts = [piece_peaks(big_c[i : i + 300], big_d[i : i + 300]) for i in range(0, 3000, 300)]
    for f in FIELDS:
        np.testing.assert_array_equal(
            getattr(whole, f), np.concatenate([getattr(p, f) for p in parts])
        )


def test_piece_peaks_bad_input():
    with pytest.raises(InputError, match=r"coeffs must have shape \(\.\.\., P, 6\)"):
        piece_peaks(np.zeros((3, 5)), np.ones(3))
    with pytest.raises(InputError, match=r"do not broadcast"):
        piece_peaks(np.zeros((2, 3, 6)), np.ones((2, 4)))
    with pytest.raises(InputError, match=r"among \('q', 'qd', 'qdd', 'qddd'\), got 'jerk'"):
        piece_peaks(np.zeros((1, 6)), np.ones(1), which=("jerk",))


# ======================================================================= against dense samples
_SAMPLES = 10_000


def _cases() -> list[tuple[str, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(23)
    out = []
    for n_w in (2, 3, 4, 5, 6, 8, 12):
        for _ in range(2):
            out.append(
                (f"random N={n_w}", rng.uniform(-2, 2, (n_w, 2)), rng.uniform(0.1, 4, n_w - 1))
            )
    w = rng.uniform(-2, 2, (7, 2))
    w[:, 1] = 0.4  # a joint that does not move
    out.append(("still joint", w, rng.uniform(0.3, 3, 6)))
    w = rng.uniform(-2, 2, (8, 2))
    w[3] = w[2]  # a dwell: equal consecutive waypoints
    w[4] = w[2]
    out.append(("dwell", w, rng.uniform(0.3, 3, 7)))
    for n_w in (3, 6):
        w = rng.uniform(-2, 2, (n_w, 2))
        d = rng.uniform(0.5, 2, n_w - 1)
        d[n_w // 2 - 1] = 1e-3
        out.append((f"short piece N={n_w}", w, d))
        d = rng.uniform(0.5, 2, n_w - 1)
        d[n_w // 2 - 1] = 1e3
        out.append((f"long piece N={n_w}", w, d))
    out.append(
        ("short/long mix", rng.uniform(-1, 1, (6, 2)), np.array([1e-3, 1e3, 1e-2, 5.0, 1e-3]))
    )
    out.append(("tiny motion", 1e-9 * rng.uniform(-1, 1, (5, 2)), rng.uniform(0.2, 2, 4)))
    return out


def _refine(f, lo: float, hi: float) -> float:
    """max of f on [lo, hi] by a bounded scalar maximiser (Brent)."""
    if hi <= lo:
        return float(f(lo))
    res = minimize_scalar(
        lambda t: -f(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-14 * max(1.0, hi)}
    )
    return float(-res.fun)


@pytest.mark.parametrize(("label", "w", "d"), _cases(), ids=[c[0] for c in _cases()])
def test_family_peaks_against_dense_samples(label, w, d):
    n_w, n = w.shape
    pk = piecewise.compute_peaks(w, d, per_piece=True)  # (1, n, P)
    pk_all = piecewise.compute_peaks(w, d)  # (1, n)
    c = piecewise.coefficients(w.T, d)  # (n, P, 6)
    s = np.linspace(0.0, 1.0, _SAMPLES)
    for j in range(n):
        vals = {}
        for r, name in ((0, "q"), (1, "qd"), (2, "qdd"), (3, "qddd")):
            per = []
            for p in range(n_w - 1):
                coef = npoly.polyder(c[j, p], r) if r else c[j, p]
                per.append(npoly.polyval(s * d[p], coef))
            vals[name] = np.array(per)  # (P, samples)
        for f, sign, name in (
            ("q_min", -1.0, "q"),
            ("q_max", 1.0, "q"),
            ("qd", None, "qd"),
            ("qdd", None, "qdd"),
            ("qddd", None, "qddd"),
        ):
            v = vals[name] if sign is not None else np.abs(vals[name])
            sv = sign * v if sign is not None else v
            scale = float(np.abs(vals[name]).max())
            exact = getattr(pk, f)[0, j]  # (P,)
            for p in range(n_w - 1):
                r = {"q": 0, "qd": 1, "qdd": 2, "qddd": 3}[name]
                coef = npoly.polyder(c[j, p], r) if r else c[j, p]
                i = int(np.argmax(sv[p]))
                sampled = float(sv[p, i])
                lo = s[max(i - 1, 0)] * d[p]
                hi = s[min(i + 1, _SAMPLES - 1)] * d[p]
                if sign is None:
                    refined = _refine(lambda t, cf=coef: abs(npoly.polyval(t, cf)), lo, hi)
                else:
                    refined = _refine(lambda t, cf=coef, sg=sign: sg * npoly.polyval(t, cf), lo, hi)
                refined = max(refined, sampled)
                ex = float(exact[p]) if sign is None else sign * float(exact[p])
                # never below the samples, and equal to the refined maximum
                assert ex >= sampled - 1e-12 * scale, (label, j, f, p, ex, sampled)
                assert abs(ex - refined) <= 1e-9 * scale, (label, j, f, p, ex, refined)
            # the reduction over the pieces (to rounding: the reduced velocity and
            # acceleration skip the roots of pieces that cannot hold the peak)
            red = exact.min() if f == "q_min" else exact.max()
            assert abs(getattr(pk_all, f)[0, j] - red) <= 1e-14 * scale, (label, j, f)


# ======================================================================= 3-5-3 fast path
def test_general_kernel_agrees_with_the_353_kernel():
    rng = np.random.default_rng(24)
    w = rng.uniform(-2.5, 2.5, (4, 6))
    d = rng.uniform(0.05, 4.0, (400, 3))
    d[:10] = rng.choice([1e-3, 1e3], size=(10, 3))
    c = piecewise.coefficients(w.T, d[:, None, :])
    for per_piece in (False, True):
        gen = piece_peaks(c, d[:, None, :], per_piece=per_piece)
        fast = peaks_353(w.T, d[:, None, :], set(peaks.QUANTITIES), per_piece)
        qscale = np.maximum(np.abs(fast.q_min), np.abs(fast.q_max))
        for f in FIELDS:
            a, b = getattr(gen, f), getattr(fast, f)
            assert a.shape == b.shape == ((400, 6, 3) if per_piece else (400, 6))
            scale = qscale if f.startswith("q_") else np.abs(b)
            if per_piece:  # the scale of the whole trajectory, not of a (maybe tiny) piece
                scale = scale.max(axis=-1, keepdims=True)
            assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(scale, 1e-300)), f
    # per-joint durations (m, n, 3)
    dj = rng.uniform(0.1, 4.0, (50, 6, 3))
    gen = piece_peaks(piecewise.coefficients(w.T, dj), dj)
    fast = peaks_353(w.T, dj, set(peaks.QUANTITIES), False)
    for f in FIELDS:
        np.testing.assert_allclose(getattr(gen, f), getattr(fast, f), rtol=1e-12, atol=1e-12)


def test_compute_peaks_dispatches_n4_to_the_fast_kernel():
    rng = np.random.default_rng(25)
    w = rng.uniform(-2, 2, (4, 3))
    d = rng.uniform(0.1, 4.0, (30, 3))
    ours = piecewise.compute_peaks(w, d)
    ref = peaks_353(w.T, d[:, None, :], set(peaks.QUANTITIES), False)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ours, f), getattr(ref, f))


@pytest.mark.parametrize("n_w", [4, 7])
def test_position_bounds_hull_is_sound_and_exact_where_it_matters(n_w):
    rng = np.random.default_rng(26 + n_w)
    w = rng.uniform(-2.0, 2.0, (n_w, 4))
    d = rng.uniform(0.1, 3.0, (300, n_w - 1))
    lower = np.array([-2.5, -np.inf, -2.2, -3.0])
    upper = np.array([2.5, 2.3, np.inf, 3.0])
    exact = piecewise.compute_peaks(w, d, which=("q",))
    hull = piecewise.compute_peaks(w, d, which=("q",), pos_bounds=(lower, upper))
    assert np.all(hull.q_min <= exact.q_min + 1e-12) and np.all(hull.q_max >= exact.q_max - 1e-12)
    out_lo = exact.q_min < lower
    out_hi = exact.q_max > upper
    assert out_lo.any() and out_hi.any()  # the case exercises both sides
    np.testing.assert_allclose(hull.q_min[out_lo], exact.q_min[out_lo], rtol=0, atol=1e-12)
    np.testing.assert_allclose(hull.q_max[out_hi], exact.q_max[out_hi], rtol=0, atol=1e-12)
    # the excess over the range is therefore exact
    ex_h = np.maximum(np.maximum(lower - hull.q_min, hull.q_max - upper), 0.0)
    ex_e = np.maximum(np.maximum(lower - exact.q_min, exact.q_max - upper), 0.0)
    np.testing.assert_allclose(ex_h, ex_e, rtol=0, atol=1e-12)
    if n_w == 4:  # and the general kernel gives the same excess as the 3-5-3 kernel
        c = piecewise.coefficients(w.T, d[:, None, :])
        gen = piece_peaks(c, d[:, None, :], which=("q",), pos_bounds=(lower, upper))
        ex_g = np.maximum(np.maximum(lower - gen.q_min, gen.q_max - upper), 0.0)
        np.testing.assert_allclose(ex_g, ex_e, rtol=0, atol=1e-12)


def test_compute_peaks_batches():
    """(m, N-1) shared, (m, n, N-1) per joint and chunked batches equal one-by-one calls."""
    rng = np.random.default_rng(27)
    w = rng.uniform(-2, 2, (9, 3))
    d = rng.uniform(0.2, 3.0, (12, 8))
    batch = piecewise.compute_peaks(w, d)
    dj = rng.uniform(0.2, 3.0, (12, 3, 8))
    per = piecewise.compute_peaks(w, dj)
    for i in range(12):
        one = piecewise.PolyTrajectory(w, d[i]).peaks()
        onej = piecewise.PolyTrajectory(w, dj[i]).peaks()
        for f in FIELDS:
            np.testing.assert_allclose(getattr(batch, f)[i], getattr(one, f), rtol=1e-13)
            np.testing.assert_allclose(getattr(per, f)[i], getattr(onej, f), rtol=1e-13)
    big = rng.uniform(0.2, 3.0, (3000, 8))  # more than one chunk of _PEAK_CHUNK pieces
    whole = piecewise.compute_peaks(w, big, which=("qd", "qdd"))
    part = piecewise.compute_peaks(w, big[2900:], which=("qd", "qdd"))
    np.testing.assert_array_equal(whole.qd[2900:], part.qd)
    assert isinstance(whole, Peaks) and whole.qd.shape == (3000, 3)


# ======================================================= pruned reduction == exact per piece
def _pruning_cases():
    rng = np.random.default_rng(31)
    cases = []
    for n_w in (2, 3, 5, 10, 20):  # random walks, random durations
        w = np.cumsum(rng.uniform(-0.9, 0.9, (n_w, 6)), axis=0)
        cases.append((f"random N={n_w}", w, rng.uniform(0.05, 3.0, (60, n_w - 1))))
    # equal peaks in different pieces: a ramp of equal steps and a zig-zag, equal durations
    # (the motion is symmetric in time, so mirrored pieces have the same peaks)
    ramp = np.outer(np.arange(9.0), [1.0, -0.5, 0.25])
    zig = np.outer(np.arange(9) % 2, [1.0, 2.0, -1.0])
    even = np.repeat(np.array([[0.7], [0.35], [1.4]]), 40, axis=0) * np.ones((1, 8))
    cases.append(("equal peaks, ramp", ramp, even))
    cases.append(("equal peaks, zig-zag", zig, even))
    # a joint that does not move, and dwell segments (two equal waypoints in a row)
    w = rng.uniform(-2.0, 2.0, (8, 4))
    w[:, 1] = 0.3
    w[3, 2] = w[2, 2]
    w[5:7, 3] = w[4, 3]
    cases.append(("still joint and dwells", w, rng.uniform(0.1, 2.0, (40, 7))))
    # tiny and huge durations, alone and mixed in one candidate
    d = rng.choice([1e-3, 1e-2, 1.0, 1e2, 1e3], size=(40, 7))
    d[0], d[1] = 1e-3, 1e3
    cases.append(("tiny and huge durations", w, d))
    # a batch too small for the bounds (every piece's roots)
    cases.append(("small batch", w, rng.uniform(0.1, 2.0, (2, 7))))
    return cases


_PRUNING_CASES = _pruning_cases()


@pytest.mark.parametrize("label, w, d", _PRUNING_CASES, ids=[c[0] for c in _PRUNING_CASES])
def test_reduced_peaks_equal_the_exact_path_without_pruning(label, w, d):
    """The reduced velocity / acceleration peaks skip the exact roots of the pieces whose
    Bernstein bound cannot reach the entry's peak; the result equals the exact per-piece
    path (every piece's roots, no pruning) reduced over the pieces, to 1e-12."""
    lower = np.full(w.shape[1], -2.5)
    upper = np.full(w.shape[1], 2.5)
    for bounds in (None, (lower, upper)):
        fast = piecewise.compute_peaks(w, d, validate=False, pos_bounds=bounds)
        full = piecewise.compute_peaks(w, d, per_piece=True)
        for f in ("qd", "qdd", "qddd"):
            a, b = getattr(fast, f), getattr(full, f).max(axis=-1)
            scale = np.maximum(np.abs(b), 1e-300)
            assert np.all(np.abs(a - b) <= 1e-12 * scale), (label, f, np.max(np.abs(a - b) / scale))
        if bounds is None:
            np.testing.assert_allclose(fast.q_min, full.q_min.min(axis=-1), rtol=1e-12, atol=0)
            np.testing.assert_allclose(fast.q_max, full.q_max.max(axis=-1), rtol=1e-12, atol=0)
    # per-joint durations (m, n, N-1): every joint its own timing
    dj = d[:, None, :] * np.linspace(0.5, 2.0, w.shape[1])[None, :, None]
    fast = piecewise.compute_peaks(w, dj, validate=False, pos_bounds=(lower, upper))
    full = piecewise.compute_peaks(w, dj, per_piece=True)
    for f in ("qd", "qdd", "qddd"):
        np.testing.assert_allclose(getattr(fast, f), getattr(full, f).max(axis=-1), rtol=1e-12)
    # with the range: the excess over it is exact (the hull only where it stays inside)
    lo_e, hi_e = full.q_min.min(axis=-1), full.q_max.max(axis=-1)
    ex_fast = np.maximum(np.maximum(lower - fast.q_min, fast.q_max - upper), 0.0)
    ex_full = np.maximum(np.maximum(lower - lo_e, hi_e - upper), 0.0)
    np.testing.assert_allclose(ex_fast, ex_full, rtol=1e-12, atol=1e-12)
    # the same through the general kernel on the coefficients, with the joints as rows
    c = piecewise.coefficients(w.T, d[:, None, :])
    fast = piece_peaks(c, d[:, None, :])
    full = piece_peaks(c, d[:, None, :], per_piece=True)
    for f in ("qd", "qdd"):
        np.testing.assert_allclose(getattr(fast, f), getattr(full, f).max(axis=-1), rtol=1e-12)


def test_pruning_keeps_the_peak_on_random_pieces():
    """Random pieces of mixed degrees (double roots, huge / tiny magnitudes, constants) in
    rows of 7 pieces: the reduced peaks equal the per-piece maxima to 1e-12."""
    rng = np.random.default_rng(32)
    c, h = _random_pieces(rng, 700)
    c, h = c.reshape(100, 7, 6), h.reshape(100, 7)
    fast = piece_peaks(c, h)
    full = piece_peaks(c, h, per_piece=True)
    for f in FIELDS:
        red = getattr(full, f).min(axis=-1) if f == "q_min" else getattr(full, f).max(axis=-1)
        np.testing.assert_allclose(getattr(fast, f), red, rtol=1e-12, atol=0, err_msg=f)


def test_split_bernstein_rows_bound_the_derivatives():
    """The matrices behind the pruning bounds: rows at 0, 1/2 and 1 are the values of p, p',
    p'' there (numpy.polynomial), and the split hull bounds a dense sampling from above."""
    rng = np.random.default_rng(33)
    b = rng.normal(size=(6, 200)) * 10.0 ** rng.integers(-3, 4, size=(1, 200))
    s = np.linspace(0.0, 1.0, 2001)
    for r in (0, 1, 2):
        rows = peaks._HALVES[r] @ b  # (2 (6 - r), 200)
        nr = rows.shape[0]
        for i in range(b.shape[1]):
            coef = npoly.polyder(b[:, i], r) if r else b[:, i]
            vals = npoly.polyval(s, coef)
            tol = 1e-13 * np.abs(coef).sum()
            for row, at in ((0, 0.0), (nr // 2 - 1, 0.5), (nr // 2, 0.5), (nr - 1, 1.0)):
                assert abs(rows[row, i] - npoly.polyval(at, coef)) <= tol
            assert rows[:, i].max() >= vals.max() - tol and rows[:, i].min() <= vals.min() + tol
