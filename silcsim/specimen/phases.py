"""Two mineral phases by seed grains (thesis 7.2; docs/model.md §8)."""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .model import BOND_INTERFACE, BOND_STRONG, BOND_WEAK, Specimen


def _check(grade, grains, weak_factor):
    try:
        g = float(grade)
    except (TypeError, ValueError):
        raise ConfigError(f"specimen.phases.grade: expected a number in 0..1, got {grade!r}") \
            from None
    if not (0.0 <= g <= 1.0):
        raise ConfigError(f"specimen.phases.grade: must be a volume fraction between 0 and 1 "
                          f"(e.g. 0.25 for 25 %), got {grade!r}")
    try:
        k = int(grains)
    except (TypeError, ValueError):
        raise ConfigError(f"specimen.phases.grains: expected a whole number, got {grains!r}") \
            from None
    if k < 1 or k != float(grains):
        raise ConfigError(f"specimen.phases.grains: must be a whole number >= 1, got {grains!r}")
    if weak_factor is not None:
        w = float(weak_factor)
        if not (np.isfinite(w) and w > 0):
            raise ConfigError(f"specimen.phases.weak_factor: must be > 0, got {weak_factor!r}")
    return g, k


def grow_grains(spec: Specimen, seeds: np.ndarray, max_rounds: int = 100) -> np.ndarray:
    """Grain id (index into seeds) of every particle: its nearest seed in space (the
    seeds' Voronoi cells), then made contiguous through the bonds.

    A Voronoi cell cut by the packing can leave a few particles whose bonds to their
    own grain all lead elsewhere.  Every such piece (a connected part of the
    intra-grain bond graph that does not hold the grain's seed) joins the neighbouring
    grain it shares most bonds with, until every grain is one bonded piece around its
    seed.  Particles without any bond keep their nearest seed.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = spec.n_particles
    seeds = np.asarray(seeds, dtype=np.int64)
    _, grain = cKDTree(spec.positions[seeds]).query(spec.positions)
    grain = grain.astype(np.int64)
    grain[seeds] = np.arange(len(seeds))
    b = spec.bonds
    if len(b) == 0:
        return grain
    for _ in range(max_rounds):
        same = grain[b[:, 0]] == grain[b[:, 1]]
        bb = b[same]
        g = coo_matrix((np.ones(len(bb)), (bb[:, 0], bb[:, 1])), shape=(n, n))
        _, label = connected_components(g, directed=False)
        anchored = np.zeros(label.max() + 1, dtype=bool)
        anchored[label[seeds]] = True
        # votes of orphan pieces for the grains across their bonds
        cross = b[~same]
        li, lj = label[cross[:, 0]], label[cross[:, 1]]
        gi, gj = grain[cross[:, 0]], grain[cross[:, 1]]
        piece = np.concatenate([li[~anchored[li]], lj[~anchored[lj]]])
        target = np.concatenate([gj[~anchored[li]], gi[~anchored[lj]]])
        if len(piece) == 0:
            break
        keys, counts = np.unique(np.stack([piece, target], axis=1), axis=0, return_counts=True)
        # per piece, the target with most bonds (ties: lowest grain id)
        order = np.lexsort((keys[:, 1], -counts, keys[:, 0]))
        keys = keys[order]
        first = np.ones(len(keys), dtype=bool)
        first[1:] = keys[1:, 0] != keys[:-1, 0]
        new_grain = np.full(label.max() + 1, -1, dtype=np.int64)
        new_grain[keys[first, 0]] = keys[first, 1]
        move = new_grain[label] >= 0
        grain[move] = new_grain[label[move]]
    return grain


def pick_grains(volumes: np.ndarray, target: float, rng) -> np.ndarray:
    """Boolean mask of grains whose total volume is as close as possible to target:
    first fit in random order (skip grains that would overshoot), then the single best
    remaining grain if it brings the total closer."""
    k = len(volumes)
    chosen = np.zeros(k, dtype=bool)
    acc = 0.0
    slack = 1e-12 * float(volumes.sum())
    for gi in rng.permutation(k):
        if acc + volumes[gi] <= target + slack:
            chosen[gi] = True
            acc += volumes[gi]
    rest = np.flatnonzero(~chosen)
    if len(rest) and target - acc > slack:
        best = rest[np.argmin(np.abs(acc + volumes[rest] - target))]
        if abs(acc + volumes[best] - target) < abs(acc - target):
            chosen[best] = True
    return chosen


def assign_phases(spec: Specimen, grade: float, grains: int = 300,
                  seed: int | np.random.Generator | None = 0,
                  weak_factor: float | None = None) -> Specimen:
    """Split the specimen into a strong (gangue, phase 0) and a weak (valuable, phase 1)
    phase made of whole grains, with the weak share of the particle volume close to
    `grade` (0..1).

    K = min(grains, N) random seed particles; every particle joins a seed's grain
    (`grow_grains`); grains are assigned to the weak phase (`pick_grains`).  Bond
    materials: BOND_WEAK (1) inside the weak phase, BOND_INTERFACE (2) across the
    boundary, BOND_STRONG (0) elsewhere; bond_tags become material + 1 so a written .geo
    keeps the three bond families apart.  meta: grade, grade_achieved (by volume),
    n_grains, n_weak_grains, grain_seeds (particle index of each grain's seed),
    weak_factor (if given).
    """
    g, k = _check(grade, grains, weak_factor)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    out = spec.copy()
    n = out.n_particles
    k = min(k, n)
    seeds = np.sort(rng.choice(n, size=k, replace=False))
    grain = grow_grains(out, seeds)
    pvol = 4.0 / 3.0 * np.pi * out.radii**3
    gvol = np.bincount(grain, weights=pvol, minlength=k)
    total = float(pvol.sum())
    weak_grain = pick_grains(gvol, g * total, rng)
    phase = weak_grain[grain].astype(np.int8)
    out.grain = grain.astype(np.int32)
    out.phase = phase
    b = out.bonds
    nweak = phase[b[:, 0]].astype(np.int32) + phase[b[:, 1]]
    out.bond_material = np.select([nweak == 2, nweak == 1], [BOND_WEAK, BOND_INTERFACE],
                                  BOND_STRONG).astype(np.int32)
    out.bond_tags = (out.bond_material + 1).astype(np.int32)
    m = out.meta
    m["grade"] = g
    m["grade_achieved"] = float(pvol[phase == 1].sum() / total) if total else 0.0
    m["n_grains"] = int(k)
    m["n_weak_grains"] = int(weak_grain.sum())
    m["grain_seeds"] = seeds.tolist()
    if weak_factor is not None:
        m["weak_factor"] = float(weak_factor)
    return out
