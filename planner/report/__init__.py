"""Outputs of a planning run, made from the typed results of :mod:`planner.case.results`.

* :mod:`planner.report.json` -- ``report.json`` (SI units).
* :mod:`planner.report.markdown` -- ``report.md``, one function per section.
* :mod:`planner.report.figures` -- the matplotlib figures of a plan.
* :mod:`planner.report.pareto_figures` -- the figure of a Pareto front.
* :mod:`planner.report.write` -- :func:`write_outputs`: the whole output folder, atomically.
"""
