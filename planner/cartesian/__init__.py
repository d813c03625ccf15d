"""Cartesian moves (RAPID-like MoveL / MoveC / MoveJ with zones): task parsing, the tool path,
dense IK, TOPP-RA bound and jerk-limited timing, report (docs/cartesian.md).

One concern per module: :mod:`~planner.cartesian.moves` (``[[moves]]`` task files),
:mod:`~planner.cartesian.path` (lines, arcs, slerp, blends), :mod:`~planner.cartesian.ik_path`
(OPW / DLS along the path, singularity refusal), :mod:`~planner.cartesian.timing` (TOPP-RA and
the jerk-limited s(t)), :mod:`~planner.cartesian.plan` (``plan_moves``),
:mod:`~planner.cartesian.report` (outputs) and :mod:`~planner.cartesian.cli` (the plan
command's glue).
"""
