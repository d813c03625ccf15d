"""Figures of a planning case (matplotlib, Agg backend): Figures 8, 9 and 10 of the paper and the
TOPP-RA comparison.

Every function takes plain arrays (SI units) and writes one PNG atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner._io import atomic_path  # noqa: E402

__all__ = ["plot_ablation", "plot_ee_path", "plot_joints", "plot_profiles", "plot_toppra"]

_DPI = 110


#: Lay the panel figures out with fixed margins (:func:`fixed_layout`) instead of matplotlib's
#: ``tight_layout``, which measures every tick label by drawing the figure once more: about half
#: of the drawing time of a plan's outputs (measured on ur5_10: docs/performance.md).
FIXED_LAYOUT = True


def fixed_layout(fig: plt.Figure, left_in: float = 0.95, bottom_in: float = 0.55,
                 top_in: float = 0.55, right_in: float = 0.2, wspace: float = 0.28,
                 hspace: float = 0.42) -> None:  # fmt: skip
    """Margins in inches (room for the y labels, the x label, the title), spacing as fractions
    of a panel; ``tight_layout`` when :data:`FIXED_LAYOUT` is off."""
    if not FIXED_LAYOUT:
        fig.tight_layout()
        return
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left_in / w, right=1 - right_in / w, bottom=bottom_in / h,
                        top=1 - top_in / h, wspace=wspace, hspace=hspace)  # fmt: skip


def _save(fig: plt.Figure, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=_DPI)
    plt.close(fig)
    return Path(path)


def _column_stat(fn, arr: np.ndarray, *args) -> np.ndarray:
    """``fn(arr, *args, axis=0)`` of a ``(runs, k)`` array; NaN (no warning) in the columns that
    hold no value at all (grid points before a run's first history entry)."""
    out = np.full(arr.shape[1], np.nan)
    has = ~np.all(np.isnan(arr), axis=0)
    if has.any():
        out[has] = fn(arr[:, has], *args, axis=0)
    return out


def plot_joints(
    path: str | Path,
    times: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    knots: np.ndarray,
    title: str = "",
    velocity_limits: np.ndarray | None = None,
) -> Path:
    """Figure 9: position, velocity and acceleration of every joint over time.

    ``times``: ``(T,)`` s; ``q``, ``qd``, ``qdd``: ``(T, n)`` rad, rad/s, rad/s^2; ``knots``:
    ``(4,)`` s (dotted vertical lines); ``velocity_limits``: ``(n,)`` rad/s (dashed lines when all
    equal).
    """
    n = q.shape[1]
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    labels = [f"joint {j + 1}" for j in range(n)]
    for ax, data, ylabel in zip(
        axes,
        (q, qd, qdd),
        ("position (rad)", "velocity (rad/s)", "acceleration (rad/s$^2$)"),
        strict=True,
    ):
        for j in range(n):
            ax.plot(times, data[:, j], label=labels[j], lw=1.4)
        for k in knots:
            ax.axvline(k, color="0.6", ls=":", lw=0.8)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if velocity_limits is not None and np.allclose(velocity_limits, velocity_limits[0]):
        for sgn in (1, -1):
            axes[1].axhline(sgn * velocity_limits[0], color="k", ls="--", lw=0.8)
    axes[0].legend(ncol=min(n, 6), fontsize=8, loc="upper right")
    axes[2].set_xlabel("time (s)")
    fig.suptitle(title or "Joint trajectories (3-5-3)")
    fixed_layout(fig, left_in=0.95, hspace=0.12)
    return _save(fig, path)


def plot_ee_path(
    path: str | Path,
    positions: np.ndarray,
    waypoints: np.ndarray,
    title: str = "",
    targets: np.ndarray | None = None,
) -> Path:
    """Figure 10: the tool path in 3-D with the four waypoints.

    ``positions``: ``(T, 3)`` m; ``waypoints``: ``(4, 3)`` m (tool positions at the knots);
    ``targets``: ``(4, 3)`` m Cartesian targets (e.g. Table 7), drawn as crosses.
    """
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(positions[:, 0], positions[:, 1], positions[:, 2], lw=1.6, label="tool path")
    ax.scatter(
        waypoints[:, 0], waypoints[:, 1], waypoints[:, 2], color="red", s=40, label="waypoints"
    )
    for k, p in enumerate(waypoints):
        ax.text(p[0], p[1], p[2], f"  P{k + 1}", fontsize=9)
    if targets is not None:
        ax.scatter(
            targets[:, 0],
            targets[:, 1],
            targets[:, 2],
            color="k",
            marker="x",
            s=60,
            label="targets",
        )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or "End-effector path")
    fig.tight_layout()
    return _save(fig, path)


