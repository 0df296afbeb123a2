"""Frictional contacts between unbonded spheres (docs/model.md §4): the Coulomb limit, static vs
dynamic friction, a brute-force O(N^2) evaluation on 1,000 spheres, tangential history
across neighbour-list rebuilds, and no contact across an intact bond."""
import math

import numpy as np
import pytest

from silcsim.engine import Material, Simulation, frictional_contact

Y, NU = 1000.0, 0.25
HUGE = 1e20   # masses that make prescribed velocities stay prescribed (F/m*dt ~ 0)


def contact_stiffness(r1, r2, Ymod=Y, nu=NU):
    L0 = r1 + r2
    kn = math.pi * Ymod * (L0 / 2) ** 2 / L0
    ks = math.pi * Ymod / (2 * (1 + nu)) * (L0 / 2) ** 2 / L0
    return kn, ks


def pair_index(C, i, j):
    hit = np.nonzero((C.i == i) & (C.j == j))[0]
    return int(hit[0]) if len(hit) else -1


def sliding_pair(mu_s=0.6, mu_d=None, spin=True):
    """Spheres 0 and 1 overlapping by delta along x; sphere 1 either spins about z (its
    contact point slides along y at constant rate, the overlap never changes) or is pushed
    sideways along y. Huge masses keep the prescribed motion."""
    r1, r2, delta = 0.5, 0.4, 2e-3
    x = [[0.0, 0, 0], [r1 + r2 - delta, 0, 0]]
    v = [[0.0, 0, 0], [0, 0, 0]]
    w = [[0.0, 0, 0], [0, 0, 0]]
    if spin:
        w[1] = [0, 0, 2.0]        # contact point of 1 slides along -y at |w| |c - x2|
    else:
        v[1] = [0, 0.5, 0]
    r = [r1, r2]
    dt = 1e-4
    sim = Simulation(np.array(x), r, masses=[HUGE] * len(r), velocities=v,
                     angular_velocities=w, materials=[Material(Y, NU, friction=mu_s,
                                                               friction_dynamic=mu_d)],
                     gravity=0.0, dt=dt, contacts=True, check_dt=False, threads=1)
    return sim, r1, r2, delta


