"""The time loop (SPEC 3.1 order, as ESyS): per step
1. pre-step: move a kinematic ball by f(k) v0 dt,
2. update interactions: remove bonds whose criterion exceeded 1 in the previous step,
   rebuild the neighbour list if a particle moved more than skin/2,
3. forces: bonds, contacts, rod, ball, gravity (per-interaction results gathered per
   particle: race-free and independent of the thread count),
4. integrate (semi-implicit Euler), record.
"""
import math

import numpy as np
from numba import njit, prange

from .bonds import bond_forces
from .contacts import contact_forces
from .neighbours import adjacency, build_pairs, carry_history, find_pair_bonds
from .state import (
    B_FX,
    B_FY,
    B_FZ,
    B_VX,
    B_VY,
    B_VZ,
    B_WORK,
    B_X,
    B_Y,
    B_Z,
    BALL_DYNAMIC,
    BALL_KINEMATIC,
    BALL_NONE,
    I_BALL_MODE,
    I_CONTACT_DELAY,
    I_CONTACTS,
    I_ROD_CONTACT,
    I_ROD_REBOND,
    P_BALL_M,
    P_BALL_R,
    P_BALL_RAMP,
    P_BALL_V0,
    P_CNU,
    P_CY,
    P_DT,
    P_GX,
    P_GY,
    P_GZ,
    P_KE_LIMIT,
    P_MU_D,
    P_MU_S,
    P_RMAX,
    P_ROD_BAND,
    P_SKIN,
    P_WALL_RAMP,
    ST_BLOWUP,
    ST_BUFFER_FULL,
    ST_DONE,
    Contacts,
)
from .walls import ball_contact_force, platen_glue_force, rod_force

# per-particle scratch columns, reduced every step
(S_ROD_F, S_ROD_E, S_BFX, S_BFY, S_BFZ, S_BALL_E, S_KE, S_KROT, S_PE, S_DISP2,
 S_TOP_F) = range(11)
N_SCRATCH = 11
# integer run state (istate)
IS_REBUILD, IS_NREBUILD, IS_BROKEN = range(3)
N_ISTATE = 3
_CHUNK = 2048


@njit(cache=True)
def ball_step(mode, ball, prm, fbx, fby, fbz, dyb):
    """The ball's part of a step, once the force (fbx, fby, fbz) of the specimen on it is
    known: the work of a kinematic ball that moved by dyb, or the semi-implicit Euler step
    of a free ball. Returns a free ball's kinetic energy (at mid-step, as the particles')
    and gravity potential; zeros otherwise."""
    dt = prm[P_DT]
    ball_ke = 0.0
    ball_pe = 0.0
    if mode == BALL_KINEMATIC:
        # work of the prescribed motion on the specimen (trapezoid in force)
        ball[B_WORK] += -0.5 * (ball[B_FY] + fby) * dyb
    elif mode == BALL_DYNAMIC:
        mb = prm[P_BALL_M]
        ax = fbx / mb + prm[P_GX]
        ay = fby / mb + prm[P_GY]
        az = fbz / mb + prm[P_GZ]
        ball_ke = 0.5 * mb * ((ball[B_VX] + 0.5 * ax * dt) ** 2
                              + (ball[B_VY] + 0.5 * ay * dt) ** 2
                              + (ball[B_VZ] + 0.5 * az * dt) ** 2)
        ball_pe = -mb * (prm[P_GX] * ball[B_X] + prm[P_GY] * ball[B_Y]
                         + prm[P_GZ] * ball[B_Z])
        ball[B_VX] += (fbx / mb + prm[P_GX]) * dt
        ball[B_VY] += (fby / mb + prm[P_GY]) * dt
        ball[B_VZ] += (fbz / mb + prm[P_GZ]) * dt
        ddx = ball[B_VX] * dt
        ddy = ball[B_VY] * dt
        ddz = ball[B_VZ] * dt
        ball[B_X] += ddx
        ball[B_Y] += ddy
        ball[B_Z] += ddz
        ball[B_WORK] -= (fbx * ddx + fby * ddy + fbz * ddz)
    ball[B_FX] = fbx
    ball[B_FY] = fby
    ball[B_FZ] = fbz
    return ball_ke, ball_pe


