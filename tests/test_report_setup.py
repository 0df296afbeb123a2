"""The report says what produced its numbers (report.setup)."""
from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
from click.testing import CliRunner

from silcsim.cli import main

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "configs" / "demo.yaml")


def test_report_and_stats_carry_the_set_up(tmp_path):
    camp = tmp_path / "c.yaml"
    camp.write_text(f"name: c\nbase: {DEMO}\ngrid: {{material.cohesion: [20 MPa, 30 MPa]}}\n"
                    f"output: {tmp_path / 'res'}\n")
    r = CliRunner().invoke(main, ["run", str(camp), "--quiet", "-j", "2"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["report", str(camp)])
    assert r.exit_code == 0, r.output
    md = (tmp_path / "res" / "report" / "report.md").read_text()
    html = (tmp_path / "res" / "report" / "report.html").read_text()
    for text in ("## Set-up", "| Resolution Rmax/L | 0.128 |", "Spheres per job",
                 "Cb 20-30 MPa", "kinematic ball", "Stop rule | adaptive", "fracture_over",
                 "| silcsim | 0.1.0"):
        assert text in md, text
    assert "<h2>Set-up</h2>" in html and "Spheres per job" in html
    meta = pq.read_schema(tmp_path / "res" / "stats.parquet").metadata
    setup = json.loads(meta[b"silcsim.setup"])
    assert setup["Resolution Rmax/L"] == "0.128" and "Bonds per job" in setup
