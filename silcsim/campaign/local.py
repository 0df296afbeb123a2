"""`silcsim run`: a campaign on this machine, one job per pool process.

Jobs run in a pool of worker processes (forked from a forkserver that imported the
engine once; spawned where there is none), each running one job at a time with
cores // workers threads. Finished jobs are skipped, a failed
job leaves error.json and the campaign goes on, and since every job output is written
atomically (summary.parquet last), killing the runner at any moment - even SIGKILL -
leaves only whole results: the next `silcsim run` redoes the unfinished jobs. Each job is
claimed before it runs (running.json, created exclusively), so two runs on one folder, or
a run beside a SLURM array, share the jobs.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

from ..errors import SilcsimError
from .expand import Campaign, Job, write_manifest
from .store import clear_stale_claim, job_state, read_error
from .worker import execute_job, init_worker

__all__ = ["run_campaign", "RunReport", "cpu_count"]


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


@dataclass
class RunReport:
    total: int = 0
    done_before: int = 0
    done_now: int = 0
    failed: list = field(default_factory=list)       # (job_id, index, error, log)
    skipped_failed: int = 0
    running_elsewhere: int = 0
    not_run: int = 0                                 # interrupted (Ctrl-C)
    elapsed: float = 0.0
    job_seconds: float = 0.0                         # sum of the jobs' times in the workers
    run_seconds: float = 0.0                         # ... of which inside run_job
    worker_imports: dict = field(default_factory=dict)  # importing pid -> engine import s
    interrupted: bool = False

    @property
    def ok(self) -> bool:
        return not self.failed and not self.interrupted and not self.not_run \
            and not self.running_elsewhere

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 0 if self.ok else 1


def _fmt_time(s: float) -> str:
    s = int(round(max(s, 0)))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class _Progress:
    """One status line on a terminal (rewritten in place); one line per finished job
    otherwise (logs, CI)."""

    def __init__(self, total: int, todo: int, workers: int, enabled: bool | None, stream):
        self.stream = stream
        self.tty = stream.isatty() if enabled is None else enabled
        self.total, self.todo, self.workers = total, todo, workers
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.durations: list[float] = []
        self.width = 0
        self.eta_left, self.t_last = 0.0, self.t0

    def line(self, running: int) -> str:
        now = time.perf_counter()
        left = self.todo - self.done - self.failed
        if self.durations:
            # remaining work at the last completion, counted down since then
            eta = "ETA " + _fmt_time(max(self.eta_left - (now - self.t_last), 0.0))
        else:
            eta = "ETA --:--"
        return (f"done {self.done}/{self.todo}, failed {self.failed}, running {running}, "
                f"pending {max(left - running, 0)} | {_fmt_time(now - self.t0)} elapsed, "
                f"{eta}")

    def update(self, running: int):
        if not self.tty:
            return
        text = self.line(running)
        pad = max(0, self.width - len(text))
        self.width = len(text)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()

    def finished(self, res: dict, job: Job, running: int):
        if res["status"] == "failed":
            self.failed += 1
        else:
            self.done += 1
            self.durations.append(res["seconds"])
        if self.durations:
            mean = sum(self.durations) / len(self.durations)
            left = self.todo - self.done - self.failed
            self.eta_left = mean * left / min(self.workers, max(left, 1))
            self.t_last = time.perf_counter()
        if not self.tty:
            n = self.done + self.failed
            if res["status"] == "failed":
                self.stream.write(f"[{n}/{self.todo}] FAILED {job.job_id} ({job.label}): "
                                  f"{res['error']} (log: {res['log']})\n")
            elif res["status"] in ("busy", "skipped", "interrupted"):
                what = {"busy": "running in another process",
                        "skipped": "done by another process",
                        "interrupted": "interrupted (checkpointed; run again to resume)"}
                self.stream.write(f"[{n}/{self.todo}] {job.job_id} ({job.label}): "
                                  f"{what[res['status']]}\n")
            else:
                self.stream.write(f"[{n}/{self.todo}] done {job.job_id} ({job.label}) in "
                                  f"{res['seconds']:.1f} s\n")
            self.stream.flush()
        else:
            self.update(running)

    def close(self):
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()


def _job_dict(j: Job) -> dict:
    import json

    return {"job_id": j.job_id, "index": j.index, "out_dir": str(j.out_dir),
            "config_json": json.dumps(j.config, sort_keys=True), "label": j.label}


def _kill_pool(ex: ProcessPoolExecutor) -> None:
    procs = list(getattr(ex, "_processes", {}).values() or [])
    for p in procs:
        try:
            p.kill()
        except (OSError, AttributeError):
            pass
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.join(5)
        except (OSError, AttributeError, AssertionError):
            pass


def run_campaign(camp: Campaign, jobs: list[Job], *, workers: int | None = None,
                 threads: int | None = None, resume: bool = True, retry_failed: bool = False,
                 progress: bool | None = None, stream=None) -> RunReport:
    """Run the campaign's unfinished jobs in a process pool; see the module docstring.
    workers: parallel jobs (default: the core count); threads: per job (default
    cores // workers); resume=False runs finished jobs again; retry_failed runs jobs
    that failed before (otherwise they are reported and skipped)."""
    stream = sys.stderr if stream is None else stream
    rep = RunReport(total=len(jobs))
    t0 = time.perf_counter()
    camp.output.mkdir(parents=True, exist_ok=True)
    # no folder lock: each job is claimed (store.claim), so several runs - or a run
    # beside a SLURM array - share the work and never run a job twice at once
    todo: list[Job] = []
    for j in jobs:
        st = job_state(j.out_dir)
        if st == "done":
            clear_stale_claim(j.out_dir)    # killed between its summary and letting go
        if resume and st == "done":
            rep.done_before += 1
        elif st == "running":
            rep.running_elsewhere += 1
        elif resume and st == "failed" and not retry_failed:
            rep.skipped_failed += 1
            err = read_error(j.out_dir) or {}
            rep.failed.append((j.job_id, j.index, err.get("error", "?"), err.get("log")))
        else:
            todo.append(j)
    if todo and _context().get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()    # it imports the engine while we write the manifest
    write_manifest(camp, jobs)      # before any result, so status always finds it
    if todo:
        # compile once here, not in every worker at the same time
        from ..experiments.warmup import warm_up_jobs

        warm_up_jobs([j.config for j in todo if j.mpi_ranks <= 1],
                     echo=lambda s: print(s, file=stream, flush=True))
        _run_pool(todo, rep, workers, threads, not resume, progress, stream)
    rep.elapsed = time.perf_counter() - t0
    return rep


def _run_pool(todo, rep, workers, threads, force, progress, stream):
    ncpu = cpu_count()
    workers = max(1, min(int(workers or ncpu), len(todo)))
    threads = int(threads) if threads else max(1, ncpu // workers)
    bar = _Progress(rep.total, len(todo), workers, progress, stream)
    queue = list(todo)
    breaks: dict[str, int] = {}
    broken_checked = False
    ctx = _context()
    old_term = signal.getsignal(signal.SIGTERM)
    in_main = _is_main_thread()

    def _term(signum, frame):
        raise KeyboardInterrupt

    if in_main:
        signal.signal(signal.SIGTERM, _term)
    try:
        while queue:
            ex = ProcessPoolExecutor(max_workers=min(workers, len(queue)), mp_context=ctx,
                                     initializer=init_worker,
                                     initargs=(threads, os.getpid()))
            futs = {}
            try:
                for j in queue:
                    futs[ex.submit(execute_job, _job_dict(j), force=force)] = j
                queue = []
                pending = set(futs)
                finished_here = 0
                while pending:
                    bar.update(min(workers, len(pending)))
                    finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    for f in finished:
                        j = futs[f]
                        try:
                            res = f.result()
                        except BrokenProcessPool:
                            # a worker died (killed, out of memory): run its jobs again in
                            # a new pool; a job that breaks two pools is recorded as failed
                            if not finished_here and not broken_checked:
                                _probe_workers(ctx)
                                broken_checked = True
                            if not _was_running(j):    # never started: no strike
                                queue.append(j)
                                continue
                            breaks[j.job_id] = breaks.get(j.job_id, 0) + 1
                            if breaks[j.job_id] < 2:
                                queue.append(j)
                                continue
                            res = _record_crash(j)
                        except Exception as e:  # noqa: BLE001 - bookkeeping error in worker
                            res = _record_crash(j, e)
                        rep.job_seconds += res.get("seconds", 0.0)
                        rep.run_seconds += res.get("run_seconds", 0.0)
                        if res.get("import_key"):
                            rep.worker_imports[res["import_key"]] = res.get("import_seconds", 0)
                        if res["status"] == "failed":
                            rep.failed.append((j.job_id, j.index, res["error"], res["log"]))
                        elif res["status"] == "interrupted":   # checkpointed: resumable
                            rep.not_run += 1
                        elif res["status"] == "busy":      # claimed by another process
                            rep.running_elsewhere += 1
                        elif res["status"] == "skipped":   # finished by another process
                            rep.done_before += 1
                        else:
                            rep.done_now += 1
                        finished_here += 1
                        bar.finished(res, j, min(workers, len(pending)))
            except KeyboardInterrupt:
                left = {j.job_id for f, j in futs.items() if not f.done()}
                left |= {j.job_id for j in queue if j not in futs.values()}
                rep.not_run = len(left)
                rep.interrupted = True
                _kill_pool(ex)
                return
            finally:
                if not rep.interrupted:
                    ex.shutdown(wait=True, cancel_futures=True)
            queue.sort(key=lambda j: j.index)
    finally:
        bar.close()
        if in_main:
            signal.signal(signal.SIGTERM, old_term)


def _was_running(j: Job) -> bool:
    """Did a (now dead) worker hold this job's claim when the pool broke? Only such a job
    can have killed it; the jobs still queued behind it are innocent."""
    from .store import RUNNING, _read_json, owner_alive

    info = _read_json(j.out_dir / RUNNING)
    return info is not None and not owner_alive(info, j.out_dir / RUNNING)


def _context():
    """forkserver where available: one server process imports the engine once and forks
    the workers from it (clean processes, no per-worker import); spawn elsewhere."""
    if sys.platform.startswith("linux") and "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["silcsim.campaign._preload"])
        return ctx
    return mp.get_context("spawn")


def _probe_workers(ctx) -> None:
    """A pool broke before finishing anything: can a worker process start at all?"""
    try:
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=init_worker,
                                 initargs=(1, None, False)) as ex:
            ex.submit(os.getpid).result(timeout=120)
    except Exception as e:  # noqa: BLE001
        raise SilcsimError(f"run: cannot start worker processes ({e.__class__.__name__}; "
                           f"run silcsim from a file or the command line, not from stdin)"
                           ) from None


def _record_crash(j: Job, exc: BaseException | None = None) -> dict:
    import json

    from .store import ERROR, LOG, atomic_write_text

    msg = ("the worker process running this job died (killed, or out of memory?)"
           if exc is None else f"{exc.__class__.__name__}: {exc}")
    log = str(j.out_dir / LOG)
    try:
        j.out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(j.out_dir / ERROR, json.dumps(
            {"job_id": j.job_id, "index": j.index, "error": msg, "log": log, "attempts": 1}))
    except OSError:
        pass
    return {"job_id": j.job_id, "index": j.index, "status": "failed", "error": msg,
            "log": log, "seconds": 0.0}


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
