"""Pre-existing cracks (thesis 7.1) and mineral phases (thesis 7.2) of silcsim.specimen."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from silcsim.errors import SilcsimError
from silcsim.specimen import (
    BOND_INTERFACE,
    BOND_STRONG,
    BOND_WEAK,
    Specimen,
    add_cracks,
    assign_phases,
    bonds_crossing,
    build_specimen,
    find_bonds,
)


@pytest.fixture(scope="module")
def cyl():
    return build_specimen({"shape": "cylinder", "diameter": 10, "length": 10, "axis": "z",
                           "resolution": 0.064, "seed": 2})


def lattice(n=6):
    """Simple cubic lattice of touching unit spheres (radius 0.5) with its bonds."""
    g = np.arange(n, dtype=float)
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rad = np.full(len(pos), 0.5)
    return Specimen(pos, rad, bonds=find_bonds(pos, rad, 1e-5))


def crosses_brute(pos, bonds, c, n, u, v, side):
    """Independent segment / square test, one bond at a time."""
    out = np.zeros(len(bonds), dtype=bool)
    for k, (i, j) in enumerate(bonds):
        a, b = pos[i], pos[j]
        sa, sb = (a - c) @ n, (b - c) @ n
        if sa * sb > 0 or sa == sb:
            continue
        t = sa / (sa - sb)
        q = a + t * (b - a) - c
        out[k] = abs(q @ u) <= side / 2 and abs(q @ v) <= side / 2
    return out


# ---------------------------------------------------------------------------- cracks

def test_single_known_crack_cuts_exactly_the_crossing_bonds():
    s = lattice(6)
    assert s.n_bonds == 3 * 6 * 6 * 5
    # plane x = 2.5 between the lattice columns x = 2 and 3; the square spans y, z in
    # [1.4, 3.6] -> the x-bonds on the lines y, z in {2, 3}: exactly 4
    c = np.array([[2.5, 2.5, 2.5]])
    cut = bonds_crossing(s.positions, s.bonds, c, [[1, 0, 0]], [[0, 1, 0]], [[0, 0, 1]], [2.2])
    p = s.positions
    expect = ((p[s.bonds[:, 0], 0] == 2) & (p[s.bonds[:, 1], 0] == 3)
              & np.isin(p[s.bonds[:, 0], 1], [2, 3]) & np.isin(p[s.bonds[:, 0], 2], [2, 3]))
    assert cut.sum() == 4 and np.array_equal(cut, expect)
    # the same square tilted 30 degrees about y, and a larger one
    th = np.radians(30)
    n = np.array([[np.cos(th), 0, np.sin(th)]])
    u = np.array([[0.0, 1, 0]])
    v = np.cross(n, u)
    for side in (2.2, 4.0):
        got = bonds_crossing(s.positions, s.bonds, c, n, u, v, [side])
        ref = crosses_brute(s.positions, s.bonds, c[0], n[0], u[0], v[0], side)
        assert np.array_equal(got, ref) and got.sum() > 4


def test_add_cracks_removes_only_crossing_bonds_and_reports_da_fsa(cyl):
    out = add_cracks(cyl, 25, 1.0, 1.8, seed=5)
    planes = np.array(out.meta["crack_planes"])
    assert planes.shape == (25, 10)
    centres, normals, u, side = planes[:, 0:3], planes[:, 3:6], planes[:, 6:9], planes[:, 9]
    v = np.cross(normals, u)
    assert np.all((side >= 1.0) & (side <= 1.8))
    assert np.allclose(np.linalg.norm(normals, axis=1), 1) and np.allclose((normals * u).sum(1), 0)
    crossing = np.zeros(cyl.n_bonds, dtype=bool)
    for k in range(25):
        crossing |= crosses_brute(cyl.positions, cyl.bonds, centres[k], normals[k], u[k], v[k],
                                  side[k])
    kept = {tuple(b) for b in out.bonds.tolist()}
    orig = [tuple(b) for b in cyl.bonds.tolist()]
    removed = np.array([b not in kept for b in orig])
    assert np.array_equal(removed, crossing)
    assert out.n_bonds == cyl.n_bonds - crossing.sum()
    assert len(out.bond_tags) == len(out.bond_material) == out.n_bonds
    m = out.meta
    assert m["n_cracks"] == 25
    assert m["damage_pct"] == pytest.approx((cyl.n_bonds - out.n_bonds) / cyl.n_bonds * 100)
    assert m["fsa_mm2"] == pytest.approx(((1.0 + 1.8) / 2) ** 2 * 25)
    # centres inside the specimen's cylinder
    r = np.hypot(centres[:, 0], centres[:, 1] - 5.0)
    assert np.all(r <= 5.0 + 1e-9) and np.all(np.abs(centres[:, 2]) <= 5.0)
    # a second batch accumulates against the uncracked bond count
    more = add_cracks(out, 5, 1.0, 1.8, seed=6)
    assert more.meta["n_cracks"] == 30
    assert more.meta["fsa_mm2"] == pytest.approx(1.96 * 30)
    assert more.meta["damage_pct"] == pytest.approx(
        (cyl.n_bonds - more.n_bonds) / cyl.n_bonds * 100)
    assert cyl.n_bonds == len(cyl.bonds)                 # input untouched


def test_crack_levels_of_the_thesis(cyl):
    """Thesis Table 7.1: 30/90/180/300 cracks -> FSA 59/176/353/588 mm^2 (Da ~2/4/7/11 %;
    reported, not tuned: see the report).  Da must grow with the crack count."""
    da = []
    for n, fsa in ((30, 59), (90, 176), (180, 353), (300, 588)):
        out = add_cracks(cyl, n, 1.0, 1.8, seed=n)
        assert out.meta["fsa_mm2"] == pytest.approx(fsa, abs=0.5)
        da.append(out.meta["damage_pct"])
    assert all(a < b for a, b in zip(da, da[1:]))
    assert 0.5 < da[0] < 10 and da[-1] < 40


def test_cracks_on_a_geo_specimen_without_shape(tmp_path, cyl):
    from silcsim.specimen import read_geo, write_geo

    p = tmp_path / "c.geo"
    write_geo(cyl, p)
    g = read_geo(p)
    out = add_cracks(g, 10, 1.0, 1.8, seed=1)
    assert 0 < out.meta["damage_pct"] < 5


@pytest.mark.parametrize("args", [(-1, 1.0, 1.8), (3, 0.0, 1.8), (3, 2.0, 1.0), (2.5, 1, 2)])
def test_bad_crack_input(cyl, args):
    with pytest.raises(SilcsimError, match=r"^specimen\.cracks"):
        add_cracks(cyl, *args)


# ---------------------------------------------------------------------------- phases

def grains_contiguous(spec: Specimen) -> bool:
    """Every grain's particles form one connected piece of the intra-grain bond graph
    (particles without any bond are left out)."""
    b = spec.bonds
    same = spec.grain[b[:, 0]] == spec.grain[b[:, 1]]
    bb = b[same]
    n = spec.n_particles
    g = coo_matrix((np.ones(len(bb)), (bb[:, 0], bb[:, 1])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    bonded = np.bincount(b.ravel(), minlength=n) > 0
    pieces = {(spec.grain[i], label[i]) for i in np.flatnonzero(bonded)}
    return len(pieces) == len({spec.grain[i] for i in np.flatnonzero(bonded)})


@pytest.mark.parametrize("grade", [0.0, 0.1, 0.25, 0.5, 0.75, 1.0])
def test_phase_grade_within_2_percent_and_grains_contiguous(cyl, grade):
    out = assign_phases(cyl, grade, grains=300, seed=int(grade * 100), weak_factor=0.5)
    vol = out.radii**3
    achieved = vol[out.phase == 1].sum() / vol.sum()
    assert out.meta["grade_achieved"] == pytest.approx(achieved)
    assert abs(achieved - grade) <= 0.02
    assert out.meta["n_grains"] == 300 and out.grain.min() == 0 and out.grain.max() == 299
    assert grains_contiguous(out)
    # whole grains: one phase per grain
    for g in np.unique(out.grain):
        assert len(np.unique(out.phase[out.grain == g])) == 1
    # bond materials follow the phases
    nweak = out.phase[out.bonds[:, 0]].astype(int) + out.phase[out.bonds[:, 1]]
    assert np.array_equal(out.bond_material == BOND_WEAK, nweak == 2)
    assert np.array_equal(out.bond_material == BOND_INTERFACE, nweak == 1)
    assert np.array_equal(out.bond_material == BOND_STRONG, nweak == 0)
    assert np.array_equal(out.bond_tags, out.bond_material + 1)
    if grade == 0.0:
        assert not out.phase.any()
    if grade == 1.0:
        assert out.phase.all()


def test_grains_follow_the_nearest_seed(cyl):
    """Grains grown along the bond network nearly equal the nearest-seed (Voronoi) cells."""
    from scipy.spatial import cKDTree

    out = assign_phases(cyl, 0.3, grains=50, seed=1)
    seeds = np.array(out.meta["grain_seeds"])
    assert len(seeds) == 50 and np.array_equal(out.grain[seeds], np.arange(50))
    _, near = cKDTree(out.positions[seeds]).query(out.positions)
    assert np.mean(near == out.grain) > 0.85


def test_phases_and_cracks_from_config():
    s = build_specimen({"shape": "cylinder", "diameter": 6, "length": 6, "resolution": 0.08,
                        "seed": 4, "cracks": {"count": 20, "side_min": 0.6, "side_max": 1.0},
                        "phases": {"grade": 0.25, "grains": 40, "weak_factor": 0.5}})
    m = s.meta
    assert abs(m["grade_achieved"] - 0.25) <= 0.02 and m["weak_factor"] == 0.5
    assert m["n_cracks"] == 20 and m["damage_pct"] > 0
    assert m["fsa_mm2"] == pytest.approx(0.8**2 * 20)
    assert m["coordination_number"] < m["coordination_number_intact"]
    assert len(s.bond_material) == s.n_bonds
    # own seeds for cracks / phases change only those
    t = build_specimen({"shape": "cylinder", "diameter": 6, "length": 6, "resolution": 0.08,
                        "seed": 4, "cracks": {"count": 20, "side_min": 0.6, "side_max": 1.0,
                                              "seed": 99},
                        "phases": {"grade": 0.25, "grains": 40}})
    assert np.array_equal(t.positions, s.positions) and np.array_equal(t.grain, s.grain)
    assert t.n_bonds != s.n_bonds


@pytest.mark.parametrize("grade,grains", [(1.5, 300), (-0.2, 300), (0.3, 0), (0.3, 2.5)])
def test_bad_phase_input(cyl, grade, grains):
    with pytest.raises(SilcsimError, match=r"^specimen\.phases\.(grade|grains)"):
        assign_phases(cyl, grade, grains)
