"""Virtual uniaxial compression (UCS) and direct tension tests (docs/model.md §11, thesis ch. 3).

A cylinder standing along y: spheres within platens.bond_distance of each end are glued
(normal direction only, k = rod.stiffness_factor x Yb x pi x r) to a platen; the platens
move together (ucs) or apart (tension) at a relative platens.speed reached linearly over
platens.ramp_steps. Stress = mean platen force / initial cross-section; axial strain from
the mean heights of two sphere layers at 25 % and 75 % of the height; diametral strain
from a ring of surface spheres at mid-height. Y and nu come from the linear part of the
rising branch, UCS / UTS is the peak stress. youngs_modulus_platen_MPa is the modulus a
press would report, from the platen travel (glue springs and end effects included).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import peak_stress, poisson_ratio, youngs_modulus
from ..config import config_hash, flatten
from ..engine import Platens, Simulation, time_step
from ..errors import ConfigError
from ..layout import (
    CHECKPOINT,
    CHECKPOINT_META,
    STRESS_STRAIN,
    SUMMARY,
    SUMMARY_JSON,
    versions,
    write_npz,
)
from .common import (
    Progress,
    load_specimen,
    materials,
    specimen_mass,
    start_run,
    write_json,
    write_parquet,
)
from .driver import CheckpointOp, Operation, ProgressOp, StopRule, Trigger, drive
from .silc import nominal_radii

SAMPLE_EVERY = 50          # steps between stress-strain samples
CHECK_EVERY = 1000         # steps between stop checks
GAUGES = "checkpoint_gauges.npz"   # the gauge readings up to a checkpoint


def has_failed(stress, fraction: float) -> bool:
    """The specimen has failed: the stress has fallen below `fraction` of an earlier peak."""
    s = np.asarray(stress, dtype=float)
    if s.size == 0:
        return False
    k = int(np.argmax(s))
    return k < len(s) - 1 and s[-1] < fraction * s[k]


def past_peak(stress, strain) -> bool:
    """The platens have closed (or opened) past the stress peak by as much again as up to
    it, and the stress is below that peak: a crushed specimen that keeps a residual
    strength under closing platens is done too (every measure is fixed by then: Y and nu
    on the rising branch, UCS at the peak). A ratio of the test to itself, like
    has_failed: no dependence on the sphere count."""
    s = np.asarray(stress, dtype=float)
    e = np.abs(np.asarray(strain, dtype=float))
    if s.size < 2 or e.size != s.size:
        return False
    k = int(np.argmax(s))
    return k < len(s) - 1 and e[k] > 0 and e[-1] - e[k] >= e[k] and s[-1] < s[k]


def _time_cap(cfg: dict, height: float, dt: float) -> float:
    """run.duration, else the time the platens need (after their ramp) to close by 10 % of
    the specimen height: far beyond the failure strain of any rock (~1 %)."""
    if cfg["run"]["duration"] is not None:
        return float(cfg["run"]["duration"])
    pl = cfg["platens"]
    return 0.1 * height / pl["speed"] + pl["ramp_steps"] * dt


def measurement_sets(x0: np.ndarray, r: np.ndarray, rmax: float):
    """Indices of the 25 % and 75 % height layers and the mid-height surface ring."""
    y = x0[:, 1]
    lo, hi = float((y - r).min()), float((y + r).max())
    h = hi - lo
    band = max(rmax, 0.02 * h)
    l25 = np.flatnonzero(np.abs(y - (lo + 0.25 * h)) < band)
    l75 = np.flatnonzero(np.abs(y - (lo + 0.75 * h)) < band)
    rho = np.hypot(x0[:, 0], x0[:, 2])
    mid = np.abs(y - (lo + 0.5 * h)) < band
    ring = np.flatnonzero(mid & (rho + r > (rho + r)[mid].max() - 2.0 * rmax))
    return l25, l75, ring, h


class GaugeSampler(Operation):
    """The virtual strain gauges and load cells every SAMPLE_EVERY steps. The record of
    step k holds the forces of the positions after k steps, and it is written during the
    chunk that starts at k: the gauges read at k wait (`pending`) for that record."""

    COLUMNS = ["step", "time_ms", "axial_strain", "diametral_strain", "stress_MPa",
               "bottom_force_N", "top_force_N", "broken_bonds", "platen_strain"]

    def __init__(self, l25, l75, ring, gauge0, ring_r0, height, area, sign, dt, end_step):
        self.trigger = Trigger(period=SAMPLE_EVERY, steps=(end_step,))
        self.l25, self.l75, self.ring = l25, l75, ring
        self.gauge0, self.ring_r0, self.height, self.area = gauge0, ring_r0, height, area
        self.sign, self.dt = sign, dt
        self.rows, self.pending = [], None

    def _read(self, sim):
        x = sim.particles.x
        return (sim.step, x[self.l75, 1].mean() - x[self.l25, 1].mean(),
                np.hypot(x[self.ring, 0], x[self.ring, 2]).mean())

    def start(self, sim):
        self.ch = {name: i for i, name in enumerate(sim.channels)}
        if self.pending is None and sim.step % SAMPLE_EVERY == 0:
            self.pending = self._read(sim)

    def __call__(self, sim):
        if self.pending is not None:
            k, gauge, ring_r = self.pending
            rec = sim.records()
            ch = self.ch
            if rec[-1, ch["step"]] != k:       # a chunk ended between samples: look it up
                rec = rec[rec[:, ch["step"]] == k]
                if len(rec) != 1:
                    raise RuntimeError(f"no record of step {k} for its gauge readings")
            rec = rec[-1]
            fb, ft = rec[ch["bottom_force_N"]], rec[ch["top_force_N"]]
            self.rows.append((k, k * self.dt, (gauge - self.gauge0) / self.gauge0,
                              (ring_r - self.ring_r0) / self.ring_r0,
                              self.sign * 0.5 * (fb + ft) / self.area, fb, ft,
                              sim.n_bonds - int(rec[ch["intact_bonds"]]),
                              (rec[ch["top_disp_mm"]] - rec[ch["bottom_disp_mm"]])
                              / self.height))
        self.pending = self._read(sim)

    def stress(self) -> list:
        return [row[4] for row in self.rows]

    def platen_strain(self) -> list:
        return [row[8] for row in self.rows]

    def save(self, path):
        pend = np.array(self.pending if self.pending is not None else (), float)
        write_npz(path, rows=np.array(self.rows, float), pending=pend)

    def load(self, path):
        with np.load(path) as z:
            self.rows = [(int(r[0]), *r[1:7], int(r[7]), r[8]) for r in z["rows"].tolist()]
            p = z["pending"].tolist() if "pending" in z.files else []
            self.pending = (int(p[0]), p[1], p[2]) if p else None


def run_ucs(cfg: dict, out_dir, *, progress=None, resume=False, checkpoint_every=None) -> dict:
    """Run one compression or tension test; writes stress_strain.parquet and summary."""
    kind = cfg["experiment"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sc = cfg["specimen"]
    if sc.get("from_geo") is None and sc["shape"] == "cylinder" and sc["axis"] != "y":
        raise ConfigError(f"specimen.axis: {kind} tests load along y; use axis: y")
    spec = load_specimen(sc)
    m = cfg["material"]
    Y = m["youngs_modulus"]
    rmin, rmax = nominal_radii(spec, sc)
    run = cfg["run"]
    dt = run["dt"] or time_step(m["density"], rmin, rmax, Y, run["dt_factor"])
    pl = cfg["platens"]
    platens = Platens(stiffness=cfg["rod"]["stiffness_factor"] * Y, band=pl["bond_distance"],
                      speed=pl["speed"], mode="compression" if kind == "ucs" else "tension",
                      ramp_steps=pl["ramp_steps"])
    mats = materials(cfg)
    sim = Simulation(spec.positions, spec.radii, density=m["density"], bonds=spec.bonds,
                     bond_material=spec.bond_material, materials=mats, dt=dt,
                     gravity=cfg["gravity"], skin=run["skin_factor"] * rmin, platens=platens,
                     tags=spec.tags, record_every=SAMPLE_EVERY, threads=run["threads"],
                     contact_after_break=run["contact_after_break"])
    x0 = spec.positions
    l25, l75, ring, height = measurement_sets(x0, spec.radii, rmax)
    if len(l25) == 0 or len(l75) == 0 or len(ring) == 0:
        raise ConfigError("specimen.resolution: too coarse to define strain-gauge layers; "
                          "use a finer resolution")
    radius = float(np.max(np.hypot(x0[:, 0], x0[:, 2]) + spec.radii))
    area = math.pi * radius**2
    gauge0 = x0[l75, 1].mean() - x0[l25, 1].mean()
    ring_r0 = np.hypot(x0[ring, 0], x0[ring, 2]).mean()
    max_steps = run["max_steps"] or int(math.ceil(_time_cap(cfg, height, dt) / dt))
    sign = 1.0 if kind == "ucs" else -1.0
    chash = config_hash(cfg)
    gauges = GaugeSampler(l25, l75, ring, gauge0, ring_r0, height, area, sign, dt,
                          max_steps)
    # the engine state, and the gauge readings taken so far
    ckpt = start_run(sim, cfg, out, chash, resume, checkpoint_every,
                     extra=lambda: gauges.save(out / GAUGES),
                     restore=lambda: gauges.load(out / GAUGES))
    check = Trigger(period=CHECK_EVERY, steps=(max_steps,))
    failed = StopRule(lambda s: s.n_broken > 0 and has_failed(gauges.stress(),
                                                              run["stop_force_fraction"]),
                      "failed", check)
    beyond = StopRule(lambda s: s.n_broken > 0 and past_peak(gauges.stress(),
                                                             gauges.platen_strain()),
                      "past_peak", check)
    ops = [gauges, failed, beyond, ProgressOp(Progress(max_steps * dt, progress)),
           CheckpointOp(ckpt, max_steps)]
    stop_reason = drive(sim, max_steps, ops, chunk=SAMPLE_EVERY) or "duration"
    rows = gauges.rows
    ss = pd.DataFrame(rows, columns=GaugeSampler.COLUMNS)
    # compression: report strains and stress as positive numbers in their loading sense
    ea = -sign * ss["axial_strain"].to_numpy()
    ed = -sign * ss["diametral_strain"].to_numpy()
    st = ss["stress_MPa"].to_numpy()
    lo, hi = cfg["analysis"]["stiffness_range"]
    Ym = youngs_modulus(ea, st, lo, hi)
    nu = poisson_ratio(ea, ed, st, lo, hi)
    # what a laboratory press reports: strain from the platen travel (includes the glue)
    ep = -sign * ss["platen_strain"].to_numpy()
    Yp = youngs_modulus(ep, st, lo, hi)
    peak = peak_stress(st)
    k = int(np.nanargmax(st)) if len(st) else 0
    row = {f"config.{key}": v for key, v in flatten(cfg).items()}
    row.update({
        "job_id": chash, **versions(), "status": "done",
        "experiment": kind, "n_particles": spec.n_particles, "n_bonds": sim.n_bonds,
        "r_min_mm": spec.r_min, "r_max_mm": spec.r_max,
        "specimen_mass_g": specimen_mass(spec, m["density"]), "dt_ms": dt,
        "steps": int(sim.step), "time_end_ms": sim.time, "stop_reason": stop_reason,
        "checkpoints_written": ckpt.saved, "checkpoint_seconds": ckpt.seconds,
        "wall_time_s": time.perf_counter() - t0, "specimen_height_mm": height,
        "specimen_radius_mm": radius, "n_gauge_layer_spheres": int(len(l25) + len(l75)),
        "n_ring_spheres": int(len(ring)),
        "youngs_modulus_MPa": Ym, "poisson_ratio": nu, "peak_stress_MPa": peak,
        "youngs_modulus_platen_MPa": Yp,
        "strain_at_peak": float(ea[k]) if len(ea) else np.nan,
        "broken_bonds_end_pct": 100.0 * sim.n_broken / max(sim.n_bonds, 1),
        "youngs_ratio": Ym / m["youngs_modulus"],
    })
    # a run that ended (run.duration / max_steps) before the stress fell off its peak has
    # not measured a strength: keep the series and Y, but no UCS / UTS
    row["peak_reached"] = stop_reason in ("failed", "past_peak")
    row["ucs_MPa" if kind == "ucs" else "uts_MPa"] = peak if row["peak_reached"] else np.nan
    ss["axial_strain_loading"] = ea
    ss["diametral_strain_loading"] = ed
    ss["platen_strain_loading"] = ep
    write_parquet(ss, out / STRESS_STRAIN)
    write_json({k2: v for k2, v in row.items() if not k2.startswith("config.")},
               out / SUMMARY_JSON)
    write_parquet(pd.DataFrame([row]), out / SUMMARY)   # last: marks the job done
    for p in (out / CHECKPOINT, out / CHECKPOINT_META, out / GAUGES):
        p.unlink(missing_ok=True)
    return row
