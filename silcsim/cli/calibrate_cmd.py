"""`silcsim calibrate fit | invert | match-force`: bond parameters from rock properties."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click

from ..errors import SilcsimError
from ..layout import strict_dumps as _json
from ._common import quantity_with_unit, threads_option

_INVERT_NAMES = {"youngs_modulus": "--youngs-modulus", "ucs": "--ucs", "nu_b": "--nu-b",
                 "tan_angle": "--tan-angle"}


def _gpa(mpa: float) -> str:
    return f"{mpa / 1000:.4g} GPa"


@click.group("calibrate", short_help="Calibration: fit K1..K8, invert Y/UCS, match a force.")
def calibrate():
    """Calibration (thesis ch. 3): fit K1..K8, invert Y/UCS to Yb/Cb, match a force."""


@calibrate.command("fit")
@click.argument("results", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--out", "-o", "out", type=click.Path(dir_okay=False),
              default="calibration.yaml",
              show_default=True, help="write the fitted K values to this calibration file")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False), default=None,
              help="write the Fig 3.11-style plot of the fit and a Fig 3.2-style stress-strain "
                   "plot of the default-parameter runs (PNG + CSV) into this folder")
@click.option("--all-rows", is_flag=True,
              help="fit every run of an experiment, not only the sweep of the relation's "
                   "own parameter pair")
@click.option("--unweighted", is_flag=True,
              help="plain least squares (default: relative residuals, see the docs)")
@click.option("--json", "as_json", is_flag=True, help="print the comparison as JSON")
def fit(results, out, plot_dir, all_rows, unweighted, as_json):
    """Fit Eqs 3.1-3.4 to the UCS / tension runs of campaign RESULTS folders (give a
    compression and a tension campaign together to get all of K1..K8).

    \b
    Example:
      silcsim calibrate fit results/ucs-y-quick --out calibration.yaml"""
    import pandas as pd

    from ..calibration.fit import (
        comparison_table,
        fit_calibration,
        format_comparison,
        plot_calibration,
        plot_stress_strain,
        representative_runs,
    )
    from ..campaign.store import read_summaries

    parts = []
    for r in results:
        p = Path(r)
        if not p.is_dir():
            raise SilcsimError(f"fit: results folder not found: {r}")
        if not (p / "jobs.parquet").exists():
            raise SilcsimError(f"fit: {r} has no jobs.parquet (not a campaign results "
                               f"folder; run `silcsim run CAMPAIGN` first)")
        parts.append(read_summaries(p))
    df = pd.concat([d for d in parts if len(d)], ignore_index=True) \
        if any(len(d) for d in parts) else pd.DataFrame()
    how = "unweighted" if unweighted else "relative residuals"
    source = "fit of " + ", ".join(results) + f" ({len(df)} runs, {how})"
    cal = fit_calibration(df, pairs=not all_rows, source=source,
                          weighting="none" if unweighted else "relative")
    path = cal.save(out)
    files = {}
    if plot_dir:
        files = plot_calibration(df, cal, plot_dir, pairs=not all_rows)
        runs = representative_runs(results)
        if runs:
            files.update(plot_stress_strain(runs, plot_dir))
        else:
            click.echo("no stress-strain series in the results: Fig 3.2 plot skipped",
                       err=True)
    if as_json:
        t = comparison_table(cal)
        click.echo(_json({"calibration": str(path), "source": source,
                               "table": json.loads(t.to_json(orient="records")),
                               "plot": {k: str(v) for k, v in files.items()}}))
        return
    click.echo(f"{source}")
    click.echo(format_comparison(cal))
    missing = [r for r in ("Yc", "Yt", "UCS", "UTS") if not cal.has(r)]
    if missing:
        click.echo(f"not fitted (no runs of their experiment): {', '.join(missing)}")
    click.echo(f"calibration: {path}")
    for v in files.values():
        click.echo(f"plot: {v}")


@calibrate.command("invert")
@click.option("--youngs-modulus", "ym", required=True, metavar="Y",
              help="measured macroscopic Young's modulus, e.g. 1.8GPa")
@click.option("--ucs", "ucs", required=True, metavar="UCS",
              help="measured unconfined compressive strength, e.g. 27.9MPa")
@click.option("--nu-b", "nu_b", default=None, metavar="NU",
              help="beam Poisson's ratio [default: 0.25, or the --config's]")
@click.option("--tan-angle", "tan_angle", default=None, metavar="T",
              help="tangent of the beam friction angle [default: 1, or the --config's]")
@click.option("--calibration", "cal_file", type=click.Path(dir_okay=False), default=None,
              help="calibration file from `silcsim calibrate fit` (default: thesis "
                   "Table 3.3)")
@click.option("--config", "config_in", type=click.Path(dir_okay=False), default=None,
              help="a config to write the beam values into (with --out)")
@click.option("--out", "-o", "out", type=click.Path(dir_okay=False), default=None,
              help="where to write that config")
@click.option("--json", "as_json", is_flag=True, help="print the result as JSON")
def invert_cmd(ym, ucs, nu_b, tan_angle, cal_file, config_in, out, as_json):
    """Beam modulus Yb and cohesion Cb for a measured Young's modulus and UCS
    (thesis Eqs 6.1-6.2). Give the units: a bare number is refused.

    \b
    Example:
      silcsim calibrate invert --youngs-modulus 1.8GPa --ucs 27.9MPa"""
    from ..config import dump_yaml, load_raw, parse_quantity, resolve, set_dotted
    from ..relations import THESIS, Calibration, invert

    if (config_in is None) != (out is None):
        raise SilcsimError("invert: --config IN.yaml and --out OUT.yaml go together")
    y = quantity_with_unit(ym, "stress", "--youngs-modulus", "1.8GPa or 1800MPa")
    s = quantity_with_unit(ucs, "stress", "--ucs", "27.9MPa")
    raw = None
    if config_in is not None:
        raw = load_raw(config_in)
        base = resolve(raw)["material"]
        nu_default, tan_default = base["poisson_ratio"], base["tan_angle"]
    else:
        nu_default, tan_default = 0.25, 1.0
    nu = nu_default if nu_b is None else parse_quantity(nu_b, "dimensionless", "--nu-b")
    tan = tan_default if tan_angle is None else parse_quantity(tan_angle, "dimensionless",
                                                               "--tan-angle")
    cal = THESIS if cal_file is None else Calibration.load(cal_file)
    yb, cb = invert(y, s, nu, tan, cal, names=_INVERT_NAMES)
    written = None
    if raw is not None:
        mat = raw.get("material") or {}
        macro = mat.get("macro") if isinstance(mat, dict) else None
        if isinstance(macro, dict):      # beam values are now explicit
            macro.pop("youngs_modulus", None)
            macro.pop("ucs", None)
            if not macro:
                mat.pop("macro")
        set_dotted(raw, "material.youngs_modulus", f"{yb / 1000:.6g} GPa")
        set_dotted(raw, "material.cohesion", f"{cb:.6g} MPa")
        set_dotted(raw, "material.poisson_ratio", nu)
        set_dotted(raw, "material.tan_angle", tan)
        resolve(raw)                     # the written config must load
        head = (f"# {Path(config_in).name} with beam parameters from `silcsim calibrate "
                f"invert`:\n#   Y {_gpa(y)}, UCS {s:g} MPa, nu_b {nu:g}, tanAngle {tan:g} -> "
                f"Yb {_gpa(yb)}, Cb {cb:.4g} MPa\n#   K1 {cal['K1']:g}, K2 {cal['K2']:g}, "
                f"K5 {cal['K5']:g}, K6 {cal['K6']:g} ({cal.source})\n"
                f"# (bases are merged in and paths made absolute)\n")
        written = Path(out)
        try:
            written.parent.mkdir(parents=True, exist_ok=True)
            tmp = written.with_name(f".{written.name}.tmp")
            tmp.write_text(head + dump_yaml(raw), encoding="utf-8")
            tmp.replace(written)
        except OSError as e:
            raise SilcsimError(f"--out: cannot write {out}: {e.strerror or e}") from None
    if as_json:
        click.echo(_json({"youngs_modulus_MPa": y, "ucs_MPa": s, "nu_b": nu,
                               "tan_angle": tan, "beam_youngs_modulus_MPa": yb,
                               "cohesion_MPa": cb, "calibration": cal.source,
                               "config": str(written) if written else None}))
        return
    click.echo(f"calibration: {cal.source}")
    click.echo(f"  Y   {_gpa(y):>12}   nu_b     {nu:g}")
    click.echo(f"  UCS {s:>8.4g} MPa   tanAngle {tan:g}")
    click.echo(f"  -> Yb {_gpa(yb)} ({yb:.6g} MPa)   [Eq. 6.1: Y (1 + K2 nu_b) / K1]")
    click.echo(f"  -> Cb {cb:.4g} MPa ({cb:.6g})    [Eq. 6.2: UCS (K6 + tanAngle) / K5]")
    if written:
        click.echo(f"config: {written}")


@calibrate.command("match-force")
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--target", "target", required=True, metavar="FORCE",
              help="measured (mean) fracture force to match, e.g. 0.519kN")
@click.option("--repeats", type=int, default=5, show_default=True,
              help="specimens (seeds) per trial cohesion")
@click.option("--tol", default="0.02", show_default=True,
              help="stop when the mean is within this fraction of the target")
@click.option("--max-iter", type=int, default=8, show_default=True,
              help="at most this many trial cohesions (repeat sets)")
@click.option("--cohesion0", default=None, metavar="CB",
              help="first trial cohesion (default: the config's material.cohesion)")
@click.option("--jobs", "-j", "workers", type=int, default=1, show_default=True,
              help="repeats run at once (processes)")
@threads_option()
@click.option("--workdir", type=click.Path(file_okay=False), default=None,
              help="folder for the runs (default results/match-force-<config hash>); "
                   "finished runs in it are reused")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="override a config value, e.g. --set specimen.resolution=0.064")
@click.option("--json", "as_json", is_flag=True, help="print the result as JSON")
def match_force_cmd(config, target, repeats, tol, max_iter, cohesion0, workers, threads,
                    workdir, overrides, as_json):
    """Find the cohesion at which the mean simulated fracture force of CONFIG's specimen
    matches a measured one (thesis 8.3).

    \b
    Example:
      silcsim calibrate match-force configs/demo.yaml --target 5.2kN --repeats 4"""
    from ..calibration.match_force import format_iterations, match_force
    from ..config import load_config, parse_quantity

    if not Path(config).is_file():
        raise SilcsimError(f"match-force: config file {config} not found")
    f = quantity_with_unit(target, "force", "--target", "5.2kN or 5200N")
    tol_v = parse_quantity(tol, "dimensionless", "--tol")
    c0 = None if cohesion0 is None else quantity_with_unit(cohesion0, "stress", "--cohesion0",
                                                           "37.2MPa")
    overrides = list(overrides)
    if threads is not None:
        overrides.append(f"run.threads={threads}")
    cfg = load_config(config, overrides)

    def show(rec):
        if not as_json:
            if rec["iteration"] == 1:
                click.echo(f"matching a mean fracture force of {f:g} N with {repeats} "
                           f"specimen{'s' if repeats != 1 else ''} per trial")
            click.echo(f"  iteration {rec['iteration']}: Cb {rec['cohesion_MPa']:.4f} MPa -> "
                       f"mean {rec['mean_N']:.2f} N (SD {rec['sd_N']:.2f}, SE "
                       f"{rec['se_N']:.2f}, n {len(rec['forces_N'])})")

    res = match_force(cfg, f, repeats=repeats, tol=tol_v, max_iter=max_iter,
                      workdir=workdir, workers=workers, threads=threads, cohesion0=c0,
                      on_iteration=show)
    if as_json:
        click.echo(_json(res, default=float))
    else:
        click.echo(format_iterations(res))
        se = res["cohesion_se_MPa"]
        se_txt = f" ± {se:.3g}" if math.isfinite(se) else ""
        click.echo(f"cohesion {res['cohesion_MPa']:.4g}{se_txt} MPa (SE from SE(mean) / "
                   f"slope {res['slope_N_per_MPa']:.4g} N/MPa); "
                   f"{'converged' if res['converged'] else 'NOT converged'}"
                   f"{': ' + res['message'] if res['message'] else ''}")
        click.echo(f"runs and match_force.json in {res['workdir']}")
    if not res["converged"]:
        sys.exit(1)
