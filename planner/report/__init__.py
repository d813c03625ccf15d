"""Formatting of typed results: JSON, Markdown sections and figures (matplotlib, Agg).

Modules: :mod:`planner.report.pareto_figures` (Pareto fronts, :func:`plot_front`).
"""
