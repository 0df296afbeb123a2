"""Fitting Eqs 3.1-3.4 to virtual UCS / direct-tension results (thesis section 3.3).

    from silcsim.campaign.store import read_summaries
    cal = fit_calibration(read_summaries("results/calibration-quick"))
    print(format_comparison(cal))              # beside thesis Table 3.3, with ratios
    cal.save("calibration.yaml"); plot_calibration(df, cal, "figures/")

Every summary row carries its resolved configuration as `config.<key>` columns. Each
relation is fitted with scipy.optimize.curve_fit to the rows of its experiment (ucs
rows for Yc and UCS, tension rows for Yt and UTS); standard errors are the square roots
of the covariance diagonal and R^2 is that of the fitted property itself (Yc, not
Yc / Yb), from the plain residuals.

Weighting: the scatter of a DEM property between specimens grows with the property
(it is roughly a fixed fraction of it), and the sweeps span a factor of 5-13 in Yb and
Cb. An unweighted fit then lets the largest values dominate and its covariance
understates the standard errors (by ~40 % on a 3 x 3 grid with 0.4 % relative scatter).
The default `weighting="relative"` therefore fits relative residuals (curve_fit with
sigma = |measured|); `weighting="none"` is the plain least-squares fit.

The thesis varied the parameters in pairs, the other pair held at its Table 3.1 values:
(Yb, nu_b) for the moduli, (Cb, tanAngle) for the strengths. With `pairs=True` (the
default) a relation is therefore fitted to the rows where the other pair is at its most
common combination - the rows of its own sweep in a campaign like
campaigns/calibration-*.yaml, whose two sweeps meet at no point. `pairs=False` uses every
row of the experiment.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import SilcsimError
from ..layout import STRESS_STRAIN
from ..relations import RELATIONS, THESIS, Calibration, Relation

__all__ = ["fit_calibration", "fit_relation", "calibration_points", "comparison_table",
           "format_comparison", "plot_calibration", "plot_stress_strain", "representative_runs",
           "MIN_POINTS"]

#: a relation needs at least this many distinct (x, x2) points (2 constants + 1 for SEs)
MIN_POINTS = 3
_EXPERIMENT = "config.experiment"
_DEFAULTS_T31 = {"config.material.youngs_modulus": 75000.0,
                 "config.material.poisson_ratio": 0.25,
                 "config.material.cohesion": 175.0, "config.material.tan_angle": 1.0}


def _rows(df, rel: Relation, pairs: bool):
    """The rows of df that measure rel: its experiment, finite values, the other pair
    held (pairs=True)."""
    import pandas as pd

    if df is None or len(df) == 0:
        return pd.DataFrame()
    if _EXPERIMENT not in df.columns:
        raise SilcsimError("fit: the results have no config.experiment column (are they "
                           "summaries of silcsim runs?)")
    sel = df[df[_EXPERIMENT].astype(str) == rel.experiment]
    if len(sel) == 0:
        return sel
    missing = [c for c in (rel.x, rel.x2, rel.y) if c not in sel.columns]
    if missing:
        raise SilcsimError(f"fit: {rel.experiment} results have no column {missing[0]}")
    vals = sel[[rel.x, rel.x2, rel.y]].apply(pd.to_numeric, errors="coerce")
    sel = sel[np.isfinite(vals.to_numpy(dtype=float)).all(axis=1)]
    if pairs and len(sel) and all(c in sel.columns for c in rel.other):
        combos = sel[list(rel.other)].round(12).apply(tuple, axis=1)
        counts = combos.value_counts()
        top = counts[counts == counts.max()].index.tolist()
        t31 = tuple(_DEFAULTS_T31[c] for c in rel.other)
        keep = t31 if t31 in top else sorted(top)[0]
        sel = sel[combos == keep]
    return sel


def calibration_points(df, pairs: bool = True):
    """One row per measurement used by the fit: relation, experiment, x (Yb or Cb, MPa),
    x2 (nu_b or tanAngle), measured (Yc, Yt, UCS or UTS, MPa) and ratio = measured / x;
    plus job_id when the summaries carry it."""
    import pandas as pd

    parts = []
    for rel in RELATIONS.values():
        sel = _rows(df, rel, pairs)
        if len(sel) == 0:
            continue
        y = sel[rel.y].to_numpy(dtype=float)
        if rel.name in ("UCS", "UTS"):
            y = np.abs(y)      # strengths are magnitudes (a tension peak may be signed)
        ok = y > 0             # a zero or negative modulus / strength is a failed measurement
        sel, y = sel[ok], y[ok]
        if len(sel) == 0:
            continue
        part = pd.DataFrame({
            "relation": rel.name, "experiment": rel.experiment,
            "x": sel[rel.x].to_numpy(dtype=float), "x2": sel[rel.x2].to_numpy(dtype=float),
            "measured": y})
        part["ratio"] = part["measured"] / part["x"]
        if "job_id" in sel.columns:
            part["job_id"] = sel["job_id"].to_numpy()
        parts.append(part)
    if not parts:
        return pd.DataFrame(columns=["relation", "experiment", "x", "x2", "measured", "ratio"])
    return pd.concat(parts, ignore_index=True)


def fit_relation(name: str, x, x2, y, p0=None, weighting: str = "relative") -> dict:
    """Fit one of Eqs 3.1-3.4 to the points (x, x2) -> y. Returns {K name: value},
    {K name: SE}, r2, n (points), n_distinct; raises a one-line SilcsimError when the
    points cannot determine both constants. weighting: relative | none (module doc)."""
    from scipy.optimize import OptimizeWarning, curve_fit

    rel = RELATIONS[name]
    x, x2, y = (np.asarray(a, dtype=float).ravel() for a in (x, x2, y))
    distinct = len({(round(a, 12), round(b, 12)) for a, b in zip(x, x2)})
    n2 = len(np.unique(np.round(x2, 12)))
    need = (f"fit: {name} (Eq. {rel.equation}, {rel.ks[0]}, {rel.ks[1]}) needs "
            f"{rel.experiment} runs at >= {MIN_POINTS} distinct ({rel.x_label}, "
            f"{rel.x2_label}) points with >= 2 values of {rel.x2_label}")
    if distinct < MIN_POINTS or n2 < 2:
        raise SilcsimError(f"{need}; got {distinct} point{'s' if distinct != 1 else ''} "
                           f"({n2} value{'s' if n2 != 1 else ''} of {rel.x2_label})")
    if np.any(x <= 0):
        raise SilcsimError(f"fit: {name}: {rel.x_label} must be > 0 in every run")
    if weighting not in ("relative", "none"):
        raise SilcsimError(f"fit: weighting must be relative or none, got {weighting!r}")
    sigma = None
    if weighting == "relative":
        if np.any(y <= 0):
            raise SilcsimError(f"fit: {name}: relative weighting needs measured values > 0 "
                               f"(fit with weighting='none')")
        sigma = np.abs(y)
    if p0 is None:
        p0 = [THESIS.K[k] for k in rel.ks]

    def model(X, a, b):
        return rel.func(X[0], X[1], a, b)

    X = np.vstack([x, x2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        try:
            popt, pcov = curve_fit(model, X, y, p0=p0, sigma=sigma, absolute_sigma=False,
                                   maxfev=20000)
        except (RuntimeError, ValueError) as e:
            raise SilcsimError(f"fit: {name} (Eq. {rel.equation}) did not converge: "
                               f"{' '.join(str(e).split())}") from None
    se = np.sqrt(np.diag(pcov)) if np.all(np.isfinite(pcov)) else np.full(2, np.nan)
    pred = model(X, *popt)
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - np.mean(y)) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else (1.0 if ss_res == 0 else float("nan"))
    return {"K": {k: float(v) for k, v in zip(rel.ks, popt)},
            "SE": {k: (float(s) if math.isfinite(s) else None) for k, s in zip(rel.ks, se)},
            "r2": r2, "n": int(len(y)), "n_distinct": int(distinct)}


def fit_calibration(df, *, relations=None, pairs: bool = True, source: str = "",
                    weighting: str = "relative") -> Calibration:
    """K1..K8 fitted to summary rows (a DataFrame, e.g. read_summaries(results_dir)).

    relations: the relations to fit (default: every one whose experiment has rows; the
    others stay None in the result); pairs, weighting: see the module doc. Errors are one-line
    SilcsimErrors: no usable rows at all, or a relation with too few distinct points."""
    pts = calibration_points(df, pairs=pairs)
    have = list(dict.fromkeys(pts["relation"])) if len(pts) else []
    if relations is None:
        todo = [r for r in RELATIONS if r in have]
        if not todo:
            n = 0 if df is None else len(df)
            raise SilcsimError(f"fit: no ucs or tension runs with finite results among the "
                               f"{n} summary rows (run a calibration campaign, e.g. "
                               f"campaigns/calibration-quick.yaml)")
    else:
        todo = list(relations)
        for r in todo:
            if r not in RELATIONS:
                raise SilcsimError(f"fit: unknown relation {r!r} (Yc, Yt, UCS, UTS)")
            if r not in have:
                rel = RELATIONS[r]
                raise SilcsimError(f"fit: {r} (Eq. {rel.equation}) needs {rel.experiment} "
                                   f"runs with a finite {rel.y}; the results have none")
    cal = Calibration(source=source or "fit")
    for r in todo:
        p = pts[pts["relation"] == r]
        res = fit_relation(r, p["x"], p["x2"], p["measured"], weighting=weighting)
        cal.K.update(res["K"])
        cal.SE.update(res["SE"])
        cal.R2[r] = res["r2"]
        cal.n_points[r] = res["n"]
    return cal


# ---------------------------------------------------------------- comparison

def comparison_table(cal: Calibration, reference: Calibration = THESIS):
    """One row per K: relation, K, value, se, reference value and se, ratio value /
    reference, and the relation's R^2 (fit and reference)."""
    import pandas as pd

    rows = []
    for rel in RELATIONS.values():
        for k in rel.ks:
            v, ref = cal.K[k], reference.K[k]
            rows.append({"relation": rel.name, "equation": rel.equation, "K": k, "value": v,
                         "se": cal.SE[k], "reference": ref, "reference_se": reference.SE[k],
                         "ratio": (v / ref) if (v is not None and ref) else None,
                         "r2": cal.R2[rel.name], "reference_r2": reference.R2[rel.name],
                         "n_points": cal.n_points[rel.name]})
    return pd.DataFrame(rows)


