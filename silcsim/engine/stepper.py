"""The time step (docs/model.md §2 order, as ESyS), written once for the serial and the MPI run.

A step is three stages. The serial `advance` runs them back to back in one compiled loop
over all particles; silcsim.engine.mpi runs the same functions over a rank's own
particles, bonds and pairs, with communication between them:

1. `step_start`: move a kinematic ball / the platens by f(k) v0 dt; remove the bonds
   whose criterion exceeded 1 in the previous step. Then, when flagged, the list update
   (`list_event`: a rebuild, or a refresh of the moved particles' pairs; serial:
   `refresh_contacts`; MPI: migration and halo, then its ranks' full search).
2. `step_forces`: bonds, contacts (each pair's loads into its row), then per
   particle: gather its rows through its CSR (bonds, then contacts: a fixed order, so the
   result does not depend on the thread count or the decomposition; the bonds run in
   one part per thread and add their loads to the particles in that same order instead
   of writing rows, but for the few particles with bonds in two parts),
   rod, ball, gravity, integrate (semi-implicit Euler); fill the step's reduction block.
   (MPI: refresh the ghosts, all-gather the reduction blocks.)
3. `step_end`: combine the reduction blocks, move a free ball, set the rebuild
   trigger, check for blow-up, record.
"""
import math

import numpy as np
from numba import njit, prange

from .bonds import BOND_LANES, bond_forces, plan_parts
from .contacts import contact_chunks, contact_forces
from .neighbours import (
    build_pairs,
    carry_history,
    fill_adjacency,
    find_pair_bonds,
    pairs_of_moved,
)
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
    BOND_BROKEN,
    BOND_FAILING,
    H_BEND,
    H_BOND_E,
    H_CONT_E,
    H_DISP2,
    H_DREF2,
    H_KE,
    H_KROT,
    H_NBRK,
    H_PE,
    H_TOUCH,
    I_BALL_FLAT,
    I_BALL_MODE,
    I_CONTACT_DELAY,
    I_CONTACTS,
    I_FULL_SEARCH,
    I_ROD_CONTACT,
    I_ROD_FRICTION,
    I_ROD_REBOND,
    IS_BROKEN,
    IS_GAP,
    IS_JOIN,
    IS_NREBUILD,
    IS_NREFRESH,
    IS_REBUILD,
    IS_REFRESH,
    L_F,
    L_M1,
    L_M2,
    N_LOAD,
    P_BALL_ANVIL_K,
    P_BALL_FACE,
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
    P_ROD_KS,
    P_ROD_MU_D,
    P_ROD_MU_S,
    P_SKIN,
    P_WALL_RAMP,
    PARTICLE_CHUNK,
    R_BALL_E,
    R_BFX,
    R_BFY,
    R_BFZ,
    R_IDX,
    R_ROD_E,
    R_ROD_F,
    R_TOP_F,
    RED_W,
    ST_BLOWUP,
    ST_BUFFER_FULL,
    ST_DONE,
    Contacts,
)
from .walls import (
    ball_contact_force,
    flat_face_force,
    plane_friction,
    platen_glue_force,
    rod_force,
)


@njit(cache=True)
def ball_step(mode, ball, prm, fbx, fby, fbz, dyb, d_bottom):
    """The ball's part of a step, once the force (fbx, fby, fbz) of the specimen on it is
    known: the work of a kinematic ball that moved by dyb, or the semi-implicit Euler step
    of a free ball, which also meets the rod plane y = d_bottom (an anvil) through the
    spring P_BALL_ANVIL_K when that is set (its lowest point P_BALL_FACE below its
    centre). Returns a free ball's kinetic energy (at mid-step, as the particles') and
    gravity potential, and the force and elastic energy of its anvil contact; zeros
    otherwise."""
    dt = prm[P_DT]
    ball_ke = 0.0
    ball_pe = 0.0
    fa = 0.0
    ea = 0.0
    if mode == BALL_KINEMATIC:
        # work of the prescribed motion on the specimen (trapezoid in force)
        ball[B_WORK] += -0.5 * (ball[B_FY] + fby) * dyb
    elif mode == BALL_DYNAMIC:
        mb = prm[P_BALL_M]
        if prm[P_BALL_ANVIL_K] > 0.0:
            pen = prm[P_BALL_FACE] - (ball[B_Y] - d_bottom)
            if pen > 0.0:
                fa = prm[P_BALL_ANVIL_K] * pen
                ea = 0.5 * fa * pen
        ax = fbx / mb + prm[P_GX]
        ay = (fby + fa) / mb + prm[P_GY]
        az = fbz / mb + prm[P_GZ]
        ball_ke = 0.5 * mb * ((ball[B_VX] + 0.5 * ax * dt) ** 2
                              + (ball[B_VY] + 0.5 * ay * dt) ** 2
                              + (ball[B_VZ] + 0.5 * az * dt) ** 2)
        ball_pe = -mb * (prm[P_GX] * ball[B_X] + prm[P_GY] * ball[B_Y]
                         + prm[P_GZ] * ball[B_Z])
        ball[B_VX] += (fbx / mb + prm[P_GX]) * dt
        ball[B_VY] += ((fby + fa) / mb + prm[P_GY]) * dt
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
    return ball_ke, ball_pe, fa, ea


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


