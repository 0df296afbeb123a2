"""`match_force` / `silcsim calibrate match-force`: the cohesion matching a fracture force."""
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from silcsim.calibration import match_force
from silcsim.cli import main
from silcsim.config import load_config
from silcsim.errors import SilcsimError

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "configs" / "demo.yaml"
SLOPE, NOISE_SD = 12.0, 25.0          # fake: force = 12 N/MPa x Cb + specimen noise


def _noise(seed: int) -> float:
    return float(np.random.default_rng(1000 + seed).normal(0.0, NOISE_SD))


def fake_run(cfg, out_dir, progress=None):
    """A stand-in for run_job: linear in cohesion, a fixed scatter per specimen seed."""
    c, seed = cfg["material"]["cohesion"], cfg["specimen"]["seed"]
    return {"fracture_force_N": SLOPE * c + _noise(seed)}


def fake_run_writing(cfg, out_dir, progress=None):
    row = fake_run(cfg, out_dir)
    pd.DataFrame([row]).to_parquet(Path(out_dir) / "summary.parquet")
    return row


def curved_run(cfg, out_dir, progress=None):
    c, seed = cfg["material"]["cohesion"], cfg["specimen"]["seed"]
    return {"fracture_force_N": 150.0 + 2.0 * c ** 1.4 + _noise(seed)}


def analytic(target, seeds):
    return (target - np.mean([_noise(s) for s in seeds])) / SLOPE


def test_converges_to_the_analytic_cohesion(tmp_path):
    cfg = load_config(DEMO)                          # seed 1, Cb 37.2 MPa
    seen = []
    res = match_force(cfg, 519.0, repeats=5, tol=0.005, run=fake_run, workdir=tmp_path,
                      on_iteration=seen.append)
    seeds = [1, 2, 3, 4, 5]
    assert res["seeds"] == seeds and res["converged"] is True
    c_true = analytic(519.0, seeds)
    assert res["cohesion_MPa"] == pytest.approx(c_true, rel=1e-9)   # linear: exact
    it = res["iterations"]
    assert seen == it and 2 <= len(it) <= 4
    # first trial: the config's cohesion; second: scaled in proportion to the force
    assert it[0]["cohesion_MPa"] == 37.2
    f0 = np.array([SLOPE * 37.2 + _noise(s) for s in seeds])
    assert it[0]["mean_N"] == pytest.approx(f0.mean())
    assert it[0]["sd_N"] == pytest.approx(f0.std(ddof=1))
    assert it[0]["se_N"] == pytest.approx(f0.std(ddof=1) / math.sqrt(5))
    assert it[1]["cohesion_MPa"] == pytest.approx(37.2 * 519.0 / f0.mean())
    assert abs(it[-1]["mean_N"] - 519.0) <= 0.005 * 519.0
    assert res["slope_N_per_MPa"] == pytest.approx(SLOPE, rel=1e-6)
    assert res["cohesion_se_MPa"] == pytest.approx(it[-1]["se_N"] / SLOPE, rel=1e-6)
    saved = json.loads((tmp_path / "match_force.json").read_text())
    assert saved["cohesion_MPa"] == pytest.approx(res["cohesion_MPa"])
    assert len(saved["iterations"]) == len(it)


def test_curved_response_is_bracketed(tmp_path):
    cfg = load_config(DEMO, ["material.cohesion=80"])
    res = match_force(cfg, 519.0, repeats=3, tol=0.002, max_iter=10, run=curved_run,
                      workdir=tmp_path)
    assert res["converged"]
    noise = np.mean([_noise(s) for s in (1, 2, 3)])
    c_true = ((519.0 - 150.0 - noise) / 2.0) ** (1 / 1.4)
    assert res["cohesion_MPa"] == pytest.approx(c_true, rel=0.003)
    means = [r["mean_N"] for r in res["iterations"]]
    assert min(means) < 519.0 < max(means) or abs(means[-1] - 519) < 1.0


def test_not_converged_is_reported(tmp_path):
    res = match_force(load_config(DEMO), 519.0, repeats=2, tol=1e-6, max_iter=2,
                      run=curved_run, workdir=tmp_path)
    assert res["converged"] is False and len(res["iterations"]) == 2
    assert "not converged within 2" in res["message"]
    assert math.isfinite(res["cohesion_MPa"])


def test_runs_are_cached_by_configuration(tmp_path):
    cfg = load_config(DEMO)
    first = match_force(cfg, 519.0, repeats=3, run=fake_run_writing, workdir=tmp_path)
    dirs = [d for r in first["iterations"] for d in r["run_dirs"]]
    assert all((Path(d) / "summary.parquet").exists() for d in dirs)

    def must_not_run(cfg, out_dir):
        raise AssertionError("re-ran a finished run")

    again = match_force(cfg, 519.0, repeats=3, run=must_not_run, workdir=tmp_path)
    assert again["cohesion_MPa"] == first["cohesion_MPa"]


def test_macro_ucs_gives_way_to_the_matched_cohesion(tmp_path):
    cfg = load_config(DEMO, ["material.cohesion=", "material.macro.ucs=27.9MPa",
                             "material.youngs_modulus=", "material.macro.youngs_modulus=1.8GPa"])
    got = []

    def run(c, out_dir):
        got.append(c)
        return fake_run(c, out_dir)

    res = match_force(cfg, 519.0, repeats=2, run=run, workdir=tmp_path)
    assert res["iterations"][0]["cohesion_MPa"] == pytest.approx(27.9 * 2.46 / 1.85)
    assert all(c["material"]["macro"]["ucs"] is None for c in got)
    assert all(c["material"]["macro"]["youngs_modulus"] == 1800.0 for c in got)
    assert {c["specimen"]["seed"] for c in got} == {1, 2}


