"""Spatial domain decomposition over MPI ranks (docs/mpi.md): one simulation on several processes.

    sim = distribute(Simulation(...), axes="x")   # unchanged when not under mpiexec
    sim.run(n)                                     # collective: every rank calls it
    sim.gather()                                   # every rank: the full, serial-layout state

Design (docs/mpi.md has the long form):

- **Boxes.** The ranks tile space along the decomposition axes ("x": slabs; "xz", "xyz": a
  grid), cut at the particle-count quantiles of the first decomposition; the outer boxes
  reach to infinity, so flying fragments always have an owner. A particle is *owned* by
  the box its centre is in, re-assigned at every neighbour rebuild (the only time
  particles migrate); the owner integrates it.
- **Global indices, replicated arrays.** Every rank keeps the full-size arrays of the
  serial engine (particles, bonds, the bond CSR) with the serial numbering, but touches
  only its owned particles and their *ghosts*: copies of the particles its interactions
  need (the partners of its candidate pairs and intact bonds), refreshed from their
  owners after every step (x, v, q, w). A rank computes every bond and candidate pair
  with at least one owned particle, exactly as the serial kernels do (interactions
  across a boundary are computed on both sides: no force communication), and gathers
  the forces per particle through the same global CSR, in the same bond-index then
  pair order: the particle trajectories, the bond-break sequence and the contact
  history are bit-identical to a serial run, for any number of ranks.
- **Rebuilds** (when any particle moved more than skin/2, decided globally): owners
  send migrating particles to their new owners; every owner sends the particles within
  2 Rmax + skin of another box to it (the halo); each rank builds the candidate pairs
  among its owned and halo particles (the serial cell search, same distance test),
  keeps those with an owned particle, and takes their tangential history from its old
  list or, for pairs it did not compute before, from the rank that did. Bond breaks
  are exchanged as (bond, step) events at every rebuild and at the end of `run`.
- **Reductions.** The wall and ball channels (rod force, ball force, their energies,
  the top platen force) are non-zero for the few particles touching a wall or the ball:
  those rows are gathered to every rank and summed in the serial engine's global chunk
  order, bit-identical to the serial sums (so a dynamic ball moves exactly as in
  serial). Kinetic, potential, bond and contact energies are summed per rank and then
  in rank order: equal to the serial values to rounding (~1e-15 relative). The rebuild
  trigger (max displacement), the blow-up check and the bond count are exact.
- **Compute is partitioned** (kernels over the owned particles, local bonds and local
  pairs); memory is not (every rank holds full-size arrays: ~1.2 kB per particle).

MPI is optional: mpi4py is imported only when the process was started by an MPI launcher
with more than one rank (or SILCSIM_MPI=1); no MPI call is made inside a Numba kernel.
"""
from __future__ import annotations

import itertools
import math
import os
import time

import numba
import numpy as np
from numba import njit

from ..errors import SimulationError
from .neighbours import build_pairs
from .simulation import SMALL_SYSTEM, Simulation
from .state import (
    I_CONTACT_DELAY,
    I_CONTACTS,
    I_ROD_FRICTION,
    I_ROD_REBOND,
    IS_JOIN,
    IS_REBUILD,
    IS_REFRESH,
    N_LOAD,
    P_RMAX,
    P_ROD_BAND,
    P_SKIN,
    RED_W,
    ST_BLOWUP,
    Contacts,
)
from .stepper import (
    contacts_from_pairs,
    intact_bonds,
    list_event,
    new_contacts,
    pick_rod_bonded,
    removal_unknown,
    step_end,
    step_forces,
    step_start,
)

AXES = "xyz"
AXIS_CHOICES = ("x", "y", "z", "xy", "xz", "yz", "xyz")
GHOST_W = 13          # x(3) v(3) q(4) w(3)
_TAG_GHOST, _TAG_X = 11, 12

_world = None
_world_checked = False


# --- the MPI world, lazily ------------------------------------------------------------------
def _launcher_size_hint() -> int:
    """The number of ranks an MPI launcher announced in the environment (0: none)."""
    for key in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE",
                "SLURM_STEP_NUM_TASKS"):
        v = os.environ.get(key)
        if v and v.strip().isdigit():
            return int(v)
    return 0


