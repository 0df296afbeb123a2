"""A small Python API around the Numba kernels: build a simulation from arrays, run it."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np
import pandas as pd

from ..errors import ConfigError, SimulationError
from .bonds import N_BOND_CONST, constants_table, material_rows
from .neighbours import adjacency
from .state import (
    B_VX,
    B_VY,
    B_VZ,
    B_X,
    B_Y,
    B_Z,
    BALL_DYNAMIC,
    BALL_KINEMATIC,
    BALL_NONE,
    CHANNELS,
    I_BALL_FLAT,
    I_BALL_MODE,
    I_CONTACT_DELAY,
    I_CONTACTS,
    I_ROD_CONTACT,
    I_ROD_FRICTION,
    I_ROD_REBOND,
    IS_BROKEN,
    IS_REBUILD,
    L_F,
    L_M1,
    L_M2,
    N_BALL,
    N_CH,
    N_IPRM,
    N_ISTATE,
    N_LOAD,
    N_PRM,
    P_BALL_ANVIL_K,
    P_BALL_FACE,
    P_BALL_M,
    P_BALL_R,
    P_BALL_RAMP,
    P_BALL_V0,
    P_CNU,
    P_CY,
    P_DT,
    P_GY,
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
    RED_W,
    ST_BLOWUP,
    Bonds,
    Contacts,
    Particles,
    Walls,
)
from .stepper import advance, intact_bonds, pick_rod_bonded

SMALL_SYSTEM = 3000   # particles; below it `threads=0` runs on one thread


@dataclass
class Material:
    """Bond (beam) parameters of one material; contacts use youngs/poisson/friction."""
    youngs_modulus: float          # N/mm^2
    poisson_ratio: float = 0.25
    cohesion: float = 1e30         # N/mm^2
    tan_angle: float = 1.0
    friction: float = 0.6
    friction_dynamic: float | None = None


@dataclass
class Rod:
    """The rod plane y = 0 (docs/model.md §5). stiffness: k_i = stiffness * pi * r_i (= kw*Y)."""
    stiffness: float
    bond_distance: float            # mm: centres within it at t=0 are glued
    contact: bool = True            # repulsive plane for the others
    esys_rebond: bool = False       # ESyS: re-pick glued set among tagged at each rebuild
    tagged: np.ndarray | None = None  # (N,) bool, eligible set for esys_rebond
    # an anvil / target plate: Coulomb friction (static, sliding) on the contact, with a
    # tangential spring shear_ratio x the normal one; None: frictionless (the SILC rod)
    friction: float | None = None
    friction_dynamic: float | None = None
    shear_ratio: float = 0.4
    ball_stiffness: float = 0.0     # N/mm: a dynamic ball's spring against the plane (0: none)


@dataclass
class Platens:
    """Two platens for uniaxial compression / direct tension (docs/model.md §11): particles whose
    centre lies within `band` of the specimen's bottom (top) are glued, normal direction
    only, to the bottom (top) platen with k_i = stiffness * pi * r_i. The platens move
    apart (tension) or together (compression) at a relative `speed` reached linearly over
    `ramp_steps`. The bottom platen's force is the rod_force_N channel, the top's
    top_force_N (both compression positive)."""
    stiffness: float
    band: float
    speed: float
    mode: str = "compression"       # compression | tension
    ramp_steps: int = 10000


@dataclass
class Ball:
    """The spherical impactor (docs/model.md §6). stiffness: k_i = stiffness * pi * r_i
    (= ksb*Y)."""
    radius: float
    centre: tuple
    stiffness: float
    mode: str = "kinematic"         # kinematic | dynamic
    speed: float = 0.0              # impact speed v0 (downward, mm/ms)
    mass: float = 535.25            # g (dynamic)
    ramp_steps: int = 1000          # kinematic
    shape: str = "sphere"           # sphere | flat: a flat-faced cylinder of `radius`, its
    #                                 centre the middle of its face (a drop weight)


def time_step(density, r_min, r_max, youngs_modulus, dt_factor=0.2):
    """ESyS time-step rule: dt = f * sqrt((4/3) pi rho Rmin^3 / (pi Y Rmax))."""
    return dt_factor * math.sqrt((4.0 / 3.0) * math.pi * density * r_min**3
                                 / (math.pi * youngs_modulus * r_max))


def make_particles(positions, radii, density, masses, velocities, angular_velocities,
                   orientations, tags) -> Particles:
    """The particle arrays (docs/model.md §2): masses from the density unless given, I = 2/5 m r^2,
    at rest with unit orientation unless given."""
    x = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3).copy()
    r = np.ascontiguousarray(radii, dtype=np.float64).ravel().copy()
    n = len(r)
    if masses is None:
        if density is None:
            raise ValueError("give density or masses")
        masses = density * 4.0 / 3.0 * np.pi * r**3
    m = np.ascontiguousarray(masses, dtype=np.float64).ravel().copy()
    inertia = 0.4 * m * r**2
    v = np.zeros((n, 3)) if velocities is None else np.array(velocities, dtype=np.float64)
    w = np.zeros((n, 3)) if angular_velocities is None else np.array(angular_velocities,
                                                                     dtype=np.float64)
    q = np.zeros((n, 4)) if orientations is None else np.array(orientations,
                                                               dtype=np.float64)
    if orientations is None:
        q[:, 0] = 1.0
    tag = np.ones(n, dtype=np.int32) if tags is None else np.asarray(tags, dtype=np.int32)
    return Particles(x, v.reshape(n, 3), q.reshape(n, 4), w.reshape(n, 3), r, m, inertia,
                     x.copy(), tag.copy(), np.zeros((n, 3)), np.zeros((n, 3)))


def make_bonds(P: Particles, bonds, bond_material, materials, rotated: bool):
    """The bond arrays (docs/model.md §3), created from the current configuration (D in body
    frame 1 = world at q = 1), with each bond's material index and one row per material
    (the constants follow from these, bonds.beam_constants); returns (Bonds, bond_material)."""
    x, q, n = P.x, P.q, len(P.r)
    bonds = np.zeros((0, 2), dtype=np.int64) if bonds is None else \
        np.ascontiguousarray(bonds, dtype=np.int64).reshape(-1, 2)
    nb = len(bonds)
    bm = np.zeros(nb, dtype=np.int64) if bond_material is None else \
        np.ascontiguousarray(bond_material, dtype=np.int64).ravel()
    if len(bm) != nb or (nb and (bm.min() < 0 or bm.max() >= len(materials))):
        raise ValueError(f"bond_material: {len(bm)} indices for {nb} bonds, each must lie in "
                         f"0..{len(materials) - 1} (one per entry of materials)")
    bi = bonds[:, 0].copy()
    bj = bonds[:, 1].copy()
    D = x[bj] - x[bi]
    if rotated and nb:
        from .vec import qrotate_inv  # bonds created on rotated particles
        D = np.array([qrotate_inv(tuple(q[a]), tuple(d)) for a, d in zip(bi, D)]).reshape(-1, 3)
    rows = material_rows([m.youngs_modulus for m in materials],
                         [m.poisson_ratio for m in materials], [m.cohesion for m in materials],
                         [m.tan_angle for m in materials])
    bptr, bidx, bside = adjacency(n, bi, bj)
    B = Bonds(bi, bj, np.ascontiguousarray(D), bm, rows,
              np.ones(nb, dtype=np.uint8), np.zeros(nb), np.zeros(nb), np.zeros(nb),
              np.full(nb, -1, dtype=np.int64), np.zeros((nb, N_LOAD)),
              bptr, bidx, bside)
    return B, bm


def make_walls(x, r, rod: Rod | None, ball: Ball | None, platens: Platens | None):
    """The rod (docs/model.md §5) or the platens, and the ball (docs/model.md §6): per-sphere spring
    constants and glued sets; returns (Walls, ball state, ball mode)."""
    n = len(r)
    rod_k = np.zeros(n)
    rod_bonded = np.zeros(n, dtype=np.uint8)
    rod_tagged = np.zeros(n, dtype=np.uint8)
    ball_k = np.zeros(n)
    if rod is not None:
        rod_k = rod.stiffness * np.pi * r
        if rod.esys_rebond:
            rod_tagged = (np.ones(n, bool) if rod.tagged is None else
                          np.asarray(rod.tagged, bool)).astype(np.uint8)
            pick_rod_bonded(x, np.arange(n), rod_tagged, rod.bond_distance, rod_bonded)
        else:
            rod_bonded = (x[:, 1] < rod.bond_distance).astype(np.uint8)
    ballstate = np.zeros(N_BALL)
    mode = BALL_NONE
    if ball is not None:
        ball_k = ball.stiffness * np.pi * r
        mode = {"kinematic": BALL_KINEMATIC, "dynamic": BALL_DYNAMIC}[ball.mode]
        ballstate[B_X], ballstate[B_Y], ballstate[B_Z] = ball.centre
        ballstate[B_VY] = -ball.speed if mode == BALL_DYNAMIC else 0.0
    top_bonded = np.zeros(n, dtype=np.uint8)
    wall_v = np.zeros(2)
    if platens is not None:
        if rod is not None:
            raise ValueError("give either rod or platens")
        rod_k = platens.stiffness * np.pi * r
        lo, hi = float(x[:, 1].min()), float(x[:, 1].max())
        rod_bonded = (x[:, 1] < lo + platens.band).astype(np.uint8)
        top_bonded = ((x[:, 1] > hi - platens.band) & (rod_bonded == 0)).astype(np.uint8)
        sign = {"compression": 1.0, "tension": -1.0}[platens.mode]
        wall_v[:] = (0.5 * sign * platens.speed, -0.5 * sign * platens.speed)
    walls = Walls(rod_k, rod_bonded, rod_tagged, ball_k, top_bonded, np.zeros(2), wall_v,
                  np.zeros((n, 3)))
    return walls, ballstate, mode


def make_parameters(dt, gravity, skin, rmax, cm: Material, ke_limit, rod, ball, platens,
                    mode, contacts, contact_after_break):
    """The kernels' flat parameter vectors: prm (floats) and iprm (integers)."""
    prm = np.zeros(N_PRM)
    prm[P_DT] = dt
    prm[P_GY] = -gravity
    prm[P_SKIN] = skin
    prm[P_RMAX] = rmax
    prm[P_CY] = cm.youngs_modulus
    prm[P_CNU] = cm.poisson_ratio
    prm[P_MU_S] = cm.friction
    prm[P_MU_D] = cm.friction if cm.friction_dynamic is None else cm.friction_dynamic
    prm[P_KE_LIMIT] = ke_limit
    if ball is not None:
        prm[P_BALL_R] = ball.radius
        prm[P_BALL_M] = ball.mass
        prm[P_BALL_V0] = ball.speed
        prm[P_BALL_RAMP] = ball.ramp_steps
        prm[P_BALL_FACE] = 0.0 if ball.shape == "flat" else ball.radius
    if rod is not None:
        prm[P_ROD_BAND] = rod.bond_distance
        if rod.friction is not None:
            prm[P_ROD_MU_S] = rod.friction
            prm[P_ROD_MU_D] = (rod.friction if rod.friction_dynamic is None
                               else rod.friction_dynamic)
            prm[P_ROD_KS] = rod.shear_ratio
        prm[P_BALL_ANVIL_K] = rod.ball_stiffness
    if platens is not None:
        prm[P_WALL_RAMP] = platens.ramp_steps
    iprm = np.zeros(N_IPRM, dtype=np.int64)
    iprm[I_BALL_MODE] = mode
    iprm[I_ROD_CONTACT] = int(rod is not None and rod.contact)
    iprm[I_ROD_REBOND] = int(rod is not None and rod.esys_rebond)
    iprm[I_ROD_FRICTION] = int(rod is not None and rod.friction is not None)
    iprm[I_BALL_FLAT] = int(ball is not None and ball.shape == "flat")
    iprm[I_CONTACTS] = int(bool(contacts))
    iprm[I_CONTACT_DELAY] = int(contact_after_break == "rebuild")
    return prm, iprm


