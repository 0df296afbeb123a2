"""Brittle-beam bonds (docs/model.md §3), the ESyS-Particle rotational bonded interaction.

One function per equation group: `beam_constants` (the constants of a bond), `brittle_beam_bond`
(forces and moments of one bond), `bond_failure_criterion`, `bond_strain_energy`,
and `bond_forces` (the threaded kernel over all bonds).
"""
import math

import numpy as np
from numba import njit, prange

from .state import BOND_FAILING
from .vec import cross, dot, norm, qconj, qmul, rotation_matrix, scale, shortest_arc_from_z

# columns of the table of bond constants (bond_constants)
KR, KS, KB, KT, FN_MAX, FS_MAX, MB_MAX, MT_MAX, L0, LEVER1, LEVER2 = range(11)
N_BOND_CONST = 11
# columns of a bond material's row (Bonds.mat_prm): Y, G = Y/2(1+nu), C, C/tan(phi)
M_Y, M_G, M_C, M_CT = range(4)
N_MAT = 4


def material_rows(youngs, poisson, cohesion, tan_angle) -> np.ndarray:
    """(K, N_MAT) rows of bond materials from their Y, nu, C and tan(phi) (scalars or
    arrays): what beam_constants needs besides the bond's length and radii."""
    Y, nu, C, ta = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64).ravel()
                                         for v in (youngs, poisson, cohesion, tan_angle)))
    out = np.empty((len(Y), N_MAT))
    out[:, M_Y] = Y
    out[:, M_G] = Y / (2.0 * (1.0 + nu))
    out[:, M_C] = C
    out[:, M_CT] = C / ta
    return out


@njit(cache=True, inline="always", error_model="numpy")
def beam_constants(D0, D1, D2, r1, r2, Y, G, C, CT):
    """The constants of one bond (docs/model.md §3) from its creation vector D, radii and material:
    Rb = |D|/2, A = pi Rb^2, I = A Rb^2/4, J = A Rb^2/2, L = |D|; kr = Y A/L, ks = G A/L,
    kb = Y I/L, kt = G J/L; Fn_max = A C/tan, Fs_max = A C, Mb_max = I C/(tan Rb),
    Mt_max = J C/Rb; L0 = r1 + r2 and the lever fractions r1/L0, r2/L0. Evaluated per
    step from the bond's D and its material row (less memory traffic than a stored
    table), the same way by the lanes and the scalar path."""
    L = math.sqrt(D0 * D0 + D1 * D1 + D2 * D2)
    inv_L = 1.0 / L
    Rb = 0.5 * L
    R2 = Rb * Rb
    A = math.pi * R2
    Ib = 0.25 * A * R2
    J = 0.5 * A * R2
    inv_Rb = 2.0 * inv_L
    l0 = r1 + r2
    inv_l0 = 1.0 / l0
    return (Y * A * inv_L, G * A * inv_L, Y * Ib * inv_L, G * J * inv_L, A * CT, A * C,
            Ib * CT * inv_Rb, J * C * inv_Rb, l0, r1 * inv_l0, r2 * inv_l0)


@njit(cache=True)
def constants_table(D, r1, r2, rows, mat):
    """beam_constants of every bond: D (M, 3), radii r1, r2 (M,), material rows[mat[b]]."""
    c = np.empty((D.shape[0], N_BOND_CONST))
    for b in range(D.shape[0]):
        m = rows[mat[b]]
        c[b, :] = beam_constants(D[b, 0], D[b, 1], D[b, 2], r1[b], r2[b], m[M_Y], m[M_G],
                                 m[M_C], m[M_CT])
    return c


def bond_constants(D, r1, r2, youngs, poisson, cohesion, tan_angle):
    """Per-bond constants (M, N_BOND_CONST) from the creation vectors D, the radii and the
    material (beam_constants); youngs, poisson, cohesion, tan_angle per bond or scalars."""
    D = np.ascontiguousarray(D, dtype=np.float64).reshape(-1, 3)
    m = len(D)
    rows = material_rows(*(np.broadcast_to(np.asarray(v, dtype=np.float64), (m,))
                           for v in (youngs, poisson, cohesion, tan_angle)))
    r1, r2 = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), (m,)))
              for v in (r1, r2))
    return constants_table(D, r1, r2, rows, np.arange(m))


# Below SERIES_MAX the angles are evaluated by their series (exact to round-off there:
# the first omitted term is < 1e-19 relative), which also removes acos's ~1.5e-8 rad
# round-off floor near straight bonds; intact bonds stay below it (their failure strain
# is ~C/Y ~ 1e-2), so the vectorised lanes rarely need the scalar fallback.
SERIES_MAX = 0.03


