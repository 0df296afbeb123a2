"""Shared pieces of the report's figures: labels and values of swept keys, the experiments
CSV, which studies a campaign supports, time-series readers, the generic plots, the
figure writer."""
from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ...layout import SIEVE, TIMESERIES
from ..aggregate import ENERGY_MEASURE, Study, not_fractured

DEFAULT_EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"   # package data

RESOLUTION_KEYS = ("specimen.resolution", "specimen.r_max")
SIZE_KEYS = ("specimen.diameter", "specimen.length", "specimen.size")   # first swept one is x
STRENGTH_KEYS = ("material.macro.ucs", "material.cohesion")
MODULUS_KEYS = ("material.macro.youngs_modulus", "material.youngs_modulus")
CRACK_KEYS = ("specimen.cracks.count",)
GRADE_KEYS = ("specimen.phases.grade",)

FORCE = "fracture_force_N"
STIFF = "stiffness_N_per_mm"

#: measure -> (axis label, factor from the stored unit)
MEASURES = {
    FORCE: ("Fracture force (kN)", 1e-3),
    STIFF: ("Elastic stiffness (kN/mm)", 1e-3),
    ENERGY_MEASURE: ("Specific fracture energy (J/kg)", 1.0),
    "fracture_energy_mJ": ("Fracture energy (mJ)", 1.0),
    "nfsa_mm2": ("New fracture surface area, NFSA (mm²)", 1.0),
    "fsa_mm2": ("Fracture surface area, FSA (mm²)", 1.0),
    "damage_pct": ("Pre-damage $D_a$ (%)", 1.0),
    "broken_bonds_end_pct": ("Broken bonds at the end (%)", 1.0),
}

#: swept key -> (axis label, factor from the internal unit, short name for legends/files)
KEYS = {
    "specimen.resolution": ("Model resolution $R_{max}/L$ (-)", 1.0, "Rmax/L"),
    "specimen.r_max": ("Model resolution $R_{max}/L$ (-)", 1.0, "Rmax/L"),
    "specimen.length": ("Specimen length (mm)", 1.0, "L"),
    "specimen.diameter": ("Specimen diameter (mm)", 1.0, "D"),
    "specimen.size": ("Specimen size (mm)", 1.0, "size"),
    "material.cohesion": ("Beam cohesive strength $C_b$ (MPa)", 1.0, "Cb"),
    "material.youngs_modulus": ("Beam elastic modulus $Y_b$ (GPa)", 1e-3, "Yb"),
    "material.macro.ucs": ("UCS (MPa)", 1.0, "UCS"),
    "material.macro.youngs_modulus": ("Young's modulus $Y$ (GPa)", 1e-3, "Y"),
    "material.poisson_ratio": ("Beam Poisson's ratio $\\nu_b$ (-)", 1.0, "nu_b"),
    "material.tan_angle": ("Beam friction, tan $\\theta$ (-)", 1.0, "tan"),
    "material.friction": ("Friction coefficient (-)", 1.0, "mu"),
    "material.density": ("Density (kg/m³)", 1e6, "rho"),
    "ball.drop_height": ("Drop height (mm)", 1.0, "h"),
    "ball.radius": ("Ball radius (mm)", 1.0, "Rs"),
    "ball.speed": ("Impact speed (m/s)", 1.0, "v0"),
    "ball.mass": ("Ball mass (g)", 1.0, "m_s"),
    "specimen.cracks.count": ("Number of pre-existing cracks", 1.0, "cracks"),
    "specimen.cracks.side_max": ("Largest crack side (mm)", 1.0, "Lmax"),
    "specimen.phases.grade": ("Mineral grade (%)", 100.0, "grade"),
    "specimen.phases.weak_factor": ("Weak-phase property ratio (-)", 1.0, "weak"),
    "analysis.filter_cutoff": ("Filter cut-off (kHz)", 1.0, "fc"),
}
#: units of legend entries (after the factor)
KEY_UNITS = {"material.cohesion": "MPa", "material.youngs_modulus": "GPa",
             "material.macro.ucs": "MPa", "material.macro.youngs_modulus": "GPa",
             "ball.drop_height": "mm", "specimen.length": "mm", "specimen.diameter": "mm",
             "specimen.size": "mm", "specimen.phases.grade": "%", "ball.radius": "mm",
             "ball.speed": "m/s", "ball.mass": "g", "material.density": "kg/m³",
             "specimen.cracks.side_max": "mm"}

