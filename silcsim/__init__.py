"""silcsim: virtual Short Impact Load Cell tests with an ESyS-Particle-compatible
bonded-particle DEM engine."""
import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    """Numba's cache is keyed by each function's own file, so a kernel that calls a
    changed function, or reads a changed constant, in another file would run the stale
    copy: key the whole cache by a hash of the sources of every package folder that
    holds kernels (their constants live beside them, e.g. engine/state.py)."""
    h = _hashlib.sha1()
    files = sorted(_Path(__file__).parent.rglob("*.py"))
    kernel_dirs = {p.parent for p in files if b"njit" in p.read_bytes()}
    for p in files:
        if p.parent in kernel_dirs:
            h.update(p.read_bytes())
    base = _os.environ.get("SILCSIM_CACHE_DIR") or _os.path.join(
        _os.environ.get("XDG_CACHE_HOME") or _os.path.join(_os.path.expanduser("~"), ".cache"),
        "silcsim")
    return _os.path.join(base, "numba-" + h.hexdigest()[:16])


_os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
# How the OpenMP workers wait between a step's parallel regions (docs/performance.md):
# a short spin (GOMP_SPINCOUNT 2000, tens of us), then sleep. Sleeping at once (PASSIVE)
# made the whole 5k test 1.05-1.27x slower on a 2-core VM (each wake-up ~15 us, three
# regions a step); spinning long collapses when cores are shared (two 2-thread runs on
# 2 cores: 4x as long with ACTIVE, 3.7x with a 20000 spin, 1.15x with 2000). Either
# variable set by the user wins.
if "OMP_WAIT_POLICY" not in _os.environ and "GOMP_SPINCOUNT" not in _os.environ:
    _os.environ["GOMP_SPINCOUNT"] = "2000"
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
try:  # numba may already be imported by the caller
    import numba as _numba

    _numba.config.CACHE_DIR = _os.environ["NUMBA_CACHE_DIR"]
except ImportError:  # pragma: no cover
    pass
