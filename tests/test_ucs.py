"""Platens and the virtual UCS / tension tests (docs/model.md §11)."""
import numpy as np
import pandas as pd
import pytest
from helpers import interrupt_run

from silcsim.analysis import peak_stress, poisson_ratio, youngs_modulus
from silcsim.config import load_config
from silcsim.engine import Material, Platens, Simulation
from silcsim.experiments import run_job


def simple_cubic(n=5, m=12, R=0.5):
    g = np.array([(i, j, k) for i in range(n) for j in range(m) for k in range(n)], float)
    x = g * 2 * R
    x[:, 0] -= x[:, 0].mean()
    x[:, 2] -= x[:, 2].mean()
    x[:, 1] += R
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    bonds = np.argwhere(np.triu(np.abs(d - 2 * R) < 1e-9, 1))
    return x, np.full(len(x), R), bonds


@pytest.mark.parametrize("mode", ["compression", "tension"])
def test_simple_cubic_lattice_modulus_is_pi_over_4_Yb(mode):
    """Bonds along the load axis only carry it: E = kr L / (2R)^2 = (pi/4) Yb, nu = 0."""
    x, r, bonds = simple_cubic()
    Y = 1000.0
    sim = Simulation(x, r, density=1e-3, bonds=bonds, materials=[Material(Y, 0.25)],
                     gravity=0.0, record_every=10, threads=1,
                     platens=Platens(stiffness=2 * Y, band=0.6, speed=0.01, mode=mode,
                                     ramp_steps=2000))
    sim.run(12000)
    s = sim.series().iloc[-1]
    force = 0.5 * (s.bottom_force_N + s.top_force_N)
    assert (force > 0) == (mode == "compression")
    xs, y0 = sim.particles.x, x[:, 1]
    lo = np.isclose(y0, y0.min() + 6 * 0.5)
    hi = np.isclose(y0, y0.max() - 6 * 0.5)
    gauge0 = y0[hi].mean() - y0[lo].mean()
    strain = ((xs[hi, 1].mean() - xs[lo, 1].mean()) - gauge0) / gauge0
    E = -force / (5 * 1.0) ** 2 / strain
    assert E / Y == pytest.approx(np.pi / 4, rel=5e-3)
    lateral = np.ptp(xs[:, 0]) / np.ptp(x[:, 0]) - 1.0
    assert abs(lateral) < 1e-6 * abs(strain) + 1e-12


def test_elastic_constants_from_a_synthetic_curve():
    e = np.linspace(0, 0.004, 401)
    Y, nu, peak_at = 20000.0, 0.2, 0.003
    s = np.where(e <= peak_at, Y * e, Y * peak_at - 5 * Y * (e - peak_at))
    ed = -nu * e
    assert youngs_modulus(e, s) == pytest.approx(Y, rel=1e-9)
    assert poisson_ratio(e, ed, s) == pytest.approx(nu, rel=1e-9)
    assert peak_stress(s) == pytest.approx(Y * peak_at)


def quick_config(experiment: str, run: dict):
    """A coarse (1,357-sphere), fast-platen test of the 10 x 20 mm cylinder."""
    return load_config({
        "experiment": experiment,
        "specimen": {"shape": "cylinder", "diameter": "10 mm", "length": "20 mm", "axis": "y",
                     "r_max": "1.25 mm", "seed": 2},
        "material": {"youngs_modulus": "20 GPa", "cohesion": "60 MPa"}, "gravity": 0,
        "platens": {"speed": "2 m/s", "ramp_steps": 1000}, "run": run})


@pytest.fixture(scope="module")
def quick_ucs(tmp_path_factory):
    cfg = quick_config("ucs", {"duration": "0.3 ms"})
    out = tmp_path_factory.mktemp("ucs")
    return run_job(cfg, out), pd.read_parquet(out / "stress_strain.parquet")


def test_quick_ucs_is_linear_then_peaks_then_drops(quick_ucs):
    row, ss = quick_ucs
    assert row["stop_reason"] == "failed"
    s = ss.stress_MPa.to_numpy()
    k = int(np.argmax(s))
    assert 0.2 * len(s) < k < len(s) - 1
    assert s[-1] < 0.5 * s[k]
    assert row["ucs_MPa"] == pytest.approx(s[k])
    assert 0.3 < row["youngs_modulus_MPa"] / 20000.0 < 1.5
    assert 0.0 < row["poisson_ratio"] < 0.5
    assert row["broken_bonds_end_pct"] > 1.0
    assert row["peak_reached"]
    # the platen-travel modulus includes the glue springs: softer than the gauge modulus
    assert 0.3 < row["youngs_modulus_platen_MPa"] / row["youngs_modulus_MPa"] < 1.0
    # the first sample is the unloaded state (forces and gauges of the same step)
    assert ss.step.iloc[0] == 0 and ss.stress_MPa.iloc[0] == 0.0


