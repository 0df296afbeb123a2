"""Brittle-beam bonds (SPEC 3.2), the ESyS-Particle rotational bonded interaction.

One function per equation group: `bond_constants` (creation), `brittle_beam_bond`
(forces and moments of one bond), `bond_failure_criterion`, `bond_strain_energy`,
and `bond_forces` (the threaded kernel over all bonds).
"""
import math

import numpy as np
from numba import njit, prange

from .vec import cross, dot, norm, qconj, qmul, scale, shortest_arc_from_z

# columns of the per-bond constant table
KR, KS, KB, KT, FN_MAX, FS_MAX, MB_MAX, MT_MAX, L0, LEVER1, LEVER2 = range(11)
N_BOND_CONST = 11


def bond_constants(D, r1, r2, youngs, poisson, cohesion, tan_angle):
    """Per-bond constants (M, N_BOND_CONST) from the creation vector D and the radii.

    Rb = |D|/2, L = |D|, L0 = r1 + r2, A = pi Rb^2, I = pi Rb^4/4, J = pi Rb^4/2;
    kr = Y A/L, ks = G A/L, kb = Y I/L, kt = G J/L; strengths of SPEC 3.2.
    youngs, poisson, cohesion, tan_angle are per bond (arrays) or scalars.
    """
    D = np.asarray(D, dtype=np.float64).reshape(-1, 3)
    L = np.sqrt(np.sum(D * D, axis=1))
    Rb = 0.5 * L
    A = np.pi * Rb**2
    Ib = np.pi * Rb**4 / 4.0
    J = np.pi * Rb**4 / 2.0
    Y = np.broadcast_to(np.asarray(youngs, dtype=np.float64), L.shape)
    nu = np.broadcast_to(np.asarray(poisson, dtype=np.float64), L.shape)
    C = np.broadcast_to(np.asarray(cohesion, dtype=np.float64), L.shape)
    ta = np.broadcast_to(np.asarray(tan_angle, dtype=np.float64), L.shape)
    G = Y / (2.0 * (1.0 + nu))
    c = np.empty((len(L), N_BOND_CONST))
    c[:, KR] = Y * A / L
    c[:, KS] = G * A / L
    c[:, KB] = Y * Ib / L
    c[:, KT] = G * J / L
    c[:, FN_MAX] = A * C / ta
    c[:, FS_MAX] = A * C
    c[:, MB_MAX] = Ib * C / (ta * Rb)
    c[:, MT_MAX] = J * C / Rb
    l0 = np.asarray(r1, dtype=np.float64) + np.asarray(r2, dtype=np.float64)
    c[:, L0] = l0
    c[:, LEVER1] = np.asarray(r1, dtype=np.float64) / l0
    c[:, LEVER2] = np.asarray(r2, dtype=np.float64) / l0
    return c


@njit(cache=True)
def _atan_small(t):
    """atan(t) for |t| <= 1e-3 by its series (error < 1e-27 t)."""
    t2 = t * t
    return t * (1.0 - t2 * (1.0 / 3.0 - t2 * (0.2 - t2 / 7.0)))


@njit(cache=True)
def _asin_small(u):
    """asin(u) for 0 <= u <= 1e-3 by its series."""
    u2 = u * u
    return u * (1.0 + u2 * (1.0 / 6.0 + u2 * (3.0 / 40.0 + u2 * 5.0 / 112.0)))