def world():
    """mpi4py's COMM_WORLD when this process is one of several MPI ranks, else None.

    mpi4py is imported only when a launcher (mpiexec, srun) announced more than one rank
    in the environment, or SILCSIM_MPI=1 asks for it; SILCSIM_MPI=0 turns MPI off."""
    global _world, _world_checked
    if _world_checked:
        return _world
    _world_checked = True
    flag = os.environ.get("SILCSIM_MPI", "").strip().lower()
    if flag in ("0", "no", "off", "false"):
        return None
    if flag not in ("1", "yes", "on", "true") and _launcher_size_hint() <= 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        if _launcher_size_hint() > 1:
            raise SimulationError(
                "MPI: this process was started as one of several MPI ranks, but mpi4py is "
                "not installed (pip install 'silcsim[mpi]'); run without mpiexec for a "
                "serial run") from None
        return None
    comm = MPI.COMM_WORLD
    if comm.Get_size() > 1:
        _world = comm
    return _world


def is_root() -> bool:
    """True in a serial run and on rank 0 of an MPI run."""
    comm = world()
    return comm is None or comm.Get_rank() == 0


def distribute(sim: Simulation, axes: str = "x", comm=None) -> Simulation:
    """The simulation decomposed over the MPI ranks (a ParallelSimulation), or `sim`
    itself when this is not a multi-rank MPI run."""
    comm = world() if comm is None else comm
    if comm is None or comm.Get_size() < 2:
        return sim
    if sim.iprm[I_ROD_FRICTION]:
        # the plate's tangential springs would have to move with their particles
        raise SimulationError("a frictional anvil or target plate (experiment: drop_weight, "
                              "target_impact) runs on one MPI rank only; run it without "
                              "mpiexec/srun ranks (threads: run.threads)")
    return ParallelSimulation.from_simulation(sim, comm, axes)


def _mpi():
    from mpi4py import MPI
    return MPI


# --- geometry of the decomposition --------------------------------------------------------
def grid_counts(size: int, extents) -> tuple:
    """Boxes per axis (product = size) that minimise the cut area for the given extents."""
    k = len(extents)
    best, best_cost = None, math.inf
    for combo in itertools.product(range(1, size + 1), repeat=k):
        if math.prod(combo) != size:
            continue
        cost = 0.0
        for a in range(k):
            other = math.prod(extents[b] for b in range(k) if b != a)
            cost += (combo[a] - 1) * other
        if cost < best_cost - 1e-12:
            best, best_cost = combo, cost
    return best


@njit(cache=True)
def _box_of(x, ids, axes, cuts, cptr, counts):
    """Rank (flattened box index) of each particle in ids."""
    out = np.empty(len(ids), dtype=np.int64)
    na = len(axes)
    for k in range(len(ids)):
        i = ids[k]
        rnk = 0
        for a in range(na):
            cell = np.searchsorted(cuts[cptr[a]:cptr[a + 1]], x[i, axes[a]], "right")
            rnk = rnk * counts[a] + cell
        out[k] = rnk
    return out


@njit(cache=True)
def _halo_targets(x, ids, axes, cuts, cptr, counts, h, me):
    """(rank, particle) pairs: the boxes other than `me` within h of each particle."""
    na = len(axes)
    lo = np.zeros(3, dtype=np.int64)
    hi = np.zeros(3, dtype=np.int64)
    cnt = np.ones(3, dtype=np.int64)
    for a in range(na):
        cnt[a] = counts[a]
    cap = 4 * len(ids) + 16
    dest = np.empty(cap, dtype=np.int64)
    who = np.empty(cap, dtype=np.int64)
    m = 0
    for k in range(len(ids)):
        i = ids[k]
        for a in range(3):
            lo[a] = 0
            hi[a] = 0
        for a in range(na):
            c = x[i, axes[a]]
            cu = cuts[cptr[a]:cptr[a + 1]]
            lo[a] = np.searchsorted(cu, c - h, "right")
            hi[a] = np.searchsorted(cu, c + h, "right")
        for a0 in range(lo[0], hi[0] + 1):
            for a1 in range(lo[1], hi[1] + 1):
                for a2 in range(lo[2], hi[2] + 1):
                    rnk = (a0 * cnt[1] + a1) * cnt[2] + a2
                    if rnk == me:
                        continue
                    if m == cap:
                        cap *= 2
                        d2 = np.empty(cap, dtype=np.int64)
                        w2 = np.empty(cap, dtype=np.int64)
                        d2[:m] = dest[:m]
                        w2[:m] = who[:m]
                        dest, who = d2, w2
                    dest[m] = rnk
                    who[m] = i
                    m += 1
    return dest[:m], who[:m]


