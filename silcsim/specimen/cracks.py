"""Pre-existing cracks by the micro-crack method (thesis 7.1; docs/model.md §8)."""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from . import _kernels as K
from .model import Specimen
from .shapes import shape_from_meta


def _check(count, side_min, side_max):
    try:
        n = int(count)
    except (TypeError, ValueError):
        raise ConfigError(f"specimen.cracks.count: expected a whole number, got {count!r}") \
            from None
    if n != float(count) or n < 0:
        raise ConfigError(f"specimen.cracks.count: must be a whole number >= 0, got {count!r}")
    lo, hi = float(side_min), float(side_max)
    if not (np.isfinite(lo) and lo > 0):
        raise ConfigError(f"specimen.cracks.side_min: must be a positive length, got {side_min!r}")
    if not (np.isfinite(hi) and hi >= lo):
        raise ConfigError(f"specimen.cracks.side_max: must be >= side_min ({lo:g} mm), "
                          f"got {side_max!r}")
    return n, lo, hi


def _points_inside(spec: Specimen, rng, n: int) -> np.ndarray:
    """n points uniform inside the specimen: its recorded shape, else the hull of the
    particle centres."""
    shape = shape_from_meta(spec.meta)
    if shape is not None:
        lo, hi = shape.bounds()
        inside = shape.contains_points
    else:
        from scipy.spatial import ConvexHull

        eq = ConvexHull(spec.positions).equations       # a.x + b <= 0 inside
        lo, hi = spec.positions.min(axis=0), spec.positions.max(axis=0)

        def inside(p):
            return np.all(p @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)
    out = np.empty((0, 3))
    while len(out) < n:
        m = max(2 * (n - len(out)), 16)
        p = lo + (hi - lo) * rng.random((m, 3))
        out = np.vstack([out, p[inside(p)]])
    return out[:n]


def random_cracks(spec: Specimen, count: int, side_min: float, side_max: float, rng):
    """Centres (uniform inside), unit normals (isotropic), in-plane axes u, v and sides."""
    centres = _points_inside(spec, rng, count)
    sides = rng.uniform(side_min, side_max, count)
    # isotropic normal: uniform cos(theta) and azimuth
    cz = rng.uniform(-1.0, 1.0, count)
    ph = rng.uniform(0.0, 2 * np.pi, count)
    s = np.sqrt(1 - cz**2)
    normals = np.stack([s * np.cos(ph), s * np.sin(ph), cz], axis=1)
    # any vector perpendicular to n, then a random spin of the square about n
    ref = np.where(np.abs(normals[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    a = np.cross(normals, ref)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(normals, a)
    spin = rng.uniform(0.0, 2 * np.pi, count)[:, None]
    u = np.cos(spin) * a + np.sin(spin) * b
    v = np.cross(normals, u)
    return centres, normals, u, v, sides


def bonds_crossing(positions, bonds, centres, normals, u, v, sides) -> np.ndarray:
    """Boolean mask of the bonds whose centre-to-centre segment crosses a crack square."""
    f = np.ascontiguousarray
    return K.crack_cut(f(positions, dtype=np.float64), f(bonds, dtype=np.int64),
                       f(centres, dtype=np.float64).reshape(-1, 3),
                       f(normals, dtype=np.float64).reshape(-1, 3),
                       f(u, dtype=np.float64).reshape(-1, 3), f(v, dtype=np.float64).reshape(-1, 3),
                       f(np.asarray(sides, dtype=np.float64).ravel() / 2))


def remove_bonds(spec: Specimen, mask: np.ndarray) -> Specimen:
    """A copy of spec without the bonds where mask is True."""
    out = spec.copy()
    keep = ~np.asarray(mask, dtype=bool)
    out.bonds = out.bonds[keep]
    out.bond_tags = out.bond_tags[keep]
    out.bond_material = out.bond_material[keep]
    return out


def add_cracks(spec: Specimen, count: int, side_min: float = 1.0, side_max: float = 1.8,
               seed: int | np.random.Generator | None = 0) -> Specimen:
    """Insert `count` random square cracks and remove every bond crossing one of them.

    Side uniform in [side_min, side_max] (mm), centre uniform inside the specimen, random
    orientation.  Returns a new Specimen; meta gains n_cracks, damage_pct (Eq. 7.1,
    Da = (N_BH - N_BP)/N_BH*100 with N_BH the bonds of the uncracked specimen), fsa_mm2
    (Eq. 7.2, ((Lmin + Lmax)/2)^2 * N), n_bonds_homogeneous, n_bonds_cut and the crack
    geometry (crack_planes: [cx, cy, cz, nx, ny, nz, ux, uy, uz, side] per crack).
    Repeated calls accumulate.
    """
    n, lo, hi = _check(count, side_min, side_max)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n_bh = int(spec.meta.get("n_bonds_homogeneous", spec.n_bonds))
    if n == 0:
        out = spec.copy()
        cut = np.zeros(spec.n_bonds, dtype=bool)
        planes = []
    else:
        centres, normals, u, v, sides = random_cracks(spec, n, lo, hi, rng)
        cut = bonds_crossing(spec.positions, spec.bonds, centres, normals, u, v, sides)
        out = remove_bonds(spec, cut)
        planes = np.column_stack([centres, normals, u, sides]).tolist()
    m = out.meta
    m["n_bonds_homogeneous"] = n_bh
    m["n_cracks"] = int(m.get("n_cracks", 0)) + n
    m["n_bonds_cut"] = int(m.get("n_bonds_cut", 0)) + int(cut.sum())
    m["damage_pct"] = (n_bh - out.n_bonds) / n_bh * 100.0 if n_bh else 0.0
    m["fsa_mm2"] = float(m.get("fsa_mm2", 0.0)) + ((lo + hi) / 2) ** 2 * n
    m["crack_side_min_mm"] = lo
    m["crack_side_max_mm"] = hi
    m["crack_planes"] = list(m.get("crack_planes", [])) + planes
    return out
