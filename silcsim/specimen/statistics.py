"""The statistics that set a bonded packing's strength, for comparing packers (silcsim's
and GenGeo's InsertGenerator3D) on the same shape and nominal radii:

    s = packing_statistics(spec, "cylinder", size=10.0, r_max=0.64)

sphere count, radii (mean r/Rmax, histogram over [Rmax/4, Rmax]), solid fraction, bonded
coordination and the share of spheres with 0-3 bonds, bond lengths (quantiles, in Rmax),
the contact-normal fabric (anisotropy of the bond directions) and the boundary layer
(solid fraction of the spheres centred within 2 Rmax of the surface). The shape is a box
(edge `size`), a cylinder (diameter = length = `size`, along `axis`) or a sphere
(diameter `size`), centred where the sphere centres are.
"""
from __future__ import annotations

import math

import numpy as np

RADIUS_BINS = 6


def _depth_and_volume(d: np.ndarray, shape: str, size: float, axis: str):
    """Depth of each centre below the surface (offset d from the shape's centre) and the
    shape's volume, for a shape shrunk by `shrink` as a function."""
    h = size / 2.0
    if shape == "box":
        depth = h - np.abs(d).max(axis=1)
        return depth, lambda s: max(size - 2 * s, 0.0) ** 3
    if shape == "cylinder":
        k = "xyz".index(axis)
        radial = np.sqrt((d ** 2).sum(axis=1) - d[:, k] ** 2)
        depth = np.minimum(h - radial, h - np.abs(d[:, k]))
        return depth, lambda s: math.pi * max(h - s, 0.0) ** 2 * max(size - 2 * s, 0.0)
    if shape == "sphere":
        depth = h - np.sqrt((d ** 2).sum(axis=1))
        return depth, lambda s: 4.0 / 3.0 * math.pi * max(h - s, 0.0) ** 3
    raise ValueError(f"packing_statistics: shape {shape!r} is not box, cylinder or sphere")


def packing_statistics(spec, shape: str, size: float, r_max: float, axis: str = "z") -> dict:
    """The figures of the module docstring for a Specimen (positions, radii, bonds)."""
    x, r, b = spec.positions, spec.radii, spec.bonds
    n = len(r)
    sphere_vol = 4.0 / 3.0 * math.pi * r ** 3
    depth, volume_of = _depth_and_volume(x - x.mean(axis=0), shape, size, axis)
    vol = volume_of(0.0)
    layer = depth < 2.0 * r_max
    layer_vol = vol - volume_of(2.0 * r_max)
    per = np.bincount(b.ravel(), minlength=n) if len(b) else np.zeros(n, int)
    hist, _ = np.histogram(r / r_max, bins=RADIUS_BINS, range=(0.25, 1.0))
    out = {
        "n_particles": n,
        "mean_r_over_rmax": float(r.mean() / r_max),
        "solid_fraction": float(sphere_vol.sum() / vol),
        "coordination": float(2.0 * len(b) / max(n, 1)),
        "boundary_solid_fraction": float(sphere_vol[layer].sum() / layer_vol),
    }
    for k in range(4):
        out[f"share_{k}_bonds"] = float((per == k).mean())
    for k, h in enumerate(hist):
        out[f"radius_bin_{k}"] = float(h / max(n, 1))
    if len(b):
        v = x[b[:, 1]] - x[b[:, 0]]
        length = np.sqrt((v ** 2).sum(axis=1))
        for q in (10, 50, 90):
            out[f"bond_length_p{q}_rmax"] = float(np.percentile(length, q) / r_max)
        u = v / length[:, None]
        ev = np.linalg.eigvalsh(u.T @ u / len(u))
        out["fabric_anisotropy"] = float(ev[-1] - ev[0])
    return out