def _pm(v, se, fmt="{:.4g}"):
    if v is None:
        return "-"
    s = fmt.format(v)
    return s + (f" ± {se:.3g}" if se is not None else " ± ?")


def format_comparison(cal: Calibration, reference: Calibration = THESIS) -> str:
    """Text table of the fitted K values (± SE) and R^2 beside the reference's (the
    thesis's Table 3.3 by default), with the ratio fitted / reference."""
    t = comparison_table(cal, reference)
    ref_name = "thesis Table 3.3" if reference is THESIS else (reference.source or "reference")
    head = (f"{'relation':<10}{'K':<4}{'fitted ± SE':>22}   {ref_name + ' ± SE':>22}"
            f"{'ratio':>8}")
    lines = [head, "-" * len(head)]
    for rel in RELATIONS.values():
        sub = t[t["relation"] == rel.name]
        for i, r in enumerate(sub.itertuples(index=False)):
            label = f"{rel.name} ({rel.equation})" if i == 0 else ""
            ratio = "-" if r.ratio is None or (isinstance(r.ratio, float) and
                                               math.isnan(r.ratio)) else f"{r.ratio:.3f}"
            lines.append(f"{label:<10}{r.K:<4}{_pm(r.value, r.se):>22}   "
                         f"{_pm(r.reference, r.reference_se):>22}{ratio:>8}")
        r2, rr2 = cal.R2[rel.name], reference.R2[rel.name]
        n = cal.n_points[rel.name]
        fit_r2 = "-" if r2 is None else f"{r2:.4f}"
        ref_r2 = "-" if rr2 is None else f"{rr2:.4f}"
        npts = f" (n = {n})" if n else ""
        lines.append(f"{'':<10}{'R^2':<4}{fit_r2 + npts:>22}   {ref_r2:>22}")
    return "\n".join(lines)


