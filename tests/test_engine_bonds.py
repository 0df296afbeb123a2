"""Brittle-beam bonds (docs/model.md §3), read independently of silcsim/engine/bonds.py.

- ESyS-Particle's own forces/moments in the 18 golden two-particle configurations
  (../shared/reference/esys/esys_bond_golden.json), through the kernel and through a
  Simulation step;
- one bond under small deformations against the linearised docs/model.md §3 model (stiffnesses
  kr, ks, kb, kt), in random directions, with pre-rotated particles (frame invariance);
- a rigidly rotated bonded cluster carries no bond force;
- bond constants, failure criterion and stored energy formulas.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers import bond_kernel as kernel
from helpers import fcc_cluster, perp_unit, qaxis, random_unit

from silcsim.engine import (
    Material,
    Simulation,
    bond_constants,
    bond_failure_criterion,
    bond_strain_energy,
)

# the ESyS-computed golden vectors, carried by the repository (tests/data/esys/README.md)
GOLDEN = Path(__file__).resolve().parent / "data" / "esys" / "esys_bond_golden.json"

# columns of bond_constants (documented order in bonds.py)
KR, KS, KB, KT, FN_MAX, FS_MAX, MB_MAX, MT_MAX, L0, LEVER1, LEVER2 = range(11)


# --- small quaternion helpers (Hamilton, (w, x, y, z), body -> world) -------------------
def qmul(a, b):
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])


def rotmat(q):
    """R(q) exactly as docs/model.md §3 writes it."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def spec_constants(Dlen, r1, r2, Y, nu, C, ta):
    """docs/model.md §3 bond constants written out independently."""
    Rb = Dlen / 2
    A = math.pi * Rb**2
    Ib = math.pi * Rb**4 / 4
    J = math.pi * Rb**4 / 2
    G = Y / (2 * (1 + nu))
    return dict(kr=Y * A / Dlen, ks=G * A / Dlen, kb=Y * Ib / Dlen, kt=G * J / Dlen,
                fn_max=A * C / ta, fs_max=A * C, mb_max=Ib * C / (ta * Rb), mt_max=J * C / Rb,
                L0=r1 + r2, A=A, Ib=Ib, J=J, Rb=Rb)


# --- golden vectors ----------------------------------------------------------------------
with open(GOLDEN) as fh:
    GOLD = json.load(fh)
CASES = {c["name"]: c for c in GOLD["cases"]}
R1G, R2G = GOLD["radii"]
MATG = GOLD["material"]
REL = 1e-8       # relative to the largest component of the vector
FLOOR = 1e-5     # absolute, ESyS's acos round-off floor on straight bonds
ATOL = 1e-12     # round-off of kr*(rho - L0) at rest (kr*L0*eps ~ 1e-13)


def golden_constants(case):
    return bond_constants(np.array(case["D"]), R1G, R2G, MATG["youngs_modulus"],
                          MATG["poisson_ratio"], MATG["cohesion"], MATG["tan_angle"])[0]


def is_straight(case):
    """The bond direction in body frame 1 is parallel to D (detected from the data)."""
    r = rotmat(case["q1"]).T @ (np.array(case["x2"]) - np.array(case["x1"]))
    D = np.array(case["D"])
    return np.linalg.norm(np.cross(r, D)) <= 1e-12 * np.linalg.norm(r) * np.linalg.norm(D)


def shows_minus_z_bug(case):
    """Bond exactly along -z in body frame 1 with a relative rotation: ESyS doubles the
    twist/bending moments there (docs/model.md §3); a pure stretch along -z is unaffected."""
    r = rotmat(case["q1"]).T @ (np.array(case["x2"]) - np.array(case["x1"]))
    return r[0] == 0.0 and r[1] == 0.0 and r[2] < 0.0 and case["q1"] != case["q2"]