@njit(cache=True)
def kinematic_ball_step(k, ramp_steps, v0, dt):
    """Ball displacement (downward, mm) at the start of step k: f(k) v0 dt, f = min(k/ramp, 1)."""
    f = 1.0 if ramp_steps <= 0 else min(k / ramp_steps, 1.0)
    return f * v0 * dt

# --- stage 1 -----------------------------------------------------------------------------
@njit(cache=True)
def _zero_bond(b, load, crit, benergy, bbend):
    """A broken bond loads nothing: its row and its recorded values are zero."""
    for q in range(load.shape[1]):
        load[b, q] = 0.0
    crit[b] = 0.0
    benergy[b] = 0.0
    bbend[b] = 0.0


@njit(cache=True)
def _keep_intact(bond_ids, n, alive, first=0):
    """Compact bond_ids[:n] in place, in order, to its intact bonds; returns their number.
    bond_ids[:first] are known to be intact (they stay where they are)."""
    m = first
    for s in range(first, n):
        b = bond_ids[s]
        if alive[b]:
            bond_ids[m] = b
            m += 1
    return m


@njit(cache=True)
def intact_bonds(B, bond_ids):
    """The intact bonds of `bond_ids`, in order: the bonds a step computes (a broken one
    stays out of the kernels; its row, zeroed here, is what the gather adds)."""
    for b in bond_ids:
        if not B.alive[b]:
            _zero_bond(b, B.load, B.crit, B.energy, B.bend)
    keep = bond_ids.copy()
    return keep[:_keep_intact(keep, len(keep), B.alive)].copy()


@njit(cache=True, inline="always")
def _remove_failed_range(k, B, bond_ids, lo, hi, owner, me):
    """Remove the bonds of bond_ids[lo:hi] marked failing (at step k, rows zeroed);
    returns (how many of them have their first particle owned by `me`, how many)."""
    m = 0
    t = 0
    for s in range(lo, hi):
        b = bond_ids[s]
        if B.alive[b] == BOND_FAILING:
            B.alive[b] = BOND_BROKEN
            B.break_step[b] = k
            _zero_bond(b, B.load, B.crit, B.energy, B.bend)
            t += 1
            if owner[B.i[b]] == me:
                m += 1
    return m, t


@njit(cache=True)
def remove_failed_bonds(k, B, bond_ids, owner, me):
    """Bonds whose criterion exceeded 1 in the previous step are removed at the start of
    step k (docs/model.md §3), their rows zeroed. Returns (how many of them have their first
    particle owned by `me`, how many there were). A scan of every bond, at a run's first
    step only (remove_failed_in_blocks after it): serial, which compiles in a fraction
    of a parallel kernel's time."""
    return _remove_failed_range(k, B, bond_ids, 0, len(bond_ids), owner, me)