FIGSIZE = (6.4, 4.4)
DPI = 150


@dataclass
class FigureInfo:
    """One written figure."""

    name: str                    # file stem, e.g. fig5.2_fracture_force_vs_resolution
    thesis: str                  # its thesis counterpart, e.g. "Fig. 5.2" ("" if none)
    title: str
    caption: str
    path: Path | None = None     # the figure file
    csv: Path | None = None      # the numbers it plots
    png: bytes = b""             # a PNG rendering (embedded in report.html)
    data: pd.DataFrame | None = field(default=None, repr=False)


# ------------------------------------------------------------------ matplotlib

def _mpl():
    try:
        import matplotlib
    except ImportError as e:  # pragma: no cover - depends on the environment
        from ...errors import SilcsimError
        raise SilcsimError("figures need matplotlib: pip install 'silcsim[report]'") from e
    matplotlib.use("Agg", force=False)
    return matplotlib


def _figure(nrows=1, ncols=1, figsize=FIGSIZE, **kw):
    _mpl()
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    for ax in axes.flat:
        _style(ax)
    return fig, axes


def _style(ax):
    ax.grid(True, alpha=0.3, linewidth=0.6)
    ax.tick_params(labelsize=9)
    for s in ("top", "right"):
        ax.spines[s].set_visible(False)


def _colors(n, ordered=True):
    _mpl()
    from matplotlib import colormaps

    if n <= 0:
        return []
    if n <= 3:
        return ["#1f4e9c", "#c0392b", "#2e8b57"][:n]
    if ordered:
        cmap = colormaps["viridis"]
        return [cmap(0.78 * i / (n - 1)) for i in range(n)]
    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


MARKERS = "osD^vP*Xh<>"


def _legend(ax, n_entries=None, title=None, outside=None, loc="best"):
    """A legend inside the axes when it is short, to the right of them when it is long
    (many entries or long labels), so it never hides the data."""
    handles, labels = ax.get_legend_handles_labels()
    if not labels or n_entries == 0:
        return
    if outside is None:
        longest = max(len(lab) for lab in labels)
        outside = len(labels) > 6 or (len(labels) > 3 and longest > 28)
    kw = dict(fontsize=7.5, title=title, title_fontsize=8, frameon=False)
    if outside:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), **kw)
    else:
        ax.legend(loc=loc, **kw)