@njit(cache=True)
def write_record(row, k, dt, ball, wall_d, rod_f, top_f, rod_e, ball_e, intact, ke, krot,
                 bond_e, bond_elastic_e, contact_e, touching, pe, ball_ke):
    """One row of the recorded series, in the order of state.CHANNELS."""
    row[0] = k
    row[1] = k * dt
    row[2] = rod_f
    row[3] = ball[B_FX]
    row[4] = ball[B_FY]
    row[5] = ball[B_FZ]
    row[6] = ball[B_Y]
    row[7] = ball[B_VY]
    row[8] = intact
    row[9] = ke
    row[10] = krot
    row[11] = bond_e
    row[12] = contact_e
    row[13] = rod_e
    row[14] = ball_e
    row[15] = pe
    row[16] = ball[B_WORK]
    row[17] = ball_ke
    row[18] = touching
    row[19] = bond_elastic_e
    row[20] = top_f
    row[21] = wall_d[0]
    row[22] = wall_d[1]


@njit(cache=True, inline="always")
def gather_pair_loads(i, ptr, idx, side, F, M, fx, fy, fz, mx, my, mz):
    """Add the forces and moments of particle i's pairs (bonds or contacts, through the
    CSR ptr/idx/side) to the running sums, in CSR order: the same order on every thread
    count and rank. A pair's force acts +F on its first particle, -F on its second; M
    holds the moment on each (columns 0-2 and 3-5)."""
    for s in range(ptr[i], ptr[i + 1]):
        b = idx[s]
        if side[s] == 0:
            fx += F[b, 0]
            fy += F[b, 1]
            fz += F[b, 2]
            mx += M[b, 0]
            my += M[b, 1]
            mz += M[b, 2]
        else:
            fx -= F[b, 0]
            fy -= F[b, 1]
            fz -= F[b, 2]
            mx += M[b, 3]
            my += M[b, 4]
            mz += M[b, 5]
    return fx, fy, fz, mx, my, mz


@njit(cache=True)
def kinematic_ball_step(k, ramp_steps, v0, dt):
    """Ball displacement (downward, mm) at the start of step k: f(k) v0 dt, f = min(k/ramp, 1)."""
    f = 1.0 if ramp_steps <= 0 else min(k / ramp_steps, 1.0)
    return f * v0 * dt


@njit(cache=True)
def rebuild_contacts(x, r, skin, rmax, bi, bj, bptr, bidx, bside, alive, C):
    """New candidate-pair list with the tangential history carried over."""
    ci, cj = build_pairs(x, r, skin, rmax)
    T = carry_history(C.i, C.j, C.T, ci, cj)
    cbond = find_pair_bonds(ci, cj, bptr, bidx, bside, bi, bj)
    for p in range(len(cbond)):
        if cbond[p] >= 0 and not alive[cbond[p]]:
            cbond[p] = -1
    ptr, idx, side = adjacency(x.shape[0], ci, cj)
    k = len(ci)
    return Contacts(ci, cj, cbond, T, np.zeros((k, 3)), np.zeros((k, 6)), np.zeros(k),
                    ptr, idx, side, x.copy())


@njit(cache=True)
def pick_rod_bonded(x, tagged, band, bonded):
    """ESyS re-pick (SPEC 3.4 esys_rebond): tagged particles whose centre is within band."""
    for i in range(x.shape[0]):
        bonded[i] = 1 if (tagged[i] and x[i, 1] < band) else 0


