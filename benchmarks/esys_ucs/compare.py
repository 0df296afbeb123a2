"""Run silcsim on a make_case.py case and compare with the ESyS run of esys_ucs_sim.py.

    python benchmarks/esys_ucs/compare.py CASE_DIR [--out DIR]

Both series are reduced the same way (stress = mean platen force / area, axial strain
from the 25 %/75 % layers) and Y and the peak stress come from the same silcsim
functions. Writes CASE_DIR/esys_series.csv and CASE_DIR/silcsim_series.csv and prints
pointwise differences before the first broken bond, Y, peak stress and strain at peak.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from silcsim.analysis import peak_stress, youngs_modulus
from silcsim.config import load_config
from silcsim.experiments.ucs import run_ucs

ROOT = Path(__file__).resolve().parents[2]


def esys_series(case: Path) -> pd.DataFrame:
    """The ESyS run as step, stress_MPa, axial_strain (loading sense), bonds."""
    c = json.loads((case / "ucs.json").read_text())
    wf = np.loadtxt(case / "wall_force.dat", ndmin=2)
    l25 = np.loadtxt(case / "pos_l25.dat", ndmin=2)[:, 1] / c["n_l25"]
    l75 = np.loadtxt(case / "pos_l75.dat", ndmin=2)[:, 1] / c["n_l75"]
    nb = np.loadtxt(case / "nbonds.dat", ndmin=1)
    n = min(len(wf), len(l25), len(l75), len(nb))
    sign = 1.0 if c["experiment"] == "ucs" else -1.0
    gauge = l75[:n] - l25[:n]
    stress = sign * 0.5 * (wf[:n, 1] - wf[:n, 4]) / c["area"]
    return pd.DataFrame({"step": np.arange(n) * c["record_every"],
                         "stress_MPa": stress,
                         "axial_strain": -sign * (gauge - gauge[0]) / gauge[0],
                         "broken_bonds": c["n_bonds"] - nb[:n]})


def silcsim_series(case: Path, out: Path, steps: int | None = None) -> pd.DataFrame:
    """silcsim's run of the case (same specimen, dt and platen motion) reduced alike."""
    c = json.loads((case / "ucs.json").read_text())
    # everything from the case file, so the comparison does not move with the campaigns
    cfg = load_config({
        "experiment": c["experiment"], "gravity": "0 m/s^2",
        "specimen": {"from_geo": str(case / "ucs.geo"), "r_min": f"{c['r_min']} mm",
                     "r_max": f"{c['r_max']} mm"},
        "material": {"youngs_modulus": f"{c['youngs_modulus']} MPa",
                     "poisson_ratio": c["poisson_ratio"], "cohesion": f"{c['cohesion']} MPa",
                     "tan_angle": c["tan_angle"], "friction": c["friction"],
                     "density": f"{c['density']} g/mm^3"},
        "rod": {"stiffness_factor": c["glue_k_factor"] / c["youngs_modulus"]},
        "platens": {"speed": f"{c['speed']} m/s", "ramp_steps": c["ramp_steps"],
                    "bond_distance": f"{c['band']} mm"},
        "run": {"dt": f"{c['dt']} ms", "max_steps": steps or c["steps"],
                "stop_force_fraction": 0.001}})
    run_ucs(cfg, out)
    ss = pd.read_parquet(out / "stress_strain.parquet")
    return pd.DataFrame({"step": ss["step"], "stress_MPa": ss["stress_MPa"],
                         "axial_strain": ss["axial_strain_loading"],
                         "broken_bonds": ss["broken_bonds"]})


def measures(s: pd.DataFrame, lo=0.1, hi=0.5) -> dict:
    st, ea = s["stress_MPa"].to_numpy(), s["axial_strain"].to_numpy()
    k = int(np.nanargmax(st))
    first = s.loc[s["broken_bonds"] > 0, "step"]
    return {"youngs_modulus_MPa": float(youngs_modulus(ea, st, lo, hi)),
            "peak_stress_MPa": float(peak_stress(st)), "strain_at_peak": float(ea[k]),
            "step_at_peak": int(s["step"].iloc[k]),
            "first_break_step": int(first.iloc[0]) if len(first) else None,
            "broken_bonds_end": int(s["broken_bonds"].iloc[-1])}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("case", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="where silcsim's run and the "
                    "two series go (default: CASE_DIR/compare)")
    a = ap.parse_args()
    out = a.out or a.case / "compare"
    e = esys_series(a.case)
    s = silcsim_series(a.case, out / "silcsim")
    e.to_csv(out / "esys_series.csv", index=False)
    s.to_csv(out / "silcsim_series.csv", index=False)
    print(json.dumps(comparison(a.case, e, s), indent=1))


def comparison(case: Path, e: pd.DataFrame, s: pd.DataFrame) -> dict:
    """Pointwise agreement before the first broken bond and the derived measures."""
    m = e.merge(s, on="step", suffixes=("_esys", "_silcsim"))
    intact = m[(m["broken_bonds_esys"] == 0) & (m["step"] > 0)]
    big = intact[intact["stress_MPa_esys"].abs() > 0.05 * e["stress_MPa"].abs().max()]
    rel = lambda col: float(np.max(np.abs(big[col + "_silcsim"] / big[col + "_esys"] - 1.0)))
    # ESyS writes the layer sums with 6 significant digits, so its strain is only good to
    # about one unit of the last digit of the larger sum / (layer size x gauge length)
    c = json.loads((case / "ucs.json").read_text())
    top_sum = np.loadtxt(case / "pos_l75.dat", ndmin=2)[0, 1]
    gauge = top_sum / c["n_l75"] - np.loadtxt(case / "pos_l25.dat", ndmin=2)[0, 1] / c["n_l25"]
    resolution = 10.0 ** (np.floor(np.log10(abs(top_sum))) - 5) / c["n_l75"] / gauge
    res = {"esys": measures(e), "silcsim": measures(s),
           "pre_break_samples": int(len(big)),
           "pre_break_max_rel_diff_stress": rel("stress_MPa") if len(big) else None,
           "pre_break_max_abs_diff_strain": float(np.max(np.abs(
               big["axial_strain_silcsim"] - big["axial_strain_esys"]))) if len(big) else None,
           "esys_strain_print_resolution": float(resolution)}
    for key in ("youngs_modulus_MPa", "peak_stress_MPa", "strain_at_peak"):
        res[key + "_ratio"] = res["silcsim"][key] / res["esys"][key]
    return res


if __name__ == "__main__":
    main()
