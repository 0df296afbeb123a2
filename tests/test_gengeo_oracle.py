"""GenGeo (InsertGenerator3D, Debian python3-gengeo) as the oracle of silcsim's packer: the
same shapes and nominal radii packed by both, their statistics compared
(benchmarks/compare_gengeo.py prints the whole table).

What agrees is asserted; what does not yet agree is an xfail (strict, so that a packer
that closes the gap turns it into a failure to be updated): silcsim's packings hold 3-5 %
fewer, slightly larger spheres and 4-7 % more bonds per sphere. About half of that bond
excess is GenGeo's own bond search, which misses touching pairs whose grid cells differ
diagonally with opposite signs (test_gengeo_bond_search_misses_mixed_diagonal_cells).
"""
from __future__ import annotations

import collections
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import compare_gengeo as cg  # noqa: E402

pytestmark = pytest.mark.skipif(not cg.gengeo_available(),
                                reason="GenGeo (python3-gengeo) is not installed")
SEEDS = 3
CASES = [(shape, 0.128) for shape in ("box", "cylinder", "sphere")] + [("cylinder", 0.096)]


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gengeo")
    return {c: cg.compare(c[0], c[1], SEEDS, folder) for c in CASES}


def _within_spread(g, s, k=3.0):
    (gm, gs), (sm, ss) = g, s
    return abs(sm - gm) <= k * max(gs, ss, 1e-12)


@pytest.mark.parametrize("case", CASES)
def test_solid_fraction_and_large_radii_agree(tables, case):
    t = tables[case]
    for key in ("solid_fraction", "radius_bin_0", "radius_bin_1", "radius_bin_4",
                "bond_length_p90_rmax"):
        assert _within_spread(t["gengeo"][key], t["silcsim"][key]), (key, t)
    for k in range(2):      # no sphere without bonds in either packer
        assert t["gengeo"][f"share_{k}_bonds"][0] < 0.02
        assert t["silcsim"][f"share_{k}_bonds"][0] < 0.02


@pytest.mark.parametrize("case", CASES)
def test_sphere_count_within_5_percent(tables, case):
    g, s = tables[case]["gengeo"]["n_particles"][0], tables[case]["silcsim"]["n_particles"][0]
    assert abs(s / g - 1.0) < 0.05, (g, s)


@pytest.mark.xfail(strict=True, reason="silcsim's packings carry 4-7 % more bonds per sphere "
                   "than GenGeo's (docs/reproduction.md, 'Packings')")
@pytest.mark.parametrize("case", CASES)
def test_coordination_within_2_percent(tables, case):
    g, s = tables[case]["gengeo"]["coordination"][0], tables[case]["silcsim"]["coordination"][0]
    assert abs(s / g - 1.0) < 0.02, (g, s)


def test_gengeo_bond_search_misses_mixed_diagonal_cells(tmp_path):
    """GenGeo's generateBonds against every touching pair of the same packing: what it
    leaves out are pairs in neighbouring grid cells that differ by +1 and -1 along two
    axes, and nothing else."""
    from silcsim.specimen.bonds import find_bonds
    from silcsim.specimen.geo import read_geo

    bonded = tmp_path / "b.geo"
    subprocess.run([cg.GENGEO_PYTHON, str(ROOT / "silcsim/specimen/gengeo_pack.py"), "box",
                    "10", "10", "10", "0.32", "1.28", "10000", str(bonded), "7", "bonds"],
                   check=True, capture_output=True)
    spec = read_geo(bonded)
    ours = {tuple(p) for p in np.sort(find_bonds(spec.positions, spec.radii, 1e-5), 1)}
    theirs = {tuple(p) for p in np.sort(spec.bonds, 1)}
    missed = np.array(sorted(ours - theirs))
    assert len(missed) > 0.01 * len(ours) and len(theirs - ours) <= 0.001 * len(ours) + 1
    lo = -(5.0 + 2.0 * 1.28)         # the table's corner and cells (gengeo_pack.py)
    cell = np.floor((spec.positions - lo) / (2.5 * 1.28)).astype(int)
    kinds = collections.Counter(tuple(sorted(np.abs(d))) for d in
                                cell[missed[:, 1]] - cell[missed[:, 0]])
    assert set(kinds) == {(0, 1, 1)}, kinds
    signs = [int(np.prod(d[d != 0])) for d in cell[missed[:, 1]] - cell[missed[:, 0]]]
    assert statistics.fmean(signs) == -1.0       # opposite signs, every one


def test_packer_gengeo_packs_the_thesis_way(tmp_path):
    """specimen.packer: gengeo - GenGeo's packing, reproducible by seed, resting on the rod,
    bonded by silcsim's rule; a shape GenGeo is not given here is refused in one line."""
    from silcsim.config import load_config
    from silcsim.errors import ConfigError
    from silcsim.specimen import build_specimen

    def spec(*over):
        cfg = load_config(ROOT / "configs" / "demo.yaml", ["specimen.packer=gengeo", *over])
        return build_specimen(cfg["specimen"], ROOT / "configs")

    a, b, c = spec(), spec(), spec("specimen.seed=2")
    assert np.array_equal(a.positions, b.positions) and a.n_bonds == b.n_bonds
    assert a.n_particles != c.n_particles or not np.array_equal(a.positions, c.positions)
    assert abs(float((a.positions[:, 1] - a.radii).min())) < 1e-9     # on the rod
    assert a.meta["packer"] == "gengeo" and 5.5 < a.meta["coordination_number"] < 7.5
    import trimesh

    mesh = tmp_path / "m.stl"
    trimesh.creation.box(extents=(10.0, 10.0, 10.0)).export(mesh)
    with pytest.raises(ConfigError, match="specimen.packer: gengeo packs a box"):
        spec("specimen.shape=mesh", f"specimen.mesh={mesh}")
