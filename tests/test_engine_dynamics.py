"""Dynamics of bonded systems (docs/model.md §2, 3.2): energy and momentum conservation, bond
failure in tension and shear and the frictional contact that follows, thread-count
independence, checkpoint continuation and the time-step rule."""
import math
from pathlib import Path

import numba
import numpy as np
import pytest
from helpers import bond_kernel as kernel
from helpers import fcc_cluster, perp_unit, qaxis, random_unit

from silcsim.engine import (
    Ball,
    Material,
    Rod,
    Simulation,
    bond_constants,
    bond_strain_energy,
    time_step,
)
from silcsim.engine.state import CHANNELS
from silcsim.errors import SimulationError

ROOT = Path(__file__).resolve().parents[1]

KR, KS, KB, KT, FN_MAX, FS_MAX, MB_MAX, MT_MAX, L0, LEVER1, LEVER2 = range(11)


def momenta(sim):
    P = sim.particles
    p = (P.m[:, None] * P.v).sum(axis=0)
    L = (np.cross(P.x, P.m[:, None] * P.v) + P.inertia[:, None] * P.w).sum(axis=0)
    p_scale = (P.m * np.linalg.norm(P.v, axis=1)).sum()
    L_scale = (np.linalg.norm(P.x, axis=1) * P.m * np.linalg.norm(P.v, axis=1)
               + P.inertia * np.linalg.norm(P.w, axis=1)).sum()
    return p, L, p_scale, L_scale


# --- energy and momentum -----------------------------------------------------------------
def two_particle(r1, r2, seed, axial_only=False):
    rng = np.random.default_rng(seed)
    u = random_unit(rng)
    x = np.array([[0.0, 0, 0], (r1 + r2) * u]) + rng.normal(size=3)
    v = rng.normal(size=(2, 3)) * 1e-3
    w = rng.normal(size=(2, 3)) * 1e-3 / min(r1, r2)
    if axial_only:  # stretch and twist only
        v = np.outer(v @ u, u)
        w = np.outer(w @ u, u)
    v -= (v * np.array([[r1**3], [r2**3]])).sum(axis=0) / (r1**3 + r2**3)  # no drift
    return dict(positions=x, radii=[r1, r2], bonds=[[0, 1]], velocities=v,
                angular_velocities=w)


def lattice(seed):
    rng = np.random.default_rng(seed)
    x, r, bonds = fcc_cluster(3)
    v = rng.normal(size=x.shape) * 1e-3
    v -= v.mean(axis=0)
    w = rng.normal(size=x.shape) * 2e-3
    return dict(positions=x, radii=r, bonds=bonds, velocities=v, angular_velocities=w)


NOT_CONSERVATIVE = pytest.mark.xfail(strict=True, reason=(
    "ESyS's brittle beam is not conservative for unequal radii: the shear moments use lever "
    "arms d*r_i/L0 (golden vectors: M2/M1 = r2/r1), so a closed shear+bend cycle returns "
    "~6 % less work than it took. silcsim keeps ESyS's model (docs/model.md §3); the energy then "
    "stays bounded (3.5-5 % over 100k steps) but is not conserved."))

SYSTEMS = {
    "pair-equal-1": lambda: two_particle(0.5, 0.5, 1),
    "pair-equal-2": lambda: two_particle(0.5, 0.5, 2),
    "pair-unequal-1": lambda: two_particle(0.5, 0.35, 1),
    "pair-unequal-2": lambda: two_particle(0.5, 0.35, 2),
    "pair-axial-only": lambda: two_particle(0.5, 0.35, 3, axial_only=True),
    "fcc-108": lambda: lattice(4),
}
_RUNS = {}


