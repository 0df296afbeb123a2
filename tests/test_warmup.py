"""The one-off compile: announced, done once per machine and experiment, before a
campaign's workers start (experiments.warmup)."""
from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from silcsim.cli import main
from silcsim.config import load_config
from silcsim.experiments import warmup

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "configs" / "demo.yaml")


def _cold(monkeypatch, tmp_path):
    """A machine that has not compiled: the markers live beside the cache, so an empty
    folder for them (the kernels themselves still load from the suite's cache)."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    # no pool of compiling processes: they would compile into the empty folder
    # (tests/test_precompile.py covers the pool)
    monkeypatch.setattr(warmup, "precompile", lambda configs: 0)


def test_coarse_copy_keeps_the_experiment_and_shrinks_the_run():
    cfg = load_config(DEMO, ["specimen.resolution=0.032", "specimen.cracks.count=300"])
    c = warmup.coarse_copy(cfg)
    assert c["experiment"] == cfg["experiment"] and c["ball"] == cfg["ball"]
    assert c["specimen"]["resolution"] == warmup.WARM_RESOLUTIONS[0]
    assert c["specimen"]["cracks"]["count"] == 5
    assert c["run"]["max_steps"] == warmup.WARM_STEPS
    assert cfg["specimen"]["resolution"] == 0.032     # the job's own config untouched


def test_cold_machine_announces_compiles_once_and_remembers(monkeypatch, tmp_path):
    _cold(monkeypatch, tmp_path)
    cfg = load_config(DEMO)
    assert not warmup.is_warm(cfg)
    said = []
    s = warmup.warm_up_jobs([cfg, cfg], echo=said.append)
    assert s > 0 and warmup.is_warm(cfg)
    assert sum("compiling the engine for this machine, once" in x for x in said) == 1
    assert warmup.warm_up_jobs([cfg], echo=said.append) == 0.0       # warm: nothing
    ucs = load_config(ROOT / "configs" / "calibration-ucs.yaml")
    assert not warmup.is_warm(ucs)          # another experiment compiles its own kernels


def test_simulate_and_run_say_they_compile(monkeypatch, tmp_path):
    _cold(monkeypatch, tmp_path)
    r = CliRunner().invoke(main, ["simulate", DEMO, "-o", str(tmp_path / "one"), "--quiet",
                                  "--set", "run.max_steps=100"])
    assert r.exit_code == 0, r.output
    assert "compiling the engine for this machine" in r.output
    camp = tmp_path / "c.yaml"
    camp.write_text(f"name: c\nbase: {DEMO}\nset: {{run.max_steps: 100, "
                    f"specimen.shape: sphere}}\nrepeats: 2\noutput: {tmp_path / 'res'}\n")
    r = CliRunner().invoke(main, ["run", str(camp), "-j", "2", "--quiet"])
    assert r.exit_code == 0, r.output
    assert r.output.count("compiling the engine for this machine") == 1, r.output
