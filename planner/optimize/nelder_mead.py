"""A boxed, deterministic Nelder-Mead: the local polish of the jerk-limited family's knot-state
search (:mod:`planner.timing.knot_states`) and of its constrained search, kept here with the
other optimizers (it knows nothing of robots: a function of one point, a box, a budget).

Unlike the population optimizers of this package it is not behind :func:`planner.optimize.
minimize` (it takes one scalar function of one point and a start, not a vectorised problem).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["boxed_nelder_mead"]

_Arr = NDArray[np.float64]


def boxed_nelder_mead(
    f: Callable[[_Arr], float],
    x0: _Arr,
    step: _Arr,
    max_fev: int,
    lo: float = -1.0,
    hi: float = 1.0,
) -> tuple[_Arr, float, int]:
    """Adaptive Nelder-Mead (Gao and Han 2012 coefficients) in a box, deterministic.

    ``f(x) -> float`` of one point ``x (d,)``; the start simplex is ``x0`` and ``x0 + step_i
    e_i`` (``- step_i`` where that leaves the box); every point is clipped into ``[lo, hi]``
    (the same bounds on every coordinate). Stops after ``max_fev`` evaluations, when the
    simplex's values agree to 1e-13 (relative) or when it has shrunk below 1e-13. Returns
    ``(x (d,), f(x), nfev)``: the best vertex.
    """
    d = x0.size
    alpha, gamma = 1.0, 1.0 + 2.0 / d
    rho, sigma = 0.75 - 1.0 / (2.0 * d), 1.0 - 1.0 / d
    sim = np.empty((d + 1, d))
    sim[0] = x0
    for i in range(d):
        p = x0.copy()
        s = step[i]
        p[i] = p[i] + s if p[i] + s <= hi else p[i] - s
        sim[i + 1] = p
    fs = [f(p) for p in sim]
    nfev = d + 1
    order = sorted(range(d + 1), key=fs.__getitem__)
    sim = sim[order]
    fs = [fs[i] for i in order]
    total = sim.sum(axis=0)
    while nfev < max_fev:
        if not math.isfinite(fs[0]):
            break
        if fs[-1] - fs[0] <= 1e-13 * max(1.0, abs(fs[0])):
            break
        worst = sim[-1]
        c = (total - worst) / d
        xr = np.clip(c + alpha * (c - worst), lo, hi)
        fr = f(xr)
        nfev += 1
        if fr < fs[0]:
            xe = np.clip(c + gamma * (xr - c), lo, hi)
            fe = f(xe)
            nfev += 1
            new, fnew = (xe, fe) if fe < fr else (xr, fr)
        elif fr < fs[-2]:
            new, fnew = xr, fr
        else:
            xc = np.clip(c + rho * ((xr if fr < fs[-1] else worst) - c), lo, hi)
            fc = f(xc)
            nfev += 1
            if fc < min(fr, fs[-1]):
                new, fnew = xc, fc
            else:
                sim[1:] = sim[0] + sigma * (sim[1:] - sim[0])
                fs = [fs[0]] + [f(p) for p in sim[1:]]
                nfev += d
                order = sorted(range(d + 1), key=fs.__getitem__)
                sim = sim[order]
                fs = [fs[i] for i in order]
                total = sim.sum(axis=0)
                if np.abs(sim[1:] - sim[0]).max() < 1e-13:
                    break
                continue
        # insert the new point in sorted position, drop the worst
        total += new - worst
        pos = d
        while pos > 0 and fs[pos - 1] > fnew:
            pos -= 1
        if pos < d:
            sim[pos + 1 :] = sim[pos:-1].copy()
            fs[pos + 1 :] = fs[pos:-1]
        sim[pos] = new
        fs[pos] = fnew
    return sim[0].copy(), float(fs[0]), nfev
