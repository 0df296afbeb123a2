"""Every campaign in campaigns/ -> the figures its report draws: a figure that silently
disappears (a renamed key, a dispatch rule that no longer fires) fails here.

The campaigns are expanded and written exactly as `silcsim run` would (manifest,
campaign.json), and each job gets a synthetic summary (and time series) instead of a run,
so the test takes seconds; the figures are drawn from those."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_report_synth import timeseries

from silcsim.campaign import expand, load_campaign
from silcsim.campaign.expand import write_manifest
from silcsim.config import flatten
from silcsim.report import load_study
from silcsim.report.figures import make_figures

ROOT = Path(__file__).resolve().parent.parent

SILC_SINGLE = {"fig4.1b_force_histories_of_specimens", "fig4.2_force_time_filtered",
               "fig4.3_force_deformation_stiffness",
               "fig4.4_force_bonds_energy_time"}
SIZE = {"fig5.5_fracture_force_vs_size", "fig5.6_stiffness_vs_size",
        "fig5.7_energy_cdf_by_size", "breakage_e50_vs_size"}
BY_SIZE_VS_MEASURED = {"fig6.4-8.2_fracture_force_by_size_cylinder",
                       "fig8.3_experiment_vs_dem_parity"}
EXPECTED = {
    "demo": SILC_SINGLE | {"sweep_material_cohesion", "sweep_ball_drop_height",
                           "energy_cdf_by_group"},
    "resolution-quick": SILC_SINGLE | {"fig5.2_fracture_force_vs_resolution",
                                       "fig5.3_energy_cdf_by_resolution",
                                       "fig5.4_stiffness_vs_resolution"},
    "size-quick": SILC_SINGLE | SIZE,
    "cracks-quick": SILC_SINGLE | {"fig7.2_fracture_force_vs_damage",
                                   "fig7.3_fracture_force_vs_fsa",
                                   "fig7.4_fracture_force_vs_nfsa",
                                   "fig7.5-7.9_force_histories_by_cracks",
                                   "energy_cdf_by_group"},
    "grades-quick": SILC_SINGLE | {"fig7.15_fracture_force_vs_grade",
                                   "fig7.16_force_history_by_grade", "energy_cdf_by_group"},
    "calibration-quick": {"fig3.11_calibration_fits", "fig3.3_yc_vs_yb", "fig3.4_yt_vs_yb",
                          "fig3.7_ucs_vs_cb", "fig3.8_uts_vs_cb"},
    "ucs-y-quick": SILC_SINGLE | {
        "fig5.8_fracture_force_vs_ucs", "fig5.9_fracture_force_vs_y",
        "fig5.10_fracture_force_surface", "fig5.11_stiffness_vs_ucs", "fig5.12_stiffness_vs_y",
        "fig5.13_stiffness_surface", "fig5.14_specific_energy_vs_ucs",
        "fig5.15_specific_energy_vs_y", "fig5.16_specific_energy_surface",
        "fig5.17_energy_cdf_ucs_y"},
    "barbosa-vertical-cylinders-quick": SILC_SINGLE | SIZE | BY_SIZE_VS_MEASURED,
    "barbosa-horizontal-cylinders-quick": SILC_SINGLE | SIZE | BY_SIZE_VS_MEASURED,
    "force-calibration-quick": SILC_SINGLE | {"fig8.1_fracture_force_vs_cohesion",
                                              "sweep_material_cohesion", "energy_cdf_by_group"},
    # no measured sphere forces ship (the thesis gives them only as plots)
    "barbosa-spheres-quick": SILC_SINGLE | SIZE,
    "energy-quick": SILC_SINGLE | {"breakage_t10_vs_energy", "sweep_ball_drop_height",
                                   "energy_cdf_by_group"},
    "tavares-size-quick": SILC_SINGLE | SIZE,
    "dwt-quick": SILC_SINGLE | {"breakage_t10_vs_energy", "sweep_ball_specific_energy",
                                "energy_cdf_by_group"},
    "target-impact-quick": SILC_SINGLE | SIZE | {"breakage_t10_vs_energy",
                                                 "breakage_probability_vogel_peukert",
                                                 "sweep_target_speed"},
    "packers-quick": SILC_SINGLE | {"fig5.2_fracture_force_vs_resolution",
                                    "fig5.3_energy_cdf_by_resolution",
                                    "fig5.4_stiffness_vs_resolution"},
    "packers-ucs-quick": {"fig3.11_calibration_fits"},
}


# the synthetic campaigns' breakage parameters (recovered from them below)
JK_A, JK_B = 50.0, 1.5
TAVARES_EINF, TAVARES_D0, TAVARES_PHI = 40.0, 5.0, 1.2
VP_F, VP_WMIN = 10.0, 50.0          # Vogel-Peukert fMat (kg/(J m)), Wm,min (J/kg)


def _measures(cfg: dict, repeat: int, rng) -> dict:
    m = cfg["material"]
    if cfg["experiment"] in ("ucs", "tension"):
        nu, tan = m["poisson_ratio"], m["tan_angle"]
        s = m["cohesion"] * (1.85 / (1.46 + tan) if cfg["experiment"] == "ucs"
                             else 0.286 / (0.471 + tan))
        return {"youngs_modulus_MPa": m["youngs_modulus"] * 0.568 / (1 + 0.236 * nu)
                * (1 + 0.01 * rng.standard_normal()),
                ("ucs_MPa" if cfg["experiment"] == "ucs" else "uts_MPa"):
                    s * (1 + 0.01 * rng.standard_normal()),
                "peak_reached": True}
    sc, b = cfg["specimen"], cfg["ball"]
    D = sc["diameter"] if sc["shape"] in ("cylinder", "sphere") else 10.0
    L = sc["length"] if sc["shape"] == "cylinder" else D
    d0 = float(np.cbrt(6.0 / np.pi * 0.6 * np.pi * D * D * L / 4.0))   # equivalent diameter
    ecs = b["mass"] * cfg["gravity"] * b["drop_height"] / 0.8 / 3600.0   # kWh/t
    if cfg["experiment"] == "drop_weight" and b["specific_energy"]:
        ecs = b["specific_energy"] / 3600.0
    lfm = 0.3
    if cfg["experiment"] == "target_impact":
        W = 0.5 * cfg["target"]["speed"] ** 2                            # J/kg
        ecs = W / 3600.0
        S = 1.0 - np.exp(-VP_F * d0 * 1e-3 * max(W - VP_WMIN, 0.0))
        lfm = 0.3 if rng.random() < S else 0.97
    breakage = {"initial_size_mm": d0, "specific_input_energy_kWh_per_t": ecs,
                "largest_fragment_mass_fraction": lfm,
                "t10_pct": JK_A * (1 - np.exp(-JK_B * ecs)) + rng.normal(0, 1.0),
                "t10_resolved": True,
                "specific_fracture_energy_J_per_kg": float(
                    TAVARES_EINF * (1 + (TAVARES_D0 / d0) ** TAVARES_PHI)
                    * np.exp(rng.normal(0.0, 0.3)))}
    f = 10.0 * m["cohesion"] * (1 + 0.1 * rng.standard_normal())
    return {"fracture_force_N": f, "max_rod_force_N": f, "fractured": True,
            "stiffness_N_per_mm": 5000.0 * (1 + 0.05 * rng.standard_normal()),
            "deformation_at_peak_mm": 0.15, "broken_bonds_end_pct": 25.0,
            "damage_pct": 2.0 * cfg["specimen"]["cracks"]["count"] / 30,
            "fsa_mm2": 2.0 * cfg["specimen"]["cracks"]["count"], "nfsa_mm2": 500.0,
            "n_fragments": 40, "n_major_fragments": 2,
            "grade_achieved": cfg["specimen"]["phases"]["grade"],
            "time_of_first_contact_ms": 0.05, **breakage}


def synthesize(campaign: Path, out: Path) -> Path:
    """The campaign's results folder with a synthetic result in every job folder."""
    camp = load_campaign(campaign, output=out)
    jobs = expand(camp)
    write_manifest(camp, jobs)
    rng = np.random.default_rng(7)
    for j in jobs:
        j.out_dir.mkdir(parents=True, exist_ok=True)
        row = {f"config.{k}": v for k, v in flatten(j.config).items()}
        row.update({"job_id": j.job_id, "status": "done", "n_particles": 600,
                    "n_bonds": 2000, "specimen_mass_g": 0.8, "wall_time_s": 1.0})
        row.update(_measures(j.config, j.repeat, rng))
        row = {k: (json.dumps(v) if isinstance(v, (list, dict)) else v)
               for k, v in row.items()}
        pq.write_table(pa.Table.from_pylist([row]), j.out_dir / "summary.parquet")
        if j.config["experiment"] in ("silc", "drop_weight", "target_impact"):
            ts = timeseries(row["fracture_force_N"], seed=j.index)
            pq.write_table(pa.Table.from_pandas(ts, preserve_index=False),
                           j.out_dir / "timeseries.parquet")
    return out


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_campaign_draws_its_figures(tmp_path, name):
    d = synthesize(ROOT / "campaigns" / f"{name}.yaml", tmp_path / name)
    study = load_study(d)
    assert study.n_done == study.n_jobs > 0
    figs, skipped = make_figures(study, tmp_path / "report")
    names = {f.name for f in figs}
    assert names == EXPECTED[name], (sorted(names), skipped)
    for f in figs:
        assert f.path.stat().st_size > 1000 and f.csv.exists(), f.name


