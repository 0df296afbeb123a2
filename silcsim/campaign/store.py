"""The on-disk state of a campaign: one folder per job, its state read from marker files.

    <output>/jobs.parquet             manifest (silcsim expand / run / submit)
    <output>/campaign.json|yaml       what the study is
    <output>/jobs/<job_id>/           one job (run_job's outputs)
        summary.parquet               written last and atomically: the job is done
        running.json                  a process is running it (host, pid, SLURM ids)
        error.json                    it failed: one-line error, log path, attempts
        log.txt                       its stdout/stderr
    <output>/slurm/                   submissions: scripts, index files, SLURM logs

A job's state is done > running > failed > interrupted (running.json left by a process
that is gone) > pending. Every marker is written to a temporary name and renamed.
"""
from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from ..layout import (  # noqa: F401 - re-exported: the campaign's view of a job folder
    ERROR,
    LOG,
    RUNNING,
    SUMMARY,
    atomic_write_bytes,
    atomic_write_text,
    summary_intact,
)

__all__ = ["atomic_write_text", "atomic_write_bytes", "job_state", "job_states", "claim",
           "release", "owner_alive", "clear_stale_claim", "STALE_SECONDS",
           "read_error", "read_summaries", "process_alive", "process_start_time",
           "STATES", "SUMMARY", "ERROR", "RUNNING", "LOG"]

STATES = ("done", "failed", "running", "interrupted", "pending")
CORRUPT = "summary.parquet is unreadable (truncated by a crash or a full disk?): re-run"


def process_start_time(pid: int) -> int | None:
    """Start time of a live process (clock ticks since boot, /proc/<pid>/stat); None if
    it is gone or a zombie (killed, not yet reaped)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read().decode(errors="replace")
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] in ("Z", "X"):
            return None
        return int(fields[19])
    except (OSError, IndexError, ValueError):
        return None


def process_alive(info: dict) -> bool | None:
    """Is the process a running.json names still alive? None when it ran on another host
    (cannot tell from here)."""
    if info.get("host") != socket.gethostname():
        return None
    pid = info.get("pid")
    if not isinstance(pid, int):
        return False
    st = process_start_time(pid)
    if st is None:
        return False
    want = info.get("pid_start")
    return want is None or st == want


#: a claim (running.json) from another host whose heartbeat (its mtime, touched every
#: ~30 s by the running job) is older than this is stale when SLURM cannot tell
STALE_SECONDS = 600.0


def owner_alive(info: dict, path: Path, slurm_active: set | None = None) -> bool:
    """Is the process that wrote this claim still running the job? Same host: by its pid
    and start time. Another host: by the SLURM queue when known, else by the claim's
    heartbeat."""
    alive = process_alive(info)
    if alive is not None:
        return alive
    if slurm_active is not None and info.get("slurm_job_id"):
        return (info.get("slurm_job_id") in slurm_active
                or info.get("slurm_array_job_id") in slurm_active)
    try:
        return time.time() - path.stat().st_mtime < STALE_SECONDS
    except OSError:
        return False


def claim(out_dir, slurm_active: set | None = None) -> bool:
    """Take a job folder for this process: running.json created exclusively (a hard link
    of a fully written file, so readers never see half of one). False when another live
    process holds it; a claim whose owner is provably gone is taken over."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / RUNNING
    tmp = out / f".{RUNNING}.{os.getpid()}"
    atomic_write_text(tmp, json.dumps(running_info()))
    try:
        for _ in range(3):
            try:
                os.link(tmp, target)
                return True
            except FileExistsError:
                pass
            cur = _read_json(target)
            if cur is not None and cur.get("pid") == os.getpid() and \
                    cur.get("host") == socket.gethostname():
                return True                       # ours already (a retry of this process)
            if cur is not None and owner_alive(cur, target, slurm_active):
                return False
            if cur is None:                       # being written or removed: look again
                time.sleep(0.05)
                if _read_json(target) is not None or not target.exists():
                    continue
            try:                                  # stale: remove it, then race to link
                st = target.stat()
                if _read_json(target) == cur and target.stat().st_ino == st.st_ino:
                    target.unlink()
            except FileNotFoundError:
                pass
        return False
    finally:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass


def clear_stale_claim(out_dir, slurm_active: set | None = None) -> bool:
    """Remove a claim whose owner is provably gone (a job killed after its summary was
    written, before it let go); True if one was removed."""
    target = Path(out_dir) / RUNNING
    cur = _read_json(target)
    if cur is None or owner_alive(cur, target, slurm_active):
        return False
    try:
        target.unlink()
    except FileNotFoundError:
        return False
    return True