def check_vec(got, want, straight, what):
    got, want = np.asarray(got, float), np.asarray(want, float)
    tol = REL * np.max(np.abs(want)) + ATOL
    if straight:
        tol = max(tol, FLOOR)
    err = np.max(np.abs(got - want))
    assert err <= tol, f"{what}: got {got}, ESyS {want}, |err| {err:.3g} > tol {tol:.3g}"


COMPARED = [n for n, c in CASES.items() if not shows_minus_z_bug(c)]


def test_golden_file_has_the_18_cases_and_one_minus_z_case():
    assert len(CASES) == 18
    assert [n for n, c in CASES.items() if shows_minus_z_bug(c)] == ["o_bond_minus_z_twist"]
    # the straight (round-off floor) cases are detected from the data, not by name
    straight = {n for n, c in CASES.items() if is_straight(c)}
    assert {"a_stretch", "c_twist", "g_twist_p1", "l_rest", "p_bond_minus_z_stretch"} <= straight
    assert not straight & {"b_sideways", "e_combined_small", "h_combined_large",
                           "f_rigid_rotation_p1_only", "m_bond_plus_z", "n_bond_minus_z"}


@pytest.mark.parametrize("name", COMPARED)
def test_kernel_reproduces_esys_golden_forces_and_moments(name):
    case = CASES[name]
    c = golden_constants(case)
    F, M1, M2, *_ = kernel(case["x1"], case["x2"], case["q1"], case["q2"], case["D"], c)
    st = is_straight(case)
    check_vec(F, case["F1"], st, f"{name} F1")
    check_vec(-F, case["F2"], st, f"{name} F2")
    check_vec(M1, case["M1"], st, f"{name} M1")
    check_vec(M2, case["M2"], st, f"{name} M2")


@pytest.mark.parametrize("name", COMPARED)
def test_kernel_reproduces_esys_breaking_criterion_and_energy(name):
    case = CASES[name]
    c = golden_constants(case)
    _, _, _, fn, fs, mt, mb = kernel(case["x1"], case["x2"], case["q1"], case["q2"],
                                      case["D"], c)
    crit = bond_failure_criterion(fn, fs, mt, mb, c[FN_MAX], c[FS_MAX], c[MB_MAX], c[MT_MAX])
    energy = bond_strain_energy(fn, fs, mt, mb, c[KR], c[KS], c[KB], c[KT])
    # ESyS prints 6 significant digits; on straight bonds its shear floor (<= FLOOR) adds
    # at most FLOOR/Fs_max to n + s and FLOOR^2/(2 ks) to the energy
    st = is_straight(case)
    crit_tol = 1e-5 * abs(case["breaking_criterion"]) + 1e-20 + (FLOOR / c[FS_MAX] if st else 0)
    e_tol = 1e-5 * abs(case["potential_energy"]) + 1e-20 + (FLOOR**2 / (2 * c[KS]) if st else 0)
    assert abs(crit - case["breaking_criterion"]) <= crit_tol, (crit, case["breaking_criterion"])
    assert abs(energy - case["potential_energy"]) <= e_tol, (energy, case["potential_energy"])


