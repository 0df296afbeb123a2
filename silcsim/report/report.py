"""The campaign report: figures, report.html (self-contained) and report.md.

    from silcsim.report import report
    rep = report("results/demo")                 # -> results/demo/report/
    rep.html, rep.markdown, [f.name for f in rep.figures]

report.html embeds every figure (base64 PNG) and the statistics tables, so it can be
mailed as one file; report.md shows the same with the figure files beside it. Each figure
also has its CSV (the numbers it plots) and the folder holds stats.csv (all statistics).
An empty or partial campaign gives a report that says so in its first line.
"""
from __future__ import annotations

import base64
import html
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .aggregate import (
    ENERGY_MEASURE,
    Study,
    load_studies,
    not_fractured,
    output_paths,
    write_stats,
    write_table,
)
from .setup import setup_rows

__all__ = ["report", "Report", "summary_table"]

MAX_TABLE_ROWS = 200
MAX_FAILED_ROWS = 50

#: measures shown in the report's statistics table: (column, heading, factor, digits,
#: when): "always", "nonzero" (some group's mean is not 0) or "fsa" (pre-existing cracks)
TABLE_MEASURES = [
    ("fracture_force_N", "Fracture force (kN)", 1e-3, 3, "always"),
    ("stiffness_N_per_mm", "Stiffness (kN/mm)", 1e-3, 3, "always"),
    (ENERGY_MEASURE, "Specific energy (J/kg)", 1.0, 3, "always"),
    ("broken_bonds_end_pct", "Broken bonds at end (%)", 1.0, 3, "always"),
    ("n_major_fragments", "Major fragments", 1.0, 2, "always"),
    ("damage_pct", "Da (%)", 1.0, 3, "nonzero"),
    ("fsa_mm2", "FSA (mm²)", 1.0, 4, "nonzero"),
    ("nfsa_mm2", "NFSA (mm²)", 1.0, 4, "fsa"),
    ("grade_achieved", "Grade achieved (-)", 1.0, 3, "nonzero"),
    ("youngs_modulus_MPa", "Young's modulus (MPa)", 1.0, 4, "nonzero"),
    ("ucs_MPa", "UCS (MPa)", 1.0, 4, "nonzero"),
    ("uts_MPa", "UTS (MPa)", 1.0, 4, "nonzero"),
]


@dataclass
class Report:
    """What report() wrote."""

    out_dir: Path
    html: Path
    markdown: Path
    figures: list = field(default_factory=list)     # FigureInfo
    skipped: list = field(default_factory=list)     # "what: why"
    status: str = ""
    study: Study | None = None


