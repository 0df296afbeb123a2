"""specimen.packer: gengeo - the thesis's own packer, GenGeo's InsertGenerator3D (Place &
Mora's insertion method; Debian/Ubuntu `python3-gengeo`), for a box, cylinder or sphere.

(This module is not named gengeo: gengeo_pack.py, run from this folder, imports the
real one.) GenGeo is a compiled extension of the system's Python, rarely importable in a virtual
environment, so the packing runs in the interpreter that has it (gengeo_pack.py): this
Python if it imports gengeo, else $SILCSIM_GENGEO_PYTHON, else /usr/bin/python3. The
specimen's seed seeds GenGeo's random numbers: the same seed gives the same packing.
Bonds, the rod band, phases and cracks are then made by silcsim as for its own packings
(bonds: gaps below specimen.bond_tolerance, GenGeo's generateBonds rule).
"""
from __future__ import annotations

import functools
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .geo import read_geo

SCRIPT = Path(__file__).with_name("gengeo_pack.py")
_INSTALL = ("install GenGeo (Debian/Ubuntu: apt-get install python3-gengeo) or point "
            "SILCSIM_GENGEO_PYTHON at a Python that imports gengeo, or use "
            "specimen.packer: silcsim")


@functools.lru_cache(maxsize=None)
def gengeo_python() -> str | None:
    """The interpreter that imports gengeo, or None."""
    candidates = [os.environ.get("SILCSIM_GENGEO_PYTHON"), sys.executable, "/usr/bin/python3"]
    for exe in filter(None, candidates):
        try:
            ok = subprocess.run([exe, "-c", "import gengeo"], capture_output=True,
                                timeout=60).returncode == 0
        except (OSError, subprocess.TimeoutExpired):
            ok = False
        if ok:
            return exe
    return None


def pack_gengeo(shape, r_min: float, r_max: float, seed: int, max_fails: int):
    """(positions (N,3), radii (N,)) of a GenGeo packing of `shape` (a Box, Cylinder or
    Sphere of silcsim.specimen.shapes), in the shape's placed frame."""
    exe = gengeo_python()
    if exe is None:
        raise ConfigError(f"specimen.packer: gengeo is not importable here; {_INSTALL}")
    lo, hi = (np.asarray(v, float) for v in shape.bounds())
    centre = (lo + hi) / 2
    if shape.name == "box":
        dims, axis = [float(v) for v in shape.size], "z"
    elif shape.name == "cylinder":
        dims, axis = [shape.diameter, shape.length, 0.0], shape.axis
    elif shape.name == "sphere":
        dims, axis = [shape.diameter, 0.0, 0.0], "z"
    else:
        raise ConfigError(f"specimen.packer: gengeo packs a box, cylinder or sphere here, "
                          f"not a {shape.name}; use specimen.packer: silcsim")
    with tempfile.TemporaryDirectory(prefix="silcsim-gengeo-") as tmp:
        out = Path(tmp) / "packing.geo"
        r = subprocess.run([exe, str(SCRIPT), shape.name, *map(repr, dims), repr(r_min),
                            repr(r_max), str(int(max_fails)), str(out), str(int(seed))],
                           capture_output=True, text=True)
        if r.returncode != 0 or not out.is_file():
            last = (r.stderr.strip().splitlines() or ["no output"])[-1]
            raise ConfigError(f"specimen.packer: GenGeo failed ({exe}: {last})")
        spec = read_geo(out)
    x = spec.positions.copy()
    if axis != "z":                 # GenGeo packs the cylinder along z: turn it onto axis
        k = "xyz".index(axis)
        x[:, [k, 2]] = x[:, [2, k]]
    return x + centre, spec.radii.copy()
