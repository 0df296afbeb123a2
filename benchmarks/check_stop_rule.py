"""The adaptive stop rule against the same run continued: does it stop every resolution
soon after the fracture, and are the reported measures those of a longer run?

For each specimen: one SILC test with run.stop: adaptive (configs/esys-reference.yaml:
the shared set-up, kinematic ball) until its stop rule fires; its summary is written; the
same simulation then goes on to twice its stop time after contact and is measured again.
Prints time of peak, collapse and stop (after contact), the stop reason, wall times, and
the measures at the stop beside those of the continued run.

    python benchmarks/check_stop_rule.py --resolution 0.128 0.096 0.064 0.048 0.032
    python benchmarks/check_stop_rule.py --geo tests/data/esys/silc_r064.geo --r-max 0.64
    python benchmarks/check_stop_rule.py --json ...    # one JSON object per case
"""
from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "esys-reference.yaml"
MEASURES = ("fracture_force_N", "stiffness_N_per_mm", "fracture_energy_mJ",
            "broken_bonds_end_pct", "n_fragments", "n_major_fragments")


def case_config(resolution=None, geo=None, r_max=None, sets=()):
    from silcsim.config import load_config
    s = ["run.stop=adaptive", "run.duration=null"]
    if geo is not None:
        s += [f"specimen.from_geo={Path(geo).resolve()}", f"specimen.r_max={r_max}",
              f"specimen.r_min={r_max / 4.0}"]
    else:
        s.append(f"specimen.resolution={resolution}")
    return load_config(CONFIG, s + list(sets))


def check(cfg, folder: Path) -> dict:
    from silcsim.experiments.driver import StopRule, Trigger, drive
    from silcsim.experiments.silc import (
        CHECK_EVERY,
        _end_step,
        build_silc,
        fracture_is_over,
        write_results,
    )
    t0 = time.perf_counter()
    sim, spec, info = build_silc(cfg)
    setup = time.perf_counter() - t0
    end = _end_step(cfg, info)
    rule = StopRule(lambda s: fracture_is_over(s, cfg, info), "fracture_over",
                    Trigger(period=CHECK_EVERY, after=info["contact_step"]))
    reason = drive(sim, end, [rule], chunk=CHECK_EVERY) or "time_cap"
    wall = time.perf_counter() - t0
    for sub in ("stop", "twice"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    at_stop = write_results(sim, spec, cfg, info, folder / "stop", wall, setup, reason)
    after = sim.step - info["contact_step"]
    t1 = time.perf_counter()
    drive(sim, info["contact_step"] + 2 * after, [], chunk=CHECK_EVERY)
    wall2 = wall + time.perf_counter() - t1
    longer = write_results(sim, spec, cfg, info, folder / "twice", wall2, setup, "duration")
    tc = info["contact_step"] * sim.dt
    out = dict(n_particles=int(spec.n_particles), n_bonds=int(sim.n_bonds),
               stop_reason=reason, wall_to_stop_s=wall, wall_to_twice_s=wall2,
               time_of_peak_after_contact_ms=at_stop["time_of_peak_ms"] - tc,
               collapse_after_contact_ms=(at_stop["time_of_peak_ms"] - tc
                                          + at_stop["collapse_time_after_peak_ms"]),
               stop_after_contact_ms=at_stop["time_end_ms"] - tc,
               stop_after_collapse_ms=(at_stop["stop_time_after_peak_ms"]
                                       - at_stop["collapse_time_after_peak_ms"]),
               twice_after_contact_ms=longer["time_end_ms"] - tc)
    for k in MEASURES:
        a, b = float(at_stop[k]), float(longer[k])
        out[f"{k}@stop"], out[f"{k}@twice"] = a, b
        out[f"{k}_change_pct"] = 100.0 * (b - a) / a if a else math.nan
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--resolution", type=float, nargs="*", default=[],
                    help="silcsim-packed cylinders at these Rmax/L")
    ap.add_argument("--geo", type=Path, nargs="*", default=[], help="ESyS .geo specimens")
    ap.add_argument("--r-max", type=float, nargs="*", default=[],
                    help="the generator's nominal Rmax of each --geo (Rmin = Rmax/4)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if len(a.r_max) != len(a.geo):
        ap.error("give one --r-max per --geo")
    cases = [(f"Rmax/L {r:g}", case_config(resolution=r, sets=a.set)) for r in a.resolution]
    cases += [(g.name, case_config(geo=g, r_max=r, sets=a.set)) for g, r in zip(a.geo, a.r_max)]
    for name, cfg in cases:
        with tempfile.TemporaryDirectory(prefix="stop_rule_") as tmp:
            row = dict(case=name, **check(cfg, Path(tmp)))
        if a.json:
            print(json.dumps(row), flush=True)
            continue
        print(f"{name}: {row['n_particles']} spheres, {row['n_bonds']} bonds; peak "
              f"{row['time_of_peak_after_contact_ms']:.4f} ms, collapse "
              f"{row['collapse_after_contact_ms']:.4f} ms, stop "
              f"{row['stop_after_contact_ms']:.4f} ms after contact "
              f"({row['stop_reason']}, {row['stop_after_collapse_ms']:.4f} ms after the "
              f"collapse); wall {row['wall_to_stop_s']:.1f} s (to twice: "
              f"{row['wall_to_twice_s']:.1f} s)", flush=True)
        for k in MEASURES:
            print(f"    {k:24s} {row[k + '@stop']:12.5g} {row[k + '@twice']:12.5g} "
                  f"{row[k + '_change_pct']:+7.2f} %", flush=True)


if __name__ == "__main__":
    main()
