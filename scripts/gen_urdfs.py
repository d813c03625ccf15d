"""Regenerate the committed IRB 2600 URDFs from their DH tables.

python scripts/gen_urdfs.py            # writes robots/irb2600/irb2600_paper.urdf, irb2600.urdf
python scripts/gen_urdfs.py --check    # exit 1 if a committed file differs
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner._io import write_text_atomic
from planner.kinematics.dh import load_dh
from planner.kinematics.urdfgen import dh_to_urdf

#: The repository's robots/ folder (this script regenerates committed files; it never writes into
#: an installed package).
ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: DH table -> URDF, relative to robots/
GENERATED = {
    "irb2600/paper.dh.toml": "irb2600/irb2600_paper.urdf",
    "irb2600/abb.dh.toml": "irb2600/irb2600.urdf",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only, write nothing")
    args = parser.parse_args(argv)
    root = ROBOTS
    status = 0
    for dh, urdf in GENERATED.items():
        text = dh_to_urdf(load_dh(root / dh))
        target = root / urdf
        if args.check:
            same = target.exists() and target.read_text(encoding="utf-8") == text
            print(f"{urdf}: {'up to date' if same else 'DIFFERS'}")
            status |= 0 if same else 1
        else:
            write_text_atomic(target, text)
            print(f"wrote {urdf}")
    return status


if __name__ == "__main__":
    sys.exit(main())
