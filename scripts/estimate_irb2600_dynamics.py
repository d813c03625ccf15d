"""Print (or check) the ESTIMATED IRB 2600 inertias and torque limits of robots/irb2600/*.dh.toml.

python scripts/estimate_irb2600_dynamics.py           # print the TOML fragments per file
python scripts/estimate_irb2600_dynamics.py --check   # exit 1 if a DH file differs

The procedure and every assumption: planner/kinematics/irb2600_estimate.py, docs/dynamics.md.
After changing an assumption, paste the printed fragments into the DH files and regenerate the
URDFs (python scripts/gen_urdfs.py).
"""

from __future__ import annotations

import argparse
import sys

from planner._io import robots_dir
from planner.kinematics import irb2600_estimate as est
from planner.kinematics.dh import load_dh

FILES = ("irb2600/abb.dh.toml", "irb2600/paper.dh.toml")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only, print differences")
    args = parser.parse_args(argv)
    root = robots_dir()
    effort = est.derive_effort_limits(load_dh(root / FILES[0]))
    status = 0
    for rel in FILES:
        table = load_dh(root / rel)
        if args.check:
            problems = est.check_table(table, effort)
            for p in problems:
                print(f"{rel}: {p}")
            print(f"{rel}: {'up to date' if not problems else 'DIFFERS'}")
            status |= 1 if problems else 0
            continue
        print(f"# ---- {rel} (density {est.density(table):.1f} kg/m^3)")
        for key, text in est.toml_fragments(table, effort).items():
            print(f"# {key}\n{text}")
    return status


if __name__ == "__main__":
    sys.exit(main())
