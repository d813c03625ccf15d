"""Figures of Pareto fronts (matplotlib's object API, Agg canvas; no global backend change).

:func:`plot_front` draws a :class:`planner.optimize.ParetoResult`: a scatter for two
objectives, pairwise panels (every pair of objectives) for three or more, with the knee point
marked, optional other fronts (e.g. a weighted-sum front beside NSGA-II's) and the true front
when it is known. The PNG is written atomically.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from planner._io import atomic_path
from planner.errors import InputError
from planner.optimize.pareto import ParetoResult

_DPI = 120
_MARKERS = ("o", "s", "^", "D", "v", "P")


def plot_front(
    result: ParetoResult,
    path: str | os.PathLike[str],
    labels: Sequence[str] | None = None,
    knee: bool = True,
    *,
    others: Sequence[tuple[str, ParetoResult]] = (),
    true_front: np.ndarray | None = None,
    title: str | None = None,
) -> Path:
    """Write a PNG of the front of ``result``.

    Args:
        result: the front to draw (``F (p, k)``, ``k >= 2``), labelled by its algorithm.
        path: output PNG path (written atomically; folders are created).
        labels: ``k`` axis labels with units, e.g. ``["time (s)", "energy (J)"]``; ``None``:
            ``f1 .. fk``.
        knee: mark ``result``'s knee point (:meth:`ParetoResult.knee`).
        others: ``(label, result)`` pairs drawn beside it (same ``k``), e.g. weighted sums.
        true_front: ``(q, k)`` points of the true front, drawn as a grey line (two objectives)
            or light points (three or more).
        title: figure title; ``None``: the algorithm, number of points and hypervolume.

    Returns:
        ``path`` as a :class:`pathlib.Path`.

    Raises:
        planner.errors.InputError: ``labels`` or ``others`` or ``true_front`` whose number of
            objectives differs from ``result``'s.
    """
    k = result.n_obj
    names = [f"f{j + 1}" for j in range(k)] if labels is None else [str(s) for s in labels]
    if len(names) != k:
        raise InputError(f"labels has {len(names)} entries; the front has {k} objectives")
    for label, other in others:
        if other.n_obj != k:
            raise InputError(
                f"others[{label!r}] has {other.n_obj} objectives; the front has {k}"
            )
    truth = None
    if true_front is not None:
        truth = np.asarray(true_front, dtype=float)
        if truth.ndim != 2 or truth.shape[1] != k:
            raise InputError(f"true_front must have shape (q, {k}), got {truth.shape}")
    pairs = list(itertools.combinations(range(k), 2))
    cols = min(len(pairs), 3)
    rows = -(-len(pairs) // cols)
    fig = Figure(figsize=(4.6 * cols if k > 2 else 6.0, 4.2 * rows if k > 2 else 4.6))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    series = [(f"{result.algorithm} ({result.n_points} points)", result)]
    series += [(f"{lab} ({o.n_points} points)", o) for lab, o in others]
    for ax, (a, b) in zip(axes, pairs, strict=False):
        if truth is not None:
            if k == 2:
                order = np.argsort(truth[:, a])
                ax.plot(truth[order, a], truth[order, b], color="0.6", lw=1.2, label="true front")
            else:
                ax.scatter(truth[:, a], truth[:, b], s=2, color="0.8", label="true front")
        for i, (lab, res) in enumerate(series):
            ax.scatter(
                res.F[:, a], res.F[:, b], s=16 if i == 0 else 36, marker=_MARKERS[i % 6],
                facecolors=f"C{i}" if i == 0 else "none", edgecolors=f"C{i}",
                linewidths=1.3, label=lab, zorder=3 + i,
            )
        if knee and result.n_points:
            q = result.F[result.knee()]
            ax.scatter([q[a]], [q[b]], s=160, marker="*", color="crimson", zorder=10,
                       label="knee")
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(True, alpha=0.3)
    for ax in axes[len(pairs):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=8, loc="best")
    if title is None:
        title = (f"{result.algorithm}: {result.n_points} points, hypervolume "
                 f"{result.hypervolume:.4g} (ref {np.round(result.ref_point, 4).tolist()})")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=_DPI)
    return Path(path)


__all__ = ["plot_front"]