@njit(cache=True)
def brittle_beam_bond(x1, x2, q1, q2, D, kr, ks, kb, kt, l0, lever1, lever2):
    """Forces and moments of one brittle beam (SPEC 3.2), world frame.

    Returns (F, M1, M2, fn, fs, mt, mb): +F and M1 act on particle 1, -F and M2 on 2;
    fn is the signed normal force (tension > 0), fs, mt, mb the shear force, twisting
    and bending moment magnitudes used by the failure criterion.

    The angles gamma, theta, psi are the SPEC's acos/atan2 expressions; for the small
    angles of an intact specimen they are evaluated by exact series (asin/atan of the
    sine), which also removes acos's ~1.5e-8 rad round-off floor near straight bonds.
    """
    # R1 = R(q1) (body 1 -> world), written out once
    qw, qx, qy, qz = q1
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    dx0 = x2[0] - x1[0]
    dx1 = x2[1] - x1[1]
    dx2 = x2[2] - x1[2]
    # r = R1^T (x2 - x1): the bond vector in body frame 1
    r = (r00 * dx0 + r10 * dx1 + r20 * dx2, r01 * dx0 + r11 * dx1 + r21 * dx2,
         r02 * dx0 + r12 * dx1 + r22 * dx2)
    rho = norm(r)
    inv_rho = 1.0 / rho
    u = (r[0] * inv_rho, r[1] * inv_rho, r[2] * inv_rho)
    # normal: F_r = kr (rho - L0) r/rho
    fn = kr * (rho - l0)
    # shear from the rotation of the bond direction: gamma = angle(r, D)
    rxD = cross(r, D)
    n_rxD = norm(rxD)
    rD = dot(r, D)
    Fst = (0.0, 0.0, 0.0)
    Mst = (0.0, 0.0, 0.0)
    if n_rxD > 0.0:
        if rD > 0.0 and n_rxD < 1e-3 * rD:
            gamma = _atan_small(n_rxD / rD)
        else:
            c = min(1.0, max(-1.0, rD * inv_rho / norm(D)))
            gamma = math.acos(c)
        fst = ks * l0 * gamma
        inv_n = 1.0 / n_rxD
        n = (rxD[0] * inv_n, rxD[1] * inv_n, rxD[2] * inv_n)
        # unit(r x (r x D)) = u x unit(r x D); M_st = -|F_st| unit(r x D)
        Fst = scale(cross(u, n), fst)
        Mst = scale(n, -fst)
    # qm: shortest arc taking z onto u; its columns are the bond-local axes in body 1
    qm = shortest_arc_from_z(u)
    mw, mx, my, mz = qm
    col0 = (1.0 - 2.0 * (my * my + mz * mz), 2.0 * (mx * my + mw * mz), 2.0 * (mx * mz - mw * my))
    col1 = (2.0 * (mx * my - mw * mz), 1.0 - 2.0 * (mx * mx + mz * mz), 2.0 * (my * mz + mw * mx))
    col2 = (2.0 * (mx * mz + mw * my), 2.0 * (my * mz - mw * mx), 1.0 - 2.0 * (mx * mx + my * my))
    # relative rotation in the bond-local frame: q_loc = qm^-1 (q1^-1 q2) qm
    qloc = qmul(qmul(qconj(qm), qmul(qconj(q1), q2)), qm)
    w, x, y, z = qloc
    # twist psi = 2 atan2(z, w)
    if w > 0.0 and abs(z) < 1e-3 * w:
        psi = 2.0 * _atan_small(z / w)
    else:
        psi = 2.0 * math.atan2(z, w)
    # bending theta: cos(theta) = w^2 + z^2 - x^2 - y^2, about the axis at angle phi
    wz2 = w * w + z * z
    xy2 = x * x + y * y
    theta = 0.0
    cphi = 0.0
    sphi = 0.0
    if xy2 > 0.0:
        sxy = math.sqrt(xy2)
        if xy2 < 1e-6:
            theta = 2.0 * _asin_small(sxy)  # |q_loc| = 1 to round-off
        else:
            ct = wz2 - xy2
            if -1.0 <= ct <= 1.0:
                theta = math.acos(ct)
        if wz2 > 0.0:
            s = 1.0 / (sxy * math.sqrt(wz2))
            cphi = (x * z + w * y) * s
            sphi = (y * z - w * x) * s
        else:
            s = 1.0 / sxy
            cphi = y * s
            sphi = -x * s
    # local (cphi, sphi, 0) and (-sphi, cphi, 0) in body frame 1
    e1 = (cphi * col0[0] + sphi * col1[0], cphi * col0[1] + sphi * col1[1],
          cphi * col0[2] + sphi * col1[2])
    e2 = (cphi * col1[0] - sphi * col0[0], cphi * col1[1] - sphi * col0[1],
          cphi * col1[2] - sphi * col0[2])
    mt_l = kt * psi                 # M_t  = (0, 0, kt psi)
    mb_l = 0.5 * kb * theta         # M_b  = kb theta/2 (-sphi, cphi, 0)
    fsr_l = 0.5 * ks * theta * l0   # F_sr = -ks theta L0/2 (cphi, sphi, 0)
    #                                 M_sr = -ks theta L0/2 (-sphi, cphi, 0)
    Fs = (Fst[0] - fsr_l * e1[0], Fst[1] - fsr_l * e1[1], Fst[2] - fsr_l * e1[2])
    Ms = (Mst[0] - fsr_l * e2[0], Mst[1] - fsr_l * e2[1], Mst[2] - fsr_l * e2[2])
    Mbt = (mb_l * e2[0] + mt_l * col2[0], mb_l * e2[1] + mt_l * col2[1],
           mb_l * e2[2] + mt_l * col2[2])
    a1 = rho * lever1
    a2 = rho * lever2
    F = (fn * u[0] + Fs[0], fn * u[1] + Fs[1], fn * u[2] + Fs[2])
    M1 = (Mbt[0] + Ms[0] * a1, Mbt[1] + Ms[1] * a1, Mbt[2] + Ms[2] * a1)
    M2 = (Ms[0] * a2 - Mbt[0], Ms[1] * a2 - Mbt[1], Ms[2] * a2 - Mbt[2])
    Fw = (r00 * F[0] + r01 * F[1] + r02 * F[2], r10 * F[0] + r11 * F[1] + r12 * F[2],
          r20 * F[0] + r21 * F[1] + r22 * F[2])
    M1w = (r00 * M1[0] + r01 * M1[1] + r02 * M1[2], r10 * M1[0] + r11 * M1[1] + r12 * M1[2],
           r20 * M1[0] + r21 * M1[1] + r22 * M1[2])
    M2w = (r00 * M2[0] + r01 * M2[1] + r02 * M2[2], r10 * M2[0] + r11 * M2[1] + r12 * M2[2],
           r20 * M2[0] + r21 * M2[1] + r22 * M2[2])
    return Fw, M1w, M2w, fn, norm(Fs), abs(mt_l), abs(mb_l)