def plot_ablation(
    path: str | Path,
    curves: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]],
    max_fes: int,
    reference: float | None = None,
    title: str = "",
) -> Path:
    """Figure 8: best-so-far value against evaluations, one curve per algorithm.

    ``curves[name]``: one ``(nfev (k,), best (k,))`` pair per run (s). Left: the median gap to
    ``reference`` (the reference optimum) on a log scale, with the 10-90 % band over the runs;
    right: the mean best-so-far total near the optimum (Figure 8's view).
    """
    fig, (ax, axz) = plt.subplots(1, 2, figsize=(11, 4.6))
    grid = np.linspace(0, max_fes, 301)[1:]
    for name, runs in curves.items():
        if not runs:
            continue
        vals = []
        for nfev, best in runs:
            idx = np.searchsorted(np.asarray(nfev), grid, side="right") - 1
            v = np.where(idx >= 0, np.asarray(best)[np.clip(idx, 0, None)], np.nan)
            vals.append(v)
        arr = np.asarray(vals, dtype=float)
        arr[~np.isfinite(arr)] = np.nan
        if reference is not None:
            gap = np.maximum(arr - reference, 1e-12)
            med = _column_stat(np.nanmedian, gap)
            lo = _column_stat(np.nanpercentile, gap, 10)
            hi = _column_stat(np.nanpercentile, gap, 90)
            (line,) = ax.semilogy(grid, med, lw=1.6, label=f"{name} (median of {len(runs)})")
            ax.fill_between(grid, lo, hi, color=line.get_color(), alpha=0.15)
        else:
            (line,) = ax.plot(grid, _column_stat(np.nanmedian, arr), lw=1.6, label=name)
        axz.plot(
            grid,
            _column_stat(np.nanmean, arr),
            lw=1.6,
            color=line.get_color(),
            label=f"{name} (mean of {len(runs)})",
        )
    if reference is not None:
        ax.set_ylabel("best - reference optimum (s)")
        axz.axhline(reference, color="k", ls="--", lw=0.8, label="reference optimum")
        axz.set_ylim(reference - 0.002, reference + 0.06)
    else:
        ax.set_ylabel("best total time (s)")
    for a in (ax, axz):
        a.set_xlabel("function evaluations")
        a.grid(alpha=0.3)
    ax.set_title("gap to the optimum (10-90 % band)")
    axz.set_ylabel("best total time t1 + t2 + t3 (s)")
    axz.set_title("mean best-so-far near the optimum")
    if any(curves.values()):
        ax.legend(fontsize=8, loc="upper right")
        axz.legend(fontsize=8, loc="upper right")
    else:
        for a in (ax, axz):
            a.text(
                0.5,
                0.5,
                "ablation skipped (0 runs)",
                ha="center",
                va="center",
                transform=a.transAxes,
            )
    fig.suptitle(title or "Ablation: convergence curves")
    fig.tight_layout()
    return _save(fig, path)


def plot_toppra(
    path: str | Path,
    profiles: Mapping[str, tuple[np.ndarray, np.ndarray]],
    velocity_limits: np.ndarray,
    title: str = "",
) -> Path:
    """Velocity profiles of the plans and the TOPP-RA retimings, one panel per joint.

    ``profiles[label] = (times (T,), qd (T, n))`` in s and rad/s; ``velocity_limits``: ``(n,)``.
    """
    return plot_profiles(
        path, profiles, velocity_limits, "velocity (rad/s)",
        title or "3-5-3 plan vs TOPP-RA: joint velocities",
    )  # fmt: skip


def plot_profiles(
    path: str | Path,
    profiles: Mapping[str, tuple[np.ndarray, np.ndarray]],
    limits: np.ndarray,
    ylabel: str,
    title: str,
) -> Path:
    """One quantity of several motions, one panel per joint, with the limit as dashed lines.

    ``profiles[label] = (times (T,), values (T, n))``; ``limits`` ``(n,)`` (``inf`` draws none).
    """
    velocity_limits = np.asarray(limits, dtype=float)
    n = len(velocity_limits)
    cols = 3 if n > 3 else n
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for j in range(rows * cols):
        ax = axes[j // cols][j % cols]
        if j >= n:
            ax.axis("off")
            continue
        for label, (t, qd) in profiles.items():
            ax.plot(t, qd[:, j], lw=1.3, label=label)
        if np.isfinite(velocity_limits[j]):
            for sgn in (1, -1):
                ax.axhline(sgn * velocity_limits[j], color="k", ls="--", lw=0.7)
        ax.set_title(f"joint {j + 1}", fontsize=10)
        ax.grid(alpha=0.3)
        if j % cols == 0:
            ax.set_ylabel(ylabel)
        if j // cols == rows - 1:
            ax.set_xlabel("time (s)")
    axes[0][0].legend(fontsize=7, loc="upper right")
    fig.suptitle(title)
    fixed_layout(fig)
    return _save(fig, path)
