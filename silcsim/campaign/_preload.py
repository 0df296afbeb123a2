"""Imported by the runner's forkserver: the engine once (timed), before it forks workers."""
import time as _time

_t0 = _time.perf_counter()

from . import worker as _worker  # noqa: E402

_worker.preload_engine(_t0)