@njit(cache=True)
def bond_failure_criterion(fn, fs, mt, mb, fn_max, fs_max, mb_max, mt_max):
    """Mohr-Coulomb with tension cut-off: the bond breaks when the value exceeds 1.

    n = fn/Fn_max + mb/Mb_max, s = fs/Fs_max + mt/Mt_max, value = n + s (ESyS's
    breaking_criterion); fn is signed, so compression raises the shear capacity.
    """
    return fn / fn_max + mb / mb_max + fs / fs_max + mt / mt_max


@njit(cache=True)
def bond_strain_energy(fn, fs, mt, mb, kr, ks, kb, kt):
    """Stored energy of a bond: fn^2/2kr + fs^2/2ks + mt^2/2kt + mb^2/2kb (ESyS's field)."""
    return 0.5 * (fn * fn / kr + fs * fs / ks + mt * mt / kt + mb * mb / kb)


@njit(cache=True, inline="always")
def bond_step(b, x, q, bi, bj, bD, bconst, alive, bF, bM, crit, benergy, bbend):
    """Forces, moments, criterion and energies of bond b (zeros if it is broken)."""
    if not alive[b]:
        for k in range(3):
            bF[b, k] = 0.0
        for k in range(6):
            bM[b, k] = 0.0
        crit[b] = 0.0
        benergy[b] = 0.0
        bbend[b] = 0.0
        return
    i = bi[b]
    j = bj[b]
    c = bconst[b]
    F, M1, M2, fn, fs, mt, mb = brittle_beam_bond(
        (x[i, 0], x[i, 1], x[i, 2]), (x[j, 0], x[j, 1], x[j, 2]),
        (q[i, 0], q[i, 1], q[i, 2], q[i, 3]), (q[j, 0], q[j, 1], q[j, 2], q[j, 3]),
        (bD[b, 0], bD[b, 1], bD[b, 2]), c[KR], c[KS], c[KB], c[KT], c[L0],
        c[LEVER1], c[LEVER2])
    for k in range(3):
        bF[b, k] = F[k]
        bM[b, k] = M1[k]
        bM[b, 3 + k] = M2[k]
    crit[b] = bond_failure_criterion(fn, fs, mt, mb, c[FN_MAX], c[FS_MAX], c[MB_MAX],
                                     c[MT_MAX])
    benergy[b] = bond_strain_energy(fn, fs, mt, mb, c[KR], c[KS], c[KB], c[KT])
    bbend[b] = 0.5 * mb * mb / c[KB]


@njit(cache=True, parallel=True)
def bond_forces(x, q, bi, bj, bD, bconst, alive, bF, bM, crit, benergy, bbend):
    """All bonds in parallel; results per bond (gathered per particle later, race-free).

    bF[b] = force on particle i (world); bM[b, :3] / bM[b, 3:] = moments on i / j;
    benergy = stored energy (ESyS's field); bbend = mb^2/2kb, the part of the bending
    work (kb theta^2/4 = mb^2/kb) that the stored-energy formula leaves out.
    """
    for b in prange(len(bi)):
        bond_step(b, x, q, bi, bj, bD, bconst, alive, bF, bM, crit, benergy, bbend)


@njit(cache=True, parallel=True)
def bond_forces_ids(x, q, bi, bj, bD, bconst, alive, bF, bM, crit, benergy, bbend, ids):
    """bond_forces over the bonds `ids` only (a domain's share: silcsim.engine.mpi)."""
    for s in prange(len(ids)):
        bond_step(ids[s], x, q, bi, bj, bD, bconst, alive, bF, bM, crit, benergy, bbend)
