"""Reproducing the paper's section IV: presets, instances, the runner, the lower bound, the report.

``uavmission experiment --preset paper-sizes`` (Figs. 10–13) and
``--preset paper-obstacles`` (Figs. 14–17) plan every instance with every
planner in :data:`~uavmission.planners.PLANNERS`, write ``results.csv`` row
by row (so a run resumes), then ``summary.md`` and the figures.
"""