@njit(cache=True)
def remove_failed_in_blocks(k, B, bond_ids, fails, owner, me):
    """remove_failed_bonds over the blocks of BOND_LANES bonds of `bond_ids` that the last
    step's bond_forces counted failing bonds in (fails[block] > 0), serially: a few blocks
    per step after fracture, where a pass over every bond in a parallel region of its own
    cost more than the removals. Returns (owned, total) removed and the first position
    of bond_ids that may have changed (len(bond_ids) if none)."""
    nb = len(bond_ids)
    m = 0
    t = 0
    first = nb
    for blk in range(min(len(fails), (nb + BOND_LANES - 1) // BOND_LANES)):
        if fails[blk] == 0:
            continue
        first = min(first, blk * BOND_LANES)
        mb, tb = _remove_failed_range(k, B, bond_ids, blk * BOND_LANES,
                                      min(nb, (blk + 1) * BOND_LANES), owner, me)
        m += mb
        t += tb
    return m, t, first


@njit(cache=True)
def removal_unknown(nbond):
    """(failing, fails) for step_start at a run's first step: the bonds left failing by
    an earlier run are not known (-1: every bond is scanned), and room for the per-block
    counts of nbond bonds that step_forces writes for the next step."""
    return -1, np.zeros(nbond // BOND_LANES + 1, dtype=np.int64)


@njit(cache=True)
def step_start(k, B, C, W, ball, prm, iprm, bond_ids, nbond, owner, me, failing, fails):
    """Stage 1 of step k: the prescribed motions, then the bond removals; bond_ids[:nbond]
    are the intact bonds computed here (kept so, in order, in place), and the pairs of
    removed bonds join the contact CSR (unless contacts wait for the next rebuild).
    `failing`: how many of them the last step marked failing (step_forces; < 0: not
    known, as at the start of a run: every bond is scanned), and `fails` how many per
    block of bond_ids[:nbond], so that the removal visits only those blocks.
    Returns (ball displacement, bonds removed whose first particle is owned, nbond)."""
    dt = prm[P_DT]
    dyb = 0.0
    if iprm[I_BALL_MODE] == BALL_KINEMATIC:
        dyb = -kinematic_ball_step(k, prm[P_BALL_RAMP], prm[P_BALL_V0], dt)
        ball[B_Y] += dyb
        ball[B_VY] = dyb / dt
    # prescribed platen motion (UCS / tension): ramped like the ball
    for wi in range(2):
        if W.wall_v[wi] != 0.0:
            W.wall_d[wi] += kinematic_ball_step(k, prm[P_WALL_RAMP], W.wall_v[wi], dt)
    nbrk, removed, first = 0, 0, 0
    if failing < 0:
        nbrk, removed = remove_failed_bonds(k, B, bond_ids[:nbond], owner, me)
    elif failing > 0:
        nbrk, removed, first = remove_failed_in_blocks(k, B, bond_ids[:nbond], fails, owner,
                                                       me)
    if removed > 0:
        nbond = _keep_intact(bond_ids, nbond, B.alive, first)
        if iprm[I_CONTACTS] != 0 and iprm[I_CONTACT_DELAY] == 0:
            fill_adjacency(C.i, C.j, C.bond, B.alive, False, C.ptr, C.idx, C.side)
    return dyb, nbrk, nbond


@njit(cache=True)
def new_contacts(n, ci, cj, cbond, T, load, live, energy, x_build, x_ref, alive, delay):
    """A Contacts of the sorted pairs (ci, cj) with their state and the CSR of the
    pairs that can touch (neighbours.fill_adjacency)."""
    k = len(ci)
    ptr = np.zeros(n + 1, dtype=np.int64)
    idx = np.zeros(2 * k, dtype=np.int64)
    side = np.zeros(2 * k, dtype=np.int8)
    fill_adjacency(ci, cj, cbond, alive, delay, ptr, idx, side)
    return Contacts(ci, cj, cbond, T, load, live, energy, ptr, idx, side, x_build, x_ref)


@njit(cache=True)
def join_broken_pairs(cbond, alive, break_step, k_join):
    """The pair of a bond that broke at or before step k_join (the last rebuild) is a
    contact pair from now on (bond -1); one broken later keeps its bond index, so that
    with contact_after_break: rebuild it waits for the next rebuild (as ESyS)."""
    for p in range(len(cbond)):
        b = cbond[p]
        if b >= 0 and not alive[b] and break_step[b] <= k_join:
            cbond[p] = -1


@njit(cache=True)
def contacts_from_pairs(x_build, x_ref, ci, cj, old_i, old_j, old_T, B, delay, k_join):
    """The contact list of the candidate pairs (ci, cj) (sorted by (i, j)) found at the
    positions x_build: tangential history carried over from the old sorted list, the
    bond of each pair (join_broken_pairs), CSR."""
    T = carry_history(old_i, old_j, old_T, ci, cj)
    cbond = find_pair_bonds(ci, cj, B.ptr, B.idx, B.side, B.i, B.j)
    join_broken_pairs(cbond, B.alive, B.break_step, k_join)
    k = len(ci)
    return new_contacts(x_build.shape[0], ci, cj, cbond, T, np.zeros((k, N_LOAD)),
                        np.zeros(k, dtype=np.uint8), np.zeros(k), x_build, x_ref, B.alive,
                        delay)


@njit(cache=True)
def rebuild_contacts(x, r, skin, rmax, B, C, delay, k_join):
    """New candidate-pair list of all particles at their positions x (the full search)."""
    ci, cj = build_pairs(x, r, skin, rmax)
    return contacts_from_pairs(x.copy(), C.x_ref, ci, cj, C.i, C.j, C.T, B, delay, k_join)


# a refresh searches again the pairs of the particles that have moved, or at their speed
# will have moved by the next rebuild (the last interval ahead), more than this fraction
# of the skin since their own last search; all pairs (rebuild_contacts) when more than
# REFRESH_FULL of the particles have
REFRESH_MOVE = 0.25
REFRESH_FULL = 0.2


@njit(cache=True)
def refresh_contacts(x, v, r, skin, rmax, ahead, B, C, delay, k_join, full):
    """The candidate-pair list after a rebuild or a refresh (the serial run). The
    particles whose distance from their x_build plus |v| `ahead` (a time) exceeds
    REFRESH_MOVE skin get x_build = x and their pairs searched again against every
    other particle's x_build; all other pairs are kept (those particles stay within
    skin/2 of their x_build until the next rebuild at their speed, so a refresh is
    seldom due). A pair is then listed iff |xb_i - xb_j| < r_i + r_j + skin at the two
    particles' own build positions, which keeps every touching pair listed until one of
    them moves skin/2 from its x_build (the refresh trigger): the touching pairs, their
    springs and their order, and so the forces, are those of a full search. With
    `full`, or more than REFRESH_FULL of the particles moved: rebuild_contacts."""
    n = len(r)
    xb = C.x_build
    lim = REFRESH_MOVE * skin
    moved = np.zeros(n, dtype=np.uint8)
    nm = 0
    for i in range(n):
        d0 = x[i, 0] - xb[i, 0]
        d1 = x[i, 1] - xb[i, 1]
        d2 = x[i, 2] - xb[i, 2]
        s2 = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + math.sqrt(s2) * ahead > lim:
            moved[i] = 1
            nm += 1
    if full or nm > REFRESH_FULL * n:
        return rebuild_contacts(x, r, skin, rmax, B, C, delay, k_join)
    xb = xb.copy()
    F = np.empty(nm, dtype=np.int64)
    t = 0
    for i in range(n):
        if moved[i]:
            F[t] = i
            t += 1
            for d in range(3):
                xb[i, d] = x[i, d]
    ni, nj = pairs_of_moved(xb, r, skin, rmax, moved, F)
    nbond = find_pair_bonds(ni, nj, B.ptr, B.idx, B.side, B.i, B.j)
    oi, oj, ob, oT = C.i, C.j, C.bond, C.T
    nn = len(ni)
    total = nn
    for p in range(len(oi)):
        if not (moved[oi[p]] or moved[oj[p]]):
            total += 1
    ci = np.empty(total, dtype=np.int64)
    cj = np.empty(total, dtype=np.int64)
    cb = np.empty(total, dtype=np.int64)
    T = np.zeros((total, 3))
    q = 0
    t = 0
    for p in range(len(oi) + 1):
        # the new pairs that come before old pair p (all of them after the last one)
        while q < nn and (p == len(oi) or ni[q] < oi[p] or (ni[q] == oi[p] and nj[q] < oj[p])):
            ci[t] = ni[q]
            cj[t] = nj[q]
            cb[t] = nbond[q]
            q += 1
            t += 1
        if p == len(oi):
            break
        i, j = oi[p], oj[p]
        if moved[i] or moved[j]:
            if q < nn and ni[q] == i and nj[q] == j:    # found again: its spring stays
                ci[t] = i
                cj[t] = j
                cb[t] = nbond[q]
                T[t, 0], T[t, 1], T[t, 2] = oT[p, 0], oT[p, 1], oT[p, 2]
                q += 1
                t += 1
        else:
            ci[t] = i
            cj[t] = j
            cb[t] = ob[p]
            T[t, 0], T[t, 1], T[t, 2] = oT[p, 0], oT[p, 1], oT[p, 2]
            t += 1
    join_broken_pairs(cb, B.alive, B.break_step, k_join)
    return new_contacts(n, ci, cj, cb, T, np.zeros((total, N_LOAD)),
                        np.zeros(total, dtype=np.uint8), np.zeros(total), xb, C.x_ref,
                        B.alive, delay)


@njit(cache=True)
def list_event(k, istate, C, x, ids):
    """The start of a list update at step k: a rebuild when a particle moved skin/2 from
    x_ref (docs/model.md §7's trigger: x_ref = x for the particles `ids`, the pairs of the bonds
    broken so far join the contacts, the rod glue is re-picked) or else a refresh (a
    particle moved skin/2 from its own x_build). Returns whether it is a rebuild."""
    rebuild = istate[IS_REBUILD] != 0
    if rebuild:
        for s in range(len(ids)):
            i = ids[s]
            for d in range(3):
                C.x_ref[i, d] = x[i, d]
        istate[IS_GAP] = k - istate[IS_JOIN]
        istate[IS_JOIN] = k
        istate[IS_NREBUILD] += 1
    else:
        istate[IS_NREFRESH] += 1
    istate[IS_REBUILD] = 0
    istate[IS_REFRESH] = 0
    return rebuild


@njit(cache=True)
def pick_rod_bonded(x, ids, tagged, band, bonded):
    """ESyS re-pick (docs/model.md §5 esys_rebond): tagged particles whose centre is within band."""
    for s in range(len(ids)):
        i = ids[s]
        bonded[i] = 1 if (tagged[i] and x[i, 1] < band) else 0


# --- stage 2 -----------------------------------------------------------------------------
@njit(cache=True, inline="always")
def gather_loads(lo, hi, idx, side, load, live, fx, fy, fz, mx, my, mz):
    """Add the loads of CSR entries lo..hi-1 whose `live` flag is set (touching pairs,
    intact bonds) to the running sums, in entry order: +F and M1 where the particle is
    the pair's first (side 0), -F and M2 where it is the second. Branch-free in the
    side (unpredictable from entry to entry); -1.0 * f is exact, so the sums are
    those of += and -=."""
    for s in range(lo, hi):
        p = np.uint64(idx[s])     # unsigned: no negative-index fix-up on each load
        if live[p]:
            sg = 1.0 - 2.0 * side[s]
            m = L_M1 + (L_M2 - L_M1) * side[s]
            fx += sg * load[p, L_F]
            fy += sg * load[p, L_F + 1]
            fz += sg * load[p, L_F + 2]
            mx += load[p, m]
            my += load[p, m + 1]
            mz += load[p, m + 2]
    return fx, fy, fz, mx, my, mz


@njit(cache=True, inline="always")
def particle_step(i, x, v, q, w, Fp, Mp, P, B, C, W, c, ball_r, gx, gy, gz, dt, mode,
                  use_contacts, rod_contact, d_bottom, d_top, direct, gather, rod_T, fric,
                  flat):
    """Gather the loads on particle i (its bonds, then its live contacts), add
    rod, ball and gravity, integrate (docs/model.md §2). With `direct` the bond kernel has
    already summed the bonds into Fp[i], Mp[i], unless the particle is one to
    `gather` its rows (bond_forces). Returns its wall and ball terms (rod force and
    energy, ball force and energy, top platen force) and its kinetic, rotational and
    gravity energies and squared displacements from its x_build and from x_ref.
    fric = (mu_s, mu_d, ks/kn) of a frictional rod plane (mu_s < 0: frictionless), whose
    tangential springs are rod_T."""
    lo = B.ptr[i]
    hi = B.ptr[i + np.uint64(1)]
    if direct and not gather[i]:
        fx, fy, fz = Fp[i, 0], Fp[i, 1], Fp[i, 2]
        mx, my, mz = Mp[i, 0], Mp[i, 1], Mp[i, 2]
    else:
        fx, fy, fz, mx, my, mz = gather_loads(lo, hi, B.idx, B.side, B.load, B.alive,
                                              0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if use_contacts:
        fx, fy, fz, mx, my, mz = gather_loads(C.ptr[i], C.ptr[i + np.uint64(1)], C.idx,
                                              C.side, C.load, C.live, fx, fy, fz, mx, my, mz)
    fr, er = rod_force(x[i, 1], P.x0[i, 1], P.r[i], W.rod_k[i], W.rod_bonded[i] != 0,
                       rod_contact, d_bottom)
    fy += fr
    if fric[0] >= 0.0:
        # an anvil / target plate: friction where the particle touches it
        if fr > 0.0 and W.rod_bonded[i] == 0:
            tx, tz, tmx, tmz, rod_T[i, 0], rod_T[i, 2], et = plane_friction(
                v[i, 0], v[i, 2], w[i, 0], w[i, 2], P.r[i], fr, W.rod_k[i], fric[2],
                rod_T[i, 0], rod_T[i, 2], fric[0], fric[1], dt)
            fx += tx
            fz += tz
            mx += tmx
            mz += tmz
            er += et
        else:
            rod_T[i, 0] = 0.0
            rod_T[i, 2] = 0.0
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
        if flat:
            bf, be = flat_face_force((x[i, 0], x[i, 1], x[i, 2]), P.r[i], c, ball_r,
                                     W.ball_k[i])
        else:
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
    e0 = x[i, 0] - C.x_ref[i, 0]
    e1 = x[i, 1] - C.x_ref[i, 1]
    e2 = x[i, 2] - C.x_ref[i, 2]
    ke = 0.5 * m * (va0 * va0 + va1 * va1 + va2 * va2)
    krot = 0.5 * P.inertia[i] * (wa0 * wa0 + wa1 * wa1 + wa2 * wa2)
    return (fr, er, bfx, bfy, bfz, be, ft, ke, krot, pe, d0 * d0 + d1 * d1 + d2 * d2,
            e0 * e0 + e1 * e1 + e2 * e2)


@njit(cache=True, parallel=True)
def integrate_particles(ids, P, B, C, W, ball, prm, iprm, part, wcount, out, direct, gather):
    """particle_step for the particles `ids`, in chunks of PARTICLE_CHUNK: per chunk the
    dense sums part[c] = (kinetic, rotational, gravity energy, max squared displacements
    from x_build and from x_ref),
    and the rows of its particles touching a wall or the ball written to out[1 + lo:]
    (lo: the chunk's first position), wcount[c] of them."""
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
    x, v, q, w, Fp, Mp, rod_T = P.x, P.v, P.q, P.w, P.F, P.M, W.rod_T
    fric = ((prm[P_ROD_MU_S], prm[P_ROD_MU_D], prm[P_ROD_KS]) if iprm[I_ROD_FRICTION] != 0
            else (-1.0, 0.0, 0.0))
    flat = iprm[I_BALL_FLAT] != 0
    n = len(ids)
    nch = (n + PARTICLE_CHUNK - 1) // PARTICLE_CHUNK
    for ch in prange(nch):
        lo = ch * PARTICLE_CHUNK
        ke = 0.0
        krot = 0.0
        pe = 0.0
        dmax = 0.0
        emax = 0.0
        cnt = 0
        for s in range(lo, min(n, lo + PARTICLE_CHUNK)):
            i = np.uint64(ids[s])     # unsigned: no negative-index fix-up on each load
            fr, er, bfx, bfy, bfz, be, ft, kei, kri, pei, d2, e2 = particle_step(
                i, x, v, q, w, Fp, Mp, P, B, C, W, c, ball_r, gx, gy, gz, dt, mode,
                use_contacts, rod_contact, d_bottom, d_top, direct, gather, rod_T, fric,
                flat)
            ke += kei
            krot += kri
            pe += pei
            dmax = max(dmax, d2)
            emax = max(emax, e2)
            if (fr != 0.0 or er != 0.0 or bfx != 0.0 or bfy != 0.0 or bfz != 0.0
                    or be != 0.0 or ft != 0.0):
                row = 1 + lo + cnt
                out[row, R_IDX] = i
                out[row, R_ROD_F] = fr
                out[row, R_ROD_E] = er
                out[row, R_BFX] = -bfx
                out[row, R_BFY] = -bfy
                out[row, R_BFZ] = -bfz
                out[row, R_BALL_E] = be
                out[row, R_TOP_F] = -ft
                out[row, RED_W - 1] = 0.0
                cnt += 1
        part[ch, 0] = ke
        part[ch, 1] = krot
        part[ch, 2] = pe
        part[ch, 3] = dmax
        part[ch, 4] = emax
        wcount[ch] = cnt


@njit(cache=True)
def step_forces(P, B, C, W, ball, prm, iprm, part_ids, bond_ids, owner, me, nbrk, record,
                fields, nparts, gather, plan, out, fails):
    """Stage 2: the loads of the bonds `bond_ids` and of the contact list, then the particles
    `part_ids`. Fills the reduction block `out` (len(part_ids) + 1 rows at least): out[0]
    the dense sums, out[1:nrows] the wall/ball rows in particle order. Returns (nrows, how
    many bonds were marked failing: step_start removes them at the next step; -1 if `fails`,
    where their number per block goes, is too short). With `record` the bond and contact
    energies are summed too (over the bonds and pairs whose first particle has owner `me`);
    with `fields` the bonds' own criterion and energies are written (bond_forces). The bonds
    run in `nparts` parts (the thread count), each adding its loads to the particles
    directly, but for the particles with bonds in several parts (`gather`, per particle),
    which add up the rows; nparts 0: every particle adds up the rows. `plan` = (parts, cuts)
    that `gather` was made for (at least nparts + 1 long to be kept; -1: none yet)."""
    nbid = len(bond_ids)
    epart = np.zeros((max(1, (nbid + BOND_LANES - 1) // BOND_LANES), 3))
    bounds = plan_parts(bond_ids, nparts, B.ptr, B.idx, gather, plan)
    if nparts > 0:
        P.F[:, :] = 0.0
        P.M[:, :] = 0.0
    bond_forces(bond_ids, P.x, P.q, P.r, B.i, B.j, B.D, B.mat, B.mat_prm, B.alive, B.load,
                B.crit, B.energy, B.bend, record, fields, owner, me, epart, bounds, gather,
                P.F, P.M)
    use_contacts = iprm[I_CONTACTS] != 0
    cpart = np.zeros((contact_chunks(len(C.ptr) - 1), 2))
    if use_contacts:
        contact_forces(P.x, P.v, P.w, P.r, C.j, C.ptr, C.idx, C.side, C.T, prm[P_CY],
                       prm[P_CNU], prm[P_MU_S], prm[P_MU_D], prm[P_DT], C.load, C.live,
                       C.energy, owner, me, cpart)
    n = len(part_ids)
    nch = (n + PARTICLE_CHUNK - 1) // PARTICLE_CHUNK
    part = np.zeros((max(nch, 1), 5))
    wcount = np.zeros(max(nch, 1), dtype=np.int64)
    integrate_particles(part_ids, P, B, C, W, ball, prm, iprm, part, wcount, out,
                        nparts > 0, gather)
    row = 1
    for ch in range(nch):
        lo = 1 + ch * PARTICLE_CHUNK
        for t in range(wcount[ch]):
            if row != lo + t:
                for col in range(RED_W):
                    out[row, col] = out[lo + t, col]
            row += 1
    for col in range(RED_W):
        out[0, col] = 0.0
    for ch in range(nch):
        out[0, H_KE] += part[ch, 0]
        out[0, H_KROT] += part[ch, 1]
        out[0, H_PE] += part[ch, 2]
        out[0, H_DISP2] = max(out[0, H_DISP2], part[ch, 3])
        out[0, H_DREF2] = max(out[0, H_DREF2], part[ch, 4])
    out[0, H_NBRK] = nbrk
    if record:
        for t in range(len(epart)):
            out[0, H_BOND_E] += epart[t, 0]
            out[0, H_BEND] += epart[t, 1]
        for t in range(len(cpart)):
            out[0, H_CONT_E] += cpart[t, 0]
            out[0, H_TOUCH] += cpart[t, 1]
    if len(fails) < len(epart):
        return row, -1
    nfail = 0
    for t in range(len(epart)):
        fails[t] = int(epart[t, 2])
        nfail += fails[t]
    return row, nfail


# --- stage 3 -----------------------------------------------------------------------------
@njit(cache=True)
def step_end(k, red, ball, prm, iprm, istate, W, rec, nrec, rec_every, dyb, nb):
    """Stage 3: combine the reduction blocks (identically on every rank; red[r, 0, 0] is
    block r's length, red[r, 1:1 + length] the block), move a free ball, set the rebuild
    and refresh triggers (list_event), check for blow-up, record. Returns
    (status, nrec)."""
    nr = red.shape[0]
    dense = np.zeros(RED_W)
    d2 = 0.0
    e2 = 0.0
    nsp = 0
    for r in range(nr):
        for c in range(RED_W):
            if c == H_DISP2:
                d2 = max(d2, red[r, 1, c])
            elif c == H_DREF2:
                e2 = max(e2, red[r, 1, c])
            else:
                dense[c] += red[r, 1, c]
        nsp += int(red[r, 0, 0]) - 1
    rows = np.empty((nsp, 2), dtype=np.int64)
    key = np.empty(nsp)
    m = 0
    for r in range(nr):
        for s in range(2, int(red[r, 0, 0]) + 1):
            rows[m, 0] = r
            rows[m, 1] = s
            key[m] = red[r, s, R_IDX]
            m += 1
    order = np.argsort(key, kind="mergesort")
    # the wall and ball sums: sequential within each chunk of PARTICLE_CHUNK particle
    # indices, then over the chunks (the serial chunk order, whatever the decomposition)
    sums = np.zeros(8)
    part = np.zeros(8)
    cur = -1
    for t in range(nsp):
        r = rows[order[t], 0]
        s = rows[order[t], 1]
        ch = int(red[r, s, R_IDX]) // PARTICLE_CHUNK
        if ch != cur:
            if cur >= 0:
                for c in range(1, 8):
                    sums[c] += part[c]
            for c in range(1, 8):
                part[c] = 0.0
            cur = ch
        for c in range(1, 8):
            part[c] += red[r, s, c]
    if cur >= 0:
        for c in range(1, 8):
            sums[c] += part[c]
    istate[IS_BROKEN] += int(dense[H_NBRK])
    dt = prm[P_DT]
    mode = iprm[I_BALL_MODE]
    fbx, fby, fbz = sums[R_BFX], sums[R_BFY], sums[R_BFZ]
    # (the weight's own anvil spring: in the energy, not in the rod force of the spheres)
    ball_ke, ball_pe, _fa, ea = ball_step(mode, ball, prm, fbx, fby, fbz, dyb, W.wall_d[0])
    skin = prm[P_SKIN]
    if e2 > 0.25 * skin * skin:
        istate[IS_REBUILD] = 1
    if d2 > 0.25 * skin * skin:
        istate[IS_REFRESH] = 1
    ke = dense[H_KE] + dense[H_KROT]
    if not (ke < prm[P_KE_LIMIT]):  # NaN or exploding
        return ST_BLOWUP, nrec
    if k % rec_every == 0:
        write_record(rec[nrec], k, dt, ball, W.wall_d, sums[R_ROD_F], sums[R_TOP_F],
                     sums[R_ROD_E] + ea, sums[R_BALL_E], nb - istate[IS_BROKEN], dense[H_KE],
                     dense[H_KROT], dense[H_BOND_E], dense[H_BOND_E] + dense[H_BEND],
                     dense[H_CONT_E], dense[H_TOUCH], dense[H_PE] + ball_pe, ball_ke)
        nrec += 1
    return ST_DONE, nrec


# --- the serial run ----------------------------------------------------------------------
@njit(cache=True)
def advance(P, B, C, W, ball, prm, iprm, istate, step0, nsteps, rec, rec_every, nrec,
            part_ids, bond_ids, owner, red, nparts, gather, plan):
    """Run up to nsteps steps from global step index step0 over all particles (the three
    stages back to back; bond_ids: the intact bonds, `intact_bonds`, compacted in place
    as bonds break; red is the (1, N + 2, RED_W) reduction buffer; nparts, gather,
    plan: the bond parts, step_forces).

    Returns (status, steps_done, nrec, C): C is the (possibly rebuilt) contact list.
    Stops early when the record buffer is full or the run blows up.
    """
    nb = len(B.i)
    blk = red[0, 1:]
    nbond = len(bond_ids)
    failing, fails = removal_unknown(nbond)
    for s in range(nsteps):
        k = step0 + s
        dyb, nbrk, nbond = step_start(k, B, C, W, ball, prm, iprm, bond_ids, nbond, owner, 0,
                                      failing, fails)
        if istate[IS_REBUILD] or istate[IS_REFRESH]:
            full = istate[IS_NREBUILD] == 0 or iprm[I_FULL_SEARCH] != 0
            rebuild = list_event(k, istate, C, P.x, part_ids)
            if iprm[I_CONTACTS] != 0:
                C = refresh_contacts(P.x, P.v, P.r, prm[P_SKIN], prm[P_RMAX],
                                     istate[IS_GAP] * prm[P_DT], B, C,
                                     iprm[I_CONTACT_DELAY] != 0, istate[IS_JOIN], full)
            else:
                C.x_build[:, :] = P.x
            if rebuild and iprm[I_ROD_REBOND]:
                pick_rod_bonded(P.x, part_ids, W.rod_tagged, prm[P_ROD_BAND], W.rod_bonded)
        record = k % rec_every == 0
        nrows, failing = step_forces(P, B, C, W, ball, prm, iprm, part_ids, bond_ids[:nbond],
                                     owner, 0, nbrk, record, s == nsteps - 1, nparts, gather,
                                     plan, blk, fails)
        red[0, 0, 0] = nrows
        status, nrec = step_end(k, red, ball, prm, iprm, istate, W, rec, nrec, rec_every,
                                dyb, nb)
        if status == ST_BLOWUP:
            return ST_BLOWUP, s + 1, nrec, C
        if nrec == rec.shape[0]:
            return ST_BUFFER_FULL, s + 1, nrec, C
    return ST_DONE, nsteps, nrec, C
