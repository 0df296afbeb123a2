"""Numba kernels of the specimen builder: mesh tests, insertion packing, crack cuts (the
packer's cell grids come from engine.neighbours).

Everything here works on plain numpy arrays (structure of arrays); no Python objects
inside the loops.  Geometry conventions:

boundary objects ``bnd`` (nb, 8) float64, one row per analytic boundary surface:
    [type, p0, p1, p2, q0, q1, q2, R]
    type 1  plane          p = inward unit normal n, R = d;  distance = n.x - d
    type 2  sphere (inner) p = centre, R = radius;           distance = R - |x - p|
    type 3  cylinder wall  p = point on axis, q = unit axis; distance = R - |x_perp|
  "distance" is positive inside the shape; a sphere (x, r) is inside when every
  boundary distance is >= r.

closed triangle mesh (only when ``is_mesh``): vertices tv (nt, 3, 3), inward unit face
normals tn (nt, 3), plane offsets td (nt,) (tn.x - td = signed distance to the facet's
plane, positive inside), and a uniform cell grid over the mesh (CSR lists of the
triangles overlapping each cell, plus a per-cell flag 0 outside / 1 inside / 2 cut by
the surface).

Fit objects (the 3-4 things a new sphere is fitted to touch) use the same type codes
plus type 0 = an existing particle (p = centre, R = radius, distance = |x - p| - R).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..engine.neighbours import cell_of as _cell_of
from ..engine.neighbours import linked_insert

T_PARTICLE = 0
T_PLANE = 1
T_SPHERE_IN = 2
T_CYL_IN = 3

# a fitted radius is shrunk by this (mm) so touching pairs keep a tiny positive gap:
# the packing then has no overlap at all, while bonded gaps stay ~1e-11 mm << 1e-5 mm
SHRINK = 1e-11


# ----------------------------------------------------------------------------- geometry

@njit(cache=True, inline="always")
def _bnd_dist(bnd, k, x0, x1, x2):
    t = bnd[k, 0]
    if t == 1.0:
        return bnd[k, 1] * x0 + bnd[k, 2] * x1 + bnd[k, 3] * x2 - bnd[k, 7]
    elif t == 2.0:
        d0 = x0 - bnd[k, 1]
        d1 = x1 - bnd[k, 2]
        d2 = x2 - bnd[k, 3]
        return bnd[k, 7] - np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    else:
        d0 = x0 - bnd[k, 1]
        d1 = x1 - bnd[k, 2]
        d2 = x2 - bnd[k, 3]
        a = d0 * bnd[k, 4] + d1 * bnd[k, 5] + d2 * bnd[k, 6]
        p0 = d0 - a * bnd[k, 4]
        p1 = d1 - a * bnd[k, 5]
        p2 = d2 - a * bnd[k, 6]
        return bnd[k, 7] - np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)


@njit(cache=True)
def _closest_on_triangle(tv, t, x0, x1, x2, out):
    """Closest point of triangle t to x (Ericson, Real-Time Collision Detection 5.1.5)."""
    a0 = tv[t, 0, 0]; a1 = tv[t, 0, 1]; a2 = tv[t, 0, 2]
    b0 = tv[t, 1, 0]; b1 = tv[t, 1, 1]; b2 = tv[t, 1, 2]
    c0 = tv[t, 2, 0]; c1 = tv[t, 2, 1]; c2 = tv[t, 2, 2]
    ab0 = b0 - a0; ab1 = b1 - a1; ab2 = b2 - a2
    ac0 = c0 - a0; ac1 = c1 - a1; ac2 = c2 - a2
    ap0 = x0 - a0; ap1 = x1 - a1; ap2 = x2 - a2
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    if d1 <= 0.0 and d2 <= 0.0:
        out[0] = a0; out[1] = a1; out[2] = a2
        return
    bp0 = x0 - b0; bp1 = x1 - b1; bp2 = x2 - b2
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    if d3 >= 0.0 and d4 <= d3:
        out[0] = b0; out[1] = b1; out[2] = b2
        return
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        out[0] = a0 + v * ab0; out[1] = a1 + v * ab1; out[2] = a2 + v * ab2
        return
    cp0 = x0 - c0; cp1 = x1 - c1; cp2 = x2 - c2
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    if d6 >= 0.0 and d5 <= d6:
        out[0] = c0; out[1] = c1; out[2] = c2
        return
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        out[0] = a0 + w * ac0; out[1] = a1 + w * ac1; out[2] = a2 + w * ac2
        return
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[0] = b0 + w * (c0 - b0); out[1] = b1 + w * (c1 - b1); out[2] = b2 + w * (c2 - b2)
        return
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    out[0] = a0 + ab0 * v + ac0 * w
    out[1] = a1 + ab1 * v + ac1 * w
    out[2] = a2 + ab2 * v + ac2 * w


@njit(cache=True)
def _tri_dist(tv, t, x0, x1, x2, work):
    _closest_on_triangle(tv, t, x0, x1, x2, work)
    d0 = x0 - work[0]
    d1 = x1 - work[1]
    d2 = x2 - work[2]
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(cache=True)
def _grow(a, n):
    b = np.empty(2 * a.shape[0], dtype=a.dtype)
    b[:n] = a[:n]
    return b


@njit(cache=True)
def _ray_parity(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, x0, x1, x2):
    """Number of surface crossings of the ray x + s*(1,0,0), s > 0, modulo 2.

    Walks the grid row of x; a facet listed in several cells of the row counts once."""
    nx = tg_dims[0]; ny = tg_dims[1]; nz = tg_dims[2]
    iy = int(np.floor((x1 - tg_lo[1]) / tg_h))
    iz = int(np.floor((x2 - tg_lo[2]) / tg_h))
    if iy < 0 or iy >= ny or iz < 0 or iz >= nz:
        return 0
    ix0 = int(np.floor((x0 - tg_lo[0]) / tg_h))
    if ix0 < 0:
        ix0 = 0
    hits = np.empty(16, dtype=np.int64)
    nh = 0
    for ix in range(ix0, nx):
        c = ix + nx * (iy + ny * iz)
        for m in range(tg_start[c], tg_start[c + 1]):
            t = tg_items[m]
            # ray along +x: 2-D point-in-triangle test in the (y, z) projection
            ay = tv[t, 0, 1] - x1; az = tv[t, 0, 2] - x2
            by = tv[t, 1, 1] - x1; bz = tv[t, 1, 2] - x2
            cy = tv[t, 2, 1] - x1; cz = tv[t, 2, 2] - x2
            w0 = by * cz - bz * cy
            w1 = cy * az - cz * ay
            w2 = ay * bz - az * by
            if not ((w0 > 0.0 and w1 > 0.0 and w2 > 0.0) or (w0 < 0.0 and w1 < 0.0 and w2 < 0.0)):
                continue
            s = w0 + w1 + w2
            xh = (w0 * tv[t, 0, 0] + w1 * tv[t, 1, 0] + w2 * tv[t, 2, 0]) / s
            if xh <= x0:
                continue
            seen = False
            for q in range(nh):
                if hits[q] == t:
                    seen = True
                    break
            if seen:
                continue
            if nh == hits.shape[0]:
                hits = _grow(hits, np.int64(nh))
            hits[nh] = t
            nh += 1
    return nh & 1


@njit(cache=True)
def _point_in_mesh(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag, x0, x1, x2):
    nx = tg_dims[0]; ny = tg_dims[1]; nz = tg_dims[2]
    ix = int(np.floor((x0 - tg_lo[0]) / tg_h))
    iy = int(np.floor((x1 - tg_lo[1]) / tg_h))
    iz = int(np.floor((x2 - tg_lo[2]) / tg_h))
    if ix < 0 or ix >= nx or iy < 0 or iy >= ny or iz < 0 or iz >= nz:
        return False
    f = tg_flag[ix + nx * (iy + ny * iz)]
    if f == 0:
        return False
    if f == 1:
        return True
    return _ray_parity(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, x0, x1, x2) == 1


@njit(cache=True)
def _mesh_clearance(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, x0, x1, x2, rlim, work):
    """min(distance from x to the surface, rlim)."""
    nx = tg_dims[0]; ny = tg_dims[1]; nz = tg_dims[2]
    i0 = _cell_of(x0 - rlim, tg_lo[0], tg_h, nx); i1 = _cell_of(x0 + rlim, tg_lo[0], tg_h, nx)
    j0 = _cell_of(x1 - rlim, tg_lo[1], tg_h, ny); j1 = _cell_of(x1 + rlim, tg_lo[1], tg_h, ny)
    k0 = _cell_of(x2 - rlim, tg_lo[2], tg_h, nz); k1 = _cell_of(x2 + rlim, tg_lo[2], tg_h, nz)
    best = rlim
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = i + nx * (j + ny * k)
                for m in range(tg_start[c], tg_start[c + 1]):
                    d = _tri_dist(tv, tg_items[m], x0, x1, x2, work)
                    if d < best:
                        best = d
    return best


@njit(cache=True)
def _tri_cells(tv, tn, td, t, lo, h, dims, counts, items, fill, mode):
    """Visit the cells overlapping triangle t (AABB + plane/box test): count or fill."""
    nx = dims[0]; ny = dims[1]; nz = dims[2]
    mn0 = min(tv[t, 0, 0], tv[t, 1, 0], tv[t, 2, 0])
    mx0 = max(tv[t, 0, 0], tv[t, 1, 0], tv[t, 2, 0])
    mn1 = min(tv[t, 0, 1], tv[t, 1, 1], tv[t, 2, 1])
    mx1 = max(tv[t, 0, 1], tv[t, 1, 1], tv[t, 2, 1])
    mn2 = min(tv[t, 0, 2], tv[t, 1, 2], tv[t, 2, 2])
    mx2 = max(tv[t, 0, 2], tv[t, 1, 2], tv[t, 2, 2])
    ext = 0.5 * h * (abs(tn[t, 0]) + abs(tn[t, 1]) + abs(tn[t, 2])) * (1.0 + 1e-9) + 1e-12
    for k in range(_cell_of(mn2, lo[2], h, nz), _cell_of(mx2, lo[2], h, nz) + 1):
        for j in range(_cell_of(mn1, lo[1], h, ny), _cell_of(mx1, lo[1], h, ny) + 1):
            for i in range(_cell_of(mn0, lo[0], h, nx), _cell_of(mx0, lo[0], h, nx) + 1):
                cc0 = lo[0] + (i + 0.5) * h
                cc1 = lo[1] + (j + 0.5) * h
                cc2 = lo[2] + (k + 0.5) * h
                s = tn[t, 0] * cc0 + tn[t, 1] * cc1 + tn[t, 2] * cc2 - td[t]
                if abs(s) > ext:
                    continue
                c = i + nx * (j + ny * k)
                if mode == 0:
                    counts[c] += 1
                else:
                    items[fill[c]] = t
                    fill[c] += 1


@njit(cache=True)
def build_triangle_grid(tv, tn, td, lo, h, dims):
    """CSR lists (start, items) of the triangles overlapping each cell."""
    ncell = dims[0] * dims[1] * dims[2]
    nt = tv.shape[0]
    counts = np.zeros(ncell, dtype=np.int64)
    dummy = np.zeros(1, dtype=np.int64)
    for t in range(nt):
        _tri_cells(tv, tn, td, t, lo, h, dims, counts, dummy, dummy, 0)
    start = np.zeros(ncell + 1, dtype=np.int64)
    for c in range(ncell):
        start[c + 1] = start[c] + counts[c]
    items = np.empty(start[ncell], dtype=np.int64)
    fill = start[:ncell].copy()
    for t in range(nt):
        _tri_cells(tv, tn, td, t, lo, h, dims, counts, items, fill, 1)
    return start, items


@njit(cache=True)
def classify_cells(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items):
    """Per cell: 2 if triangles overlap it, else 1/0 for its centre inside/outside."""
    nx = tg_dims[0]; ny = tg_dims[1]; nz = tg_dims[2]
    flag = np.zeros(nx * ny * nz, dtype=np.int8)
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                c = i + nx * (j + ny * k)
                if tg_start[c + 1] > tg_start[c]:
                    flag[c] = 2
                else:
                    # a slightly off-centre point so the ray avoids mesh vertices/edges
                    x0 = tg_lo[0] + (i + 0.5) * tg_h
                    x1 = tg_lo[1] + (j + 0.5123456789) * tg_h
                    x2 = tg_lo[2] + (k + 0.4876543211) * tg_h
                    flag[c] = _ray_parity(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items,
                                          x0, x1, x2)
    return flag


@njit(cache=True)
def mesh_signed_distance(pts, tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag, big):
    """Distance of each point to the mesh surface, positive inside, negative outside."""
    work = np.zeros(3)
    out = np.empty(pts.shape[0])
    for i in range(pts.shape[0]):
        rl = tg_h
        while True:
            d = _mesh_clearance(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items,
                                pts[i, 0], pts[i, 1], pts[i, 2], rl, work)
            if d < rl or rl > big:
                break
            rl *= 2.0
        if _point_in_mesh(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                          pts[i, 0], pts[i, 1], pts[i, 2]):
            out[i] = d
        else:
            out[i] = -d
    return out


# ------------------------------------------------------------------------- linear algebra

@njit(cache=True)
def _solve_inplace(a, b, n):
    """Gaussian elimination with partial pivoting on a[:n,:n] x = b[:n, :]; False if singular.

    b has one or more right-hand-side columns; the solution replaces b."""
    scale = 0.0
    for i in range(n):
        for j in range(n):
            v = abs(a[i, j])
            if v > scale:
                scale = v
    if scale == 0.0:
        return False
    tiny = scale * 1e-13
    m = b.shape[1]
    for col in range(n):
        piv = col
        best = abs(a[col, col])
        for r in range(col + 1, n):
            v = abs(a[r, col])
            if v > best:
                best = v
                piv = r
        if best <= tiny:
            return False
        if piv != col:
            for j in range(n):
                tmp = a[col, j]; a[col, j] = a[piv, j]; a[piv, j] = tmp
            for j in range(m):
                tmp = b[col, j]; b[col, j] = b[piv, j]; b[piv, j] = tmp
        inv = 1.0 / a[col, col]
        for r in range(col + 1, n):
            f = a[r, col] * inv
            if f != 0.0:
                for j in range(col, n):
                    a[r, j] -= f * a[col, j]
                for j in range(m):
                    b[r, j] -= f * b[col, j]
    for col in range(n - 1, -1, -1):
        for j in range(m):
            s = b[col, j]
            for k in range(col + 1, n):
                s -= a[col, k] * b[k, j]
            b[col, j] = s / a[col, col]
    return True


@njit(cache=True)
def _obj_dist_grad(ot, oc, oq, oR, i, x, g):
    """Signed distance of x to fit object i (positive on the free side) and its gradient."""
    t = ot[i]
    if t == T_PLANE:
        g[0] = oc[i, 0]; g[1] = oc[i, 1]; g[2] = oc[i, 2]
        return oc[i, 0] * x[0] + oc[i, 1] * x[1] + oc[i, 2] * x[2] - oR[i]
    d0 = x[0] - oc[i, 0]; d1 = x[1] - oc[i, 1]; d2 = x[2] - oc[i, 2]
    if t == T_CYL_IN:
        a = d0 * oq[i, 0] + d1 * oq[i, 1] + d2 * oq[i, 2]
        d0 -= a * oq[i, 0]; d1 -= a * oq[i, 1]; d2 -= a * oq[i, 2]
    n = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if n == 0.0:
        g[0] = 0.0; g[1] = 0.0; g[2] = 0.0
        return -1e300
    if t == T_PARTICLE:
        g[0] = d0 / n; g[1] = d1 / n; g[2] = d2 / n
        return n - oR[i]
    g[0] = -d0 / n; g[1] = -d1 / n; g[2] = -d2 / n
    return oR[i] - n


@njit(cache=True)
def _newton(ot, oc, oq, oR, nobj, x, W):
    """Polish x = (centre, r) so it touches the nobj (=4) objects; returns max residual."""
    A = W[0:4, 0:4]
    B = W[4:8, 0:1]
    g = W[8, 0:3]
    res = 1e300
    for it in range(12):
        res = 0.0
        for i in range(nobj):
            f = _obj_dist_grad(ot, oc, oq, oR, i, x, g) - x[3]
            if abs(f) > res:
                res = abs(f)
            A[i, 0] = g[0]; A[i, 1] = g[1]; A[i, 2] = g[2]; A[i, 3] = -1.0
            B[i, 0] = -f
        if res < 1e-14:
            return res
        if not _solve_inplace(A, B, np.int64(4)):
            return 1e300
        step = 0.0
        for k in range(4):
            x[k] += B[k, 0]
            step += abs(B[k, 0])
        if step > 1e3:
            return 1e300
    res = 0.0
    for i in range(nobj):
        f = _obj_dist_grad(ot, oc, oq, oR, i, x, g) - x[3]
        if abs(f) > res:
            res = abs(f)
    return res


@njit(cache=True)
def _fit_sphere(ot, oc, oq, oR, P, cand, W):
    """Spheres touching the 4 objects: up to 2 candidates (cx, cy, cz, r) in cand,
    nearest to P first.  Returns their number.

    Particles and inner spheres give |x - c| = r + R_signed; planes n.x - d = r; a
    cylinder wall is replaced by its tangent plane facing P for the closed-form solve
    and enforced exactly by the Newton polish that follows.
    """
    # linear model of each object: sphere-like (centre, signed radius) or plane (n, d)
    lin_s = W[9, 0:4]      # 1 = sphere-like, 0 = plane-like
    lin_n = W[10:14, 0:3]  # centre or normal
    lin_r = W[14, 0:4]     # signed radius or plane offset
    ref = -1
    for i in range(4):
        t = ot[i]
        if t == T_PARTICLE or t == T_SPHERE_IN:
            lin_s[i] = 1.0
            lin_n[i, 0] = oc[i, 0]; lin_n[i, 1] = oc[i, 1]; lin_n[i, 2] = oc[i, 2]
            lin_r[i] = oR[i] if t == T_PARTICLE else -oR[i]
            if ref < 0:
                ref = i
        elif t == T_PLANE:
            lin_s[i] = 0.0
            lin_n[i, 0] = oc[i, 0]; lin_n[i, 1] = oc[i, 1]; lin_n[i, 2] = oc[i, 2]
            lin_r[i] = oR[i]
        else:  # cylinder wall -> tangent plane at the wall point nearest P
            d0 = P[0] - oc[i, 0]; d1 = P[1] - oc[i, 1]; d2 = P[2] - oc[i, 2]
            a = d0 * oq[i, 0] + d1 * oq[i, 1] + d2 * oq[i, 2]
            d0 -= a * oq[i, 0]; d1 -= a * oq[i, 1]; d2 -= a * oq[i, 2]
            nn = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if nn == 0.0:
                return 0
            e0 = d0 / nn; e1 = d1 / nn; e2 = d2 / nn
            lin_s[i] = 0.0
            lin_n[i, 0] = -e0; lin_n[i, 1] = -e1; lin_n[i, 2] = -e2
            lin_r[i] = -(e0 * oc[i, 0] + e1 * oc[i, 1] + e2 * oc[i, 2]) - oR[i]
    A = W[0:4, 0:4]
    B = W[4:8, 0:2]
    nc = 0
    if ref >= 0:
        c0 = lin_n[ref, 0]; c1 = lin_n[ref, 1]; c2 = lin_n[ref, 2]
        R0 = lin_r[ref]
        row = 0
        for j in range(4):
            if j == ref:
                continue
            if lin_s[j] == 1.0:
                e0 = lin_n[j, 0] - c0; e1 = lin_n[j, 1] - c1; e2 = lin_n[j, 2] - c2
                Rj = lin_r[j]
                A[row, 0] = 2.0 * e0; A[row, 1] = 2.0 * e1; A[row, 2] = 2.0 * e2
                B[row, 0] = e0 * e0 + e1 * e1 + e2 * e2 - Rj * Rj + R0 * R0
                B[row, 1] = -2.0 * (Rj - R0)
            else:
                n0 = lin_n[j, 0]; n1 = lin_n[j, 1]; n2 = lin_n[j, 2]
                A[row, 0] = n0; A[row, 1] = n1; A[row, 2] = n2
                B[row, 0] = lin_r[j] - (n0 * c0 + n1 * c1 + n2 * c2)
                B[row, 1] = 1.0
            row += 1
        if not _solve_inplace(A, B, np.int64(3)):
            return 0
        u0 = B[0, 0]; u1 = B[1, 0]; u2 = B[2, 0]
        v0 = B[0, 1]; v1 = B[1, 1]; v2 = B[2, 1]
        qa = v0 * v0 + v1 * v1 + v2 * v2 - 1.0
        qb = 2.0 * (u0 * v0 + u1 * v1 + u2 * v2 - R0)
        qc = u0 * u0 + u1 * u1 + u2 * u2 - R0 * R0
        roots = W[15, 0:2]
        nr = 0
        if abs(qa) < 1e-14:
            if qb != 0.0:
                roots[0] = -qc / qb
                nr = 1
        else:
            disc = qb * qb - 4.0 * qa * qc
            if disc < 0.0:
                return 0
            sq = np.sqrt(disc)
            # numerically stable pair of roots
            q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)
            roots[0] = q / qa
            nr = 1
            if q != 0.0:
                roots[1] = qc / q
                nr = 2
        for k in range(nr):
            r = roots[k]
            if r <= 0.0:
                continue
            cand[nc, 0] = c0 + u0 + v0 * r
            cand[nc, 1] = c1 + u1 + v1 * r
            cand[nc, 2] = c2 + u2 + v2 * r
            cand[nc, 3] = r
            nc += 1
    else:  # four planes: n.x - r = d
        B4 = W[4:8, 0:1]
        for i in range(4):
            A[i, 0] = lin_n[i, 0]; A[i, 1] = lin_n[i, 1]; A[i, 2] = lin_n[i, 2]
            A[i, 3] = -1.0
            B4[i, 0] = lin_r[i]
        if not _solve_inplace(A, B4, np.int64(4)):
            return 0
        if B4[3, 0] > 0.0:
            cand[0, 0] = B4[0, 0]; cand[0, 1] = B4[1, 0]; cand[0, 2] = B4[2, 0]
            cand[0, 3] = B4[3, 0]
            nc = 1
    if nc == 2:
        da = 0.0
        db = 0.0
        for k in range(3):
            da += (cand[0, k] - P[k]) ** 2
            db += (cand[1, k] - P[k]) ** 2
        if db < da:
            for k in range(4):
                tmp = cand[0, k]; cand[0, k] = cand[1, k]; cand[1, k] = tmp
    # exact polish (needed for cylinder walls; removes round-off of the closed form)
    out = 0
    x = W[16, 0:4]
    for k in range(nc):
        for m in range(4):
            x[m] = cand[k, m]
        res = _newton(ot, oc, oq, oR, 4, x, W)
        if res < 1e-11 and x[3] > 0.0:
            for m in range(4):
                cand[out, m] = x[m]
            out += 1
    return out


# ------------------------------------------------------------------------------ packing

@njit(cache=True)
def _inside_sphere(bnd, is_mesh, tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                   x0, x1, x2, r, work):
    for k in range(bnd.shape[0]):
        if _bnd_dist(bnd, k, x0, x1, x2) < r:
            return False
    if is_mesh:
        if _mesh_clearance(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, x0, x1, x2, r,
                           work) < r:
            return False
        if not _point_in_mesh(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                              x0, x1, x2):
            return False
    return True


@njit(cache=True)
def _point_inside(bnd, is_mesh, tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                  x0, x1, x2):
    for k in range(bnd.shape[0]):
        if _bnd_dist(bnd, k, x0, x1, x2) < 0.0:
            return False
    if is_mesh:
        return _point_in_mesh(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                              x0, x1, x2)
    return True


@njit(cache=True)
def _free(px, py, pz, pr, head, nxt, glo, gh, gd, x0, x1, x2, r, rmax):
    """True if the sphere (x, r) overlaps no particle (gap >= 0)."""
    nx = gd[0]; ny = gd[1]; nz = gd[2]
    w = r + rmax
    i0 = _cell_of(x0 - w, glo[0], gh, nx); i1 = _cell_of(x0 + w, glo[0], gh, nx)
    j0 = _cell_of(x1 - w, glo[1], gh, ny); j1 = _cell_of(x1 + w, glo[1], gh, ny)
    k0 = _cell_of(x2 - w, glo[2], gh, nz); k1 = _cell_of(x2 + w, glo[2], gh, nz)
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                p = head[i + nx * (j + ny * k)]
                while p >= 0:
                    d0 = px[p] - x0; d1 = py[p] - x1; d2 = pz[p] - x2
                    s = pr[p] + r
                    if d0 * d0 + d1 * d1 + d2 * d2 < s * s:
                        return False
                    p = nxt[p]
    return True


@njit(cache=True)
def _insert4(bd, bk, bi, d, kind, idx):
    """Keep the 4 smallest distances (sorted) in bd/bk/bi."""
    if d >= bd[3]:
        return
    j = 3
    while j > 0 and bd[j - 1] > d:
        bd[j] = bd[j - 1]; bk[j] = bk[j - 1]; bi[j] = bi[j - 1]
        j -= 1
    bd[j] = d; bk[j] = kind; bi[j] = idx


@njit(cache=True)
def _nearest4(P, reach, px, py, pz, pr, head, nxt, glo, gh, gd, rmax, bnd, is_mesh,
              tv, tn, td, tg_lo, tg_h, tg_dims, tg_start, tg_items, bd, bk, bi, work):
    """The 4 objects nearest to P (particle surfaces, boundaries, mesh facet planes) into
    bd/bk/bi (kind 0 particle, 1 boundary, 2 facet), exact for objects within `reach` of P.
    Returns True (and stops) if P lies inside a particle."""
    for k in range(4):
        bd[k] = 1e300
        bk[k] = -1
        bi[k] = -1
    nx = gd[0]; ny = gd[1]; nz = gd[2]
    w = reach + rmax
    i0 = _cell_of(P[0] - w, glo[0], gh, nx); i1 = _cell_of(P[0] + w, glo[0], gh, nx)
    j0 = _cell_of(P[1] - w, glo[1], gh, ny); j1 = _cell_of(P[1] + w, glo[1], gh, ny)
    k0 = _cell_of(P[2] - w, glo[2], gh, nz); k1 = _cell_of(P[2] + w, glo[2], gh, nz)
    for k in range(k0, k1 + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                p = head[i + nx * (j + ny * k)]
                while p >= 0:
                    d0 = px[p] - P[0]; d1 = py[p] - P[1]; d2 = pz[p] - P[2]
                    dd = d0 * d0 + d1 * d1 + d2 * d2
                    if dd < pr[p] * pr[p]:
                        return True
                    ds = np.sqrt(dd) - pr[p]
                    if ds < bd[3]:
                        _insert4(bd, bk, bi, ds, np.int64(0), p)
                    p = nxt[p]
    for b in range(bnd.shape[0]):
        _insert4(bd, bk, bi, _bnd_dist(bnd, b, P[0], P[1], P[2]), np.int64(1), b)
    if is_mesh:
        ti0 = _cell_of(P[0] - reach, tg_lo[0], tg_h, tg_dims[0])
        ti1 = _cell_of(P[0] + reach, tg_lo[0], tg_h, tg_dims[0])
        tj0 = _cell_of(P[1] - reach, tg_lo[1], tg_h, tg_dims[1])
        tj1 = _cell_of(P[1] + reach, tg_lo[1], tg_h, tg_dims[1])
        tk0 = _cell_of(P[2] - reach, tg_lo[2], tg_h, tg_dims[2])
        tk1 = _cell_of(P[2] + reach, tg_lo[2], tg_h, tg_dims[2])
        for k in range(tk0, tk1 + 1):
            for j in range(tj0, tj1 + 1):
                for i in range(ti0, ti1 + 1):
                    c = i + tg_dims[0] * (j + tg_dims[1] * k)
                    for m in range(tg_start[c], tg_start[c + 1]):
                        t = tg_items[m]
                        dt = _tri_dist(tv, t, P[0], P[1], P[2], work)
                        if dt >= bd[3]:
                            continue
                        # one entry per facet plane (coplanar facets are the same plane)
                        dup = -1
                        for q in range(4):
                            if bk[q] == 2:
                                t2 = bi[q]
                                if t2 == t or (abs(tn[t2, 0] - tn[t, 0]) < 1e-9 and
                                               abs(tn[t2, 1] - tn[t, 1]) < 1e-9 and
                                               abs(tn[t2, 2] - tn[t, 2]) < 1e-9 and
                                               abs(td[t2] - td[t]) < 1e-9):
                                    dup = q
                                    break
                        if dup >= 0:
                            if dt < bd[dup]:
                                for q in range(dup, 3):
                                    bd[q] = bd[q + 1]; bk[q] = bk[q + 1]; bi[q] = bi[q + 1]
                                bd[3] = 1e300; bk[3] = -1; bi[3] = -1
                                _insert4(bd, bk, bi, dt, np.int64(2), t)
                            continue
                        _insert4(bd, bk, bi, dt, np.int64(2), t)
    return False


@njit(cache=True)
def pack_kernel(bnd, is_mesh, tv, tn, td, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                lo, hi, rmin, rmax, seed, max_fails, reach, seed_lattice, cap0):
    """Insertion packing (in the manner of GenGeo's InsertGenerator3D).

    1. Seeding: one sphere per site of a hexagonal close-packed lattice of spacing 2*rmax
       over the bounding box, radius uniform in [rmin, rmax], moved randomly within its
       site's rmax-ball, kept if inside the shape.
    2. Filling: repeatedly draw a uniform random point P inside the shape, take the 4
       nearest objects (particle surfaces, boundary surfaces, mesh facets), fit the sphere
       touching all four, keep it if rmin <= r <= rmax, inside and overlap-free.  Stop
       after max_fails consecutive failed tries.

    Returns positions (n,3), radii (n,), number of seeds, number of tries.
    """
    np.random.seed(seed)
    work = np.zeros(3)
    W = np.zeros((17, 4))
    cand = np.zeros((2, 4))
    P = np.zeros(3)
    ot = np.zeros(4, dtype=np.int64)
    oc = np.zeros((4, 3))
    oq = np.zeros((4, 3))
    oR = np.zeros(4)
    bd = np.empty(4)
    bk = np.empty(4, dtype=np.int64)
    bi = np.empty(4, dtype=np.int64)

    # particle grid: cell size rmax, a margin of one cell around the box
    gh = rmax
    glo = np.empty(3)
    gd = np.empty(3, dtype=np.int64)
    for k in range(3):
        glo[k] = lo[k] - gh
        gd[k] = int(np.ceil((hi[k] - lo[k]) / gh)) + 2
    ncell = gd[0] * gd[1] * gd[2]
    head = np.full(ncell, -1, dtype=np.int64)
    cap = max(cap0, 64)
    px = np.empty(cap); py = np.empty(cap); pz = np.empty(cap); pr = np.empty(cap)
    nxt = np.empty(cap, dtype=np.int64)
    n = 0

    # ---- 1. seeds on an HCP lattice
    if seed_lattice:
        a = 2.0 * rmax
        dy = np.sqrt(3.0) * rmax
        dz = 2.0 * np.sqrt(6.0) / 3.0 * rmax
        kmax = int((hi[2] - lo[2]) / dz) + 2
        jmax = int((hi[1] - lo[1]) / dy) + 2
        imax = int((hi[0] - lo[0]) / a) + 2
        for kk in range(kmax):
            for jj in range(jmax):
                for ii in range(imax):
                    sx = lo[0] + rmax + a * ii + rmax * ((jj + kk) % 2)
                    sy = lo[1] + rmax + dy * (jj + (kk % 2) / 3.0)
                    sz = lo[2] + rmax + dz * kk
                    r = rmin + (rmax - rmin) * np.random.random()
                    # random offset within the site's rmax-ball (uniform direction)
                    u = 2.0 * np.random.random() - 1.0
                    ph = 2.0 * np.pi * np.random.random()
                    s = np.sqrt(max(0.0, 1.0 - u * u))
                    m = (rmax - r) * np.random.random() * (1.0 - 1e-9)
                    x0 = sx + m * s * np.cos(ph)
                    x1 = sy + m * s * np.sin(ph)
                    x2 = sz + m * u
                    if x0 > hi[0] or x1 > hi[1] or x2 > hi[2]:
                        continue
                    if not _inside_sphere(bnd, is_mesh, tv, tg_lo, tg_h, tg_dims, tg_start,
                                          tg_items, tg_flag, x0, x1, x2, r, work):
                        continue
                    if not _free(px, py, pz, pr, head, nxt, glo, gh, gd, x0, x1, x2, r, rmax):
                        continue
                    if n == cap:
                        nn = np.int64(n)    # not a literal: _grow compiled once per dtype
                        px = _grow(px, nn); py = _grow(py, nn); pz = _grow(pz, nn)
                        pr = _grow(pr, nn); nxt = _grow(nxt, nn); cap = px.shape[0]
                    px[n] = x0; py[n] = x1; pz[n] = x2; pr[n] = r
                    linked_insert(head, nxt, n, x0, x1, x2, glo, gh, gd)
                    n += 1
    nseed = n

    # ---- 2. fill in
    fails = 0
    tries = 0
    nb = bnd.shape[0]
    ext0 = hi[0] - lo[0]; ext1 = hi[1] - lo[1]; ext2 = hi[2] - lo[2]
    while fails < max_fails:
        # a random point inside the shape
        while True:
            P[0] = lo[0] + ext0 * np.random.random()
            P[1] = lo[1] + ext1 * np.random.random()
            P[2] = lo[2] + ext2 * np.random.random()
            if _point_inside(bnd, is_mesh, tv, tg_lo, tg_h, tg_dims, tg_start, tg_items,
                             tg_flag, P[0], P[1], P[2]):
                break
        tries += 1
        fails += 1
        # the 4 nearest objects: a tight search first, widened when it cannot be exact
        if _nearest4(P, reach, px, py, pz, pr, head, nxt, glo, gh, gd, rmax, bnd, is_mesh,
                     tv, tn, td, tg_lo, tg_h, tg_dims, tg_start, tg_items, bd, bk, bi, work):
            continue  # P lies in an existing particle: a failed try
        if bd[3] > reach:
            _nearest4(P, min(bd[3], 4.0 * rmax), px, py, pz, pr, head, nxt, glo, gh, gd, rmax,
                      bnd, is_mesh, tv, tn, td, tg_lo, tg_h, tg_dims, tg_start, tg_items,
                      bd, bk, bi, work)
        if bk[3] < 0:
            continue
        # the four fit objects
        for q in range(4):
            idx = bi[q]
            if bk[q] == 0:
                ot[q] = T_PARTICLE
                oc[q, 0] = px[idx]; oc[q, 1] = py[idx]; oc[q, 2] = pz[idx]
                oR[q] = pr[idx]
            elif bk[q] == 1:
                ot[q] = int(bnd[idx, 0])
                oc[q, 0] = bnd[idx, 1]; oc[q, 1] = bnd[idx, 2]; oc[q, 2] = bnd[idx, 3]
                oq[q, 0] = bnd[idx, 4]; oq[q, 1] = bnd[idx, 5]; oq[q, 2] = bnd[idx, 6]
                oR[q] = bnd[idx, 7]
            else:
                ot[q] = T_PLANE
                oc[q, 0] = tn[idx, 0]; oc[q, 1] = tn[idx, 1]; oc[q, 2] = tn[idx, 2]
                oR[q] = td[idx]
        nc = _fit_sphere(ot, oc, oq, oR, P, cand, W)
        for q in range(nc):
            r = cand[q, 3] - SHRINK
            if r < rmin or r > rmax:
                continue
            x0 = cand[q, 0]; x1 = cand[q, 1]; x2 = cand[q, 2]
            ok = True
            for b in range(nb):
                if _bnd_dist(bnd, b, x0, x1, x2) < r:
                    ok = False
                    break
            if not ok:
                continue
            if not _free(px, py, pz, pr, head, nxt, glo, gh, gd, x0, x1, x2, r, rmax):
                continue
            if is_mesh:
                if _mesh_clearance(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items,
                                   x0, x1, x2, r, work) < r:
                    continue
                if not _point_in_mesh(tv, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag,
                                      x0, x1, x2):
                    continue
            if n == cap:
                nn = np.int64(n)    # not a literal: _grow compiled once per dtype
                px = _grow(px, nn); py = _grow(py, nn); pz = _grow(pz, nn)
                pr = _grow(pr, nn); nxt = _grow(nxt, nn); cap = px.shape[0]
            px[n] = x0; py[n] = x1; pz[n] = x2; pr[n] = r
            linked_insert(head, nxt, n, x0, x1, x2, glo, gh, gd)
            n += 1
            fails = 0
            break
    pos = np.empty((n, 3))
    for i in range(n):
        pos[i, 0] = px[i]; pos[i, 1] = py[i]; pos[i, 2] = pz[i]
    return pos, pr[:n].copy(), nseed, tries


# ------------------------------------------------------------------------------- cracks

@njit(cache=True)
def crack_cut(pos, bonds, centres, normals, u_axes, v_axes, halves):
    """Mask of bonds whose centre-to-centre segment crosses one of the square cracks.

    Crack c: centre, unit normal, in-plane unit axes u, v, half side."""
    m = bonds.shape[0]
    nc = centres.shape[0]
    cut = np.zeros(m, dtype=np.bool_)
    for b in range(m):
        i = bonds[b, 0]
        j = bonds[b, 1]
        a0 = pos[i, 0]; a1 = pos[i, 1]; a2 = pos[i, 2]
        e0 = pos[j, 0] - a0; e1 = pos[j, 1] - a1; e2 = pos[j, 2] - a2
        blen = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        m0 = a0 + 0.5 * e0; m1 = a1 + 0.5 * e1; m2 = a2 + 0.5 * e2
        for c in range(nc):
            h = halves[c]
            # quick reject: bond within reach of the square at all?
            q0 = m0 - centres[c, 0]; q1 = m1 - centres[c, 1]; q2 = m2 - centres[c, 2]
            lim = 1.4142135623730951 * h + 0.5 * blen
            if q0 * q0 + q1 * q1 + q2 * q2 > lim * lim:
                continue
            n0 = normals[c, 0]; n1 = normals[c, 1]; n2 = normals[c, 2]
            sa = (a0 - centres[c, 0]) * n0 + (a1 - centres[c, 1]) * n1 + (a2 - centres[c, 2]) * n2
            se = e0 * n0 + e1 * n1 + e2 * n2
            sb = sa + se
            if (sa > 0.0 and sb > 0.0) or (sa < 0.0 and sb < 0.0) or se == 0.0:
                continue
            t = -sa / se
            y0 = a0 + t * e0 - centres[c, 0]
            y1 = a1 + t * e1 - centres[c, 1]
            y2 = a2 + t * e2 - centres[c, 2]
            if abs(y0 * u_axes[c, 0] + y1 * u_axes[c, 1] + y2 * u_axes[c, 2]) > h:
                continue
            if abs(y0 * v_axes[c, 0] + y1 * v_axes[c, 1] + y2 * v_axes[c, 2]) > h:
                continue
            cut[b] = True
            break
    return cut
