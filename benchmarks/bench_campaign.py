"""Campaign overhead: what `silcsim run` adds to the jobs' own run time.

A campaign of N short jobs (default 100: the demo cylinder, ~550 spheres, with
distinct seeds) is expanded and run through the real runner (process pool, manifest,
markers, logs) in a fresh folder. The jobs' own time is the time spent inside run_job,
summed over jobs (measured in the workers); the overhead is everything else:

    overhead = workers x wall time of the whole campaign - sum of run_job times

i.e. expansion and validation, the manifest, starting the worker processes (imports),
handing out jobs, the per-job bookkeeping (markers, log redirection, results checks) and,
with several workers, cores left idle at the end. With --workers 1 it is simply wall time
minus job time. The time spent importing numpy/pandas/numba/the engine before the first
job (once, in the runner's forkserver on Linux; in every spawned worker elsewhere) is
shown separately: any way of running the jobs, even a bare loop calling run_job, pays it
once.

    python benchmarks/bench_campaign.py                       # 100 demo jobs, 1 worker
    python benchmarks/bench_campaign.py --workers 2 --json
    python benchmarks/bench_campaign.py --set run.stop=fixed --set "run.duration=0.03 ms"
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEMO = HERE.parent / "configs" / "demo.yaml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=100, help="number of jobs (default 100)")
    ap.add_argument("--workers", type=int, default=1, help="parallel jobs (default 1)")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE", help="override for every job")
    ap.add_argument("--keep", action="store_true", help="keep the results folder")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)

    from silcsim.campaign import expand, load_campaign
    from silcsim.campaign.local import run_campaign

    work = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    camp_file = work / "bench.yaml"
    camp_file.write_text(json.dumps({          # JSON is YAML
        "name": "bench", "base": str(DEMO), "grid": {"specimen.seed": list(range(a.jobs))},
        "output": str(work / "results")}))

    t0 = time.perf_counter()
    camp = load_campaign(camp_file, overrides=a.overrides)
    jobs = expand(camp)
    t_expand = time.perf_counter() - t0
    t1 = time.perf_counter()
    rep = run_campaign(camp, jobs, workers=a.workers, progress=False,
                       stream=open("/dev/null", "w"))
    t_run = time.perf_counter() - t1
    wall = time.perf_counter() - t0
    done = len(list((camp.output / "jobs").glob("*/summary.parquet")))
    per_job_bookkeeping = rep.job_seconds - rep.run_seconds
    overhead = a.workers * wall - rep.run_seconds
    # importing numpy/numba/the engine (forkserver or each spawned worker): a bare loop of
    # run_job calls in one process pays it once too, so it is shown apart
    imports = sum(rep.worker_imports.values())
    campaign_only = overhead - imports
    out = {
        "jobs": len(jobs), "done": done, "failed": len(rep.failed), "workers": a.workers,
        "wall_s": round(wall, 3), "expand_s": round(t_expand, 4),
        "runner_s": round(t_run, 3),
        "sum_run_job_s": round(rep.run_seconds, 3),
        "mean_job_s": round(rep.run_seconds / max(len(jobs), 1), 3),
        "worker_bookkeeping_s": round(per_job_bookkeeping, 3),
        "overhead_s": round(overhead, 3),
        "overhead_pct": round(100.0 * overhead / max(rep.run_seconds, 1e-9), 2),
        "worker_engine_import_s": round(imports, 3),
        "overhead_without_engine_import_s": round(campaign_only, 3),
        "overhead_without_engine_import_pct": round(
            100.0 * campaign_only / max(rep.run_seconds, 1e-9), 2),
        "overrides": a.overrides,
    }
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{out['jobs']} jobs ({done} done, {out['failed']} failed), "
              f"{a.workers} worker(s)")
        print(f"  wall time              {wall:9.2f} s")
        print(f"  sum of run_job times   {rep.run_seconds:9.2f} s "
              f"(mean {out['mean_job_s']:.2f} s per job)")
        print(f"  expansion              {t_expand:9.3f} s")
        print(f"  bookkeeping in workers {per_job_bookkeeping:9.3f} s")
        print(f"  overhead               {overhead:9.2f} s = {out['overhead_pct']:.2f} % "
              f"of the jobs' run time")
        print(f"    of which importing the engine {imports:.2f} s; without it "
              f"{campaign_only:.2f} s = {out['overhead_without_engine_import_pct']:.2f} %")
    if not a.keep:
        shutil.rmtree(work, ignore_errors=True)
    else:
        print(f"results kept in {work}", file=sys.stderr)
    return 0 if done == len(jobs) else 1


if __name__ == "__main__":
    sys.exit(main())