SERIES_MAX2 = SERIES_MAX * SERIES_MAX
# Below FRAME_MIN of 1 + u_z (a bond within ~2.6 degrees of -z in body frame 1) the
# bond-local axes come from the shortest-arc quaternion itself (bond_axes): the closed
# form divides by 1 + u_z.
FRAME_MIN = 1e-3


@njit(cache=True, inline="always", error_model="numpy")
def _atan_over_t(t2):
    """atan(t)/t for t^2 = t2 <= SERIES_MAX^2, by its series."""
    return 1.0 - t2 * (1.0 / 3.0 - t2 * (0.2 - t2 * (1.0 / 7.0 - t2 * (
        1.0 / 9.0 - t2 / 11.0))))


@njit(cache=True, inline="always", error_model="numpy")
def _atan_small(t):
    """atan(t) for |t| <= SERIES_MAX by its series."""
    return t * _atan_over_t(t * t)


@njit(cache=True, inline="always", error_model="numpy")
def _asin_over_u(u2):
    """asin(u)/u for u^2 = u2 <= SERIES_MAX^2, by its series."""
    return 1.0 + u2 * (1.0 / 6.0 + u2 * (3.0 / 40.0 + u2 * (5.0 / 112.0 + u2 * (
        35.0 / 1152.0 + u2 * 63.0 / 2816.0))))


@njit(cache=True, inline="always", error_model="numpy")
def _inv_sqrt_one_minus(v):
    """1/sqrt(1 - v) for 0 <= v <= SERIES_MAX^2, by its series."""
    return 1.0 + v * (0.5 + v * (3.0 / 8.0 + v * (5.0 / 16.0 + v * (35.0 / 128.0 + v * (
        63.0 / 256.0 + v * 231.0 / 1024.0)))))


@njit(cache=True, inline="always", error_model="numpy")
def _axes_from_z(u0, u1, u2):
    """The columns of R(qm), qm the shortest arc taking z onto the unit vector u, in
    closed form (1 + u2 > 0): with k = 1/(1 + u2), x' = (1 - u0^2 k, -u0 u1 k, -u0),
    y' = (-u0 u1 k, 1 - u1^2 k, -u1), z' = u. Returned as x', y', z'."""
    k = 1.0 / (1.0 + u2)
    c = u0 * u1 * k
    return 1.0 - u0 * u0 * k, -c, -u0, -c, 1.0 - u1 * u1 * k, -u1, u0, u1, u2


@njit(cache=True)
def bond_axes(u):
    """The bond-local axes x', y', z' in body frame 1 for the bond direction u: the
    columns of R(qm), qm = shortest_arc_from_z(u) (docs/model.md §3; near -z from qm itself)."""
    if 1.0 + u[2] > FRAME_MIN:
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = _axes_from_z(u[0], u[1], u[2])
    else:
        mw, mx, my, mz = shortest_arc_from_z(u)
        m00, m01, m02, m10, m11, m12, m20, m21, m22 = rotation_matrix(mw, mx, my, mz)
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = (m00, m10, m20, m01, m11, m21,
                                                       m02, m12, m22)
    return (a00, a01, a02), (a10, a11, a12), (a20, a21, a22)


