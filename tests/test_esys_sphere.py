"""silcsim against a second ESyS-Particle 2.3.5 run: another specimen (a 10 mm sphere
packed by silcsim, 3,455 spheres, run by ESyS from its .geo) and other parameters
(Yb 5000, nu 0.3, C 30, tanAngle 0.8, mu 0.5, rho 2e-3); tests/data/esys2/README.md.

Before fracture silcsim must match ESyS pointwise (2 %). The peak is not compared: in
this specimen a weakly bonded surface cluster carries a numerical (undamped, rotational)
mode that ESyS seeds in its first steps and grows through the 12,700-step free flight,
while silcsim skips the flight and starts at rest; from 0.31 % broken on ESyS breaks two
bonds of that cluster that silcsim does not, and silcsim's peak is 9.6 % lower (started
from ESyS's own state at step 12,000 it is 2.9 % lower). See the summary's notes.
"""
import gzip
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from silcsim.analysis import lowpass
from silcsim.config import load_config
from silcsim.experiments import run_job

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "esys2"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("esys_sphere")
    cfg = load_config(ROOT / "configs" / "esys-reference.yaml", [
        f"specimen.from_geo={DATA / 'esys_sphere_r064.geo'}", "specimen.r_min=0.16",
        "specimen.r_max=0.64", "material.youngs_modulus=5000", "material.poisson_ratio=0.3",
        "material.cohesion=30", "material.tan_angle=0.8", "material.friction=0.5",
        "material.friction_dynamic=0.5", "material.density=2.0e-3",
        # to 1.5 % broken is enough for the pre-fracture comparison
        "run.duration=0.11 ms"])
    row = run_job(cfg, out, progress=False)
    with gzip.open(DATA / "esys_sphere_nw1_series.csv.gz", "rt") as f:
        e = pd.read_csv(f)
    return row, pd.read_parquet(out / "timeseries.parquet"), e


def test_same_setup(runs):
    row, _, e = runs
    assert row["n_particles"] == 3455 and row["n_bonds"] == 11819
    assert row["n_rod_bonded_start"] == 237
    assert row["contact_step"] == 12721


@pytest.mark.parametrize("broken_pct", [0.5, 1.0])
def test_pre_fracture_rod_force_matches_pointwise(runs, broken_pct):
    _, ts, e = runs
    broken = 1.0 - e.bond_count / e.bond_count.iloc[0]
    t_end = e.time_ms[broken >= broken_pct / 100].iloc[0]
    lp = pd.Series(lowpass(ts.rod_force_N.to_numpy(), ts.time_ms.diff().median(), 100.0, 4),
                   index=ts.step)
    peak = e.rod_force_y_lp100kHz_N.max()
    win = e[(e.rod_force_y_lp100kHz_N > 0.05 * peak) & (e.time_ms < t_end)]
    assert len(win) > 300
    dev = np.abs(lp.loc[win.step].to_numpy() / win.rod_force_y_lp100kHz_N.to_numpy() - 1)
    assert dev.max() < 0.02, dev.max()


def test_first_bond_breaks_at_the_same_step(runs):
    _, ts, e = runs
    first_esys = int(e.step[e.bond_count < e.bond_count.iloc[0]].iloc[0])   # sampled / 10
    first_mine = int(ts.step[ts.intact_bonds < ts.intact_bonds.iloc[0]].iloc[0])
    assert first_esys - 10 < first_mine <= first_esys