def conservation_run(name, steps=10_000, chunk=1000):
    """10,000 undamped steps, no gravity/rod/ball. dt_factor 0.1: at ESyS's 0.2 the
    semi-implicit Euler energy error of the 12-coordinated lattice's rotational modes is
    itself ~2 % (measured with a work-consistent bond energy; it scales as dt^2)."""
    if name not in _RUNS:
        sim = Simulation(**SYSTEMS[name](), density=1e-3, materials=[Material(1000.0, 0.25)],
                         gravity=0.0, contacts=True, dt_factor=0.1, threads=1)
        p0, L0_, ps, Ls = momenta(sim)
        dp, dL = 0.0, 0.0
        for _ in range(steps // chunk):
            sim.run(chunk)
            p, L, *_ = momenta(sim)
            dp = max(dp, np.max(np.abs(p - p0)))
            dL = max(dL, np.max(np.abs(L - L0_)))
        E = sim.total_energy()
        s = sim.series()
        assert len(E) == steps and sim.n_broken == 0
        # energy is exchanged between kinetic and elastic forms
        assert s["bond_energy_mJ"].max() > 0.2 * E[0]
        _RUNS[name] = (E, dp / ps, dL / Ls)
    return _RUNS[name]


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_undamped_bonded_system_conserves_momentum(name):
    """sum m v and sum (x cross m v + I w) to round-off. (The shear force direction comes
    from r (r.D) - D rho^2 for nearly parallel r, D: its relative round-off is eps/gamma,
    hence 1e-9 rather than 1e-14 for the angular momentum over 10,000 steps.)"""
    E, dp, dL = conservation_run(name)
    assert dp < 1e-12, dp
    assert dL < 1e-9, dL


@pytest.mark.parametrize("name", [pytest.param(n, marks=NOT_CONSERVATIVE) if "unequal" in n
                                  else n for n in SYSTEMS])
def test_undamped_bonded_system_conserves_total_energy(name):
    E, dp, dL = conservation_run(name)
    dev = np.max(np.abs(E - E[0])) / E[0]
    assert dev < 0.01, f"total energy varies by {100 * dev:.2f} % over 10,000 steps"


# --- the bond's stored energy against the work done on it --------------------------------
def quasi_static_work(mode, r1, r2, amp=1e-3, n=400):
    """Deform one bond quasi-statically (particle 2 moved or rotated, particle 1 fixed) and
    return (work done on it, stored energy at the end)."""
    rng = np.random.default_rng(21)
    u = random_unit(rng)
    e = perp_unit(u, rng)
    L = r1 + r2
    c = bond_constants(L * u, r1, r2, 1000.0, 0.25, 1e30, 1.0)[0]
    x1 = np.zeros(3)
    one = np.array([1.0, 0, 0, 0])

    def state(t):
        if mode == "stretch":
            return x1 + (L + t) * u, one
        if mode == "shear":
            return x1 + L * u + t * e, one
        if mode == "twist":
            return x1 + L * u, qaxis(u, t)
        return x1 + L * u, qaxis(e, t)   # bend

    def loads(t):
        x2, q2 = state(t)
        F, M1, M2, fn, fs, mt, mb = kernel(x1, x2, one, q2, L * u, c)
        # work-consistent energy: ESyS's stored energy counts bending as mb^2/2kb, but the
        # bending moment kb*theta/2 does kb*theta^2/4 = mb^2/kb of work
        return -F, M2, (bond_strain_energy(fn, fs, mt, mb, c[KR], c[KS], c[KB], c[KT])
                        + 0.5 * mb * mb / c[KB])

    ts = np.linspace(0, amp * (L if mode in ("stretch", "shear") else 1.0), n + 1)
    W = 0.0
    for a, b in zip(ts[:-1], ts[1:]):
        F2, M2, _ = loads(0.5 * (a + b))
        xa, xb = state(a)[0], state(b)[0]
        dphi = (b - a) * (u if mode == "twist" else e)
        W -= F2 @ (xb - xa) + (M2 @ dphi if mode in ("twist", "bend") else 0.0)
    return W, loads(ts[-1])[2]


@pytest.mark.parametrize("mode", ["stretch", "shear", "twist", "bend"])
def test_stored_bond_energy_equals_work_done_on_the_bond(mode):
    """The bond's elastic energy (bond_elastic_energy_mJ: docs/model.md §3's stored energy with the
    bending term doubled) must be the work the loads did (else no energy balance)."""
    W, E = quasi_static_work(mode, 0.5, 0.5)
    assert W > 0
    assert E == pytest.approx(W, rel=2e-3), f"{mode}: stored {E:.6g}, work done {W:.6g}"


@pytest.mark.parametrize("radii", [(0.5, 0.5), pytest.param((0.5, 0.3), marks=NOT_CONSERVATIVE)],
                         ids=["equal", "unequal"])
def test_bond_does_no_net_work_around_a_closed_deformation_cycle(radii):
    """A conservative bond returns the work put in around a closed path: move particle 2
    sideways by s, rotate it by theta (bend), move it back, rotate it back."""
    r1, r2 = radii
    L = r1 + r2
    u = np.array([0.0, 0, 1])
    e = np.array([0.0, 1, 0])
    a = np.cross(u, e) * -1.0   # rotation axis perpendicular to u and e
    c = bond_constants(L * u, r1, r2, 1000.0, 0.25, 1e30, 1.0)[0]
    s_amp, th_amp = 1e-3 * L, 1e-3
    corners = [(0, 0), (s_amp, 0), (s_amp, th_amp), (0, th_amp), (0, 0)]
    one = np.array([1.0, 0, 0, 0])
    W = 0.0
    scale = 0.0
    n = 200
    for (sa, ta), (sb, tb) in zip(corners[:-1], corners[1:]):
        for k in range(n):
            f0, f1 = k / n, (k + 1) / n
            sm = sa + (sb - sa) * (f0 + f1) / 2
            tm = ta + (tb - ta) * (f0 + f1) / 2
            F, M1, M2, *_ = kernel(np.zeros(3), L * u + sm * e, one, qaxis(a, tm) if tm else one,
                                   L * u, c)
            dW = -(-F) @ ((sb - sa) / n * e) - M2 @ ((tb - ta) / n * a)
            W += dW
            scale += abs(dW)
    assert abs(W) < 1e-3 * scale, f"net work around the cycle {W:.3g} (|work| {scale:.3g})"


# --- bond failure ------------------------------------------------------------------------
Y, NU, COH, TAN = 1000.0, 0.25, 2.0, 0.6
R = 0.5


def _pair(u):
    x1 = np.array([0.3, -0.2, 0.1])
    sim = Simulation(np.array([x1, x1 + 2 * R * u]), [R, R], masses=[1.0, 1.0], bonds=[[0, 1]],
                     materials=[Material(Y, NU, cohesion=COH, tan_angle=TAN)], gravity=0.0,
                     dt=1e-4, contacts=True, check_dt=False, threads=1)
    return sim, x1


def _step_at(sim, x1, x2, v2=(0, 0, 0)):
    """One step with prescribed positions (particle 1 at x1, 2 at x2, no rotation, at rest
    except v2); returns the force and moments applied to particles 1 and 2."""
    P = sim.particles
    P.x[0], P.x[1] = x1, x2
    P.q[:] = [1.0, 0, 0, 0]
    P.v[:] = 0.0
    P.v[1] = v2
    P.w[:] = 0.0
    v_before = P.v.copy()
    sim.run(1)
    F = P.m[:, None] * (P.v - v_before) / sim.dt
    M = P.inertia[:, None] * P.w / sim.dt
    return F, M


def _drive_to_failure(sim, x1, path, kmax):
    """Step along path(k) until the bond is gone; returns the step that removed it."""
    B = sim.bonds
    for k in range(kmax):
        F, _ = _step_at(sim, x1, path(k))
        if not B.alive[0]:
            return k
    raise AssertionError("bond did not break")


def _expected_after_failure(sim, x1, u, e):
    """After failure: separated -> no force (no tension); pushed together -> repulsive
    kn (L0 - d); sliding -> tangential spring ks ds (friction)."""
    L = 2 * R
    kn = math.pi * Y * (L / 2) ** 2 / L
    ks = math.pi * Y / (2 * (1 + NU)) * (L / 2) ** 2 / L
    F, M = _step_at(sim, x1, x1 + (L + 1e-3) * u)
    assert np.max(np.abs(F)) == 0.0 and np.max(np.abs(M)) == 0.0
    dc = 2e-3
    F, M = _step_at(sim, x1, x1 + (L - dc) * u)
    np.testing.assert_allclose(F[0], -kn * dc * u, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(F[1], kn * dc * u, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(M)) < 1e-12
    vt = 0.5
    F, M = _step_at(sim, x1, x1 + (L - dc) * u, v2=vt * e)  # sticking (|T| << mu N)
    T = ks * vt * sim.dt
    assert T < 0.6 * kn * dc
    np.testing.assert_allclose(F[0], -kn * dc * u + T * e, rtol=1e-9, atol=1e-12)
    F, M = _step_at(sim, x1, x1 + (L + 1e-3) * u)   # pulled apart again: nothing
    assert np.max(np.abs(F)) == 0.0


def test_bond_breaks_in_pure_tension_at_the_tension_cutoff_then_only_contact():
    rng = np.random.default_rng(8)
    u = random_unit(rng)
    e = perp_unit(u, rng)
    sim, x1 = _pair(u)
    c = sim.bond_constants[0]
    A = math.pi * R**2
    fn_max = A * COH / TAN
    assert c[FN_MAX] == pytest.approx(fn_max)
    kr = c[KR]
    step = fn_max / kr / 300            # 300 steps to failure
    L = 2 * R

    def path(k):
        return x1 + (L + k * step) * u

    kb = _drive_to_failure(sim, x1, path, 1000)
    # the criterion was first exceeded at step kb - 1 (that step still carried the bond)
    fn = [kr * (np.linalg.norm(path(k) - x1) - L) for k in range(kb)]
    first = next(k for k, f in enumerate(fn) if f > fn_max)
    assert sim.bonds.break_step[0] == kb == first + 1
    assert fn_max < fn[first] <= fn_max + kr * step * (1 + 1e-9)
    assert sim.series()["intact_bonds"].iloc[first] == 1
    assert sim.series()["intact_bonds"].iloc[kb] == 0
    _expected_after_failure(sim, x1, u, e)


def test_bond_breaks_in_pure_shear_at_A_times_cohesion_then_only_contact():
    rng = np.random.default_rng(9)
    u = random_unit(rng)
    e = perp_unit(u, rng)
    sim, x1 = _pair(u)
    c = sim.bond_constants[0]
    A = math.pi * R**2
    fs_max = A * COH
    assert c[FS_MAX] == pytest.approx(fs_max)
    L = 2 * R
    ks = c[KS]
    # particle 2 moved around particle 1 at |d| = L0; the strength is reached mid-step
    # (at exactly step 300 the outcome would be a coin flip of round-off)
    dphi = fs_max / (ks * L) / 300.5

    def path(k):
        return x1 + L * (math.cos(k * dphi) * u + math.sin(k * dphi) * e)

    kb = _drive_to_failure(sim, x1, path, 1000)
    fs = [ks * L * k * dphi for k in range(kb)]        # ks L0 gamma
    first = next(k for k, f in enumerate(fs) if f > fs_max)
    assert sim.bonds.break_step[0] == kb == first + 1
    assert fs_max < fs[first] <= fs_max + ks * L * dphi * (1 + 1e-9)
    _expected_after_failure(sim, x1, u, e)


def test_compression_raises_the_shear_capacity():
    """Shear a pre-compressed bond: it fails later than an unloaded one, at
    fs/Fs_max = 1 + |fn|/Fn_max."""
    rng = np.random.default_rng(10)
    u = random_unit(rng)
    e = perp_unit(u, rng)
    sim, x1 = _pair(u)
    c = sim.bond_constants[0]
    L = 2 * R
    comp = 0.3 * c[FN_MAX] / c[KR]        # compressed to fn = -0.3 Fn_max
    dphi = c[FS_MAX] / (c[KS] * L) / 300

    def path(k):
        return x1 + (L - comp) * (math.cos(k * dphi) * u + math.sin(k * dphi) * e)

    kb = _drive_to_failure(sim, x1, path, 2000)
    fs_at_break = c[KS] * L * (kb - 1) * dphi
    assert fs_at_break / c[FS_MAX] == pytest.approx(1.3, abs=2 / 300)


# --- determinism, checkpoints, time step -------------------------------------------------
def impact_system(threads=1):
    x, r, bonds = fcc_cluster(4)
    x[:, 1] += r[0] + 1e-3 - x[:, 1].min()
    y_top = (x[:, 1] + r).max()
    Ymod = 1000.0
    return Simulation(
        x, r, density=1e-3, bonds=bonds,
        materials=[Material(Ymod, 0.25, cohesion=3.0, tan_angle=1.0, friction=0.6)],
        rod=Rod(stiffness=0.1 * Ymod, bond_distance=2.5 * 0.5),
        ball=Ball(radius=5.0, centre=(x[:, 0].mean(), y_top + 5.0 + 0.01, x[:, 2].mean()),
                  stiffness=4 * Ymod, mode="kinematic", speed=2.0, ramp_steps=50),
        gravity=9.81e-3, threads=threads)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_one_and_two_threads_give_bit_identical_series():
    out = []
    for threads in (1, 2):
        sim = impact_system(threads)
        sim.run(600)
        out.append((sim.series().to_numpy(), sim.particles.x.copy(), sim.particles.q.copy(),
                    sim.bonds.alive.copy(), sim.contacts.T.copy()))
    s1, s2 = out
    ch = list(CHANNELS)
    bonds, touching, ball = (ch.index(c) for c in ("intact_bonds", "touching_contacts",
                                                   "ball_force_N"))
    assert s1[0][-1, bonds] < s1[0][0, bonds], "the test should break some bonds"
    assert s1[0][:, touching].max() > 0, "the test should have frictional contacts"
    assert s1[0][:, ball].max() > 0, "the ball should press on the specimen"
    for a, b in zip(s1, s2):
        assert np.array_equal(a, b)


def test_bond_loads_added_directly_or_through_rows_give_the_same_bits():
    """The bond kernel runs its bonds in parts (one per thread), each adding its loads
    straight to the particles but for those with bonds in several parts, which add up
    the rows in the particle stage: any number of parts, the all-rows path, and any
    choice of which particles gather (one part: no race) give the same forces and the
    same step, bit for bit, also after bonds have broken (the rows of broken bonds are
    skipped)."""
    from silcsim.engine.bonds import (
        BOND_LANES,
        bond_forces,
        part_bounds,
        part_cuts,
        shared_particles,
    )
    from silcsim.engine.state import PARTICLE_CHUNK
    from silcsim.engine.stepper import intact_bonds, integrate_particles

    sim = impact_system()
    sim.run(600)
    P, B, C, W = sim.particles, sim.bonds, sim.contacts, sim.walls
    ids = intact_bonds(B, sim._all_bonds)
    assert (B.alive == 0).any() and len(ids) > 3 * BOND_LANES
    n = len(P.r)
    nch = (n + PARTICLE_CHUNK - 1) // PARTICLE_CHUNK
    state0 = [a.copy() for a in (P.x, P.v, P.q, P.w)]
    rng = np.random.default_rng(5)
    cases = [(part_bounds(len(ids), k), None) for k in (0, 1, 2, 3, 7)]   # 0: all rows
    cases += [(part_bounds(len(ids), 1), rng.integers(0, 2, n).astype(np.uint8))]
    out = []
    shared = []
    for bounds, gather in cases:
        if gather is None:
            gather = np.zeros(n, dtype=np.uint8)
            if len(bounds):
                shared_particles(part_cuts(ids, bounds), B.ptr, B.idx, gather)
                shared.append(int(gather.sum()))
        for a, a0 in zip((P.x, P.v, P.q, P.w), state0):
            a[:] = a0
        P.F[:] = 0.0
        P.M[:] = 0.0
        B.load[:] = np.nan       # rows the particle stage must not read
        ep = np.zeros(((len(ids) + BOND_LANES - 1) // BOND_LANES, 3))
        bond_forces(ids, P.x, P.q, P.r, B.i, B.j, B.D, B.mat, B.mat_prm, B.alive.copy(),
                    B.load, B.crit, B.energy, B.bend, True, False, sim._owner, 0, ep,
                    bounds, gather, P.F, P.M)
        integrate_particles(sim._part_ids, P, B, C, W, sim.ball_state.copy(), sim.prm,
                            sim.iprm, np.zeros((nch, 4)), np.zeros(nch, dtype=np.int64),
                            np.zeros((n + 2, sim._red.shape[2])), len(bounds) > 0, gather)
        out.append([a.copy() for a in (P.F, P.M, P.x, P.v, P.q, P.w)] + [ep.sum(0)])
    assert shared[0] == 0 and 0 < shared[1] < shared[3] < n, shared
    assert np.isfinite(out[0][0]).all() and np.abs(out[0][0]).max() > 0
    for other in out[1:]:
        for a, b in zip(out[0], other):
            assert np.array_equal(a, b)


def test_shared_particles_are_those_whose_bonds_span_a_cut():
    """shared_particles flags every particle whose bonds fall in more than one part of
    the bond list (the ones two threads would both add to), and only those whose bonds
    (broken ones included) span a cut between parts; the flags stay valid as the list of
    intact bonds shrinks, as long as the cuts stay."""
    from silcsim.engine.bonds import part_bounds, part_cuts, shared_particles
    from silcsim.engine.neighbours import adjacency

    rng = np.random.default_rng(11)
    n, m = 300, 2000
    bi = rng.integers(0, n - 1, m)
    bj = bi + rng.integers(1, 30, m).clip(max=n - 1 - bi)
    o = np.lexsort((bj, bi))          # near neighbours, in order: a packed specimen's list
    bi, bj = bi[o], bj[o]
    ptr, idx, _ = adjacency(n, bi, bj)
    ids = np.sort(rng.choice(m, 1500, replace=False))             # a compacted list
    for k in (1, 2, 3, 5):
        bounds = part_bounds(len(ids), k)
        assert bounds[0] == 0 and bounds[-1] == len(ids) and (np.diff(bounds) >= 0).all()
        cuts = part_cuts(ids, bounds)
        gather = np.full(n, 7, dtype=np.uint8)
        shared_particles(cuts, ptr, idx, gather)
        parts = [set() for _ in range(n)]
        for t in range(k):
            for b in ids[bounds[t]:bounds[t + 1]]:
                parts[bi[b]].add(t)
                parts[bj[b]].add(t)
        in_two = np.array([len(p) > 1 for p in parts])
        assert not (in_two & (gather == 0)).any(), k               # no race
        spans = np.zeros(n, dtype=bool)
        for p in range(n):
            mine = np.flatnonzero((bi == p) | (bj == p))
            spans[p] = len(mine) > 0 and any(mine.min() < c <= mine.max() for c in cuts)
        assert np.array_equal(gather.astype(bool), spans), k
        assert (k == 1) == (gather.sum() == 0) and gather.sum() < n // 2, k


def test_leaving_broken_bonds_out_of_the_kernels_changes_no_trajectory(monkeypatch):
    """Steps compute only the intact bonds (broken ones keep zero rows); computing every
    bond each step, broken ones through the scalar path, gives the same bits."""
    import silcsim.engine.simulation as simulation

    a = impact_system()
    a.run(600)
    monkeypatch.setattr(simulation, "intact_bonds", lambda B, ids: ids.copy())
    b = impact_system()
    b.run(600)
    assert (~a.bonds.alive.astype(bool)).sum() > 0, "the test should break some bonds"
    broken = a.bonds.alive == 0
    assert not a.bonds.load[broken].any() and not a.bonds.energy[broken].any()
    for f in ("x", "v", "q", "w"):
        assert np.array_equal(getattr(a.particles, f), getattr(b.particles, f)), f
    assert np.array_equal(a.bonds.break_step, b.bonds.break_step)
    forces = [c for c in CHANNELS if not c.endswith("_mJ")]
    assert np.array_equal(a.series()[forces].to_numpy(), b.series()[forces].to_numpy())
    assert np.allclose(a.series().to_numpy(), b.series().to_numpy(), rtol=1e-12, atol=1e-15)


def test_skipping_the_removal_pass_after_steps_without_failures_changes_nothing():
    """A step removes failed bonds only when the step before marked some, and only in the
    blocks it marked them in (step_forces counts them per block); a run of single steps,
    each of which scans every bond because its run starts not knowing, removes the same
    bonds at the same steps: the same bits."""
    a = impact_system()
    a.run(600)
    b = impact_system()
    for _ in range(600):
        b.run(1)
    assert a.n_broken > 0, "the test should break some bonds"
    assert len(np.unique(a.bonds.break_step[a.bonds.alive == 0])) > 5
    assert np.array_equal(a.bonds.break_step, b.bonds.break_step)
    assert np.array_equal(a.bonds.alive, b.bonds.alive)
    for f in ("x", "v", "q", "w"):
        assert np.array_equal(getattr(a.particles, f), getattr(b.particles, f)), f
    assert np.array_equal(a.series().to_numpy(), b.series().to_numpy())


def test_removal_in_the_marked_blocks_equals_the_pass_over_every_bond():
    """remove_failed_in_blocks, given the per-block counts of failing bonds, removes what
    remove_failed_bonds' scan of every bond removes, and reports from where the intact
    list can have changed; blocks it is told hold none are not touched."""
    from silcsim.engine.bonds import BOND_LANES
    from silcsim.engine.state import BOND_FAILING, BOND_INTACT
    from silcsim.engine.stepper import remove_failed_bonds, remove_failed_in_blocks

    sim = impact_system()
    B0 = sim.bonds
    nb = len(B0.i)
    assert nb > 3 * BOND_LANES
    rng = np.random.default_rng(5)
    ids = np.sort(rng.choice(nb, nb - 7, replace=False)).astype(np.int64)
    alive = np.full(nb, BOND_INTACT, dtype=np.uint8)
    marked = rng.choice(ids[BOND_LANES:], 25, replace=False)     # none in block 0
    alive[marked] = BOND_FAILING
    fails = np.zeros(len(ids) // BOND_LANES + 1, dtype=np.int64)
    for b in marked:
        fails[np.searchsorted(ids, b) // BOND_LANES] += 1
    owner = (np.arange(len(sim.particles.r)) % 2).astype(np.int64)

    def fresh():
        return B0._replace(alive=alive.copy(), break_step=np.full(nb, -1, dtype=np.int64),
                           load=np.ones_like(B0.load), crit=np.ones(nb), energy=np.ones(nb),
                           bend=np.ones(nb))
    a, b = fresh(), fresh()
    m_a, t_a = remove_failed_bonds(7, a, ids, owner, 1)
    m_b, t_b, first = remove_failed_in_blocks(7, b, ids, fails, owner, 1)
    assert (m_a, t_a) == (m_b, t_b) and t_b == 25 and 0 < m_b < 25
    assert first == (np.searchsorted(ids, marked.min()) // BOND_LANES) * BOND_LANES > 0
    for f in ("alive", "break_step", "load", "crit", "energy", "bend"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert (b.break_step[marked] == 7).all() and not b.load[marked].any()
    # a block said to hold none is not scanned (its failing bond stays marked)
    c = fresh()
    blk = np.searchsorted(ids, marked[0]) // BOND_LANES
    told = fails.copy()
    told[blk] = 0
    remove_failed_in_blocks(7, c, ids, told, owner, 1)
    assert c.alive[marked[0]] == BOND_FAILING


@pytest.mark.parametrize("after_break", ["immediate", "rebuild"])
def test_refreshing_the_moved_particles_pairs_gives_the_bits_of_full_searches(after_break):
    """Between list updates only the particles that moved get their pairs searched again
    (stepper.refresh_contacts); a run that searches every pair at every update
    (I_FULL_SEARCH) has the same rebuilds, the same positions and the same force
    channels, bit for bit, and every touching pair is in the list at every check."""
    from silcsim.config import load_config
    from silcsim.engine.neighbours import build_pairs
    from silcsim.engine.state import I_FULL_SEARCH, IS_NREBUILD, IS_NREFRESH, IS_REFRESH
    from silcsim.experiments.silc import build_silc

    geo = ROOT / "tests" / "data" / "esys" / "silc_r064.geo"     # 5,126 spheres
    cfg = load_config(ROOT / "configs" / "esys-reference.yaml",
                      [f"specimen.from_geo={geo}", "specimen.r_min=0.16", "specimen.r_max=0.64",
                       "ball.mode=dynamic", "ball.speed=30", "run.threads=1",
                       f"run.contact_after_break={after_break}"])
    a, _, _ = build_silc(cfg)
    b, _, _ = build_silc(cfg)
    b.iprm[I_FULL_SEARCH] = 1
    differed = False
    for _ in range(30):
        a.istate[IS_REFRESH] = 1        # a refresh without a rebuild, as acceleration makes
        a.run(100)
        b.run(100)
        P = a.particles
        ti, tj = build_pairs(P.x, P.r, 0.0, float(P.r.max()))
        touch = np.linalg.norm(P.x[ti] - P.x[tj], axis=1) < P.r[ti] + P.r[tj]
        listed = set(zip(a.contacts.i.tolist(), a.contacts.j.tolist()))
        assert set(zip(ti[touch].tolist(), tj[touch].tolist())) <= listed, a.step
        differed |= not np.array_equal(a.contacts.i, b.contacts.i)
    assert a.n_broken > 3000, "the test should fragment the specimen"
    assert a.istate[IS_NREFRESH] >= 20 and b.istate[IS_NREFRESH] == 0
    assert differed, "the refreshed and the fully searched lists should differ"
    assert a.istate[IS_NREBUILD] == b.istate[IS_NREBUILD]
    for f in ("x", "v", "q", "w"):
        assert np.array_equal(getattr(a.particles, f), getattr(b.particles, f)), f
    assert np.array_equal(a.bonds.break_step, b.bonds.break_step)
    assert np.array_equal(a.contacts.x_ref, b.contacts.x_ref)
    forces = [c for c in CHANNELS if not c.endswith("_mJ")]
    assert np.array_equal(a.series()[forces].to_numpy(), b.series()[forces].to_numpy())
    assert np.allclose(a.series().to_numpy(), b.series().to_numpy(), rtol=1e-12, atol=1e-15)


def test_checkpoint_continuation_is_bit_identical(tmp_path):
    a = impact_system()
    a.run(350)
    a.save_checkpoint(tmp_path / "ck.npz")
    a.run(250)
    b = impact_system()
    b.load_checkpoint(tmp_path / "ck.npz")
    assert b.step == 350
    b.run(250)
    sa, sb = a.series(), b.series()
    assert len(sa) == len(sb) == 600
    assert sa.iloc[-1]["intact_bonds"] < sa.iloc[0]["intact_bonds"]
    assert np.array_equal(sa.to_numpy(), sb.to_numpy())
    for name in ("x", "v", "q", "w"):
        assert np.array_equal(getattr(a.particles, name), getattr(b.particles, name)), name
    assert np.array_equal(a.bonds.alive, b.bonds.alive)
    assert np.array_equal(a.contacts.T, b.contacts.T)
    assert np.array_equal(a.ball_position, b.ball_position)


def test_checkpoint_of_another_state_layout_is_refused_in_one_line(tmp_path):
    a = impact_system()
    a.run(5)
    a.save_checkpoint(tmp_path / "ck.npz")
    with np.load(tmp_path / "ck.npz") as z:
        old = {k: z[k] for k in z.files if k != "b_mat_prm"}   # a field this version needs
    np.savez(tmp_path / "old.npz", **old)
    with pytest.raises(SimulationError, match="older silcsim .* rerun the simulation"):
        impact_system().load_checkpoint(tmp_path / "old.npz")


def test_time_step_rule():
    # docs/model.md §2 and the ESyS reference run (rho 1.6e-3, Rmin 0.16, Rmax 0.64, Y 3350)
    assert time_step(1.6e-3, 0.16, 0.64, 3350.0) == pytest.approx(1.2768119502177702e-05,
                                                                 rel=1e-12)
    for rho, rmin, rmax, Ymod, f in [(2.7e-3, 0.1, 0.3, 5e4, 0.2), (1e-3, 0.5, 0.5, 10.0, 0.1)]:
        want = f * math.sqrt((4 / 3) * math.pi * rho * rmin**3 / (math.pi * Ymod * rmax))
        assert time_step(rho, rmin, rmax, Ymod, dt_factor=f) == pytest.approx(want, rel=1e-14)
    # the default of a Simulation
    x = np.array([[0.0, 0, 0], [2.0, 0, 0], [0, 3.0, 0]])
    r = [0.2, 0.5, 0.35]
    sim = Simulation(x, r, density=2e-3, materials=[Material(3000.0)], gravity=0.0, threads=1)
    assert sim.dt == pytest.approx(time_step(2e-3, 0.2, 0.5, 3000.0), rel=1e-14)


def test_integrator_is_semi_implicit_euler_with_quaternion_update():
    """docs/model.md §2: m = rho 4/3 pi r^3, I = 2/5 m r^2, v += F/m dt, x += v dt, w += M/I dt,
    q += dt/2 (0, w) (x) q with the new w, then normalised; gravity m g along -y."""
    rng = np.random.default_rng(12)
    x0 = rng.normal(size=(3, 3)) * 10
    r = np.array([0.3, 0.5, 0.2])
    v0 = rng.normal(size=(3, 3))
    w0 = rng.normal(size=(3, 3)) * 50
    q0 = rng.normal(size=(3, 4))
    q0 /= np.linalg.norm(q0, axis=1)[:, None]
    g = 9.81e-3
    dt = 1e-3
    sim = Simulation(x0, r, density=RHO_INT, velocities=v0, angular_velocities=w0,
                     orientations=q0, gravity=g, dt=dt, contacts=True, threads=1)
    P = sim.particles
    m = RHO_INT * 4 / 3 * np.pi * r**3
    np.testing.assert_allclose(P.m, m, rtol=1e-14)
    np.testing.assert_allclose(P.inertia, 0.4 * m * r**2, rtol=1e-14)
    x, v, w, q = x0.copy(), v0.copy(), w0.copy(), q0.copy()
    for _ in range(5):
        sim.run(1)
        v[:, 1] -= g * dt
        x += v * dt
        for i in range(3):
            qw = np.r_[0.0, w[i]]
            a0, a1, a2, a3 = qw
            b0, b1, b2, b3 = q[i]
            dq = np.array([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                           a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                           a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                           a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0])
            q[i] = q[i] + 0.5 * dt * dq
            q[i] /= np.linalg.norm(q[i])
        np.testing.assert_allclose(P.v, v, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(P.x, x, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(P.w, w, rtol=1e-13)
        np.testing.assert_allclose(P.q, q, rtol=1e-12, atol=1e-14)


RHO_INT = 2.5e-3
