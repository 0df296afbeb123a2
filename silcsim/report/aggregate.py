"""One tidy table per campaign, and its statistics.

    results, stats = aggregate("results/demo")     # also writes results.parquet, stats.parquet

``results`` has one row per job of the manifest (finished or not): ``job_id, index,
point, repeat, seed, label, experiment, status, error, log, attempts``, the swept
parameters (manifest column names, internal unit in the name, e.g.
``material.cohesion_MPa``), every measure of the job's summary row (``fracture_force_N``,
``stiffness_N_per_mm``, ...), the whole resolved configuration as ``config.<dotted key>``
columns, and ``out_dir``. ``status`` is done | failed | running | interrupted | pending
(silcsim.campaign.store.job_state); ``error`` is the one-line error of a failed job.

``stats`` has one row per sweep point (grouped by the swept parameters; specimen seeds
are repeats, never a group key): ``n_jobs`` (in the manifest), ``n`` (finished),
``n_failed``, ``n_pending`` (not finished and not failed), then for every numeric
measure ``<measure>_n`` (finite values), ``_mean``, ``_sd`` (sample standard deviation,
ddof = 1), ``_se`` (sd / sqrt(n)) and ``_median``; and the log-normal fit (Eq. 4.5) of
the specific fracture energy of the group: ``E50_J_per_kg``, ``lognormal_sigma``,
``lognormal_r2`` (empirical vs fitted CDF), ``lognormal_ks_statistic``,
``lognormal_ks_pvalue`` and ``lognormal_n`` (R^2 and KS need at least 3 energies). Points
with no finished job are listed with n = 0 and NaN statistics.

The summaries are read in one pass with a pyarrow dataset whose schema is unified over all
files (a column that is null in one job and numeric in another is promoted), so tens of
thousands of jobs aggregate in seconds; a partial campaign gives the finished jobs.
"""
from __future__ import annotations

import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import SilcsimError
from ..layout import SUMMARY, SUMMARY_JSON, TIMESERIES

__all__ = ["aggregate", "load_study", "load_studies", "pool_studies", "not_fractured",
           "compute_stats", "measure_columns", "Study",
           "RESULTS_NAME", "STATS_NAME", "STAT_SUFFIXES", "LOGNORMAL_COLUMNS",
           "ENERGY_MEASURE", "read_table", "write_table", "add_breakage_fits",
           "liberation_by_group", "tavares_sizes", "ENERGY_KEYS", "SIZE_KEYS"]

RESULTS_NAME = "results.parquet"
STATS_NAME = "stats.parquet"
ENERGY_MEASURE = "specific_fracture_energy_J_per_kg"
MIN_FIT_GOODNESS = 3     # fewer energies: E50 and sigma, but no R^2 / KS of the fit
STAT_SUFFIXES = ("n", "mean", "sd", "se", "median")
LOGNORMAL_COLUMNS = ("E50_J_per_kg", "lognormal_sigma", "lognormal_r2",
                     "lognormal_ks_statistic", "lognormal_ks_pvalue", "lognormal_n")

#: manifest / bookkeeping columns that come first in the results table
ID_COLUMNS = ("job_id", "index", "point", "repeat", "seed", "label", "experiment", "status",
              "error", "log", "attempts")
#: numeric columns that identify or configure a job rather than measure it
NOT_MEASURES = {"index", "point", "repeat", "seed", "mpi_ranks", "attempts", "job_index",
                "nominal_r_min_mm", "nominal_r_max_mm", "checkpoints_written",
                "checkpoint_seconds",
                "filter_order", "filter_cutoff_kHz", "first_step", "contact_step"}
#: state columns that job_states() gives and the manifest does not
_STATE_COLS = ("state", "error", "log", "attempts")


@dataclass
class Study:
    """A campaign's results in memory (what aggregate and report work from)."""

    results_dir: Path
    name: str
    description: str
    results: pd.DataFrame              # one row per job
    stats: pd.DataFrame                # one row per sweep point
    swept: dict                        # dotted config key -> results column
    group_columns: list                # the stats grouping (swept columns minus seeds)
    measures: list                     # numeric measure columns
    counts: dict = field(default_factory=dict)   # status -> number of jobs
    kind: str = "campaign"             # campaign | jobs | single | empty
    extra_jobs: list = field(default_factory=list)  # job folders the manifest lacks
    notes: list = field(default_factory=list)
    sources: list = field(default_factory=list)   # the folders pooled (pool_studies)
    parts: list = field(default_factory=list)     # their studies

    @property
    def n_jobs(self) -> int:
        return int(len(self.results))

    @property
    def n_done(self) -> int:
        return int(self.counts.get("done", 0))

    @property
    def done(self) -> pd.DataFrame:
        if "status" not in self.results:
            return self.results.iloc[0:0]
        return self.results[self.results["status"] == "done"]

    @property
    def is_empty(self) -> bool:
        return self.n_done == 0

    @property
    def is_partial(self) -> bool:
        return 0 < self.n_done < self.n_jobs

    def status_line(self) -> str:
        """One plain sentence: how much of the campaign is there."""
        if self.n_jobs == 0:
            return f"{self.name}: no jobs found in {self.results_dir}."
        order = ("done", "failed", "running", "interrupted", "pending")
        parts = [f"{self.counts[s]} {s}" for s in order if self.counts.get(s)]
        head = f"{self.name}: {self.n_done} of {self.n_jobs} jobs done ({', '.join(parts)})"
        if self.is_empty:
            return head + "; no finished job yet, so there are no statistics or figures."
        if self.is_partial:
            return head + "; partial campaign: statistics and figures use the finished jobs."
        return head + "."


