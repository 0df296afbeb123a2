"""Compiling the kernels on every core at once, from a list of what a run compiles.

Numba compiles one kernel at a time in one process. A cold start spends ~90 s in ~120
kernels, most of them independent, so on a machine with several cores the kernels are
compiled in a pool of processes instead: `kernels.pkl` (shipped with the package) lists
every silcsim kernel a run compiles, with its argument types, the kernels it calls and how
long it took; `compile_all` hands them to the pool callees first (a kernel starts when
the kernels it calls are in the cache), the longest chain of calls first. Each process
writes into the same on-disk cache, from which the run then loads everything.

The list is a speed-up only: a kernel missing from it (a newer source, another Numba)
is compiled by the run itself, as without it. It is remade from cold runs with

    python -m silcsim.experiments.precompile --record
"""
from __future__ import annotations

import os
import pickle
import sys
import time
from pathlib import Path

MANIFEST = Path(__file__).with_name("kernels.pkl")
# the configs whose kernels the list covers: every experiment, shape and option family
# that compiles kernels of its own
RECORD_CONFIGS = (
    ("demo.yaml", ()), ("calibration-ucs.yaml", ()), ("appendix-cube.yaml", ()),
    ("barbosa-sphere.yaml", ()), ("esys-reference.yaml", ()),
    ("demo.yaml", ("specimen.cracks.count=5",)), ("demo.yaml", ("specimen.phases.grade=0.3",)),
    ("demo.yaml", ("ball.mode=dynamic", "ball.impacts=2")),
    ("drop-weight-10mm.yaml", ()), ("drop-weight-10mm.yaml", ("ball.shape=flat",)),
    ("target-impact-10mm.yaml", ()),
)


def _numba_version() -> str:
    import numba

    return numba.__version__


def load_manifest(path: Path = MANIFEST) -> list[dict] | None:
    """The kernel list, or None where it is missing or was written by another Numba or
    Python (its argument types are pickled Numba types)."""
    try:
        with open(path, "rb") as f:
            doc = pickle.load(f)
    except Exception:  # noqa: BLE001 - unreadable: compile as without it
        return None
    if (not isinstance(doc, dict) or doc.get("numba") != _numba_version()
            or doc.get("python") != list(sys.version_info[:2])):
        return None
    return doc.get("kernels")


def pool_size() -> int:
    """The cores this process may use (its CPU affinity: a SLURM task's allocation)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _dispatcher(module: str, qualname: str):
    import importlib

    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _compile_task(module: str, qualname: str, sigs: list) -> float:
    """Compile (or load from the cache) one kernel's signatures; returns the seconds."""
    t0 = time.perf_counter()
    d = _dispatcher(module, qualname)
    for sig in sigs:
        d.compile(tuple(sig))
    return time.perf_counter() - t0


def _ranks(kernels: list[dict]) -> dict:
    """Per kernel the seconds of the longest chain from it to a kernel nobody calls
    (itself included): the pool starts the longest chains first."""
    key = {(k["module"], k["qualname"]): k for k in kernels}
    callers = {n: [] for n in key}
    for n, k in key.items():
        for d in k["deps"]:
            if tuple(d) in callers:
                callers[tuple(d)].append(n)
    rank: dict = {}

    def up(n, depth=0):
        if n not in rank:
            rank[n] = 0.0 if depth > len(key) else key[n]["seconds"] + max(
                (up(c, depth + 1) for c in callers[n]), default=0.0)
        return rank[n]

    for n in key:
        up(n)
    return rank


def compile_all(kinds=None, workers: int | None = None, kernels: list[dict] | None = None
                ) -> int:
    """Compile the listed kernels of the job kinds `kinds` (warmup.job_kind; None: all)
    in a pool of `workers` processes (default: the cores this process may use), callees
    before callers; returns how many were compiled or loaded, 0 where there is no usable
    list or a single core. A kernel that fails here is left for the run to compile."""
    kernels = load_manifest() if kernels is None else kernels
    if kernels and kinds is not None:
        known = {k for e in kernels for k in e["kinds"]}
        want = set()
        for kind in kinds:      # an unlisted kind: those of its experiment (else all)
            same = {k for k in known if k.split("-")[0] == kind.split("-")[0]}
            want |= {kind} if kind in known else (same or known)
        kernels = [e for e in kernels if want & set(e["kinds"])]
    workers = pool_size() if workers is None else workers
    if not kernels or workers < 2:
        return 0
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    key = {(k["module"], k["qualname"]): k for k in kernels}
    rank = _ranks(kernels)
    waiting = {n: {tuple(d) for d in k["deps"] if tuple(d) in key and tuple(d) != n}
               for n, k in key.items()}
    done: set = set()
    running = {}
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        while waiting or running:
            ready = sorted((n for n, deps in waiting.items() if deps <= done),
                           key=lambda n: -rank[n])
            if not ready and not running:       # a cycle in the list: break it
                ready = [max(waiting, key=lambda n: rank[n])]
            for n in ready[:max(0, 2 * workers - len(running))]:
                waiting.pop(n)
                running[pool.submit(_compile_task, n[0], n[1], key[n]["sigs"])] = n
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in finished:
                done.add(running.pop(f))
                f.exception()       # a failure: the run compiles (and reports) it
    return len(done)


