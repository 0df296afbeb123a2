"""The campaign cost model (campaign.cost) and `slurm.time: auto`."""
from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from silcsim.campaign import expand, load_campaign
from silcsim.campaign.cost import campaign_cost, job_cost
from silcsim.campaign.slurm import auto_time_limit, time_limit_seconds
from silcsim.cli import main
from silcsim.config import load_config
from silcsim.experiments.estimate import STOP_TRAVEL
from silcsim.specimen import build_specimen

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "configs" / "demo.yaml"


def test_sphere_estimate_is_close_to_the_packing():
    for sets in ([], ["specimen.resolution=0.1", "specimen.shape=sphere"]):
        cfg = load_config(DEMO, sets)
        n = build_specimen(cfg["specimen"]).n_particles
        assert job_cost(cfg)["n_particles"] == pytest.approx(n, rel=0.2)


def test_cost_follows_the_stop_rule_and_the_resolution():
    fixed = job_cost(load_config(DEMO, ["run.stop=fixed", "run.duration=2 ms"]))
    adaptive = job_cost(load_config(DEMO))
    assert adaptive["core_hours"] < fixed["core_hours"]
    assert fixed["simulated_ms"] == pytest.approx(2.0)
    # the adaptive stop's measured share of the ball's travel, not the travel's cap
    h, v = 10.0, (2 * 9.81e-3 * 100.0) ** 0.5
    assert min(STOP_TRAVEL.values()) * h / v <= adaptive["simulated_ms"] <= (
        max(STOP_TRAVEL.values()) * h / v)
    coarse = job_cost(load_config(DEMO, ["specimen.resolution=0.064"]))
    fine = job_cost(load_config(DEMO, ["specimen.resolution=0.032"]))
    # spheres x 8, steps x 2 (dt ~ R), the same simulated time: ~16x
    assert 12 < fine["particle_steps"] / coarse["particle_steps"] < 20


def test_auto_slurm_time_is_derived_from_the_largest_job(tmp_path):
    camp = load_campaign({"name": "c", "base": str(DEMO),
                          "grid": {"specimen.resolution": [0.128, 0.032]},
                          "slurm": {"time": "auto", "cpus_per_task": 2}},
                         output=str(tmp_path / "out"))
    jobs = expand(camp)
    limit = auto_time_limit(jobs, 2)
    sec = time_limit_seconds(limit)
    largest = campaign_cost(jobs)["core_hours_max"] * 3600
    assert sec >= 900 and sec % 900 == 0
    assert sec >= 3 * largest / 2 / 0.8 - 1
    assert sec < 3 * largest / 2 / 0.8 + 900


def test_expand_and_dry_run_print_the_estimate(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(f"name: c\nbase: {DEMO}\nrepeats: 2\noutput: {tmp_path / 'res'}\n"
                 "slurm: {time: auto, cpus_per_task: 1}\n")
    r = CliRunner().invoke(main, ["expand", str(p)])
    assert r.exit_code == 0, r.output
    assert "estimated cost:" in r.output and "core-h in total" in r.output
    r = CliRunner().invoke(main, ["submit", str(p), "--dry-run"])
    assert r.exit_code == 0, r.output
    assert "estimated cost:" in r.output
    assert "#SBATCH --time=0-00:15:00" in r.output


def test_arrays_are_split_at_the_clusters_max_array_size(tmp_path, monkeypatch):
    import silcsim.campaign.slurm as slurm

    monkeypatch.setattr(slurm, "cluster_max_array_size", lambda: 3)
    p = tmp_path / "c.yaml"
    p.write_text(f"name: c\nbase: {DEMO}\nrepeats: 7\noutput: {tmp_path / 'res'}\n")
    r = CliRunner().invoke(main, ["submit", str(p), "--dry-run"])
    assert r.exit_code == 0, r.output
    assert "MaxArraySize is 3" in r.output
    assert r.output.count("# sbatch --parsable") == 3          # 3 + 3 + 1 tasks
