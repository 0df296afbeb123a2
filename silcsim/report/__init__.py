"""silcsim.report: one tidy table per campaign, its statistics, and the thesis's figures.

    from silcsim.report import aggregate, report
    results, stats = aggregate("results/demo")    # results.parquet + stats.parquet
    rep = report("results/demo")                  # results/demo/report/report.html, .md

aggregate: the results table (one row per job, failed and pending ones included) and
the statistics per sweep point (n, mean, SD, SE, median of every measure; the log-normal
fit of the specific fracture energy). figures: the figures that fit what was swept, each
with its CSV. report: report.html (self-contained) and report.md. Figures need
matplotlib (the `report` extra); aggregate does not.
"""
from __future__ import annotations

# the functions shadow their submodules' names on the package (the submodules are loaded
# first, so later imports of silcsim.report.report leave these bindings alone)
from .aggregate import Study, aggregate, compute_stats, load_study  # noqa: F401, E402
from .report import Report, report  # noqa: F401, E402

__all__ = ["aggregate", "report", "load_study", "compute_stats", "Study", "Report"]