def compile_spans(buffer):
    """(dispatcher, the dispatcher whose compile it ran inside or None, seconds without
    the compiles nested in it) for each compile of a numba:compile event recorder's
    buffer."""
    stack = []
    for ts, e in buffer:
        d = e.data.get("dispatcher")
        if e.is_start:
            stack.append([d, ts, 0.0])
            continue
        d, start, inner = stack.pop()
        span = ts - start
        if stack:
            stack[-1][2] += span
        yield d, stack[-1][0] if stack else None, span - inner


def record(config: str, overrides=(), cache_is_empty: bool = False) -> list[dict]:
    """Run a config's warm-up copy in this process and list every silcsim kernel it
    compiled: its signatures, the kernels it calls, its compile time without theirs and
    the kind of job (warmup.job_kind) it was compiled for. Only a process that starts
    with an empty cache sees every kernel (main runs each config in one)."""
    from numba.core import event as ev
    from numba.core import types

    from ..config import load_config
    from .warmup import job_kind, warm_up

    if not cache_is_empty:
        raise RuntimeError("record: needs a process started with an empty kernel cache")
    cfg = load_config(Path(config), list(overrides))
    with ev.install_recorder("numba:compile") as rec:
        warm_up(cfg, parallel=False)
    def name(d):
        f = getattr(d, "py_func", None)
        return (f.__module__, f.__qualname__) if f is not None and \
            f.__module__.startswith("silcsim.") else None

    seconds, disps, nested = {}, {}, {}
    for d, caller, own in compile_spans(rec.buffer):
        n = name(d)
        if n is None:
            continue
        if name(caller):              # compiled inside its caller: a call
            nested.setdefault(name(caller), set()).add(n)
        seconds[n] = seconds.get(n, 0.0) + own
        disps[n] = d
    kernels = []
    for n, d in disps.items():
        # the calls: the compiles nested in this one, and every dispatcher in its types
        # (a callee compiled earlier for another caller is not nested)
        deps = set(nested.get(n, ()))
        for cres in d.overloads.values():
            for holder in (getattr(cres, "type_annotation", None), cres.fndesc):
                for t in (getattr(holder, "typemap", None) or {}).values():
                    g = name(t.dispatcher) if isinstance(t, types.Dispatcher) else None
                    if g:
                        deps.add(g)
        deps.discard(n)
        kernels.append({"module": n[0], "qualname": n[1], "sigs": list(d.signatures),
                        "deps": sorted(deps), "seconds": round(seconds[n], 3),
                        "kinds": [job_kind(cfg)]})
    return kernels


def merge(lists) -> list[dict]:
    """One entry per kernel of several record() lists: every signature, call and kind."""
    out: dict = {}
    for kernels in lists:
        for k in kernels:
            n = (k["module"], k["qualname"])
            m = out.setdefault(n, {**k, "sigs": [], "deps": [], "kinds": [], "seconds": 0.0})
            m["sigs"] += [s for s in k["sigs"] if str(s) not in {str(t) for t in m["sigs"]}]
            m["deps"] = sorted(set(map(tuple, m["deps"])) | set(map(tuple, k["deps"])))
            m["kinds"] = sorted(set(m["kinds"]) | set(k["kinds"]))
            m["seconds"] = max(m["seconds"], k["seconds"])
    return sorted(out.values(), key=lambda k: (k["module"], k["qualname"]))


def write_manifest(kernels: list[dict], path: Path = MANIFEST) -> None:
    doc = {"numba": _numba_version(), "python": list(sys.version_info[:2]),
           "kernels": kernels}
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    with open(tmp, "wb") as f:
        pickle.dump(doc, f, protocol=4)
    tmp.replace(path)


def main(argv=None) -> None:
    import argparse
    import subprocess
    import tempfile

    ap = argparse.ArgumentParser(prog="python -m silcsim.experiments.precompile",
                                 description="remake the kernel list from cold runs")
    ap.add_argument("--record", action="store_true", required=True)
    ap.add_argument("--one", nargs="+", help=argparse.SUPPRESS)   # CONFIG OUT [KEY=VALUE...]
    a = ap.parse_args(argv)
    if a.one:
        config, out, *overrides = a.one
        with open(out, "wb") as f:
            pickle.dump(record(config, overrides, cache_is_empty=True), f, protocol=4)
        return
    configs_dir = Path(__file__).resolve().parents[2] / "configs"
    lists = []
    with tempfile.TemporaryDirectory(prefix="silcsim-rec-") as tmp:
        for k, (name, overrides) in enumerate(RECORD_CONFIGS):
            # a new process with an empty cache for each: every kernel it uses is seen
            env = dict(os.environ, SILCSIM_CACHE_DIR=os.path.join(tmp, f"cache{k}"))
            env.pop("NUMBA_CACHE_DIR", None)
            out = os.path.join(tmp, f"{k}.pkl")
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "silcsim.experiments.precompile", "--record",
                            "--one", str(configs_dir / name), out, *overrides], env=env,
                           check=True)
            with open(out, "rb") as f:
                lists.append(pickle.load(f))
            print(f"{name} {' '.join(overrides)}: {len(lists[-1])} kernels, "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)
    kernels = merge(lists)
    write_manifest(kernels)
    print(f"{MANIFEST}: {len(kernels)} kernels")


if __name__ == "__main__":
    main()
