"""Neighbour search (docs/model.md §7): cell grid + Verlet skin, O(N), deterministic. The one
home of the project's cell grids: the engine's static grid (also used for the packer's
bonds, `pairs_within_gap`) and the packer's incremental grid (`cell_of`, `linked_insert`).

Candidate pairs (i < j, sorted by (i, j)) are all pairs with d < r_i + r_j + skin
(build_pairs), or, between rebuilds, those of the particles that moved, searched again
at their new positions (pairs_of_moved; stepper.refresh_contacts); tangential contact
history is carried over by merging the sorted lists.
"""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def _cell_grid(x, cell, lo_cell):
    """Cells of edge `cell` (enlarged if there would be too many) over the box of x, the
    cell of each particle, CSR of the cells' particles (ascending i in each); lo_cell
    gets the grid's origin and its cell edge."""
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
    lo_cell[0], lo_cell[1], lo_cell[2], lo_cell[3] = lo[0], lo[1], lo[2], cell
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


# Cells of half the largest cutoff (2 Rmax + skin)/2, so a pair is at most 2 cells apart
# along each axis; the half-shell stencil as rows along z (the fastest cell index: the 5
# cells dz = -2..2 of a row are contiguous in the cell-sorted order): the 12 rows (dx, dy)
# that come after (0, 0), and the cell's own row from the cell itself on. Every pair of
# cells is visited once, in 13 contiguous ranges; half-size cells scan ~1.7x less volume
# than cells of the full cutoff with their 14.
_HALF_ROWS = np.array([(0, 1), (0, 2), (1, -2), (1, -1), (1, 0), (1, 1), (1, 2),
                       (2, -2), (2, -1), (2, 0), (2, 1), (2, 2)], dtype=np.int64)
_CELL_CHUNK = 64        # cells per parallel chunk of the search
_PAIRS_PER_PARTICLE = 8  # first guess of a chunk's buffer (pairs per particle; ~3.6 in a
#                          dense packing); a chunk that overflows makes the search rerun


# relative margin on a particle's reach in _cell_pairs, far above the round-off of the
# cell indices
_REACH_MARGIN = 1.0 + 1e-9


@njit(cache=True, inline="always")
def _cell_span(v, reach, lo, cell, c, n):
    """The cells (first, last) along one axis that a particle at v in cell c can have a
    neighbour in within `reach`, inside the stencil c-2..c+2: int((v -+ reach - lo) /
    cell) is monotone in v, so a particle outside them is farther than reach."""
    a = int((v - reach - lo) / cell)
    b = int((v + reach - lo) / cell)
    return max(c - 2, a, 0), min(c + 2, b, n - 1)


@njit(cache=True, inline="always")
def _reach_cells(x0, x1, x2, rp, rmax, skin, lo_cell, cx, cy, cz, nx, ny, nz):
    """The cells (first, last per axis) that a particle of radius rp at (x0, x1, x2) in
    cell (cx, cy, cz) can have a candidate in: within its reach rp + rmax + skin."""
    reach = ((rp + rmax) + skin) * _REACH_MARGIN
    ax0, ax1 = _cell_span(x0, reach, lo_cell[0], lo_cell[3], cx, nx)
    ay0, ay1 = _cell_span(x1, reach, lo_cell[1], lo_cell[3], cy, ny)
    az0, az1 = _cell_span(x2, reach, lo_cell[2], lo_cell[3], cz, nz)
    return ax0, ax1, ay0, ay1, az0, az1


