"""Packing benchmark: the 10 mm x 10 mm SILC cylinder (axis z) at several resolutions.

    python benchmarks/bench_packing.py                 # Rmax 0.64, 0.48, 0.32, 0.24, 0.16 mm
    python benchmarks/bench_packing.py --rmax 0.32     # one size
    python benchmarks/bench_packing.py --quick         # Rmax 0.64 and 0.32 only

Prints one JSON object per size (n, seconds = packing time, bond_seconds, tries,
solid_fraction, coordination_number) and a final object with the fitted growth
exponent of the packing time, seconds ~ n^alpha.  A tiny packing is run first so the
Numba compilation (cached on disk after the first run) is not timed.  ESyS/GenGeo on
this machine: 47-120 s for 5,126 spheres (Rmax 0.64), 496-637 s for 38,519 (Rmax 0.32).
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from silcsim.specimen import Cylinder, find_bonds, last_stats, pack


def run(r_max: float, seed: int) -> dict:
    shape = Cylinder(10.0, 10.0, "z")
    pos, rad = pack(shape, r_max / 4, r_max, seed)
    st = last_stats()
    t0 = time.perf_counter()
    bonds = find_bonds(pos, rad, 1e-5)
    t_bond = time.perf_counter() - t0
    return {
        "r_max_mm": r_max, "n": int(len(rad)), "seconds": round(st["seconds"], 3),
        "bond_seconds": round(t_bond, 3), "tries": st["tries"], "n_seeds": st["n_seeds"],
        "solid_fraction": round(float(4 / 3 * np.pi * np.sum(rad**3) / shape.volume), 4),
        "n_bonds": int(len(bonds)),
        "coordination_number": round(2 * len(bonds) / len(rad), 3),
        "us_per_try": round(1e6 * st["seconds"] / max(st["tries"], 1), 3),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rmax", type=float, nargs="*", default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    sizes = a.rmax or ([0.64, 0.32] if a.quick else [0.64, 0.48, 0.32, 0.24, 0.16])
    pack(Cylinder(4.0, 4.0, "z"), 0.25, 1.0, 0)          # compile / load the cache
    rows = []
    for r in sizes:
        row = run(r, a.seed)
        rows.append(row)
        print(json.dumps(row), flush=True)
    if len(rows) >= 2:
        n = np.log([r["n"] for r in rows])
        t = np.log([r["seconds"] for r in rows])
        alpha = float(np.polyfit(n, t, 1)[0])
        print(json.dumps({"growth_exponent_seconds_vs_n": round(alpha, 3),
                          "machine": platform.processor() or platform.machine()}))


if __name__ == "__main__":
    main()
