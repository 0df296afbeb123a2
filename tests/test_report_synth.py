"""Synthetic campaign folders for the report tests (manifest, campaign.json, job folders
with summary / timeseries / sieve / error files), built without running the engine; and
checks that the builder writes what the campaign runner writes."""
from __future__ import annotations

import copy
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from silcsim.campaign.expand import swept_column
from silcsim.config import config_hash, flatten, load_config, set_dotted

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "configs" / "demo.yaml"
SIEVES = [0.106, 0.15, 0.212, 0.3, 0.425, 0.6, 0.85, 1.18, 1.7, 2.36, 3.35, 4.75, 6.7, 9.5,
          13.2, 19.0]

_BASE = None


def base_config() -> dict:
    global _BASE
    if _BASE is None:
        _BASE = load_config(str(DEMO))
    return copy.deepcopy(_BASE)


def default_measures(values: dict, repeat: int, rng) -> dict:
    f = 1000.0 + 10.0 * repeat + rng.normal(0, 20)
    return {"fracture_force_N": f, "stiffness_N_per_mm": 5000.0 + rng.normal(0, 100),
            "specific_fracture_energy_J_per_kg": float(np.exp(rng.normal(np.log(80), 0.3))),
            "deformation_at_peak_mm": 0.15, "broken_bonds_end_pct": 25.0,
            "damage_pct": 0.0, "fsa_mm2": 0.0, "nfsa_mm2": 500.0 + rng.normal(0, 10),
            "n_fragments": 40, "n_major_fragments": 2, "grade_achieved": 0.0,
            "time_of_first_contact_ms": 0.05}