def test_failure_in_the_last_partial_check_block_still_counts(quick_ucs, tmp_path):
    """The stop check runs every 1000 steps and once more at the last step."""
    row0, _ = quick_ucs
    assert row0["steps"] % 1000 == 0
    row = run_job(quick_config("ucs", {"max_steps": row0["steps"] - 1}), tmp_path)
    assert row["stop_reason"] == "failed" and row["peak_reached"]
    assert row["ucs_MPa"] == pytest.approx(row0["ucs_MPa"])


def test_a_run_stopped_before_failure_reports_no_strength(tmp_path):
    row = run_job(quick_config("tension", {"max_steps": 1500}), tmp_path)
    assert row["stop_reason"] == "duration" and not row["peak_reached"]
    assert np.isnan(row["uts_MPa"]) and row["peak_stress_MPa"] > 0
    assert np.isfinite(row["youngs_modulus_MPa"])


def test_ucs_needs_a_vertical_cylinder(tmp_path):
    from silcsim.errors import ConfigError
    cfg = load_config({"experiment": "ucs", "specimen": {"shape": "cylinder", "axis": "z",
                                                         "length": "20 mm"}})
    with pytest.raises(ConfigError, match="specimen.axis"):
        run_job(cfg, tmp_path)


def test_fig3_2_plot_of_a_real_run(quick_ucs, tmp_path):
    from silcsim.calibration.fit import plot_stress_strain

    row, ss = quick_ucs
    path = tmp_path / "stress_strain.parquet"
    ss.to_parquet(path)
    files = plot_stress_strain({"ucs": (row, path)}, tmp_path / "fig")
    assert files["stress_strain_png"].stat().st_size > 10_000
    back = pd.read_csv(files["stress_strain_csv"])
    assert len(back) == len(ss)
    assert back["stress_MPa"].max() == pytest.approx(row["ucs_MPa"])


def test_ucs_checkpoints_and_resumes_like_silc(quick_ucs, tmp_path):
    """UCS/tension runs share the SILC test's checkpoints: stopped (as by a signal) after a
    checkpoint, then resumed, the stress-strain series and the UCS equal the uninterrupted
    run's to the last bit."""
    row0, ss0 = quick_ucs
    cfg = quick_config("ucs", {"duration": "0.3 ms", "checkpoint_every": 1000})
    # a signal arrives while the run is under way: it checkpoints and stops
    assert interrupt_run(run_job, cfg, tmp_path, lambda sim: sim.step >= 3000) == 3000
    row = run_job(cfg, tmp_path, resume=True)
    ss = pd.read_parquet(tmp_path / "stress_strain.parquet")
    pd.testing.assert_frame_equal(ss, ss0, check_exact=True)
    assert row["ucs_MPa"] == row0["ucs_MPa"] and row["steps"] == row0["steps"]
    assert not (tmp_path / "checkpoint.npz").exists()


def test_ucs_resumes_from_a_checkpoint_between_two_gauge_samples(quick_ucs, tmp_path):
    """A checkpoint at a step that is not a sampling step (2060: samples are every 50)
    carries the gauge reading that still waits for its record: the resumed series is the
    uninterrupted one."""
    import json

    from silcsim.layout import CHECKPOINT_META

    row0, ss0 = quick_ucs
    cfg = quick_config("ucs", {"duration": "0.3 ms", "checkpoint_every": 1030})
    interrupt_run(run_job, cfg, tmp_path, lambda sim: sim.step >= 2060)
    assert json.loads((tmp_path / CHECKPOINT_META).read_text())["step"] == 2060
    row = run_job(cfg, tmp_path, resume=True)
    ss = pd.read_parquet(tmp_path / "stress_strain.parquet")
    pd.testing.assert_frame_equal(ss, ss0, check_exact=True)
    assert row["ucs_MPa"] == row0["ucs_MPa"]