# --- small kernels -------------------------------------------------------------------------
@njit(cache=True)
def _pack_state(ids, x, v, q, w, buf):
    for k in range(len(ids)):
        i = ids[k]
        for c in range(3):
            buf[k, c] = x[i, c]
            buf[k, 3 + c] = v[i, c]
            buf[k, 10 + c] = w[i, c]
        for c in range(4):
            buf[k, 6 + c] = q[i, c]


@njit(cache=True)
def _unpack_state(ids, x, v, q, w, buf):
    for k in range(len(ids)):
        i = ids[k]
        for c in range(3):
            x[i, c] = buf[k, c]
            v[i, c] = buf[k, 3 + c]
            w[i, c] = buf[k, 10 + c]
        for c in range(4):
            q[i, c] = buf[k, 6 + c]


@njit(cache=True)
def _local_bonds(owned, bptr, bidx, nb):
    """Bonds with at least one owned particle, ascending."""
    mark = np.zeros(nb, dtype=np.uint8)
    for k in range(len(owned)):
        i = owned[k]
        for s in range(bptr[i], bptr[i + 1]):
            mark[bidx[s]] = 1
    return np.nonzero(mark)[0]


@njit(cache=True)
def _needed_ghosts(n, is_owned, owned, ci, cj, bptr, bidx, bside, bi, bj, alive):
    """Particles not owned here that a local pair or intact bond needs, ascending."""
    need = np.zeros(n, dtype=np.uint8)
    for p in range(len(ci)):
        if not is_owned[ci[p]]:
            need[ci[p]] = 1
        if not is_owned[cj[p]]:
            need[cj[p]] = 1
    for k in range(len(owned)):
        i = owned[k]
        for s in range(bptr[i], bptr[i + 1]):
            b = bidx[s]
            if alive[b]:
                o = bj[b] if bside[s] == 0 else bi[b]
                if not is_owned[o]:
                    need[o] = 1
    return np.nonzero(need)[0]


def contact_list(n, ci, cj, bond, T, energy, load, live, x_build, x_ref, alive,
                 delay) -> Contacts:
    """A contact list (sorted pairs, with their loads and live flags) and its CSR."""
    c = np.ascontiguousarray
    return new_contacts(n, c(ci, dtype=np.int64), c(cj, dtype=np.int64),
                        c(bond, dtype=np.int64), c(T, dtype=np.float64),
                        c(load, dtype=np.float64).reshape(-1, N_LOAD),
                        c(live, dtype=np.uint8), c(energy, dtype=np.float64), x_build, x_ref,
                        alive, bool(delay))


def _state_sends(P, ids, dest) -> dict:
    """{rank: rows of (id, packed state)} for the particles `ids` going to ranks `dest`."""
    sends = {}
    for d in np.unique(dest):
        sel = ids[dest == d]
        buf = np.empty((len(sel), GHOST_W + 1))
        buf[:, 0] = sel
        _pack_state(sel, P.x, P.v, P.q, P.w, buf[:, 1:])
        sends[int(d)] = buf
    return sends


