"""The real SLURM path: a one-node cluster on this machine (slurm/scripts/slurm-up.sh),
`silcsim submit` of a small campaign, and every job's result checked.

Needs root and Debian's slurm-wlm + munge (slurm/scripts/install-slurm.sh, which CI runs
first). If the scheduler cannot start here, the test skips and says why."""
from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from helpers import silcsim_cmd as _cmd

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = ROOT / "slurm" / "scripts"
DEMO = str(ROOT / "configs" / "demo.yaml")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def slurm_cluster(tmp_path_factory):
    """A running one-node SLURM; yields the environment to talk to it."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        pytest.skip("local SLURM test: needs root to start munged/slurmctld/slurmd")
    missing = [b for b in ("slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "munged")
               if not shutil.which(b)]
    if missing:
        pytest.skip(f"local SLURM test: {', '.join(missing)} not installed; run "
                    f"`bash slurm/scripts/install-slurm.sh` (Debian slurm-wlm + munge)")
    d = tmp_path_factory.mktemp("slurm")
    env = dict(os.environ, SLURM_DIR=str(d), SLURMCTLD_PORT=str(_free_port()),
               SLURMD_PORT=str(_free_port()))
    up = subprocess.run(["bash", str(SCRIPTS / "slurm-up.sh")], env=env, capture_output=True,
                        text=True, timeout=120)
    if up.returncode != 0:
        why = " | ".join((up.stdout + up.stderr).strip().splitlines()[-6:])
        subprocess.run(["bash", str(SCRIPTS / "slurm-down.sh")], env=env,
                       capture_output=True, timeout=60)
        pytest.skip(f"local SLURM could not start (exit {up.returncode}): {why}")
    env["SLURM_CONF"] = str(d / "slurm.conf")
    print(up.stderr.strip())
    try:
        yield env
    finally:
        down = subprocess.run(["bash", str(SCRIPTS / "slurm-down.sh")], env=env,
                              capture_output=True, text=True, timeout=60)
        print(down.stdout.strip())


def test_submit_campaign_to_local_slurm(tmp_path, slurm_cluster):
    env = slurm_cluster
    camp = tmp_path / "slurm-demo.yaml"
    out = tmp_path / "results"
    camp.write_text(yaml.safe_dump({
        "name": "slurm-demo", "base": DEMO,
        "set": {"run.stop": "fixed", "run.duration": "0.03 ms"},
        "grid": {"material.cohesion": ["30 MPa", "40 MPa", "50 MPa"]},
        "output": str(out),
        "slurm": {"time": "00:10:00", "cpus_per_task": 1, "mem": "1G", "max_parallel": 2}}))
    res = subprocess.run(_cmd("submit", camp, "--partition", "debug"), env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    m = re.search(r"SLURM array (\d+)", res.stdout)
    assert m, res.stdout
    jid = m.group(1)
    man = pd.read_parquet(out / "jobs.parquet")
    assert len(man) == 3
    # wait for the array to leave the queue (and the results to appear)
    t0 = time.time()
    while True:
        q = subprocess.run(["squeue", "-h", "-j", jid, "-o", "%i %T"], env=env,
                           capture_output=True, text=True, timeout=30)
        done = sum((Path(d) / "summary.parquet").exists() for d in man["out_dir"])
        if q.returncode == 0 and not q.stdout.strip() and done == 3:
            break
        if q.returncode == 0 and not q.stdout.strip() and time.time() - t0 > 20:
            break            # left the queue without all results: checked below
        assert time.time() - t0 < 300, f"array {jid} still queued after 5 min: {q.stdout}"
        time.sleep(0.5)
    logs = sorted((out / "slurm" / "logs").glob(f"{jid}_*.out"))
    log_text = "\n".join(p.read_text() for p in logs)
    assert len(logs) == 3, log_text
    for r in man.to_dict("records"):
        s = Path(r["out_dir"]) / "summary.parquet"
        assert s.exists(), f"job {r['job_id']} has no result; SLURM logs:\n{log_text}"
        row = pd.read_parquet(s).iloc[0]
        assert row["job_id"] == r["job_id"] and row["max_rod_force_N"] > 0
        assert row["config.material.cohesion"] == r["material.cohesion_MPa"]
    assert log_text.count(": done in") == 3, log_text
    # the job-completion log saw three array tasks complete
    comp = (Path(env["SLURM_DIR"]) / "jobcomp.log").read_text()
    assert comp.count("JobState=COMPLETED") >= 3, comp
    st = json.loads(subprocess.run(_cmd("status", out, "--json"), env=env,
                                   capture_output=True, text=True).stdout)
    assert st["counts"]["done"] == 3 and st["counts"]["failed"] == 0
    # everything is done: a second submit has nothing to send
    again = subprocess.run(_cmd("submit", camp), env=env, capture_output=True, text=True)
    assert again.returncode == 0 and "nothing to submit" in again.stdout, again.stdout


def test_time_limit_checkpoints_and_resubmission_resumes(tmp_path, slurm_cluster):
    """A job longer than its time limit: SLURM's SIGUSR1 before the limit (or its SIGTERM
    at it) makes it checkpoint and stop; `silcsim submit` again resumes it, and the result
    equals an uninterrupted run of the same configuration."""
    env = slurm_cluster
    camp = tmp_path / "limit.yaml"
    out = tmp_path / "results"
    camp.write_text(yaml.safe_dump({
        "name": "limit", "base": DEMO,
        "set": {"run.stop": "fixed", "run.duration": "0.35 ms", "specimen.resolution": 0.048,
                "run.threads": 1},
        "output": str(out),
        "slurm": {"time": "00:01:00", "signal_seconds": 30, "cpus_per_task": 1,
                  "mem": "2G"}}))
    res = subprocess.run(_cmd("submit", camp, "--partition", "debug"), env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    man = pd.read_parquet(out / "jobs.parquet")
    job = Path(man["out_dir"].iloc[0])
    # meanwhile, the same configuration uninterrupted, here
    ref = tmp_path / "ref"
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(json.loads(man["config_json"].iloc[0])))
    subprocess.run(_cmd("simulate", cfg, "--out", ref, "--quiet"), check=True,
                   env=dict(env, SILCSIM_MPI="0"), timeout=900)

    def wait_queue(jid):
        t0 = time.time()
        while True:
            q = subprocess.run(["squeue", "-h", "-j", jid, "-o", "%i"], env=env,
                               capture_output=True, text=True, timeout=30)
            if q.returncode == 0 and not q.stdout.strip():
                return
            assert time.time() - t0 < 600, f"{jid} still queued after 10 min"
            time.sleep(1)

    wait_queue(re.search(r"SLURM array (\d+)", res.stdout).group(1))
    log1 = "\n".join(p.read_text() for p in (out / "slurm" / "logs").glob("*.out"))
    assert not (job / "summary.parquet").exists(), f"finished within the limit:\n{log1}"
    assert (job / "checkpoint.npz").exists(), f"no checkpoint after the limit:\n{log1}"
    assert "stopped by a signal" in (job / "log.txt").read_text()
    st = json.loads(subprocess.run(_cmd("status", out, "--json"), env=env,
                                   capture_output=True, text=True).stdout)
    assert st["counts"]["failed"] == 0 and st["counts"]["running"] == 0, st
    # resubmitted with time enough, it resumes from the checkpoint
    res = subprocess.run(_cmd("submit", camp, "--partition", "debug", "--time", "00:10:00"),
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    wait_queue(re.search(r"SLURM array (\d+)", res.stdout).group(1))
    assert (job / "summary.parquet").exists(), (job / "log.txt").read_text()
    assert "[resumed from checkpoint]" in (job / "log.txt").read_text()
    a = pd.read_parquet(ref / "timeseries.parquet")
    b = pd.read_parquet(job / "timeseries.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
