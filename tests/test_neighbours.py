"""The candidate-pair searches (docs/model.md §7) against brute force: the full search
(build_pairs) and the search of the moved particles' pairs (pairs_of_moved)."""
import numpy as np
import pytest

from silcsim.engine.neighbours import build_pairs, pairs_of_moved


def brute_pairs(x, r, skin, among=None):
    """All (i < j) with |xi - xj| < (ri + rj) + skin, sorted; with `among`, only the pairs
    with a particle of it."""
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    cut = (r[:, None] + r[None, :]) + skin
    i, j = np.nonzero(np.triu(d < cut, 1))
    if among is not None:
        keep = np.isin(i, among) | np.isin(j, among)
        i, j = i[keep], j[keep]
    o = np.lexsort((j, i))
    return i[o], j[o]


def cloud(seed, n=1500, far=0):
    """Polydisperse spheres in a box, a few flung far away (they coarsen the grid)."""
    g = np.random.default_rng(seed)
    x = g.uniform(0, 5, (n, 3))
    r = g.uniform(0.1, 0.4, n)
    if far:
        x[:far] = g.uniform(-400, 400, (far, 3))
    return x, r


@pytest.mark.parametrize("far", [0, 5])
def test_full_search_finds_exactly_the_pairs_within_the_cutoff(far):
    x, r = cloud(1, far=far)
    skin = 0.05
    ci, cj = build_pairs(x, r, skin, float(r.max()))
    bi, bj = brute_pairs(x, r, skin)
    assert len(bi) > 3000
    assert np.array_equal(ci, bi) and np.array_equal(cj, bj)


@pytest.mark.parametrize("nmoved,far", [(1, 0), (40, 0), (300, 5)])
def test_moved_particles_search_finds_exactly_their_pairs(nmoved, far):
    """Every pair with a moved particle (either end, both ends once), none other."""
    x, r = cloud(2, far=far)
    skin = 0.05
    g = np.random.default_rng(3)
    F = np.sort(g.choice(len(r), nmoved, replace=False))
    moved = np.zeros(len(r), dtype=np.uint8)
    moved[F] = 1
    ai, aj = pairs_of_moved(x, r, skin, float(r.max()), moved, F)
    bi, bj = brute_pairs(x, r, skin, among=F)
    assert len(bi) >= nmoved
    assert np.array_equal(ai, bi) and np.array_equal(aj, bj)


@pytest.mark.parametrize("seed", [4, 5])
def test_searches_with_a_wide_size_range_miss_no_pair_at_the_cutoff(seed):
    """Radii over a factor 10, where each sphere scans only the cells within its own
    reach: pairs placed just inside and just outside their cutoff, along every axis and
    diagonal from large and small spheres, are found exactly as brute force finds them."""
    g = np.random.default_rng(seed)
    x, r = cloud(seed, n=800)
    r = g.uniform(0.05, 0.5, len(r))
    skin = 0.03
    extra_x, extra_r = [], []
    dirs = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1), (0, 1, 1), (1, 1, 1),
            (-1, 1, 0), (1, -1, 1), (0, -1, -1)]
    for k in range(60):
        a = g.uniform(0, 5, 3)
        ra, rb = (0.5, 0.05) if k % 2 else (0.05, 0.5)
        u = np.array(dirs[k % len(dirs)], dtype=float)
        u /= np.linalg.norm(u)
        f = 1.0 - 1e-12 if k % 4 < 2 else 1.0 + 1e-12
        extra_x += [a, a + f * ((ra + rb) + skin) * u]
        extra_r += [ra, rb]
    x = np.vstack([x, extra_x])
    r = np.concatenate([r, extra_r])
    ci, cj = build_pairs(x, r, skin, float(r.max()))
    bi, bj = brute_pairs(x, r, skin)
    assert np.array_equal(ci, bi) and np.array_equal(cj, bj)
    F = np.arange(len(r) - 120, len(r))
    moved = np.zeros(len(r), dtype=np.uint8)
    moved[F] = 1
    ai, aj = pairs_of_moved(x, r, skin, float(r.max()), moved, F)
    bi, bj = brute_pairs(x, r, skin, among=F)
    assert np.array_equal(ai, bi) and np.array_equal(aj, bj)
