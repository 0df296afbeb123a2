"""Side-by-side A/B of one benchmark on two source trees (the code before a change and
after it), alternating runs in fresh processes so that the machine's drift hits both alike.

    git worktree add /tmp/before <rev>
    python benchmarks/ab_trees.py --before /tmp/before --after . --rounds 4 -- \\
        bench_engine.py --particles 40000 --steps 300 --threads 1

Each tree runs its own copy of the benchmark script (benchmarks/<script>; with
--same-script the after tree's copy on both) with its own Numba cache; prints per-round
values of --key, the medians and best runs, and the
after/before ratios as JSON (last line).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path


def run_once(tree: Path, script: Path, args: list, key: str) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree),
               NUMBA_CACHE_DIR=str(Path("/tmp") / f"ab-numba-{abs(hash(str(tree)))}"))
    out = subprocess.run([sys.executable, str(script), *args, "--json"],
                         env=env, capture_output=True, text=True, check=True, cwd=str(tree))
    return float(json.loads(out.stdout.strip().splitlines()[-1])[key])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--before", type=Path, required=True)
    ap.add_argument("--after", type=Path, default=Path("."))
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--key", default="particle_steps_per_s")
    ap.add_argument("--same-script", action="store_true",
                    help="run the after tree's benchmark script on both (the same workload "
                         "when the script changed since the before tree)")
    ap.add_argument("bench", nargs=argparse.REMAINDER)
    a = ap.parse_args(argv)
    bench = [b for b in a.bench if b != "--"]
    script, args = bench[0], bench[1:]
    trees = {"before": a.before.resolve(), "after": a.after.resolve()}
    scripts = {n: (trees["after"] if a.same_script else t) / "benchmarks" / script
               for n, t in trees.items()}
    for n, t in trees.items():     # compile once per tree, untimed
        run_once(t, scripts[n], args, a.key)
    got = {"before": [], "after": []}
    for k in range(a.rounds):
        for name in (("before", "after") if k % 2 == 0 else ("after", "before")):
            got[name].append(run_once(trees[name], scripts[name], args, a.key))
        print(f"round {k + 1}: before {got['before'][-1]:.4g}  after {got['after'][-1]:.4g}",
              file=sys.stderr)
    med = {n: statistics.median(v) for n, v in got.items()}
    best = {n: max(v) for n, v in got.items()}
    print(json.dumps(dict(script=script, args=args, key=a.key, runs=got, median=med, best=best,
                          ratio_median=med["after"] / med["before"],
                          ratio_best=best["after"] / best["before"])))


if __name__ == "__main__":
    main()
