"""Figures of the dynamics sections (matplotlib, Agg): the torques of every plan and the
closed-loop tracking. Each function writes one PNG atomically (SI units)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from planner._io import atomic_path
from planner.report import figures  # sets the Agg backend

__all__ = ["plot_closed_loop", "plot_torques", "write_dynamics_figures"]


def plot_torques(path: str | Path, motions: Sequence[Any], limits: np.ndarray | None,
                 title: str) -> Path:  # fmt: skip
    """Joint torques over time of every motion (``MotionDynamics``: ``label``, ``duration_s``,
    ``t (T,)`` s, ``tau (T, n)`` N m), one panel per joint, the limits dashed."""
    n = motions[0].tau.shape[1]
    lim = np.full(n, np.inf) if limits is None else np.asarray(limits, dtype=float)
    profiles = {f"{m.label} ({m.duration_s:.2f} s)": (m.t, m.tau) for m in motions}
    return figures.plot_profiles(path, profiles, lim, "torque (N m)", title)


def plot_closed_loop(path: str | Path, entries: Sequence[Any], title: str) -> Path:
    """Tracking error (max over joints, rad) and the applied torque's rate (max over joints,
    N m/s) over time of every simulated motion (``ClosedLoopEntry``), log scales."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for e in entries:
        axes[0].semilogy(e.t, np.maximum(e.error, 1e-12), lw=1.1, label=e.label)
        axes[1].semilogy(e.t, np.maximum(e.torque_rate, 1e-6), lw=1.0, label=e.label)
    axes[0].set_ylabel("max joint error (rad)")
    axes[1].set_ylabel("max |dtau/dt| applied (N m/s)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(title)
    figures.fixed_layout(fig, left_in=1.0, hspace=0.12)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return Path(path)


def write_dynamics_figures(res: Any, fig_dir: Path) -> list[str]:
    """``figures/torques.png`` and ``figures/closed_loop.png`` of ``res.dynamics`` (when they
    were computed); returns the file names written."""
    dyn = getattr(res, "dynamics", None)
    out: list[str] = []
    if dyn is None or not dyn.available or not dyn.motions:
        return out
    kind = dyn.limit_kind or "no limits"
    plot_torques(fig_dir / "torques.png", dyn.motions, dyn.limits,
                 f"{res.case.name}: joint torques of every plan (dashed: {kind})")  # fmt: skip
    out.append("torques.png")
    if dyn.closed_loop is not None and dyn.closed_loop.entries:
        plot_closed_loop(fig_dir / "closed_loop.png", dyn.closed_loop.entries,
                         f"{res.case.name}: closed-loop tracking, same controller")  # fmt: skip
        out.append("closed_loop.png")
    return out
