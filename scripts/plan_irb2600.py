#!/usr/bin/env python
"""The paper's IRB 2600 case end to end (Section 4.2): a thin wrapper over ``planner plan``.

    python scripts/plan_irb2600.py [--out out/irb2600] [--seed 0] [--limits paper|datasheet]
        [--algorithm tfho] [--fes 15000] [--pop 30] [--runs 30]

Same options as ``planner plan`` (``--help``); bad input exits 2 with one line.
"""

from __future__ import annotations

import sys

from planner.cli import main

if __name__ == "__main__":
    sys.exit(main(["plan", *sys.argv[1:]]))
