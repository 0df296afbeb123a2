"""Strong scaling of the MPI domain decomposition (silcsim.engine.mpi).

The specimen of benchmarks/bench_engine.py: the ESyS-packed 10 mm cylinder (5,126
spheres) tiled to ~40,000 spheres on the rod, contacts on, a kinematic ball pressing into
the middle. Each rank count is run as its own `mpiexec -n R` job (this script relaunches
itself); every rank uses `--threads` Numba threads (default 1, so R ranks use R cores).
Reported: particle-steps/s, the speed-up over the serial engine (the fused
`Simulation.run` on one process), and each rank's time split: compute (its kernels),
communication (ghost exchange + the per-step reductions, including waiting for the
slowest rank) and neighbour rebuilds (with migration and halo exchange).

    python benchmarks/bench_mpi.py --particles 40000 --ranks 1,2 --steps 500
    python benchmarks/bench_mpi.py --json             # one JSON object, last line

Run it on an otherwise idle machine (check `uptime`): the ranks synchronise every step, so
other processes competing for the cores slow the MPI runs far more than a serial one.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_GEO = HERE.parent / "tests" / "data" / "esys" / "silc_r064.geo"


def _mpiexec() -> str:
    here = Path(sys.executable).parent / "mpiexec"
    return os.environ.get("SILCSIM_MPIEXEC") or (str(here) if here.exists() else "mpiexec")


def worker(a) -> None:
    """One measurement (under mpiexec for ranks > 1)."""
    import numba

    sys.path.insert(0, str(HERE))
    from bench_engine import build

    from silcsim.engine.mpi import ParallelSimulation, world

    comm = world()
    sim = build(a.particles, a.geo, a.threads)
    if comm is not None:
        sim = ParallelSimulation.from_simulation(sim, comm, a.axes)
    elif a.mode == "mpi1":
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
        sim = ParallelSimulation.from_simulation(sim, comm, a.axes)
    sim.run(a.warmup)
    if comm is not None:
        for k in ("compute", "comm", "rebuild"):
            sim.timing[k] = 0.0
        sim.timing.update(steps=0, rebuilds=0)
        comm.Barrier()
    t0 = time.perf_counter()
    sim.run(a.steps)
    wall = time.perf_counter() - t0
    n = len(sim.particles.r)
    out = dict(mode=a.mode, ranks=1 if comm is None else comm.Get_size(), particles=n,
               bonds=sim.n_bonds, steps=a.steps, threads_per_rank=numba.get_num_threads(),
               wall_s=wall, particle_steps_per_s=n * a.steps / wall, ms_per_step=1e3 * wall
               / a.steps, broken_bonds=sim.n_broken)
    if comm is not None:
        wall = comm.allreduce(wall, op=_max_op())
        out.update(wall_s=wall, particle_steps_per_s=n * a.steps / wall,
                   ms_per_step=1e3 * wall / a.steps)
        t = sim.timing_summary()
        per_rank = comm.gather(dict(owned=int(len(sim.owned)), ghosts=int(sim.n_ghosts),
                                    local_bonds=int(len(sim.lbonds)),
                                    local_pairs=int(len(sim.contacts.i)),
                                    compute_ms=1e3 * t["compute"] / a.steps,
                                    comm_ms=1e3 * t["comm"] / a.steps,
                                    rebuild_ms=1e3 * t["rebuild"] / a.steps,
                                    rebuilds=t["rebuilds"], comm_share=t["comm_share"]))
        out.update(comm_share=t["comm_share_mean"], per_rank=per_rank, axes=a.axes)
        if comm.Get_rank() != 0:
            return
    print("RESULT " + json.dumps(out), flush=True)


def _max_op():
    from mpi4py import MPI
    return MPI.MAX


def _spin(seconds: float, q=None) -> float:
    """Loop iterations per second of a pure-Python busy loop."""
    t0 = time.perf_counter()
    n = 0
    while time.perf_counter() - t0 < seconds:
        for _ in range(10000):
            n += 1
    rate = n / (time.perf_counter() - t0)
    if q is not None:
        q.put(rate)
    return rate


def cpu_capacity(seconds: float = 1.0) -> float:
    """How many cores two busy processes get together, relative to one alone (2.0 on an
    idle two-core machine): a check that the machine was quiet enough to measure on."""
    import multiprocessing as mp

    solo = _spin(seconds)
    q = mp.Queue()
    ps = [mp.Process(target=_spin, args=(seconds, q)) for _ in range(2)]
    for p in ps:
        p.start()
    rates = [q.get() for _ in ps]
    for p in ps:
        p.join()
    return sum(rates) / solo


def launch(a, mode: str, ranks: int) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--mode", mode,
           "--particles", str(a.particles), "--steps", str(a.steps), "--warmup",
           str(a.warmup), "--threads", str(a.threads), "--geo", str(a.geo), "--axes", a.axes]
    env = dict(os.environ)
    if mode != "serial":
        cmd = [_mpiexec(), "-n", str(ranks)] + cmd
    else:
        env["SILCSIM_MPI"] = "0"
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        sys.exit(f"error: {' '.join(cmd)} failed:\n{res.stdout}\n{res.stderr}")
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def _timed(f, *args, reps=3):
    f(*args)
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        f(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def model(a) -> dict:
    """Scaling estimate for a specimen file, from per-step costs measured on this machine.

    Measures (one thread) the cost of the three kernels of a step over the whole specimen
    (bonds, candidate pairs, particle update) and of a neighbour rebuild; then, for each
    rank count and decomposition, computes exactly what every rank would own and compute
    (the decomposition's own code: quantile cuts, local bonds and pairs, ghosts, halo)
    and models the step time as the slowest rank's kernels + a fixed per-step overhead
    (measured) + communication (latency alpha per message/collective stage, bandwidth
    beta)."""
    import numba
    import numpy as np

    sys.path.insert(0, str(HERE))
    from silcsim.engine import Ball, Material, Rod, Simulation
    from silcsim.engine.bonds import BOND_LANES, bond_forces, part_bounds
    from silcsim.engine.contacts import contact_chunks, contact_forces
    from silcsim.engine.mpi import GHOST_W, RED_W, _box_of, _halo_targets, grid_counts
    from silcsim.engine.neighbours import build_pairs
    from silcsim.engine.state import PARTICLE_CHUNK
    from silcsim.engine.stepper import integrate_particles
    from silcsim.specimen import load_specimen

    numba.set_num_threads(1)
    spec = load_specimen(a.model)
    x, r, bonds = spec.positions, spec.radii, spec.bonds
    n = len(r)
    Y = 3350.0
    rmax = float(r.max())
    top = float(np.max(x[:, 1] + r))
    sim = Simulation(x, r, density=1.6e-3, bonds=bonds,
                     materials=[Material(youngs_modulus=Y, cohesion=37.2)],
                     rod=Rod(stiffness=0.1 * Y, bond_distance=2.5 * rmax),
                     ball=Ball(radius=25.4, centre=(0.0, top + 25.4, 0.0), stiffness=4 * Y,
                               speed=1.4, ramp_steps=0), threads=1)
    sim.run(3)
    P, B, C, W = sim.particles, sim.bonds, sim.contacts, sim.walls
    skin = sim.skin
    own = sim._owner
    ep = np.zeros((len(B.i) // BOND_LANES + 1, 3))
    # one rank, one thread: every bond adds its loads to the particles directly
    gather = np.zeros(n, dtype=np.uint8)
    t_b = _timed(bond_forces, sim._bond_ids, P.x, P.q, P.r, B.i, B.j, B.D, B.mat, B.mat_prm,
                 B.alive, B.load, B.crit, B.energy, B.bend, True, True, own, 0, ep,
                 part_bounds(len(sim._bond_ids), 1), gather, P.F, P.M)
    T = C.T.copy()
    cp = np.zeros((contact_chunks(n), 2))
    t_c = _timed(contact_forces, P.x, P.v, P.w, P.r, C.j, C.ptr, C.idx, C.side, T, Y,
                 0.25, 0.6, 0.6, sim.dt, C.load, C.live.copy(), C.energy, own, 0, cp)
    saved = [arr.copy() for arr in (P.x, P.v, P.q, P.w)]
    nch = n // PARTICLE_CHUNK + 1
    t_p = _timed(integrate_particles, sim._part_ids, P, B, C, W, sim.ball_state.copy(),
                 sim.prm, sim.iprm, np.zeros((nch, 5)), np.zeros(nch, dtype=np.int64),
                 sim._red[0, 1:], True, gather)
    for arr, keep in zip((P.x, P.v, P.q, P.w), saved):
        arr[:] = keep
    t_rb = _timed(build_pairs, P.x, P.r, skin, rmax, reps=2)
    t_serial = min(_timed(sim.run, 10, reps=4) / 10 for _ in range(2))
    ci, cj = C.i, C.j
    nb, nc = len(B.i), len(ci)
    c_b, c_c, c_p, c_rb = t_b / nb, t_c / nc, t_p / n, t_rb / n
    rows_total = int(np.sum(W.rod_bonded)) + 200   # wall/ball rows of the reduction
    h = 2.0 * rmax + skin
    alpha, beta, t_fix = a.alpha * 1e-6, a.beta * 1e9, a.fixed * 1e-6
    out = dict(specimen=str(a.model), particles=n, bonds=nb, pairs=nc,
               serial_ms_per_step=1e3 * t_serial, bond_us=1e6 * c_b, pair_us=1e6 * c_c,
               particle_us=1e6 * c_p, rebuild_us_per_particle=1e6 * c_rb,
               rebuild_every=a.rebuild_every, alpha_us=a.alpha, beta_GBs=a.beta,
               fixed_us=a.fixed, cases=[])
    t1 = c_b * nb + c_c * nc + c_p * n + c_rb * n / a.rebuild_every
    out["serial_model_ms_per_step"] = 1e3 * t1
    # what the three kernels leave out (reductions, records, bond removal): spread over the
    # kernels in proportion, so that the model reproduces the measured serial step
    cal = max(1.0, t_serial / t1)
    c_b, c_c, c_p, c_rb = c_b * cal, c_c * cal, c_p * cal, c_rb * cal
    t1 *= cal
    out["calibration"] = cal
    for R in [int(v) for v in a.model_ranks.split(",")]:
        for axes in a.model_axes.split(","):
            ax = np.array(["xyz".index(c) for c in axes], dtype=np.int64)
            ext = [float(np.ptp(x[:, k])) for k in ax]
            counts = np.array(grid_counts(R, ext), dtype=np.int64)
            cuts, cptr = [], [0]
            for k, c in zip(ax, counts):
                cuts.append(np.quantile(x[:, k], np.arange(1, c) / c))
                cptr.append(cptr[-1] + c - 1)
            cuts = np.concatenate(cuts) if cuts else np.zeros(0)
            cptr = np.array(cptr, dtype=np.int64)
            owner = _box_of(x, np.arange(n), ax, cuts, cptr, counts)
            dest, who = _halo_targets(x, np.arange(n), ax, cuts, cptr, counts, h, -1)
            halo = np.bincount(dest[owner[who] != dest], minlength=R)
            steps, ghosts_max, nbr_max = [], 0, 0
            lb_tot, lc_tot = 0, 0
            for rk in range(R):
                mb = (owner[B.i] == rk) | (owner[B.j] == rk)
                mc = (owner[ci] == rk) | (owner[cj] == rk)
                g = np.unique(np.concatenate([B.i[mb], B.j[mb], ci[mc], cj[mc]]))
                g = g[owner[g] != rk]
                o = int(np.sum(owner == rk))
                nbrs = len(np.unique(owner[g]))
                lb, lc = int(mb.sum()), int(mc.sum())
                lb_tot += lb
                lc_tot += lc
                ghosts_max = max(ghosts_max, len(g))
                nbr_max = max(nbr_max, nbrs)
                comp = c_b * lb + c_c * lc + c_p * o + c_rb * (o + halo[rk]) / a.rebuild_every
                ghost_comm = 2 * nbrs * alpha + 2 * len(g) * GHOST_W * 8 / beta
                steps.append((comp, ghost_comm))
            comp_max = max(c for c, _ in steps)
            ghost_max = max(g for _, g in steps)
            coll = alpha * max(1, int(np.ceil(np.log2(R)))) + rows_total * RED_W * 8 / beta
            t_step = comp_max + t_fix + ghost_max + coll
            out["cases"].append(dict(
                ranks=R, axes=axes, boxes=counts.tolist(), owned_max=int(np.bincount(
                    owner, minlength=R).max()), ghosts_max=ghosts_max, neighbours_max=nbr_max,
                duplicated_bonds=lb_tot / nb - 1.0, duplicated_pairs=lc_tot / nc - 1.0,
                compute_ms=1e3 * comp_max, comm_ms=1e3 * (ghost_max + coll),
                fixed_ms=1e3 * t_fix, ms_per_step=1e3 * t_step, speedup=t1 / t_step,
                efficiency=t1 / t_step / R, comm_share=(ghost_max + coll + t_fix) / t_step))
    return out


def print_model(m):
    print(f"{m['particles']} particles, {m['bonds']} bonds, {m['pairs']} candidate pairs; "
          f"serial {m['serial_ms_per_step']:.1f} ms/step measured "
          f"({m['serial_model_ms_per_step']:.1f} modelled): bond {m['bond_us']:.3f} us, "
          f"pair {m['pair_us']:.4f} us, particle {m['particle_us']:.3f} us, rebuild "
          f"{m['rebuild_us_per_particle']:.3f} us/particle every {m['rebuild_every']} steps")
    print(f"communication: alpha {m['alpha_us']} us, beta {m['beta_GBs']} GB/s; fixed "
          f"per-step overhead {m['fixed_us']} us")
    print(f"{'ranks':>5s} {'axes':>4s} {'boxes':>9s} {'owned':>7s} {'ghosts':>7s} "
          f"{'dup bonds':>9s} {'ms/step':>8s} {'comm ms':>8s} {'speed-up':>8s} "
          f"{'effic.':>6s}")
    for c in m["cases"]:
        print(f"{c['ranks']:5d} {c['axes']:>4s} {'x'.join(map(str, c['boxes'])):>9s} "
              f"{c['owned_max']:7d} {c['ghosts_max']:7d} {100 * c['duplicated_bonds']:8.1f}% "
              f"{c['ms_per_step']:8.2f} {c['comm_ms']:8.3f} {c['speedup']:8.1f} "
              f"{100 * c['efficiency']:5.0f}%")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--particles", type=int, default=40000)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--warmup", type=int, default=30)
    ap.add_argument("--threads", type=int, default=1, help="Numba threads per rank")
    ap.add_argument("--ranks", default="1,2", help="rank counts to run, e.g. 1,2,4")
    ap.add_argument("--axes", default="x", help="decomposition axes (run.decomposition_axis)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run the cases this many times (interleaved), keep each one's best")
    ap.add_argument("--geo", type=Path, default=DEFAULT_GEO)
    ap.add_argument("--json", action="store_true", help="print one JSON object (last line)")
    ap.add_argument("--model", type=Path, default=None, metavar="SPECIMEN",
                    help="no MPI run: estimate the scaling of this specimen (.npz/.geo)")
    ap.add_argument("--model-ranks", default="8,16,32")
    ap.add_argument("--model-axes", default="x,xz,xyz")
    ap.add_argument("--alpha", type=float, default=5.0, help="model: latency, us")
    ap.add_argument("--beta", type=float, default=5.0, help="model: bandwidth, GB/s")
    ap.add_argument("--fixed", type=float, default=150.0,
                    help="model: fixed per-step overhead of the MPI step loop, us")
    ap.add_argument("--rebuild-every", type=int, default=500,
                    help="model: steps between neighbour rebuilds")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="serial", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if not a.geo.exists():
        sys.exit(f"error: --geo {a.geo} not found")
    if a.worker:
        worker(a)
        return
    if a.model is not None:
        m = model(a)
        print(json.dumps(m)) if a.json else print_model(m)
        return
    load0 = os.getloadavg()[0]
    cap0 = cpu_capacity()
    cases = []
    for r in [int(x) for x in a.ranks.split(",")]:
        cases += [("serial", 1), ("mpi1", 1)] if r == 1 else [("mpi", r)]
    best = {}
    for _ in range(a.repeat):          # interleaved, so that a busy spell hits all alike
        for case in cases:
            res = launch(a, *case)
            if case not in best or res["particle_steps_per_s"] > \
                    best[case]["particle_steps_per_s"]:
                best[case] = res
    runs = [best[c] for c in cases]
    base = runs[0]["particle_steps_per_s"]
    for res in runs:
        res["speedup_vs_serial"] = res["particle_steps_per_s"] / base
    out = dict(runs=runs, load_average_before=load0, load_average_after=os.getloadavg()[0],
               cpu_capacity_before=cap0, cpu_capacity_after=cpu_capacity(),
               cpu_count=os.cpu_count())
    if a.json:
        print(json.dumps(out))
        return
    print(f"{runs[0]['particles']} particles, {a.steps} steps, {a.threads} thread(s) per "
          f"rank; load average {load0:.2f} before, {out['load_average_after']:.2f} after; "
          f"two busy processes got {cap0:.2f} / {out['cpu_capacity_after']:.2f} cores "
          f"(before / after; 2.00 = idle)")
    print(f"{'run':>14s} {'ranks':>5s} {'ms/step':>8s} {'particle-steps/s':>17s} "
          f"{'speed-up':>8s} {'comm share':>10s}")
    for res in runs:
        name = {"serial": "serial engine", "mpi1": "MPI code, 1", "mpi": "MPI"}[res["mode"]]
        share = f"{100 * res['comm_share']:.1f} %" if "comm_share" in res else "-"
        print(f"{name:>14s} {res['ranks']:5d} {res['ms_per_step']:8.2f} "
              f"{res['particle_steps_per_s']:17.4g} {res['speedup_vs_serial']:8.2f} "
              f"{share:>10s}")
        for k, pr in enumerate(res.get("per_rank") or []):
            print(f"{'':>14s} rank {k}: owned {pr['owned']}, ghosts {pr['ghosts']}, "
                  f"compute {pr['compute_ms']:.2f} ms, comm {pr['comm_ms']:.2f} ms, "
                  f"rebuild {pr['rebuild_ms']:.2f} ms per step ({pr['rebuilds']} rebuilds)")


if __name__ == "__main__":
    main()