# ------------------------------------------------------------------ reading

def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _read_table(paths):
    """A pyarrow Table of many one-row summary.parquet files plus a `__path` column (the
    job folder): one dataset over all files, its schema unified over every file
    (permissive: a column null in one job and numeric in another becomes numeric; a column
    only some jobs have is kept). Falls back to file-by-file reading if the schemas
    cannot be unified; unreadable files are left out."""
    import pyarrow as pa
    import pyarrow.dataset as ds
    import pyarrow.fs as pafs

    paths = [str(p) for p in paths]
    if not paths:
        return None
    try:
        factory = ds.FileSystemDatasetFactory(pafs.LocalFileSystem(), paths,
                                              ds.ParquetFileFormat())
        schema = factory.inspect(promote_options="permissive")
        table = factory.finish(schema).to_table(columns=list(schema.names) + ["__filename"])
        folders = pa.array([str(Path(p).parent) for p in table.column("__filename").to_pylist()])
        return table.drop_columns(["__filename"]).append_column("__path", folders)
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, OSError):
        import pyarrow.parquet as pq

        parts = []
        for p in paths:
            try:
                t = pq.read_table(p)
            except Exception:  # noqa: BLE001 - an unreadable summary is skipped, noted
                continue
            parts.append(t.append_column("__path", pa.array([str(Path(p).parent)])))
        return _concat(parts)


def _concat(tables):
    import pyarrow as pa

    tables = [t for t in tables if t is not None and t.num_rows]
    if not tables:
        return None
    try:
        return pa.concat_tables(tables, promote_options="permissive")
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        # incompatible types (text in one job, numbers in another): go through pandas
        df = pd.concat([t.to_pandas() for t in tables], ignore_index=True)
        return pa.Table.from_pandas(_parquet_safe(df), preserve_index=False)


def read_summary_files(paths) -> pd.DataFrame:
    """The rows of many one-row summary.parquet files (a `__path` column names the job
    folder); see _read_table."""
    t = _read_table(paths)
    return pd.DataFrame() if t is None else t.to_pandas()


CACHE_NAME = ".silcsim-aggregate-cache.parquet"




