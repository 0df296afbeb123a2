"""What a campaign will cost before it runs: core-hours of each job and of the whole
campaign, from each job's estimated size (experiments.estimate.run_size: spheres, time
step, the simulated time where the adaptive stop is measured to end such a test).

    est = job_cost(job.config)          # n_particles, steps, particle_steps, core_hours
    tot = campaign_cost(jobs)           # the sum, and per job min / max

Core-hours at `rate` particle-steps per second per core (RATE_PER_CORE, a whole SILC
test on this project's reference machine; give your cluster's).
"""
from __future__ import annotations

# particle-steps per second per core of a whole SILC test (bench_silc.py: the 5k test
# runs 6.3 M on 2 threads of this machine; a conservative per-core figure)
RATE_PER_CORE = 2.5e6


def job_cost(cfg: dict, rate: float = RATE_PER_CORE, specimens: dict | None = None) -> dict:
    """Estimated spheres, integrated steps, particle-steps and core-hours of one job
    (experiments.estimate.run_size at `rate` particle-steps per second per core)."""
    from ..experiments.estimate import run_size

    size = run_size(cfg, specimens)
    return dict(size, core_hours=size["particle_steps"] / rate / 3600.0)


def campaign_cost(jobs, rate: float = RATE_PER_CORE) -> dict:
    """The campaign's estimated core-hours in total and per job (min / max), with the
    spheres per job (min / max)."""
    # repeats of a point differ only in their seeds: one estimate per point
    per_point: dict = {}
    specimens: dict = {}      # grid points that share a specimen section: one estimate
    costs = []
    for j in jobs:
        key = (j.point, getattr(j, "mpi_ranks", 1))
        if key not in per_point:
            per_point[key] = job_cost(j.config, rate, specimens)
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
