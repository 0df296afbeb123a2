"""Where a step's time goes: each stage of the step timed on its own, on the bench
specimen of bench_engine.py (the same state, repeated calls, medians in ms per step).

    python benchmarks/profile_step.py --particles 40000 --threads 1 --json

Stages: bond removal, bonds (bond_forces), contacts (contact_forces), particles
(integrate_particles: gather + rod/ball + integrate + sums), the reduction (step_end),
one neighbour rebuild, and the whole step for comparison.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from bench_engine import DEFAULT_GEO, build


def _median_ms(fn, reps):
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def profile(sim, reps):
    import numba

    from silcsim.engine.bonds import BOND_LANES, bond_forces, plan_parts
    from silcsim.engine.contacts import contact_chunks, contact_forces
    from silcsim.engine.state import (
        I_CONTACT_DELAY,
        IS_GAP,
        IS_JOIN,
        IS_NREBUILD,
        IS_NREFRESH,
        P_CNU,
        P_CY,
        P_DT,
        P_MU_D,
        P_MU_S,
        P_RMAX,
        P_SKIN,
        PARTICLE_CHUNK,
    )
    from silcsim.engine.stepper import (
        integrate_particles,
        rebuild_contacts,
        refresh_contacts,
        remove_failed_bonds,
    )

    P, B, C, W = sim.particles, sim.bonds, sim.contacts, sim.walls
    prm, iprm = sim.prm, sim.iprm
    ids, bids, owner = sim._part_ids, sim._bond_ids, sim._owner
    nb = len(bids)
    epart = np.zeros((max(1, (nb + BOND_LANES - 1) // BOND_LANES), 3))
    cpart = np.zeros((contact_chunks(len(C.ptr) - 1), 2))
    nch = max(1, (len(ids) + PARTICLE_CHUNK - 1) // PARTICLE_CHUNK)
    part = np.zeros((nch, 5))
    wcount = np.zeros(nch, dtype=np.int64)
    out = np.zeros((len(ids) + 2, sim._red.shape[2]))
    # copies: the timed stages must not move the state
    x = P.x.copy()

    # as step_forces: one part of the bonds per thread, each adding its loads to P.F,
    # P.M directly but for the particles where two parts meet (gathered from the rows)
    nparts = numba.get_num_threads()
    gather = np.zeros(len(P.r), dtype=np.uint8)
    bounds = plan_parts(bids, nparts, B.ptr, B.idx, gather, np.zeros(0, dtype=np.int64))
    print(f"particles gathering rows: {int(gather.sum())} of {len(P.r)}", file=sys.stderr)

    def bonds(record=False):
        P.F[:] = 0.0
        P.M[:] = 0.0
        bond_forces(bids, P.x, P.q, P.r, B.i, B.j, B.D, B.mat, B.mat_prm, B.alive, B.load,
                    B.crit, B.energy, B.bend, record, record, owner, 0, epart, bounds,
                    gather, P.F, P.M)

    T = C.T.copy()    # the timed calls update their own copy of the springs

    def contacts():
        contact_forces(P.x, P.v, P.w, P.r, C.j, C.ptr, C.idx, C.side, T, prm[P_CY],
                       prm[P_CNU], prm[P_MU_S], prm[P_MU_D], prm[P_DT], C.load, C.live,
                       C.energy, owner, 0, cpart)

    def particles():
        saved = (P.x.copy(), P.v.copy(), P.q.copy(), P.w.copy())
        t0 = time.perf_counter()
        integrate_particles(ids, P, B, C, W, sim.ball_state, prm, iprm, part, wcount, out,
                            True, gather)
        dt = time.perf_counter() - t0
        for a, s in zip((P.x, P.v, P.q, P.w), saved):
            a[:] = s
        return dt

    def removal():
        remove_failed_bonds(sim.step, B, bids, owner, 0)

    delay = iprm[I_CONTACT_DELAY] != 0
    join = sim.istate[IS_JOIN]
    gap = sim.istate[IS_GAP] * prm[P_DT]

    def rebuild():
        rebuild_contacts(P.x, P.r, prm[P_SKIN], prm[P_RMAX], B, C, delay, join)

    def refresh():
        refresh_contacts(P.x, P.v, P.r, prm[P_SKIN], prm[P_RMAX], gap, B, C, delay, join,
                         False)

    for f in (bonds, contacts, particles, removal, rebuild, refresh):
        f()
    res = dict(bonds_ms=_median_ms(bonds, reps),
               bonds_recorded_ms=_median_ms(lambda: bonds(True), reps),
               contacts_ms=_median_ms(contacts, reps),
               particles_ms=1e3 * float(np.median([particles() for _ in range(reps)])),
               bond_removal_ms=_median_ms(removal, reps),
               rebuild_ms=_median_ms(rebuild, max(3, reps // 10)),
               refresh_ms=_median_ms(refresh, max(3, reps // 10)))
    assert np.array_equal(x, P.x)
    t0 = time.perf_counter()
    sim.run(reps)
    res["whole_step_ms"] = 1e3 * (time.perf_counter() - t0) / reps
    res["rebuilds_in_whole"] = int(sim.istate[IS_NREBUILD])
    res["refreshes_in_whole"] = int(sim.istate[IS_NREFRESH])
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--particles", type=int, default=40000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    import numba

    sim = build(a.particles, DEFAULT_GEO, a.threads)
    sim._set_threads()
    numba.set_num_threads(a.threads)
    sim.run(20)
    res = dict(particles=len(sim.particles.r), bonds=sim.n_bonds,
               pairs=int(len(sim.contacts.i)), threads=a.threads, **profile(sim, a.reps))
    print(json.dumps(res) if a.json else "\n".join(f"{k:20s} {v}" for k, v in res.items()))


if __name__ == "__main__":
    main()
