"""Test session set-up: subprocesses import the checkout under test.

Tests run ``python -m planner ...`` and ``python scripts/...`` in temporary folders; without this
those child processes would import whatever ``planner`` is installed (e.g. an editable install
of another checkout), not the code being tested.
"""

from __future__ import annotations

import os
from pathlib import Path

_ROOT = str(Path(__file__).resolve().parent.parent)
_paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
if _ROOT not in _paths:
    os.environ["PYTHONPATH"] = os.pathsep.join([_ROOT, *_paths])
