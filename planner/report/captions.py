"""The figures of a plan's report.md: what each one shows and what to look at.

Every PNG a plan writes into ``figures/`` is embedded in report.md with its one-line caption
(:func:`figure_md`); :func:`planner.report.markdown.report_md` adds any figure of the folder its
sections did not embed, so none is written without being shown.
"""

from __future__ import annotations

__all__ = ["FIGURE_CAPTIONS", "figure_md", "plan_label"]

#: file name in ``figures/`` -> (alt text, caption: what to look at)
FIGURE_CAPTIONS: dict[str, tuple[str, str]] = {
    "joints.png": (
        "joint trajectories",
        "Positions, velocities and accelerations of every joint of the plan against time "
        "(dotted: the waypoint times; dashed: the velocity limit when it is the same for all "
        "joints). Look for the joint whose velocity touches its limit: it sets the total time.",
    ),
    "ee_path.png": (
        "end-effector path",
        "The tool path in the base frame through the waypoints (red; the Cartesian targets "
        "when given). Check that it passes through every waypoint without detours.",
    ),
    "methods.png": (
        "joint accelerations of every method",
        "Joint accelerations of every method of the comparison against their limit (dashed). "
        "The polynomial and jerk-limited plans are continuous; TOPP-RA's steps are its "
        "unbounded jerk.",
    ),
    "toppra.png": (
        "joint velocities, plans vs TOPP-RA",
        "Joint velocities of the plans and of TOPP-RA against the velocity limit (dashed). "
        "TOPP-RA rides the limit and is shorter; the plans trade that time for smoothness.",
    ),
    "ablation.png": (
        "optimizer ablation",
        "Best-so-far gap to the reference optimum of each optimizer against evaluations "
        "(median and 10-90 % band over the runs). Lower and earlier is better; a curve that "
        "flattens above zero stopped short of the optimum.",
    ),
    "torques.png": (
        "torques",
        "Joint torques of every motion (by RNEA) against the torque limit, if any. Look for "
        "the joint nearest its limit and for the torque steps where a motion's acceleration "
        "jumps.",
    ),
    "closed_loop.png": (
        "closed-loop tracking",
        "Tracking error (top) and the rate of the applied torque (bottom), max over the joints, "
        "of every motion under the same computed-torque controller (log scales). Lower is "
        "better; the spikes are where a motion's acceleration jumps.",
    ),
}


def figure_md(name: str, folder: str = "figures") -> list[str]:
    """Markdown lines embedding ``folder/name`` with its caption (an unknown figure gets its
    file name as caption)."""
    alt, caption = FIGURE_CAPTIONS.get(name, (name.rsplit(".", 1)[0], f"Figure `{name}`."))
    return ["", f"![{alt}]({folder}/{name})", "", f"*{caption}*"]


def plan_label(plan_name: str, n_points: int) -> str:
    """What the user reads for a plan (``"jerk-limited plan"``, ``"3-5-3 polynomial plan"``),
    never the internal key (``jerk_limited``, ``synchronized_coupled``)."""
    from planner.families import POLYNOMIAL, family_of_plan
    from planner.trajectory.piecewise import family_name

    fam = family_of_plan(plan_name)
    if fam is POLYNOMIAL:
        return f"{family_name(n_points)} polynomial plan"
    return f"{fam.name} plan"
