"""What a campaign will cost before it runs: spheres, integrated steps and core-hours of
each job, from its resolved configuration.

    est = job_cost(job.config)          # n_particles, steps, particle_steps, core_hours
    tot = campaign_cost(jobs)           # the sum, and per job min / max

A job's work is (spheres) x (integrated steps). Spheres: the specimen's volume over
Rmax^3 times the packing's measured density of spheres (specimen.build.estimated_spheres;
an ESyS .geo file: its own count). Steps: the simulated time after first contact over the time step
(engine.time_step), plus the few steps before contact. The simulated time of an adaptive
run is where its stop rule ends it, measured (STOP_TRAVEL below, from
benchmarks/check_stop_rule.py), as a share of the ball's travel through the specimen:
the stop rule is a ratio of the run to itself, so that share does not grow with the
resolution. Core-hours at `rate` particle-steps per second per core (RATE_PER_CORE, a
whole SILC test on this project's reference machine; give your cluster's).
"""
from __future__ import annotations

import math
from functools import lru_cache

# where the adaptive stop ends a SILC test with the kinematic ball, as the ball's travel
# at impact speed over the specimen height: Rmax/L -> share (the 10 mm cylinder of
# configs/esys-reference.yaml, `python benchmarks/check_stop_rule.py --resolution ...`,
# 2026-12-22); between and beyond the measured resolutions the nearest value
STOP_TRAVEL = {0.128: 0.047, 0.096: 0.047, 0.064: 0.055, 0.048: 0.066, 0.032: 0.066}

# particle-steps per second per core of a whole SILC test (bench_silc.py: the 5k test
# runs 6.3 M on 2 threads of this machine; a conservative per-core figure)
RATE_PER_CORE = 2.5e6

# UCS / tension: the adaptive stop ends by twice the strain of the peak (past_peak);
# rock fails near 0.5-1 % strain
UCS_STOP_STRAIN = 0.02


def _stop_travel(resolution: float) -> float:
    keys = sorted(STOP_TRAVEL)
    if resolution <= keys[0]:
        return STOP_TRAVEL[keys[0]]
    if resolution >= keys[-1]:
        return STOP_TRAVEL[keys[-1]]
    # linear in log resolution between the two measured neighbours
    lo = max(k for k in keys if k <= resolution)
    hi = min(k for k in keys if k >= resolution)
    if hi == lo:
        return STOP_TRAVEL[lo]
    w = (math.log(resolution) - math.log(lo)) / (math.log(hi) - math.log(lo))
    return STOP_TRAVEL[lo] + w * (STOP_TRAVEL[hi] - STOP_TRAVEL[lo])


@lru_cache(maxsize=64)
def _geo_count(path: str) -> tuple[int, float, float]:
    from ..specimen.geo import read_geo
    s = read_geo(path)
    top = float((s.positions[:, 1] + s.radii).max())
    bottom = float((s.positions[:, 1] - s.radii).min())
    return s.n_particles, float(s.radii.max()), top - bottom


def _specimen(cfg: dict) -> tuple[float, float, float, float]:
    """(spheres, r_min, r_max, height along the loading axis y) of a job's specimen."""
    from ..specimen.build import estimated_spheres, specimen_radii
    from ..specimen.shapes import make_shape

    sc = cfg["specimen"]
    if sc.get("from_geo"):
        n, rmax_file, height = _geo_count(str(sc["from_geo"]))
        rmax = sc.get("r_max") or rmax_file
        rmin = sc.get("r_min") or rmax / sc["radius_ratio"]
        return float(n), float(rmin), float(rmax), height
    shape = make_shape(sc)
    rmin, rmax = specimen_radii(sc, shape.largest_dimension)
    lo, hi = shape.bounds()
    return estimated_spheres(shape.volume, rmax), rmin, rmax, float(hi[1] - lo[1])


def job_cost(cfg: dict, rate: float = RATE_PER_CORE) -> dict:
    """Estimated spheres, integrated steps, particle-steps and core-hours of one job."""
    from ..engine import time_step

    n, rmin, rmax, height = _specimen(cfg)
    m, run = cfg["material"], cfg["run"]
    dt = run["dt"] or time_step(m["density"], rmin, rmax, m["youngs_modulus"],
                                run["dt_factor"])
    kind = cfg.get("experiment", "silc")
    if kind == "silc":
        b = cfg["ball"]
        v = b["speed"] if b.get("speed") else math.sqrt(2.0 * cfg["gravity"] * b["drop_height"])
        cap = run["duration"] if run["duration"] is not None else height / v
        if run["stop"] == "fixed":
            after = cap
        else:
            after = min(cap, _stop_travel(rmax / max(height, 1e-300)) * height / v)
        impacts = int(b.get("impacts", 1) or 1)
        settle = b.get("settle_time", 0.0) if impacts > 1 else 0.0
        steps = impacts * (after / dt + 20) + (impacts - 1) * settle / dt
    else:
        pl = cfg["platens"]
        cap = (run["duration"] if run["duration"] is not None
               else 0.1 * height / pl["speed"] + pl["ramp_steps"] * dt)
        after = cap if run["stop"] == "fixed" else min(
            cap, UCS_STOP_STRAIN * height / pl["speed"] + pl["ramp_steps"] * dt)
        steps = after / dt
    if run.get("max_steps"):
        steps = min(steps, run["max_steps"])
    psteps = n * steps
    return dict(n_particles=n, steps=steps, particle_steps=psteps, simulated_ms=after,
                dt_ms=dt, core_hours=psteps / rate / 3600.0)


def campaign_cost(jobs, rate: float = RATE_PER_CORE) -> dict:
    """The campaign's estimated core-hours in total and per job (min / max), with the
    spheres per job (min / max)."""
    # repeats of a point differ only in their seeds: one estimate per point
    per_point: dict = {}
    costs = []
    for j in jobs:
        key = (j.point, getattr(j, "mpi_ranks", 1))
        if key not in per_point:
            per_point[key] = job_cost(j.config, rate)
        costs.append(per_point[key])
    if not costs:
        return dict(jobs=0, core_hours=0.0, core_hours_min=0.0, core_hours_max=0.0,
                    n_particles_min=0, n_particles_max=0, rate=rate)
    ch = [c["core_hours"] for c in costs]
    n = [c["n_particles"] for c in costs]
    return dict(jobs=len(costs), core_hours=float(sum(ch)), core_hours_min=min(ch),
                core_hours_max=max(ch), n_particles_min=min(n), n_particles_max=max(n),
                rate=rate)


def describe(cost: dict) -> str:
    """One line for `expand` / `submit --dry-run`."""
    if not cost["jobs"]:
        return "estimated cost: no jobs"
    return (f"estimated cost: {_hours(cost['core_hours'])} core-h in total, "
            f"{_hours(cost['core_hours_min'])}-{_hours(cost['core_hours_max'])} per job "
            f"(~{cost['n_particles_min']:,.0f}-{cost['n_particles_max']:,.0f} spheres; at "
            f"{cost['rate']:.2g} particle-steps/s per core)")


def _hours(h: float) -> str:
    return f"{h:.3g}" if h < 100 else f"{h:,.0f}"
