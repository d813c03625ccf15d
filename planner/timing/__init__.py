"""Timing problems and their solvers over a trajectory family's decision vector.

Each problem is a plain vectorised objective for :func:`planner.optimize.minimize` (``(m, dim)``
-> ``(m,)``) with ``dim``, ``bounds``, ``decode``, ``trajectory``, ``violation`` and
``is_feasible`` (docs/round2-contracts.md).
"""
