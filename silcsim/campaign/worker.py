"""Running one campaign job in the current process (a pool worker or a SLURM task).

Only the standard library is imported at module level: a spawned pool worker sets its
thread count (NUMBA_NUM_THREADS) in `init_worker` before numba is first imported.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import time
import traceback
from pathlib import Path

from .store import ERROR, LOG, RUNNING, SUMMARY, atomic_write_text, running_info

__all__ = ["execute_job", "init_worker", "one_line"]

_PARENT = None


def init_worker(threads: int | None, parent_pid: int | None = None, preload: bool = True):
    """Pool-worker initializer: thread count, no SIGINT (the parent handles Ctrl-C and
    stops the workers), die with the parent, import the engine once."""
    global _PARENT
    if threads:
        os.environ["NUMBA_NUM_THREADS"] = str(int(threads))
        os.environ.setdefault("OMP_NUM_THREADS", str(int(threads)))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _PARENT = parent_pid
    if parent_pid and sys.platform.startswith("linux"):
        try:  # PR_SET_PDEATHSIG: a SIGKILLed parent takes its workers with it
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
            if os.getppid() != parent_pid:
                os._exit(1)
        except OSError:
            pass
    if preload:
        import silcsim.experiments  # noqa: F401  (numpy, numba, the engine)


def one_line(exc: BaseException) -> str:
    """A one-line description of an error for error.json / the progress output."""
    from ..errors import SilcsimError

    text = " ".join(str(exc).split()) if str(exc) else ""
    if isinstance(exc, SilcsimError):
        return text or exc.__class__.__name__
    return f"{exc.__class__.__name__}: {text}" if text else exc.__class__.__name__


class _Redirect:
    """Point file descriptors 1 and 2 at a log file for the duration of a job."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        for s in (sys.stdout, sys.stderr):
            try:
                s.flush()
            except (OSError, ValueError, AttributeError):
                pass
        self.f = open(self.path, "ab", buffering=0)
        self.saved = []
        for fd in (1, 2):
            try:
                self.saved.append((fd, os.dup(fd)))
                os.dup2(self.f.fileno(), fd)
            except OSError:
                pass
        return self

    def __exit__(self, *exc):
        for s in (sys.stdout, sys.stderr):
            try:
                s.flush()
            except (OSError, ValueError, AttributeError):
                pass
        for fd, saved in self.saved:
            os.dup2(saved, fd)
            os.close(saved)
        self.f.close()
        return False


def _clear(out: Path, job_id: str) -> None:
    """Remove what an interrupted or failed earlier attempt left (only a job folder)."""
    if out.name != job_id:
        raise RuntimeError(f"refusing to clear {out}: not a job folder for {job_id}")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def _can_resume(out: Path, job_id: str) -> bool:
    ck, meta = out / "checkpoint.npz", out / "checkpoint.json"
    if not (ck.exists() and meta.exists()):
        return False
    try:
        return json.loads(meta.read_text()).get("config_hash") == job_id
    except (OSError, ValueError):
        return False


def execute_job(job: dict, *, force: bool = False) -> dict:
    """Run one manifest job (dict with job_id, index, out_dir, config_json) unless its
    summary exists (force: run it again). Never raises for a failing job: the error is
    written to out_dir/error.json and returned. Returns {job_id, index, status: done |
    failed | skipped, seconds, error, log, fracture_force_N}."""
    out = Path(job["out_dir"])
    jid = job["job_id"]
    res = {"job_id": jid, "index": job.get("index"), "status": "done", "seconds": 0.0,
           "error": None, "log": str(out / LOG), "pid": os.getpid()}
    if _PARENT and os.getppid() != _PARENT:   # orphaned worker: do not start new work
        os._exit(1)
    if not force and (out / SUMMARY).exists():
        res["status"] = "skipped"
        return res
    prev = None
    try:
        prev = json.loads((out / ERROR).read_text())
    except (OSError, ValueError):
        pass
    attempts = int((prev or {}).get("attempts", 0)) + 1
    resume = not force and _can_resume(out, jid)
    if not resume:
        _clear(out, jid)
    atomic_write_text(out / RUNNING, json.dumps(running_info()))
    t0 = time.perf_counter()
    try:
        with _Redirect(out / LOG):
            print(f"silcsim job {jid} (index {job.get('index')}): {job.get('label', '')}"
                  f"{' [resumed from checkpoint]' if resume else ''}", flush=True)
            try:
                from ..config import config_hash
                from ..experiments import run_job

                cfg = json.loads(job["config_json"])
                if config_hash(cfg) != jid:
                    raise RuntimeError(f"the manifest's configuration does not hash to its "
                                       f"job id {jid} (edited by hand?)")
                row = run_job(cfg, out, progress=False, resume=resume)
                res["fracture_force_N"] = row.get("fracture_force_N")
            except Exception as e:  # noqa: BLE001 - a failed job is recorded, not raised
                traceback.print_exc()
                res.update(status="failed", error=one_line(e))
        res["seconds"] = time.perf_counter() - t0
        if res["status"] == "failed":
            err = {"job_id": jid, "index": job.get("index"), "error": res["error"],
                   "log": res["log"], "attempts": attempts, "seconds": res["seconds"],
                   "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **{
                       k: v for k, v in running_info().items() if k not in ("started",)}}
            atomic_write_text(out / ERROR, json.dumps(err, indent=1))
        else:
            try:
                (out / ERROR).unlink()
            except FileNotFoundError:
                pass
    finally:
        try:
            (out / RUNNING).unlink()
        except FileNotFoundError:
            pass
    return res