@njit(cache=True)
def brittle_beam_bond(x1, x2, q1, q2, D, kr, ks, kb, kt, l0, lever1, lever2):
    """Forces and moments of one brittle beam (docs/model.md §3), world frame.

    Returns (F, M1, M2, fn, fs, mt, mb): +F and M1 act on particle 1, -F and M2 on 2;
    fn is the signed normal force (tension > 0), fs, mt, mb the shear force, twisting
    and bending moment magnitudes used by the failure criterion.

    The model's expressions (docs/model.md §3), rearranged where they would divide or
    take a root that cancels (equal to round-off): q_loc = qm^-1 q_rel qm is
    (w, R(qm)^T v) for q_rel = (w, v), with the axes of qm in closed form (bond_axes);
    for the small angles of an intact specimen the angles are exact series (which also
    removes acos's ~1.5e-8 rad round-off floor near straight bonds):
    gamma/|r x D| = atan(t)/t / (r.D) with t = |r x D|/(r.D), so F_st and M_st follow
    from r x D without normalising it, and
    theta (cos phi, sin phi) = 2 asin(s)/s (x z + w y, y z - w x)/sqrt(w^2 + z^2) with
    s^2 = x^2 + y^2 and w^2 + z^2 = 1 - s^2 (|q_loc| = 1 to round-off).
    """
    # R1 = R(q1) (body 1 -> world), written out once
    qw, qx, qy, qz = q1
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_matrix(qw, qx, qy, qz)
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
    c2 = dot(rxD, rxD)
    rD = dot(r, D)
    Fst = (0.0, 0.0, 0.0)
    Mst = (0.0, 0.0, 0.0)
    small = False
    if rD > 0.0:
        inv_rD = 1.0 / rD
        t2 = c2 * inv_rD * inv_rD
        small = t2 < SERIES_MAX2
    if small:
        # unit(r x (r x D)) = u x unit(r x D); M_st = -|F_st| unit(r x D)
        g = ks * l0 * inv_rD * _atan_over_t(t2)
        Fst = scale(cross(u, rxD), g)
        Mst = scale(rxD, -g)
    elif c2 > 0.0:
        n_rxD = math.sqrt(c2)
        gamma = math.acos(min(1.0, max(-1.0, rD * inv_rho / norm(D))))
        fst = ks * l0 * gamma
        inv_n = 1.0 / n_rxD
        n = (rxD[0] * inv_n, rxD[1] * inv_n, rxD[2] * inv_n)
        Fst = scale(cross(u, n), fst)
        Mst = scale(n, -fst)
    # the bond-local axes in body frame 1 and q_loc = (w, R(qm)^T v), (w, v) = q1^-1 q2
    col0, col1, col2 = bond_axes(u)
    e = qmul(qconj(q1), q2)
    ev = (e[1], e[2], e[3])
    w = e[0]
    x = dot(col0, ev)
    y = dot(col1, ev)
    z = dot(col2, ev)
    # twist psi = 2 atan2(z, w)
    if w > 0.0 and abs(z) < SERIES_MAX * w:
        psi = 2.0 * _atan_small(z / w)
    else:
        psi = 2.0 * math.atan2(z, w)
    # bending theta about the axis at angle phi: tc, ts = theta (cos phi, sin phi)
    xy2 = x * x + y * y
    if xy2 < SERIES_MAX2:
        sxy = math.sqrt(xy2)
        theta = 2.0 * sxy * _asin_over_u(xy2)
        h = 2.0 * _asin_over_u(xy2) * _inv_sqrt_one_minus(xy2)
        tc = (x * z + w * y) * h
        ts = (y * z - w * x) * h
    else:
        # cos(theta) = w^2 + z^2 - x^2 - y^2
        wz2 = w * w + z * z
        sxy = math.sqrt(xy2)
        theta = 0.0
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
        tc = theta * cphi
        ts = theta * sphi
    # theta (cphi, sphi, 0) and theta (-sphi, cphi, 0) in body frame 1
    e1 = (tc * col0[0] + ts * col1[0], tc * col0[1] + ts * col1[1],
          tc * col0[2] + ts * col1[2])
    e2 = (tc * col1[0] - ts * col0[0], tc * col1[1] - ts * col0[1],
          tc * col1[2] - ts * col0[2])
    mt_l = kt * psi                 # M_t  = (0, 0, kt psi)
    kb2 = 0.5 * kb                  # M_b  = kb theta/2 (-sphi, cphi, 0)
    ksl = 0.5 * ks * l0             # F_sr = -ks theta L0/2 (cphi, sphi, 0)
    #                                 M_sr = -ks theta L0/2 (-sphi, cphi, 0)
    Fs = (Fst[0] - ksl * e1[0], Fst[1] - ksl * e1[1], Fst[2] - ksl * e1[2])
    Ms = (Mst[0] - ksl * e2[0], Mst[1] - ksl * e2[1], Mst[2] - ksl * e2[2])
    Mbt = (kb2 * e2[0] + mt_l * col2[0], kb2 * e2[1] + mt_l * col2[1],
           kb2 * e2[2] + mt_l * col2[2])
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
    return Fw, M1w, M2w, fn, norm(Fs), abs(mt_l), abs(kb2 * theta)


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


