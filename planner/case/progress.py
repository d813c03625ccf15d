"""The progress protocol of a plan: ``progress(phase, steps)`` callbacks with known totals.

A plan (:func:`planner.case.plan_case`, :func:`planner.report.write_outputs`) reports each phase
the user waits for as steps of a known total: :func:`start_phase` announces the total (through
the callback's optional ``start(phase, total)`` method; a plain callable just gets the steps),
:func:`step` reports steps done. The ablation is reported from a background thread while the
other phases run (:class:`planner.case.ablation.AblationRunner`), so a callback with ``start``
must accept calls from two threads.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["NESTED_PHASES", "PARALLEL_PHASES", "Progress", "has_phases", "start_phase", "step"]

#: ``callback(phase, steps_done)``, optionally with ``callback.start(phase, total)``
Progress = Callable[[str, int], Any]

#: Phases that run alongside the others (in worker processes), not one after the other.
PARALLEL_PHASES = ("ablation",)
#: Phases that run inside another one (a line of their own, the outer phase's bar stays):
#: routing (its total: the blocked segments) and the clearance rounds (counted: each timing
#: stops after at most a few rounds, a number the bar states).
NESTED_PHASES = ("clearance", "route")


def has_phases(progress: object) -> bool:
    """True when ``progress`` takes the phase protocol (it has ``start(phase, total)``), False
    for a plain ``callback(message)`` of the older text-line protocol (or ``None``)."""
    return progress is not None and callable(getattr(progress, "start", None))


def start_phase(progress: Progress | None, phase: str, total: int) -> None:
    """Announce ``phase`` with ``total`` steps (no-op without a callback or without
    ``start``)."""
    start = getattr(progress, "start", None)
    if start is not None:
        start(phase, int(total))


def step(progress: Progress | None, phase: str, steps: int = 1) -> None:
    """Report ``steps`` more steps of ``phase`` done."""
    if progress is not None:
        progress(phase, steps)
