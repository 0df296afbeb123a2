"""Bonds between touching spheres and the rod-band tag (docs/model.md §5, §8)."""
from __future__ import annotations

import numpy as np

from ..engine.neighbours import pairs_within_gap
from .model import TAG_ROD, Specimen

#: GenGeo's generateBonds tolerance (mm) used for the ESyS reference specimens
BOND_TOLERANCE = 1e-5


def find_bonds(positions, radii, tolerance: float = BOND_TOLERANCE) -> np.ndarray:
    """All pairs (i, j), i < j, whose gap |xi - xj| - (ri + rj) is below `tolerance` (mm).

    Returns an (M, 2) int64 array sorted by (i, j).  The engine's cell-grid search, O(N).
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    rad = np.ascontiguousarray(radii, dtype=np.float64).ravel()
    if len(rad) != len(pos):
        raise ValueError("positions and radii differ in length")
    return pairs_within_gap(pos, rad, float(tolerance))


def tag_rod_band(spec: Specimen, distance: float) -> Specimen:
    """A copy of `spec` with ESyS rod-band tags: tag 2 (TAG_ROD) for every particle whose
    SURFACE lies within `distance` (mm) of the rod plane y = 0 (|y| - r < distance), as
    GenGeo's tagParticlesAlongPlane does; all other particles get tag 1."""
    out = spec.copy()
    y = out.positions[:, 1]
    near = np.abs(y) - out.radii < float(distance)
    out.tags = np.where(near, TAG_ROD, 1).astype(np.int32)
    out.meta["n_rod_tagged"] = int(near.sum())
    out.meta["rod_tag_distance_mm"] = float(distance)
    return out


def gaps(spec: Specimen) -> np.ndarray:
    """Gap d - (r1 + r2) of every bond (mm)."""
    b = spec.bonds
    d = np.linalg.norm(spec.positions[b[:, 0]] - spec.positions[b[:, 1]], axis=1)
    return d - spec.radii[b[:, 0]] - spec.radii[b[:, 1]]


def min_gap(positions, radii) -> float:
    """Smallest gap between any two spheres (negative = overlap); inf if none are near."""
    pos = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    rad = np.ascontiguousarray(radii, dtype=np.float64).ravel()
    pairs = pairs_within_gap(pos, rad, 0.1 * float(rad.min()) if len(rad) else 0.0)
    if len(pairs) == 0:
        return float("inf")
    d = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    return float(np.min(d - rad[pairs[:, 0]] - rad[pairs[:, 1]]))
