"""Outputs of a simulation: report.md, report.json and figures/*.png, written atomically.

Figures (matplotlib, Agg): ``figures/tracking_error.png`` (joint errors and the tool position
error over time) and ``figures/torques.png`` (applied torques with the effort limits).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner._io import atomic_dir, atomic_path, write_text_atomic  # noqa: E402
from planner.simulate.simulate import SimulationResult  # noqa: E402

__all__ = ["REPORT_FILES", "plot_torques", "plot_tracking", "report_markdown", "write_outputs"]

#: Files written by :func:`write_outputs`, relative to the output folder.
REPORT_FILES = ("report.md", "report.json", "figures/tracking_error.png", "figures/torques.png")

_DPI = 110


def _save(fig: plt.Figure, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=_DPI)
    plt.close(fig)
    return Path(path)


def plot_tracking(res: SimulationResult, path: str | Path) -> Path:
    """Joint tracking errors (mrad) and the tool position error (mm) over time -> PNG."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    err = res.error
    for j in range(err.shape[1]):
        ax1.plot(res.t, 1e3 * err[:, j], lw=1.1, label=f"joint {j + 1}")
    T = res.settings.duration
    for ax in (ax1, ax2):
        ax.axvline(T, color="0.5", ls=":", lw=0.9)
        ax.grid(alpha=0.3)
    tol = res.settings.settle_tol
    ax1.axhline(1e3 * tol, color="0.6", ls="--", lw=0.8)
    ax1.axhline(-1e3 * tol, color="0.6", ls="--", lw=0.8)
    ax1.set_ylabel("q_ref - q (mrad)")
    ax1.legend(ncol=3, fontsize=8)
    ax2.plot(res.t, 1e3 * res.tool_error, color="k", lw=1.1)
    ax2.set_ylabel("tool position error (mm)")
    ax2.set_xlabel("time (s)")
    s = res.settings
    fig.suptitle(
        f"{s.robot}: tracking, model error {s.model_error:+.0%}, noise {s.noise:g} rad "
        f"(dotted: end of the reference; dashed: settling band)",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path)


def plot_torques(res: SimulationResult, path: str | Path) -> Path:
    """Applied joint torques over time, one panel per joint, effort limits dashed -> PNG."""
    n = res.tau.shape[1]
    cols = 2 if n > 3 else 1
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(10, 2.0 * rows + 1), sharex=True, squeeze=False)
    for j in range(rows * cols):
        ax = axes[j % rows, j // rows]
        if j >= n:
            ax.axis("off")
            continue
        ax.plot(res.t, res.tau[:, j], lw=1.0)
        if res.effort_limits is not None and np.isfinite(res.effort_limits[j]):
            for sgn in (1, -1):
                ax.axhline(sgn * res.effort_limits[j], color="r", ls="--", lw=0.8)
        ax.axvline(res.settings.duration, color="0.5", ls=":", lw=0.9)
        ax.set_ylabel(f"tau{j + 1} (N m)")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{res.settings.robot}: applied torques (dashed: effort limits)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _fmt(x: float | None, unit: str = "", digits: int = 3) -> str:
    if x is None:
        return "not settled"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def report_markdown(res: SimulationResult, command: str = "") -> str:
    """report.md of a simulation: settings, the summary metrics and a per-joint table."""
    s, m = res.settings, res.metrics
    n = res.tau.shape[1]
    lines = [
        f"# Simulation: {s.robot}",
        "",
        f"Computed-torque control at {1.0 / s.dt:g} Hz ({s.method} integration of Pinocchio's "
        f"ABA, torque held over each step), wn = {s.natural_frequency:g} rad/s, "
        f"zeta = {s.damping:g}; controller model error {s.model_error:+.1%} (link masses and "
        f"inertias); measurement noise {s.noise:g} rad, {s.velocity_noise:g} rad/s "
        f"(seed {s.seed}); payload {s.payload_kg:g} kg; reference {s.duration:.4g} s + hold "
        f"{s.hold:g} s; torque saturation {'on' if s.saturate else 'off'}.",
        "",
    ]
    if command:
        lines += ["Command:", "", "```text", command, "```", ""]
    settle = (
        _fmt(m.settling_time, "s")
        if m.settling_time is not None
        else f"not within the {s.hold:g} s hold"
    )
    energy = _fmt(m.energy.mechanical_energy, "J", 4)
    thermal = _fmt(m.energy.thermal_proxy, "N^2 m^2 s", 4)
    lines += [
        "| metric | value |",
        "|---|---|",
        f"| RMS joint tracking error | {_fmt(m.rms_error_all, 'rad')} |",
        f"| max joint tracking error | {_fmt(m.max_error_all, 'rad')} |",
        f"| RMS tool position error | {_fmt(m.tool_rms_error, 'm')} |",
        f"| max tool position error | {_fmt(m.tool_max_error, 'm')} |",
        f"| settling at the goal (error < {s.settle_tol:g} rad) | {settle} |",
        f"| saturation time | {_fmt(m.saturation_time, 's')} |",
        f"| mechanical energy, sum of integral abs(tau qd) dt | {energy} |",
        f"| thermal proxy, sum of integral tau^2 dt | {thermal} |",
        "",
        "| joint | RMS error (rad) | max error (rad) | final error (rad) | peak torque (N m) | "
        "limit (N m) | peak dtau/dt (N m/s) | saturated (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for j in range(n):
        lim = "-" if res.effort_limits is None else f"{res.effort_limits[j]:.4g}"
        lines.append(
            f"| {j + 1} | {m.rms_error[j]:.3g} | {m.max_error[j]:.3g} | {m.final_error[j]:.3g} | "
            f"{m.peak_torque[j]:.4g} | {lim} | {m.peak_torque_rate[j]:.4g} | "
            f"{m.saturation_time_per_joint[j]:.3g} |"
        )
    lines += [
        "",
        "![tracking error](figures/tracking_error.png)",
        "",
        "![torques](figures/torques.png)",
        "",
    ]
    return "\n".join(lines)


def write_outputs(res: SimulationResult, out_dir: str | Path, command: str = "") -> dict:
    """Write report.md, report.json and figures/ into ``out_dir`` atomically (whole folder).

    Returns the dict written to report.json.
    """
    data = res.to_dict()
    if command:
        data = {"command": command, **data}
    with atomic_dir(out_dir) as tmp:
        write_text_atomic(tmp / "report.json", json.dumps(data, indent=2, allow_nan=True) + "\n")
        write_text_atomic(tmp / "report.md", report_markdown(res, command))
        plot_tracking(res, tmp / "figures" / "tracking_error.png")
        plot_torques(res, tmp / "figures" / "torques.png")
    return data