@pytest.mark.parametrize("spin", [True, False], ids=["spinning", "pushed-sideways"])
def test_sphere_sliding_on_another_is_capped_at_mu_N(spin):
    """Tangential force = ks * accumulated tangential displacement while below mu N
    (sticking), exactly mu N while sliding; the state follows docs/model.md §4 step by step."""
    sim, r1, r2, delta = sliding_pair(spin=spin)
    kn, ks = contact_stiffness(r1, r2)
    mu = 0.6
    stick, slip = 0, 0
    T = np.zeros(3)
    for k in range(400):
        P = sim.particles
        x1, x2 = P.x[0].copy(), P.x[1].copy()
        d = np.linalg.norm(x2 - x1)
        c = x2 + (r2 / (r1 + r2)) * (x1 - x2)
        n = (x1 - x2) / d
        ds = (P.v[1] + np.cross(P.w[1], c - x2) - P.v[0] - np.cross(P.w[0], c - x1)) * sim.dt
        N = kn * (r1 + r2 - d)
        T = T + ks * (ds - ds.dot(n) * n)
        sliding = np.linalg.norm(T) > mu * N
        if sliding:
            T *= mu * N / np.linalg.norm(T)
        sim.run(1)
        C = sim.contacts
        p = pair_index(C, 0, 1)
        Te = C.T[p]
        CF, CM = sim.contact_loads
        np.testing.assert_allclose(CF[p], N * n + T, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(Te, T, rtol=1e-9, atol=1e-13)
        if sliding:
            slip += 1
            assert np.linalg.norm(Te) == pytest.approx(mu * N, rel=1e-12)
        else:
            stick += 1
        assert np.linalg.norm(Te) <= mu * N * (1 + 1e-12)
        # +T on 1 drags it along the motion of 2's contact point
        assert Te.dot(ds) > 0
        # moments of +T on 1 and -T on 2 at the contact point
        np.testing.assert_allclose(CM[p, :3], np.cross(c - x1, Te), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(CM[p, 3:], np.cross(c - x2, -Te), rtol=1e-9, atol=1e-15)
    assert stick > 20 and slip > 20
    if spin:   # overlap constant: sticking phase is linear, sliding at exactly mu N
        assert stick == math.floor(mu * kn * delta / (ks * 2.0 * (r2 / (r1 + r2))
                                                       * (r1 + r2 - delta) * sim.dt))


def test_static_threshold_and_dynamic_friction_differ():
    """mu_s = 0.6, mu_d = 0.4: T grows by ks*ds until it exceeds mu_s N, then drops to
    mu_d N and grows again (ESyS 2.3.5 binary, docs/model.md §4)."""
    sim, r1, r2, delta = sliding_pair(mu_s=0.6, mu_d=0.4)
    kn, ks = contact_stiffness(r1, r2)
    N = kn * delta
    c_off = r2 / (r1 + r2) * (r1 + r2 - delta)          # |c - x2|
    ds = 2.0 * c_off * sim.dt                           # |w x a2| dt
    T = 0.0
    drops = 0
    for k in range(600):
        sim.run(1)
        T += ks * ds
        if T > 0.6 * N:
            T = 0.4 * N
            drops += 1
        F = sim.contact_loads[0][pair_index(sim.contacts, 0, 1)]
        assert np.hypot(F[1], F[2]) == pytest.approx(T, rel=1e-6)
    assert drops >= 3


def test_frictional_contact_kernel_directly():
    """One kernel call: normal kn (L0 - d) along x1 - x2, T = ks * tangential ds."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        r1, r2 = rng.uniform(0.2, 0.7, 2)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        d = (r1 + r2) * rng.uniform(0.97, 0.999)
        x2 = rng.normal(size=3)
        x1 = x2 + d * n
        v1, v2, w1, w2 = rng.normal(size=(4, 3))
        T0 = rng.normal(size=3) * 0.01
        T0 -= T0.dot(n) * n
        dt = 1e-3
        Ymod, nu, mu = rng.uniform(500, 3000), rng.uniform(0.1, 0.4), rng.uniform(0.2, 0.9)
        F1, M1, M2, Tn, e, touching = frictional_contact(
            tuple(x1), tuple(x2), tuple(v1), tuple(v2), tuple(w1), tuple(w2), r1, r2,
            tuple(T0), Ymod, nu, mu, mu, dt)
        kn, ks = contact_stiffness(r1, r2, Ymod, nu)
        c = x2 + r2 / (r1 + r2) * (x1 - x2)
        ds = (v2 + np.cross(w2, c - x2) - v1 - np.cross(w1, c - x1)) * dt
        T = T0 + ks * (ds - ds.dot(n) * n)
        N = kn * (r1 + r2 - d)
        if np.linalg.norm(T) > mu * N:
            T *= mu * N / np.linalg.norm(T)
        assert touching
        np.testing.assert_allclose(F1, N * n + T, rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(Tn, T, rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(M1, np.cross(c - x1, T), rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(M2, np.cross(c - x2, -T), rtol=1e-10, atol=1e-14)
        assert e == pytest.approx(0.5 * N**2 / kn + 0.5 * T.dot(T) / ks, rel=1e-10)
    # apart: nothing
    out = frictional_contact((0.0, 0, 0), (1.0001, 0, 0), (0.0, 0, 0), (0.0, 0, 0), (0.0, 0, 0),
                             (0.0, 0, 0), 0.5, 0.5, (0.1, 0, 0), Y, NU, 0.6, 0.6, 1e-3)
    assert out[5] is False and out[0] == (0.0, 0.0, 0.0) and out[3] == (0.0, 0.0, 0.0)


def brute_force_contacts(x, v, w, r, dt, Ymod, nu, mu):
    """docs/model.md §4 for every pair i < j, zero history; per-particle total force and moment."""
    n_p = len(r)
    iu, ju = np.triu_indices(n_p, 1)
    dx = x[iu] - x[ju]
    d = np.linalg.norm(dx, axis=1)
    L0 = r[iu] + r[ju]
    hit = d < L0
    i, j, dx, d, L0 = iu[hit], ju[hit], dx[hit], d[hit], L0[hit]
    n = dx / d[:, None]
    kn = np.pi * Ymod * (L0 / 2) ** 2 / L0
    ks = np.pi * Ymod / (2 * (1 + nu)) * (L0 / 2) ** 2 / L0
    N = kn * (L0 - d)
    c = x[j] + (r[j] / L0)[:, None] * dx
    a1, a2 = c - x[i], c - x[j]
    ds = (v[j] + np.cross(w[j], a2) - v[i] - np.cross(w[i], a1)) * dt
    T = ks[:, None] * (ds - (ds * n).sum(axis=1)[:, None] * n)
    t = np.linalg.norm(T, axis=1)
    slip = t > mu * N
    T[slip] *= (mu * N[slip] / t[slip])[:, None]
    F1 = N[:, None] * n + T
    F = np.zeros((n_p, 3))
    M = np.zeros((n_p, 3))
    np.add.at(F, i, F1)
    np.add.at(F, j, -F1)
    np.add.at(M, i, np.cross(a1, T))
    np.add.at(M, j, np.cross(a2, -T))
    return F, M, set(zip(i.tolist(), j.tolist())), slip.mean()


@pytest.mark.parametrize("packing", ["jittered-lattice", "polydisperse"])
def test_contacts_match_brute_force_on_1000_random_spheres(packing):
    rng = np.random.default_rng(2024)
    if packing == "jittered-lattice":
        g = np.arange(10, dtype=float)
        x = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
        x += rng.uniform(-0.03, 0.03, x.shape)
        x = x[rng.permutation(len(x))]               # index order != space order
        r = rng.uniform(0.47, 0.53, len(x))
    else:  # Rmin/Rmax = 1/4 as the specimens, random positions
        r = rng.uniform(0.16, 0.64, 1000)
        x = rng.uniform(0, 8.0, (1000, 3))
    v = rng.normal(size=x.shape) * 30.0
    w = rng.normal(size=x.shape) * 30.0
    dt = 1e-3
    mu = 0.6
    F_bf, M_bf, pairs_bf, slip_frac = brute_force_contacts(x, v, w, r, dt, Y, NU, mu)
    assert len(pairs_bf) > 1000 and 0.1 < slip_frac < 0.9   # sticking and sliding both
    # masses = dt: the velocity change of one step is the applied force itself
    sim = Simulation(x, r, masses=np.full(len(r), dt), velocities=v, angular_velocities=w,
                     materials=[Material(Y, NU, friction=mu)], gravity=0.0, dt=dt,
                     contacts=True, check_dt=False, threads=1)
    sim.run(1)
    C = sim.contacts
    touching = C.energy > 0
    assert set(zip(C.i[touching].tolist(), C.j[touching].tolist())) == pairs_bf
    F = np.zeros_like(F_bf)
    M = np.zeros_like(M_bf)
    CF, CM = sim.contact_loads
    np.add.at(F, C.i, CF)
    np.add.at(F, C.j, -CF)
    np.add.at(M, C.i, CM[:, :3])
    np.add.at(M, C.j, CM[:, 3:])
    fs, ms = np.abs(F_bf).max(), np.abs(M_bf).max()
    np.testing.assert_allclose(F, F_bf, rtol=0, atol=1e-12 * fs)
    np.testing.assert_allclose(M, M_bf, rtol=0, atol=1e-12 * ms)
    # and what the integrator applied
    P = sim.particles
    np.testing.assert_allclose((P.v - v) * P.m[:, None] / dt, F_bf, rtol=0, atol=1e-11 * fs)
    np.testing.assert_allclose((P.w - w) * P.inertia[:, None] / dt, M_bf, rtol=0,
                               atol=1e-11 * ms)


def test_tangential_history_survives_neighbour_list_rebuilds():
    """A sticking contact (1, 2) keeps growing T = k ks ds while the list is rebuilt: a
    fast third sphere 0 flies past sphere 1 (inside the Verlet skin, never touching), which
    forces rebuilds and shifts the pair's index; then rebuilds are forced every step."""
    r1, r2, delta = 0.5, 0.4, 2e-3
    skin = 0.05
    # sphere 0 passes sphere 1 at a centre distance r0 + r1 + skin/2
    r0 = 0.3
    y_pass = -(r0 + r1 + skin / 2)
    x = np.array([[-3.0, y_pass, 0.0], [0, 0, 0], [r1 + r2 - delta, 0, 0]])
    sim = Simulation(x, [r0, r1, r2], masses=[HUGE] * 3,
                     velocities=[[60.0, 0, 0], [0, 0, 0], [0, 0, 0]],
                     angular_velocities=[[0, 0, 0], [0, 0, 0], [0, 0, 0.05]],
                     materials=[Material(Y, NU)], gravity=0.0, dt=1e-4, skin=skin,
                     contacts=True, check_dt=False, threads=1)
    from silcsim.engine.stepper import IS_NREBUILD, IS_REBUILD
    kn, ks = contact_stiffness(r1, r2)
    c_off = r2 / (r1 + r2) * (r1 + r2 - delta)
    ds = 0.05 * c_off * sim.dt
    N = kn * delta
    indices = set()
    seen_01 = False
    for k in range(1500):
        if k >= 1000:
            sim.istate[IS_REBUILD] = 1      # forced rebuild before every step
        sim.run(1)
        C = sim.contacts
        p = pair_index(C, 1, 2)
        indices.add(p)
        seen_01 |= pair_index(C, 0, 1) >= 0
        CF = sim.contact_loads[0]
        T = np.hypot(CF[p, 1], CF[p, 2])
        assert np.linalg.norm(C.T[p]) == pytest.approx(T, rel=1e-12)
        assert T == pytest.approx((k + 1) * ks * ds, rel=1e-6), f"step {k}"
        assert T < 0.6 * N                   # still sticking
        # sphere 0 never touches
        assert pair_index(C, 0, 1) < 0 or C.energy[pair_index(C, 0, 1)] == 0.0
    assert seen_01, "sphere 0 should enter sphere 1's candidate list"
    assert len(indices) >= 2, "the pair's index should move when (0, 1) enters the list"
    assert sim.istate[IS_NREBUILD] >= 500 + 5


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_no_contact_across_an_intact_bond(order):
    """An overlapping bonded pair feels the bond only (no kn (L0 - d) on top)."""
    r1, r2 = 0.5, 0.5
    x = np.array([[0.0, 0, 0], [0.99, 0, 0]])           # bond made 1 % overlapped
    sim = Simulation(x, [r1, r2], masses=[1.0, 1.0], bonds=[list(order)],
                     materials=[Material(Y, NU)], gravity=0.0, dt=1e-6, contacts=True,
                     check_dt=False, threads=1)
    sim.run(1)
    c = sim.bond_constants[0]
    kr = c[0]
    F0 = sim.particles.m[0] * sim.particles.v[0] / sim.dt
    # bond: kr (rho - L0) along the bond, compression pushes 0 towards -x
    np.testing.assert_allclose(F0, [kr * (0.99 - 1.0), 0, 0], rtol=1e-9, atol=1e-12)
    assert sim.series()["contact_energy_mJ"].iloc[-1] == 0.0


@pytest.mark.parametrize("speeds", [(0.0, -3.0), (2.0, -2.0), (1.0, -0.1)])
def test_no_contact_is_missed_by_the_verlet_list(speeds):
    """Two spheres approach from outside the candidate distance (both may move); the contact
    appears at the first step whose positions overlap."""
    r1, r2, skin = 0.5, 0.3, 0.02
    gap = 5 * skin
    x = np.array([[0.0, 0, 0], [r1 + r2 + gap, 0.01, 0]])
    v = np.array([[speeds[0], 0, 0], [speeds[1], 0, 0]])
    dt = 1e-4
    sim = Simulation(x, [r1, r2], masses=[HUGE, HUGE], velocities=v,
                     materials=[Material(Y, NU)], gravity=0.0, dt=dt, skin=skin,
                     contacts=True, check_dt=False, threads=1)
    nsteps = int(1.5 * gap / (abs(speeds[0] - speeds[1]) * dt))
    sim.run(nsteps)
    s = sim.series()
    # positions at the start of step k: x0 + k v dt (velocities never change)
    k = np.arange(nsteps)
    d = np.hypot((x[1, 0] - x[0, 0]) + k * (speeds[1] - speeds[0]) * dt, 0.01)
    touching = d < r1 + r2
    assert touching.any() and not touching[0]
    np.testing.assert_array_equal(s["touching_contacts"].to_numpy() > 0, touching)
