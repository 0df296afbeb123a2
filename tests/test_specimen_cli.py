"""`silcsim specimen CONFIG --out FILE [--json]`."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest
from click.testing import CliRunner

from silcsim.cli import main
from silcsim.cli.specimen_cmd import _fallback_load
from silcsim.specimen import build_specimen, load_npz, read_geo

CONFIG = """\
specimen:
  shape: cylinder
  diameter: 6 mm
  length: 6 mm
  axis: z
  resolution: 0.08
  seed: 7
  cracks: {count: 12, side_min: 0.6 mm, side_max: 1.0 mm}
  phases: {grade: 0.25, grains: 30, weak_factor: 0.5}
"""


def _all_output(result) -> str:
    """stdout and stderr as the terminal shows them (click's CliRunner mixes them)."""
    return result.output or ""


@pytest.fixture()
def cfg_file(tmp_path):
    p = tmp_path / "spec.yaml"
    p.write_text(CONFIG)
    return p


def test_cli_json_and_outputs(cfg_file, tmp_path):
    runner = CliRunner()
    out = tmp_path / "s.npz"
    r = runner.invoke(main, ["specimen", str(cfg_file), "--out", str(out), "--json"])
    assert r.exit_code == 0, _all_output(r)
    data = json.loads(r.stdout.strip().splitlines()[-1])
    for k in ("n_particles", "n_bonds", "solid_fraction", "coordination_number", "r_min_mm",
              "r_max_mm", "pack_seconds", "damage_pct", "fsa_mm2", "grade_achieved"):
        assert k in data, k
    assert data["r_max_mm"] == pytest.approx(0.48) and data["r_min_mm"] == pytest.approx(0.12)
    assert abs(data["grade_achieved"] - 0.25) <= 0.02 and data["damage_pct"] > 0
    assert data["fsa_mm2"] == pytest.approx(0.64 * 12)
    s = load_npz(out)
    assert s.n_particles == data["n_particles"] and s.n_bonds == data["n_bonds"]
    # .geo and .vtu too; the same seed gives the same specimen
    geo = tmp_path / "s.geo"
    r = runner.invoke(main, ["specimen", str(cfg_file), "--out", str(geo)])
    assert r.exit_code == 0 and "wrote" in r.output
    g = read_geo(geo)
    assert g.n_particles == s.n_particles and (g.bonds == s.bonds).all()
    vtu = tmp_path / "s.vtu"
    r = runner.invoke(main, ["specimen", str(cfg_file), "--out", str(vtu)])
    assert r.exit_code == 0
    assert ET.parse(vtu).getroot().tag == "VTKFile"


def test_cli_overrides(cfg_file, tmp_path):
    r = CliRunner().invoke(main, ["specimen", str(cfg_file), "--out", str(tmp_path / "o.npz"),
                                  "--json", "--set", "specimen.cracks.count=0",
                                  "--set", "specimen.phases.grade=0"])
    assert r.exit_code == 0, _all_output(r)
    data = json.loads(r.stdout.strip().splitlines()[-1])
    assert data["damage_pct"] == 0 and data["grade_achieved"] == 0


@pytest.mark.parametrize("override,key", [
    ("specimen.diameter=-6", "specimen.diameter"),
    ("specimen.resolution=0.9", "specimen.resolution"),
    ("specimen.shape=pyramid", "specimen.shape"),
    ("specimen.phases.grade=1.2", "specimen.phases.grade"),
])
def test_cli_bad_input_one_line_no_traceback(cfg_file, tmp_path, override, key):
    r = CliRunner().invoke(main, ["specimen", str(cfg_file), "--out", str(tmp_path / "o.geo"),
                                  "--set", override])
    text = _all_output(r)
    assert r.exit_code != 0
    assert "Traceback" not in text
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and key in lines[0]


def test_cli_non_watertight_mesh(tmp_path):
    import numpy as np
    import trimesh

    m = trimesh.creation.box(extents=(4, 4, 4))
    m.update_faces(np.arange(len(m.faces)) != 0)
    m.export(tmp_path / "open.stl")
    cfg = tmp_path / "m.yaml"
    cfg.write_text("specimen:\n  shape: mesh\n  mesh: open.stl\n  r_max: 0.5 mm\n")
    r = CliRunner().invoke(main, ["specimen", str(cfg), "--out", str(tmp_path / "o.geo")])
    text = _all_output(r)
    assert r.exit_code != 0 and "Traceback" not in text
    assert text.strip().startswith("error: specimen.mesh") and "watertight" in text


def test_cli_bad_paths(cfg_file, tmp_path):
    runner = CliRunner()
    for args in (["specimen", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "a.geo")],
                 ["specimen", str(cfg_file), "--out", str(tmp_path / "a.txt")],
                 ["specimen", str(cfg_file), "--out", str(tmp_path / "no" / "a.geo")]):
        r = runner.invoke(main, args)
        text = _all_output(r)
        assert r.exit_code != 0 and "Traceback" not in text
        assert text.strip().startswith("error: ") and len(text.strip().splitlines()) == 1


def test_fallback_yaml_loader(cfg_file):
    """Without silcsim.config the command reads plain YAML and its `specimen` block."""
    raw = _fallback_load(cfg_file, ["specimen.seed=3", "specimen.cracks.count=0"])
    block = raw["specimen"]
    assert block["seed"] == 3 and block["diameter"] == "6 mm"
    s = build_specimen(block)                      # unit strings are read as lengths
    assert s.meta["r_max"] == pytest.approx(0.48) and s.meta["n_cracks"] == 0
