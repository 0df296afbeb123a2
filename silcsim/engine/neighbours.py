"""Neighbour search (SPEC 3.6): cell grid + Verlet skin, O(N), deterministic.

Candidate pairs (i < j, sorted by (i, j)) are all pairs with d < r_i + r_j + skin.
The list is rebuilt when a particle has moved more than skin/2 since the last build;
tangential contact history is carried over by merging the sorted lists.
"""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def _cell_grid(x, cell):
    n = x.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = np.inf
        hi[k] = -np.inf
    for i in range(n):
        for k in range(3):
            lo[k] = min(lo[k], x[i, k])
            hi[k] = max(hi[k], x[i, k])
    # cap the number of cells (fragments may fly far): larger cells stay correct
    max_cells = 8 * n + 64
    while True:
        nx = int((hi[0] - lo[0]) / cell) + 1
        ny = int((hi[1] - lo[1]) / cell) + 1
        nz = int((hi[2] - lo[2]) / cell) + 1
        if nx * ny * nz <= max_cells:
            break
        cell *= 1.5
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx = int((x[i, 0] - lo[0]) / cell)
        cy = int((x[i, 1] - lo[1]) / cell)
        cz = int((x[i, 2] - lo[2]) / cell)
        cid[i] = (cx * ny + cy) * nz + cz
    ncell = nx * ny * nz
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):  # ascending i within each cell
        order[fill[cid[i]]] = i
        fill[cid[i]] += 1
    return cid, start, order, nx, ny, nz


@njit(cache=True)
def _scan(i, x, r, skin, cid, start, order, nx, ny, nz, out, base):
    """Neighbours j > i of particle i within r_i + r_j + skin; writes from out[base] if
    base >= 0 (sorted by j), else only counts."""
    c = cid[i]
    cz = c % nz
    cy = (c // nz) % ny
    cx = c // (ny * nz)
    cnt = 0
    for ax in range(max(cx - 1, 0), min(cx + 2, nx)):
        for ay in range(max(cy - 1, 0), min(cy + 2, ny)):
            for az in range(max(cz - 1, 0), min(cz + 2, nz)):
                cc = (ax * ny + ay) * nz + az
                for s in range(start[cc], start[cc + 1]):
                    j = order[s]
                    if j <= i:
                        continue
                    d0 = x[i, 0] - x[j, 0]
                    d1 = x[i, 1] - x[j, 1]
                    d2 = x[i, 2] - x[j, 2]
                    cut = r[i] + r[j] + skin
                    if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                        if base >= 0:
                            # insertion keeps the segment sorted by j
                            p = base + cnt
                            while p > base and out[p - 1] > j:
                                out[p] = out[p - 1]
                                p -= 1
                            out[p] = j
                        cnt += 1
    return cnt


@njit(cache=True, parallel=True)
def build_pairs(x, r, skin, rmax):
    """Candidate pairs (ci, cj) sorted by (i, j)."""
    n = x.shape[0]
    cid, start, order, nx, ny, nz = _cell_grid(x, 2.0 * rmax + skin)
    counts = np.zeros(n, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int64)
    for i in prange(n):
        counts[i] = _scan(i, x, r, skin, cid, start, order, nx, ny, nz, dummy, -1)
    offs = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        offs[i + 1] = offs[i] + counts[i]
    cj = np.empty(offs[n], dtype=np.int64)
    ci = np.empty(offs[n], dtype=np.int64)
    for i in prange(n):
        _scan(i, x, r, skin, cid, start, order, nx, ny, nz, cj, offs[i])
        for p in range(offs[i], offs[i + 1]):
            ci[p] = i
    return ci, cj


@njit(cache=True)
def adjacency(n, pi, pj):
    """CSR of pair/bond incidences per particle: ptr (n+1), idx (pair index), side
    (0 = particle is the pair's first, 1 = second), per particle in ascending pair order;
    slot (m, 2): the CSR positions of each pair's first and second particle."""
    m = len(pi)
    ptr = np.zeros(n + 1, dtype=np.int64)
    for p in range(m):
        ptr[pi[p] + 1] += 1
        ptr[pj[p] + 1] += 1
    for i in range(n):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    idx = np.empty(2 * m, dtype=np.int64)
    side = np.empty(2 * m, dtype=np.int8)
    slot = np.empty((m, 2), dtype=np.int64)
    for p in range(m):
        a = pi[p]
        idx[fill[a]] = p
        side[fill[a]] = 0
        slot[p, 0] = fill[a]
        fill[a] += 1
        b = pj[p]
        idx[fill[b]] = p
        side[fill[b]] = 1
        slot[p, 1] = fill[b]
        fill[b] += 1
    return ptr, idx, side, slot


@njit(cache=True)
def find_pair_bonds(ci, cj, bptr, bidx, bside, bi, bj):
    """Bond index joining each candidate pair, or -1."""
    out = np.full(len(ci), -1, dtype=np.int64)
    for p in range(len(ci)):
        i = ci[p]
        j = cj[p]
        for s in range(bptr[i], bptr[i + 1]):
            b = bidx[s]
            other = bj[b] if bside[s] == 0 else bi[b]
            if other == j:
                out[p] = b
                break
    return out


@njit(cache=True)
def carry_history(old_i, old_j, old_T, new_i, new_j):
    """Tangential springs of pairs present in both sorted lists are kept."""
    T = np.zeros((len(new_i), 3))
    a = 0
    for p in range(len(new_i)):
        while a < len(old_i) and (old_i[a] < new_i[p] or
                                  (old_i[a] == new_i[p] and old_j[a] < new_j[p])):
            a += 1
        if a < len(old_i) and old_i[a] == new_i[p] and old_j[a] == new_j[p]:
            T[p, 0] = old_T[a, 0]
            T[p, 1] = old_T[a, 1]
            T[p, 2] = old_T[a, 2]
    return T
