"""Repeated impacts on one specimen (silcsim.experiments.repeated, ball.impacts)."""
import numpy as np
import pandas as pd
import pytest
from helpers import interrupt_run

from silcsim.config import load_config
from silcsim.errors import ConfigError
from silcsim.experiments import run_job

DEMO = "configs/demo.yaml"
BASE = ["ball.mode=dynamic", "ball.drop_height=25 mm", "output.snapshot_times=[]",
        "specimen.resolution=0.17"]          # 240 spheres: coarse, quick


def cfg_with(*sets):
    from pathlib import Path

    return load_config(Path(__file__).resolve().parents[1] / DEMO, [*BASE, *sets])


def test_repeated_impacts_need_a_dynamic_ball():
    with pytest.raises(ConfigError, match="ball.impacts.*dynamic"):
        cfg_with("ball.mode=kinematic", "ball.impacts=3")


@pytest.fixture(scope="module")
def elastic(tmp_path_factory):
    """Unbreakable bonds: three impacts on the coarse demo cylinder, and the same test
    with one impact."""
    out = tmp_path_factory.mktemp("elastic")
    # (unbreakable beams under sustained load need a smaller step than the default 0.2:
    # docs/breakage.md, "Known limits")
    strong = ["material.cohesion=1e6 MPa", "run.dt_factor=0.1"]
    row = run_job(cfg_with(*strong, "ball.impacts=3"), out / "three")
    one = run_job(cfg_with(*strong), out / "one")
    return row, out / "three", one, out / "one"


def test_zero_damage_impacts_repeat_the_first_one(elastic):
    """With no damage an impact leaves the specimen as it found it (once settled): every
    impact has the first one's peak force and stiffness, and nothing breaks."""
    row, folder, _, _ = elastic
    imp = pd.read_parquet(folder / "impacts.parquet")
    assert len(imp) == 3 and row["n_impacts"] == 3 and not row["fractured_by_impacts"]
    assert (imp["broken_bonds_total"] == 0).all() and not imp["broken"].any()
    assert (imp["stop_reason"] == "ball_rebounded").all()
    f, k = imp["peak_rod_force_N"].to_numpy(), imp["stiffness_N_per_mm"].to_numpy()
    assert np.all(f > 100.0)
    # impacts on the settled specimen repeat each other closely; the first meets the
    # specimen as packed (not yet at rest on the rod under gravity), a little different
    assert f[2] == pytest.approx(f[1], rel=0.005) and k[2] == pytest.approx(k[1], rel=0.01)
    assert f == pytest.approx(f[0], rel=0.02) and k == pytest.approx(k[0], rel=0.02)
    assert np.nanmax(np.abs(imp["stiffness_damage"])) < 0.01
    # an elastic specimen keeps little of the ball's energy: it rebounds
    assert (imp["rebound_speed_m_per_s"] > 0.3 * row["impact_speed_m_per_s"]).all()


def test_the_first_of_repeated_impacts_is_the_single_impact_run(elastic):
    """Up to the end of the first impact the repeated run is the ordinary one-impact run,
    record for record (the same engine loop; the repeats only start after it)."""
    _, folder, _, one_folder = elastic
    imp = pd.read_parquet(folder / "impacts.parquet")
    a = pd.read_parquet(folder / "timeseries.parquet")
    b = pd.read_parquet(one_folder / "timeseries.parquet")
    end = min(int(imp["end_step"].iloc[0]), int(b["step"].max()))
    # the recorded channels (the zero-phase filtered force depends on the whole series)
    a = a[a["step"] <= end].drop(columns="rod_force_filtered_N")
    b = b[b["step"] <= end].drop(columns="rod_force_filtered_N")
    assert len(a) > 100
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True),
                                  check_exact=True)


def test_damaging_impacts_resume_bit_identically(tmp_path):
    """Stopped mid-way (as by a signal) and resumed, a repeated-impact run gives the
    uninterrupted run's impacts to the last bit; the first impact damages the specimen
    and the stiffness falls."""
    cfg = cfg_with("ball.impacts=3")
    ref = run_job(cfg, tmp_path / "ref")
    imp0 = pd.read_parquet(tmp_path / "ref" / "impacts.parquet")
    assert imp0["broken_bonds_new"].iloc[0] > 0
    assert imp0["stiffness_N_per_mm"].iloc[1] < imp0["stiffness_N_per_mm"].iloc[0]
    stop_at = int(imp0["end_step"].iloc[0]) + 2000          # in the settle phase
    interrupt_run(run_job, cfg, tmp_path / "cut", lambda sim: sim.step >= stop_at)
    row = run_job(cfg, tmp_path / "cut", resume=True)
    imp = pd.read_parquet(tmp_path / "cut" / "impacts.parquet")
    pd.testing.assert_frame_equal(imp, imp0, check_exact=True)
    assert row["steps"] == ref["steps"]
    assert not (tmp_path / "cut" / "checkpoint.npz").exists()
