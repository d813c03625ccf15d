"""Draw the planner's pipeline as docs/pipeline.png (boxes and arrows, matplotlib).

Usage: python scripts/make_pipeline_figure.py [--out docs/pipeline.png]
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

from planner._io import write_bytes_atomic  # noqa: E402

#: The repository this script belongs to (docs/ is written here, never site-packages).
REPO = Path(__file__).resolve().parent.parent

STAGES = [
    ("DH table\n(TOML)", "robots/*.dh.toml"),
    ("URDF\n(yourdfpy)", "kinematics.urdfgen"),
    ("Robot: FK / IK\nPinocchio, OPW", "kinematics.robot"),
    ("4 waypoints\n(joint space)", "case.waypoints"),
    ("3-5-3 poly-\nnomials, exact\nlimits", "trajectory"),
    ("timing\nproblem\nmin t1+t2+t3", "trajectory.timing"),
    ("optimizer\nFHO, TFHO,\nPSO, GWO, WOA", "optimize"),
    ("plan +\nTOPP-RA\nreference", "case, baseline"),
    ("report, CSV,\nfigures, HTML", "case.report, viz"),
]


def draw() -> bytes:
    """Return the PNG bytes of the pipeline figure."""
    fig, ax = plt.subplots(figsize=(17, 3.4))
    ax.set_xlim(0, len(STAGES) * 1.6)
    ax.set_ylim(0, 2)
    ax.axis("off")
    for i, (title, module) in enumerate(STAGES):
        x = 0.1 + i * 1.6
        box = FancyBboxPatch(
            (x, 0.6), 1.3, 1.0, boxstyle="round,pad=0.05", fc="#dbe9f6", ec="#1f4e79", lw=1.5
        )
        ax.add_patch(box)
        ax.text(x + 0.65, 1.1, title, ha="center", va="center", fontsize=9)
        ax.text(x + 0.65, 0.35, module, ha="center", va="center", fontsize=7, color="#555555")
        if i < len(STAGES) - 1:
            ax.annotate(
                "", xy=(x + 1.6, 1.1), xytext=(x + 1.37, 1.1),
                arrowprops={"arrowstyle": "->", "lw": 1.5, "color": "#1f4e79"},
            )
    ax.set_title("planner: from a DH table to a time-optimal, smooth, animated joint trajectory")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "docs" / "pipeline.png"))
    args = parser.parse_args(argv)
    write_bytes_atomic(args.out, draw())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