def test_every_campaign_is_covered():
    """A new quick campaign needs its expected figures here (thesis forms share them)."""
    quick = {p.stem for p in (ROOT / "campaigns").glob("*.yaml")
             if not p.stem.endswith("-thesis")}
    missing = quick - set(EXPECTED)
    assert not missing, f"campaigns without an expected figure set: {sorted(missing)}"


def test_energy_campaign_stats_carry_the_jk_fit_of_its_runs(tmp_path):
    """stats.parquet's jk_* columns are the JK fit of the campaign's runs (one size class
    here), and they recover the parameters the synthetic t10 values were drawn from."""
    from silcsim.analysis.breakage import fit_jk

    st = load_study(synthesize(ROOT / "campaigns" / "energy-quick.yaml", tmp_path / "e"))
    row = st.stats.iloc[0]
    direct = fit_jk(st.done["specific_input_energy_kWh_per_t"], st.done["t10_pct"])
    assert (st.stats["jk_A_pct"] == direct["A"]).all()
    assert row["jk_b_t_per_kWh"] == direct["b"] and row["jk_Ab"] == direct["Ab"]
    assert row["jk_n"] == len(st.done) == 12
    for k, v in (("jk_A_pct", JK_A), ("jk_b_t_per_kWh", JK_B), ("jk_Ab", JK_A * JK_B)):
        assert abs(row[k] - v) < 4 * row[k + "_se"], (k, row[k], row[k + "_se"])
    # the report's table shows that one fit, with its standard errors
    from silcsim.report.report import breakage_table

    tab = breakage_table(st)
    assert len(tab) == 1 and tab["points"].iloc[0] == 12
    assert tab["model"].iloc[0].startswith("JK") and " ± " in tab["p3"].iloc[0]