@njit(cache=True, inline="always", error_model="numpy")
def criterion_and_energies(fn, fs, mt, mb, D0, D1, D2, inv_Y, inv_G, inv_C, inv_CT):
    """bond_failure_criterion, bond_strain_energy and mb^2/2kb of a bond with creation
    vector D, multiplied out over beam_constants so that they take no division (the
    kernels' form; equal to the forms of docs/model.md §3.5 to round-off): with L = |D|,
    1/Rb = 2/L and 1/A = 4/(pi L^2),
    n + s = (1/A) [(fn + 4 mb/Rb) tan/C + (fs + 2 mt/Rb)/C],
    energy = (L/2A) [(fn^2 + 4 mb^2/Rb^2)/Y + (fs^2 + 2 mt^2/Rb^2)/G],
    mb^2/2kb = (2 L/A) mb^2/(Y Rb^2). inv_*: the material's reciprocals."""
    L = math.sqrt(D0 * D0 + D1 * D1 + D2 * D2)
    inv_L = 1.0 / L
    inv_A = (4.0 / math.pi) * inv_L * inv_L
    inv_Rb = 2.0 * inv_L
    inv_R2 = inv_Rb * inv_Rb
    crit = inv_A * ((fn + 4.0 * mb * inv_Rb) * inv_CT + (fs + 2.0 * mt * inv_Rb) * inv_C)
    la = L * inv_A
    energy = 0.5 * la * ((fn * fn + 4.0 * mb * mb * inv_R2) * inv_Y
                         + (fs * fs + 2.0 * mt * mt * inv_R2) * inv_G)
    bend = 2.0 * la * mb * mb * inv_Y * inv_R2
    return crit, energy, bend


@njit(cache=True, inline="always")
def _store_bond(b, load, F, M1, M2):
    """The bond's row of loads: F (on particle 1; -F on 2), M1, M2."""
    for k in range(3):
        load[b, k] = F[k]
        load[b, 3 + k] = M1[k]
        load[b, 6 + k] = M2[k]


@njit(cache=True)
def bond_step(b, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit, benergy, bbend):
    """Forces, moments, criterion and energies of bond b by the exact scalar formula
    (zeros if it is broken): the path of broken bonds and of large angles. A bond whose
    criterion exceeds 1 is marked BOND_FAILING."""
    if not alive[b]:
        z = (0.0, 0.0, 0.0)
        _store_bond(b, load, z, z, z)
        crit[b] = 0.0
        benergy[b] = 0.0
        bbend[b] = 0.0
        return
    i = bi[b]
    j = bj[b]
    m = mat_prm[mat[b]]
    kr, ks, kb, kt, _, _, _, _, l0, lever1, lever2 = beam_constants(
        bD[b, 0], bD[b, 1], bD[b, 2], r[i], r[j], m[M_Y], m[M_G], m[M_C], m[M_CT])
    F, M1, M2, fn, fs, mt, mb = brittle_beam_bond(
        (x[i, 0], x[i, 1], x[i, 2]), (x[j, 0], x[j, 1], x[j, 2]),
        (q[i, 0], q[i, 1], q[i, 2], q[i, 3]), (q[j, 0], q[j, 1], q[j, 2], q[j, 3]),
        (bD[b, 0], bD[b, 1], bD[b, 2]), kr, ks, kb, kt, l0, lever1, lever2)
    _store_bond(b, load, F, M1, M2)
    crit[b], benergy[b], bbend[b] = criterion_and_energies(
        fn, fs, mt, mb, bD[b, 0], bD[b, 1], bD[b, 2], 1.0 / m[M_Y], 1.0 / m[M_G],
        1.0 / m[M_C], 1.0 / m[M_CT])
    if crit[b] > 1.0:
        alive[b] = BOND_FAILING


