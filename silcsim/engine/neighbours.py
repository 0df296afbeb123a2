"""Neighbour search (SPEC 3.6): cell grid + Verlet skin, O(N), deterministic. The one
home of the project's cell grids: the engine's static grid (also used for the packer's
bonds, `pairs_within_gap`) and the packer's incremental grid (`cell_of`, `linked_insert`).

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


# The half-shell stencil as rows along z (the fastest cell index, so the three cells
# dz = -1, 0, 1 of a row are contiguous in the cell-sorted order): the rows (dx, dy) that
# come after (0, 0), and the cell's own row from the cell itself on. Every pair of
# cells is visited once, in 5 contiguous ranges instead of 14 cells.
_HALF_ROWS = np.array([(0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)


@njit(cache=True, inline="always")
def _cell_pairs(c, x0s, x1s, x2s, rs, ids, skin, start, nx, ny, nz, ci, cj, base):
    """Candidate pairs with a particle in cell c and the other in c (later position), in
    the next cell along z or in a half-shell row, over the cell-sorted copies (x0s, x1s,
    x2s, rs); written from ci/cj[base] as (lower id, higher id) if base >= 0, else only
    counted."""
    cz = c % nz
    cy = (c // nz) % ny
    cx = c // (ny * nz)
    cnt = 0
    for k in range(-1, len(_HALF_ROWS)):
        if k < 0:
            first = start[c]
            hi = start[c + 2] if cz + 1 < nz else start[c + 1]
        else:
            ax = cx + _HALF_ROWS[k, 0]
            ay = cy + _HALF_ROWS[k, 1]
            if ax < 0 or ax >= nx or ay < 0 or ay >= ny:
                continue
            row = (ax * ny + ay) * nz
            first = start[row + max(cz - 1, 0)]
            hi = start[row + min(cz + 2, nz)]
        for p in range(start[c], start[c + 1]):
            x0 = x0s[p]
            x1 = x1s[p]
            x2 = x2s[p]
            rp = rs[p] + skin
            lo = p + 1 if k < 0 else first
            if base < 0:
                m = 0
                for q in range(lo, hi):
                    d0 = x0 - x0s[q]
                    d1 = x1 - x1s[q]
                    d2 = x2 - x2s[q]
                    cut = rp + rs[q]          # = r_i + r_j + skin
                    if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                        m += 1
                cnt += m
            else:
                for q in range(lo, hi):
                    d0 = x0 - x0s[q]
                    d1 = x1 - x1s[q]
                    d2 = x2 - x2s[q]
                    cut = rp + rs[q]
                    if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                        a = ids[p]
                        b = ids[q]
                        ci[base + cnt] = min(a, b)
                        cj[base + cnt] = max(a, b)
                        cnt += 1
    return cnt


@njit(cache=True, parallel=True)
def build_pairs(x, r, skin, rmax):
    """Candidate pairs (ci, cj): all pairs with d < r_i + r_j + skin, i < j, sorted by
    (i, j). Cells of 2 Rmax + skin, a half-shell stencil over cell-sorted coordinates
    (structure of arrays), then a counting sort by i (and j within each i)."""
    n = x.shape[0]
    cid, start, order, nx, ny, nz = _cell_grid(x, 2.0 * rmax + skin)
    ncell = len(start) - 1
    x0s = np.empty(n)
    x1s = np.empty(n)
    x2s = np.empty(n)
    rs = np.empty(n)
    for p in prange(n):
        i = order[p]
        x0s[p] = x[i, 0]
        x1s[p] = x[i, 1]
        x2s[p] = x[i, 2]
        rs[p] = r[i]
    dummy = np.empty(0, dtype=np.int64)
    counts = np.zeros(ncell, dtype=np.int64)
    for c in prange(ncell):
        counts[c] = _cell_pairs(c, x0s, x1s, x2s, rs, order, skin, start, nx, ny, nz, dummy,
                                dummy, -1)
    offs = np.zeros(ncell + 1, dtype=np.int64)
    for c in range(ncell):
        offs[c + 1] = offs[c] + counts[c]
    m = offs[ncell]
    ti = np.empty(m, dtype=np.int64)
    tj = np.empty(m, dtype=np.int64)
    for c in prange(ncell):
        _cell_pairs(c, x0s, x1s, x2s, rs, order, skin, start, nx, ny, nz, ti, tj, offs[c])
    # counting sort by i, then insertion sort of the (short) j runs
    ptr = np.zeros(n + 1, dtype=np.int64)
    for p in range(m):
        ptr[ti[p] + 1] += 1
    for i in range(n):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    ci = np.empty(m, dtype=np.int64)
    cj = np.empty(m, dtype=np.int64)
    for p in range(m):
        i = ti[p]
        ci[fill[i]] = i
        cj[fill[i]] = tj[p]
        fill[i] += 1
    for i in prange(n):
        for p in range(ptr[i] + 1, ptr[i + 1]):
            v = cj[p]
            q = p
            while q > ptr[i] and cj[q - 1] > v:
                cj[q] = cj[q - 1]
                q -= 1
            cj[q] = v
    return ci, cj


def pairs_within_gap(x, r, tol: float) -> np.ndarray:
    """All pairs (i < j) whose gap |xi - xj| - (ri + rj) is below `tol`, as an (M, 2)
    array sorted by (i, j): the engine's candidate search (cells, half-shell stencil)
    with a skin just above tol, then the exact gap test. The packer's bonds and overlap
    checks use it, so the project has one static cell grid."""
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(r, dtype=np.float64).ravel()
    if len(r) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    rmax = float(r.max())
    skin = max(float(tol), 0.0) + 1e-9 * (1.0 + rmax)
    ci, cj = build_pairs(x, r, skin, rmax)
    d0 = x[ci, 0] - x[cj, 0]
    d1 = x[ci, 1] - x[cj, 1]
    d2 = x[ci, 2] - x[cj, 2]
    keep = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - r[ci] - r[cj] < tol
    return np.ascontiguousarray(np.c_[ci[keep], cj[keep]], dtype=np.int64)


@njit(cache=True, inline="always")
def cell_of(v, lo, h, n):
    """The cell (clamped to 0..n-1) of coordinate v on a row of n cells of size h from lo:
    the incremental (linked-list) grid of the packer, whose cells fill as spheres are
    inserted."""
    i = int(np.floor((v - lo) / h))
    if i < 0:
        return 0
    if i >= n:
        return n - 1
    return i


@njit(cache=True, inline="always")
def linked_insert(head, nxt, p, x0, x1, x2, lo, h, dims):
    """Put particle p at (x0, x1, x2) at the head of its cell's list."""
    c = (cell_of(x0, lo[0], h, dims[0]) + dims[0] *
         (cell_of(x1, lo[1], h, dims[1]) + dims[1] * cell_of(x2, lo[2], h, dims[2])))
    nxt[p] = head[c]
    head[c] = p


@njit(cache=True)
def adjacency(n, pi, pj):
    """CSR of pair/bond incidences per particle: ptr (n+1), idx (pair index), side
    (0 = particle is the pair's first, 1 = second), per particle in ascending pair order."""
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
    for p in range(m):
        a = pi[p]
        idx[fill[a]] = p
        side[fill[a]] = 0
        fill[a] += 1
        b = pj[p]
        idx[fill[b]] = p
        side[fill[b]] = 1
        fill[b] += 1
    return ptr, idx, side


@njit(cache=True, parallel=True)
def find_pair_bonds(ci, cj, bptr, bidx, bside, bi, bj):
    """Bond index joining each candidate pair, or -1."""
    out = np.full(len(ci), -1, dtype=np.int64)
    for p in prange(len(ci)):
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