def test_size_campaign_stats_carry_the_e50_size_fit(tmp_path):
    """The tavares_* columns are the fit of E50(d) over the per-size log-normal E50s."""
    from silcsim.analysis.breakage import fit_e50_size
    from silcsim.report.aggregate import tavares_sizes

    st = load_study(synthesize(ROOT / "campaigns" / "tavares-size-quick.yaml", tmp_path / "t"))
    sizes = [c for c in st.group_columns if c.startswith("specimen.")]
    per = tavares_sizes(st.done, sizes)
    assert len(per) == 5 and (per["n"] == 3).all()
    assert np.all(np.diff(per["size_mm"]) > 0)
    f = fit_e50_size(per["size_mm"], per["E50_J_per_kg"], per["E50_J_per_kg_se"])
    assert (st.stats["tavares_Einf_J_per_kg"] == f["Einf"]).all()
    assert (st.stats["tavares_phi"] == f["phi"]).all() and f["n"] == 5
    # smaller specimens need more energy per mass (the synthetic E50 falls with size)
    assert per["E50_J_per_kg"].iloc[0] > per["E50_J_per_kg"].iloc[-1]


def test_target_campaign_stats_carry_the_vogel_peukert_fit(tmp_path):
    # outcomes drawn from S = 1 - exp(-fMat x (W - Wmin)): the fit per size recovers them
    out = synthesize(ROOT / "campaigns" / "target-impact-quick.yaml", tmp_path / "res")
    st = load_study(out).stats.drop_duplicates("vp_f_mat_kg_per_J_m")
    assert len(st) == 2
    for _, r in st.iterrows():
        assert abs(r["vp_f_mat_kg_per_J_m"] - VP_F) < 3 * r["vp_f_mat_kg_per_J_m_se"]
        # (Wm,min near a data level, where the likelihood has a kink: its SE can be tiny;
        # the levels are 8-10 J/kg apart there)
        assert abs(r["vp_W_min_J_per_kg"] - VP_WMIN) < max(3 * r["vp_W_min_J_per_kg_se"], 12.0)