# ---------------------------------------------------------------------- plot

def plot_calibration(df, cal: Calibration, out_dir, *, pairs: bool = True,
                     reference: Calibration = THESIS, name: str = "fig3_11") -> dict:
    """A thesis Fig 3.11-style figure: the collapsed ratios Yc/Yb, Yt/Yb vs nu_b and
    UCS/Cb, UTS/Cb vs tanAngle of the fitted relations, with the fitted and the reference
    curves. Writes <name>.png, <name>_points.csv and <name>_curves.csv into out_dir and
    returns their paths."""
    import pandas as pd

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SilcsimError("plot: needs matplotlib (pip install 'silcsim[report]')") \
            from None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pts = calibration_points(df, pairs=pairs)
    rels = [r for r in cal.relations if r in set(pts["relation"])] if len(pts) else []
    if not rels:
        raise SilcsimError("plot: no fitted relation has data points to plot")
    pts = pts[pts["relation"].isin(rels)].copy()
    pts["fitted"] = [cal.predict(r, x, x2) for r, x, x2 in
                     zip(pts["relation"], pts["x"], pts["x2"])]
    pts["reference"] = [reference.predict(r, x, x2) if reference.has(r) else np.nan
                        for r, x, x2 in zip(pts["relation"], pts["x"], pts["x2"])]
    curves = []
    for r in rels:
        p = pts[pts["relation"] == r]
        lo = min(0.0, float(p["x2"].min()))
        hi = max(1.0 if r in ("Yc", "Yt") else 2.2, float(p["x2"].max()))
        g = np.linspace(lo, hi, 101)
        curves.append(pd.DataFrame({
            "relation": r, "x2": g, "fitted_ratio": cal.predict(r, 1.0, g),
            "reference_ratio": reference.predict(r, 1.0, g) if reference.has(r) else np.nan}))
    curves = pd.concat(curves, ignore_index=True)

    n = len(rels)
    ncol = 2 if n > 1 else 1
    nrow = (n + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.0 * nrow), squeeze=False)
    letters = "abcd"
    ref_label = "thesis (Table 3.3)" if reference is THESIS else "reference"
    for i, r in enumerate(rels):
        rel = RELATIONS[r]
        ax = axes[i // ncol][i % ncol]
        p = pts[pts["relation"] == r]
        c = curves[curves["relation"] == r]
        modulus = r in ("Yc", "Yt")
        sc = ax.scatter(p["x2"], p["ratio"], c=p["x"] / (1000.0 if modulus else 1.0),
                        cmap="viridis", s=28, edgecolors="k", linewidths=0.4, zorder=3,
                        label="virtual tests")
        cb = fig.colorbar(sc, ax=ax)
        cb.set_label(f"{rel.x_label} [{'GPa' if modulus else 'MPa'}]")
        ka, kb = rel.ks
        ax.plot(c["x2"], c["fitted_ratio"], "-", color="C3", lw=1.8,
                label=f"fit: {ka}={cal.K[ka]:.3g}, {kb}={cal.K[kb]:.3g}, "
                      f"R²={cal.R2[r]:.4f}" if cal.R2[r] is not None else "fit")
        if reference.has(r):
            ax.plot(c["x2"], c["reference_ratio"], "--", color="0.35", lw=1.4,
                    label=f"{ref_label}: {ka}={reference.K[ka]:.3g}, "
                          f"{kb}={reference.K[kb]:.3g}")
        ax.set_xlabel(rel.x2_label)
        ax.set_ylabel(f"{rel.y_label} / {rel.x_label}")
        ax.set_title(f"({letters[i]}) Eq. {rel.equation}: {rel.y_label} / {rel.x_label}",
                     fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for j in range(n, nrow * ncol):
        axes[j // ncol][j % ncol].set_visible(False)
    fig.tight_layout()
    png = out / f"{name}.png"
    fig.savefig(png, dpi=150)
    plt.close(fig)
    pcsv, ccsv = out / f"{name}_points.csv", out / f"{name}_curves.csv"
    pts.to_csv(pcsv, index=False)
    curves.to_csv(ccsv, index=False)
    return {"png": png, "points_csv": pcsv, "curves_csv": ccsv}


def representative_runs(results_dirs) -> dict:
    """{experiment: (summary row, stress_strain.parquet path)} for ucs and tension: the
    run at the Table 3.1 default parameters when a campaign has one, else the first."""
    import pandas as pd

    from ..campaign.expand import read_manifest
    from ..campaign.store import read_summaries

    best: dict = {}
    for d in results_dirs:
        df = read_summaries(d)
        if not len(df) or _EXPERIMENT not in df.columns:
            continue
        dirs = dict(zip(*read_manifest(d)[["job_id", "out_dir"]].to_numpy().T))
        for _, row in df.iterrows():
            kind = str(row[_EXPERIMENT])
            path = Path(dirs.get(row["job_id"], "")) / STRESS_STRAIN
            if kind not in ("ucs", "tension") or not path.is_file():
                continue
            vals = pd.to_numeric(row[list(_DEFAULTS_T31)], errors="coerce").to_numpy(float)
            dist = float(np.abs(vals / np.array(list(_DEFAULTS_T31.values())) - 1).sum())
            dist = dist if math.isfinite(dist) else math.inf
            if kind not in best or dist < best[kind][0]:
                best[kind] = (dist, row, path)
    return {k: (v[1], v[2]) for k, v in best.items()}


def plot_stress_strain(runs: dict, out_dir, *, name: str = "fig3_2") -> dict:
    """A thesis Fig 3.2-style figure per test in `runs` (see representative_runs): axial
    stress vs axial strain and vs diametral strain, with the fitted Young's modulus line,
    Poisson's ratio and the peak. Writes <name>.png and <name>.csv (the plotted series)."""
    import pandas as pd

    from ..analysis.stress_strain import fit_window
    from ..config import flat_list

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SilcsimError("plot: needs matplotlib (pip install 'silcsim[report]')") \
            from None
    kinds = [k for k in ("ucs", "tension") if k in runs]
    if not kinds:
        raise SilcsimError("plot: no UCS or tension run with a stress-strain series")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.6 * len(kinds), 4.2), squeeze=False)
    tables = []
    for ax, kind in zip(axes[0], kinds):
        row, path = runs[kind]
        ss = pd.read_parquet(path)
        ea = ss["axial_strain_loading"].to_numpy() * 100.0
        ed = ss["diametral_strain_loading"].to_numpy() * 100.0
        st = ss["stress_MPa"].to_numpy()            # already positive in its loading sense
        if not np.isfinite(st).any():
            ax.set_title(f"{kind}: no finite stress", fontsize=9)
            continue
        lo, hi = map(float, flat_list(row.get("config.analysis.stiffness_range"), [0.1, 0.5]))
        w = fit_window(st, lo, hi)
        ym, nu = float(row["youngs_modulus_MPa"]), float(row["poisson_ratio"])
        ax.plot(ea, st, "-", color="C0", lw=1.4, label="axial strain")
        ax.plot(ed, st, "-", color="C2", lw=1.4, label="diametral strain")
        if len(w) > 1:
            e_line = np.array([0.0, ea[w].max() * 1.3])
            s0 = float(np.mean(st[w]) - ym * np.mean(ea[w]) / 100.0)
            ax.plot(e_line, s0 + ym * e_line / 100.0, "--", color="k", lw=1.0,
                    label=f"Y = {ym / 1000:.3g} GPa, nu = {nu:.3f}")
        k = int(np.nanargmax(st))
        label = "UCS" if kind == "ucs" else "UTS"
        ax.plot([ea[k]], [st[k]], "o", color="C3",
                label=f"{label} = {st[k]:.4g} MPa" + ("" if row.get("peak_reached", True)
                                                     else " (not failed)"))
        ax.axvline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("strain [%] (in the loading sense; diametral < 0)")
        ax.set_ylabel("axial stress [MPa]")
        what = "uniaxial compression" if kind == "ucs" else "direct tension"
        ax.set_title(f"{what}: Yb {row['config.material.youngs_modulus'] / 1000:.3g} GPa, "
                     f"nu_b {row['config.material.poisson_ratio']:.3g}, "
                     f"Cb {row['config.material.cohesion']:.4g} MPa", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        tables.append(pd.DataFrame({"experiment": kind, "job_id": row["job_id"],
                                    "axial_strain_pct": ea, "diametral_strain_pct": ed,
                                    "stress_MPa": st}))
    fig.tight_layout()
    png, csv = out / f"{name}.png", out / f"{name}.csv"
    fig.savefig(png, dpi=150)
    plt.close(fig)
    (pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()).to_csv(csv, index=False)
    return {"stress_strain_png": png, "stress_strain_csv": csv}
