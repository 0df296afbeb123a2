"""In-process A/B of whole engine steps on two source trees: the SILC test on the shared
specimen is run (by the installed silcsim) to a point, then the engines of both trees
advance copies of that same state by --steps steps, alternately, --rounds times, in one
process. A change of 1 % is visible this way, which the fresh-process alternation of
ab_trees.py (whole runs, ~10 % apart on this VM from one minute to the next) cannot show;
it also says whether the two trees compute the same bits.

    git worktree add /tmp/before <rev>
    python benchmarks/ab_steps.py --before /tmp/before --after . --at 0.3,0.9 --json

--at: points of the test as fractions of the time from first contact to the end (0.3:
before fracture, 0.9: fragments, contacts and list refreshes). Prints per point the
median ms per step of each tree, the before/after ratio (of the medians, and the median
of the per-round ratios) and whether the end states are identical; with --json one JSON
line at the end. Each tree is compiled into its own Numba cache (first run: minutes).
"""
from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def load_engine(tree: Path, folder: Path):
    """The stepper and state modules of tree's silcsim, imported as a package of its own
    (a copy under `folder` named after the tree's path; copied with its file times, so
    that Numba's cache of an unchanged tree is reused from run to run)."""
    src = tree / "silcsim"
    if not (src / "engine" / "stepper.py").is_file():
        raise SystemExit(f"ab_steps: {tree} has no silcsim/engine/stepper.py; give a source tree")
    name = "ab_" + hashlib.sha1(str(tree).encode()).hexdigest()[:10]
    shutil.rmtree(folder / name, ignore_errors=True)
    shutil.copytree(src, folder / name, ignore=shutil.ignore_patterns("__pycache__"))
    return (importlib.import_module(f"{name}.engine.stepper"),
            importlib.import_module(f"{name}.engine.state"))


def segment(engine, sim, nsteps: int, threads: int):
    """Advance a copy of sim's state nsteps steps with `engine`; (seconds, x, records)."""
    stepper, state = engine

    def copy(cls, tup):
        # a tree whose layout is a prefix of the state's (fields and parameters appended
        # since) gets that prefix: the trailing ones are what it does not know
        n = len(cls._fields)
        if list(cls._fields) != list(tup._fields[:n]):
            raise SystemExit(f"ab_steps: the trees' {cls.__name__} fields differ; "
                             "this A/B needs the same state layout (or a prefix of it)")
        return cls(*[a.copy() for a in tup[:n]])

    P = copy(state.Particles, sim.particles)
    B = copy(state.Bonds, sim.bonds)
    C = copy(state.Contacts, sim.contacts)
    W = copy(state.Walls, sim.walls)
    rec = np.zeros((nsteps + 1, sim._rec.shape[1]))
    bond_ids = stepper.intact_bonds(B, sim._all_bonds.copy())
    t0 = time.perf_counter()
    _, _, nrec, _ = stepper.advance(P, B, C, W, sim.ball_state.copy(), sim.prm.copy(),
                                    sim.iprm.copy(), sim.istate.copy(), sim.step, nsteps, rec,
                                    sim.record_every, 0, sim._part_ids, bond_ids, sim._owner,
                                    np.zeros_like(sim._red), threads, sim._gather.copy(),
                                    sim._plan.copy())
    return time.perf_counter() - t0, P.x.copy(), rec[:nrec].copy()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--before", type=Path, required=True)
    ap.add_argument("--after", type=Path, default=Path("."))
    ap.add_argument("--at", default="0.3,0.9",
                    help="fractions of the test from first contact to the end")
    ap.add_argument("--steps", type=int, default=400, help="steps per timed segment")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    import numba
    from bench_silc import GEO, silcsim_config

    from silcsim.experiments.silc import _end_step, build_silc

    cfg = silcsim_config(GEO, 0.16, 0.64, "fixed", a.threads)
    sim, _, info = build_silc(cfg)
    end = _end_step(cfg, info)
    points = sorted(float(f) for f in a.at.split(","))
    folder = Path(tempfile.gettempdir()) / "silcsim-ab-steps"
    folder.mkdir(exist_ok=True)
    sys.path.insert(0, str(folder))
    engines = {"before": load_engine(a.before.resolve(), folder),
               "after": load_engine(a.after.resolve(), folder)}
    results = []
    for f in points:
        at = int(info["contact_step"] + f * (end - info["contact_step"]))
        if at > sim.step:
            sim.run(at - sim.step)
        numba.set_num_threads(a.threads)
        for e in engines.values():          # compile and warm up
            segment(e, sim, min(a.steps, 20), a.threads)
        ends = {k: segment(e, sim, a.steps, a.threads)[1:] for k, e in engines.items()}
        times = {k: [] for k in engines}
        for r in range(a.rounds):
            for k in (("before", "after") if r % 2 == 0 else ("after", "before")):
                times[k].append(segment(engines[k], sim, a.steps, a.threads)[0])
        ms = {k: 1e3 * statistics.median(v) / a.steps for k, v in times.items()}
        row = dict(at_fraction=f, step=int(sim.step), steps=a.steps, rounds=a.rounds,
                   threads=a.threads, before_ms_per_step=round(ms["before"], 4),
                   after_ms_per_step=round(ms["after"], 4),
                   ratio=round(ms["before"] / ms["after"], 4),
                   ratio_of_pairs=round(statistics.median(
                       b / t for b, t in zip(times["before"], times["after"])), 4),
                   same_bits=bool(np.array_equal(ends["before"][0], ends["after"][0])
                                  and np.array_equal(ends["before"][1],
                                                     ends["after"][1])))
        results.append(row)
        print(f"step {row['step']} ({f:g} of the test): before {ms['before']:.4f} ms, "
              f"after {ms['after']:.4f} ms per step, ratio {row['ratio']:.4f} "
              f"(pairs {row['ratio_of_pairs']:.4f}), same bits: {row['same_bits']}",
              flush=True)
    if a.json:
        print(json.dumps(dict(before=str(a.before), after=str(a.after), points=results)))


if __name__ == "__main__":
    main()