@njit(cache=True, inline="always")
def particle_step(i, x, v, q, w, Fp, Mp, P, B, C, W, c, ball_r, gx, gy, gz, dt, mode,
                  use_contacts, rod_contact, d_bottom, d_top, scratch):
    """Gather the forces on particle i (bond-index, then contact-pair order), add rod,
    ball and gravity, integrate (SPEC 3.1), fill its scratch row."""
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    fx, fy, fz, mx, my, mz = gather_pair_loads(i, B.ptr, B.idx, B.side, B.F, B.M,
                                               fx, fy, fz, mx, my, mz)
    if use_contacts:
        fx, fy, fz, mx, my, mz = gather_pair_loads(i, C.ptr, C.idx, C.side, C.F, C.M,
                                                   fx, fy, fz, mx, my, mz)
    fr, er = rod_force(x[i, 1], P.x0[i, 1], P.r[i], W.rod_k[i], W.rod_bonded[i] != 0,
                       rod_contact, d_bottom)
    fy += fr
    ft = 0.0
    if W.top_bonded[i]:
        ft, et = platen_glue_force(x[i, 1], P.x0[i, 1], W.rod_k[i], d_top)
        fy += ft
        er += et
    bfx = 0.0
    bfy = 0.0
    bfz = 0.0
    be = 0.0
    if mode != BALL_NONE:
        bf, be = ball_contact_force((x[i, 0], x[i, 1], x[i, 2]), P.r[i], c, ball_r,
                                    W.ball_k[i])
        bfx, bfy, bfz = bf
        fx += bfx
        fy += bfy
        fz += bfz
    m = P.m[i]
    fx += m * gx
    fy += m * gy
    fz += m * gz
    Fp[i, 0] = fx
    Fp[i, 1] = fy
    Fp[i, 2] = fz
    Mp[i, 0] = mx
    Mp[i, 1] = my
    Mp[i, 2] = mz
    pe = -m * (gx * x[i, 0] + gy * x[i, 1] + gz * x[i, 2])
    # semi-implicit Euler
    a = dt / m
    # kinetic energies at the step (mid-point of the velocities before and after the
    # update), consistent with the potentials at x_n
    va0 = v[i, 0] + 0.5 * fx * a
    va1 = v[i, 1] + 0.5 * fy * a
    va2 = v[i, 2] + 0.5 * fz * a
    v[i, 0] += fx * a
    v[i, 1] += fy * a
    v[i, 2] += fz * a
    x[i, 0] += v[i, 0] * dt
    x[i, 1] += v[i, 1] * dt
    x[i, 2] += v[i, 2] * dt
    ai = dt / P.inertia[i]
    wa0 = w[i, 0] + 0.5 * mx * ai
    wa1 = w[i, 1] + 0.5 * my * ai
    wa2 = w[i, 2] + 0.5 * mz * ai
    w[i, 0] += mx * ai
    w[i, 1] += my * ai
    w[i, 2] += mz * ai
    # q += dt/2 (0, w) (x) q, then normalise
    q0, q1, q2, q3 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
    w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
    h = 0.5 * dt
    n0 = q0 + h * (-w0 * q1 - w1 * q2 - w2 * q3)
    n1 = q1 + h * (w0 * q0 + w1 * q3 - w2 * q2)
    n2 = q2 + h * (-w0 * q3 + w1 * q0 + w2 * q1)
    n3 = q3 + h * (w0 * q2 - w1 * q1 + w2 * q0)
    inv = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
    q[i, 0] = n0 * inv
    q[i, 1] = n1 * inv
    q[i, 2] = n2 * inv
    q[i, 3] = n3 * inv
    d0 = x[i, 0] - C.x_build[i, 0]
    d1 = x[i, 1] - C.x_build[i, 1]
    d2 = x[i, 2] - C.x_build[i, 2]
    scratch[i, S_ROD_F] = fr
    scratch[i, S_ROD_E] = er
    scratch[i, S_BFX] = -bfx
    scratch[i, S_BFY] = -bfy
    scratch[i, S_BFZ] = -bfz
    scratch[i, S_BALL_E] = be
    scratch[i, S_KE] = 0.5 * m * (va0 * va0 + va1 * va1 + va2 * va2)
    scratch[i, S_KROT] = 0.5 * P.inertia[i] * (wa0 * wa0 + wa1 * wa1 + wa2 * wa2)
    scratch[i, S_PE] = pe
    scratch[i, S_DISP2] = d0 * d0 + d1 * d1 + d2 * d2
    scratch[i, S_TOP_F] = -ft