@njit(cache=True, inline="always", error_model="numpy")
def _beam_lane(a, t, kr, ks, kb, kt, l0, lever1, lever2):
    """brittle_beam_bond for lane t of the staged inputs a[:, t], branch-free so that
    the lane loop vectorises: the same operations in the same order as the scalar
    function on its small-angle path (so bit-identical there). The last value is True
    where that path does not apply (large angles, a bond near -z): such bonds are
    recomputed by the scalar function."""
    dx0 = a[_A_DX, t]; dx1 = a[_A_DX + 1, t]; dx2 = a[_A_DX + 2, t]
    qw = a[_A_Q1, t]; qx = a[_A_Q1 + 1, t]; qy = a[_A_Q1 + 2, t]; qz = a[_A_Q1 + 3, t]
    pw = a[_A_Q2, t]; px = a[_A_Q2 + 1, t]; py = a[_A_Q2 + 2, t]; pz = a[_A_Q2 + 3, t]
    D0 = a[_A_D, t]; D1 = a[_A_D + 1, t]; D2 = a[_A_D + 2, t]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_matrix(qw, qx, qy, qz)
    r0 = r00 * dx0 + r10 * dx1 + r20 * dx2
    r1 = r01 * dx0 + r11 * dx1 + r21 * dx2
    r2 = r02 * dx0 + r12 * dx1 + r22 * dx2
    rho = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    inv_rho = 1.0 / rho
    u0 = r0 * inv_rho
    u1 = r1 * inv_rho
    u2 = r2 * inv_rho
    fn = kr * (rho - l0)
    # shear from the rotation of the bond direction (gamma small: atan(t)/t series)
    c0 = r1 * D2 - r2 * D1
    c1 = r2 * D0 - r0 * D2
    c2 = r0 * D1 - r1 * D0
    cc = c0 * c0 + c1 * c1 + c2 * c2
    rD = r0 * D0 + r1 * D1 + r2 * D2
    inv_rD = 1.0 / rD
    t2 = cc * inv_rD * inv_rD
    small = rD > 0.0 and t2 < SERIES_MAX2
    g = ks * l0 * inv_rD * _atan_over_t(t2)
    Fst0 = (u1 * c2 - u2 * c1) * g
    Fst1 = (u2 * c0 - u0 * c2) * g
    Fst2 = (u0 * c1 - u1 * c0) * g
    Mst0 = c0 * -g
    Mst1 = c1 * -g
    Mst2 = c2 * -g
    # colKJ: component J of the bond-local axis K in body frame 1 (_axes_from_z)
    w1 = 1.0 + u2
    small = small and w1 > FRAME_MIN
    col00, col01, col02, col10, col11, col12, col20, col21, col22 = _axes_from_z(u0, u1, u2)
    # q_loc = (w, R(qm)^T v), (w, v) = q1^-1 q2 written out as vec.qmul
    e0 = qw * pw - (-qx) * px - (-qy) * py - (-qz) * pz
    e1 = qw * px + (-qx) * pw + (-qy) * pz - (-qz) * py
    e2 = qw * py - (-qx) * pz + (-qy) * pw + (-qz) * px
    e3 = qw * pz + (-qx) * py - (-qy) * px + (-qz) * pw
    w = e0
    x = col00 * e1 + col01 * e2 + col02 * e3
    y = col10 * e1 + col11 * e2 + col12 * e3
    z = col20 * e1 + col21 * e2 + col22 * e3
    small = small and w > 0.0 and abs(z) < SERIES_MAX * w
    psi = 2.0 * _atan_small(z / w)
    xy2 = x * x + y * y
    small = small and xy2 < SERIES_MAX2
    sxy = math.sqrt(xy2)
    theta = 2.0 * sxy * _asin_over_u(xy2)
    h = 2.0 * _asin_over_u(xy2) * _inv_sqrt_one_minus(xy2)
    tc = (x * z + w * y) * h
    ts = (y * z - w * x) * h
    e10 = tc * col00 + ts * col10
    e11 = tc * col01 + ts * col11
    e12 = tc * col02 + ts * col12
    e20 = tc * col10 - ts * col00
    e21 = tc * col11 - ts * col01
    e22 = tc * col12 - ts * col02
    mt_l = kt * psi
    kb2 = 0.5 * kb
    ksl = 0.5 * ks * l0
    Fs0 = Fst0 - ksl * e10
    Fs1 = Fst1 - ksl * e11
    Fs2 = Fst2 - ksl * e12
    Ms0 = Mst0 - ksl * e20
    Ms1 = Mst1 - ksl * e21
    Ms2 = Mst2 - ksl * e22
    Mb0 = kb2 * e20 + mt_l * col20
    Mb1 = kb2 * e21 + mt_l * col21
    Mb2 = kb2 * e22 + mt_l * col22
    a1 = rho * lever1
    a2 = rho * lever2
    F0 = fn * u0 + Fs0
    F1 = fn * u1 + Fs1
    F2 = fn * u2 + Fs2
    M10 = Mb0 + Ms0 * a1
    M11 = Mb1 + Ms1 * a1
    M12 = Mb2 + Ms2 * a1
    M20 = Ms0 * a2 - Mb0
    M21 = Ms1 * a2 - Mb1
    M22 = Ms2 * a2 - Mb2
    return (r00 * F0 + r01 * F1 + r02 * F2, r10 * F0 + r11 * F1 + r12 * F2,
            r20 * F0 + r21 * F1 + r22 * F2,
            r00 * M10 + r01 * M11 + r02 * M12, r10 * M10 + r11 * M11 + r12 * M12,
            r20 * M10 + r21 * M11 + r22 * M12,
            r00 * M20 + r01 * M21 + r02 * M22, r10 * M20 + r11 * M21 + r12 * M22,
            r20 * M20 + r21 * M21 + r22 * M22,
            fn, math.sqrt(Fs0 * Fs0 + Fs1 * Fs1 + Fs2 * Fs2), abs(mt_l), abs(kb2 * theta),
            not small)