def timeseries(peak_N: float, t_contact=0.05, t_peak=0.2, n=1500, n_bonds=2000, seed=0):
    """A triangle-ish pulse with a little ringing: contact, linear rise, drop."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.4, n)
    f = np.where(t < t_contact, 0.0,
                 np.where(t < t_peak, peak_N * (t - t_contact) / (t_peak - t_contact),
                          peak_N * np.exp(-(t - t_peak) / 0.02)))
    f = np.clip(f, 0, None)
    raw = f + 0.02 * peak_N * np.sin(2 * np.pi * t / 0.004) * (t > t_contact) \
        + rng.normal(0, 0.005 * peak_N, n) * (t > t_contact)
    v = 1.4
    y = 30.0 - v * t
    broken = np.where(t < t_peak, 0.02 * (t - t_contact).clip(0) / (t_peak - t_contact),
                      0.02 + 0.25 * (1 - np.exp(-(t - t_peak) / 0.02)))
    intact = np.round(n_bonds * (1 - broken))
    bond_e = 0.5 * f * (v * (t - t_contact)).clip(0) * 0.5
    ke = np.where(t > t_peak, 20 * (1 - np.exp(-(t - t_peak) / 0.03)), 0.0)
    return pd.DataFrame({
        "time_ms": t, "rod_force_N": raw, "rod_force_filtered_N": f, "ball_force_N": f,
        "ball_y_mm": y, "intact_bonds": intact, "broken_bonds_pct": 100 * broken,
        "kinetic_energy_mJ": ke, "rotational_energy_mJ": 0.1 * ke, "bond_energy_mJ": bond_e,
        "ball_work_mJ": np.cumsum(f * v * (t[1] - t[0]))})


def sieve(d50_mm: float):
    s = np.array(SIEVES)
    p = 100 * 0.5 * (1 + np.vectorize(math.erf)((np.log(s) - math.log(d50_mm)) / (math.sqrt(2)
                                                                                  * 0.8)))
    return pd.DataFrame({"sieve_mm": s, "pct_passing": p})


def _write_parquet(df: pd.DataFrame, path: Path):
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False), path)


def make_campaign(root, swept: dict | None = None, repeats: int = 3, measures=None,
                  states=None, name: str = "synth", zip_keys: dict | None = None,
                  with_timeseries: bool = False, with_sieve: bool = False,
                  experiment: str = "silc", extra_set: dict | None = None,
                  description: str = "synthetic campaign", with_json: bool = False) -> Path:
    """A campaign results folder as `silcsim run` leaves it.

    swept: {dotted key: [values in internal units]} (the grid); zip_keys: {key: [values]}
    taken in step (crossed with the grid); measures(values, repeat, rng) -> dict of summary
    measures; states(index) -> done | failed | running | pending (default done)."""
    root = Path(root)
    (root / "jobs").mkdir(parents=True, exist_ok=True)
    swept = swept or {}
    zip_keys = zip_keys or {}
    measures = measures or default_measures
    rng = np.random.default_rng(12345)
    keys = list(swept) + list(zip_keys)
    zrows = list(zip(*zip_keys.values())) if zip_keys else [()]
    points = []
    for combo in itertools.product(*swept.values()) if swept else [()]:
        for zrow in zrows:
            points.append(dict(zip(list(swept), combo)) | dict(zip(list(zip_keys), zrow)))
    rows = []
    index = 0
    for p, vals in enumerate(points):
        for r in range(repeats):
            cfg = base_config()
            cfg["experiment"] = experiment
            for k, v in (extra_set or {}).items():
                set_dotted(cfg, k, v)
            for k, v in vals.items():
                set_dotted(cfg, k, v)
            cfg["specimen"]["seed"] = r
            jid = config_hash(cfg)
            out = root / "jobs" / jid
            out.mkdir(exist_ok=True)
            st = states(index) if states else "done"
            label = ", ".join(f"{k}={v}" for k, v in vals.items()) + f", seed={r}"
            row = {"job_id": jid, "index": index, "point": p, "repeat": r, "seed": r}
            for k in keys:
                v = vals[k]
                row[swept_column(k)] = json.dumps(v) if isinstance(v, list) else v
            row.update({"label": label, "experiment": experiment, "mpi_ranks": 1,
                        "out_dir": str(out), "config_json": json.dumps(cfg, sort_keys=True)})
            rows.append(row)
            if st == "done":
                m = measures(vals, r, rng)
                summ = {f"config.{k}": v for k, v in flatten(cfg).items()}
                summ.update({"job_id": jid, "status": "done", "n_particles": 600,
                             "n_bonds": 2000, "specimen_mass_g": 0.8, "r_max_mm": 1.28,
                             "wall_time_s": 1.0})
                summ.update(m)
                pq.write_table(pa.Table.from_pylist([summ]), out / "summary.parquet")
                if with_json:   # as the SILC experiment writes it: no config.* keys
                    (out / "summary.json").write_text(json.dumps(
                        {k: v for k, v in summ.items() if not k.startswith("config.")},
                        indent=1, default=float))
                if with_timeseries:
                    ts = timeseries(float(m.get("fracture_force_N", 1000.0)), seed=index)
                    _write_parquet(ts, out / "timeseries.parquet")
                if with_sieve:
                    sv = sieve(2.0 + 0.5 * p)
                    sv.insert(0, "job_id", jid)
                    _write_parquet(sv, out / "sieve.parquet")
            elif st == "failed":
                (out / "error.json").write_text(json.dumps(
                    {"error": f"SimulationError: blow-up at step {100 + index}",
                     "log": str(out / "log.txt"), "attempts": 1}))
            index += 1
    man = pd.DataFrame(rows)
    man.to_parquet(root / "jobs.parquet", index=False)
    (root / "campaign.json").write_text(json.dumps(
        {"name": name, "description": description, "n_jobs": len(man),
         "swept": {k: swept_column(k) for k in keys}}))
    return root


# ------------------------------------------------------------------ the builder itself

def test_builder_matches_the_runner_manifest(tmp_path):
    """The synthetic manifest has the columns the campaign code writes and reads."""
    from silcsim.campaign import expand, load_campaign, manifest_frame
    from silcsim.campaign.store import job_states

    camp = load_campaign({"name": "x", "base": str(DEMO),
                          "grid": {"material.cohesion": ["30 MPa", "40 MPa"]}, "repeats": 2,
                          "output": str(tmp_path / "real")})
    real = manifest_frame(camp, expand(camp))
    d = make_campaign(tmp_path / "synth", {"material.cohesion": [30.0, 40.0]}, repeats=2)
    synth = pd.read_parquet(d / "jobs.parquet")
    assert list(synth.columns) == list(real.columns)
    states, extra = job_states(d)
    assert list(states["state"]) == ["done"] * 4 and extra == []
