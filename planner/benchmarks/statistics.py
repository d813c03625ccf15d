"""Statistics of the benchmark study: best/mean/std, two AUC definitions, Wilcoxon.

AUC (the paper never states its normalisation; both definitions are reported):

- :func:`auc_raw` ("raw"): the area under the best-so-far objective value over the generation
  index, trapezoid rule with unit spacing: ``sum_k (b_k + b_{k+1}) / 2`` for the history entries
  ``b_0`` (initial population) .. ``b_K``. Scale-dependent (F1's initial values ~1e5 dominate)
  and, under an equal evaluation budget, dependent on how many evaluations an algorithm spends
  per generation.
- :func:`auc_log` ("log-error"): the area under ``log10(b - f* + tiny)`` (``tiny = 1e-100``)
  over the fraction of the budget spent, ``x in [0, 1]``, with ``b`` the best-so-far step
  function (each value holds from the point it was reached to the next history entry; before
  the first entry the first value holds). Scale-free; lower is better; ``-100`` is the floor.

Wilcoxon signed-rank as the paper computed it (Table 5): 30 paired samples, zero differences
dropped, normal approximation without continuity correction, ``W = min(W+, W-)``,
``Z = (W - n(n+1)/4) / sqrt(n(n+1)(2n+1)/24)`` (so ``Z <= 0``), two-sided ``p``. This equals
``scipy.stats.wilcoxon(a, b, method="approx", correction=False)`` with its ``zstatistic``.
``Z = -1.964`` corresponds to ``W = 137`` for ``n = 30`` (p = 0.0495).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: Additive floor inside the log-error AUC.
TINY = 1e-100


@dataclass(frozen=True)
class Summary:
    """Best / mean / std (sample std, ddof = 1, as MATLAB's ``std``) of final values."""

    best: float
    mean: float
    std: float

    def as_dict(self) -> dict[str, float]:
        return {"best": self.best, "mean": self.mean, "std": self.std}


def summarize(values: np.ndarray) -> Summary:
    """Best (min), mean and sample standard deviation of ``(runs,)`` final values."""
    v = np.asarray(values, dtype=float)
    std = float(v.std(ddof=1)) if v.size > 1 else 0.0
    return Summary(float(v.min()), float(v.mean()), std)


def auc_raw(best: np.ndarray) -> float:
    """Raw AUC: trapezoid area under the best-so-far values ``(K+1,)`` over generations."""
    b = np.asarray(best, dtype=float)
    if b.size < 2:
        return 0.0
    return float(0.5 * (b[1:] + b[:-1]).sum())


def auc_log(frac: np.ndarray, best: np.ndarray, f_opt: float = 0.0, tiny: float = TINY) -> float:
    """Log-error AUC: area under ``log10(best - f_opt + tiny)`` over budget fraction [0, 1].

    Args:
        frac: ``(K+1,)`` non-decreasing budget fraction at each history entry (e.g.
            ``nfev / max_fes`` or ``generation / max_iter``).
        best: ``(K+1,)`` best-so-far values at those entries.
        f_opt: the known optimum value.
    """
    x = np.clip(np.asarray(frac, dtype=float), 0.0, 1.0)
    err = np.maximum(np.asarray(best, dtype=float) - f_opt, 0.0)
    y = np.log10(err + tiny)
    edges = np.concatenate([x, [1.0]])
    area = y[0] * x[0] + float((y * np.diff(edges)).sum())
    return area


@dataclass(frozen=True)
class WilcoxonResult:
    """Two-sided Wilcoxon signed-rank test: ``W = min(W+, W-)``, ``z`` (<= 0), ``p``, ``n``
    (non-zero differences), the rank sums ``w_plus`` (pairs with ``a > b``) and ``w_minus``,
    and ``median_diff = median(a - b)``. ``a_lower`` is ``True`` when ``W- > W+`` (``a`` tends
    to be the lower sample)."""

    w: float
    z: float
    p: float
    n: int
    median_diff: float
    w_plus: float = 0.0
    w_minus: float = 0.0

    @property
    def a_lower(self) -> bool:
        return self.w_minus > self.w_plus

    def as_dict(self) -> dict[str, float]:
        return {"W": self.w, "Z": self.z, "p": self.p, "n": self.n,
                "median_diff": self.median_diff, "W+": self.w_plus, "W-": self.w_minus,
                "a_lower": self.a_lower}


def wilcoxon(a: np.ndarray, b: np.ndarray) -> WilcoxonResult:
    """Paired Wilcoxon signed-rank test of ``a`` vs ``b`` as in the paper's Table 5."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    d = a - b
    n = int(np.count_nonzero(d))
    med = float(np.median(d)) if d.size else 0.0
    if n == 0:
        return WilcoxonResult(0.0, 0.0, 1.0, 0, med)
    res = stats.wilcoxon(a, b, method="approx", correction=False)
    z = float(res.zstatistic)
    nz = d[d != 0]
    ranks = stats.rankdata(np.abs(nz))
    return WilcoxonResult(float(res.statistic), z, float(res.pvalue), n, med,
                          float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum()))


def wilcoxon_z_from_w(w: float, n: int) -> float:
    """Normal-approximation ``Z`` of a signed-rank statistic ``W`` with ``n`` pairs."""
    mu = n * (n + 1) / 4.0
    sd = math.sqrt(n * (n + 1) * (2 * n + 1) / 24.0)
    return (w - mu) / sd


__all__ = [
    "Summary",
    "TINY",
    "WilcoxonResult",
    "auc_log",
    "auc_raw",
    "summarize",
    "wilcoxon",
    "wilcoxon_z_from_w",
]
