"""Voxel stress tensor of Eq. 4.6 on a loaded simple cubic lattice (silcsim.analysis.stress)."""
import numpy as np
import pytest

from silcsim.analysis import principal_stresses, von_mises, voxel_grid, voxel_stress

R = 0.5  # sphere radius, lattice spacing 2R
NL = 10  # spheres per edge
F = 3.0  # N carried by every vertical contact (compression)


def loaded_lattice(axis=1):
    g = np.arange(NL) * 2 * R
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    x = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    idx = np.arange(NL**3).reshape(NL, NL, NL)
    r = np.full(len(x), R)
    pi, pj, f = [], [], []
    for ax in range(3):
        a = np.moveaxis(idx, ax, 0)
        lo, hi = a[:-1].ravel(), a[1:].ravel()
        pi.append(lo)
        pj.append(hi)
        force = np.zeros((lo.size, 3))
        if ax == axis:
            force[:, ax] = -F  # j pushes i away: compression
        f.append(force)
    # platens on the two faces normal to the load axis (external contacts, j = -1)
    e = np.zeros(3)
    e[axis] = 1.0
    a = np.moveaxis(idx, axis, 0)
    bottom, top = a[0].ravel(), a[-1].ravel()
    pi += [bottom, top]
    pj += [np.full(bottom.size, -1), np.full(top.size, -1)]
    f += [np.tile(F * e, (bottom.size, 1)), np.tile(-F * e, (top.size, 1))]
    pi, pj, f = np.concatenate(pi), np.concatenate(pj), np.concatenate(f)
    c = np.empty((len(pi), 3))
    inner = pj >= 0
    c[inner] = 0.5 * (x[pi[inner]] + x[pj[inner]])
    ext = ~inner
    sgn = np.where(np.isin(pi[ext], bottom), -1.0, 1.0)
    c[ext] = x[pi[ext]] + sgn[:, None] * R * e
    return x, r, pi, pj, f, c


def test_uniaxial_lattice_gives_analytic_stress():
    x, r, pi, pj, f, c = loaded_lattice(axis=1)
    sigma = F / (2 * R) ** 2  # force per chain over the cross-section of one chain
    cen, s, cnt = voxel_stress(x, r, pi, pj, f, c, voxel_size_mm=10 * R)  # 5^3 spheres each
    assert len(cen) == 8 and np.all(cnt == 125)
    expect = np.zeros((3, 3))
    expect[1, 1] = sigma
    for k in range(len(cen)):
        assert s[k] == pytest.approx(expect, abs=1e-12)  # compression positive
    assert von_mises(s) == pytest.approx(np.full(8, sigma))
    assert principal_stresses(s)[0] == pytest.approx([sigma, 0, 0], abs=1e-12)
    # tension-positive convention flips the sign
    _, s2, _ = voxel_stress(x, r, pi, pj, f, c, voxel_size_mm=10 * R, compression_positive=False)
    assert s2[:, 1, 1] == pytest.approx(np.full(8, -sigma))


def test_default_voxels_hold_about_100_spheres_and_porosity_option():
    x, r, pi, pj, f, c = loaded_lattice(axis=0)
    sigma = F / (2 * R) ** 2
    origin, h, ijk, pv = voxel_grid(x, r)
    cnt = np.bincount(pv)
    assert 50 <= np.sum(cnt**2) / cnt.sum() <= 200
    # with the lattice's porosity given, every voxel (whole or cut) is exact
    phi = 1 - np.pi / 6
    cen, s, cnt = voxel_stress(x, r, pi, pj, f, c, porosity=phi)
    assert cnt.sum() == len(x)
    assert s[:, 0, 0] == pytest.approx(np.full(len(cen), sigma), rel=1e-12)
    assert np.abs(s[:, 1:, 1:]).max() < 1e-12


def test_default_contact_points_and_external_check():
    x, r, pi, pj, f, c = loaded_lattice()
    inner = pj >= 0
    a = voxel_stress(x, r, pi[inner], pj[inner], f[inner], None, voxel_size_mm=10 * R)
    b = voxel_stress(x, r, pi[inner], pj[inner], f[inner], c[inner], voxel_size_mm=10 * R)
    assert np.allclose(a[1], b[1])
    with pytest.raises(ValueError):
        voxel_stress(x, r, pi, pj, f, None)
    cen, s, cnt = voxel_stress(np.zeros((0, 3)), [], [], [], np.zeros((0, 3)))
    assert s.shape == (0, 3, 3)


def test_invariants():
    hyd = np.eye(3) * 5.0
    assert von_mises(hyd) == pytest.approx(0.0)
    shear = np.zeros((3, 3))
    shear[0, 1] = shear[1, 0] = 2.0
    assert von_mises(shear) == pytest.approx(2.0 * np.sqrt(3))
    assert principal_stresses(shear) == pytest.approx([2.0, 0.0, -2.0])
    rot = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    t = rot @ np.diag([3.0, 1.0, -2.0]) @ rot.T
    assert principal_stresses(t) == pytest.approx([3.0, 1.0, -2.0])
    assert principal_stresses(np.stack([t, hyd])).shape == (2, 3)
