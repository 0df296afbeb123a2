"""Campaigns: expansion and validation, manifests, the local runner (failures, SIGKILL and
resume), SLURM scripts (dry run, a stand-in sbatch, run-job with an index file)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from helpers import cli
from helpers import silcsim_cmd as _cmd

from silcsim.campaign import expand, load_campaign, manifest_frame, read_summaries
from silcsim.config import config_hash, load_config
from silcsim.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "configs" / "demo.yaml")
QUICK = {"run.stop": "fixed", "run.duration": "0.03 ms"}


def write_campaign(folder: Path, name: str = "camp", **body) -> Path:
    data = {"name": name, "base": DEMO, "set": dict(QUICK)}
    data.update(body)
    data.setdefault("output", str(folder / f"{name}-results"))
    p = folder / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """Run one quick job in this process first, so the numba cache is filled and the
    pool workers only load it (a cold cache costs each worker ~30 s of compiling)."""
    from silcsim.experiments import run_job

    run_job(load_config(DEMO, QUICK), tmp_path_factory.mktemp("warm"), progress=False)


# ------------------------------------------------------------------ expansion

def test_grid_zip_repeats_counts_and_seeds(tmp_path):
    p = write_campaign(tmp_path, grid={"material.cohesion": ["30 MPa", "40 MPa"],
                                       "specimen.cracks.count": [0, 5, 10]},
                       zip={"ball.drop_height": ["50 mm", "100 mm"],
                            "ball.radius": ["10 mm", "25.4 mm"]},
                       repeats=3)
    camp = load_campaign(p)
    jobs = expand(camp)
    assert len(jobs) == camp.n_jobs == 2 * 3 * 2 * 3
    assert len({j.job_id for j in jobs}) == len(jobs)
    assert [j.index for j in jobs] == list(range(len(jobs)))
    # repeats: demo.yaml's seed 1 + r; zip rows stay paired
    assert sorted({j.seed for j in jobs}) == [1, 2, 3]
    for j in jobs:
        assert j.config["specimen"]["seed"] == 1 + j.repeat
        pair = (j.config["ball"]["drop_height"], j.config["ball"]["radius"])
        assert pair in {(50.0, 10.0), (100.0, 25.4)}
        assert j.config["run"]["stop"] == "fixed" and j.config["run"]["duration"] == 0.03
        assert j.out_dir == camp.output / "jobs" / j.job_id
    df = manifest_frame(camp, jobs)
    assert list(df.columns[:5]) == ["job_id", "index", "point", "repeat", "seed"]
    for col in ("material.cohesion_MPa", "specimen.cracks.count", "ball.drop_height_mm",
                "ball.radius_mm", "config_json", "out_dir", "label"):
        assert col in df.columns, col
    assert sorted(df["material.cohesion_MPa"].unique()) == [30.0, 40.0]
    assert df.groupby(["material.cohesion_MPa", "specimen.cracks.count",
                       "ball.drop_height_mm"]).size().eq(3).all()


def test_grid_list_is_a_union_of_products(tmp_path):
    p = write_campaign(tmp_path, grid=[
        {"material.youngs_modulus": ["2 GPa", "3 GPa"], "material.poisson_ratio": [0.2, 0.3]},
        {"material.cohesion": ["20 MPa", "30 MPa", "40 MPa"]}])
    jobs = expand(load_campaign(p))
    assert len(jobs) == 4 + 3
    # keys not swept by a sub-grid keep the base value
    assert {j.config["material"]["cohesion"] for j in jobs[:4]} == {37.2}
    assert {j.config["material"]["youngs_modulus"] for j in jobs[4:]} == {3350.0}


def test_ids_are_stable_config_hashes_and_local_to_edits(tmp_path):
    grid = {"material.cohesion": ["30 MPa", "40 MPa", "50 MPa"]}
    p = write_campaign(tmp_path, grid=grid, repeats=2)
    a = expand(load_campaign(p))
    b = expand(load_campaign(p))
    assert [j.job_id for j in a] == [j.job_id for j in b]
    # the id is the hash of the resolved config, the same job_id `silcsim simulate` writes
    ref = load_config(DEMO, {**QUICK, "material.cohesion": "40 MPa", "specimen.seed": 2})
    assert a[3].job_id == config_hash(ref) and a[3].config == ref
    # editing one grid value changes only the ids of that value's jobs
    p2 = write_campaign(tmp_path, name="camp2", grid={
        "material.cohesion": ["30 MPa", "45 MPa", "50 MPa"]}, repeats=2,
        output=str(tmp_path / "camp-results"))
    c = expand(load_campaign(p2))
    changed = [i for i, (x, y) in enumerate(zip(a, c)) if x.job_id != y.job_id]
    assert changed == [2, 3]
    # the results folder does not enter the id
    p3 = write_campaign(tmp_path, name="camp3", grid=grid, repeats=2,
                        output=str(tmp_path / "elsewhere"))
    assert [j.job_id for j in expand(load_campaign(p3))] == [j.job_id for j in a]


def test_swept_seed_and_inline_base(tmp_path):
    inline = {"base": str(Path(os.path.relpath(DEMO, tmp_path))), "specimen": {"seed": 7}}
    p = write_campaign(tmp_path, base=inline, grid={"specimen.seed": [3, 4, 5]})
    jobs = expand(load_campaign(p))
    assert [j.seed for j in jobs] == [3, 4, 5]
    assert jobs[0].config["specimen"]["resolution"] == 0.128     # from demo.yaml via base
    p = write_campaign(tmp_path, base=inline, repeats=2)
    assert [j.seed for j in expand(load_campaign(p))] == [7, 8]


BAD = [
    ({"gird": {"material.cohesion": [1]}}, "gird", "did you mean grid"),
    ({"zip": {"ball.drop_height": [1, 2], "ball.radius": [1, 2, 3]}}, "zip", "same length"),
    ({"grid": {"specimen.diamter": ["5 mm"]}}, "specimen.diamter", "specimen.diameter"),
    ({"grid": {"material.youngs_modulus": ["3 GPa", -1]}}, "material.youngs_modulus", "> 0"),
    ({"grid": {"material.youngs_modulus": ["3 mm"]}}, "material.youngs_modulus", ""),
    ({"set": {"ball.radiuss": 3}}, "ball.radiuss", "ball.radius"),
    ({"grid": {"specimen.cracks": [1, 2]}}, "specimen.cracks", "section"),
    ({"grid": {"material.cohesion": "30 MPa"}}, "material.cohesion", "list"),
    ({"grid": {"material.cohesion": ["30 MPa", 30]}}, "grid", "same configuration"),
    ({"repeats": 0}, "repeats", ">= 1"),
    ({"grid": {"specimen.seed": [1, 2]}, "repeats": 3}, "repeats", "specimen.seed"),
    ({"slurm": {"partition": "x", "tme": "1:00:00"}}, "slurm.tme", "slurm.time"),
    ({"slurm": {"time": "four hours"}}, "slurm.time", "time limit"),
    ({"specimen": {"resolution": 0.1}}, "specimen", "base:"),
    ({"base": "no-such-file.yaml"}, "base", "not found"),
]


@pytest.mark.parametrize("body,key,hint", BAD, ids=[b[1] + "-" + str(i) for i, b in
                                                   enumerate(BAD)])
def test_validation_errors_are_one_line_naming_the_key(tmp_path, body, key, hint):
    p = write_campaign(tmp_path, **body)
    with pytest.raises(ConfigError) as e:
        expand(load_campaign(p))
    msg = str(e.value)
    assert "\n" not in msg and key in msg and hint in msg, msg
    res = cli("expand", p)
    out = res.output.strip()
    assert res.exit_code == 3 and len(out.splitlines()) == 1, out
    assert out.startswith("error:") and key in out and "Traceback" not in out


def test_expand_cli_prints_and_writes_manifest(tmp_path):
    p = write_campaign(tmp_path, grid={"material.cohesion": ["30 MPa", "40 MPa"]}, repeats=2)
    res = cli("expand", p)
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert "4 jobs (2 points x 2 repeats)" in lines[0] and len(lines) == 6
    assert lines[1].startswith("estimated cost: ") and "core-h in total" in lines[1]
    out = tmp_path / "m.parquet"
    res = cli("expand", p, "--out", out)
    assert res.exit_code == 0, res.output
    df = pd.read_parquet(out)
    assert len(df) == 4 and df["index"].tolist() == [0, 1, 2, 3]
    for r in df.itertuples():
        assert config_hash(json.loads(r.config_json)) == r.job_id
    assert not (tmp_path / "camp-results").exists()     # expand --out runs nothing


def test_campaign_files_in_repo_expand():
    files = sorted((ROOT / "campaigns").glob("*.yaml"))
    names = {f.stem for f in files}
    for study in ("resolution", "size", "ucs-y", "cracks", "grades", "calibration",
                  "barbosa-vertical-cylinders", "barbosa-horizontal-cylinders",
                  "barbosa-spheres"):
        assert {f"{study}-quick", f"{study}-thesis"} <= names, study
    assert "demo" in names
    counts = {}
    for f in files:
        camp = load_campaign(f)
        counts[f.stem] = len(expand(camp))
        assert camp.name == f.stem
    assert counts["demo"] == 24
    assert counts["resolution-thesis"] == 8 * 30          # Table 5.1, 30 repeats
    assert counts["ucs-y-thesis"] == 350                   # 35 (UCS, Y) pairs x 10
    assert counts["cracks-thesis"] == 5 * 30 and counts["grades-thesis"] == 6 * 30
    assert counts["size-thesis"] == 5 * 30
    assert counts["calibration-thesis"] == 2 * (5 * 5 + 7 * 5)   # Table 3.2 pairs, UCS + UTS


@pytest.mark.parametrize("stem", ["calibration-quick", "demo", "cracks-quick"])
def test_repo_campaign_manifests_write_and_read_back(tmp_path, stem):
    """Every column name is unique (a swept `experiment:` once broke Parquet writing)."""
    camp = load_campaign(ROOT / "campaigns" / f"{stem}.yaml")
    jobs = expand(camp)
    out = tmp_path / "jobs.parquet"
    from silcsim.campaign import write_manifest

    write_manifest(camp, jobs, out)
    df = pd.read_parquet(out)
    assert len(df) == len(jobs) and df.columns.is_unique
    assert df["job_id"].tolist() == [j.job_id for j in jobs]
    if stem == "calibration-quick":
        assert sorted(set(df["experiment"])) == ["tension", "ucs"]


# ------------------------------------------------------------------ SLURM scripts

def test_template_ships_in_the_package():
    from silcsim.campaign.slurm import TEMPLATE, template_text

    assert TEMPLATE.parent.name == "campaign" and "{{launcher}}" in template_text()


def test_submit_dry_run_prints_command_and_script(tmp_path):
    p = write_campaign(tmp_path, grid={"material.cohesion": ["30 MPa", "40 MPa"]}, repeats=2,
                       slurm={"partition": "compute", "time": "04:00:00", "mem": "2G",
                              "max_parallel": 2, "cpus_per_task": 2,
                              "setup": ["module load python/3.11"]})
    res = cli("submit", p, "--dry-run", "--time", "00:30:00", "--account", "rock")
    assert res.exit_code == 0, res.output
    out = res.output
    assert "# sbatch --parsable " in out and "array.sh" in out
    for line in ("#SBATCH --array=0-3%2", "#SBATCH --partition=compute",
                 "#SBATCH --time=00:30:00", "#SBATCH --mem=2G", "#SBATCH --cpus-per-task=2",
                 "#SBATCH --account=rock", "#SBATCH --ntasks=1", "module load python/3.11",
                 '--index "$SLURM_ARRAY_TASK_ID" --index-file'):
        assert line in out, line
    assert "run-job" in out and "jobs.parquet" in out and "srun" not in out
    assert not (tmp_path / "camp-results").exists()      # a dry run writes nothing
    # MPI jobs launch through srun; big campaigns are split into several arrays
    p = write_campaign(tmp_path, name="mpi", grid={"material.cohesion": ["30 MPa", "40 MPa"]},
                       repeats=2, mpi_ranks=2, slurm={"array_limit": 3})
    out = cli("submit", p, "--dry-run").output
    assert "srun --mpi=pmi2 --ntasks=2" in out and "#SBATCH --ntasks=2" in out
    assert out.count("#SBATCH --array=") == 2
    assert "#SBATCH --array=0-2\n" in out and "#SBATCH --array=0\n" in out
    res = cli("submit", p, "--dry-run", "--time", "forever")
    assert res.exit_code == 3 and "time" in res.output


def test_submit_with_stand_in_sbatch_resubmits_only_unfinished(tmp_path, warm_cache,
                                                                monkeypatch):
    """A fake sbatch records what it is given; run-job then runs array task 0 the way a
    SLURM node would."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    log = tmp_path / "sbatch-calls.txt"
    (bindir / "sbatch").write_text(f"#!/bin/sh\necho \"$@\" >> {log}\necho 4242\n")
    (bindir / "sbatch").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bindir}{os.pathsep}{os.environ['PATH']}")
    p = write_campaign(tmp_path, grid={"material.cohesion": ["30 MPa", "40 MPa"]}, repeats=2)
    camp = load_campaign(p)
    jobs = expand(camp)
    # pretend jobs 0 and 2 are done
    for j in (jobs[0], jobs[2]):
        j.out_dir.mkdir(parents=True)
        pd.DataFrame([{"job_id": j.job_id}]).to_parquet(j.out_dir / "summary.parquet")
    res = cli("submit", p)
    assert res.exit_code == 0, res.output
    assert "SLURM array 4242" in res.output and "2 done" in res.output
    sub = camp.output / "slurm" / "submit-001"
    lines = (sub / "indices.txt").read_text().split()
    assert lines == ["1", jobs[1].job_id, "3", jobs[3].job_id]
    script = (sub / "array.sh").read_text()
    assert "#SBATCH --array=0-1\n" in script and os.access(sub / "array.sh", os.X_OK)
    assert log.read_text().split() == ["--parsable", str(sub / "array.sh")]
    rec = json.loads((camp.output / "slurm" / "submissions.jsonl").read_text())
    assert rec["slurm_job_id"] == "4242" and rec["jobs"] == [jobs[1].job_id, jobs[3].job_id]
    # array task 1 = line 2 of the index file = job index 3
    run = subprocess.run(_cmd("run-job", camp.manifest_path, "--index", 1, "--index-file",
                              sub / "indices.txt"), capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert (jobs[3].out_dir / "summary.parquet").exists()
    assert not (jobs[1].out_dir / "summary.parquet").exists()
    row = pd.read_parquet(jobs[3].out_dir / "summary.parquet").iloc[0]
    assert row["job_id"] == jobs[3].job_id
    # resubmitting now sends only job 1
    res = cli("submit", p)
    assert res.exit_code == 0, res.output
    assert (camp.output / "slurm" / "submit-002" / "indices.txt").read_text() == \
        f"1 {jobs[1].job_id}\n"
    bad = subprocess.run(_cmd("run-job", camp.manifest_path, "--index", 5, "--index-file",
                              sub / "indices.txt"), capture_output=True, text=True)
    assert bad.returncode == 3 and bad.stderr.startswith("error:")


# ------------------------------------------------------------------ local runs

def test_local_run_tiny_campaign(tmp_path, warm_cache):
    p = write_campaign(tmp_path, grid={"material.cohesion": ["30 MPa", "40 MPa"]}, repeats=2)
    camp = load_campaign(p)
    jobs = expand(camp)
    res = cli("run", p, "--jobs", 2)
    assert res.exit_code == 0, res.output
    assert "4 done" in res.output and "0 failed" in res.output
    for j in jobs:
        for f in ("summary.parquet", "timeseries.parquet", "fragments.parquet",
                  "sieve.parquet", "config.yaml", "log.txt"):
            assert (j.out_dir / f).exists(), (j.index, f)
        assert not (j.out_dir / "running.json").exists()
    rows = read_summaries(camp.output)
    assert sorted(rows["job_id"]) == sorted(j.job_id for j in jobs)
    assert rows["max_rod_force_N"].gt(0).all()
    assert not rows["fractured"].astype(bool).any()   # 0.03 ms: too short to break
    assert sorted(rows["config.material.cohesion"].unique()) == [30.0, 40.0]
    assert sorted(rows["config.specimen.seed"]) == [1, 1, 2, 2]
    man = pd.read_parquet(camp.output / "jobs.parquet")
    assert len(man) == 4 and (camp.output / "campaign.json").exists()
    # a second run has nothing left to do
    t0 = time.perf_counter()
    res = cli("run", p)
    assert res.exit_code == 0 and "0 now, 4 before" in res.output, res.output
    assert time.perf_counter() - t0 < 10
    st = cli("status", camp.output)
    assert st.exit_code == 0 and "done" in st.output and " 4" in st.output, st.output
    js = json.loads(cli("status", camp.output, "--json").output)
    assert js["counts"]["done"] == 4 and js["counts"]["failed"] == 0


def test_failing_job_is_recorded_and_others_complete(tmp_path, warm_cache):
    # one point asks for a time step far above the stability limit
    p = write_campaign(tmp_path, zip={"run.dt": [None, "0.01 ms", None],
                                      "material.cohesion": ["30 MPa", "40 MPa", "50 MPa"]})
    camp = load_campaign(p)
    jobs = expand(camp)
    res = cli("run", p, "--jobs", 2)
    assert res.exit_code == 1, res.output
    assert "2 done" in res.output and "1 failed" in res.output
    good = [j for j in jobs if j.config["run"]["dt"] is None]
    bad = [j for j in jobs if j.config["run"]["dt"] is not None]
    for j in good:
        assert (j.out_dir / "summary.parquet").exists()
        assert not (j.out_dir / "error.json").exists()
    for j in bad:
        assert not (j.out_dir / "summary.parquet").exists()
        err = json.loads((j.out_dir / "error.json").read_text())
        assert err["error"].startswith("run.dt:") and "\n" not in err["error"]
        assert err["attempts"] == 1 and Path(err["log"]).exists()
        assert "Traceback" in Path(err["log"]).read_text()
    st = cli("status", camp.output)
    assert "failed" in st.output and "run.dt:" in st.output
    assert st.output.count("[index") == 1
    # failed jobs are skipped (still failing the campaign) unless --retry-failed
    res = cli("run", p)
    assert res.exit_code == 1 and "--retry-failed" in res.output
    assert json.loads((bad[0].out_dir / "error.json").read_text())["attempts"] == 1
    res = cli("run", p, "--retry-failed", "--jobs", 1)
    assert res.exit_code == 1
    assert json.loads((bad[0].out_dir / "error.json").read_text())["attempts"] == 2


def _group_alive(pgid: int) -> bool:
    """Does any live (non-zombie) process of process group pgid remain?"""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            return True
    return False


def _done(camp_out: Path) -> int:
    return len(list((camp_out / "jobs").glob("*/summary.parquet")))


def test_sigkill_mid_campaign_then_resume_matches_uninterrupted_run(tmp_path, warm_cache):
    p = write_campaign(tmp_path, grid={"material.cohesion": ["30 MPa", "40 MPa"]}, repeats=3)
    camp = load_campaign(p)
    jobs = expand(camp)
    assert len(jobs) == 6
    env = dict(os.environ)
    proc = subprocess.Popen(_cmd("run", p, "--jobs", 2, "--quiet"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    t0 = time.time()
    while _done(camp.output) < 1:
        assert proc.poll() is None, "the campaign ended before it could be killed"
        assert time.time() - t0 < 180, "no job finished within 3 minutes"
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)        # the runner and its workers, mid-job
    proc.wait()
    t1 = time.time()
    while _group_alive(proc.pid):              # SIGKILL is delivered asynchronously
        assert time.time() - t1 < 30, "the killed workers are still alive"
        time.sleep(0.02)
    n_killed = _done(camp.output)
    assert 1 <= n_killed < 6, n_killed
    for j in jobs:                              # nothing recorded as failed by the kill
        assert not (j.out_dir / "error.json").exists()
    states = json.loads(cli("status", camp.output, "--json").output)["counts"]
    assert states["done"] == n_killed and states["failed"] == 0 and states["running"] == 0
    # run again: finishes the rest only
    res = subprocess.run(_cmd("run", p, "--jobs", 2, "--quiet"), capture_output=True,
                         text=True, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"({6 - n_killed} now, {n_killed} before)" in res.stdout, res.stdout
    # the same campaign, uninterrupted, in another folder
    ref = tmp_path / "reference"
    res = subprocess.run(_cmd("run", p, "--jobs", 2, "--quiet", "--results", ref),
                         capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    a = read_summaries(camp.output).set_index("job_id")
    b = read_summaries(ref).set_index("job_id")
    assert len(a) == len(b) == 6 and a.index.is_unique
    assert sorted(a.index) == sorted(j.job_id for j in jobs) == sorted(b.index)
    assert (a.loc[b.index, "max_rod_force_N"].to_numpy()
            == b["max_rod_force_N"].to_numpy()).all()
    assert (a.loc[b.index, "broken_bonds_end_pct"].to_numpy()
            == b["broken_bonds_end_pct"].to_numpy()).all()
    dirs = sorted(d.name for d in (camp.output / "jobs").iterdir() if d.is_dir())
    assert dirs == sorted(j.job_id for j in jobs)
    assert not list(camp.output.rglob(".*tmp*")), "temporary files left behind"
    assert not list(camp.output.rglob("running.json"))


def test_fast_repeat_paths_give_the_exact_ids_and_json(tmp_path):
    """expand hashes the repeats of a point and writes their manifest JSON from one
    template (campaign.expand, config.loader.seed_json_template): the same 12 characters
    and the same text as config_hash / json.dumps of each job's config."""
    from silcsim.campaign import manifest_frame

    for f in ("demo.yaml", "cracks-quick.yaml", "energy-quick.yaml"):
        c = load_campaign(ROOT / "campaigns" / f, output=str(tmp_path / f))
        jobs = expand(c)
        assert all(config_hash(j.config) == j.job_id for j in jobs)
        df = manifest_frame(c, jobs)
        assert all(a == json.dumps(j.config, sort_keys=True)
                   for a, j in zip(df["config_json"], jobs))


def test_grid_points_resolve_as_whole_configs(tmp_path):
    """A grid point converts only its swept values (config.resolve_changed); its config is
    the one resolve() gives the whole raw config of the point, for every kind of field."""
    from silcsim.campaign.expand import _apply, _points
    from silcsim.config import resolve

    f = tmp_path / "c.yaml"
    f.write_text(
        "name: g\nbase: " + str(Path(__file__).resolve().parents[1] / "configs/demo.yaml")
        + "\ngrid:\n  material.cohesion: [30 MPa, 40000 kPa]\n  ball.mode: [kinematic, dynamic]"
        "\n  specimen.seed: [3, 4]\n  run.dt_factor: [0.1, 0.2]\n"
        "  output.snapshot_times: [[], [0.1 ms]]\n")
    camp = load_campaign(f, output=tmp_path / "out")
    jobs = expand(camp)
    assert len(jobs) == 32
    base = _apply(camp.base, camp.set)
    from silcsim.campaign.expand import config_jsons
    from silcsim.config import config_hash
    from silcsim.config.loader import seed_json_template

    for j, vals, js in zip(jobs, _points(camp), config_jsons(jobs)):
        whole = resolve(_apply(base, vals))
        assert j.config == whole, vals
        assert j.base_json is not None
        assert j.job_id == config_hash(whole)       # the id through the base's template
        assert js == seed_json_template(whole, sort_keys=True)(whole["specimen"]["seed"])
    # a value the cross checks refuse is still refused, naming the key
    f.write_text(f.read_text().replace("[0.1, 0.2]", "[0.1, -1]"))
    with pytest.raises(ConfigError, match="run.dt_factor"):
        expand(load_campaign(f, output=tmp_path / "out"))
