"""Stage 7 of :func:`planner.case.plan_case`: torques, energy and (optionally) closed-loop
tracking of every plan (:func:`planner.case.dynamics.dynamics_report`; skipped for a robot
without inertias, the report says so), then the note on a coarse sample step."""

from __future__ import annotations

import time

from planner.case.stages.context import StageContext, sample_step_note

__all__ = ["dynamics"]


def dynamics(sc: StageContext) -> None:
    """``result.dynamics`` (timing ``dynamics``) and :func:`sample_step_note` in the notes."""
    from planner.case.dynamics import dynamics_report

    res, s = sc.res, sc.settings
    t0 = time.perf_counter()
    res.dynamics = dynamics_report(
        res, s.dynamics, s.closed_loop, s.closed_loop_model_error, progress=sc.progress
    )
    res.timings["dynamics"] = time.perf_counter() - t0
    note = sample_step_note(res)
    if note is not None:
        res.notes.append(note)