def test_minus_z_case_shows_esys_doubled_twist_and_engine_follows_spec():
    """Case o: ESyS builds a non-unit qm for a bond exactly along -z and doubles the twist;
    the engine must give the model's value kt*psi (docs/model.md §3), i.e. half of ESyS's."""
    case = CASES["o_bond_minus_z_twist"]
    c = golden_constants(case)
    F, M1, M2, fn, fs, mt, mb = kernel(case["x1"], case["x2"], case["q1"], case["q2"],
                                        case["D"], c)
    w, _, _, z = case["q2"]
    psi = 2 * math.atan2(z, w)
    np.testing.assert_allclose(M1, [0, 0, c[KT] * psi], rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(M2, [0, 0, -c[KT] * psi], rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(2 * M1, case["M1"], rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(2 * M2, case["M2"], rtol=1e-8, atol=1e-15)
    assert np.max(np.abs(F)) <= ATOL
    crit = bond_failure_criterion(fn, fs, mt, mb, c[FN_MAX], c[FS_MAX], c[MB_MAX], c[MT_MAX])
    energy = bond_strain_energy(fn, fs, mt, mb, c[KR], c[KS], c[KB], c[KT])
    assert crit == pytest.approx(case["breaking_criterion"] / 2, rel=1e-5)
    assert energy == pytest.approx(case["potential_energy"] / 4, rel=1e-5)


def _golden_sim(case):
    """Two bonded spheres created at x1, x1 + D (q = 1), then set to the golden state."""
    x1 = np.array(case["x1"])
    D = np.array(case["D"])
    mat = Material(youngs_modulus=MATG["youngs_modulus"], poisson_ratio=MATG["poisson_ratio"],
                   cohesion=MATG["cohesion"], tan_angle=MATG["tan_angle"])
    sim = Simulation(np.array([x1, x1 + D]), [R1G, R2G], masses=[1.0, 1.0], bonds=[[0, 1]],
                     materials=[mat], gravity=0.0, dt=1e-6, contacts=True, check_dt=False,
                     threads=1)
    P = sim.particles
    P.x[1] = case["x2"]
    P.q[0] = case["q1"]
    P.q[1] = case["q2"]
    return sim


@pytest.mark.parametrize("name", COMPARED)
def test_simulation_step_applies_the_golden_bond_loads(name):
    """Through the stepper: the force/moment actually applied to each particle (read back
    from the velocity change of one step from rest) equals ESyS's, and the stepper's
    per-bond result equals the kernel's (same code path, no stale compiled copy)."""
    case = CASES[name]
    sim = _golden_sim(case)
    P = sim.particles
    sim.run(1)
    dt = sim.dt
    F1 = P.m[0] * P.v[0] / dt
    F2 = P.m[1] * P.v[1] / dt
    M1 = P.inertia[0] * P.w[0] / dt
    M2 = P.inertia[1] * P.w[1] / dt
    st = is_straight(case)
    check_vec(F1, case["F1"], st, f"{name} applied F1")
    check_vec(F2, case["F2"], st, f"{name} applied F2")
    check_vec(M1, case["M1"], st, f"{name} applied M1")
    check_vec(M2, case["M2"], st, f"{name} applied M2")
    # the stepper's own bond (D = (x1 + D) - x1 as stored, rounded) through the kernel
    Fk, M1k, M2k, *_ = kernel(case["x1"], case["x2"], case["q1"], case["q2"], sim.bonds.D[0],
                              sim.bond_constants[0])
    scale = max(np.max(np.abs(Fk)), np.max(np.abs(M1k)), np.max(np.abs(M2k)), 1e-300)
    np.testing.assert_allclose(sim.bond_loads[0][0], Fk, rtol=0, atol=1e-13 * scale + 1e-300)
    np.testing.assert_allclose(sim.bond_loads[1][0], np.r_[M1k, M2k], rtol=0,
                               atol=1e-13 * scale + 1e-300)


def test_particle_force_and_moment_arrays_hold_the_last_step_totals():
    """Simulation.particles.F / .M are documented as the total force and moment of the
    last step: they must equal what the integrator applied (m dv/dt, I dw/dt)."""
    case = CASES["e_combined_small"]
    sim = _golden_sim(case)
    P = sim.particles
    sim.run(1)
    np.testing.assert_allclose(P.F, P.m[:, None] * P.v / sim.dt, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(P.M, P.inertia[:, None] * P.w / sim.dt, rtol=1e-10, atol=1e-14)


# --- bond constants / criterion / energy formulas ----------------------------------------
def test_bond_constants_follow_spec():
    rng = np.random.default_rng(7)
    D = rng.normal(size=(5, 3))
    r1 = rng.uniform(0.2, 0.6, 5)
    r2 = rng.uniform(0.2, 0.6, 5)
    Y = rng.uniform(100, 5000, 5)
    nu = rng.uniform(0.1, 0.4, 5)
    C = rng.uniform(1, 50, 5)
    ta = rng.uniform(0.3, 1.5, 5)
    got = bond_constants(D, r1, r2, Y, nu, C, ta)
    for b in range(5):
        e = spec_constants(np.linalg.norm(D[b]), r1[b], r2[b], Y[b], nu[b], C[b], ta[b])
        want = [e["kr"], e["ks"], e["kb"], e["kt"], e["fn_max"], e["fs_max"], e["mb_max"],
                e["mt_max"], e["L0"], r1[b] / e["L0"], r2[b] / e["L0"]]
        np.testing.assert_allclose(got[b], want, rtol=1e-13)


def test_failure_criterion_is_mohr_coulomb_with_tension_cutoff():
    e = spec_constants(1.0, 0.5, 0.5, 1000.0, 0.25, 10.0, 0.7)
    args = (e["fn_max"], e["fs_max"], e["mb_max"], e["mt_max"])
    # pure tension at the cut-off, pure shear at A C, pure twist/bend at their capacities
    assert bond_failure_criterion(e["fn_max"], 0, 0, 0, *args) == pytest.approx(1.0)
    assert bond_failure_criterion(0, e["A"] * 10.0, 0, 0, *args) == pytest.approx(1.0)
    assert bond_failure_criterion(0, 0, e["J"] * 10.0 / e["Rb"], 0, *args) == pytest.approx(1)
    assert bond_failure_criterion(0, 0, 0, e["Ib"] * 10.0 / (0.7 * e["Rb"]), *args) == \
        pytest.approx(1.0)
    # equivalent stress form: break when tau > C - sigma tanAngle
    rng = np.random.default_rng(3)
    for _ in range(50):
        fn, fs, mt, mb = rng.normal() * 5, abs(rng.normal()) * 5, abs(rng.normal()), \
            abs(rng.normal())
        sigma = fn / e["A"] + mb * e["Rb"] / e["Ib"]
        tau = fs / e["A"] + mt * e["Rb"] / e["J"]
        crit = bond_failure_criterion(fn, fs, mt, mb, *args)
        assert (crit > 1) == (tau > 10.0 - sigma * 0.7)
        # compression raises the shear capacity
        assert bond_failure_criterion(-abs(fn), fs, mt, mb, *args) <= crit + 1e-15


def test_strain_energy_formula():
    assert bond_strain_energy(2.0, 3.0, 5.0, 7.0, 11.0, 13.0, 17.0, 19.0) == pytest.approx(
        4 / 22 + 9 / 26 + 25 / 38 + 49 / 34, rel=1e-14)


# --- small deformations: linearised docs/model.md §3 ---------------------------------------------
def linear_bond(u, L0, r1, r2, k, delta, phi1, phi2):
    """Loads of a touching bond (|D| = L0, along u) for a small displacement delta of
    particle 2 relative to 1 and small rotation vectors phi1, phi2 (first order in
    docs/model.md §3): normal kr*(delta.u); shear displacement
    s = (delta - phi1 x L0 u) perpendicular to u with F = ks*L0*gamma = ks*|s| towards
    s; relative rotation phi2 - phi1 = psi u + b:
    M_t = kt psi u, M_b = kb b/2, F_sr = ks L0/2 (u x b), M_sr = -ks L0/2 b,
    M_st = ks (u x s); lever arms r1, r2."""
    s = delta - np.cross(phi1, L0 * u)
    s -= s.dot(u) * u
    rel = phi2 - phi1
    psi = rel.dot(u)
    b = rel - psi * u
    F = k["kr"] * delta.dot(u) * u + k["ks"] * s + 0.5 * k["ks"] * L0 * np.cross(u, b)
    Mbt = 0.5 * k["kb"] * b + k["kt"] * psi * u
    Ms = k["ks"] * np.cross(u, s) - 0.5 * k["ks"] * L0 * b
    return F, Mbt + Ms * r1, Ms * r2 - Mbt


def rotvec_quat(phi):
    a = np.linalg.norm(phi)
    return np.array([1.0, 0, 0, 0]) if a == 0 else qaxis(phi, a)


MODES = ["stretch", "compress", "twist2", "twist1", "bend2", "bend1", "shear", "combined"]


def _deformation(mode, u, L0, rng, eps=1e-4):
    z = np.zeros(3)
    e = perp_unit(u, rng)
    if mode == "stretch":
        return eps * L0 * u, z, z
    if mode == "compress":
        return -eps * L0 * u, z, z
    if mode == "twist2":
        return z, z, eps * u
    if mode == "twist1":
        return z, eps * u, z
    if mode == "bend2":
        return z, z, eps * e
    if mode == "bend1":
        return z, eps * e, z
    if mode == "shear":
        return eps * L0 * e, z, z
    return eps * L0 * rng.normal(size=3), eps * rng.normal(size=3), eps * rng.normal(size=3)


def _check_small(got, want, what):
    """Each load within 1 % of its expected magnitude; loads expected to vanish below
    1e-3 of the case's largest load (forces and moments/L0 compared in one unit)."""
    F, M1, M2 = got
    Fe, M1e, M2e, L = want
    scale = max(np.linalg.norm(Fe), np.linalg.norm(M1e) / L, np.linalg.norm(M2e) / L)
    for g, w, unit, name in ((F, Fe, 1.0, "F"), (M1, M1e, L, "M1"), (M2, M2e, L, "M2")):
        err = np.linalg.norm(g - w)
        tol = max(0.01 * np.linalg.norm(w), 1e-3 * scale * unit)
        assert err <= tol, f"{what} {name}: got {g}, expected {w} (err {err:.3g} > {tol:.3g})"


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("seed", range(4))
def test_small_deformation_stiffnesses_and_frame_invariance(mode, seed):
    rng = np.random.default_rng(100 + seed)
    r1, r2 = rng.uniform(0.25, 0.6, 2)
    Y, nu = rng.uniform(500, 4000), rng.uniform(0.15, 0.35)
    L0 = r1 + r2
    u = random_unit(rng)               # world bond direction
    k = spec_constants(L0, r1, r2, Y, nu, 1e30, 1.0)
    delta, phi1, phi2 = _deformation(mode, u, L0, rng)
    want = linear_bond(u, L0, r1, r2, k, delta, phi1, phi2)
    x1 = rng.normal(size=3) * 10
    # (a) particles with q = 1 at creation
    c = bond_constants(L0 * u, r1, r2, Y, nu, 1e30, 1.0)[0]
    q1, q2 = rotvec_quat(phi1), rotvec_quat(phi2)
    F, M1, M2, *_ = kernel(x1, x1 + L0 * u + delta, q1, q2, L0 * u, c)
    _check_small((F, M1, M2), (*want, L0), f"{mode} q=1")
    # (b) both particles pre-rotated by the same random rotation g before the bond is made
    # (D stored in body frame 1), then deformed in the world frame
    g = random_quat(rng)
    Dg = rotmat(g).T @ (L0 * u)
    cg = bond_constants(Dg, r1, r2, Y, nu, 1e30, 1.0)[0]
    Fg, M1g, M2g, *_ = kernel(x1, x1 + L0 * u + delta, qmul(rotvec_quat(phi1), g),
                              qmul(rotvec_quat(phi2), g), Dg, cg)
    _check_small((Fg, M1g, M2g), (*want, L0), f"{mode} pre-rotated")
    # (c) the deformed state of (a) rotated rigidly (positions and orientations) by h:
    # the loads rotate with it
    h = random_quat(rng)
    Rh = rotmat(h)
    xo = rng.normal(size=3)
    y1 = xo + Rh @ (x1 - xo)
    y2 = xo + Rh @ (x1 + L0 * u + delta - xo)
    Fh, M1h, M2h, *_ = kernel(y1, y2, qmul(h, q1), qmul(h, q2), L0 * u, c)
    scale = max(np.linalg.norm(F), np.linalg.norm(M1) / L0, np.linalg.norm(M2) / L0)
    np.testing.assert_allclose(Fh, Rh @ F, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(M1h, Rh @ M1, rtol=0, atol=1e-7 * scale * L0)
    np.testing.assert_allclose(M2h, Rh @ M2, rtol=0, atol=1e-7 * scale * L0)


def test_small_deformation_through_simulation_with_prerotated_particles():
    """Same as above through the Simulation API: orientations given at creation."""
    rng = np.random.default_rng(11)
    r1, r2 = 0.45, 0.3
    L0 = r1 + r2
    Y, nu = 2000.0, 0.2
    k = spec_constants(L0, r1, r2, Y, nu, 1e30, 1.0)
    for mode in MODES:
        u = random_unit(rng)
        g = random_quat(rng)
        x1 = rng.normal(size=3)
        sim = Simulation(np.array([x1, x1 + L0 * u]), [r1, r2], masses=[1.0, 1.0],
                         bonds=[[0, 1]], materials=[Material(Y, nu)], orientations=[g, g],
                         gravity=0.0, dt=1e-6, check_dt=False, threads=1)
        delta, phi1, phi2 = _deformation(mode, u, L0, rng)
        P = sim.particles
        P.x[1] += delta
        P.q[0] = qmul(rotvec_quat(phi1), g)
        P.q[1] = qmul(rotvec_quat(phi2), g)
        sim.run(1)
        F = P.m[0] * P.v[0] / sim.dt
        np.testing.assert_allclose(P.m[1] * P.v[1] / sim.dt, -F, rtol=1e-9, atol=1e-12)
        M1 = P.inertia[0] * P.w[0] / sim.dt
        M2 = P.inertia[1] * P.w[1] / sim.dt
        _check_small((F, M1, M2), (*linear_bond(u, L0, r1, r2, k, delta, phi1, phi2), L0),
                     f"simulation {mode}")


def test_bond_at_rest_in_any_orientation_is_unloaded():
    rng = np.random.default_rng(5)
    for _ in range(20):
        r1, r2 = rng.uniform(0.2, 0.6, 2)
        u = random_unit(rng)
        g = random_quat(rng)
        Dg = rotmat(g).T @ ((r1 + r2) * u)
        c = bond_constants(Dg, r1, r2, 1000.0, 0.25, 1e30, 1.0)[0]
        x1 = rng.normal(size=3)
        F, M1, M2, fn, fs, mt, mb = kernel(x1, x1 + (r1 + r2) * u, g, g, Dg, c)
        scale = c[KR] * c[L0] * 1e-12
        assert np.max(np.abs(F)) < scale
        assert np.max(np.abs(M1)) < scale * c[L0] and np.max(np.abs(M2)) < scale * c[L0]


# --- a rigidly rotated cluster -----------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_rigidly_rotated_bonded_cluster_has_no_bond_force(seed):
    rng = np.random.default_rng(seed)
    x, r, bonds = fcc_cluster()
    assert 100 <= len(x) <= 200 and len(bonds) > 4 * len(x)
    sim = Simulation(x, r, density=1e-3, bonds=bonds, materials=[Material(1000.0)],
                     gravity=0.0, contacts=True, threads=1)
    g = random_quat(rng) if seed else qaxis([1, 1, 0], 2.5)   # large rotations
    R = rotmat(g)
    centre = x.mean(axis=0) + rng.normal(size=3)
    P = sim.particles
    P.x[:] = centre + (x - centre) @ R.T + rng.normal(size=3) * 5  # plus a translation
    P.q[:] = g
    sim.run(1)
    B = sim.bonds
    kr = sim.bond_constants[:, KR].max()
    tol = kr * 0.5 * 1e-12
    BF, BM = sim.bond_loads
    assert np.max(np.abs(BF)) < tol
    assert np.max(np.abs(BM)) < tol
    # and nothing was applied to the particles (contacts between bonded pairs are skipped)
    assert np.max(np.abs(P.v)) * P.m.max() / sim.dt < tol
    assert np.max(np.abs(P.w)) * P.inertia.max() / sim.dt < tol * 0.5
    assert sim.series()["bond_energy_mJ"].iloc[-1] < 1e-20
    assert B.alive.all()


def test_kernel_criterion_and_energies_equal_the_spec_forms():
    """The kernels' division-free criterion and energies (criterion_and_energies) equal
    bond_failure_criterion and bond_strain_energy of beam_constants to round-off."""
    from silcsim.engine.bonds import beam_constants, criterion_and_energies

    rng = np.random.default_rng(7)
    for _ in range(200):
        D = rng.normal(size=3) * rng.uniform(0.1, 2.0)
        r1, r2 = rng.uniform(0.1, 1.0, 2)
        Y, nu, C, ta = rng.uniform(1e3, 1e5), rng.uniform(0, 0.45), rng.uniform(1, 100), \
            rng.uniform(0.2, 2.0)
        G = Y / (2 * (1 + nu))
        fn, fs, mt, mb = rng.normal(size=4) * [10, 10, 1, 1]
        fs, mt, mb = abs(fs), abs(mt), abs(mb)
        kr, ks, kb, kt, fn_max, fs_max, mb_max, mt_max, *_ = beam_constants(
            *D, r1, r2, Y, G, C, C / ta)
        crit, energy, bend = criterion_and_energies(fn, fs, mt, mb, *D, 1 / Y, 1 / G, 1 / C,
                                                    ta / C)
        ref = bond_failure_criterion(fn, fs, mt, mb, fn_max, fs_max, mb_max, mt_max)
        scale = abs(fn / fn_max) + fs / fs_max + mt / mt_max + mb / mb_max
        assert abs(crit - ref) <= 1e-14 * scale
        assert energy == pytest.approx(bond_strain_energy(fn, fs, mt, mb, kr, ks, kb, kt),
                                       rel=1e-14)
        assert bend == pytest.approx(0.5 * mb * mb / kb, rel=1e-14)


def test_vector_lanes_equal_the_scalar_bond_bit_for_bit():
    """bond_forces' vectorised lanes (the small-angle path) give the same bits as the
    scalar brittle_beam_bond, for bonds in every direction (also near and exactly along
    -z, where the lanes hand over), small and large deformations, and several materials;
    and nearly every bond of an intact specimen stays in the lanes."""
    from silcsim.engine.bonds import (
        BOND_LANES,
        FRAME_MIN,
        _beam_lane,
        beam_constants,
        bond_forces,
        brittle_beam_bond,
        criterion_and_energies,
        material_rows,
        part_bounds,
    )
    from silcsim.engine.state import BOND_FAILING

    rng = np.random.default_rng(3)
    m = 1000
    r = rng.uniform(0.2, 0.6, 2 * m)
    bi, bj = np.arange(0, 2 * m, 2), np.arange(1, 2 * m, 2)
    u = np.array([random_unit(rng) for _ in range(m)])
    u[:20] = [0.0, 0.0, -1.0]                                  # exactly along -z
    u[20:60] = [random_unit(rng) * 1e-2 + [0.0, 0.0, -1.0] for _ in range(40)]
    u[20:60] /= np.linalg.norm(u[20:60], axis=1)[:, None]       # near -z
    g = np.array([random_quat(rng) for _ in range(m)])
    D = np.array([rotmat(gk).T @ ((r[a] + r[b]) * uk) for gk, uk, a, b in zip(g, u, bi, bj)])
    x = np.zeros((2 * m, 3))
    q = np.zeros((2 * m, 4))
    eps = np.where(np.arange(m) < 900, 1e-3, 5e-2)            # the last 100: large angles
    for k in range(m):
        x[bi[k]] = rng.normal(size=3)
        x[bj[k]] = x[bi[k]] + (r[bi[k]] + r[bj[k]]) * u[k] + eps[k] * rng.normal(size=3)
        q[bi[k]] = qmul(rotvec_quat(eps[k] * rng.normal(size=3)), g[k])
        q[bj[k]] = qmul(rotvec_quat(eps[k] * rng.normal(size=3)), g[k])
    mat = rng.integers(0, 2, m)
    mat[:BOND_LANES] = 0                                         # one block of one material
    rows = material_rows([2000.0, 5000.0], [0.25, 0.2], [30.0, 50.0], [1.0, 0.7])
    alive = np.ones(m, dtype=np.uint8)
    load = np.zeros((m, 9))
    crit, energy, bend = np.zeros(m), np.zeros(m), np.zeros(m)
    ep = np.zeros(((m + BOND_LANES - 1) // BOND_LANES, 3))
    args = (np.arange(m), x, q, r, bi, bj, D, mat, rows)
    owner = np.zeros(2 * m, dtype=np.int64)
    Fp, Mp = np.zeros((2 * m, 3)), np.zeros((2 * m, 3))
    gather = np.zeros(2 * m, dtype=np.uint8)
    bond_forces(*args, alive, load, crit, energy, bend, True, True, owner, 0, ep,
                np.zeros(0, dtype=np.int64), gather, Fp, Mp)
    assert not Fp.any() and not Mp.any()
    # the one-part path adds the same loads to the particles instead (and, with
    # `fields`, writes the rows too)
    load2 = np.zeros_like(load)
    bond_forces(*args, np.ones(m, dtype=np.uint8), load2, crit.copy(), energy.copy(),
                bend.copy(), True, True, owner, 0, ep.copy(), part_bounds(m, 1), gather,
                Fp, Mp)
    assert np.array_equal(load2, load)
    assert np.array_equal(Fp[bi], load[:, :3]) and np.array_equal(Fp[bj], -load[:, :3])
    assert np.array_equal(Mp[bi], load[:, 3:6]) and np.array_equal(Mp[bj], load[:, 6:])
    in_lanes = np.zeros(m, dtype=bool)
    for k in range(m):
        Y, G, C, CT = rows[mat[k]]
        kr, ks, kb, kt, _, _, _, _, l0, lv1, lv2 = beam_constants(*D[k], r[bi[k]], r[bj[k]],
                                                                  Y, G, C, CT)
        F, M1, M2, fn, fs, mt, mb = brittle_beam_bond(
            tuple(x[bi[k]]), tuple(x[bj[k]]), tuple(q[bi[k]]), tuple(q[bj[k]]), tuple(D[k]),
            kr, ks, kb, kt, l0, lv1, lv2)
        assert np.array_equal(load[k], np.r_[F, M1, M2]), k
        assert crit[k] == criterion_and_energies(fn, fs, mt, mb, *D[k], 1 / Y, 1 / G, 1 / C,
                                                 1 / CT)[0], k
        lane = np.r_[x[bj[k]] - x[bi[k]], q[bi[k]], q[bj[k]], D[k]].reshape(-1, 1)  # staged rows
        in_lanes[k] = not _beam_lane(lane, 0, kr, ks, kb, kt, l0, lv1, lv2)[-1]
    assert ep[:, 0].sum() == pytest.approx(energy.sum(), rel=1e-12)
    assert ep[:, 2].sum() == np.sum(crit > 1.0) == np.sum(alive == BOND_FAILING) > 0
    # the small deformations away from -z in body frame 1 are all computed in the lanes,
    # the bonds at and near -z and most large deformations by the scalar function
    uz = D[:, 2] / np.linalg.norm(D, axis=1)
    assert in_lanes[:900][1 + uz[:900] > 2 * FRAME_MIN].all()
    assert not in_lanes[1 + uz < 0.5 * FRAME_MIN].any()
    assert in_lanes[:900].sum() >= 820 and in_lanes[900:].sum() < 50
