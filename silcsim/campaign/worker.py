"""Running one campaign job in the current process (a pool worker or a SLURM task).

Only the standard library is imported at module level; a spawned pool worker sets its
thread count (NUMBA_NUM_THREADS) in `init_worker`, before any parallel region has run.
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

from ..layout import read_summary
from .store import (
    ERROR,
    LOG,
    RUNNING,
    SUMMARY,
    atomic_write_text,
    claim,
    release,
    running_info,
)

__all__ = ["execute_job", "init_worker", "one_line", "mpi_rank", "preload_engine", "PRELOAD"]

_PARENT = None
_IMPORT_SECONDS = 0.0      # time spent importing the engine (preload_engine) ...
_IMPORT_KEY = None         # ... by this process (spawn) or the forkserver it came from


#: what the first run_job would import (numpy, pandas, numba, the engine): pool workers
#: import it up front, or inherit it from the forkserver that preloaded it
PRELOAD = ("silcsim.experiments", "silcsim.experiments.silc")


def preload_engine(t0: float | None = None) -> None:
    """Import what the first run_job would (numpy, pandas, numba, the engine), timed."""
    global _IMPORT_SECONDS, _IMPORT_KEY
    import importlib

    t0 = time.perf_counter() if t0 is None else t0
    for mod in PRELOAD:
        try:
            importlib.import_module(mod)
        except ImportError:
            break
    _IMPORT_SECONDS = time.perf_counter() - t0
    _IMPORT_KEY = os.getpid()


def _alive(pid: int) -> bool:
    from .store import process_start_time

    return process_start_time(pid) is not None


def init_worker(threads: int | None, runner_pid: int | None = None, preload: bool = True):
    """Pool-worker initializer: thread count, no SIGINT (the runner handles Ctrl-C and
    stops the workers), die with the runner, import the engine once."""
    global _PARENT
    if threads:
        os.environ["NUMBA_NUM_THREADS"] = str(int(threads))
        os.environ["OMP_NUM_THREADS"] = str(int(threads))
        numba = sys.modules.get("numba")
        if numba is not None:   # already imported: re-read the thread count (no parallel
            numba.config.reload_config()   # region has run in this process yet)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _PARENT = runner_pid
    if runner_pid and sys.platform.startswith("linux"):
        try:  # PR_SET_PDEATHSIG: when our parent (the runner, or its forkserver) dies -
            import ctypes  # even by SIGKILL - the kernel kills this worker too

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
        except OSError:
            pass
        if not _alive(runner_pid):
            os._exit(1)
    if preload and _IMPORT_KEY is None:     # (a forkserver child has it already)
        preload_engine()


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
    """Remove what an interrupted or failed earlier attempt left in a job folder we hold
    the claim of (everything but the claim itself)."""
    if out.name != job_id or out.parent.name != "jobs":
        raise RuntimeError(f"refusing to clear {out}: not a job folder <results>/jobs/{job_id}")
    out.mkdir(parents=True, exist_ok=True)
    for p in out.iterdir():
        if p.name == RUNNING:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            try:
                p.unlink()
            except FileNotFoundError:
                pass


class _Heartbeat:
    """Touch the claim every `every` s while the job runs, so that other hosts can tell a
    live job from one whose node died (store.owner_alive)."""

    def __init__(self, path: Path, every: float = 30.0):
        import threading

        self.path, self.every = path, every
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self.stop.wait(self.every):
            try:
                os.utime(self.path)
            except OSError:
                pass

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        return False


def _can_resume(out: Path, job_id: str) -> bool:
    ck, meta = out / "checkpoint.npz", out / "checkpoint.json"
    if not (ck.exists() and meta.exists()):
        return False
    try:
        return json.loads(meta.read_text()).get("config_hash") == job_id
    except (OSError, ValueError):
        return False


def mpi_rank() -> int:
    """This process's MPI rank when launched by srun / mpiexec (0 otherwise)."""
    for var in ("PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_RANK", "SLURM_PROCID"):
        v = os.environ.get(var)
        if v is not None and v.strip().isdigit():
            return int(v)
    return 0


