"""How big a run will be before it runs: spheres, time step, simulated time, integrated
steps (the campaign cost model, campaign.cost, turns them into core-hours).

    size = run_size(cfg)      # n_particles, dt_ms, simulated_ms, steps, particle_steps

Spheres: the specimen's volume over Rmax^3 times the packing's measured density of
spheres (specimen.build.estimated_spheres; an ESyS .geo file: its own count). Steps: the
simulated time after first contact over the time step (engine.time_step), plus the few
steps before contact. The simulated time of an adaptive run is where its stop rule ends
it, measured (STOP_TRAVEL, from benchmarks/check_stop_rule.py), as a share of the ball's
travel through the specimen: the stop rule is a ratio of the run to itself, so that share
does not grow with the resolution.
"""
from __future__ import annotations

import math
from functools import lru_cache

# where the adaptive stop ends a SILC test with the kinematic ball, as the ball's travel
# at impact speed over the specimen height: Rmax/L -> share (the 10 mm cylinder of
# configs/esys-reference.yaml, `python benchmarks/check_stop_rule.py --resolution ...`,
# 2026-12-22); between and beyond the measured resolutions the nearest value
STOP_TRAVEL = {0.128: 0.047, 0.096: 0.047, 0.064: 0.055, 0.048: 0.066, 0.032: 0.066}

# UCS / tension: the strain (platen travel / height) by which the adaptive stop has ended
# the test: at the latest twice the strain of the peak (past_peak). Measured peaks of
# calibration-quick (2026-12-22): compression 1.0 %, tension 0.13 %
STOP_STRAIN = {"ucs": 0.02, "tension": 0.004}

# drop weight / target impact: where the adaptive stop ends the run, in units of the
# specimen height over the impact speed (configs/drop-weight-10mm.yaml at 1 kWh/t: 3.37
# ms against 3.04; configs/target-impact-10mm.yaml at 20 m/s: 0.10 ms against 0.5;
# 2026-12-22)
IMPACT_STOP = {"drop_weight": 1.1, "target_impact": 0.2}
# the solid fraction of a packing (docs/reproduction.md, 'Packings': 0.64-0.65)
SOLID_FRACTION = 0.64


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


def _specimen(cfg: dict) -> tuple[float, float, float, float, float]:
    """(spheres, r_min, r_max, height along the loading axis y, solid volume mm^3) of a
    job's specimen."""
    from ..specimen.build import estimated_spheres, specimen_radii
    from ..specimen.shapes import make_shape

    sc = cfg["specimen"]
    if sc.get("from_geo"):
        n, rmax_file, height = _geo_count(str(sc["from_geo"]))
        rmax = sc.get("r_max") or rmax_file
        rmin = sc.get("r_min") or rmax / sc["radius_ratio"]
        return float(n), float(rmin), float(rmax), height, math.nan
    shape = make_shape(sc)
    rmin, rmax = specimen_radii(sc, shape.largest_dimension)
    lo, hi = shape.bounds()
    return (estimated_spheres(shape.volume, rmax), rmin, rmax, float(hi[1] - lo[1]),
            SOLID_FRACTION * shape.volume)


def run_size(cfg: dict, specimens: dict | None = None) -> dict:
    """Estimated spheres, time step, simulated time, integrated steps and particle-steps
    of one run of the resolved config `cfg`. `specimens`: a memo of _specimen by the
    identity of the specimen section, for the jobs of a campaign that share it."""
    from ..engine import time_step

    if specimens is None:
        n, rmin, rmax, height, solid = _specimen(cfg)
    else:
        key = id(cfg["specimen"])
        hit = specimens.get(key)
        if hit is None or hit[0] is not cfg["specimen"]:
            hit = specimens[key] = (cfg["specimen"], _specimen(cfg))
        n, rmin, rmax, height, solid = hit[1]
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
    elif kind in ("drop_weight", "target_impact"):
        if kind == "target_impact":
            v = cfg["target"]["speed"]
        elif cfg["ball"].get("specific_energy"):
            mass = (solid if math.isfinite(solid) else n * 4.19 * rmax ** 3 / 3.0) \
                * m["density"]
            v = math.sqrt(2.0 * cfg["ball"]["specific_energy"] * mass / cfg["ball"]["mass"])
        else:
            v = math.sqrt(2.0 * cfg["gravity"] * cfg["ball"]["drop_height"]) \
                if not cfg["ball"].get("speed") else cfg["ball"]["speed"]
        cap = (run["duration"] if run["duration"] is not None
               else run["duration_factor"] * height / v)
        after = cap if run["stop"] == "fixed" else min(cap, IMPACT_STOP[kind] * height / v)
        steps = after / dt + 20
    else:
        pl = cfg["platens"]
        cap = (run["duration"] if run["duration"] is not None
               else 0.1 * height / pl["speed"] + pl["ramp_steps"] * dt)
        after = cap if run["stop"] == "fixed" else min(
            cap, STOP_STRAIN.get(kind, 0.02) * height / pl["speed"] + pl["ramp_steps"] * dt)
        steps = after / dt
    if run.get("max_steps"):
        steps = min(steps, run["max_steps"])
    return dict(n_particles=n, steps=steps, particle_steps=n * steps, simulated_ms=after,
                dt_ms=dt)