@njit(cache=True, parallel=True)
def update_particles(P, B, C, W, ball, prm, iprm, scratch):
    """Gather forces per particle, add rod, ball and gravity, integrate (SPEC 3.1)."""
    dt = prm[P_DT]
    mode = iprm[I_BALL_MODE]
    use_contacts = iprm[I_CONTACTS] != 0
    rod_contact = iprm[I_ROD_CONTACT] != 0
    c = (ball[B_X], ball[B_Y], ball[B_Z])
    ball_r = prm[P_BALL_R]
    gx, gy, gz = prm[P_GX], prm[P_GY], prm[P_GZ]
    d_bottom = W.wall_d[0]
    d_top = W.wall_d[1]
    # arrays are taken out of the named tuples first: numba drops writes made through a
    # named-tuple field inside prange
    x, v, q, w, Fp, Mp = P.x, P.v, P.q, P.w, P.F, P.M
    for i in prange(x.shape[0]):
        particle_step(i, x, v, q, w, Fp, Mp, P, B, C, W, c, ball_r, gx, gy, gz, dt, mode,
                      use_contacts, rod_contact, d_bottom, d_top, scratch)


@njit(cache=True, parallel=True)
def update_particles_ids(P, B, C, W, ball, prm, iprm, scratch, ids):
    """update_particles for the particles `ids` only (a domain's own: silcsim.engine.mpi)."""
    dt = prm[P_DT]
    mode = iprm[I_BALL_MODE]
    use_contacts = iprm[I_CONTACTS] != 0
    rod_contact = iprm[I_ROD_CONTACT] != 0
    c = (ball[B_X], ball[B_Y], ball[B_Z])
    ball_r = prm[P_BALL_R]
    gx, gy, gz = prm[P_GX], prm[P_GY], prm[P_GZ]
    d_bottom = W.wall_d[0]
    d_top = W.wall_d[1]
    x, v, q, w, Fp, Mp = P.x, P.v, P.q, P.w, P.F, P.M
    for s in prange(len(ids)):
        particle_step(ids[s], x, v, q, w, Fp, Mp, P, B, C, W, c, ball_r, gx, gy, gz, dt,
                      mode, use_contacts, rod_contact, d_bottom, d_top, scratch)


@njit(cache=True, parallel=True)
def chunked_column_sums(a, maxcol):
    """Column sums of a (n, k) array in fixed chunks (deterministic for any thread count);
    column maxcol (if >= 0) is reduced by max instead."""
    n, k = a.shape
    nch = (n + _CHUNK - 1) // _CHUNK
    part = np.zeros((nch, k))
    for c in prange(nch):
        lo = c * _CHUNK
        hi = min(n, lo + _CHUNK)
        for i in range(lo, hi):
            for j in range(k):
                if j == maxcol:
                    part[c, j] = max(part[c, j], a[i, j])
                else:
                    part[c, j] += a[i, j]
    out = np.zeros(k)
    for c in range(nch):
        for j in range(k):
            if j == maxcol:
                out[j] = max(out[j], part[c, j])
            else:
                out[j] += part[c, j]
    return out


@njit(cache=True, parallel=True)
def chunked_sum(a):
    n = a.shape[0]
    nch = (n + _CHUNK - 1) // _CHUNK
    part = np.zeros(nch)
    for c in prange(nch):
        s = 0.0
        for i in range(c * _CHUNK, min(n, (c + 1) * _CHUNK)):
            s += a[i]
        part[c] = s
    s = 0.0
    for c in range(nch):
        s += part[c]
    return s