BOND_LANES = 128       # bonds staged per block: contiguous lanes for SIMD
# rows of the staged inputs: x2 - x1 (the lanes use the positions only through it: 3
# stores and loads fewer per bond than both), q1, q2, D, r1, r2, then (blocks of
# several materials) Y, G (the stiffnesses) and 1/Y, 1/G, 1/C, 1/CT
_A_DX, _A_Q1, _A_Q2, _A_D, _A_R1, _A_R2, _S_MAT = 0, 3, 7, 11, 14, 15, 16
_N_IN = _S_MAT + 6
(O_F0, O_F1, O_F2, O_M10, O_M11, O_M12, O_M20, O_M21, O_M22, O_CRIT, O_E, O_BEND,
 O_SCALAR) = range(13)
_N_OUT = 13


@njit(cache=True, inline="always", error_model="numpy")
def _lane_outputs(a, t, o, Y, G, iY, iG, iC, iCT):
    """Lane t of a block: beam_constants, _beam_lane and criterion_and_energies into
    o[:, t], for a bond of material (Y, G) with reciprocals iY, iG, iC, iCT."""
    # (the capacities are not needed here: criterion_and_energies takes the material's
    # reciprocals)
    kr, ks, kb, kt, _, _, _, _, l0, lever1, lever2 = \
        beam_constants(a[_A_D, t], a[_A_D + 1, t], a[_A_D + 2, t], a[_A_R1, t],
                       a[_A_R2, t], Y, G, 1.0, 1.0)
    (o[O_F0, t], o[O_F1, t], o[O_F2, t], o[O_M10, t], o[O_M11, t], o[O_M12, t],
     o[O_M20, t], o[O_M21, t], o[O_M22, t], fn, fs, mt, mb, scalar) = _beam_lane(
         a, t, kr, ks, kb, kt, l0, lever1, lever2)
    o[O_SCALAR, t] = 1.0 if scalar else 0.0
    o[O_CRIT, t], o[O_E, t], o[O_BEND, t] = criterion_and_energies(
        fn, fs, mt, mb, a[_A_D, t], a[_A_D + 1, t], a[_A_D + 2, t], iY, iG, iC, iCT)


@njit(cache=True, inline="always", error_model="numpy")
def _bond_block(blk, ids, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit, benergy,
                bbend, record, fields, owner, me, epart, mrow, direct, gather, Fp, Mp,
                a, o, sc, mine):
    """Block blk of bond_forces: stage, evaluate the lanes, recompute the scalar lanes,
    then either store the rows (`direct` False) or add the loads to Fp, Mp in bond
    order at the ends whose particle does not `gather` its rows, and store the rows of
    the bonds with an end that does (`direct`). a, o, sc, mine: the block's scratch
    (_block_scratch), reused from block to block."""
    nb = len(ids)
    lo = blk * BOND_LANES
    m = min(nb, lo + BOND_LANES) - lo
    m0 = mat[ids[lo]]
    mixed = False
    for t in range(m):
        # unsigned indices: no negative-index fix-up on each of the ~26 loads
        b = np.uint64(ids[lo + t])
        i = np.uint64(bi[b])
        j = np.uint64(bj[b])
        for k in range(3):
            a[_A_DX + k, t] = x[j, k] - x[i, k]
            a[_A_D + k, t] = bD[b, k]
        for k in range(4):
            a[_A_Q1 + k, t] = q[i, k]
            a[_A_Q2 + k, t] = q[j, k]
        a[_A_R1, t] = r[i]
        a[_A_R2, t] = r[j]
        mixed |= mat[b] != m0
        mine[t] = owner[i] == me
    # each lane's material values staged beside its inputs: one inlined copy of the
    # lane code serves both the usual one-material blocks and the mixed ones
    if mixed:
        for t in range(m):
            for k in range(_N_IN - _S_MAT):
                a[_S_MAT + k, t] = mrow[mat[ids[lo + t]], k]
    else:
        for k in range(_N_IN - _S_MAT):
            v = mrow[m0, k]
            for t in range(m):
                a[_S_MAT + k, t] = v
    for t in range(m):
        _lane_outputs(a, t, o, a[_S_MAT, t], a[_S_MAT + 1, t], a[_S_MAT + 2, t],
                      a[_S_MAT + 3, t], a[_S_MAT + 4, t], a[_S_MAT + 5, t])
    # the few lanes the vector path does not cover (large angles, broken bonds)
    # recomputed by the scalar function, whose values go back into the lanes' outputs
    nsc = 0
    for t in range(m):
        if o[O_SCALAR, t] != 0.0 or not alive[ids[lo + t]]:
            sc[nsc] = t
            nsc += 1
    for u in range(nsc):
        t = sc[u]
        b = ids[lo + t]
        bond_step(b, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit, benergy, bbend)
        for k in range(9):
            o[O_F0 + k, t] = load[b, k]
        o[O_CRIT, t] = crit[b]
        o[O_E, t] = benergy[b]
        o[O_BEND, t] = bbend[b]
    if direct:
        # each bond's loads added where the particle stage would gather them, in the
        # same order (bond order = each particle's CSR order), so the same sums,
        # without the rows; a particle whose bonds lie in several threads' parts
        # (`gather`) takes its loads from the rows instead
        for t in range(m):
            b = ids[lo + t]
            if alive[b]:
                i = np.uint64(bi[b])
                j = np.uint64(bj[b])
                gi = gather[i] != 0
                gj = gather[j] != 0
                if not gi:
                    for k in range(3):
                        Fp[i, k] += o[O_F0 + k, t]
                        Mp[i, k] += o[O_M10 + k, t]
                if not gj:
                    for k in range(3):
                        Fp[j, k] -= o[O_F0 + k, t]
                        Mp[j, k] += o[O_M20 + k, t]
                if (gi or gj) and not fields:
                    for k in range(9):
                        load[b, k] = o[O_F0 + k, t]
    if not direct or fields:
        # (direct: the rows on a run's last step, for Simulation.bond_loads)
        for t in range(m):
            b = ids[lo + t]
            for k in range(9):
                load[b, k] = o[O_F0 + k, t]
    nfail = 0
    for t in range(m):
        if o[O_CRIT, t] > 1.0:
            alive[ids[lo + t]] = BOND_FAILING
            nfail += 1
    epart[blk, 2] = nfail
    if fields:
        for t in range(m):
            b = ids[lo + t]
            crit[b] = o[O_CRIT, t]
            benergy[b] = o[O_E, t]
            bbend[b] = o[O_BEND, t]
    if record:
        esum = 0.0
        bsum = 0.0
        for t in range(m):
            if mine[t]:
                esum += o[O_E, t]
                bsum += o[O_BEND, t]
        epart[blk, 0] = esum
        epart[blk, 1] = bsum


