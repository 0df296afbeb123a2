"""Frictional contacts between unbonded spheres (docs/model.md §4), ESyS RotFriction as in
its binary."""
import math

import numpy as np
from numba import njit, prange

from .vec import cross, dot, norm


@njit(cache=True)
def frictional_contact(x1, x2, v1, v2, w1, w2, r1, r2, T, youngs, poisson, mu_s, mu_d, dt):
    """One contact step. Returns (F1, M1, M2, T_new, energy, touching).

    F1 acts on particle 1 (-F1 on 2). kn = pi Y (L0/2)^2/L0, ks = pi G (L0/2)^2/L0;
    the tangential spring T grows by ks*ds (ds: tangential relative motion of the contact
    point) and is scaled to mu_d*N when it exceeds mu_s*N (threshold as ESyS 2.3.5's binary).
    """
    l0 = r1 + r2
    dx = (x1[0] - x2[0], x1[1] - x2[1], x1[2] - x2[2])
    d = norm(dx)
    zero = (0.0, 0.0, 0.0)
    if d >= l0 or d == 0.0:
        return zero, zero, zero, zero, 0.0, False
    n = (dx[0] / d, dx[1] / d, dx[2] / d)
    kn = math.pi * youngs * 0.25 * l0
    ks = kn / (2.0 * (1.0 + poisson))
    fn = kn * (l0 - d)
    f = r2 / l0
    c = (x2[0] + f * dx[0], x2[1] + f * dx[1], x2[2] + f * dx[2])
    a1 = (c[0] - x1[0], c[1] - x1[1], c[2] - x1[2])
    a2 = (c[0] - x2[0], c[1] - x2[1], c[2] - x2[2])
    wa1 = cross(w1, a1)
    wa2 = cross(w2, a2)
    ds = ((v2[0] + wa2[0] - v1[0] - wa1[0]) * dt, (v2[1] + wa2[1] - v1[1] - wa1[1]) * dt,
          (v2[2] + wa2[2] - v1[2] - wa1[2]) * dt)
    dn = dot(ds, n)
    Tn = (T[0] + ks * (ds[0] - dn * n[0]), T[1] + ks * (ds[1] - dn * n[1]),
          T[2] + ks * (ds[2] - dn * n[2]))
    t = norm(Tn)
    if t > mu_s * fn:
        s = mu_d * fn / t
        Tn = (Tn[0] * s, Tn[1] * s, Tn[2] * s)
        t = mu_d * fn
    F1 = (fn * n[0] + Tn[0], fn * n[1] + Tn[1], fn * n[2] + Tn[2])
    M1 = cross(a1, Tn)
    M2 = cross(a2, (-Tn[0], -Tn[1], -Tn[2]))
    energy = 0.5 * fn * fn / kn + 0.5 * t * t / ks
    return F1, M1, M2, Tn, energy, True


CONTACT_CHUNK = 256    # particles per parallel chunk (fixed: deterministic energy sums)


@njit(cache=True)
def contact_chunks(n):
    """The number of chunks of CONTACT_CHUNK particles of n (at least 1)."""
    return max(1, (n + CONTACT_CHUNK - 1) // CONTACT_CHUNK)


@njit(cache=True, parallel=True)
def contact_forces(x, v, w, r, cj, ptr, idx, side, T, youngs, poisson, mu_s, mu_d,
                   dt, load, live, cenergy, owner, me, cpart):
    """Every pair that can touch, threaded over chunks of CONTACT_CHUNK particles: per
    particle the entries of side 0 in its CSR (neighbours.fill_adjacency: the pairs with
    no bond, or, without `delay`, a broken one), in ascending pair order. The pairs
    joined by an intact bond are not in the CSR, so the loop never visits them (~90 % of
    the candidates of an intact specimen).

    A touching pair writes its row of loads (F1 on its first particle, -F1 on the second,
    M1, M2) and is marked live; a pair that stops touching is cleared (its tangential
    spring resets). cpart[c] (contact_chunks(n) rows) = (energy, touching count) of chunk
    c over pairs whose first particle has owner `me`."""
    for c in prange(contact_chunks(len(ptr) - 1)):
        esum = 0.0
        nt = 0
        for ii in range(c * CONTACT_CHUNK, min(len(ptr) - 1, (c + 1) * CONTACT_CHUNK)):
            i = np.uint64(ii)       # unsigned: no negative-index fix-up on each load
            for s in range(ptr[i], ptr[i + np.uint64(1)]):
                if side[s] != 0:
                    continue
                p = np.uint64(idx[s])
                j = np.uint64(cj[p])
                # frictional_contact's own distance test first, so that the pairs that do
                # not touch (most of them) read only the two positions
                d0 = x[i, 0] - x[j, 0]
                d1 = x[i, 1] - x[j, 1]
                d2 = x[i, 2] - x[j, 2]
                d = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                touching = False
                if d < r[i] + r[j] and d != 0.0:
                    F1, M1, M2, Tn, e, touching = frictional_contact(
                        (x[i, 0], x[i, 1], x[i, 2]), (x[j, 0], x[j, 1], x[j, 2]),
                        (v[i, 0], v[i, 1], v[i, 2]), (v[j, 0], v[j, 1], v[j, 2]),
                        (w[i, 0], w[i, 1], w[i, 2]), (w[j, 0], w[j, 1], w[j, 2]),
                        r[i], r[j], (T[p, 0], T[p, 1], T[p, 2]), youngs, poisson, mu_s,
                        mu_d, dt)
                if touching:
                    for q in range(3):
                        load[p, q] = F1[q]
                        load[p, 3 + q] = M1[q]
                        load[p, 6 + q] = M2[q]
                        T[p, q] = Tn[q]
                    live[p] = 1
                    cenergy[p] = e
                    if owner[i] == me:
                        esum += e
                        nt += 1
                else:
                    if T[p, 0] != 0.0 or T[p, 1] != 0.0 or T[p, 2] != 0.0:
                        for q in range(3):
                            T[p, q] = 0.0
                    if live[p]:
                        live[p] = 0
                        cenergy[p] = 0.0
        cpart[c, 0] = esum
        cpart[c, 1] = nt