def release(out_dir) -> None:
    """Drop this process's claim (only if it is still ours)."""
    target = Path(out_dir) / RUNNING
    cur = _read_json(target)
    if cur is not None and cur.get("pid") == os.getpid() and \
            cur.get("host") == socket.gethostname():
        try:
            target.unlink()
        except FileNotFoundError:
            pass


def running_info() -> dict:
    pid = os.getpid()
    info = {"host": socket.gethostname(), "pid": pid, "pid_start": process_start_time(pid),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    for k in ("SLURM_JOB_ID", "SLURM_ARRAY_JOB_ID", "SLURM_ARRAY_TASK_ID"):
        if k in os.environ:
            info[k.lower()] = os.environ[k]
    return info


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def read_error(out_dir) -> dict | None:
    return _read_json(Path(out_dir) / ERROR)


def job_state(out_dir, slurm_active: set | None = None) -> str:
    """done | running | failed | interrupted | pending for one job folder.
    slurm_active: ids of the SLURM jobs still in the queue (to judge a running.json from
    another host); None = unknown (such a job counts as running)."""
    d = Path(out_dir)
    if (d / SUMMARY).exists():
        # a truncated summary is not done: the job is re-run (job_states says why)
        return "done" if summary_intact(d) else "interrupted"
    info = _read_json(d / RUNNING)
    if info is not None and owner_alive(info, d / RUNNING, slurm_active):
        return "running"
    if (d / ERROR).exists():
        return "failed"
    if info is not None:
        return "interrupted"
    return "pending"


def job_states(results_dir, manifest=None, slurm_active: set | None = None):
    """One row per manifest job: job_id, index, label, state, error, log, out_dir; and
    `extra`: job folders under <results>/jobs that the manifest no longer lists (from an
    earlier version of the campaign), as a second return value."""
    import pandas as pd

    from .expand import JOBS_DIR, read_manifest

    results = Path(results_dir)
    df = read_manifest(results) if manifest is None else manifest
    rows = []
    for r in df[["job_id", "index", "label", "out_dir"]].itertuples(index=False):
        st = job_state(r.out_dir, slurm_active)
        err = read_error(r.out_dir) if st == "failed" else None
        if st == "interrupted" and (Path(r.out_dir) / SUMMARY).exists():
            err = {"error": CORRUPT}
        rows.append({"job_id": r.job_id, "index": int(r.index), "label": r.label, "state": st,
                     "error": (err or {}).get("error"), "log": (err or {}).get("log"),
                     "attempts": (err or {}).get("attempts"), "out_dir": r.out_dir})
    known = set(df["job_id"])
    jdir = results / JOBS_DIR
    extra = sorted(p.name for p in jdir.iterdir() if p.is_dir() and p.name not in known
                   and not p.name.startswith(".")) if jdir.is_dir() else []
    return pd.DataFrame(rows, columns=["job_id", "index", "label", "state", "error", "log",
                                       "attempts", "out_dir"]), extra


def _one_row(path: Path) -> bool:
    """A summary table holds one row (a crafted or damaged one is left out, unread)."""
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(path).metadata.num_rows == 1
    except Exception:  # noqa: BLE001 - unreadable: not a finished job's summary
        return False


def read_summaries(results_dir):
    """The summary rows of every finished job of the manifest, one per job (a partial
    campaign gives the finished ones)."""
    import pandas as pd

    from .expand import read_manifest

    df = read_manifest(results_dir)
    parts = []
    for r in df[["job_id", "index", "out_dir"]].itertuples(index=False):
        p = Path(r.out_dir) / SUMMARY
        if p.exists() and summary_intact(r.out_dir) and _one_row(p):
            s = pd.read_parquet(p)
            s.insert(0, "job_index", int(r.index))
            parts.append(s)
    if not parts:
        return pd.DataFrame()
    return pd.concat(parts, ignore_index=True)


def slurm_active_jobs() -> set | None:
    """Job ids (plain and array master ids) of the current user's queued or running SLURM
    jobs; None when squeue is unavailable."""
    import shutil
    import subprocess

    if not shutil.which("squeue"):
        return None
    try:
        user = os.environ.get("USER") or __import__("getpass").getuser()
        res = subprocess.run(["squeue", "-h", "-u", user, "-o", "%i %F %A"],
                             capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    if res.returncode != 0:
        return None
    ids: set = set()
    for line in res.stdout.split("\n"):
        for tok in line.split():
            ids.add(tok.split("_")[0])
            ids.add(tok)
    return ids