def _log_ticks(ax, axis="x"):
    """Plain-number labels on a log axis (100, 200, 500 rather than 10^2 only)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    a = ax.xaxis if axis == "x" else ax.yaxis
    lo, hi = sorted(ax.get_xlim() if axis == "x" else ax.get_ylim())
    subs = (1.0, 2.0, 5.0)
    if lo > 0 and hi / lo < 4:       # a narrow range: more labelled ticks
        subs = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    elif lo > 0 and hi / lo < 15:
        subs = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0)
    a.set_major_locator(LogLocator(base=10, subs=subs))
    a.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.set_minor_formatter(NullFormatter())


# ------------------------------------------------------------------ values and labels

def _num(v):
    """A swept value as a number: lists (a box's size) give their largest entry."""
    if v is None:
        return np.nan
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
        return float(v)
    if isinstance(v, str):
        try:
            v = json.loads(v)
        except ValueError:
            try:
                return float(v)
            except ValueError:
                return np.nan
    if isinstance(v, (list, tuple)) and v:
        try:
            return float(max(v))
        except (TypeError, ValueError):
            return np.nan
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    return np.nan


def key_label(key: str) -> str:
    if key in KEYS:
        return KEYS[key][0]
    from ...config import FIELDS

    f = FIELDS.get(key)
    doc = f.doc.split(";")[0] if f is not None and f.doc else key
    return doc[:1].upper() + doc[1:]


def key_factor(key: str) -> float:
    return KEYS.get(key, (None, 1.0))[1]


def key_short(key: str) -> str:
    return KEYS[key][2] if key in KEYS else key.split(".")[-1]


def _fmt(v: float) -> str:
    if v is None or not np.isfinite(v):
        return "n/a"
    if v == int(v) and abs(v) < 1e6:
        return f"{int(v)}"
    return f"{v:.4g}"


def value_label(key: str, v: float) -> str:
    unit = KEY_UNITS.get(key, "")
    short = key_short(key)
    if key == "specimen.cracks.count":
        return f"{_fmt(v)} cracks"
    return f"{short} = {_fmt(v)}{(' ' + unit) if unit else ''}"


def _largest_dimension(row) -> float:
    shape = row.get("config.specimen.shape")
    if shape == "box":
        return _num(row.get("config.specimen.size"))
    if shape == "sphere":
        return _num(row.get("config.specimen.diameter"))
    vals = [_num(row.get("config.specimen.diameter")), _num(row.get("config.specimen.length"))]
    vals = [v for v in vals if np.isfinite(v)]
    return max(vals) if vals else np.nan


def key_values(study: Study, key: str, frame: pd.DataFrame) -> pd.Series:
    """Display values of a swept key for the rows of `frame` (results or stats)."""
    col = study.swept.get(key)
    if key == "specimen.r_max" and "config.specimen.shape" in frame:
        L = frame.apply(_largest_dimension, axis=1)
        return frame[col].map(_num) / L
    if col is None or col not in frame:
        return pd.Series(np.nan, index=frame.index)
    return frame[col].map(_num) * key_factor(key)


def _determines(frame: pd.DataFrame, a: str, b: str) -> bool:
    """Does column a determine column b (one b value per a value)?"""
    g = frame[[a, b]].astype(str).drop_duplicates()
    return not g[a].duplicated().any()


def series_keys(study: Study, x_key: str) -> list:
    """The other swept keys that vary at a fixed value of x_key (zipped keys do not)."""
    xc = study.swept[x_key]
    out = []
    res = study.results
    for k, c in study.swept.items():
        if k == x_key or c not in study.group_columns or c not in res:
            continue
        if not _determines(res, xc, c):
            out.append(k)
    return out


def display_labels(study: Study, key: str, frame: pd.DataFrame) -> pd.Series:
    """'Cb = 37.2 MPa'-style labels of a swept key for the rows of `frame`; text values
    (e.g. a swept shape) are shown as they are."""
    vals = key_values(study, key, frame)
    col = study.swept.get(key)
    raw = frame[col] if col in frame else pd.Series("", index=frame.index)
    return pd.Series([value_label(key, v) if np.isfinite(v) else f"{key_short(key)} = {r}"
                      for v, r in zip(vals, raw)], index=frame.index)


def _series(study: Study, frame: pd.DataFrame, keys: list) -> pd.Series:
    """A label per row naming its values of `keys` (one series per combination)."""
    if not keys:
        return pd.Series("all", index=frame.index)
    parts = [display_labels(study, k, frame) for k in keys]
    lab = parts[0]
    for p in parts[1:]:
        lab = lab + ", " + p
    return lab


def _series_order(study: Study, frame: pd.DataFrame, keys: list, labels: pd.Series):
    """Series labels sorted by their numeric values."""
    if not keys:
        return list(dict.fromkeys(labels))
    vals = pd.DataFrame({k: key_values(study, k, frame) for k in keys})
    vals["__lab"] = labels
    vals = vals.sort_values(keys)
    return list(dict.fromkeys(vals["__lab"]))


# ------------------------------------------------------------------ experiments CSV

def read_experiments(path=None) -> pd.DataFrame:
    """Measured fracture forces: a CSV file, a folder of them, or None for the shipped
    silcsim/report/experiments/ (numbers the thesis states). Columns: series, shape, diameter_mm,
    fracture_force_kN (or fracture_force_N), optional sd_kN, n_tests, drop_height_mm,
    source."""
    from ...errors import SilcsimError

    if path is None:
        path = DEFAULT_EXPERIMENTS
        if not path.is_dir():
            return pd.DataFrame()
    p = Path(path).expanduser()
    files = sorted(p.glob("*.csv")) if p.is_dir() else [p]
    parts = []
    for f in files:
        if not f.is_file():
            raise SilcsimError(f"experiments file not found: {f}")
        try:
            df = pd.read_csv(f, comment="#")
        except Exception as e:  # noqa: BLE001
            raise SilcsimError(f"{f}: cannot read the CSV ({e})") from None
        cols = set(df.columns)
        if not {"diameter_mm"} <= cols or not ({"fracture_force_kN", "fracture_force_N"} & cols):
            if p.is_dir():
                continue   # another kind of table in the folder (e.g. UCS by size)
            raise SilcsimError(f"{f}: needs the columns diameter_mm and fracture_force_kN "
                               f"(or fracture_force_N); has {', '.join(df.columns)}")
        if "fracture_force_kN" not in cols:
            df["fracture_force_kN"] = df["fracture_force_N"] / 1000.0
        if "sd_kN" not in df:
            df["sd_kN"] = df["sd_N"] / 1000.0 if "sd_N" in df else np.nan
        for c, d in (("series", f.stem), ("shape", "cylinder"), ("source", f.name)):
            if c not in df:
                df[c] = d
        df["series"] = df["series"].fillna(f.stem).astype(str)
        df["shape"] = df["shape"].fillna("cylinder").astype(str).str.strip().str.lower()
        parts.append(df)
    if not parts:
        return pd.DataFrame()
    return pd.concat(parts, ignore_index=True)


def match_experiments(study: Study, exp: pd.DataFrame, tol: float = 0.05) -> pd.DataFrame:
    """Pairs (measured row, DEM group): same shape, diameters within `tol` (relative)."""
    done = study.done
    if exp is None or exp.empty or done.empty or "config.specimen.diameter" not in done \
            or FORCE not in done:
        return pd.DataFrame()
    d = done.copy()
    d["__diam"] = d["config.specimen.diameter"].map(_num)
    d["__shape"] = d.get("config.specimen.shape", pd.Series("cylinder", index=d.index))
    rows = []
    for (shape, diam), grp in d.groupby(["__shape", "__diam"]):
        f = grp[FORCE].astype(float) / 1000.0
        f = f[np.isfinite(f)]
        if f.empty:
            continue
        cand = exp[(exp["shape"] == shape)]
        if cand.empty:
            continue
        rel = (cand["diameter_mm"] - diam).abs() / diam
        for i in cand.index[rel <= tol]:
            m = cand.loc[i]
            rows.append({"series": m["series"], "shape": shape, "dem_diameter_mm": diam,
                         "measured_diameter_mm": float(m["diameter_mm"]),
                         "dem_force_kN": float(f.mean()),
                         "dem_sd_kN": float(f.std(ddof=1)) if len(f) > 1 else np.nan,
                         "dem_n": int(len(f)),
                         "measured_force_kN": float(m["fracture_force_kN"]),
                         "measured_sd_kN": float(m.get("sd_kN", np.nan)),
                         "source": m.get("source", "")})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ study selection

def _experiment(study: Study) -> str:
    """silc, ucs or tension: what the finished runs are (a calibration folder mixing ucs
    and tension runs is "ucs")."""
    res = study.done
    for c in ("config.experiment", "experiment"):
        if c in res and len(res[c].dropna()):
            kinds = set(res[c].dropna().astype(str))
            if kinds <= {"ucs", "tension"}:
                return "ucs" if "ucs" in kinds else "tension"
            return "silc" if "silc" in kinds else sorted(kinds)[0]
    return "silc"


def _first(study: Study, keys) -> str | None:
    return next((k for k in keys if k in study.swept and study.swept[k] in study.group_columns),
                None)


def _uncovered_keys(study: Study) -> list:
    """Swept keys no thesis figure covers and that are not merely zipped in step with a
    covered key (the Barbosa campaigns zip the drop height with the diameter)."""
    covered = set(RESOLUTION_KEYS + SIZE_KEYS + CRACK_KEYS + GRADE_KEYS)
    if _first(study, STRENGTH_KEYS) and _first(study, MODULUS_KEYS):
        covered |= set(STRENGTH_KEYS + MODULUS_KEYS)
    res = study.results
    cov_cols = [c for k, c in study.swept.items() if k in covered and c in res]
    out = []
    for k, c in study.swept.items():
        if k in covered or c not in study.group_columns:
            continue
        if any(_determines(res, cc, c) and _determines(res, c, cc) for cc in cov_cols):
            continue
        out.append(k)
    return out


def select_studies(study: Study, experiments: pd.DataFrame | None = None) -> list:
    """Names of the studies the campaign supports, in report order."""
    if study.is_empty:
        return []
    exp = _experiment(study)
    out = []
    if exp in ("ucs", "tension"):
        out.append("calibration")
        return out
    out.append("single")
    if _first(study, RESOLUTION_KEYS):
        out.append("resolution")
    if _first(study, SIZE_KEYS):
        out.append("size")
    if _first(study, STRENGTH_KEYS) and _first(study, MODULUS_KEYS):
        out.append("ucs_y")
    if _first(study, CRACK_KEYS):
        out.append("cracks")
    if _first(study, GRADE_KEYS):
        out.append("grade")
    # the shipped measurements are SILC tests: no comparison for the other testers
    if exp == "silc" and experiments is not None and \
            not match_experiments(study, experiments).empty:
        # a cohesion sweep of one specimen beside its measured force is the force
        # calibration (Fig 8.1); averaging its cohesions by size would mix them
        if _first(study, ["material.cohesion"]) and not _first(study, MODULUS_KEYS):
            out.append("force_calibration")
        else:
            out.append("experiments")
    if _uncovered_keys(study):
        out.append("sweep")
    if not {"resolution", "size", "ucs_y"} & set(out):
        out.append("energy")
    from .breakage import (
        has_impacts,
        has_jk,
        has_liberation,
        has_sieve,
        has_tavares,
        has_vogel_peukert,
    )

    for name, has in (("sieve", has_sieve), ("jk", has_jk), ("tavares", has_tavares),
                      ("vogel_peukert", has_vogel_peukert),
                      ("liberation", has_liberation), ("impacts", has_impacts)):
        if has(study):
            out.append(name)
    if _has_pictures(study):
        out.append("pictures")
    return out


def _has_pictures(study: Study) -> bool:
    from ..pictures import has_final_state

    row = _representative(study.done)
    return row is not None and "out_dir" in row and has_final_state(row["out_dir"])


# ------------------------------------------------------------------ data helpers

def _done_with(study: Study, *cols) -> pd.DataFrame:
    d = study.done
    for c in cols:
        if c not in d:
            return d.iloc[0:0]
    return d


def _group_stats(study: Study, measure: str) -> pd.DataFrame:
    st = study.stats
    if f"{measure}_mean" not in st:
        return st.iloc[0:0]
    return st[st[f"{measure}_n"] > 0]


def _representative(frame: pd.DataFrame, measure: str = FORCE):
    """The row whose measure is closest to the median of the frame (None if empty)."""
    if frame.empty or measure not in frame:
        return None
    v = pd.to_numeric(frame[measure], errors="coerce")
    ok = v[np.isfinite(v)]
    if ok.empty:
        return frame.iloc[0]
    med = float(np.median(ok))
    return frame.loc[(ok - med).abs().idxmin()]


TS_COLS = ("time_ms", "rod_force_N", "rod_force_filtered_N", "ball_force_N", "ball_y_mm",
           "broken_bonds_pct", "intact_bonds", "kinetic_energy_mJ", "rotational_energy_mJ",
           "bond_energy_mJ", "ball_work_mJ")


def read_timeseries(out_dir) -> pd.DataFrame | None:
    p = Path(out_dir) / TIMESERIES
    if not p.is_file():
        return None
    try:
        import pyarrow.parquet as pq

        names = pq.read_schema(p).names
        return pd.read_parquet(p, columns=[c for c in TS_COLS if c in names])
    except Exception:  # noqa: BLE001 - an unreadable series is skipped
        return None


def read_sieve(out_dir) -> pd.DataFrame | None:
    p = Path(out_dir) / SIEVE
    if not p.is_file():
        return None
    try:
        return pd.read_parquet(p)
    except Exception:  # noqa: BLE001
        return None


def _filtered(ts: pd.DataFrame, row=None) -> np.ndarray:
    if "rod_force_filtered_N" in ts:
        return ts["rod_force_filtered_N"].to_numpy(float)
    from ...analysis import lowpass, sample_interval

    cutoff = float((row or {}).get("config.analysis.filter_cutoff", 100.0) or 100.0)
    t = ts["time_ms"].to_numpy(float)
    return lowpass(ts["rod_force_N"].to_numpy(float), sample_interval(t), cutoff, 4)


def _contact_time(ts: pd.DataFrame, row) -> float:
    t = row.get("time_of_first_contact_ms", np.nan) if row is not None else np.nan
    if t is not None and np.isfinite(t):
        return float(t)
    if "ball_force_N" in ts:
        hit = np.flatnonzero(ts["ball_force_N"].to_numpy(float) > 0)
        if hit.size:
            return float(ts["time_ms"].iloc[hit[0]])
    return float(ts["time_ms"].iloc[0])


def _thin(n: int, keep=(), most: int = 3000) -> np.ndarray:
    """Indices of at most ~`most` evenly spaced samples of n, plus the `keep` ones (peaks):
    finer than any figure shows, and the CSV stays small."""
    if n <= most:
        return np.arange(n)
    extra = np.asarray([k for k in keep if 0 <= k < n], dtype=np.int64)
    idx = np.unique(np.r_[np.linspace(0, n - 1, most).round().astype(np.int64), extra])
    return idx


def _data_ticks(ax, ux):
    """Ticks at the swept values when there are few of them and they do not crowd."""
    ux = np.asarray(ux, float)
    ux = ux[np.isfinite(ux)]
    if 2 <= ux.size <= 8 and np.min(np.diff(ux)) > 0.06 * np.ptp(ux):
        ax.set_xticks(ux)
        ax.set_xticklabels([_fmt(v) for v in ux])


def _zero_left(ax, data: pd.DataFrame, col: str = "x"):
    """Start the x axis at 0 when the data reach near it (a ladder of resolutions or
    sizes), not when they sit in a narrow band far from it."""
    if data is None or data.empty or col not in data:
        return
    x = pd.to_numeric(data[col], errors="coerce").dropna()
    if len(x) and x.min() >= 0 and x.min() <= 0.4 * x.max():
        ax.set_xlim(left=0)


def _yerr(sd):
    sd = np.asarray(sd, float)
    return np.where(np.isfinite(sd), sd, 0.0)


def _linfit(x, y):
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3 or np.ptp(x) == 0:
        return None
    k, b = np.polyfit(x, y, 1)
    ss = np.sum((y - (k * x + b)) ** 2)
    st = np.sum((y - y.mean()) ** 2)
    return k, b, (1 - ss / st) if st > 0 else np.nan


# ------------------------------------------------------------------ generic plots

def _vs_key(study: Study, x_key: str, measure: str, ax, per_specimen=True,
            series_by=None):
    """Mean ± SD of a measure against a swept key, one line per other-key combination,
    the individual specimens as faint dots. Returns the plotted numbers."""
    lab, fac = MEASURES.get(measure, (measure, 1.0))
    keys = series_keys(study, x_key) if series_by is None else series_by
    st = _group_stats(study, measure).copy()
    if st.empty:
        return pd.DataFrame()
    st["__x"] = key_values(study, x_key, st).to_numpy()
    st["__s"] = _series(study, st, keys).to_numpy()
    order = _series_order(study, st, keys, st["__s"])
    colors = _colors(len(order), ordered=True) if len(order) > 1 else ["#1f4e9c"]
    ux = np.unique(st["__x"].dropna())
    step = np.min(np.diff(ux)) if ux.size > 1 else 1.0
    dodge = 0.03 * step if len(order) > 1 else 0.0
    done = _done_with(study, measure).copy()
    if len(done):
        done["__x"] = key_values(study, x_key, done).to_numpy()
        done["__s"] = _series(study, done, keys).to_numpy()
    rows = []
    for i, s in enumerate(order):
        g = st[st["__s"] == s].sort_values("__x")
        c = colors[i % len(colors)]
        mean = g[f"{measure}_mean"].to_numpy(float) * fac
        sd = g[f"{measure}_sd"].to_numpy(float) * fac
        label = None if s == "all" else s
        off = (i - (len(order) - 1) / 2) * dodge
        if per_specimen and len(done):
            d = done[done["__s"] == s]
            ax.plot(d["__x"] + off, d[measure].astype(float) * fac, ls="none",
                    marker=MARKERS[i % len(MARKERS)], ms=3.5, alpha=0.35, color=c, mec="none")
            jids = d["job_id"] if "job_id" in d else [None] * len(d)
            for x, y, j in zip(d["__x"], d[measure].astype(float) * fac, jids):
                rows.append({"series": s, "x": x, "kind": "specimen", "y": y, "sd": np.nan,
                             "n": 1, "job_id": j})
        if per_specimen and measure == FORCE:
            _not_fractured_points(study, x_key, keys, s, off, c, fac, ax, rows)
        ax.errorbar(g["__x"] + off, mean, yerr=_yerr(sd), marker=MARKERS[i % len(MARKERS)], ms=5,
                    capsize=3, lw=1.4, color=c, label=label)
        for x, m, e, n in zip(g["__x"], mean, sd, g[f"{measure}_n"]):
            rows.append({"series": s, "x": x, "kind": "mean", "y": m, "sd": e, "n": int(n),
                         "job_id": None})
    ax.set_xlabel(key_label(x_key))
    ax.set_ylabel(lab)
    _data_ticks(ax, ux)
    _legend(ax, 0 if order == ["all"] else len(order))
    df = pd.DataFrame(rows)
    df.insert(0, "x_key", x_key)
    df.insert(1, "x_label", key_label(x_key))
    df.insert(2, "measure", measure)
    df.insert(3, "y_label", lab)
    return df


def _not_fractured_points(study, x_key, keys, s, off, color, fac, ax, rows):
    """Runs that ended before fracture: hollow markers at the largest force they reached,
    outside every mean (their fracture force is NaN)."""
    d = study.done
    if "max_rod_force_N" not in d:
        return
    d = d[not_fractured(d)]
    if d.empty:
        return
    d = d[_series(study, d, keys).to_numpy() == s]
    if d.empty:
        return
    x = key_values(study, x_key, d).to_numpy()
    y = d["max_rod_force_N"].astype(float).to_numpy() * fac
    ax.plot(x + off, y, ls="none", marker="o", ms=6, mfc="none", mec=color, mew=1.2,
            label=f"not fractured ({len(d)}): largest force")
    jids = d["job_id"] if "job_id" in d else [None] * len(d)
    for xv, yv, j in zip(x, y, jids):
        rows.append({"series": s, "x": xv, "kind": "not_fractured", "y": yv, "sd": np.nan,
                     "n": 1, "job_id": j})


def _cdf(study: Study, groups: pd.DataFrame, label_fn, ax, colors=None):
    """Cumulative distribution of the specific fracture energy per group with its
    log-normal fit (Eq. 4.5). `groups`: stats rows. Returns the plotted numbers."""
    from ...analysis import lognormal_cdf

    done = study.done
    gcols = study.group_columns
    colors = colors or _colors(len(groups), ordered=len(gcols) <= 1)
    rows = []
    xmin, xmax = np.inf, 0.0
    n_lines = 0
    for i, (_, g) in enumerate(groups.iterrows()):
        sel = np.ones(len(done), dtype=bool)
        for c in gcols:
            v = g[c]
            col = done[c]
            sel &= (col.isna().to_numpy() if pd.isna(v) else (col == v).to_numpy())
        e = pd.to_numeric(done.loc[sel, ENERGY_MEASURE], errors="coerce").to_numpy(float)
        e = np.sort(e[np.isfinite(e) & (e > 0)])
        if e.size == 0:
            continue
        p = (np.arange(1, e.size + 1) - 0.5) / e.size
        c = colors[i % len(colors)]
        E50, sig, r2 = g.get("E50_J_per_kg"), g.get("lognormal_sigma"), g.get("lognormal_r2")
        lab = label_fn(g)
        if np.isfinite(E50) and np.isfinite(sig) and sig > 0 and e.size >= 3:
            lab += f"\n   $E_{{50}}$ = {E50:.3g} J/kg, σ = {sig:.2f}"
            if np.isfinite(r2):
                lab += f", R² = {r2:.2f}"
        elif e.size < 3:
            lab += f" ({e.size} specimen{'s' if e.size != 1 else ''}: no fit)"
        ax.plot(e, p, ls="none", marker=MARKERS[i % len(MARKERS)], ms=4, color=c, label=lab)
        n_lines += 1
        for x, y in zip(e, p):
            rows.append({"group": label_fn(g), "kind": "data", "E_J_per_kg": x, "P": y})
        xmin, xmax = min(xmin, e.min()), max(xmax, e.max())
        if np.isfinite(E50) and np.isfinite(sig) and sig > 0 and e.size >= 3:
            xs = np.geomspace(E50 * math.exp(-3.2 * sig), E50 * math.exp(3.2 * sig), 120)
            ys = lognormal_cdf(xs, E50, sig)
            ax.plot(xs, ys, color=c, lw=1.2)
            xmin, xmax = min(xmin, xs[0]), max(xmax, xs[-1])
            for x, y in zip(xs[::6], ys[::6]):
                rows.append({"group": label_fn(g), "kind": "lognormal fit", "E_J_per_kg": x,
                             "P": y})
    if n_lines == 0:
        return pd.DataFrame()
    ax.set_xscale("log")
    if np.isfinite(xmin) and xmax > 0:
        ax.set_xlim(xmin / 1.08, xmax * 1.08)
    ax.set_ylim(-0.02, 1.02)
    _log_ticks(ax)
    ax.set_xlabel("Specific fracture energy, E (J/kg)")
    ax.set_ylabel("Cumulative probability P(E)")
    _legend(ax, outside=n_lines > 2)
    return pd.DataFrame(rows)


def _group_label(study: Study, keys=None):
    keys = [k for k, c in study.swept.items() if c in study.group_columns] if keys is None \
        else keys

    def f(g):
        if not keys:
            return "all specimens"
        row = g.to_frame().T
        return ", ".join(display_labels(study, k, row).iloc[0] for k in keys)
    return f


# ------------------------------------------------------------------ the report's figures

class _Writer:
    def __init__(self, out_dir: Path, fmt: str, calibration=None):
        from ...relations import THESIS

        self.out_dir = Path(out_dir)
        self.fmt = fmt
        self.calibration = THESIS if calibration is None else calibration
        self.calibration_name = ("the thesis's calibration (Table 3.3)" if calibration is None
                                 else f"the calibration {calibration.source or '(given)'}")
        self.figures: list[FigureInfo] = []
        self.skipped: list[str] = []

    def add(self, fig, data: pd.DataFrame | None, name: str, thesis: str, title: str,
            caption: str):
        from ...campaign.store import atomic_write_bytes, atomic_write_text

        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / f"{name}.{self.fmt}"
        buf = io.BytesIO()
        fig.savefig(buf, format=self.fmt)
        atomic_write_bytes(path, buf.getvalue())
        if self.fmt == "png":
            png = buf.getvalue()
        else:
            b2 = io.BytesIO()
            fig.savefig(b2, format="png", dpi=110)
            png = b2.getvalue()
        csv = self.out_dir / f"{name}.csv"
        data = data if data is not None else pd.DataFrame()
        atomic_write_text(csv, data.to_csv(index=False, float_format="%.6g"))
        self.figures.append(FigureInfo(name=name, thesis=thesis, title=title, caption=caption,
                                       path=path, csv=csv, png=png, data=data))


def _title(fig, text, sub=None):
    """Figure title (wrapped to the figure's width), and an optional smaller line above
    the first panel (which job)."""
    import textwrap

    fig.suptitle(textwrap.fill(text, width=int(fig.get_figwidth() * 11.5)), fontsize=10.5)
    if sub:
        width = max(60, int(fig.axes[0].get_position().width * fig.get_figwidth() * 15))
        fig.axes[0].set_title(textwrap.fill(sub, width=width), fontsize=7.5, color="0.35")


def _who(row) -> str:
    """Which job a figure shows: its swept values and seed (the manifest label)."""
    lab = row.get("label")
    if isinstance(lab, str) and lab:
        return f"job {row.get('job_id')}: {lab}"
    return f"job {row.get('job_id')}"


def _force_history(row, most: int = 1500):
    """(time since first contact, filtered rod force) of a run, thinned to `most` points
    (keeping the peak), from 5 us before contact; None without a time series."""
    ts = read_timeseries(row["out_dir"])
    if ts is None or "rod_force_N" not in ts:
        return None
    f = _filtered(ts, row.to_dict())
    tt = ts["time_ms"].to_numpy(float) - _contact_time(ts, row)
    sel = _thin(len(tt), keep=[int(np.nanargmax(f))], most=most)
    f, tt = f[sel], tt[sel]
    keep = tt >= -0.005
    return tt[keep], f[keep]


def _energy_cdf(study, w, num, name, title, keys=None, groups=None):
    st = study.stats if groups is None else groups
    st = st[st["lognormal_n"] > 0] if "lognormal_n" in st else st.iloc[0:0]
    if st.empty:
        w.skipped.append(f"{('Fig. ' + num) if num else name}: no positive specific fracture "
                         "energies")
        return
    if keys:
        vals = pd.DataFrame({k: key_values(study, k, st) for k in keys}, index=st.index)
        st = st.loc[vals.sort_values(keys).index]
    fig, ax = _figure(figsize=(8.2 if len(st) > 2 else 6.4, 4.6))
    data = _cdf(study, st, _group_label(study, keys), ax[0, 0])
    if data.empty:
        return
    _title(fig, title)
    w.add(fig, data, name, f"Fig. {num}" if num else "", title,
          "Empirical cumulative distribution of the specific fracture energy (points, "
          "plotting positions (i - 0.5)/n) and the fitted log-normal P(E) of Eq. 4.5 (lines; "
          "maximum likelihood, E50 the median, σ the SD of ln E; R² of the empirical against "
          "the fitted CDF), drawn where a group has 3 or more specimens.")