def _read_parallel(paths):
    """_read_table over chunks of the files in a few threads (Arrow decodes without the
    GIL, so the cores share the work of many small files)."""
    paths = list(paths)
    cores = os.cpu_count() or 1
    n = min(cores, 8, max(1, len(paths) // 250)) if cores >= 4 else 1
    if n <= 1:
        return _read_table(paths)
    from concurrent.futures import ThreadPoolExecutor

    chunks = [paths[i::n] for i in range(n)]
    with ThreadPoolExecutor(n) as ex:
        return _concat(list(ex.map(_read_table, chunks)))


def _read_json_rows(folders, configs: dict):
    """Summary rows of SILC jobs from their summary.json (the same measures as
    summary.parquet, written just after it) and the configuration the manifest gave the
    job: a hundred times faster than opening ten thousand one-row Parquet files."""
    import pyarrow as pa

    rows = []
    for f in folders:
        try:
            with open(Path(f) / SUMMARY_JSON, encoding="utf-8") as fh:
                row = json.load(fh)
        except (OSError, ValueError):
            return None, folders          # fall back to the Parquet files for all
        row.update(_flat_config(configs[f]))
        row["__path"] = str(f)
        rows.append(row)
    if not rows:
        return None, []
    df = _parquet_safe(pd.DataFrame.from_records(rows))
    try:
        return pa.Table.from_pandas(df, preserve_index=False), []
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None, folders


def read_summaries_cached(folders, cache_path: Path | None, configs: dict | None = None
                          ) -> pd.DataFrame:
    """The summary rows of the job folders, reusing the rows an earlier aggregate of the
    same results folder read (the cache holds each summary.parquet's size and mtime), so a
    growing campaign is re-aggregated by reading only its new summaries. New summaries
    are read from summary.parquet with a pyarrow dataset; when `configs` (job folder ->
    the manifest's config_json) is given, a job whose summary.json is at least as new as
    its summary.parquet is read from the JSON, its config.* columns from the manifest."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    stamps = {}
    for f in folders:
        try:
            st = os.stat(Path(f) / SUMMARY)
        except OSError:
            continue
        stamps[str(f)] = (st.st_mtime_ns, st.st_size)
    cached = None
    if cache_path is not None and cache_path.is_file():
        try:
            cached = pq.read_table(cache_path)
            keys = zip(cached.column("__path").to_pylist(),
                       cached.column("__mtime_ns").to_pylist(),
                       cached.column("__size").to_pylist())
            keep = [stamps.get(p) == (m, z) for p, m, z in keys]
            cached = cached.filter(pa.array(keep)).drop_columns(["__mtime_ns", "__size"])
        except Exception:  # noqa: BLE001 - a bad cache is ignored and rewritten
            cached = None
    have = set(cached.column("__path").to_pylist()) if cached is not None else set()
    todo = [f for f in stamps if f not in have]
    from_json = None
    if configs and todo:
        fast = []
        for f in todo:
            try:
                fresh = os.stat(Path(f) / SUMMARY_JSON).st_mtime_ns >= stamps[f][0]
            except OSError:
                fresh = False
            if fresh and f in configs:
                fast.append(f)
        from_json, back = _read_json_rows(fast, configs)
        slow = set(todo) - set(fast) | set(back)
        todo_pq = [f for f in todo if f in slow]
    else:
        todo_pq = todo
    table = _concat([cached, from_json, _read_parallel(Path(f) / SUMMARY for f in todo_pq)])
    if table is None:
        return pd.DataFrame()
    if cache_path is not None and todo:
        try:
            paths = table.column("__path").to_pylist()
            out = table.append_column("__mtime_ns", pa.array([stamps[p][0] for p in paths],
                                                             pa.int64()))
            out = out.append_column("__size", pa.array([stamps[p][1] for p in paths],
                                                       pa.int64()))
            buf = pa.BufferOutputStream()
            pq.write_table(out, buf)
            from ..campaign.store import atomic_write_bytes

            atomic_write_bytes(cache_path, buf.getvalue().to_pybytes())
        except OSError:   # a read-only results folder: no cache, same result
            pass
    return table.to_pandas()


def _flat_config(config_json: str) -> dict:
    from ..config import flatten

    try:
        cfg = json.loads(config_json)
    except (TypeError, ValueError):
        return {}
    return {f"config.{k}": v for k, v in flatten(cfg).items()}


def _infer_swept(summaries: pd.DataFrame) -> dict:
    """Without a manifest: the config columns that differ between jobs (not the seed)."""
    out = {}
    for c in summaries.columns:
        if not c.startswith("config.") or c in ("config.specimen.seed", "config.name"):
            continue
        if c.startswith("config.run.threads") or c.startswith("config.output."):
            continue
        if summaries[c].astype(str).nunique(dropna=False) > 1:
            out[c[len("config."):]] = c
    return out


def _campaign_folder(results_dir: Path):
    """(manifest or None, campaign info dict or {}, kind)."""
    from ..campaign.expand import MANIFEST_NAME, read_manifest

    info = _read_json(results_dir / "campaign.json") or {}
    if (results_dir / MANIFEST_NAME).is_file():
        return read_manifest(results_dir), info, "campaign"
    if (results_dir / "jobs").is_dir():
        return None, info, "jobs"
    if (results_dir / SUMMARY).is_file() or (results_dir / TIMESERIES).is_file():
        return None, info, "single"
    return None, info, "empty"


def load_study(results_dir) -> Study:
    """Read a campaign results folder (or a single run's folder) into a Study."""
    from ..campaign.store import job_state, job_states, read_error

    d = Path(results_dir).expanduser()
    if not d.exists():
        raise SilcsimError(f"results folder not found: {d}")
    if not d.is_dir():
        raise SilcsimError(f"{d}: not a folder (give the results folder of a campaign)")
    d = d.resolve()
    manifest, info, kind = _campaign_folder(d)
    name = str(info.get("name") or d.name)
    description = str(info.get("description") or "")
    notes: list[str] = []
    extra: list[str] = []

    if kind == "campaign":
        # a results folder copied elsewhere (cluster -> laptop): its manifest's out_dir
        # paths are stale, the job folders are under <results>/jobs/<job_id>
        moved = [not os.path.isdir(o) and (d / "jobs" / j).is_dir()
                 for j, o in zip(manifest["job_id"], manifest["out_dir"])]
        if any(moved):
            manifest = manifest.copy()
            manifest.loc[moved, "out_dir"] = [str(d / "jobs" / j)
                                              for j in manifest.loc[moved, "job_id"]]
            notes.append(f"{sum(moved)} job folder(s) were found under {d / 'jobs'} rather "
                         f"than where the manifest says (the results folder was moved).")
        states, extra = job_states(d, manifest)
        jobs = manifest.drop(columns=[c for c in ("config_json",) if c in manifest])
        jobs = jobs.merge(states[["job_id", *_STATE_COLS]], on="job_id", how="left")
        jobs = jobs.rename(columns={"state": "status"})
        swept = dict(info.get("swept") or {})
        if not swept:      # the manifest's swept columns sit between seed and label
            cols = list(manifest.columns)
            if "seed" in cols and "label" in cols:
                swept = {c: c for c in cols[cols.index("seed") + 1: cols.index("label")]}
        swept = {k: c for k, c in swept.items() if c in jobs.columns}
        if extra:
            notes.append(f"{len(extra)} job folder(s) under jobs/ are not in the manifest "
                         f"(an earlier version of the campaign) and are left out.")
    elif kind == "jobs":
        rows = []
        for p in sorted(q for q in (d / "jobs").iterdir() if q.is_dir()):
            st = job_state(p)
            err = read_error(p) if st == "failed" else None
            rows.append({"job_id": p.name, "status": st, "error": (err or {}).get("error"),
                         "log": (err or {}).get("log"), "attempts": (err or {}).get("attempts"),
                         "out_dir": str(p)})
        jobs = pd.DataFrame(rows, columns=["job_id", "status", "error", "log", "attempts",
                                           "out_dir"])
        jobs.insert(1, "index", np.arange(len(jobs), dtype=np.int64))
        swept = {}
        notes.append("no jobs.parquet manifest: jobs were read from the jobs/ folders and the "
                     "swept parameters inferred from the configurations that differ.")
    elif kind == "single":
        st = job_state(d)
        err = read_error(d) if st == "failed" else None
        jobs = pd.DataFrame([{"job_id": d.name, "index": 0, "status": st,
                              "error": (err or {}).get("error"), "log": (err or {}).get("log"),
                              "attempts": (err or {}).get("attempts"), "out_dir": str(d)}])
        swept = {}
    else:
        jobs = pd.DataFrame(columns=["job_id", "index", "status", "error", "log", "attempts",
                                     "out_dir"])
        swept = {}

    jobs["out_dir"] = jobs["out_dir"].astype(str)
    done_dirs = jobs.loc[jobs["status"] == "done", "out_dir"].tolist()
    configs = None
    if manifest is not None and "config_json" in manifest:
        cj = dict(zip(manifest["job_id"], manifest["config_json"]))
        configs = {o: cj[j] for j, o in zip(jobs["job_id"], jobs["out_dir"]) if j in cj}
    summ = read_summaries_cached(done_dirs, d / CACHE_NAME if kind in ("campaign", "jobs")
                                 else None, configs=configs)
    if len(summ) < len(done_dirs):
        notes.append(f"{len(done_dirs) - len(summ)} summary file(s) could not be read.")

    if kind in ("jobs", "single") and len(summ):
        swept = _infer_swept(summ) if kind == "jobs" else {}
        for k, c in swept.items():
            jobs[c] = jobs["out_dir"].map(dict(zip(summ["__path"], summ[c])))
        if kind == "jobs" and "config.specimen.seed" in summ:
            jobs["seed"] = jobs["out_dir"].map(dict(zip(summ["__path"],
                                                        summ["config.specimen.seed"])))
        if "experiment" not in jobs and "config.experiment" in summ:
            jobs["experiment"] = jobs["out_dir"].map(dict(zip(summ["__path"],
                                                              summ["config.experiment"])))

    results = _merge(jobs, summ, manifest)
    mixed = mixed_versions(results)
    if mixed:
        notes.append(mixed)
    group_cols = [c for k, c in swept.items() if k != "specimen.seed"]
    measures = measure_columns(results, exclude=set(swept.values()))
    stats = compute_stats(results, group_cols, measures)
    counts = {k: int(v) for k, v in results["status"].value_counts().items()} \
        if len(results) else {}
    if kind == "campaign" and not name:
        name = d.name
    return Study(results_dir=d, name=name, description=description, results=results,
                 stats=stats, swept=swept, group_columns=group_cols, measures=measures,
                 counts=counts, kind=kind if len(results) else "empty", extra_jobs=extra,
                 notes=notes)


VERSION_COLUMNS = ("silcsim_version", "silcsim_commit", "numba_version", "numpy_version",
                   "python_version")


def mixed_versions(results: pd.DataFrame) -> str | None:
    """A one-line warning when the finished runs were made by different versions of
    silcsim, numba, numpy or Python (their results may not be comparable), else None."""
    if "status" not in results:
        return None
    done = results[results["status"] == "done"]
    parts = []
    for c in VERSION_COLUMNS:
        if c in done:
            vals = sorted({str(v) for v in done[c].dropna()})
            if len(vals) > 1:
                parts.append(f"{c.replace('_', ' ')}: {', '.join(vals)}")
    if not parts:
        return None
    return ("the finished runs were made by different versions (" + "; ".join(parts)
            + "): compare them with care, or re-run the older ones (silcsim run "
              "--no-resume)")


def pool_studies(studies: list) -> Study:
    """Several results folders as one study (one study split over campaigns, or the three
    Barbosa campaigns): their jobs stacked, grouped by the union of what any of them
    swept (a key one folder swept and another held fixed takes that folder's configured
    value), `campaign` naming each row's folder. A job found in two folders (same job id:
    the same configuration and seed) counts once. Pooling folders equals one folder
    holding all their jobs."""
    studies = list(studies)
    if len(studies) == 1:
        return studies[0]
    swept: dict = {}
    for st in studies:
        for k, c in st.swept.items():
            swept.setdefault(k, c)
    frames, notes = [], []
    for st in studies:
        r = st.results.copy()
        for k, c in swept.items():
            if c not in r and f"config.{k}" in r:
                r[c] = r[f"config.{k}"]
        r.insert(0, "campaign", st.name)
        frames.append(r)
        notes += [f"{st.name}: {n}" for n in st.notes]
    results = pd.concat(frames, ignore_index=True, sort=False)
    for c in results.columns:
        results[c] = _tidy(results[c])
    if "job_id" in results:
        dup = results["job_id"].duplicated(keep="first")
        if dup.any():
            notes.append(f"{int(dup.sum())} job(s) appear in more than one folder and are "
                         "counted once.")
            results = results[~dup].reset_index(drop=True)
    swept = {k: c for k, c in swept.items() if c in results}
    group_cols = [c for k, c in swept.items() if k != "specimen.seed"]
    measures = measure_columns(results, exclude=set(swept.values()) | {"campaign"})
    stats = compute_stats(results, group_cols, measures)
    counts = {k: int(v) for k, v in results["status"].value_counts().items()} \
        if len(results) else {}
    name = " + ".join(st.name for st in studies)
    desc = "; ".join(st.description for st in studies if st.description)
    return Study(results_dir=studies[0].results_dir, name=name, description=desc,
                 results=results, stats=stats, swept=swept, group_columns=group_cols,
                 measures=measures, counts=counts, kind="pooled" if len(results) else "empty",
                 notes=notes, sources=[st.results_dir for st in studies], parts=studies)


def load_studies(folders) -> Study:
    """One folder's study, or several folders pooled (pool_studies)."""
    folders = [folders] if isinstance(folders, (str, os.PathLike)) else list(folders)
    if not folders:
        raise SilcsimError("no results folder given")
    return pool_studies([load_study(f) for f in folders])


def _merge(jobs: pd.DataFrame, summ: pd.DataFrame, manifest) -> pd.DataFrame:
    """Manifest rows + their summary rows (by job folder) + config of unfinished jobs."""
    jobs = jobs.reset_index(drop=True)
    if len(summ):
        summ = summ.drop(columns=[c for c in ("job_index", "index", "status", "job_id",
                                              "label", "out_dir")
                                  if c in summ.columns])
        summ = summ.rename(columns={"__path": "out_dir"})
        clash = [c for c in summ.columns if c in jobs.columns and c != "out_dir"]
        summ = summ.drop(columns=clash)
        res = jobs.merge(summ, on="out_dir", how="left")
    else:
        res = jobs.copy()
    # the configuration of jobs that did not finish, from the manifest
    if manifest is not None and "config_json" in manifest and len(res):
        pend = (res["status"] != "done").to_numpy()
        if pend.any():
            cj = dict(zip(manifest["job_id"], manifest["config_json"]))
            flat = pd.DataFrame([_flat_config(cj.get(j)) for j in res.loc[pend, "job_id"]],
                                index=res.index[pend])
            part = res.loc[pend].drop(columns=[c for c in flat.columns if c in res.columns])
            part = pd.concat([part, flat], axis=1)
            res = pd.concat([res.loc[~pend], part], axis=0) if (~pend).any() else part
            res = res.loc[sorted(res.index)]
            for c in flat.columns:
                res[c] = _tidy(res[c])
    # column order: ids, swept, measures, config, out_dir
    first = [c for c in ID_COLUMNS if c in res.columns]
    cfg = sorted(c for c in res.columns if c.startswith("config."))
    rest = [c for c in res.columns if c not in first and c not in cfg and c != "out_dir"]
    return res[first + rest + cfg + ["out_dir"]]


def _tidy(s: pd.Series) -> pd.Series:
    """An object column of numbers (and missing values) becomes numeric."""
    if s.dtype != object:
        return s
    vals = s.dropna()
    if len(vals) and all(isinstance(v, (int, float, np.integer, np.floating))
                         and not isinstance(v, bool) for v in vals):
        return pd.to_numeric(s, errors="coerce")
    return s


def measure_columns(results: pd.DataFrame, exclude=()) -> list:
    """Numeric columns that are measures (not ids, not config, not booleans)."""
    out = []
    for c in results.columns:
        if c in NOT_MEASURES or c in exclude or c.startswith("config."):
            continue
        if c in ID_COLUMNS or c in ("out_dir",):
            continue
        kind = results[c].dtype.kind
        if kind in "fiu":
            out.append(c)
    return out


# ------------------------------------------------------------------ statistics

def not_fractured(results: pd.DataFrame) -> pd.Series:
    """Rows of runs that ended before the specimen failed: a SILC test whose force never
    collapsed (`fractured` false) or a UCS/tension test that never passed its peak
    (`peak_reached` false). Their fracture measures are NaN, so no mean includes them."""
    out = pd.Series(False, index=results.index)
    for col in ("fractured", "peak_reached"):
        if col in results:
            v = results[col]
            out |= v.notna() & v.isin([False])
    return out


def compute_stats(results: pd.DataFrame, group_columns, measures) -> pd.DataFrame:
    """Per group of the swept parameters: job counts, n/mean/sd/se/median of each measure
    over the finished jobs, and the log-normal fit of the specific fracture energy."""
    from ..analysis import fit_lognormal

    group_columns = [c for c in group_columns if c in results.columns]
    measures = [m for m in measures if m in results.columns]
    stat_cols = [f"{m}_{s}" for m in measures for s in STAT_SUFFIXES]
    head = group_columns + ["n_jobs", "n", "n_failed", "n_pending", "n_not_fractured"]
    if len(results) == 0:
        return pd.DataFrame(columns=head + stat_cols + list(LOGNORMAL_COLUMNS))
    res = results.copy()
    keys = group_columns
    if not keys:
        res["__all"] = 0
        keys = ["__all"]
    for k in keys:   # unhashable / mixed keys group by their text
        if res[k].dtype == object and res[k].map(lambda v: isinstance(v, (list, dict))).any():
            res[k] = res[k].map(lambda v: json.dumps(v) if isinstance(v, (list, dict)) else v)
    status = res["status"] if "status" in res else pd.Series("done", index=res.index)
    res["__done"] = (status == "done").astype(int)
    res["__failed"] = (status == "failed").astype(int)
    g_all = res.groupby(keys, dropna=False, sort=True)
    counts = pd.DataFrame({"n_jobs": g_all.size(), "n": g_all["__done"].sum(),
                           "n_failed": g_all["__failed"].sum()})
    counts["n_pending"] = counts["n_jobs"] - counts["n"] - counts["n_failed"]
    res["__unbroken"] = (res["__done"] == 1) & not_fractured(res)
    counts["n_not_fractured"] = res.groupby(keys, dropna=False, sort=True)["__unbroken"].sum()

    done = res[res["__done"] == 1]
    parts = [counts]
    if measures:
        vals = done[keys + measures].copy()
        for m in measures:
            vals[m] = pd.to_numeric(vals[m], errors="coerce").astype(float)
            vals.loc[~np.isfinite(vals[m]), m] = np.nan
        g = vals.groupby(keys, dropna=False, sort=True)[measures]
        n = g.count()
        mean = g.mean()
        sd = g.std(ddof=1)
        med = g.median()
        se = sd / np.sqrt(n.where(n > 0))
        blocks = {"n": n, "mean": mean, "sd": sd, "se": se, "median": med}
        wide = pd.concat({s: blocks[s] for s in STAT_SUFFIXES}, axis=1)
        wide.columns = [f"{m}_{s}" for s, m in wide.columns]
        wide = wide[[c for c in stat_cols]]
        parts.append(wide)
    out = pd.concat(parts, axis=1)
    # log-normal fit of the specific fracture energy, per group
    fits = {}
    if ENERGY_MEASURE in done.columns:
        for key, grp in done.groupby(keys, dropna=False, sort=True):
            f = fit_lognormal(pd.to_numeric(grp[ENERGY_MEASURE], errors="coerce").to_numpy(
                dtype=float))
            fits[key if isinstance(key, tuple) else (key,)] = f
    rows = []
    for idx in out.index:
        f = fits.get(idx if isinstance(idx, tuple) else (idx,))
        if f is None:
            rows.append([np.nan] * 5 + [0])
        elif f["n"] < MIN_FIT_GOODNESS:   # two points always "fit": no goodness to report
            rows.append([f["E50"], f["sigma"], np.nan, np.nan, np.nan, f["n"]])
        else:
            rows.append([f["E50"], f["sigma"], f["r_squared"], f["ks_statistic"],
                         f["ks_pvalue"], f["n"]])
    ln = pd.DataFrame(rows, index=out.index, columns=list(LOGNORMAL_COLUMNS))
    ln["lognormal_n"] = ln["lognormal_n"].astype("int64")
    if measures:   # counts as integers
        ncols = [f"{m}_n" for m in measures]
        out[ncols] = out[ncols].fillna(0).astype("int64")
    out = pd.concat([out, ln], axis=1)
    out = out.astype({c: "int64" for c in ("n_jobs", "n", "n_failed", "n_pending",
                                            "n_not_fractured")})
    out = out.copy().reset_index()
    if "__all" in out.columns:
        out = out.drop(columns="__all")
    out = add_breakage_fits(out, done, group_columns)
    return out[head + [c for c in out.columns if c not in head]]


#: swept keys that set the impact energy, and those that set the specimen's size
ENERGY_KEYS = ("ball.drop_height", "ball.speed", "ball.mass", "ball.specific_energy",
               "target.speed")
SIZE_KEYS = ("specimen.size", "specimen.diameter", "specimen.length")
INPUT_ENERGY = "specific_input_energy_kWh_per_t"


def _is_key(column: str, keys) -> bool:
    return any(column == k or (column.startswith(k + "_") and "." not in column[len(k):])
               for k in keys)


def _classes(done: pd.DataFrame, columns: list):
    """(key tuple, rows) per class of the given columns (one class when there are none)."""
    if not columns:
        yield (), done
        return
    for key, grp in done.groupby(columns, dropna=False, sort=True):
        yield (key if isinstance(key, tuple) else (key,)), grp


def _with_class_fits(stats: pd.DataFrame, class_cols: list, fits: dict, cols: list):
    """`stats` with the columns `cols` of each row's class fit (fits: class key -> values;
    NaN for a class without one)."""
    keys = stats[class_cols].itertuples(index=False) if class_cols else [()] * len(stats)
    rows = [fits.get(tuple(k), [np.nan] * len(cols)) for k in keys]
    return pd.concat([stats, pd.DataFrame(rows, columns=cols, index=stats.index)], axis=1)


def tavares_sizes(done: pd.DataFrame, size_cols: list) -> pd.DataFrame:
    """Per specimen size (the runs of each value of the size keys, whatever the impact
    energy): the size d (mean equivalent diameter of the intact specimens) and the
    log-normal fit of the specific fracture energy, E50 and sigma with standard errors."""
    from ..analysis.breakage import lognormal_fit

    rows = []
    for key, grp in _classes(done, size_cols):
        f = lognormal_fit(pd.to_numeric(grp[ENERGY_MEASURE], errors="coerce").to_numpy(
            dtype=float))
        rows.append((*key, float(pd.to_numeric(grp["initial_size_mm"]).mean()), f["E50"],
                     f["E50_se"], f["sigma"], f["sigma_se"], f["n"]))
    return pd.DataFrame(rows, columns=[*size_cols, "size_mm", "E50_J_per_kg",
                                       "E50_J_per_kg_se", "lognormal_sigma",
                                       "lognormal_sigma_se", "n"]).sort_values("size_mm")


def broken_flags(done: pd.DataFrame) -> np.ndarray:
    """Per run whether the impact broke the specimen: its largest fragment holds less than
    analysis.broken_mass_fraction of the specimen's mass."""
    limit = pd.to_numeric(done.get("config.analysis.broken_mass_fraction", 0.9),
                          errors="coerce")
    return (pd.to_numeric(done["largest_fragment_mass_fraction"], errors="coerce")
            < limit).to_numpy(bool)


def add_breakage_fits(stats: pd.DataFrame, done: pd.DataFrame, group_columns) -> pd.DataFrame:
    """The campaign-level breakage parameters on the stats rows (analysis.breakage;
    docs/breakage.md):

    - per group, the standard errors of the log-normal E50 and sigma (Tavares's
      breakage-probability distribution of the specific fracture energy);
    - per size class (the groups that differ only in impact energy: ball.drop_height,
      speed or mass), the JK fit t10 = A (1 - exp(-b Ecs)) over its runs: jk_A_pct, jk_b
      (t/kWh), jk_Ab with standard errors, and the share of runs whose t10 is resolved;
    - target-impact runs, per size class, Vogel & Peukert's fit of the breakage
      probability S = 1 - exp(-fMat x (W - Wmin)) (vp_f_mat_kg_per_J_m, vp_W_min_J_per_kg,
      with standard errors; broken_flags);
    - over the sizes (specimen.size / diameter / length) of each class of the other
      keys, the fit E50(d) = Einf (1 + (d0/d)^phi): per size the log-normal E50 of the
      runs of that size (`tavares_sizes`, pooled over impact energies), d the intact
      specimens' equivalent diameter.
    """
    from ..analysis.breakage import fit_e50_size, fit_jk

    out = stats.copy()
    if "E50_J_per_kg" in out:
        n = out["lognormal_n"].astype(float).where(out["lognormal_n"] >= 2)
        out["E50_J_per_kg_se"] = out["E50_J_per_kg"] * out["lognormal_sigma"] / np.sqrt(n)
        out["lognormal_sigma_se"] = out["lognormal_sigma"] / np.sqrt(2.0 * n)
    group_columns = [c for c in group_columns if c in done.columns and c in out.columns]
    size_class = [c for c in group_columns if not _is_key(c, ENERGY_KEYS)]
    # the JK model needs an impact energy: the free ball's (a kinematic ball has no limit)
    # or the thrown specimen's
    dynamic = done["config.ball.mode"] == "dynamic" if "config.ball.mode" in done else \
        pd.Series(False, index=done.index)
    if "experiment" in done:
        dynamic = dynamic | done["experiment"].isin(["drop_weight", "target_impact"])
    if {"t10_pct", INPUT_ENERGY} <= set(done.columns) and dynamic.any() and \
            len(size_class) < len(group_columns):
        cols = ["jk_A_pct", "jk_A_pct_se", "jk_b_t_per_kWh", "jk_b_t_per_kWh_se", "jk_Ab",
                "jk_Ab_se", "jk_n", "jk_rms_residual_pct", "jk_t10_resolved_fraction"]
        fits = {}
        for key, grp in _classes(done[dynamic], size_class):
            f = fit_jk(pd.to_numeric(grp[INPUT_ENERGY], errors="coerce"),
                       pd.to_numeric(grp["t10_pct"], errors="coerce"))
            res = grp["t10_resolved"].astype(float).mean() if "t10_resolved" in grp \
                else np.nan
            fits[key] = [f["A"], f["A_se"], f["b"], f["b_se"], f["Ab"], f["Ab_se"], f["n"],
                         f["rms_residual_pct"], res]
        out = _with_class_fits(out, size_class, fits, cols)
    target = done["experiment"] == "target_impact" if "experiment" in done else \
        pd.Series(False, index=done.index)
    if target.any() and {"largest_fragment_mass_fraction", INPUT_ENERGY,
                         "initial_size_mm"} <= set(done.columns):
        # Vogel & Peukert per size class: broken = the largest fragment holds less than
        # analysis.broken_mass_fraction of the mass, W the specific kinetic energy
        from ..analysis.breakage import J_PER_KG_PER_KWH_PER_T, fit_vogel_peukert
        cols = ["vp_f_mat_kg_per_J_m", "vp_f_mat_kg_per_J_m_se", "vp_W_min_J_per_kg",
                "vp_W_min_J_per_kg_se", "vp_n", "vp_n_broken"]
        fits = {}
        for key, grp in _classes(done[target], size_class):
            f = fit_vogel_peukert(
                pd.to_numeric(grp[INPUT_ENERGY], errors="coerce") * J_PER_KG_PER_KWH_PER_T,
                broken_flags(grp), float(pd.to_numeric(grp["initial_size_mm"]).mean()))
            fits[key] = [f["f_mat"], f["f_mat_se"], f["W_min"], f["W_min_se"], f["n"],
                         f["n_broken"]]
        out = _with_class_fits(out, size_class, fits, cols)
    shape_class = [c for c in size_class if not _is_key(c, SIZE_KEYS)]
    size_cols = [c for c in size_class if _is_key(c, SIZE_KEYS)]
    if size_cols and {"initial_size_mm", ENERGY_MEASURE} <= set(done.columns):
        cols = ["tavares_Einf_J_per_kg", "tavares_Einf_J_per_kg_se", "tavares_d0_mm",
                "tavares_d0_mm_se", "tavares_phi", "tavares_phi_se", "tavares_n_sizes"]
        fits = {}
        for key, grp in _classes(done, shape_class):
            per_size = tavares_sizes(grp, size_cols)
            f = fit_e50_size(per_size["size_mm"], per_size["E50_J_per_kg"],
                             per_size["E50_J_per_kg_se"])
            fits[key] = [f["Einf"], f["Einf_se"], f["d0_mm"], f["d0_mm_se"], f["phi"],
                         f["phi_se"], f["n"]]
        out = _with_class_fits(out, shape_class, fits, cols)
    return out


# ------------------------------------------------------------------ writing

def write_table(df: pd.DataFrame, path, metadata: dict | None = None) -> Path:
    """Atomic write (temporary name, then rename) as .parquet or .csv by the suffix;
    `metadata` (bytes -> bytes) goes into the Parquet file's key-value metadata."""
    from ..campaign.store import atomic_write_bytes, atomic_write_text

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".csv":
        atomic_write_text(path, df.to_csv(index=False))
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(_parquet_safe(df), preserve_index=False)
        if metadata:
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   **metadata})
        buf = io.BytesIO()
        pq.write_table(table, buf)
        atomic_write_bytes(path, buf.getvalue())
    return path


def write_stats(study, path, calibration=None) -> Path:
    """stats.parquet with the study's set-up in its metadata (report.setup)."""
    from .setup import setup_metadata

    return write_table(study.stats, path, metadata=setup_metadata(study, calibration))


def read_table(path) -> pd.DataFrame:
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return pd.read_csv(path)
    return pd.read_parquet(path)


def _parquet_safe(df: pd.DataFrame) -> pd.DataFrame:
    """Object columns holding mixed Python types become text, so Arrow can store them."""
    out = df
    for c in df.columns:
        if df[c].dtype != object:
            continue
        kinds = {type(v) for v in df[c].dropna()}
        if len(kinds) <= 1 and not (kinds & {list, dict}):
            continue
        if kinds <= {int, float, bool}:
            conv = pd.to_numeric(df[c], errors="coerce")
        else:
            conv = df[c].map(lambda v: None if v is None or (isinstance(v, float) and
                                                             math.isnan(v)) else
                             (json.dumps(v) if isinstance(v, (list, dict)) else str(v)))
        if out is df:
            out = df.copy()
        out[c] = conv
    return out


def output_paths(results_dir: Path, out=None) -> tuple[Path, Path]:
    """Where results and stats go: the results folder by default; `out` a folder, or a
    file (.parquet or .csv) for the results with the stats beside it as <stem>_stats."""
    if out is None:
        return results_dir / RESULTS_NAME, results_dir / STATS_NAME
    out = Path(out).expanduser()
    if out.suffix.lower() in (".parquet", ".pq", ".csv"):
        return out, out.with_name(f"{out.stem}_stats{out.suffix}")
    return out / RESULTS_NAME, out / STATS_NAME


def aggregate(results_dir, out=None, *, write: bool = True):
    """Gather a campaign's job summaries into one results table and its statistics.

    Returns ``(results_df, stats_df)`` (see the module docstring for their columns) and,
    unless ``write=False``, writes them atomically to ``results.parquet`` and
    ``stats.parquet`` in the results folder, or to ``out`` (a folder, or a ``.parquet`` /
    ``.csv`` file for the results with the statistics beside it as ``<stem>_stats``).
    An empty or partial campaign is not an error: the tables hold what is there."""
    study = load_study(results_dir)
    if write:
        rpath, spath = output_paths(study.results_dir, out)
        write_table(study.results, rpath)
        write_stats(study, spath)
    return study.results, study.stats


def liberation_by_group(study: Study) -> pd.DataFrame:
    """The liberation spectrum per sweep point (e.g. per grade): each finished two-phase
    run's liberation.parquet, pooled by mass (class mass summed over the runs of the
    group, as a percentage of their total mass). Empty when no run has one."""
    from ..layout import LIBERATION

    done = study.done
    keys = [c for c in study.group_columns if c in done.columns]
    parts = []
    for _, row in done.iterrows():
        p = Path(str(row.get("out_dir", ""))) / LIBERATION
        if not p.is_file():
            continue
        lib = pd.read_parquet(p)
        m = float(row.get("specimen_mass_g", np.nan))
        weak = m * float(row.get("grade_achieved", np.nan))
        lib["mass_g"] = lib["mass_pct"] / 100.0 * m
        lib["weak_mass_g"] = lib["weak_phase_mass_pct"] / 100.0 * weak
        for k in keys:
            lib[k] = row[k]
        parts.append(lib)
    cols = keys + ["weak_content_class_pct", "mass_pct", "weak_phase_mass_pct", "n_runs",
                   "n_fragments"]
    if not parts:
        return pd.DataFrame(columns=cols)
    allp = pd.concat(parts, ignore_index=True)
    g = allp.groupby(keys + ["weak_content_class_pct"], sort=False, dropna=False)
    out = g.agg(mass_g=("mass_g", "sum"), weak_mass_g=("weak_mass_g", "sum"),
                n_runs=("job_id", "nunique"), n_fragments=("n_fragments", "sum")).reset_index()
    tot = out.groupby(keys, dropna=False)["mass_g"].transform("sum") if keys else \
        out["mass_g"].sum()
    totw = out.groupby(keys, dropna=False)["weak_mass_g"].transform("sum") if keys else \
        out["weak_mass_g"].sum()
    out["mass_pct"] = 100.0 * out["mass_g"] / tot
    out["weak_phase_mass_pct"] = 100.0 * out["weak_mass_g"] / totw
    return out[cols]
