"""The engine's one-off compilation, said out loud and done once.

silcsim's kernels are compiled by Numba for the CPU they run on, the first time they are
used, and cached on disk (the folder in NUMBA_CACHE_DIR, set by `import silcsim`: keyed
by the source of the kernels; inside it Numba keys each entry by the CPU model and its
features). A cold cache costs one to two minutes; a warm one loads in seconds.

    if not is_warm(cfg):
        announce(cfg)                  # "compiling the engine for this machine, once ..."
    warm_up(cfg)                       # compile (or load) by running a tiny copy of cfg

warm_up runs a coarse copy of the job (the same experiment, specimen kind, ball and
options, ~300 spheres, a few hundred steps) in a temporary folder, so every kernel the
job will call is compiled with the job's own types. A marker file beside the cache
records that this CPU has compiled this experiment, and how long it took.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from ..errors import SilcsimError

# what a cold compile took on the reference machine (2-core VM, 2026-12-22): in one
# process, and the longest chain of calls the pool of processes cannot shorten
# (precompile.compile_all), for the announcement when this machine has not compiled
TYPICAL_COMPILE_S = 110
TYPICAL_CHAIN_S = 55
WARM_RESOLUTIONS = (0.15, 0.1, 0.08)    # coarsest first; a UCS test needs gauge layers
WARM_STEPS = 300


def cache_dir() -> Path:
    return Path(os.environ.get("NUMBA_CACHE_DIR") or tempfile.gettempdir())


def _cpu_key() -> str:
    try:
        from llvmlite import binding as ll

        name = ll.get_host_cpu_name()
        feats = ll.get_host_cpu_features().flatten()
    except Exception:  # noqa: BLE001 - any llvmlite trouble: one key for all
        name, feats = "cpu", ""
    return f"{name}-{hashlib.sha1(feats.encode()).hexdigest()[:8]}"


def job_kind(cfg: dict) -> str:
    """What sets the kernels a job compiles: the experiment, how the specimen is made and
    its cracks and phases (e.g. "silc-cylinder", "ucs-box", "repeated-geo-cracks")."""
    kind = str(cfg.get("experiment", "silc"))
    if kind == "silc" and int(cfg.get("ball", {}).get("impacts", 1) or 1) > 1:
        kind = "repeated"
    s = cfg.get("specimen", {})
    packed = "geo" if s.get("from_geo") else str(s.get("shape", "cylinder"))
    extra = "".join(f"-{k}" for k, on in (
        ("cracks", (s.get("cracks") or {}).get("count")),
        ("phases", (s.get("phases") or {}).get("grade"))) if on)
    return f"{kind}-{packed}{extra}"


def _marker(cfg: dict) -> Path:
    return cache_dir() / f"warm-{job_kind(cfg)}-{_cpu_key()}.json"


def is_warm(cfg: dict) -> bool:
    """This machine's cache holds the kernels a run of cfg uses."""
    return _marker(cfg).is_file()


def expected_seconds() -> float:
    """The last cold compile measured on this machine (any experiment), else typical."""
    times = []
    for p in cache_dir().glob(f"warm-*-{_cpu_key()}.json"):
        try:
            t = json.loads(p.read_text()).get("compile_seconds")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(t, (int, float)) and t > 0:
            times.append(float(t))
    if times:
        return max(times)
    from .precompile import load_manifest, pool_size

    cores = pool_size() if load_manifest() else 1
    return max(TYPICAL_CHAIN_S, TYPICAL_COMPILE_S / cores)


def announce(echo=None) -> str:
    """The line that says a compile is coming, and for how long."""
    line = (f"compiling the engine for this machine, once: ~{expected_seconds():.0f} s "
            f"(cached in {cache_dir()}; later runs start at once)")
    (echo or (lambda s: print(s, file=sys.stderr, flush=True)))(line)
    return line


