"""Write an ESyS-Particle input for the virtual UCS / tension test of the calibration
base model (campaigns/calibration-quick.yaml), packed by silcsim, so both engines run
the very same specimen.

    python benchmarks/esys_ucs/make_case.py OUT_DIR [--r-max 1.25] [--experiment ucs]

Writes OUT_DIR/ucs.geo (particle tags: 1 free, 2 bottom-glued, 4 top-glued, 8 the 25 %
layer, 16 the 75 % layer - the sets silcsim uses) and OUT_DIR/ucs.json (parameters the
ESyS script reads: dt, platen speed and ramp, glue stiffness, layer sizes, steps).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from silcsim.campaign import load_campaign
from silcsim.config import load_config
from silcsim.engine import time_step
from silcsim.experiments.silc import nominal_radii
from silcsim.experiments.ucs import measurement_sets
from silcsim.specimen import build_specimen, write_geo

ROOT = Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--r-max", type=float, default=1.25, help="Rmax [mm]")
    ap.add_argument("--experiment", default="ucs", choices=["ucs", "tension"])
    ap.add_argument("--steps", type=int, default=20000, help="steps ESyS runs (enough to "
                    "pass the peak: the UCS case of Rmax 1.25 peaks near 10,600)")
    a = ap.parse_args()
    base = load_campaign(ROOT / "campaigns" / "calibration-quick.yaml").base
    cfg = load_config(base, {"specimen.r_max": f"{a.r_max} mm", "experiment": a.experiment})
    spec = build_specimen(cfg["specimen"])
    m, pl = cfg["material"], cfg["platens"]
    rmin, rmax = nominal_radii(spec, cfg["specimen"])
    dt = time_step(m["density"], rmin, rmax, m["youngs_modulus"], cfg["run"]["dt_factor"])
    x = spec.positions
    lo, hi = float(x[:, 1].min()), float(x[:, 1].max())
    bottom = x[:, 1] < lo + pl["bond_distance"]
    top = (x[:, 1] > hi - pl["bond_distance"]) & ~bottom
    l25, l75, _, _ = measurement_sets(x, spec.radii, rmax)
    tags = np.ones(spec.n_particles, dtype=np.int32)
    tags[bottom], tags[top], tags[l25], tags[l75] = 2, 4, 8, 16
    if (bottom | top)[np.r_[l25, l75]].any():
        raise SystemExit("a gauge layer overlaps a glued band; use a finer Rmax")
    spec.tags = tags
    spec.bond_tags = np.ones(len(spec.bonds), dtype=np.int32)
    a.out.mkdir(parents=True, exist_ok=True)
    write_geo(spec, a.out / "ucs.geo")
    info = {
        "experiment": a.experiment, "r_max": rmax, "r_min": rmin, "dt": dt,
        "density": m["density"], "youngs_modulus": m["youngs_modulus"],
        "poisson_ratio": m["poisson_ratio"], "cohesion": m["cohesion"],
        "tan_angle": m["tan_angle"], "friction": m["friction"],
        "glue_k_factor": cfg["rod"]["stiffness_factor"] * m["youngs_modulus"],
        "speed": pl["speed"], "ramp_steps": pl["ramp_steps"],
        "y_bottom_wall": float((x[:, 1] - spec.radii).min()),
        "y_top_wall": float((x[:, 1] + spec.radii).max()),
        "band": pl["bond_distance"], "n_bottom": int(bottom.sum()), "n_top": int(top.sum()),
        "n_l25": int(len(l25)), "n_l75": int(len(l75)),
        "n_particles": spec.n_particles, "n_bonds": int(len(spec.bonds)),
        "area": math.pi * float(np.max(np.hypot(x[:, 0], x[:, 2]) + spec.radii)) ** 2,
        "steps": a.steps, "record_every": 50,
        "config": {"specimen.r_max": f"{a.r_max} mm", "experiment": a.experiment},
    }
    (a.out / "ucs.json").write_text(json.dumps(info, indent=1))
    print(json.dumps({k: info[k] for k in ("n_particles", "n_bonds", "n_bottom", "n_top",
                                            "n_l25", "n_l75", "dt")}))


if __name__ == "__main__":
    main()