def _run_as_other_rank(job: dict, rank: int, res: dict, resume: bool) -> dict:
    """Ranks > 0 of an MPI job take part in the run but leave the job folder, its
    markers, its log and its results to rank 0 (their output goes to the launcher's).
    They resume from the checkpoint exactly when rank 0 does (the same test on the
    same files), or the ranks would run different steps."""
    from ..errors import RunInterrupted

    t0 = time.perf_counter()
    try:
        from ..experiments import run_job

        run_job(json.loads(job["config_json"]), Path(job["out_dir"]), progress=False,
                resume=resume)
    except RunInterrupted as e:
        res.update(status="interrupted", error=one_line(e))
    except Exception as e:  # noqa: BLE001
        traceback.print_exc()
        res.update(status="failed", error=one_line(e))
    res["seconds"] = res["run_seconds"] = time.perf_counter() - t0
    res["log"] = None
    return res


def execute_job(job: dict, *, force: bool = False) -> dict:
    """Run one manifest job (dict with job_id, index, out_dir, config_json) unless its
    summary exists (force: run it again). Never raises for a failing job: the error is
    written to out_dir/error.json and returned. Returns {job_id, index, status: done |
    failed | skipped, seconds (in here), run_seconds (in run_job), error, log,
    fracture_force_N}."""
    out = Path(job["out_dir"])
    jid = job["job_id"]
    res = {"job_id": jid, "index": job.get("index"), "status": "done", "seconds": 0.0,
           "run_seconds": 0.0, "error": None, "log": str(out / LOG), "pid": os.getpid(),
           "import_seconds": _IMPORT_SECONDS, "import_key": _IMPORT_KEY}
    if _PARENT and not _alive(_PARENT):   # orphaned worker: do not start new work
        os._exit(1)
    if not force and read_summary(out, jid) is not None:
        res["status"] = "skipped"
        return res
    rank = mpi_rank()
    if rank > 0:
        # decided before rank 0 can touch the folder (it clears it only when this is False)
        return _run_as_other_rank(job, rank, res, not force and _can_resume(out, jid))
    prev = None
    try:
        prev = json.loads((out / ERROR).read_text())
    except (OSError, ValueError):
        pass
    attempts = int((prev or {}).get("attempts", 0)) + 1
    from ..config import config_hash

    try:       # before anything in the folder is touched
        cfg = json.loads(job["config_json"])
        ok = config_hash(cfg) == jid
    except (TypeError, ValueError):
        ok = False
    if not ok:
        res.update(status="failed", error=f"the manifest's configuration does not hash to its "
                   f"job id {jid} (edited by hand?); rewrite it with silcsim expand", log=None)
        return res
    if not claim(out):            # another live process runs this job: leave it alone
        res.update(status="busy", log=None)
        return res
    if not force and read_summary(out, jid) is not None:    # it finished meanwhile
        release(out)
        res["status"] = "skipped"
        return res
    resume = not force and _can_resume(out, jid)
    if not resume:
        _clear(out, jid)
    else:      # a corrupt or foreign summary must not mark the resumed job done
        (out / SUMMARY).unlink(missing_ok=True)
    t0 = time.perf_counter()
    try:
        with _Redirect(out / LOG), _Heartbeat(out / RUNNING):
            print(f"silcsim job {jid} (index {job.get('index')}): {job.get('label', '')}"
                  f"{' [resumed from checkpoint]' if resume else ''}", flush=True)
            from ..errors import RunInterrupted

            try:
                from ..experiments import run_job

                if int(job.get("mpi_ranks") or 1) <= 1:   # MPI ranks compile as they go
                    from ..experiments.warmup import warm_up_jobs

                    warm_up_jobs([cfg], echo=lambda s: print(s, flush=True))
                t_run = time.perf_counter()
                try:
                    row = run_job(cfg, out, progress=False, resume=resume)
                finally:
                    res["run_seconds"] = time.perf_counter() - t_run
                res["fracture_force_N"] = row.get("fracture_force_N")
            except RunInterrupted as e:     # checkpointed on a signal: resumable
                print(one_line(e), flush=True)
                res.update(status="interrupted", error=one_line(e))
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
        elif res["status"] == "done":
            try:
                (out / ERROR).unlink()
            except FileNotFoundError:
                pass
    finally:
        release(out)
    return res