# --- the distributed simulation ---------------------------------------------------------------
class ParallelSimulation(Simulation):
    """A Simulation whose particles are shared out over the ranks of an MPI communicator.

    Build it with `distribute` (or `ParallelSimulation(sim, comm)`) from a Simulation constructed
    identically on every rank; every method that changes or reads the state (run,
    gather, save_checkpoint, load_checkpoint) is collective. Between runs the arrays are
    only current for a rank's own particles; `gather()` makes them the full serial-layout
    state on every rank (called before writing results)."""

    def __init__(self, sim: Simulation, comm, axes: str = "x"):
        axes = (axes or "x").lower()
        if axes not in AXIS_CHOICES:
            raise ValueError(f"decomposition axes must be one of {AXIS_CHOICES}, got {axes!r}")
        self.adopt(sim)
        self.comm = comm
        self._MPI = _mpi()
        self.rank = comm.Get_rank()
        self.nranks = comm.Get_size()
        self.axes_str = axes
        self.axes = np.array([AXES.index(a) for a in axes], dtype=np.int64)
        self._cuts = None
        self._distributed = False
        self._sync_from = 0
        self._red_cap = 64
        self._red_send = None
        self._red_local = np.empty((0, RED_W))
        self.timing = dict(compute=0.0, comm=0.0, rebuild=0.0, steps=0, rebuilds=0,
                           migrated=0, history_moved=0)

    @classmethod
    def from_simulation(cls, sim: Simulation, comm, axes: str = "x") -> "ParallelSimulation":
        return cls(sim, comm, axes)

    @property
    def is_root(self) -> bool:
        return self.rank == 0

    # --- decomposition ----------------------------------------------------------------------
    def _set_cuts(self):
        x = self.particles.x
        ext = [float(np.ptp(x[:, a])) if len(x) else 1.0 for a in self.axes]
        counts = grid_counts(self.nranks, [max(e, 1e-9) for e in ext])
        cuts, cptr = [], [0]
        for a, c in zip(self.axes, counts):
            qs = np.quantile(x[:, a], np.arange(1, c) / c) if len(x) else np.zeros(c - 1)
            cuts.append(np.asarray(qs, dtype=np.float64))
            cptr.append(cptr[-1] + c - 1)
        self.counts = np.array(counts, dtype=np.int64)
        self._cuts = np.concatenate(cuts) if cuts else np.zeros(0)
        self._cptr = np.array(cptr, dtype=np.int64)
        # pairs interact within r_i + r_j + skin <= 2 Rmax + skin
        self.halo = 2.0 * float(self.prm[P_RMAX]) + float(self.prm[P_SKIN])
        self.halo *= 1.0 + 1e-9

    def _box(self, ids):
        return _box_of(self.particles.x, np.ascontiguousarray(ids, dtype=np.int64), self.axes,
                       self._cuts, self._cptr, self.counts)

    def _set_owned(self):
        self.owned = np.nonzero(self.owner == self.rank)[0].astype(np.int64)
        self.is_owned = (self.owner == self.rank).astype(np.uint8)

    def _decompose(self):
        """From the full state (identical on every rank) to the distributed one."""
        if self._cuts is None:
            self._set_cuts()
        n = len(self.particles.r)
        self.owner = self._box(np.arange(n))
        self._set_owned()
        C = self.contacts
        if len(C.i):
            keep = np.nonzero(self.is_owned[C.i] | self.is_owned[C.j])[0]
            self.contacts = contact_list(n, C.i[keep], C.j[keep], C.bond[keep], C.T[keep],
                                         C.energy[keep], C.load[keep], C.live[keep],
                                         C.x_build, C.x_ref, self.bonds.alive,
                                         self.iprm[I_CONTACT_DELAY])
        self._sync_from = self.step
        self._set_lists()
        self._distributed = True

    def _set_lists(self):
        """Local bonds, ghosts and the per-step ghost send/receive lists."""
        P, B, C = self.particles, self.bonds, self.contacts
        n = len(P.r)
        self.lbonds = _local_bonds(self.owned, B.ptr, B.idx, len(B.i))
        ghosts = _needed_ghosts(n, self.is_owned, self.owned, C.i, C.j, B.ptr, B.idx, B.side,
                                B.i, B.j, B.alive)
        gown = self.owner[ghosts]
        req = {int(o): ghosts[gown == o] for o in np.unique(gown)}
        got = self._exchange({d: a.astype(np.float64).reshape(-1, 1) for d, a in req.items()},
                             1, tag=_TAG_X)
        self._recv = [(s, a, np.empty((len(a), GHOST_W))) for s, a in sorted(req.items())]
        self._send = [(d, a[:, 0].astype(np.int64), np.empty((len(a), GHOST_W)))
                      for d, a in sorted(got.items())]
        self.n_ghosts = len(ghosts)

    # --- communication helpers -----------------------------------------------------------------
    def _exchange(self, sends: dict, width: int, tag: int) -> dict:
        """Sparse all-to-all of float64 row blocks: sends[dest] (k, width) -> recv[src]."""
        MPI = _mpi()
        comm, size = self.comm, self.nranks
        counts = np.zeros(size, dtype=np.int64)
        for d, a in sends.items():
            if d != self.rank:
                counts[d] = len(a)
        rcounts = np.empty(size, dtype=np.int64)
        comm.Alltoall(counts, rcounts)
        reqs, out = [], {}
        for s in range(size):
            if s != self.rank and rcounts[s] > 0:
                buf = np.empty((int(rcounts[s]), width))
                out[s] = buf
                reqs.append(comm.Irecv(buf, source=s, tag=tag))
        keep = []
        for d, a in sends.items():
            if d != self.rank and len(a):
                a = np.ascontiguousarray(a, dtype=np.float64)
                keep.append(a)
                reqs.append(comm.Isend(a, dest=d, tag=tag))
        MPI.Request.Waitall(reqs)
        return out

    def _ghost_start(self):
        P = self.particles
        reqs = []
        for s, ids, buf in self._recv:
            reqs.append(self.comm.Irecv(buf, source=s, tag=_TAG_GHOST))
        for d, ids, buf in self._send:
            _pack_state(ids, P.x, P.v, P.q, P.w, buf)
            reqs.append(self.comm.Isend(buf, dest=d, tag=_TAG_GHOST))
        return reqs

    def _ghost_finish(self, reqs):
        self._MPI.Request.Waitall(reqs)
        P = self.particles
        for s, ids, buf in self._recv:
            _unpack_state(ids, P.x, P.v, P.q, P.w, buf)

    def _allgather_rows(self, block):
        """Every rank's (k, w) float64 block, concatenated in rank order, and the k's."""
        comm = self.comm
        k = np.array([len(block)], dtype=np.int64)
        counts = np.empty(self.nranks, dtype=np.int64)
        comm.Allgather(k, counts)
        w = block.shape[1]
        out = np.empty((int(counts.sum()), w))
        comm.Allgatherv(np.ascontiguousarray(block), [out, counts * w])
        return out, counts

    def _allgather_reduction(self, red):
        """Every rank's reduction block in one collective, as (nranks, cap + 1, RED_W):
        [r, 0, 0] holds rank r's block length, [r, 1:] the block. The capacity is agreed
        on all ranks; when a block overflows it, the gather is repeated with a larger one."""
        while True:
            cap = self._red_cap
            if self._red_send is None or len(self._red_send) != cap + 1:
                self._red_send = np.zeros((cap + 1, RED_W))
                self._red_recv = np.empty((self.nranks, cap + 1, RED_W))
            buf = self._red_send
            k = len(red)
            buf[0, 0] = k
            m = min(k, cap)
            buf[1:m + 1] = red[:m]
            self.comm.Allgather(buf, self._red_recv)
            kmax = int(self._red_recv[:, 0, 0].max())
            if kmax <= cap:
                return self._red_recv
            self._red_cap = int(1.5 * kmax) + 16

    def _sync_breaks(self):
        """Make alive / break_step of every bond the same on all ranks (breaks are
        decided where a bond is computed)."""
        B = self.bonds
        lb = self.lbonds
        new = lb[B.break_step[lb] >= self._sync_from]
        block = np.empty((len(new), 2))
        block[:, 0] = new
        block[:, 1] = B.break_step[new]
        allb, _ = self._allgather_rows(block)
        if len(allb):
            ids = allb[:, 0].astype(np.int64)
            B.alive[ids] = 0
            B.break_step[ids] = allb[:, 1].astype(np.int64)
        self._sync_from = self.step

    # --- the neighbour rebuild ----------------------------------------------------------------
    def _rebuild(self, k):
        P, B, C, W = self.particles, self.bonds, self.contacts, self.walls
        me = self.rank
        self._sync_breaks()
        rebuild = list_event(k, self.istate, C, P.x, self.owned)
        # 1. migration: owners re-assign their particles by position
        old_owner = self.owner.copy()
        new = self._box(self.owned)
        mv = new != me
        mig, dst = self.owned[mv], new[mv]
        got = self._exchange(_state_sends(P, mig, dst), GHOST_W + 1, tag=_TAG_X)
        for s, buf in got.items():
            ids = buf[:, 0].astype(np.int64)
            _unpack_state(ids, P.x, P.v, P.q, P.w, np.ascontiguousarray(buf[:, 1:]))
        # their x_ref goes with them (a refresh does not reset it)
        sends = {int(d): np.c_[mig[dst == d], C.x_ref[mig[dst == d]]] for d in np.unique(dst)}
        for s, buf in self._exchange(sends, 4, tag=_TAG_X).items():
            C.x_ref[buf[:, 0].astype(np.int64)] = buf[:, 1:]
        moves = np.empty((len(mig), 2))
        moves[:, 0] = mig
        moves[:, 1] = dst
        allm, _ = self._allgather_rows(moves)
        self.timing["migrated"] += len(mig)   # this rank's emigrants
        if len(allm):
            self.owner[allm[:, 0].astype(np.int64)] = allm[:, 1].astype(np.int64)
        self._set_owned()
        use_contacts = self.iprm[I_CONTACTS] != 0
        if use_contacts:
            # 2. halo: every owner sends its particles within 2 Rmax + skin of another box
            dest, who = _halo_targets(P.x, self.owned, self.axes, self._cuts, self._cptr,
                                      self.counts, self.halo, me)
            got = self._exchange(_state_sends(P, who, dest), GHOST_W + 1, tag=_TAG_X)
            halo = [self.owned]
            for s, buf in got.items():
                ids = buf[:, 0].astype(np.int64)
                _unpack_state(ids, P.x, P.v, P.q, P.w, np.ascontiguousarray(buf[:, 1:]))
                halo.append(ids)
            L = np.unique(np.concatenate(halo))
            # 3. candidate pairs among owned + halo (the serial search on the subset)
            li, lj = build_pairs(np.ascontiguousarray(P.x[L]), np.ascontiguousarray(P.r[L]),
                                 float(self.prm[P_SKIN]), float(self.prm[P_RMAX]))
            ci, cj = L[li], L[lj]
            keep = (self.is_owned[ci] | self.is_owned[cj]) != 0
            ci, cj = np.ascontiguousarray(ci[keep]), np.ascontiguousarray(cj[keep])
            # 4. tangential history: pairs this rank did not compute before get theirs from
            # the old owner of their first particle
            oi, oj, oT = C.i, C.j, C.T
            first = old_owner[oi] == me
            touch = first & np.any(oT != 0.0, axis=1)
            ti, tj, tT = oi[touch], oj[touch], oT[touch]
            no_i, no_j = self.owner[ti], self.owner[tj]
            oo_i, oo_j = old_owner[ti], old_owner[tj]
            sel_i = (no_i != oo_i) & (no_i != oo_j)
            sel_j = (no_j != oo_i) & (no_j != oo_j)
            blocks = {}
            for d in np.unique(np.concatenate([no_i[sel_i], no_j[sel_j]])):
                sel = np.nonzero((sel_i & (no_i == d)) | (sel_j & (no_j == d)))[0]
                buf = np.empty((len(sel), 5))
                buf[:, 0] = ti[sel]
                buf[:, 1] = tj[sel]
                buf[:, 2:5] = tT[sel]
                blocks[int(d)] = buf
            got = self._exchange(blocks, 5, tag=_TAG_X)
            self.timing["history_moved"] += sum(len(g) for g in got.values())
            if got:
                extra = np.concatenate(list(got.values()))
                ai = np.concatenate([oi, extra[:, 0].astype(np.int64)])
                aj = np.concatenate([oj, extra[:, 1].astype(np.int64)])
                aT = np.concatenate([oT, extra[:, 2:5]])
                o = np.lexsort((aj, ai))
                oi, oj, oT = (np.ascontiguousarray(ai[o]), np.ascontiguousarray(aj[o]),
                              np.ascontiguousarray(aT[o]))
            self.contacts = contacts_from_pairs(P.x.copy(), C.x_ref, ci, cj, oi, oj, oT, B,
                                                self.iprm[I_CONTACT_DELAY] != 0,
                                                self.istate[IS_JOIN])
        else:
            C.x_build[:, :] = P.x
        if rebuild and self.iprm[I_ROD_REBOND]:
            pick_rod_bonded(P.x, self.owned, W.rod_tagged, float(self.prm[P_ROD_BAND]),
                            W.rod_bonded)
        # 5. bonds, ghosts, send lists; the new ghosts get their current state
        self._set_lists()
        self._ghost_finish(self._ghost_start())

    # --- running --------------------------------------------------------------------------------
    def _set_threads(self) -> int:
        """threads > 0: that many per rank; 0: the node's cores shared by its ranks.
        Returns the count."""
        nmax = numba.config.NUMBA_NUM_THREADS
        if self.threads and self.threads > 0:
            n = min(int(self.threads), nmax)
        else:
            local = getattr(self, "_local_ranks", None)
            if local is None:
                MPI = _mpi()
                local = self.comm.Split_type(MPI.COMM_TYPE_SHARED).Get_size()
                self._local_ranks = local
            n = max(1, (os.cpu_count() or 1) // local)
            n = min(n, nmax)
            if len(self.particles.r) / self.nranks < SMALL_SYSTEM:
                n = 1
        numba.set_num_threads(n)
        return n

    def run(self, nsteps: int) -> None:
        """Advance nsteps time steps (collective), recording every `record_every` steps."""
        nthreads = self._set_threads()
        if not self._distributed:
            self._decompose()
        tm = self.timing
        nrec = 0
        rec = self._rec
        nb = len(self.bonds.i)
        clock = time.perf_counter
        # the local bonds the steps compute: the intact ones, compacted as bonds break
        act = intact_bonds(self.bonds, self.lbonds)
        nbond = len(act)
        failing, fails = removal_unknown(nbond)
        for s in range(int(nsteps)):
            k = self.step
            t0 = clock()
            # the serial step's three stages (silcsim.engine.stepper) over this rank's
            # particles, bonds and pairs, with the communication between them
            dyb, nbrk, nbond = step_start(k, self.bonds, self.contacts, self.walls,
                                          self.ball_state,
                                          self.prm, self.iprm, act, nbond, self.owner,
                                          self.rank, failing, fails)
            if self.istate[IS_REBUILD] or self.istate[IS_REFRESH]:
                t1 = clock()
                tm["compute"] += t1 - t0
                self._rebuild(k)
                act = intact_bonds(self.bonds, self.lbonds)
                nbond = len(act)
                t0 = clock()
                tm["rebuild"] += t0 - t1
                tm["rebuilds"] += 1
            record = k % self.record_every == 0
            if len(self._red_local) != len(self.owned) + 1:
                self._red_local = np.empty((len(self.owned) + 1, RED_W))
            nred, failing = step_forces(self.particles, self.bonds, self.contacts,
                                        self.walls, self.ball_state, self.prm, self.iprm,
                                        self.owned, act[:nbond], self.owner, self.rank,
                                        nbrk, record, s == nsteps - 1, nthreads,
                                        self._gather, self._plan, self._red_local, fails)
            red = self._red_local[:nred]
            t1 = clock()
            reqs = self._ghost_start()
            allred = self._allgather_reduction(red)
            self._ghost_finish(reqs)
            t2 = clock()
            status, nrec = step_end(k, allred, self.ball_state, self.prm, self.iprm,
                                    self.istate, self.walls, rec, nrec, self.record_every, dyb,
                                    nb)
            t3 = clock()
            tm["compute"] += (t1 - t0) + (t3 - t2)
            tm["comm"] += t2 - t1
            tm["steps"] += 1
            self.step += 1
            if nrec == rec.shape[0] or status == ST_BLOWUP:
                self._rec_chunks.append(rec[:nrec].copy())
                nrec = 0
            if status == ST_BLOWUP:
                raise SimulationError(
                    f"simulation blew up at step {self.step} (t = {self.time:.5g} ms): kinetic "
                    f"energy is not finite or exceeds the limit; lower run.dt_factor")
        if nrec:
            self._rec_chunks.append(rec[:nrec].copy())
        self._sync_breaks()

    # --- the full state ------------------------------------------------------------------------
    def gather(self) -> None:
        """Collective: the full state, in the serial layout, on every rank (the contact list
        becomes the serial one). The next `run` decomposes again."""
        if not self._distributed:
            return
        self._sync_breaks()
        P, B, C, W = self.particles, self.bonds, self.contacts, self.walls
        own = self.owned
        blk = np.concatenate([own[:, None].astype(np.float64), P.x[own], P.v[own], P.q[own],
                              P.w[own], P.F[own], P.M[own], C.x_build[own], C.x_ref[own],
                              W.rod_bonded[own, None].astype(np.float64)], axis=1)
        allp, _ = self._allgather_rows(blk)
        ids = allp[:, 0].astype(np.int64)
        xb = np.array(C.x_build, copy=True)
        xr = np.array(C.x_ref, copy=True)
        for arr, a, b in ((P.x, 1, 4), (P.v, 4, 7), (P.q, 7, 11), (P.w, 11, 14),
                          (P.F, 14, 17), (P.M, 17, 20), (xb, 20, 23), (xr, 23, 26)):
            arr[ids] = allp[:, a:b]
        W.rod_bonded[ids] = allp[:, 26].astype(np.uint8)
        lb = self.lbonds
        ob = lb[self.owner[B.i[lb]] == self.rank]
        blk = np.concatenate([ob[:, None].astype(np.float64), B.crit[ob, None],
                              B.energy[ob, None], B.bend[ob, None],
                              B.alive[ob, None].astype(np.float64), B.load[ob]], axis=1)
        allb, _ = self._allgather_rows(blk)
        bid = allb[:, 0].astype(np.int64)
        B.crit[bid] = allb[:, 1]
        B.energy[bid] = allb[:, 2]
        B.bend[bid] = allb[:, 3]
        B.alive[bid] = allb[:, 4].astype(np.uint8)    # BOND_FAILING marks pending removals
        B.load[bid] = allb[:, 5:5 + N_LOAD]
        op = np.nonzero(self.owner[C.i] == self.rank)[0]
        blk = np.concatenate([C.i[op, None].astype(np.float64), C.j[op, None].astype(np.float64),
                              C.bond[op, None].astype(np.float64), C.T[op], C.energy[op, None],
                              C.live[op, None].astype(np.float64), C.load[op]], axis=1)
        allc, _ = self._allgather_rows(blk)
        o = np.lexsort((allc[:, 1], allc[:, 0]))
        allc = allc[o]
        self.contacts = contact_list(len(P.r), allc[:, 0].astype(np.int64),
                                     allc[:, 1].astype(np.int64), allc[:, 2].astype(np.int64),
                                     allc[:, 3:6], allc[:, 6], allc[:, 8:8 + N_LOAD],
                                     allc[:, 7].astype(np.uint8), xb, xr, B.alive,
                                     self.iprm[I_CONTACT_DELAY])
        self._distributed = False

    def save_checkpoint(self, path) -> None:
        """Collective: the full state is gathered and rank 0 writes it (the serial format:
        a serial run can resume it and vice versa)."""
        self.gather()
        if self.is_root:
            super().save_checkpoint(path)
        self.comm.Barrier()

    def load_checkpoint(self, path) -> None:
        super().load_checkpoint(path)
        self._distributed = False
        self._sync_from = self.step

    def timing_summary(self) -> dict:
        """This rank's time split (s) and, over all ranks, the mean communication share."""
        t = dict(self.timing)
        tot = t["compute"] + t["comm"] + t["rebuild"]
        t["total"] = tot
        t["comm_share"] = t["comm"] / tot if tot > 0 else 0.0
        shares = self.comm.allgather(t["comm_share"])
        t["comm_share_mean"] = float(np.mean(shares))
        t["owned"] = int(len(self.owned)) if self._distributed else None
        return t
