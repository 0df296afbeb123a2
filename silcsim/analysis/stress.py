"""Average stress tensor per voxel (thesis Eq. 4.6, after Potyondy & Cundall 2004).

For a measurement region holding spheres s, each touched at contacts c by forces F^(c)
(the force acting ON sphere s at c), the average stress is

    sigma_ab = -(1 - phi) / (sum_s V_s) * sum_s sum_c  l_a^(c,s) F_b^(c)

with the branch vector l^(c,s) = x^(c) - x^(s) = |x^(c) - x^(s)| n^(c,s) from the sphere
centre to the contact point.  With phi the porosity of the region, (1 - phi)/sum V_s is
1/V_region, so sigma = -(1/V) sum l (x) F.

Sign convention: with the leading minus sign COMPRESSION IS POSITIVE (a sphere squeezed
by its neighbours feels forces pointing back at its centre, opposite to l, so l.F < 0).
Pass ``compression_positive=False`` for the tension-positive continuum convention.

Regions are cubic voxels of a regular grid whose lower corner is the lower corner of the
specimen's bounding box (min of x - r); a sphere belongs to the voxel holding its centre.
The tensor returned is the raw (possibly slightly asymmetric) sum; ``von_mises`` and
``principal_stresses`` use its symmetric part.  Units: N, mm -> N/mm^2 = MPa.
"""
from __future__ import annotations

import numpy as np

__all__ = ["voxel_grid", "voxel_stress", "von_mises", "principal_stresses"]


def _grid_index(x, origin, h):
    return np.floor((x - origin) / h).astype(np.int64)


def _compact(ijk):
    """Unique voxel triples -> (unique (V,3), inverse (N,))."""
    uniq, inv = np.unique(ijk, axis=0, return_inverse=True)
    return uniq, inv.ravel()


def voxel_grid(positions, radii, voxel_size_mm=None, spheres_per_voxel: int = 100):
    """Choose and apply the voxel grid.

    Returns ``(origin (3,), h, voxel_ijk (V,3), particle_voxel (N,))``: the grid origin,
    the voxel edge length, the integer indices of the occupied voxels and the occupied-
    voxel number of every particle.  Without ``voxel_size_mm`` the edge is tuned so that
    the count-weighted mean occupancy of the occupied voxels (the occupancy seen by an
    average sphere, little affected by part-empty voxels on the surface) is about
    ``spheres_per_voxel``.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).ravel()
    n = len(x)
    if n == 0:
        return np.zeros(3), float("nan"), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    origin = (x - r[:, None]).min(axis=0)
    top = (x + r[:, None]).max(axis=0)
    extent = float((top - origin).max())
    if voxel_size_mm is not None:
        h = float(voxel_size_mm)
        if not h > 0:
            raise ValueError(f"voxel_size_mm must be positive, got {voxel_size_mm}")
    else:
        target = max(int(spheres_per_voxel), 1)
        if n <= target:
            h = extent * (1.0 + 1e-9)
        else:
            # start from the solid volume per sphere at a typical packing fraction
            h = float(np.cbrt(target * np.mean(4.0 / 3.0 * np.pi * r**3) / 0.6))
            for _ in range(4):
                _, inv = _compact(_grid_index(x, origin, h))
                c = np.bincount(inv)
                seen = float(np.sum(c.astype(np.float64) ** 2) / n)
                h *= (target / seen) ** (1.0 / 3.0)
                h = min(h, extent * (1.0 + 1e-9))
    ijk, inv = _compact(_grid_index(x, origin, h))
    return origin, h, ijk, inv


def voxel_stress(positions, radii, pair_i, pair_j, force_on_i, contact_points=None,
                 voxel_size_mm=None, spheres_per_voxel: int = 100, porosity=None,
                 compression_positive: bool = True):
    """Average stress tensor of Eq. 4.6 in every occupied voxel.

    positions (N,3), radii (N,); ``pair_i``, ``pair_j`` (K,) the particles of each
    interaction (bonds and frictional contacts alike); ``force_on_i`` (K,3) the force the
    interaction exerts on particle i (particle j feels the opposite); ``contact_points``
    (K,3), by default the docs/model.md §3 point c = x_j + r_j/(r_i + r_j) (x_i - x_j).  An entry
    with ``pair_j < 0`` is a contact of particle i with an external body (rod, ball) and
    needs its contact point given.

    ``porosity=None`` uses each voxel's own porosity, i.e. divides by the voxel volume;
    a number uses that porosity for every voxel with the solid volume of the voxel's
    spheres, (1 - phi)/sum V_s, which does not dilute part-empty surface voxels.

    Returns ``(voxel_centres (V,3), stress (V,3,3), counts (V,))`` for the V voxels that
    hold at least one sphere centre.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).ravel()
    i = np.asarray(pair_i, dtype=np.int64).ravel()
    j = np.asarray(pair_j, dtype=np.int64).ravel()
    f = np.asarray(force_on_i, dtype=np.float64).reshape(-1, 3)
    if not (len(i) == len(j) == len(f)):
        raise ValueError("pair_i, pair_j and force_on_i differ in length")
    origin, h, ijk, pvox = voxel_grid(x, r, voxel_size_mm, spheres_per_voxel)
    nv = len(ijk)
    centres = origin + (ijk + 0.5) * h
    counts = np.bincount(pvox, minlength=nv).astype(np.int64)
    if nv == 0:
        return centres, np.zeros((0, 3, 3)), counts

    ext = j < 0
    if contact_points is None:
        if ext.any():
            raise ValueError("external contacts (pair_j < 0) need contact_points")
        rs = r[i] + r[j]
        c = x[j] + (r[j] / rs)[:, None] * (x[i] - x[j])
    else:
        c = np.asarray(contact_points, dtype=np.float64).reshape(-1, 3)
        if len(c) != len(i):
            raise ValueError("contact_points and pair_i differ in length")

    inner = ~ext
    sph = np.concatenate([i, j[inner]])
    branch = np.concatenate([c - x[i], c[inner] - x[j[inner]]])
    force = np.concatenate([f, -f[inner]])
    vox = pvox[sph]
    lf = branch[:, :, None] * force[:, None, :]  # l_a F_b
    s = np.empty((nv, 3, 3))
    for a in range(3):
        for b in range(3):
            s[:, a, b] = np.bincount(vox, weights=lf[:, a, b], minlength=nv)

    if porosity is None:
        scale = np.full(nv, 1.0 / h**3)
    else:
        phi = float(porosity)
        vs = np.bincount(pvox, weights=4.0 / 3.0 * np.pi * r**3, minlength=nv)
        scale = (1.0 - phi) / vs
    s *= scale[:, None, None]
    if compression_positive:
        s = -s
    return centres, s, counts


def _sym(stress):
    s = np.asarray(stress, dtype=np.float64)
    return 0.5 * (s + np.swapaxes(s, -1, -2))


def principal_stresses(stress):
    """Principal stresses (eigenvalues of the symmetric part), descending, shape (..., 3)."""
    w = np.linalg.eigvalsh(_sym(stress))
    return w[..., ::-1]


def von_mises(stress):
    """Von Mises equivalent stress of (..., 3, 3) tensors (symmetric part), shape (...)."""
    s = _sym(stress)
    sxx, syy, szz = s[..., 0, 0], s[..., 1, 1], s[..., 2, 2]
    sxy, syz, szx = s[..., 0, 1], s[..., 1, 2], s[..., 2, 0]
    return np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2)
                   + 3.0 * (sxy**2 + syz**2 + szx**2))