def coarse_copy(cfg: dict, resolution: float = WARM_RESOLUTIONS[0]) -> dict:
    """The job at warm-up size: same experiment and options, a coarse specimen (a .geo
    file is used as it is), a few hundred steps, nothing written but the results."""
    c = copy.deepcopy(cfg)
    s = c["specimen"]
    if not s.get("from_geo"):
        s["resolution"] = max(float(s.get("resolution") or 0.0), resolution)
        s["r_max"] = s["r_min"] = None
        if s.get("cracks", {}).get("count"):
            s["cracks"]["count"] = min(int(s["cracks"]["count"]), 5)
        if s.get("phases", {}).get("grade"):
            s["phases"]["grains"] = min(int(s["phases"].get("grains") or 1), 20)
    r = c["run"]
    r.update(max_steps=WARM_STEPS, checkpoint_minutes=0, checkpoint_every=0)
    if c.get("ball"):
        c["ball"]["impacts"] = min(int(c["ball"].get("impacts", 1) or 1), 2)
    c.setdefault("output", {}).update(snapshot_times=[], vtk_times=[])
    return c


def warm_up(cfg: dict, parallel: bool = True) -> float:
    """Compile (or load from the cache) every kernel a run of cfg uses, by running its
    coarse copy; marks the cache warm for it. Cold and `parallel`: the kernels of its
    kind are first compiled on every core (precompile.compile_all). Returns the seconds
    it took."""
    from ..errors import SilcsimError
    from . import run_job

    t0 = time.perf_counter()
    cold = not is_warm(cfg)
    if cold and parallel:
        precompile([cfg])
    for k, res in enumerate(WARM_RESOLUTIONS):
        try:
            with tempfile.TemporaryDirectory(prefix="silcsim-warmup-") as tmp:
                run_job(coarse_copy(cfg, res), Path(tmp) / "run", progress=False)
            break
        except SilcsimError:
            if k == len(WARM_RESOLUTIONS) - 1:
                raise
    seconds = time.perf_counter() - t0
    if cold:
        mark_warm(cfg, seconds)
    return seconds


def precompile(configs) -> int:
    """The kernels of the configs' kinds compiled on every core from the package's
    kernel list (precompile.compile_all); 0 where it cannot (one core, no list)."""
    from .precompile import compile_all

    try:
        return compile_all(sorted({job_kind(c) for c in configs}))
    except Exception:  # noqa: BLE001 - a speed-up only: the run compiles what is missing
        return 0


def mark_warm(cfg: dict, compile_seconds: float | None = None) -> None:
    """Record that this machine's cache holds the kernels of cfg's kind (after a run
    compiled them itself)."""
    m = _marker(cfg)
    try:
        m.parent.mkdir(parents=True, exist_ok=True)
        tmp = m.with_name(f".{m.name}.{os.getpid()}")
        tmp.write_text(json.dumps({"experiment": job_kind(cfg), "cpu": _cpu_key(),
                                   "compile_seconds": compile_seconds}))
        tmp.replace(m)
    except OSError:
        pass   # a read-only cache: it still works, the next run announces again


def warm_up_jobs(configs, echo=None) -> float:
    """Warm the cache for every kind of job in `configs` (one coarse run per kind, in
    this process), announcing it when the machine has not compiled before."""
    say = echo or (lambda t: print(t, file=sys.stderr, flush=True))
    kinds = {}
    for c in configs:
        kinds.setdefault(job_kind(c), c)
    total = 0.0
    cold = [c for c in kinds.values() if not is_warm(c)]
    for k, cfg in enumerate(cold):
        with _compile_lock():       # array tasks sharing a cache compile one at a time
            if is_warm(cfg):        # another process compiled it while we waited
                continue
            announce(say)
            try:
                t0 = time.perf_counter()
                if k == 0:
                    precompile(cold)     # every cold kind's kernels on every core
                s = warm_up(cfg, parallel=False) + time.perf_counter() - t0
            except SilcsimError:
                continue            # the job's own run reports what is wrong with it
            except Exception as e:  # noqa: BLE001 - the run itself compiles what is missing
                say(f"warm-up not done ({str(e).splitlines()[0] if str(e) else e!r}); "
                    f"the run compiles as it goes")
                continue
        say(f"compiled in {s:.0f} s")
        total += s
    return total


class _compile_lock:
    """An exclusive lock on the cache folder (flock; a no-op where it is unavailable)."""

    def __enter__(self):
        self.f = None
        try:
            import fcntl

            cache_dir().mkdir(parents=True, exist_ok=True)
            self.f = open(cache_dir() / "compile.lock", "a")
            fcntl.flock(self.f, fcntl.LOCK_EX)
        except (OSError, ImportError):
            if self.f is not None:
                self.f.close()
            self.f = None
        return self

    def __exit__(self, *exc):
        if self.f is not None:
            self.f.close()          # closing releases the lock