def test_a_process_pool_runs_the_repeats(tmp_path):
    res = match_force(load_config(DEMO), 519.0, repeats=4, run=fake_run, workdir=tmp_path,
                      workers=2, threads=1)
    assert res["converged"]
    assert res["cohesion_MPa"] == pytest.approx(analytic(519.0, [1, 2, 3, 4]), rel=1e-9)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"target_N": 0.0}, "--target: the fracture force to match must be > 0"),
    ({"target_N": -5.0}, "--target"),
    ({"repeats": 0}, "--repeats: must be a whole number >= 1"),
    ({"tol": 0.0}, "--tol"),
    ({"max_iter": 1}, "--max-iter"),
    ({"cohesion0": -1.0}, "--cohesion0: must be > 0"),
])
def test_bad_arguments_are_one_line(tmp_path, kwargs, fragment):
    args = {"target_N": 519.0, **kwargs}
    target = args.pop("target_N")
    with pytest.raises(SilcsimError) as e:
        match_force(load_config(DEMO), target, run=fake_run, workdir=tmp_path, **args)
    assert str(e.value).startswith(fragment) and "\n" not in str(e.value)


def test_failing_runs_and_wrong_experiment(tmp_path):
    def broken(cfg, out_dir):
        raise ValueError("boom\nsecond line")

    with pytest.raises(SilcsimError, match=r"^match-force: a run at cohesion 37.2 MPa "
                                           r"failed: ValueError: boom second line$"):
        match_force(load_config(DEMO), 519.0, repeats=2, run=broken, workdir=tmp_path)
    with pytest.raises(SilcsimError, match="gave no fracture_force_N"):
        match_force(load_config(DEMO), 519.0, repeats=2, run=lambda c, o: {},
                    workdir=tmp_path)
    with pytest.raises(SilcsimError, match="needs a silc experiment"):
        match_force(load_config(DEMO, ["experiment=ucs"]), 519.0, run=fake_run,
                    workdir=tmp_path)


def test_cli_match_force(tmp_path, monkeypatch):
    import silcsim.experiments

    monkeypatch.setattr(silcsim.experiments, "run_job", fake_run)
    res = CliRunner().invoke(main, ["calibrate", "match-force", str(DEMO), "--target",
                                    "0.519kN", "--repeats", "3", "--workdir",
                                    str(tmp_path), "--set", "specimen.seed=10",
                                    "--tol", "0.5 %"])
    assert res.exit_code == 0, res.output
    assert "iteration 1: Cb 37.2000 MPa" in res.output
    assert "converged" in res.output and "cohesion" in res.output
    saved = json.loads((tmp_path / "match_force.json").read_text())
    assert saved["seeds"] == [10, 11, 12]
    assert saved["cohesion_MPa"] == pytest.approx(analytic(519.0, [10, 11, 12]), rel=1e-9)
    # not converged: exit code 1, said so
    res = CliRunner().invoke(main, ["calibrate", "match-force", str(DEMO), "--target",
                                    "519N", "--repeats", "2", "--max-iter", "2", "--tol",
                                    "1e-9", "--workdir", str(tmp_path / "b"), "--cohesion0",
                                    "5 MPa"])
    assert res.exit_code == 1 and "NOT converged" in res.output


@pytest.mark.parametrize("args, fragment", [
    (["--target", "0.519 mm"], "--target: unit 'mm' is not a force"),
    (["--target", "-1kN"], "--target: the fracture force to match must be > 0"),
    (["--target", "1kN", "--set", "specimen.shape=cube"], "specimen.shape"),
    (["--target", "1kN", "--repeats", "0"], "--repeats"),
])
def test_cli_match_force_bad_inputs(tmp_path, args, fragment):
    res = CliRunner().invoke(main, ["calibrate", "match-force", str(DEMO), "--workdir",
                                    str(tmp_path)] + args)
    assert res.exit_code == 3, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], \
        res.output
    assert "Traceback" not in res.output
    res = CliRunner().invoke(main, ["calibrate", "match-force", str(tmp_path / "none.yaml"),
                                    "--target", "1kN"])
    assert res.exit_code == 3 and "not found" in res.output


@pytest.mark.slow
def test_real_demo_runs(tmp_path):
    """Real SILC runs of the coarse demo specimen (Rmax/L 0.128, fixed 0.2 ms after
    contact): two specimens per trial, a loose tolerance."""
    cfg = load_config(DEMO, ["run.stop=fixed", "run.duration=0.2 ms",
                             "output.timeseries=false", "run.record_every=20"])
    res = match_force(cfg, 1500.0, repeats=2, tol=0.05, max_iter=5, workdir=tmp_path)
    it = res["iterations"]
    assert it[0]["cohesion_MPa"] == 37.2 and len(it[0]["forces_N"]) == 2
    assert all(r["mean_N"] > 0 for r in it)
    assert res["converged"], res
    assert abs(it[-1]["mean_N"] - 1500.0) <= 0.05 * 1500.0
    assert 5.0 < res["cohesion_MPa"] < 37.2 and res["slope_N_per_MPa"] > 0
    for d in it[-1]["run_dirs"]:
        row = pd.read_parquet(Path(d) / "summary.parquet").iloc[0]
        assert row["config.material.cohesion"] == pytest.approx(it[-1]["cohesion_MPa"])
