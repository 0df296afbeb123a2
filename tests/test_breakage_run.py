"""The breakage columns of a real SILC run agree with its own result files."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from silcsim.analysis.breakage import t_values
from silcsim.config import load_config
from silcsim.experiments import run_job

DEMO = Path(__file__).resolve().parents[1] / "configs" / "demo.yaml"


@pytest.fixture(scope="module")
def two_phase_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("two_phase")
    cfg = load_config(DEMO, ["ball.mode=dynamic", "specimen.phases.grade=0.3",
                             "output.snapshot_times=[]"])
    return cfg, run_job(cfg, out), out


def test_t_family_and_energy_of_a_run(two_phase_run):
    cfg, row, out = two_phase_run
    frag = pd.read_parquet(out / "fragments.parquet")
    d0 = row["initial_size_mm"]
    # the intact specimen's equivalent diameter: all the spheres' volume
    assert d0 == pytest.approx(np.cbrt(6.0 / np.pi * frag["volume_mm3"].sum()))
    tv = t_values(frag["equivalent_diameter_mm"], frag["mass_g"], d0)
    for n, v in tv.items():
        assert row[f"t{n}_pct"] == pytest.approx(v)
        assert row[f"t{n}_resolved"] == (d0 / n >= 2 * row["r_max_mm"])
    assert row["t2_pct"] >= row["t4_pct"] >= row["t10_pct"] >= row["t25_pct"]
    b = cfg["ball"]
    e = 0.5 * b["mass"] * row["impact_speed_m_per_s"] ** 2
    assert row["input_energy_mJ"] == pytest.approx(e)
    assert row["specific_input_energy_kWh_per_t"] == pytest.approx(
        e / row["specimen_mass_g"] / 3600.0)
    assert row["specific_fracture_energy_kWh_per_t"] == pytest.approx(
        row["specific_fracture_energy_J_per_kg"] / 3600.0)


def test_liberation_of_a_two_phase_run(two_phase_run):
    _, row, out = two_phase_run
    lib = pd.read_parquet(out / "liberation.parquet")
    frag = pd.read_parquet(out / "fragments.parquet")
    assert lib["mass_pct"].sum() == pytest.approx(100.0)
    assert lib["weak_phase_mass_pct"].sum() == pytest.approx(100.0)
    assert lib["n_fragments"].sum() == len(frag)
    # the weak phase's volume over the fragments is the specimen's grade
    weak = float((frag["weak_fraction"] * frag["volume_mm3"]).sum() / frag["volume_mm3"].sum())
    assert weak == pytest.approx(row["grade_achieved"], rel=1e-9)
    pure = frag[frag["weak_fraction"] == 1.0]
    assert row["weak_phase_liberated_pct"] == pytest.approx(
        100.0 * (pure["volume_mm3"]).sum() / (frag["weak_fraction"] * frag["volume_mm3"]).sum())