def _g(v, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    if x != 0 and 1e-3 <= abs(x) < 1e6:   # plain notation, at least the integer digits
        digits = max(digits, int(math.floor(math.log10(abs(x)))) + 1)
    return f"{x:.{digits}g}"


def summary_table(study: Study, max_rows: int = MAX_TABLE_ROWS) -> pd.DataFrame:
    """The statistics in display form: one row per sweep point, the swept values in
    display units, n, and mean ± SD of the main measures, the log-normal E50 and sigma."""
    from .figures.base import key_short, key_values

    st = study.stats
    if st.empty:
        return pd.DataFrame()
    out = pd.DataFrame(index=st.index)
    for k, c in study.swept.items():
        if c not in study.group_columns:
            continue
        from .figures.base import KEY_UNITS
        unit = KEY_UNITS.get(k, "")
        vals = key_values(study, k, st)
        head = f"{key_short(k)} ({unit})" if unit else key_short(k)
        if vals.notna().any():
            out[head] = [_g(v, 4) for v in vals]
        else:
            out[head] = st[c].astype(str)
    out["jobs"] = st["n_jobs"].astype(int)
    out["done"] = st["n"].astype(int)
    if st["n_failed"].any():
        out["failed"] = st["n_failed"].astype(int)
    def nonzero(c):
        v = st[f"{c}_mean"].astype(float) if f"{c}_mean" in st else pd.Series(dtype=float)
        return bool((np.isfinite(v) & (v != 0)).any())

    for col, head, fac, dig, when in TABLE_MEASURES:
        if f"{col}_mean" not in st or not np.isfinite(st[f"{col}_mean"].astype(float)).any():
            continue
        if (when == "nonzero" and not nonzero(col)) or (when == "fsa" and not nonzero("fsa_mm2")):
            continue
        m = st[f"{col}_mean"].astype(float) * fac
        sd = st[f"{col}_sd"].astype(float) * fac
        out[head] = [
            "" if not math.isfinite(a) else (_g(a, dig) + (f" ± {_g(b, 2)}"
                                                          if math.isfinite(b) else ""))
            for a, b in zip(m, sd)]
    if "E50_J_per_kg" in st and np.isfinite(st["E50_J_per_kg"].astype(float)).any():
        out["E50 (J/kg)"] = [_g(v, 3) for v in st["E50_J_per_kg"].astype(float)]
        out["σ (ln E)"] = [_g(v, 2) for v in st["lognormal_sigma"].astype(float)]
        out["log-normal R²"] = [_g(v, 2) for v in st["lognormal_r2"].astype(float)]
        out["KS p"] = [_g(v, 2) for v in st["lognormal_ks_pvalue"].astype(float)]
    return out.head(max_rows).reset_index(drop=True)


def _failed(study: Study) -> pd.DataFrame:
    res = study.results
    if "status" not in res:
        return pd.DataFrame()
    f = res[res["status"] == "failed"]
    cols = [c for c in ("job_id", "label", "error", "log") if c in f]
    return f[cols].head(MAX_FAILED_ROWS).reset_index(drop=True)


def _counts_text(study: Study) -> str:
    order = ("done", "failed", "running", "interrupted", "pending")
    text = ", ".join(f"{study.counts[s]} {s}" for s in order if study.counts.get(s)) or "none"
    k = int(not_fractured(study.done).sum()) if len(study.done) else 0
    if k:
        text += (f"; {k} of the finished runs ended before the specimen failed (not "
                 "fractured: excluded from every mean, shown apart in the figures)")
    return text


# ------------------------------------------------------------------ html

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1100px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{margin-top:1.6em;border-bottom:1px solid #ddd}
.status{font-size:1.05em;padding:.6em .8em;background:#f3f6fb;border-left:4px solid #1f4e9c}
.status.warn{background:#fff6e5;border-left-color:#e67e22}
.status.empty{background:#fdecea;border-left-color:#c0392b}
table{border-collapse:collapse;font-size:.85em;margin:.6em 0;display:block;overflow-x:auto}
th,td{border:1px solid #ddd;padding:.25em .5em;text-align:right;white-space:nowrap}
th{background:#f5f5f5}td.l,th.l{text-align:left;white-space:normal}
figure{margin:1.4em 0;padding:.5em;border:1px solid #eee}
figure img{max-width:100%;height:auto}figcaption{font-size:.9em;color:#444}
.tag{display:inline-block;background:#1f4e9c;color:#fff;border-radius:3px;padding:0 .4em;
font-size:.8em;margin-right:.4em}.muted{color:#777;font-size:.85em}
"""


def _text(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return str(v)


def breakage_table(study: Study) -> pd.DataFrame:
    """The campaign's breakage parameters (docs/breakage.md) in display form: one row per
    distinct fit in stats.parquet (JK A, b, A·b per size class; Tavares Einf, d0, phi),
    each value ± its standard error. Empty when the campaign has none."""
    st = study.stats
    fits = [("JK t10 = A (1 - exp(-b Ecs))", "jk_n", [("A (%)", "jk_A_pct"),
                                                     ("b (t/kWh)", "jk_b_t_per_kWh"),
                                                     ("A·b", "jk_Ab")]),
            ("Tavares E50(d) = Einf (1 + (d0/d)^phi)", "tavares_n_sizes",
             [("Einf (J/kg)", "tavares_Einf_J_per_kg"), ("d0 (mm)", "tavares_d0_mm"),
              ("phi", "tavares_phi")]),
            ("Vogel-Peukert S = 1 - exp(-fMat x (W - Wmin))", "vp_n",
             [("fMat (kg/(J m))", "vp_f_mat_kg_per_J_m"),
              ("Wm,min (J/kg)", "vp_W_min_J_per_kg")])]
    rows = []
    for name, ncol, params in fits:
        cols = [c for _, c in params]
        if cols[0] not in st or not np.isfinite(st[cols[0]].astype(float)).any():
            continue
        for _, r in st.drop_duplicates(subset=cols).iterrows():
            if not np.isfinite(float(r[cols[0]])):
                continue
            row = {"model": name, "points": int(r[ncol])}
            for i, (head, c) in enumerate(params):
                se = r.get(f"{c}_se", np.nan)
                row[f"p{i + 1}"] = f"{head} = {_g(r[c], 3)}" + (
                    f" ± {_g(se, 2)}" if np.isfinite(se) else "")
            rows.append(row)
    return pd.DataFrame(rows)


def energy_balance_table(study: Study) -> pd.DataFrame:
    """Drop-weight campaigns: the weight's energy balance per sweep point (means over its
    runs): input, into the specimen, rebound, dissipated in the specimen (% of the input),
    and the largest closure error of the weight's account. Empty otherwise."""
    d = study.done
    if "weight_balance_error_pct" not in d or not d["weight_balance_error_pct"].notna().any():
        return pd.DataFrame()
    d = d[d["weight_balance_error_pct"].notna()]
    keys = [c for c in study.group_columns if c in d.columns]
    rows = []
    for key, g in (d.groupby(keys, dropna=False, sort=True) if keys else [((), d)]):
        key = key if isinstance(key, tuple) else (key,)
        e = g["input_energy_mJ"].astype(float)

        def pct(col):
            return _g(float((100.0 * g[col].astype(float) / e).mean()), 3)
        row = {k.split(".")[-1]: v for k, v in zip(keys, key)}
        row.update({"runs": len(g), "input (mJ)": _g(float(e.mean()), 4),
                    "into the specimen (%)": pct("weight_work_on_specimen_mJ"),
                    "rebound (%)": pct("weight_rebound_energy_mJ"),
                    "dissipated in the specimen (%)": pct("dissipated_energy_mJ"),
                    "largest closure error (%)": _g(float(
                        g["weight_balance_error_pct"].abs().max()), 2)})
        rows.append(row)
    return pd.DataFrame(rows)


SILC_A_TEXT = ("On the SILC test A is the plateau of primary fracture: the ball never meets "
               "the rod, so the progeny is not crushed as under a drop weight, and A comes "
               "out far below the 50-80 % of laboratory drop-weight tests. The virtual "
               "drop-weight tester (experiment: drop_weight, campaigns/dwt-quick.yaml) "
               "crushes it against an anvil (docs/breakage.md).")


def silc_jk(study: Study) -> bool:
    """A JK fit made on SILC runs (where A means primary fracture only)."""
    d = study.done
    return ("jk_A_pct" in study.stats and bool(np.isfinite(
        study.stats["jk_A_pct"].astype(float)).any()) and "experiment" in d
        and bool((d["experiment"] == "silc").any()))


ENERGY_TEXT = ("The weight's account per run: input (its kinetic energy at impact) + the "
               "gravity work on it = rebound + its work on the specimen + its spring against "
               "the anvil; the closure error is what that misses (docs/breakage.md).")


def _html_table(df: pd.DataFrame, left=()) -> str:
    if df is None or df.empty:
        return "<p class='muted'>(none)</p>"
    head = "".join(f"<th class='{'l' if c in left else ''}'>{html.escape(str(c))}</th>"
                   for c in df.columns)
    rows = []
    for _, r in df.iterrows():
        cells = "".join(f"<td class='{'l' if c in left else ''}'>{html.escape(_text(v))}</td>"
                        for c, v in r.items())
        rows.append(f"<tr>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def _status_class(study: Study) -> str:
    if study.is_empty:
        return "status empty"
    if study.is_partial or study.counts.get("failed"):
        return "status warn"
    return "status"


def _html(study: Study, figures, skipped, fmt: str, repro=None, setup=()) -> str:
    e = html.escape
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>silcsim report: {e(study.name)}</title><style>{CSS}</style></head><body>",
             f"<h1>{e(study.name)}</h1>"]
    if study.description:
        parts.append(f"<p>{e(study.description)}</p>")
    parts.append(f"<p class='{_status_class(study)}'>{e(study.status_line())}</p>")
    for n in study.notes:
        parts.append(f"<p class='muted'>{e(n)}</p>")
    swept = ", ".join(f"{k}" for k, c in study.swept.items()) or "nothing (one sweep point)"
    folders = ", ".join(str(p) for p in (study.sources or [study.results_dir]))
    parts.append(f"<p class='muted'>Results folder{'s' if study.sources else ''}: "
                 f"{e(folders)}<br>"
                 f"Swept: {e(swept)}<br>Written {e(time.strftime('%Y-%m-%d %H:%M'))} by "
                 f"silcsim report</p>")
    if setup:
        parts.append("<h2>Set-up</h2>")
        parts.append("<table>" + "".join(f"<tr><th style='text-align:left'>{e(k)}</th>"
                                         f"<td style='text-align:left'>{e(v)}</td></tr>"
                                         for k, v in setup) + "</table>")
    parts.append("<h2>Jobs</h2>")
    parts.append(f"<p>{e(_counts_text(study))} (of {study.n_jobs}).</p>")
    failed = _failed(study)
    if not failed.empty:
        parts.append("<h3>Failed jobs</h3>")
        parts.append(_html_table(failed, left=("label", "error", "log")))
        n_failed = study.counts.get("failed", 0)
        if n_failed > len(failed):
            parts.append(f"<p class='muted'>... and {n_failed - len(failed)} more "
                         f"(silcsim status shows them all).</p>")
    if not study.is_empty:
        parts.append("<h2>Statistics per sweep point</h2>")
        tab = summary_table(study)
        parts.append("<p class='muted'>Measures: mean ± sample SD over the finished "
                     "specimens; E50 and "
                     "σ: maximum-likelihood log-normal fit (Eq. 4.5) of the specific fracture "
                     "energy, with the R² of its CDF and the Kolmogorov-Smirnov p-value. All "
                     "statistics (n, mean, SD, SE, median of every measure): stats.csv.</p>")
        parts.append(_html_table(tab))
        if len(study.stats) > len(tab):
            parts.append(f"<p class='muted'>First {len(tab)} of {len(study.stats)} sweep points "
                         f"shown; stats.csv has them all.</p>")
        brk = breakage_table(study)
        if not brk.empty:
            parts.append("<h2>Breakage parameters</h2>")
            parts.append("<p class='muted'>Fits over the campaign's runs (docs/breakage.md), "
                         "± one standard error; columns jk_*, tavares_* and vp_* of stats.csv."
                         "</p>")
            parts.append(_html_table(brk, left=("model", "p1", "p2", "p3")))
            if silc_jk(study):
                parts.append(f"<p class='muted'>{e(SILC_A_TEXT)}</p>")
        bal = energy_balance_table(study)
        if not bal.empty:
            parts.append("<h2>Energy balance of the drop weight</h2>")
            parts.append(f"<p class='muted'>{e(ENERGY_TEXT)}</p>")
            parts.append(_html_table(bal))
        if repro is not None and not repro.empty:
            parts.append("<h2>Reproduction of the thesis's numbers</h2>")
            parts.append(f"<p class='muted'>{e(REPRO_TEXT)} All columns: "
                         f"<a href='reproduction.csv'>reproduction.csv</a>.</p>")
            parts.append(_html_table(reproduction_display(repro),
                                     left=("Thesis", "Quantity", "Campaign",
                                           "Known reason for a difference")))
        parts.append("<h2>Figures</h2>")
        if not figures:
            parts.append("<p>No figure could be drawn for this campaign.</p>")
        for f in figures:
            img = base64.b64encode(f.png).decode("ascii")
            tag = f"<span class='tag'>{e(f.thesis)}</span>" if f.thesis else ""
            parts.append(
                f"<figure id='{e(f.name)}'><img alt='{e(f.title)}' "
                f"src='data:image/png;base64,{img}'><figcaption>{tag}<b>{e(f.title)}.</b> "
                f"{e(f.caption)} <span class='muted'>Files: {e(f.path.name)}, "
                f"<a href='{e(f.csv.name)}'>{e(f.csv.name)}</a>.</span></figcaption></figure>")
    if skipped:
        parts.append("<h3>Not drawn</h3><ul>" + "".join(f"<li>{e(s)}</li>" for s in skipped)
                     + "</ul>")
    parts.append("</body></html>")
    return "\n".join(parts)


# ------------------------------------------------------------------ markdown

def _md_table(df: pd.DataFrame) -> str:
    if df is None or df.empty:
        return "(none)\n"

    def cell(v):
        s = "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
        return s.replace("|", "\\|").replace("\n", " ")
    lines = ["| " + " | ".join(cell(c) for c in df.columns) + " |",
             "|" + "|".join("---" for _ in df.columns) + "|"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(cell(v) for v in r) + " |")
    return "\n".join(lines) + "\n"


def reproduction_display(rep: pd.DataFrame) -> pd.DataFrame:
    """The reproduction table for reading: numbers rounded, the interval in one column."""
    if rep is None or rep.empty:
        return pd.DataFrame()
    out = pd.DataFrame({
        "Thesis": rep["thesis_ref"], "Quantity": rep["quantity"], "Unit": rep["unit"],
        "Thesis value": rep["thesis_value"].map(_g),
        "silcsim (95 % CI)": [
            "" if not np.isfinite(v) else _g(v) + (f" [{_g(lo)}, {_g(hi)}]"
                                                   if np.isfinite(lo) else "")
            for v, lo, hi in zip(rep["silcsim_value"].astype(float),
                                 rep["ci_low"].astype(float), rep["ci_high"].astype(float))],
        "Ratio": rep["ratio"].astype(float).map(lambda v: f"{v:.2f}" if np.isfinite(v) else ""),
        "n": rep["n"],
        "Trend thesis / silcsim": [f"{a} / {b}" if a or b else "" for a, b in
                                   zip(rep["trend_thesis"].fillna(""),
                                       rep["trend_silcsim"].fillna(""))],
        "Agrees": rep["trend_agrees"].map(lambda v: "" if v is None or v is np.nan
                                          else ("yes" if v else "no")),
        "Resolution": rep["resolution"], "Repeats": rep["repeats"],
        "Campaign": rep["campaign"], "Known reason for a difference": rep["reason"]})
    return out


REPRO_TEXT = ("Every number the thesis states that these campaigns measure, beside silcsim's "
              "value (mean over the finished specimens with its 95 % Student-t interval; K "
              "values: fit ± 1.96 SE), the ratio, and the trend over the study's levels (sign "
              "of the Spearman rank correlation with the swept key). Nothing is tuned to a "
              "thesis number; the last column gives the known reason for a difference.")


def _markdown(study: Study, figures, skipped, repro=None, setup=()) -> str:
    out = [f"# {study.name}", ""]
    if study.description:
        out += [study.description, ""]
    out += [f"**{study.status_line()}**", ""]
    out += [f"- {n}" for n in study.notes]
    swept = ", ".join(study.swept) or "nothing (one sweep point)"
    folders = ", ".join(f"`{p}`" for p in (study.sources or [study.results_dir]))
    out += [f"Results folder{'s' if study.sources else ''}: {folders}  ", f"Swept: {swept}", ""]
    if setup:
        out += ["## Set-up", "", "| | |", "|---|---|"]
        out += [f"| {k} | {str(v).replace('|', '/')} |" for k, v in setup] + [""]
    out += ["## Jobs", "", f"{_counts_text(study)} (of {study.n_jobs}).", ""]
    failed = _failed(study)
    if not failed.empty:
        out += ["### Failed jobs", "", _md_table(failed)]
    if not study.is_empty:
        tab = summary_table(study)
        out += ["## Statistics per sweep point", "",
                "Measures: mean ± sample SD over the finished specimens; E50 and σ: log-normal fit "
                "(Eq. 4.5) of the specific fracture energy. All statistics: "
                "[stats.csv](stats.csv).", "", _md_table(tab)]
        brk = breakage_table(study)
        if not brk.empty:
            out += ["## Breakage parameters", "", "Fits over the campaign's runs "
                    "(docs/breakage.md), ± one standard error; columns jk_*, tavares_* and vp_* "
                    "of [stats.csv](stats.csv).", "", _md_table(brk)]
            if silc_jk(study):
                out += [SILC_A_TEXT, ""]
        bal = energy_balance_table(study)
        if not bal.empty:
            out += ["## Energy balance of the drop weight", "", ENERGY_TEXT, "",
                    _md_table(bal)]
        if repro is not None and not repro.empty:
            out += ["## Reproduction of the thesis's numbers", "", REPRO_TEXT + " All "
                    "columns: [reproduction.csv](reproduction.csv).", "",
                    _md_table(reproduction_display(repro))]
        out += ["## Figures", ""]
        if not figures:
            out += ["No figure could be drawn for this campaign.", ""]
        for f in figures:
            tag = f"{f.thesis}: " if f.thesis else ""
            out += [f"### {tag}{f.title}", "", f"![{f.title}]({f.path.name})", "",
                    f"{f.caption} Data: [{f.csv.name}]({f.csv.name}).", ""]
    if skipped:
        out += ["### Not drawn", ""] + [f"- {s}" for s in skipped] + [""]
    return "\n".join(out)


# ------------------------------------------------------------------ entry point

MANIFEST = ".silcsim-report-files"


def _remove_previous(out: Path) -> None:
    """Delete the figure and CSV files an earlier report wrote here (listed in its
    manifest), so a figure the campaign no longer supports does not linger."""
    m = out / MANIFEST
    try:
        names = m.read_text().split()
    except OSError:
        return
    for n in names:
        p = out / n
        if p.parent == out and p.is_file():
            p.unlink()

def report(results_dir, out_dir=None, fmt: str = "png", experiments=None,
           study: Study | None = None, calibration=None) -> Report:
    """Write the figures that fit the campaign's swept parameters, report.html and
    report.md into out_dir (default <results_dir>/report). `fmt`: png | pdf | svg for the
    figure files (report.html always embeds PNG renderings). `experiments`: a CSV file
    (or folder of them) of measured fracture forces for the DEM-vs-experiment figures;
    default the numbers the thesis states (silcsim/report/experiments/). Never fails on an empty or
    partial campaign: the report says what is there."""
    from ..campaign.store import atomic_write_text
    from ..errors import SilcsimError

    fmt = (fmt or "png").lower()
    if fmt not in ("png", "pdf", "svg"):
        raise SilcsimError(f"--format {fmt}: use png, pdf or svg")
    study = load_studies(results_dir) if study is None else study
    pooled = bool(study.sources)
    if pooled and out_dir is None:
        raise SilcsimError("--out: required when pooling several results folders (the "
                           "report of the pooled study needs a folder of its own)")
    out = Path(out_dir).expanduser() if out_dir is not None else study.results_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    if not study.is_empty:
        # the tidy tables beside the report: in the results folder, or with a pooled
        # study in the report's folder
        rpath, spath = output_paths(out if pooled else study.results_dir)
        write_table(study.results, rpath)
        write_stats(study, spath, calibration)
    figures, skipped = [], []
    repro = None
    _remove_previous(out)
    if not study.is_empty:
        from .figures import make_figures

        figures, skipped = make_figures(study, out, fmt=fmt, experiments=experiments,
                                        calibration=calibration)
        atomic_write_text(out / "stats.csv", study.stats.to_csv(index=False))
        from .reproduction import reproduction_table

        try:
            repro = reproduction_table([study], calibration=calibration)
        except Exception as err:  # noqa: BLE001 - the table must not sink the report
            skipped.append(f"reproduction table: {type(err).__name__}: {err}")
            repro = None
        if repro is not None and not repro.empty:
            atomic_write_text(out / "reproduction.csv", repro.to_csv(index=False))
    html_path = out / "report.html"
    md_path = out / "report.md"
    setup = setup_rows(study, calibration)
    atomic_write_text(html_path, _html(study, figures, skipped, fmt, repro, setup))
    atomic_write_text(md_path, _markdown(study, figures, skipped, repro, setup))
    written = [p.name for f in figures for p in (f.path, f.csv)]
    written += ["stats.csv"] if not study.is_empty else []
    written += ["reproduction.csv"] if repro is not None and not repro.empty else []
    atomic_write_text(out / MANIFEST, "\n".join(written) + "\n")
    return Report(out_dir=out, html=html_path, markdown=md_path, figures=figures,
                  skipped=skipped, status=study.status_line(), study=study)
