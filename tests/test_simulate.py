"""`silcsim simulate` end to end: outputs, bad configs as one-line errors, kill + resume."""
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner
from helpers import silcsim_cmd as _cmd

from silcsim.cli import main

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "configs" / "demo.yaml")
QUICK = ["--set", "run.stop=fixed", "--set", "run.duration=0.04 ms", "--quiet"]


def test_simulate_writes_all_outputs(tmp_path):
    res = CliRunner().invoke(main, ["simulate", DEMO, "--out", str(tmp_path)] + QUICK)
    assert res.exit_code == 0, res.output
    for f in ("summary.parquet", "timeseries.parquet", "fragments.parquet", "sieve.parquet",
              "config.yaml", "final_state.npz"):
        assert (tmp_path / f).exists(), f
    row = pd.read_parquet(tmp_path / "summary.parquet").iloc[0]
    ts = pd.read_parquet(tmp_path / "timeseries.parquet")
    assert row["n_particles"] > 100 and row["n_bonds"] > row["n_particles"]
    assert row["config.specimen.resolution"] == 0.128
    # 0.04 ms is far too short to break the specimen: flagged, no fracture measures
    assert not row["fractured"] and np.isnan(row["fracture_force_N"])
    assert row["max_rod_force_N"] == pytest.approx(ts.rod_force_filtered_N.max())
    assert row["stop_reason"] == "duration" and row["time_cap_source"] == "run.duration"
    # the run starts just before first contact (free flight skipped) and the ball has
    # pushed the rod force up by the end
    assert ts.ball_force_N.iloc[0] == 0.0 and ts.ball_force_N.iloc[-1] > 0
    assert row["time_end_ms"] == pytest.approx(row["time_contact_analytic_ms"] + 0.04,
                                               abs=2 * row["dt_ms"])
    assert not list(tmp_path.glob(".*tmp*")), "temporary files left behind"


BAD = [
    (["--set", "specimen.shape=cube"], "specimen.shape"),
    (["--set", "material.youngs_modulus=3.35 mm"], "material.youngs_modulus"),
    (["--set", "material.youngs_modulus=-1"], "material.youngs_modulus"),
    (["--set", "specimen.resolution=1.5"], "specimen.resolution"),
    (["--set", "ball.radiuss=3"], "ball.radiuss"),
    (["--set", "run.dt_factor=0"], "run.dt_factor"),
    (["--set", "specimen.phases.grade=1.5"], "specimen.phases.grade"),
    (["--set", "specimen.cracks.count=-3"], "specimen.cracks.count"),
    (["--set", "ball.mode=bouncy"], "ball.mode"),
    (["--set", "specimen.diameter=-10 mm"], "specimen.diameter"),
    (["--set", "specimen.from_geo=/nonexistent/file.geo"], "specimen.from_geo"),
    (["--set", "run.dt=0.01 ms"], "run.dt"),           # far above the stability limit
]


@pytest.mark.parametrize("args,key", BAD, ids=[b[1] for b in BAD])
def test_bad_config_is_one_line_error(tmp_path, args, key):
    res = CliRunner().invoke(main, ["simulate", DEMO, "--out", str(tmp_path)] + args + QUICK)
    assert res.exit_code == 3, res.output
    out = res.output.strip()
    assert "Traceback" not in out
    assert len(out.splitlines()) == 1, out
    assert out.startswith("error:") and key in out, out


def test_missing_config_file(tmp_path):
    res = CliRunner().invoke(main, ["simulate", str(tmp_path / "nope.yaml"), "--out",
                                    str(tmp_path)])
    assert res.exit_code == 3 and "not found" in res.output


def test_sigusr1_checkpoints_exits_75_and_resumes_bit_identical(tmp_path):
    """What a SLURM time limit does (SIGUSR1 before the limit, SIGTERM at it): the run
    writes a checkpoint, exits 75 ("resume me"), and --resume finishes it exactly as an
    uninterrupted run; wall-clock checkpoints on the way change nothing."""
    args = ["--set", "run.stop=fixed", "--set", "run.duration=0.3 ms", "--quiet"]
    ref = tmp_path / "ref"
    subprocess.run(_cmd("simulate", DEMO, "--out", str(ref), *args, "--set",
                        "run.checkpoint_minutes=0"), check=True)
    run = tmp_path / "run"
    p = subprocess.Popen(_cmd("simulate", DEMO, "--out", str(run), *args, "--set",
                              "run.checkpoint_minutes=0.002"), stderr=subprocess.PIPE,
                         text=True)
    t0 = time.time()
    while not (run / "checkpoint.json").exists():     # a wall-clock checkpoint: mid-run
        assert p.poll() is None, "run ended before its first checkpoint"
        assert time.time() - t0 < 300
        time.sleep(0.02)
    p.send_signal(signal.SIGUSR1)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 75, err
    assert "stopped by a signal" in err and "--resume" in err and "Traceback" not in err
    assert (run / "checkpoint.npz").exists() and not (run / "summary.parquet").exists()
    subprocess.run(_cmd("simulate", "--resume", str(run), "--quiet"), check=True)
    a = pd.read_parquet(ref / "timeseries.parquet")
    b = pd.read_parquet(run / "timeseries.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert not (run / "checkpoint.npz").exists(), "checkpoint left after the run finished"
    fa, fb = np.load(ref / "final_state.npz"), np.load(run / "final_state.npz")
    assert np.array_equal(fa["x"], fb["x"]) and np.array_equal(fa["alive"], fb["alive"])


def test_killed_run_resumes_bit_identical(tmp_path):
    args = ["--set", "run.stop=fixed", "--set", "run.duration=0.2 ms", "--quiet"]
    ref = tmp_path / "ref"
    subprocess.run(_cmd("simulate", DEMO, "--out", str(ref), *args), check=True)
    run = tmp_path / "run"
    p = subprocess.Popen(_cmd("simulate", DEMO, "--out", str(run), "--checkpoint-every", "500",
                              *args))
    t0 = time.time()
    while not (run / "checkpoint.json").exists():
        assert p.poll() is None, "run ended before its first checkpoint"
        assert time.time() - t0 < 300
        time.sleep(0.05)
    time.sleep(0.3)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not (run / "summary.parquet").exists(), "the run finished before it was killed"
    subprocess.run(_cmd("simulate", "--resume", str(run), "--quiet"), check=True)
    a = pd.read_parquet(ref / "timeseries.parquet")
    b = pd.read_parquet(run / "timeseries.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    sa = pd.read_parquet(ref / "summary.parquet").iloc[0]
    sb = pd.read_parquet(run / "summary.parquet").iloc[0]
    for k in ("fracture_force_N", "broken_bonds_end_pct", "stiffness_N_per_mm", "n_fragments"):
        assert sa[k] == sb[k] or (np.isnan(sa[k]) and np.isnan(sb[k])), k
    fa = np.load(ref / "final_state.npz")
    fb = np.load(run / "final_state.npz")
    assert np.array_equal(fa["x"], fb["x"])
