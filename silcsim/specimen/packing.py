"""Dense random packing of touching spheres by insertion (GenGeo InsertGenerator3D style)."""
from __future__ import annotations

import time

import numpy as np

from ..errors import ConfigError
from . import _kernels as K
from .shapes import Shape

#: consecutive failed insertion tries that end the packing (GenGeo's insertFails default
#: in the thesis / ESyS reference scripts)
MAX_FAILS = 10000

_last_stats: dict = {}


def pack(shape_obj: Shape, r_min: float, r_max: float, seed: int = 0, *,
         max_fails: int = MAX_FAILS, reach: float | None = None,
         seed_lattice: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Pack `shape_obj` with spheres of radius in [r_min, r_max].

    Returns (positions (N,3), radii (N,)), in the shape's placed frame.  Deterministic
    for a given seed.  Statistics of the last call (seeds, tries, seconds) are in
    `last_stats()`.
    """
    r_min = float(r_min)
    r_max = float(r_max)
    if not (r_min > 0 and r_max >= r_min):
        raise ConfigError(f"specimen.r_min/r_max: need 0 < r_min <= r_max, got "
                          f"{r_min:g}, {r_max:g}")
    if shape_obj.volume / (4.0 / 3.0 * np.pi * r_max**3) < 10:
        raise ConfigError(
            f"specimen.resolution: Rmax = {r_max:g} mm is too coarse for this "
            f"{shape_obj.name} (fewer than 10 spheres fit); lower resolution or r_max")
    lo, hi = shape_obj.bounds()
    data = shape_obj.kernel_data(r_max)
    if reach is None:
        reach = 0.5 * r_max
    # rough capacity: volume / mean sphere volume of a dense packing
    cap = int(min(shape_obj.volume * 0.7 / (4.0 / 3.0 * np.pi * (0.4 * r_max) ** 3) + 64,
                  5e7))
    t0 = time.perf_counter()
    pos, rad, nseed, tries = K.pack_kernel(*data, np.asarray(lo, float), np.asarray(hi, float),
                                           r_min, r_max, int(seed) & 0xFFFFFFFF,
                                           int(max_fails), float(reach), bool(seed_lattice),
                                           cap)
    dt = time.perf_counter() - t0
    _last_stats.clear()
    _last_stats.update(n=int(len(rad)), n_seeds=int(nseed), tries=int(tries), seconds=dt)
    return pos, rad


def last_stats() -> dict:
    """Figures of the last `pack` call: n, n_seeds, tries, seconds."""
    return dict(_last_stats)