class Simulation:
    """Bonded-particle DEM simulation (docs/model.md §2-7) built from arrays.

    positions (N,3) mm, radii (N,) mm, density g/mm^3 (or masses), bonds (M,2) index
    pairs, bond_material (M,) indices into `materials`; contacts use `materials[0]` (or
    `contact_material`). gravity is the magnitude acting along -y (mm/ms^2).
    """

    # what a Simulation is made of: its set-up and its evolving state. The work arrays of
    # `_set_work_arrays` are derived from these; `adopt` copies exactly this list.
    FIELDS = ("particles", "bonds", "contacts", "walls", "ball_state", "prm", "iprm",
              "istate", "step", "dt", "density", "skin", "materials", "bond_material", "rod",
              "ball", "platens", "record_every", "threads", "_rec", "_rec_chunks")
    WORK_ARRAYS = ("_part_ids", "_all_bonds", "_bond_ids", "_owner", "_red", "_gather",
                   "_plan")

    def __init__(self, positions, radii, *, density=None, masses=None, bonds=None,
                 bond_material=None, materials=None, contact_material=None, dt=None,
                 dt_factor=0.2, gravity=9.81e-3, skin=None, rod: Rod | None = None,
                 ball: Ball | None = None, platens: Platens | None = None, velocities=None,
                 angular_velocities=None, orientations=None, tags=None, contacts=True,
                 record_every=1, threads=0, ke_limit=math.inf, check_dt=True,
                 contact_after_break="immediate"):
        self.particles = make_particles(positions, radii, density, masses, velocities,
                                        angular_velocities, orientations, tags)
        P = self.particles
        x, r, n = P.x, P.r, len(P.r)
        self.materials = list(materials) if materials else [Material(youngs_modulus=1.0)]
        cm = contact_material or self.materials[0]
        self.density = density
        self.bonds, self.bond_material = make_bonds(P, bonds, bond_material, self.materials,
                                                    rotated=orientations is not None)
        self.rod, self.ball, self.platens = rod, ball, platens
        self.walls, self.ball_state, mode = make_walls(x, r, rod, ball, platens)
        rmin, rmax = (float(r.min()), float(r.max())) if n else (1.0, 1.0)
        if dt is None:
            if density is None:
                raise ValueError("give dt or density")
            dt = time_step(density, rmin, rmax, self.materials[0].youngs_modulus, dt_factor)
        self.dt = float(dt)
        self.skin = 0.2 * rmin if skin is None else float(skin)
        if contact_after_break not in ("immediate", "rebuild"):
            raise ValueError("contact_after_break must be 'immediate' or 'rebuild'")
        self.prm, self.iprm = make_parameters(self.dt, gravity, self.skin, rmax, cm, ke_limit,
                                              rod, ball, platens, mode, contacts,
                                              contact_after_break)
        self.istate = np.zeros(N_ISTATE, dtype=np.int64)
        self.istate[IS_REBUILD] = 1
        e = np.zeros(0, dtype=np.int64)
        self.contacts = Contacts(e, e, e, np.zeros((0, 3)), np.zeros((0, N_LOAD)),
                                 np.zeros(0, dtype=np.uint8), np.zeros(0),
                                 np.zeros(n + 1, dtype=np.int64), e, np.zeros(0, dtype=np.int8),
                                 x.copy(), x.copy())
        self.step = 0
        self.record_every = int(record_every)
        self._rec_chunks: list[np.ndarray] = []
        self._rec = np.zeros((4096, N_CH))
        self._set_work_arrays()
        self.threads = threads
        if check_dt:
            self.check_time_step()

    def adopt(self, other: "Simulation") -> None:
        """Take over `other`'s set-up and state (its FIELDS; the arrays are shared, not
        copied) and derive the work arrays: how a decomposed run (engine.mpi) starts from
        the serial one built identically on every rank."""
        for name in self.FIELDS:
            setattr(self, name, getattr(other, name))
        self._set_work_arrays()

    def _set_work_arrays(self):
        """The serial run's index lists (every particle, every bond, one owner) and its
        reduction buffer (one block)."""
        n, nb = len(self.particles.r), len(self.bonds.i)
        self._part_ids = np.arange(n, dtype=np.int64)
        self._all_bonds = np.arange(nb, dtype=np.int64)
        self._bond_ids = self._all_bonds
        self._owner = np.zeros(n, dtype=np.int64)
        self._red = np.zeros((1, n + 2, RED_W))
        # per particle: its bond loads come from the rows (bonds in two threads'
        # parts, stepper.step_forces); `_plan` = what they were made for
        self._gather = np.zeros(n, dtype=np.uint8)
        self._plan = np.full(numba.config.NUMBA_NUM_THREADS + 1, -1, dtype=np.int64)

    # --- checks ---------------------------------------------------------------------
    def critical_time_step(self) -> float:
        """2 sqrt(m / k_sum) over particles, k_sum = bond kr + rod + ball stiffness."""
        P, B = self.particles, self.bonds
        k = self.walls.rod_k + self.walls.ball_k
        if len(B.i):
            kr = self.bond_constants[:, 0]
            k = k + np.bincount(B.i, kr, len(P.r)) + np.bincount(B.j, kr, len(P.r))
        k = np.maximum(k, 1e-300)
        return float(np.min(2.0 * np.sqrt(P.m / k)))

    def check_time_step(self):
        dtc = self.critical_time_step()
        if self.dt > dtc:      # an input error, found before anything runs
            raise ConfigError(
                f"run.dt: time step {self.dt:.4g} ms exceeds the stability limit {dtc:.4g} ms "
                f"of the stiffest spring; lower run.dt_factor (or run.dt)")

    # --- running ----------------------------------------------------------------------
    #: rank 0 of an MPI run (silcsim.engine.mpi.ParallelSimulation) writes the outputs
    is_root = True

    def gather(self) -> None:
        """Make the full state current in this process: nothing to do in a serial run (an
        MPI run's ParallelSimulation collects its ranks' particles here)."""

    def _set_threads(self) -> int:
        """threads > 0: that many; 0 (auto): all cores, but one for small systems, where
        starting parallel regions costs more than they save. Returns the count."""
        n = numba.config.NUMBA_NUM_THREADS
        if self.threads and self.threads > 0:
            n = min(int(self.threads), n)
        elif len(self.particles.r) < SMALL_SYSTEM:
            n = 1
        numba.set_num_threads(n)
        return n

    def run(self, nsteps: int) -> None:
        """Advance nsteps time steps, recording every `record_every` steps."""
        nthreads = self._set_threads()
        left = int(nsteps)
        while left > 0:
            # the bonds the steps compute: the intact ones (a function of the state
            # alone, so a resumed or chunked run computes the same blocks)
            self._bond_ids = intact_bonds(self.bonds, self._all_bonds)
            status, done, nrec, C = advance(self.particles, self.bonds, self.contacts,
                                            self.walls, self.ball_state, self.prm, self.iprm,
                                            self.istate, self.step, left, self._rec,
                                            self.record_every, 0, self._part_ids,
                                            self._bond_ids, self._owner, self._red,
                                            nthreads, self._gather, self._plan)
            self.contacts = C
            self.step += done
            left -= done
            if nrec:
                self._rec_chunks.append(self._rec[:nrec].copy())
            if status == ST_BLOWUP:
                raise SimulationError(
                    f"simulation blew up at step {self.step} (t = {self.time:.5g} ms): kinetic "
                    f"energy is not finite or exceeds the limit; lower run.dt_factor")

    def run_until(self, condition: Callable[["Simulation"], bool], max_steps: int,
                  check_every: int = 500) -> bool:
        """Run until condition(sim) is true (checked every check_every steps) or max_steps.
        Returns whether the condition was met."""
        end = self.step + int(max_steps)
        while self.step < end:
            self.run(min(check_every, end - self.step))
            if condition(self):
                return True
        return False

    # --- results ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.step * self.dt

    @property
    def n_bonds(self) -> int:
        return len(self.bonds.i)

    @property
    def n_broken(self) -> int:
        return int(self.istate[IS_BROKEN])

    @property
    def bond_constants(self) -> np.ndarray:
        """(M, N_BOND_CONST) constants of every bond (bonds.beam_constants: kr, ks, kb, kt,
        the four strengths, L0, the lever fractions), as the kernel evaluates them."""
        B, r = self.bonds, self.particles.r
        if not len(B.i):
            return np.zeros((0, N_BOND_CONST))
        return constants_table(B.D, r[B.i], r[B.j], B.mat_prm, B.mat)

    @property
    def bond_loads(self) -> tuple:
        """Per bond of the last step (world frame): the force on its particle i (M, 3)
        and the moments on i and j (M, 6); zeros for broken bonds."""
        L = self.bonds.load
        return L[:, L_F:L_F + 3].copy(), L[:, L_M1:L_M2 + 3].copy()

    @property
    def contact_loads(self) -> tuple:
        """Per candidate pair of the last step: the force on its first particle (K, 3)
        and the moments on both (K, 6); zeros for pairs not touching."""
        C = self.contacts
        on = (C.live != 0)[:, None]
        return (np.where(on, C.load[:, L_F:L_F + 3], 0.0),
                np.where(on, C.load[:, L_M1:L_M2 + 3], 0.0))

    @property
    def ball_position(self) -> np.ndarray:
        return self.ball_state[[B_X, B_Y, B_Z]].copy()

    @property
    def ball_velocity(self) -> np.ndarray:
        return self.ball_state[[B_VX, B_VY, B_VZ]].copy()

    def records(self) -> np.ndarray:
        if not self._rec_chunks:
            return np.zeros((0, N_CH))
        if len(self._rec_chunks) > 1:
            self._rec_chunks = [np.concatenate(self._rec_chunks)]
        return self._rec_chunks[0]

    @property
    def channels(self) -> tuple:
        """The recorded channels' names, in record order (engine.state.CHANNELS): with
        platens (UCS / tension) the rod's force slot is the bottom platen's and is named
        so."""
        if self.platens is None:
            return CHANNELS
        return tuple("bottom_force_N" if c == "rod_force_N" else c for c in CHANNELS)

    def channel(self, name: str) -> np.ndarray:
        """One recorded channel by its name (`channels`), e.g. "rod_force_N"."""
        try:
            k = self.channels.index(name)
        except ValueError:
            raise KeyError(f"no recorded channel {name!r}; channels: "
                           f"{', '.join(self.channels)}") from None
        return self.records()[:, k]

    def series(self) -> pd.DataFrame:
        """The recorded per-step series (docs/model.md §9), units in the column names."""
        df = pd.DataFrame(self.records(), columns=list(self.channels))
        df["step"] = df["step"].astype(np.int64)
        df["intact_bonds"] = df["intact_bonds"].astype(np.int64)
        df["touching_contacts"] = df["touching_contacts"].astype(np.int64)
        return df

    def total_energy(self, rec: np.ndarray | None = None) -> np.ndarray:
        """Kinetic + rotational + all elastic + gravity potential (+ ball) per record; bonds
        count with their work-consistent energy (bond_elastic_energy_mJ)."""
        rec = self.records() if rec is None else rec
        c = {k: i for i, k in enumerate(CHANNELS)}
        cols = ["kinetic_energy_mJ", "rotational_energy_mJ", "bond_elastic_energy_mJ",
                "contact_energy_mJ", "rod_energy_mJ", "ball_contact_energy_mJ",
                "gravity_potential_mJ", "ball_kinetic_energy_mJ"]
        return rec[:, [c[k] for k in cols]].sum(axis=1)

    # --- checkpoints --------------------------------------------------------------------
    def state_arrays(self) -> dict:
        """Everything needed to continue bit-identically."""
        out = {}
        for prefix, nt in (("p_", self.particles), ("b_", self.bonds), ("c_", self.contacts),
                           ("w_", self.walls)):
            for name, arr in zip(nt._fields, nt):
                out[prefix + name] = arr
        out.update(ball_state=self.ball_state, prm=self.prm, iprm=self.iprm,
                   istate=self.istate, step=np.array(self.step), records=self.records(),
                   bond_material=self.bond_material)
        return out

    def save_checkpoint(self, path) -> None:
        """Durable and atomic (silcsim.layout.write_npz): a kill never leaves half a file."""
        from ..layout import write_npz

        write_npz(path, compressed=False, **self.state_arrays())

    def load_checkpoint(self, path) -> None:
        """Restore a state saved by save_checkpoint into this (same-sized) simulation."""
        with np.load(path) as z:
            need = [pre + f for pre, nt in (("p_", self.particles), ("b_", self.bonds),
                                            ("c_", self.contacts), ("w_", self.walls))
                    for f in nt._fields]
            if (any(k not in z.files for k in need)
                    or z["b_load"].shape[1:] != (N_LOAD,) or z["istate"].shape != (N_ISTATE,)
                    or z["iprm"].shape != (N_IPRM,)):
                raise SimulationError(
                    f"{path}: checkpoint written by an older silcsim (other state layout); "
                    f"rerun the simulation from the start")

            def grab(prefix, nt):
                return type(nt)(*[np.array(z[prefix + f]) for f in nt._fields])
            self.particles = grab("p_", self.particles)
            self.bonds = grab("b_", self.bonds)
            self.contacts = grab("c_", self.contacts)
            self.walls = grab("w_", self.walls)
            self.ball_state = np.array(z["ball_state"])
            self.prm = np.array(z["prm"])
            self.iprm = np.array(z["iprm"])
            self.istate = np.array(z["istate"])
            self.step = int(z["step"])
            rec = np.array(z["records"])
            self._rec_chunks = [rec] if len(rec) else []
            self.dt = float(self.prm[P_DT])
        self._set_work_arrays()
