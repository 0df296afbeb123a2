"""Fragments, size distributions and fracture surface area (docs/model.md §8-9, thesis 7.1).

A fragment is a connected component of the graph whose vertices are the particles and
whose edges are the intact bonds; a particle with no intact bond is a fragment of its own.
Units: mm, g, g/mm^3.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = [
    "THESIS_SIEVES_MM",
    "fragment_labels",
    "fragments",
    "sieve_distribution",
    "major_fragments",
    "largest_fragment_fraction",
    "fragment_summary",
    "broken_bond_radii",
    "new_fracture_surface_area",
    "equivalent_diameter",
]

# The sieve series of the thesis (mm), 0.106 ... 125 (thesis-data.yaml: sieve_series_mm).
THESIS_SIEVES_MM = np.array([
    0.106, 0.125, 0.150, 0.180, 0.212, 0.250, 0.300, 0.355, 0.425, 0.500,
    0.600, 0.710, 0.850, 1.00, 1.18, 1.40, 1.70, 2.00, 2.36, 2.80, 3.35, 4.0, 4.75, 5.6,
    6.7, 8.0, 9.5, 11.2, 13.2, 16.0, 19.0, 22.4, 26.5, 31.5, 37.5, 45.0, 53.0, 63.0, 75.0,
    90.0, 106.0, 125.0,
])
THESIS_SIEVES_MM.setflags(write=False)


def _bonds_alive(bonds, alive):
    b = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    if alive is None:
        a = np.ones(len(b), dtype=bool)
    else:
        a = np.asarray(alive, dtype=bool).ravel()
        if a.size != len(b):
            raise ValueError(f"alive has {a.size} entries for {len(b)} bonds")
    return b, a


def fragment_labels(n_particles: int, bonds, alive=None, weights=None) -> np.ndarray:
    """Fragment id of every particle: connected components of the intact-bond graph.

    Ids are 0..K-1 ordered by descending fragment weight (``weights`` per particle, e.g.
    masses; particle count when omitted); ties go to the fragment holding the lowest
    particle index, so labelling is deterministic.
    """
    n = int(n_particles)
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    b, a = _bonds_alive(bonds, alive)
    b = b[a]
    if b.size and (b.min() < 0 or b.max() >= n):
        raise ValueError("bond index out of range")
    g = coo_matrix((np.ones(len(b), dtype=np.int8), (b[:, 0], b[:, 1])), shape=(n, n))
    k, raw = connected_components(g, directed=False)
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    total = np.bincount(raw, weights=w, minlength=k)
    first = np.full(k, n, dtype=np.int64)
    np.minimum.at(first, raw, np.arange(n))
    order = np.lexsort((first, -total))  # primary: weight desc, then lowest index
    rank = np.empty(k, dtype=np.int64)
    rank[order] = np.arange(k)
    return rank[raw]


def equivalent_diameter(volume_mm3):
    """Diameter of the sphere with the given volume: (6 V / pi)^(1/3)."""
    return np.cbrt(6.0 * np.asarray(volume_mm3, dtype=np.float64) / np.pi)


def fragments(n_particles: int, bonds, alive, radii, density, positions=None):
    """Per-fragment table and the particle labels.

    Returns ``(df, labels)``; ``df`` has one row per fragment, sorted by mass descending:
    ``fragment_id, n_particles, mass_g, volume_mm3, equivalent_diameter_mm`` (sphere of the
    same solid volume), ``centroid_x_mm, centroid_y_mm, centroid_z_mm`` (mass-weighted;
    NaN when ``positions`` is not given).  ``density`` is a scalar or one value per
    particle (g/mm^3).  ``labels[i]`` is the ``fragment_id`` of particle i.
    """
    n = int(n_particles)
    r = np.asarray(radii, dtype=np.float64).ravel()
    if r.size != n:
        raise ValueError(f"radii has {r.size} entries for {n} particles")
    vol = 4.0 / 3.0 * np.pi * r**3
    rho = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,))
    mass = rho * vol
    labels = fragment_labels(n, bonds, alive, weights=mass)
    k = int(labels.max()) + 1 if n else 0
    cnt = np.bincount(labels, minlength=k)
    m = np.bincount(labels, weights=mass, minlength=k)
    v = np.bincount(labels, weights=vol, minlength=k)
    cols = {
        "fragment_id": np.arange(k, dtype=np.int64),
        "n_particles": cnt.astype(np.int64),
        "mass_g": m,
        "volume_mm3": v,
        "equivalent_diameter_mm": equivalent_diameter(v),
    }
    if positions is not None and n:
        x = np.asarray(positions, dtype=np.float64).reshape(n, 3)
        with np.errstate(invalid="ignore", divide="ignore"):
            for c, name in enumerate("xyz"):
                cols[f"centroid_{name}_mm"] = np.bincount(
                    labels, weights=mass * x[:, c], minlength=k) / m
    else:
        for name in "xyz":
            cols[f"centroid_{name}_mm"] = np.full(k, np.nan)
    return pd.DataFrame(cols), labels


def sieve_distribution(diameters_mm, masses_g, sieves=THESIS_SIEVES_MM) -> pd.DataFrame:
    """Cumulative mass percentage passing each sieve.

    A fragment passes a sieve when its equivalent diameter is strictly smaller than the
    aperture.  Returns ``DataFrame(sieve_mm, pct_passing)`` in ascending sieve order;
    percentages are NaN when the total mass is zero.
    """
    d = np.asarray(diameters_mm, dtype=np.float64).ravel()
    m = np.asarray(masses_g, dtype=np.float64).ravel()
    if d.size != m.size:
        raise ValueError("diameters and masses differ in length")
    s = np.sort(np.asarray(sieves, dtype=np.float64).ravel())
    total = float(m.sum())
    order = np.argsort(d, kind="stable")
    d_sorted = d[order]
    cum = np.concatenate([[0.0], np.cumsum(m[order])])
    passing = cum[np.searchsorted(d_sorted, s, side="left")]
    pct = 100.0 * passing / total if total > 0 else np.full(s.size, np.nan)
    return pd.DataFrame({"sieve_mm": s, "pct_passing": pct})


def major_fragments(masses_g, fraction: float = 0.1) -> int:
    """Number of fragments whose mass is at least ``fraction`` of the total mass."""
    m = np.asarray(masses_g, dtype=np.float64).ravel()
    total = m.sum()
    if m.size == 0 or not total > 0:
        return 0
    return int(np.count_nonzero(m >= fraction * total))


def largest_fragment_fraction(masses_g) -> float:
    """Mass of the largest fragment over the total mass (NaN if there is no mass)."""
    m = np.asarray(masses_g, dtype=np.float64).ravel()
    total = m.sum()
    if m.size == 0 or not total > 0:
        return float("nan")
    return float(m.max() / total)


def fragment_summary(fragments_df: pd.DataFrame, fraction: float = 0.1) -> dict:
    """Scalar fragment measures for a summary row, from the table of ``fragments``."""
    m = fragments_df["mass_g"].to_numpy() if len(fragments_df) else np.zeros(0)
    multi = fragments_df["n_particles"].to_numpy() > 1 if len(fragments_df) else np.zeros(0, bool)
    return {
        "n_fragments": int(len(m)),
        "n_fragments_multi_particle": int(np.count_nonzero(multi)),
        "n_major_fragments": major_fragments(m, fraction),
        "major_fragment_fraction": float(fraction),
        "largest_fragment_mass_fraction": largest_fragment_fraction(m),
    }


def broken_bond_radii(bonds, alive, radii):
    """Radii (r1, r2) of the two particles of every broken bond (``alive`` False)."""
    b, a = _bonds_alive(bonds, alive)
    r = np.asarray(radii, dtype=np.float64).ravel()
    bb = b[~a]
    return r[bb[:, 0]], r[bb[:, 1]]


def new_fracture_surface_area(fsa_mm2: float, r1, r2) -> float:
    """Eq. 7.3: NFSA = FSA + sum over broken bonds of pi ((r1 + r2)/2)^2 (mm^2).

    ``r1``, ``r2`` are the radii of the particle pairs whose bonds broke during the
    impact (bonds cut by pre-existing cracks are already in ``fsa_mm2``).
    """
    r1 = np.asarray(r1, dtype=np.float64).ravel()
    r2 = np.asarray(r2, dtype=np.float64).ravel()
    fsa = 0.0 if fsa_mm2 is None else float(fsa_mm2)
    return float(fsa + np.sum(np.pi * (0.5 * (r1 + r2)) ** 2))