@njit(cache=True)
def advance(P, B, C, W, ball, prm, iprm, istate, step0, nsteps, rec, rec_every, nrec, scratch):
    """Run up to nsteps steps from global step index step0.

    Returns (status, steps_done, nrec, C): C is the (possibly rebuilt) contact list.
    Stops early when the record buffer is full or the run blows up.
    """
    dt = prm[P_DT]
    mode = iprm[I_BALL_MODE]
    skin = prm[P_SKIN]
    half_skin2 = 0.25 * skin * skin
    nb = len(B.i)
    use_contacts = iprm[I_CONTACTS] != 0
    for s in range(nsteps):
        k = step0 + s
        dyb = 0.0
        if mode == BALL_KINEMATIC:
            dyb = -kinematic_ball_step(k, prm[P_BALL_RAMP], prm[P_BALL_V0], dt)
            ball[B_Y] += dyb
            ball[B_VY] = dyb / dt
        # prescribed platen motion (UCS / tension): ramped like the ball
        for wi in range(2):
            if W.wall_v[wi] != 0.0:
                W.wall_d[wi] += kinematic_ball_step(k, prm[P_WALL_RAMP], W.wall_v[wi], dt)
        # bonds that failed in the previous step are removed now
        for b in range(nb):
            if B.alive[b] and B.crit[b] > 1.0:
                B.alive[b] = 0
                B.break_step[b] = k
                istate[IS_BROKEN] += 1
        if istate[IS_REBUILD]:
            if use_contacts:
                C = rebuild_contacts(P.x, P.r, skin, prm[P_RMAX], B.i, B.j, B.ptr, B.idx,
                                     B.side, B.alive, C)
            else:
                C.x_build[:, :] = P.x
            if iprm[I_ROD_REBOND]:
                pick_rod_bonded(P.x, W.rod_tagged, prm[P_ROD_BAND], W.rod_bonded)
            istate[IS_REBUILD] = 0
            istate[IS_NREBUILD] += 1
        bond_forces(P.x, P.q, B.i, B.j, B.D, B.const, B.alive, B.F, B.M, B.crit, B.energy,
                    B.bend)
        if use_contacts:
            contact_forces(P.x, P.v, P.w, P.r, C.i, C.j, C.bond, B.alive,
                           iprm[I_CONTACT_DELAY] != 0, C.T, prm[P_CY],
                           prm[P_CNU], prm[P_MU_S], prm[P_MU_D], dt, C.F, C.M, C.energy)
        update_particles(P, B, C, W, ball, prm, iprm, scratch)
        sums = chunked_column_sums(scratch, S_DISP2)
        fbx, fby, fbz = sums[S_BFX], sums[S_BFY], sums[S_BFZ]
        ball_ke, ball_pe = ball_step(mode, ball, prm, fbx, fby, fbz, dyb)
        if sums[S_DISP2] > half_skin2:
            istate[IS_REBUILD] = 1
        ke = sums[S_KE] + sums[S_KROT]
        if not (ke < prm[P_KE_LIMIT]):  # NaN or exploding
            return ST_BLOWUP, s + 1, nrec, C
        if k % rec_every == 0:
            ce = 0.0
            nt = 0
            if use_contacts:
                ce = chunked_sum(C.energy)
                for p in range(len(C.i)):
                    if C.energy[p] > 0.0:
                        nt += 1
            bond_e = chunked_sum(B.energy)
            write_record(rec[nrec], k, dt, ball, W.wall_d, sums[S_ROD_F], sums[S_TOP_F],
                         sums[S_ROD_E], sums[S_BALL_E], nb - istate[IS_BROKEN], sums[S_KE],
                         sums[S_KROT], bond_e, bond_e + chunked_sum(B.bend), ce, nt,
                         sums[S_PE] + ball_pe, ball_ke)
            nrec += 1
            if nrec == rec.shape[0]:
                return ST_BUFFER_FULL, s + 1, nrec, C
    return ST_DONE, nsteps, nrec, C