@njit(cache=True, inline="always")
def _cell_pairs(c, x0s, x1s, x2s, rs, ids, skin, start, nx, ny, nz, lo_cell, rmax, ci, cj,
                base, cap, cnt):
    """Candidate pairs with a particle in cell c and the other later in c's own row or in
    a half-shell row, over the cell-sorted copies (x0s, x1s, x2s, rs): written from
    ci/cj[base + cnt] as (lower id, higher id) while fewer than `cap` have been written;
    returns the running count (also past cap, so that an overflow can be sized). Each
    particle scans only the rows and the cells of a row within its own reach r_p + rmax +
    skin (a small sphere among large ones reaches ~1/3 of the stencil's 5 x 5 x 5)."""
    cz = c % nz
    cy = (c // nz) % ny
    cx = c // (ny * nz)
    for p in range(start[c], start[c + 1]):
        x0 = x0s[p]
        x1 = x1s[p]
        x2 = x2s[p]
        rp = rs[p]
        ax0, ax1, ay0, ay1, az0, az1 = _reach_cells(x0, x1, x2, rp, rmax, skin, lo_cell,
                                                    cx, cy, cz, nx, ny, nz)
        for k in range(-1, len(_HALF_ROWS)):
            if k < 0:
                lo = p + 1
                hi = start[c - cz + az1 + 1]
            else:
                ax = cx + _HALF_ROWS[k, 0]
                ay = cy + _HALF_ROWS[k, 1]
                if ax < ax0 or ax > ax1 or ay < ay0 or ay > ay1:
                    continue
                row = (ax * ny + ay) * nz
                lo = start[row + az0]
                hi = start[row + az1 + 1]
            for q in range(lo, hi):
                d0 = x0 - x0s[q]
                d1 = x1 - x1s[q]
                d2 = x2 - x2s[q]
                cut = (rp + rs[q]) + skin     # symmetric in the two particles
                if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                    if cnt < cap:
                        a = ids[p]
                        b = ids[q]
                        ci[base + cnt] = min(a, b)
                        cj[base + cnt] = max(a, b)
                    cnt += 1
    return cnt


@njit(cache=True, parallel=True)
def _search(x0s, x1s, x2s, rs, order, skin, start, nx, ny, nz, lo_cell, rmax, per_particle,
            ti, tj, cnt):
    """One pass of the cell search: chunk g of _CELL_CHUNK cells writes its pairs from
    per_particle * (its first particle's sorted position), at most per_particle per
    particle of the chunk; cnt[g] is its count (> its capacity: it overflowed)."""
    ncell = len(start) - 1
    for g in prange(len(cnt)):
        c0 = g * _CELL_CHUNK
        c1 = min(ncell, c0 + _CELL_CHUNK)
        base = per_particle * start[c0]
        cap = per_particle * (start[c1] - start[c0])
        m = 0
        for c in range(c0, c1):
            m = _cell_pairs(c, x0s, x1s, x2s, rs, order, skin, start, nx, ny, nz, lo_cell,
                            rmax, ti, tj, base, cap, m)
        cnt[g] = m


@njit(cache=True, parallel=True)
def build_pairs(x, r, skin, rmax):
    """Candidate pairs (ci, cj): all pairs with d < r_i + r_j + skin, i < j, sorted by
    (i, j). Cells of half the largest cutoff, a half-shell stencil over cell-sorted
    coordinates (structure of arrays) in one pass, then a counting sort by i (and j
    within each i)."""
    n = x.shape[0]
    lo_cell = np.empty(4)
    cid, start, order, nx, ny, nz = _cell_grid(x, 0.5 * (2.0 * rmax + skin), lo_cell)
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
    nchunk = max(1, (ncell + _CELL_CHUNK - 1) // _CELL_CHUNK)
    cnt = np.zeros(nchunk, dtype=np.int64)
    per = _PAIRS_PER_PARTICLE
    rmax = max(rmax, rs.max()) if n > 0 else rmax    # the reach bounds every radius
    while True:
        ti = np.empty(per * n, dtype=np.int64)
        tj = np.empty(per * n, dtype=np.int64)
        _search(x0s, x1s, x2s, rs, order, skin, start, nx, ny, nz, lo_cell, rmax, per, ti,
                tj, cnt)
        need = per
        for g in range(nchunk):
            c0 = g * _CELL_CHUNK
            npart = start[min(ncell, c0 + _CELL_CHUNK)] - start[c0]
            if cnt[g] > need * npart:
                need = -(-cnt[g] // npart)
        if need == per:
            break
        per = need
    # counting sort by i, then insertion sort of the (short) j runs
    ptr = np.zeros(n + 1, dtype=np.int64)
    m = 0
    for g in range(nchunk):
        base = per * start[g * _CELL_CHUNK]
        for t in range(base, base + cnt[g]):
            ptr[ti[t] + 1] += 1
        m += cnt[g]
    for i in range(n):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    ci = np.empty(m, dtype=np.int64)
    cj = np.empty(m, dtype=np.int64)
    for g in range(nchunk):
        base = per * start[g * _CELL_CHUNK]
        for t in range(base, base + cnt[g]):
            i = ti[t]
            ci[fill[i]] = i
            cj[fill[i]] = tj[t]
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


@njit(cache=True)
def pairs_of_moved(xb, r, skin, rmax, moved, F):
    """The pairs (a < b, sorted) with a particle of F (the `moved` ones) and
    |xb_a - xb_b| < (r_a + r_b) + skin: the cell grid of every particle's build position
    (cells of half the largest cutoff, as build_pairs), each of F scanning its 5x5 rows of 5
    cells."""
    n = len(r)
    lo_cell = np.empty(4)
    cid, start, order, nx, ny, nz = _cell_grid(xb, 0.5 * (2.0 * rmax + skin), lo_cell)
    rmax = max(rmax, r.max()) if n > 0 else rmax
    out_a = np.empty(0, dtype=np.int64)
    out_b = np.empty(0, dtype=np.int64)
    cnt = 0
    for fill in range(2):          # count, then write
        if fill:
            out_a = np.empty(cnt, dtype=np.int64)
            out_b = np.empty(cnt, dtype=np.int64)
        cnt = 0
        for t in range(len(F)):
            f = F[t]
            c = cid[f]
            cz = c % nz
            cy = (c // nz) % ny
            cx = c // (ny * nz)
            ax0, ax1, ay0, ay1, az0, az1 = _reach_cells(xb[f, 0], xb[f, 1], xb[f, 2], r[f],
                                                        rmax, skin, lo_cell, cx, cy, cz,
                                                        nx, ny, nz)
            for ax in range(ax0, ax1 + 1):
                for ay in range(ay0, ay1 + 1):
                    row = (ax * ny + ay) * nz
                    for q in range(start[row + az0], start[row + az1 + 1]):
                        g = order[q]
                        if g == f or (moved[g] and g < f):
                            continue       # itself, or a pair found from g's side
                        d0 = xb[f, 0] - xb[g, 0]
                        d1 = xb[f, 1] - xb[g, 1]
                        d2 = xb[f, 2] - xb[g, 2]
                        cut = (r[f] + r[g]) + skin
                        if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                            if fill:
                                out_a[cnt] = min(f, g)
                                out_b[cnt] = max(f, g)
                            cnt += 1
    o = np.argsort(out_a * n + out_b)
    return out_a[o].copy(), out_b[o].copy()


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
def fill_adjacency(pi, pj, pbond, alive, delay, ptr, idx, side):
    """In place, the per-particle CSR of the pairs p that can interact: pbond[p] = -1 (no
    bond) or, unless `delay`, a broken bond (not alive); ptr (n+1), idx (pair index) and
    side (0 = the particle is the pair's first, 1 = its second), per particle in
    ascending pair order (idx/side with room for 2 per pair). The contact list's CSR
    (most candidate pairs are bonded, ~90 %: the gather does not walk them) and, with no
    bonds, the bonds' own (adjacency)."""
    n = len(ptr) - 1
    ptr[:] = 0
    for p in range(len(pi)):
        b = pbond[p]
        if b < 0 or not (delay or alive[b]):
            ptr[pi[p] + 1] += 1
            ptr[pj[p] + 1] += 1
    for i in range(n):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    for p in range(len(pi)):
        b = pbond[p]
        if b < 0 or not (delay or alive[b]):
            a = pi[p]
            idx[fill[a]] = p
            side[fill[a]] = 0
            fill[a] += 1
            a = pj[p]
            idx[fill[a]] = p
            side[fill[a]] = 1
            fill[a] += 1


@njit(cache=True)
def adjacency(n, pi, pj):
    """CSR of the incidences of every pair per particle (fill_adjacency)."""
    m = len(pi)
    ptr = np.zeros(n + 1, dtype=np.int64)
    idx = np.empty(2 * m, dtype=np.int64)
    side = np.empty(2 * m, dtype=np.int8)
    fill_adjacency(pi, pj, np.full(m, -1, dtype=np.int64), np.zeros(1, dtype=np.uint8), False,
                   ptr, idx, side)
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
