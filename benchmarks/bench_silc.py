"""The whole SILC test, end to end: silcsim, and with --esys ESyS-Particle on the same
specimen with the same parameters, in the same run (speed ratios are only meaningful
side by side on one machine).

    python benchmarks/bench_silc.py --json                  # silcsim only
    python benchmarks/bench_silc.py --esys --json           # + ESyS-Particle, the ratio
    python benchmarks/bench_silc.py --resolution 0.032 --esys --esys-steps 2000 --json
                                            # thesis resolution, ESyS timed on 2,000 steps

The specimen is the ESyS-packed 10 mm cylinder carried in tests/data/esys (5,126 spheres,
Rmax 0.64 mm) with configs/esys-reference.yaml (ESyS's rod behaviour, kinematic ball,
0.35 ms after contact), or with --resolution a silcsim-packed cylinder at that Rmax/L,
written as .geo for ESyS. silcsim times `run_job` (specimen set-up, the run, the analysis
and the output files) after a warm-up that compiles the kernels; ESyS times its whole
process (`mpirun -np 2 esysparticle`: the master and one worker, its fastest set-up on 2
cores), every step from the ball's release, as the thesis's scripts do. silcsim skips
the ball's free flight, which is part of the ratio (reported separately).
ESyS-Particle: apt-get install -y esys-particle.

silcsim's OpenMP workers spin briefly between a step's parallel regions, then sleep
(GOMP_SPINCOUNT 2000, silcsim/__init__.py, unless OMP_WAIT_POLICY or GOMP_SPINCOUNT is
set). Not OMP_WAIT_POLICY=ACTIVE here: its workers go on spinning for minutes after
silcsim's run, beside the ESyS run that follows. The JSON says which policy ran.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
GEO = ROOT / "tests" / "data" / "esys" / "silc_r064.geo"
CONFIG = ROOT / "configs" / "esys-reference.yaml"
ESYS_SCRIPT = HERE / "esys_silc" / "esys_silc_sim.py"
MPIRUN = "/usr/bin/mpirun"      # Open MPI: the MPI ESyS is built against
ESYS_WINDOW_MS = 0.35           # ESyS runs to analytic contact + 0.35 ms


def silcsim_config(geo: Path, r_min: float, r_max: float, stop: str, threads: int):
    from silcsim.config import load_config
    sets = [f"specimen.from_geo={geo}", f"specimen.r_min={r_min}", f"specimen.r_max={r_max}",
            f"run.threads={threads}"]
    if stop != "fixed":
        sets.append(f"run.stop={stop}")
    return load_config(CONFIG, sets)


def pack_geo(resolution: float, folder: Path):
    """A silcsim-packed cylinder at `resolution`, as .geo (tag 2: the rod band)."""
    from silcsim.config import load_config
    from silcsim.specimen import build_specimen
    from silcsim.specimen.geo import write_geo
    cfg = load_config(CONFIG, [f"specimen.resolution={resolution}"])
    spec = build_specimen(cfg["specimen"])
    geo = folder / f"silc_{resolution:g}.geo"
    write_geo(spec, geo)
    s = cfg["specimen"]
    r_max = s["resolution"] * max(s["diameter"], s["length"])
    return geo, r_max / s["radius_ratio"], r_max


def run_silcsim(cfg, out: Path):
    from silcsim.experiments import run_job
    warm = json.loads(json.dumps(cfg))
    warm["run"]["stop"] = "fixed"
    warm["run"]["max_steps"] = 200        # steps from the first one: a run of a few
    # hundredths of a ms after contact can end before the first step (the ball starts
    # some way above it), which left the kernels to compile inside the timed run
    run_job(warm, out / "warmup", progress=False)        # compiles (or loads) the kernels
    t0 = time.perf_counter()
    row = run_job(cfg, out / "run", progress=False)
    wall = time.perf_counter() - t0
    return row, wall


def esys_whole_test_steps(row) -> int:
    """ESyS's whole test: from the ball's release to analytic contact + 0.35 ms (the
    thesis scripts' fixed window), whatever silcsim's own stop."""
    return int(row["contact_step"]) + int(math.ceil(ESYS_WINDOW_MS / float(row["dt_ms"])))


def run_esys(cfg, row, geo: Path, r_min: float, r_max: float, folder: Path,
             max_steps: int = 0):
    from silcsim.specimen.geo import read_geo
    m, b = cfg["material"], cfg["ball"]
    s = read_geo(geo)
    # the ball starts `gap` above the highest sphere surface, as in silcsim
    ball_y0 = float((s.positions[:, 1] + s.radii).max()) + b["radius"] + b["gap"]
    whole = esys_whole_test_steps(row)
    steps = whole if max_steps <= 0 else min(whole, max_steps)
    case = dict(geo=str(geo), steps=steps, dt=float(row["dt_ms"]),
                r_min=r_min, r_max=r_max, skin=cfg["run"]["skin_factor"] * r_min,
                density=m["density"], youngs_modulus=m["youngs_modulus"],
                poisson_ratio=m["poisson_ratio"], cohesion=m["cohesion"],
                tan_angle=m["tan_angle"], friction=m["friction"], gravity=cfg["gravity"],
                rod_k_factor=cfg["rod"]["stiffness_factor"] * m["youngs_modulus"],
                ball_k_factor=b["stiffness_factor"] * m["youngs_modulus"],
                ball_radius=b["radius"], ball_y0=ball_y0,
                speed=float(row["impact_speed_m_per_s"]), ramp_steps=b["ramp_steps"],
                record_every=10)
    folder.mkdir(parents=True, exist_ok=True)
    cf = folder / "case.json"
    cf.write_text(json.dumps(case, indent=1))
    env = dict(os.environ, OMPI_MCA_mpi_yield_when_idle="1", OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = [MPIRUN, "--allow-run-as-root", "--oversubscribe", "-np", "2", "esysparticle",
           str(ESYS_SCRIPT), str(cf)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0 or not (folder / "run.json").exists():
        sys.exit(f"error: ESyS-Particle failed (exit {p.returncode}): {p.stderr[-2000:]}")
    inner = json.loads((folder / "run.json").read_text())["wall_time_s"]
    peak = None
    f = folder / "rod_force.dat"
    if f.exists():
        ys = [float(line.split()[1]) for line in f.read_text().split("\n") if line.strip()]
        peak = max(ys) if ys else None
    return wall, inner, peak


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--esys", action="store_true", help="also run ESyS-Particle (side by side)")
    ap.add_argument("--resolution", type=float, default=None,
                    help="pack a silcsim cylinder at this Rmax/L instead of the shared one")
    ap.add_argument("--geo", type=Path, default=None,
                    help="an ESyS .geo specimen instead of the shared one (with --r-max)")
    ap.add_argument("--r-max", type=float, default=None,
                    help="the generator's nominal Rmax of --geo (Rmin = Rmax/4)")
    ap.add_argument("--stop", choices=("fixed", "adaptive"), default="fixed",
                    help="fixed: 0.35 ms after contact, as ESyS ran; adaptive: silcsim's "
                         "default stop rule")
    ap.add_argument("--threads", type=int, default=0, help="silcsim threads (0: all cores)")
    ap.add_argument("--esys-steps", type=int, default=0,
                    help="time ESyS over its first N steps only and extrapolate its whole "
                         "test from that rate (reported as esys_estimated_wall_s; for the "
                         "thesis resolution, where ESyS needs hours)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="alternate silcsim and ESyS this many times (this VM drifts by "
                         "2-3x within minutes): medians, and the ratio of each round")
    ap.add_argument("--keep", type=Path, default=None, help="keep the run folders here")
    ap.add_argument("--json", action="store_true", help="print one JSON object (last line)")
    a = ap.parse_args(argv)
    if a.esys and not shutil.which("esysparticle"):
        sys.exit("error: --esys: esysparticle is not installed (apt-get install -y "
                 "esys-particle)")
    folder = Path(tempfile.mkdtemp(prefix="bench_silc_")) if a.keep is None else a.keep
    folder.mkdir(parents=True, exist_ok=True)
    if a.geo is not None:
        if not a.r_max:
            sys.exit("error: --geo needs --r-max (the generator's nominal Rmax)")
        geo, r_min, r_max = a.geo.resolve(), a.r_max / 4.0, a.r_max
    elif a.resolution:
        geo, r_min, r_max = pack_geo(a.resolution, folder)
    else:
        geo, r_min, r_max = GEO, 0.16, 0.64
    cfg = silcsim_config(geo, r_min, r_max, a.stop, a.threads)
    walls, rows, esys_runs = [], [], []
    for k in range(max(1, a.rounds)):
        row, wall = run_silcsim(cfg, folder / f"silcsim{k}")
        walls.append(wall)
        rows.append(float(row["wall_time_s"]))
        if a.esys:
            esys_runs.append(run_esys(cfg, row, geo, r_min, r_max, folder / f"esys{k}",
                                      a.esys_steps))
    wall = statistics.median(walls)
    row["wall_time_s"] = statistics.median(rows)
    import numba
    n = int(row["n_particles"])
    steps = int(row["steps"])
    integrated = steps - int(row["first_step"])
    out = dict(particles=n, bonds=int(row["n_bonds"]), stop=a.stop, steps=steps,
               steps_integrated=integrated, threads=a.threads or numba.config.NUMBA_NUM_THREADS,
               silcsim_wall_s=wall, silcsim_run_wall_s=float(row["wall_time_s"]),
               silcsim_particle_steps_per_s=n * integrated / float(row["wall_time_s"]),
               silcsim_peak_rod_force_N=float(row["raw_peak_force_N"]),
               broken_bonds_end_pct=float(row["broken_bonds_end_pct"]),
               free_flight_share=1.0 - integrated / steps,
               stop_reason=row.get("stop_reason"),
               silcsim_stop_after_contact_ms=float(row["time_end_ms"])
               - float(row["time_contact_analytic_ms"]),
               omp_wait_policy=os.environ.get("OMP_WAIT_POLICY"),
               gomp_spincount=os.environ.get("GOMP_SPINCOUNT"))
    if a.esys:
        ewall = statistics.median(e[0] for e in esys_runs)
        einner = statistics.median(e[1] for e in esys_runs)
        epeak = esys_runs[0][2]
        if len(esys_runs) > 1:
            out.update(rounds_silcsim_wall_s=walls, rounds_esys_wall_s=[e[0] for e in esys_runs],
                       rounds_ratio=[e[0] / w for e, w in zip(esys_runs, walls)])
        etotal = esys_whole_test_steps(row)
        out.update(esys_whole_test_steps=etotal)
        esteps = etotal if a.esys_steps <= 0 else min(etotal, a.esys_steps)
        rate = n * esteps / einner
        per_step = (n * integrated / float(row["wall_time_s"])) / rate
        if esteps == etotal:
            out.update(esys_wall_s=ewall, esys_run_wall_s=einner,
                       esys_particle_steps_per_s=rate, esys_peak_rod_force_N=epeak,
                       ratio=ewall / wall, ratio_per_step=per_step)
        else:   # its first esteps steps timed; the whole test at that rate (an estimate)
            est = einner * etotal / esteps
            out.update(esys_steps_timed=esteps, esys_run_wall_s=einner,
                       esys_particle_steps_per_s=rate, esys_estimated_wall_s=est,
                       ratio_estimated=est / wall, ratio_per_step=per_step)
    if a.keep is None:
        shutil.rmtree(folder, ignore_errors=True)
    if a.json:
        print(json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                          for k, v in out.items()}))
    else:
        for k, v in out.items():
            print(f"{k:32s} {v}")


if __name__ == "__main__":
    main()
