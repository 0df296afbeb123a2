"""`silcsim aggregate | report`: a campaign's tables and figures (thin click layer)."""
from __future__ import annotations

import click

from ._common import results_folder

_FORMAT = click.option("--format", "fmt", type=click.Choice(["png", "pdf", "svg"],
                                                            case_sensitive=False),
                       default="png", show_default=True, help="figure file format")
_EXPERIMENTS = click.option(
    "--experiments", type=click.Path(exists=True), default=None,
    help="CSV of measured fracture forces (or a folder of them) for the DEM-vs-experiment "
         "figures: columns series, shape, diameter_mm, fracture_force_kN [, sd_kN, n_tests, "
         "drop_height_mm, source]; default: the numbers the thesis states (shipped in "
         "silcsim/report/experiments)")


def _short_table(study, rows: int = 12) -> list[str]:
    """A few lines of the statistics for the terminal."""
    from ..report.report import summary_table

    tab = summary_table(study, max_rows=rows)
    if tab.empty:
        return []
    keep = [c for c in tab.columns if not c.startswith(("Broken", "Major", "FSA", "NFSA",
                                                        "Grade", "KS", "log-normal"))]
    tab = tab[keep]
    widths = {c: max(len(str(c)), *(len(str(v)) for v in tab[c])) for c in tab.columns}
    lines = ["  ".join(str(c).rjust(widths[c]) for c in tab.columns)]
    for _, r in tab.iterrows():
        lines.append("  ".join(str(v).rjust(widths[c]) for c, v in r.items()))
    if len(study.stats) > rows:
        lines.append(f"... {len(study.stats) - rows} more sweep points (see the stats table)")
    return lines


def _report_lines(rep) -> list[str]:
    out = [f"report: {rep.html}", f"        {rep.markdown}"]
    if rep.figures:
        out.append(f"{len(rep.figures)} figures ({rep.out_dir}): "
                   + ", ".join(f.name for f in rep.figures))
    for s in rep.skipped:
        out.append(f"not drawn: {s}")
    return out


@click.command("aggregate", short_help="Gather job summaries into results/stats tables.")
@click.argument("results", type=click.Path())
@click.option("--out", "-o", "out", type=click.Path(), default=None,
              help="write the results table here (.parquet or .csv; the statistics go "
                   "beside it as <name>_stats) or into this folder; default: the results "
                   "folder's results.parquet and stats.parquet")
@click.option("--figures", is_flag=True, help="also write the report (figures, report.html, "
                                              "report.md) into <results>/report")
@_FORMAT
@_EXPERIMENTS
@click.option("--json", "as_json", is_flag=True,
              help="print one JSON object (paths, counts, notes) instead of the text")
def aggregate(results, out, figures, fmt, experiments, as_json):
    """Gather a campaign's job summaries into one results table and its statistics per
    sweep point (n, mean, SD, SE, median; log-normal fit of the specific energy).
    RESULTS is a results folder (or the campaign file).

    \b
    Example:
      silcsim aggregate results/demo --out demo.csv"""
    from ..report.aggregate import load_study, output_paths, write_stats, write_table

    study = load_study(results_folder(results, "aggregate"))
    rpath, spath = output_paths(study.results_dir, out)
    write_table(study.results, rpath)
    write_stats(study, spath)
    if as_json:
        import json

        from ..layout import strict_json

        click.echo(json.dumps(strict_json({
            "status": study.status_line(), "results": str(rpath), "stats": str(spath),
            "jobs": study.n_jobs, "done": study.n_done, "counts": study.counts,
            "sweep_points": len(study.stats), "group_columns": study.group_columns,
            "notes": study.notes}), allow_nan=False))
        return
    click.echo(study.status_line())
    for n in study.notes:
        click.echo(f"note: {n}")
    click.echo(f"results: {rpath} ({len(study.results)} jobs x {study.results.shape[1]} "
               f"columns)")
    click.echo(f"stats:   {spath} ({len(study.stats)} sweep point"
               f"{'s' if len(study.stats) != 1 else ''}, grouped by "
               f"{', '.join(study.group_columns) or 'nothing'})")
    for line in _short_table(study):
        click.echo("  " + line)
    if figures:
        from ..report.report import report as make_report

        rep = make_report(study.results_dir, fmt=fmt, experiments=experiments, study=study)
        for line in _report_lines(rep):
            click.echo(line)


@click.command("report", short_help="Figures, report.html/md and tidy tables of a study.")
@click.argument("results", nargs=-1, required=True, type=click.Path())
@click.option("--out", "-o", "out", type=click.Path(file_okay=False), default=None,
              help="report folder (default: <results>/report; required with several "
                   "results folders)")
@_FORMAT
@_EXPERIMENTS
@click.option("--calibration", type=click.Path(exists=True, dir_okay=False), default=None,
              help="calibration YAML (silcsim calibrate fit) for the macroscopic axes of "
                   "beam-parameter sweeps; default: the thesis's Table 3.3")
def report(results, out, fmt, experiments, calibration):
    """Write the figures that fit the campaign's swept parameters (each with the CSV of
    what it plots), report.html (self-contained), report.md, and the tidy tables
    results.parquet / stats.parquet (in the results folder). Several results folders are
    pooled into one study (e.g. the three Barbosa campaigns for the parity figure).
    RESULTS are results folders (or campaign files).

    \b
    Example:
      silcsim report campaigns/demo.yaml"""
    from ..relations import load_calibration
    from ..report.report import report as make_report

    cal = load_calibration(calibration) if calibration else None
    folders = [results_folder(r, "report") for r in results]
    rep = make_report(folders, out_dir=out, fmt=fmt, experiments=experiments,
                      calibration=cal)
    click.echo(rep.status)
    for line in _report_lines(rep):
        click.echo(line)
