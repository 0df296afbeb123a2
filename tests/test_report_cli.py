"""`silcsim aggregate` and `silcsim report` through click's CliRunner."""
from __future__ import annotations

import pandas as pd
import pytest
from helpers import cli
from test_report_synth import make_campaign

pytest.importorskip("matplotlib")


def test_commands_are_registered():
    from silcsim.cli import report_cmd

    assert report_cmd.aggregate.name == "aggregate" and report_cmd.report.name == "report"
    r = cli("--help")
    assert "aggregate" in r.output and "report" in r.output


def test_aggregate_writes_tables_and_prints_stats(tmp_path):
    d = make_campaign(tmp_path / "c", {"material.cohesion": [30.0, 40.0]}, repeats=3)
    r = cli("aggregate", d)
    assert r.exit_code == 0, r.output
    assert "6 of 6 jobs done" in r.output
    assert "2 sweep points, grouped by material.cohesion_MPa" in r.output
    assert "Fracture force (kN)" in r.output
    res = pd.read_parquet(d / "results.parquet")
    st = pd.read_parquet(d / "stats.parquet")
    assert len(res) == 6 and len(st) == 2

    r = cli("aggregate", d, "--out", tmp_path / "t.csv")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "t.csv").is_file() and (tmp_path / "t_stats.csv").is_file()


def test_aggregate_with_figures(tmp_path):
    d = make_campaign(tmp_path / "c", {"specimen.phases.grade": [0.0, 1.0]}, repeats=3,
                      with_timeseries=True)
    r = cli("aggregate", d, "--figures")
    assert r.exit_code == 0, r.output
    assert (d / "report" / "report.html").is_file()
    assert (d / "report" / "fig7.15_fracture_force_vs_grade.png").is_file()
    assert "fig7.16_force_history_by_grade" in r.output


def test_report_formats_and_out(tmp_path):
    d = make_campaign(tmp_path / "c", {"specimen.cracks.count": [0, 30]}, repeats=2,
                      with_timeseries=True, with_sieve=True)
    r = cli("report", d, "--out", tmp_path / "rep", "--format", "pdf")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "rep" / "fig7.2_fracture_force_vs_damage.pdf").is_file()
    assert (tmp_path / "rep" / "fig7.2_fracture_force_vs_damage.csv").is_file()
    assert (tmp_path / "rep" / "report.md").is_file()
    html = (tmp_path / "rep" / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5
    r = cli("report", d, "--format", "jpg")
    assert r.exit_code != 0 and "jpg" in r.output


def test_report_with_user_experiments(tmp_path):
    d = make_campaign(tmp_path / "c", {}, repeats=2,
                      zip_keys={"specimen.diameter": [7.38, 10.18]})
    csv = tmp_path / "m.csv"
    csv.write_text("series,shape,diameter_mm,fracture_force_kN\nmine,cylinder,7.3,0.5\n"
                   "mine,cylinder,10.2,1.0\n")
    r = cli("report", d, "--experiments", csv)
    assert r.exit_code == 0, r.output
    assert "fig8.3_experiment_vs_dem_parity" in r.output


def test_empty_partial_and_missing(tmp_path):
    e = make_campaign(tmp_path / "e", {"material.cohesion": [30.0]}, repeats=2,
                      states=lambda i: "pending")
    r = cli("report", e)
    assert r.exit_code == 0, r.output
    assert "0 of 2 jobs done" in r.output and "no finished job yet" in r.output
    r = cli("aggregate", e)
    assert r.exit_code == 0 and "no finished job yet" in r.output

    p = make_campaign(tmp_path / "p", {"material.cohesion": [30.0]}, repeats=3,
                      states=lambda i: ("done", "failed", "pending")[i])
    r = cli("aggregate", p)
    assert r.exit_code == 0, r.output
    assert "1 of 3 jobs done (1 done, 1 failed, 1 pending)" in r.output

    r = cli("report", tmp_path / "nope")
    assert r.exit_code == 3
    assert r.output.strip().startswith("error: results folder not found")
    assert "Traceback" not in r.output