@njit(cache=True, inline="always")
def _block_scratch():
    """The staged inputs, the lane outputs, the scalar lanes and the owner flags of one
    block: allocated once per part, not per block (four heap calls per 128 bonds)."""
    return (np.empty((_N_IN, BOND_LANES)), np.empty((_N_OUT, BOND_LANES)),
            np.empty(BOND_LANES, dtype=np.int64), np.empty(BOND_LANES, dtype=np.bool_))


# blocks per part on the all-rows path (every bond stores its row, so any split will do)
_ROW_BLOCKS = 8


@njit(cache=True, forceinline=True, error_model="numpy")
def _bond_part(first, last, ids, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit,
               benergy, bbend, record, fields, owner, me, epart, mrow, direct, gather, Fp, Mp):
    """The blocks first..last-1 of bond_forces, one thread's part. Its own kernel, so that
    the inlined block code is compiled outside Numba's parallel passes (which take
    seconds over it); LLVM inlines it into the thread's loop, where the arrays are
    known not to alias."""
    a, o, sc, mine = _block_scratch()
    for blk in range(first, last):
        _bond_block(blk, ids, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit, benergy,
                    bbend, record, fields, owner, me, epart, mrow, direct, gather, Fp, Mp,
                    a, o, sc, mine)


@njit(cache=True)
def part_cuts(ids, bounds):
    """The first bond of each part of `ids` but the first (a sorted list: part t holds
    the bonds cuts[t-1] <= b < cuts[t]); past the end for an empty part."""
    nb = len(ids)
    cuts = np.empty(max(len(bounds) - 2, 0), dtype=np.int64)
    for t in range(len(cuts)):
        s = bounds[t + 1]
        cuts[t] = ids[s] if s < nb else np.iinfo(np.int64).max
    return cuts


@njit(cache=True)
def shared_particles(cuts, ptr, idx, gather):
    """gather[p] = 1 where the bonds of particle p may fall in two parts of the bond
    list (part_cuts): its CSR (ptr, idx, in bond order) spans a cut. bond_forces' parts
    run on different threads, so such a particle takes its bond loads from the rows,
    the others have theirs added directly; 0 elsewhere. Every bond of the CSR counts
    (broken ones too), so the flags stay valid however the list of intact bonds
    shrinks, as long as the cuts do not move."""
    for p in range(len(gather)):
        lo = ptr[p]
        hi = ptr[p + 1]
        g = 0
        if hi > lo:
            first = idx[lo]
            last = idx[hi - 1]
            for c in cuts:
                if first < c <= last:
                    g = 1
        gather[p] = g


@njit(cache=True)
def part_bounds(nb, nparts):
    """Positions splitting nb bonds into nparts parts of whole blocks (BOND_LANES),
    as even as whole blocks allow: bounds[t]..bounds[t+1]-1 is part t (empty for
    nparts 0: bond_forces' all-rows path)."""
    nblk = (nb + BOND_LANES - 1) // BOND_LANES
    bounds = np.empty(nparts + 1 if nparts > 0 else 0, dtype=np.int64)
    for t in range(len(bounds)):
        bounds[t] = min(nb, (t * nblk // nparts) * BOND_LANES)
    return bounds


@njit(cache=True)
def plan_parts(ids, nparts, ptr, idx, gather, plan):
    """The parts of `ids` for bond_forces (part_bounds) and, when their cuts moved
    since `plan` = (parts, cuts...) was written, the particles that gather their rows
    (shared_particles). Returns the bounds."""
    bounds = part_bounds(len(ids), nparts)
    cuts = part_cuts(ids, bounds)
    keep = len(plan) > nparts
    same = keep and plan[0] == nparts
    for t in range(len(cuts)):
        same = same and plan[1 + t] == cuts[t]
    if not same:
        shared_particles(cuts, ptr, idx, gather)
        if keep:
            plan[0] = nparts
            plan[1:1 + len(cuts)] = cuts
    return bounds


@njit(cache=True, parallel=True, error_model="numpy")
def bond_forces(ids, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit, benergy, bbend,
                record, fields, owner, me, epart, bounds, gather, Fp, Mp):
    """Forces, moments and failure criteria of the bonds `ids` (docs/model.md §3); bonds whose
    criterion exceeds 1 are marked BOND_FAILING (removed at the start of the next step).

    With `bounds` (part_bounds: len(bounds) - 1 parts of whole blocks, one thread
    each), each part walks its bonds in order and adds their loads to Fp, Mp (zeroed
    by the caller) at the ends whose particle lies in no other part; a particle with
    bonds in several parts (`gather`, shared_particles) takes them from the rows of
    `load`, which the particle stage adds in CSR order. A particle's CSR is in bond
    order, so either way its sum is the same sequence of additions: bit-identical
    results for any number of parts, and the rows are written and read only where
    two parts meet. With an empty `bounds` every bond writes its row (threaded over
    the blocks) and every particle gathers them.

    Blocks of BOND_LANES bonds: gather their inputs into contiguous lanes, evaluate all
    lanes branch-free (vectorised), recompute the few large-angle or broken bonds with
    the exact scalar function, scatter. With `record`, per block the sums of the bond
    energies (ESyS's stored energy, and mb^2/2kb: the part of the bending work it leaves
    out) over bonds whose first particle has owner `me` (epart[block, :2] = (energy,
    bend)); always epart[block, 2], the number of the block's bonds marked failing;
    with `fields` also the per-bond values crit, benergy and bbend and every row (the
    kernels write them on the last step of a run only: nothing inside a step reads them).
    """
    nb = len(ids)
    nblk = (nb + BOND_LANES - 1) // BOND_LANES
    # the staged material values: the stiffness moduli and the reciprocals of the
    # criterion and energies (criterion_and_energies), once per material
    mrow = np.empty((mat_prm.shape[0], _N_IN - _S_MAT))
    for k in range(mat_prm.shape[0]):
        mrow[k, 0] = mat_prm[k, M_Y]
        mrow[k, 1] = mat_prm[k, M_G]
        mrow[k, 2] = 1.0 / mat_prm[k, M_Y]
        mrow[k, 3] = 1.0 / mat_prm[k, M_G]
        mrow[k, 4] = 1.0 / mat_prm[k, M_C]
        mrow[k, 5] = 1.0 / mat_prm[k, M_CT]
    # one loop for both paths, so the block code is compiled once: the all-rows path
    # (empty bounds) is the parts path with _ROW_BLOCKS blocks per part, storing every row
    direct = len(bounds) > 1
    nparts = len(bounds) - 1 if direct else (nblk + _ROW_BLOCKS - 1) // _ROW_BLOCKS
    for t in prange(nparts):
        if direct:
            first = bounds[t] // BOND_LANES
            last = (bounds[t + 1] + BOND_LANES - 1) // BOND_LANES
        else:
            first, last = t * _ROW_BLOCKS, min(nblk, (t + 1) * _ROW_BLOCKS)
        _bond_part(first, last, ids, x, q, r, bi, bj, bD, mat, mat_prm, alive, load, crit,
                   benergy, bbend, record, fields, owner, me, epart, mrow, direct, gather,
                   Fp, Mp)
