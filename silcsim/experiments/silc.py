"""The virtual SILC test (docs/model.md §5, §6, §9): a specimen on the rod, a steel ball from above.

    summary = run_silc(cfg, out_dir)

builds the specimen, places the ball (kinematic: ESyS's prescribed, ramped motion;
dynamic: a rigid ball of mass m_s), skips the free flight analytically, runs to a fixed
time or until the fracture is over, and writes summary / timeseries / fragments / sieve
Parquet files (atomically) into out_dir.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import (
    breaking_rate,
    fracture_over,
    lowpass,
    sieve_distribution,
    silc_measures,
)
from ..analysis import fragments as fragment_table
from ..analysis.fragments import fragment_summary, new_fracture_surface_area
from ..config import config_hash, flatten
from ..engine import Ball, Rod, Simulation, time_step
from ..engine.stepper import kinematic_ball_step
from ..errors import SilcsimError
from ..layout import (
    CHECKPOINT,
    CHECKPOINT_META,
    FINAL_STATE,
    FRAGMENTS,
    LIBERATION,
    SIEVE,
    SUMMARY,
    SUMMARY_JSON,
    TIMESERIES,
    versions,
    write_npz,
)
from ..specimen.model import TAG_ROD, Specimen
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

NAN = float("nan")
FLIGHT_MARGIN_STEPS = 20   # the run starts this many steps of ball travel before contact
CHECK_EVERY = 200          # steps between stop checks (aligned to the global step index)


def impact_speed(cfg: dict) -> float:
    """v0 = ball.speed if given, else sqrt(2 g h)."""
    b = cfg["ball"]
    if b.get("speed") is not None:
        return float(b["speed"])
    return math.sqrt(2.0 * cfg["gravity"] * b["drop_height"])


def first_contact_travel(spec: Specimen, centre_y: float, radius: float) -> float:
    """Distance the ball (moving along -y from x = z = 0) travels before it first
    touches a sphere."""
    x, r = spec.positions, spec.radii
    rho2 = x[:, 0] ** 2 + x[:, 2] ** 2
    reach = (radius + r) ** 2 - rho2
    ok = reach > 0
    if not np.any(ok):
        raise SilcsimError("ball: the ball (on x = z = 0) misses the specimen; check the "
                           "specimen placement or ball.radius")
    s = centre_y - x[ok, 1] - np.sqrt(reach[ok])
    return float(s.min())


def analytic_contact_step(v0: float, dt: float, gap: float, ramp: int) -> int:
    """ESyS's analytic contact step: the ball has travelled `gap` under the ramp."""
    d_ramp = v0 * dt * sum(k / float(ramp) for k in range(ramp)) if ramp > 0 else 0.0
    if d_ramp >= gap:
        s = 0.0
        for k in range(ramp):
            s += v0 * dt * k / ramp
            if s >= gap:
                return k + 1
    return ramp + int(math.ceil((gap - d_ramp) / (v0 * dt)))


def nominal_radii(spec: Specimen, spec_cfg: dict) -> tuple[float, float]:
    """Rmin, Rmax that set dt, the Verlet skin and the rod band: the configured (or
    packing's nominal) radii, as ESyS uses its generator's, else the extreme radii."""
    rmin = spec_cfg.get("r_min") or spec.meta.get("r_min") or spec.r_min
    rmax = spec_cfg.get("r_max") or spec.meta.get("r_max") or spec.r_max
    if spec_cfg.get("r_max") and not spec_cfg.get("r_min"):
        rmin = rmax / spec_cfg.get("radius_ratio", 4.0)
    return float(rmin), float(rmax)


def build_silc(cfg: dict, spec: Specimen | None = None):
    """A ready-to-run Simulation and a dict of set-up facts."""
    spec = load_specimen(cfg["specimen"]) if spec is None else spec
    m = cfg["material"]
    Y = m["youngs_modulus"]
    rmin, rmax = nominal_radii(spec, cfg["specimen"])
    run = cfg["run"]
    dt = run["dt"] or time_step(m["density"], rmin, rmax, Y, run["dt_factor"])
    b = cfg["ball"]
    v0 = impact_speed(cfg)
    top = float(np.max(spec.positions[:, 1] + spec.radii))
    y0 = top + b["radius"] + b["gap"]
    travel = first_contact_travel(spec, y0, b["radius"])
    rc = cfg["rod"]
    rod = Rod(stiffness=rc["stiffness_factor"] * Y, bond_distance=rc["bond_distance"] * rmax,
              contact=rc["contact"], esys_rebond=rc["esys_rebond"], tagged=spec.tags == TAG_ROD)
    ramp = int(b["ramp_steps"])
    step0 = 0
    if b["mode"] == "kinematic":
        # advance the ball through free flight on exactly the schedule the engine follows
        y = y0
        k = 0
        margin = FLIGHT_MARGIN_STEPS * v0 * dt
        while True:
            d = kinematic_ball_step(k, float(ramp), v0, dt)
            if y0 - (y - d) > travel - margin:
                break
            y -= d
            k += 1
        step0 = k
        centre = (0.0, y, 0.0)
        contact_step = analytic_contact_step(v0, dt, b["gap"], ramp)
    else:
        # dynamic: the ball enters at v0, a few steps of travel above first contact
        centre = (0.0, y0 - travel + FLIGHT_MARGIN_STEPS * v0 * dt, 0.0)
        contact_step = FLIGHT_MARGIN_STEPS
    ball = Ball(radius=b["radius"], centre=centre, stiffness=b["stiffness_factor"] * Y,
                mode=b["mode"], speed=v0, mass=b["mass"], ramp_steps=ramp)
    mats = materials(cfg)
    ball_energy = 0.5 * b["mass"] * v0 * v0
    sim = Simulation(spec.positions, spec.radii, density=m["density"], bonds=spec.bonds,
                     bond_material=spec.bond_material, materials=mats, contact_material=mats[0],
                     dt=dt, gravity=cfg["gravity"], skin=run["skin_factor"] * rmin, rod=rod,
                     ball=ball, tags=spec.tags, record_every=run["record_every"],
                     threads=run["threads"], ke_limit=1e3 * max(ball_energy, 1.0),
                     contact_after_break=run["contact_after_break"])
    sim.step = step0
    # under mpiexec / srun with several ranks: the same run, decomposed (silcsim.engine.mpi)
    from ..engine.mpi import distribute
    sim = distribute(sim, run.get("decomposition_axis", "x"))
    sc = cfg["specimen"]
    info = dict(n_rod_bonded_start=int(np.sum(sim.walls.rod_bonded)), dt_ms=dt,
                nominal_r_min_mm=rmin, nominal_r_max_mm=rmax,
                nominal_radii_source=("specimen.r_min/r_max" if sc.get("r_max") else
                                      "packing metadata" if spec.meta.get("r_max") else
                                      "packing extremes"),
                impact_speed_mm_per_ms=v0, ball_start_y_mm=y0, first_step=step0,
                contact_step=contact_step, first_contact_travel_mm=travel, specimen_top_mm=top,
                specimen_height_mm=top - float(np.min(spec.positions[:, 1] - spec.radii)))
    return sim, spec, info


def time_cap(cfg: dict, info: dict) -> tuple[float, str]:
    """The longest a test runs after first contact, and where that limit comes from:
    run.duration when given, else the time the ball needs at impact speed to travel
    through the specimen's height (beyond it the ball would reach the rod: whatever has
    not broken by then has been crushed). An experiment that sets its own cap puts it
    in info["time_cap"]."""
    if "time_cap" in info:
        return info["time_cap"]
    if cfg["run"]["duration"] is not None:
        return float(cfg["run"]["duration"]), "run.duration"
    return info["specimen_height_mm"] / info["impact_speed_mm_per_ms"], \
        "ball travel through the specimen height"


def _end_step(cfg, info):
    cap, _ = time_cap(cfg, info)
    end = info["contact_step"] + int(math.ceil(cap / info["dt_ms"]))
    if cfg["run"].get("max_steps"):
        end = min(end, info["first_step"] + int(cfg["run"]["max_steps"]))
    return end


def _records_since(sim: Simulation, start_step: int | None) -> np.ndarray:
    rec = sim.records()
    return rec if start_step is None else rec[rec[:, 0] >= start_step]


def stop_decision(sim: Simulation, cfg: dict, start_step: int | None = None,
                  broken_before: int = 0) -> dict:
    """The adaptive stop rule on the records since `start_step` (all of them: None):
    analysis.fracture_over on the filtered rod force and the broken-bond count, with
    run.stop_force_fraction, run.stop_rate_fraction and run.stop_rate_window; no decision
    before more than `broken_before` bonds have broken."""
    run, a = cfg["run"], cfg["analysis"]
    if sim.n_broken <= broken_before:
        return {"over": False}
    rec = _records_since(sim, start_step)
    if len(rec) < 16:
        return {"over": False}
    ch = sim.channels
    t = rec[:, ch.index("time_ms")]
    broken = sim.n_bonds - rec[:, ch.index("intact_bonds")]
    # the rate condition alone, first: while bonds still break fast (most checks) the
    # whole record need not be filtered; over one whole window after the collapse the
    # rule looks at exactly these samples, so the decision is the same
    rate = breaking_rate(t, broken, run["stop_rate_window"])
    last = int(np.searchsorted(t, t[-1] - run["stop_rate_window"], side="left"))
    if rate[last:].max() > run["stop_rate_fraction"] * rate.max():
        return {"over": False}
    rod = lowpass(rec[:, ch.index("rod_force_N")], sim.dt * sim.record_every,
                  a["filter_cutoff"], a["filter_order"])
    return fracture_over(t, rod, broken,
                         window_ms=run["stop_rate_window"],
                         force_fraction=run["stop_force_fraction"],
                         rate_fraction=run["stop_rate_fraction"])


def load_over(sim: Simulation, cfg: dict, start_step: int | None = None,
              broken_before: int = 0) -> bool:
    """The fracture is over (stop_decision)."""
    return stop_decision(sim, cfg, start_step, broken_before)["over"]


def ball_out_of_contact(sim: Simulation, cfg: dict, start_step: int | None = None) -> bool:
    """The ball has touched the specimen since `start_step` and has not touched it for
    run.stop_quiet_time."""
    f = _records_since(sim, start_step)[:, sim.channels.index("ball_force_N")]
    n = max(1, int(math.ceil(cfg["run"]["stop_quiet_time"] / (sim.dt * sim.record_every))))
    return len(f) >= n and bool(np.all(f[-n:] == 0.0)) and bool(np.any(f != 0.0))


def fracture_is_over(sim: Simulation, cfg: dict, info: dict) -> bool:
    """Adaptive stop: the load has collapsed and bonds no longer break at the rate of the
    fracture (stop_decision)."""
    return load_over(sim, cfg)


def ball_rebounded(sim: Simulation, cfg: dict, info: dict) -> bool:
    """Dynamic ball: it moves up and has not touched the specimen for stop_quiet_time."""
    if cfg["ball"]["mode"] != "dynamic" or sim.ball_velocity[1] <= 0:
        return False
    return ball_out_of_contact(sim, cfg)


def run_silc(cfg: dict, out_dir, *, progress: bool | None = None, resume: bool = False,
             checkpoint_every: int | None = None) -> dict:
    """Run one SILC test and write its results into out_dir; returns the summary row."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_wall0 = time.perf_counter()
    t_pack0 = time.perf_counter()
    sim, spec, info = build_silc(cfg)
    t_setup = time.perf_counter() - t_pack0
    ck = out / CHECKPOINT
    chash = config_hash(cfg)
    ckpt = start_run(sim, cfg, out, chash, resume, checkpoint_every)
    end = _end_step(cfg, info)
    adaptive = cfg["run"]["stop"] == "adaptive"
    bar = Progress(end * sim.dt, progress if sim.is_root else False)
    snap_steps = {}          # step -> write VTK too?
    for key, vtk in (("snapshot_times", False), ("vtk_times", True)):
        for t in cfg["output"].get(key) or []:
            st = info["contact_step"] + int(round(t / sim.dt))
            snap_steps[st] = snap_steps.get(st, False) or vtk
    ops = [ProgressOp(bar)]
    if snap_steps:
        ops.append(SnapshotOp(spec, out, info, snap_steps))
    if adaptive:
        stop_at = Trigger(period=CHECK_EVERY, after=info["contact_step"])
        ops += [StopRule(lambda s: fracture_is_over(s, cfg, info), "fracture_over", stop_at),
                StopRule(lambda s: ball_rebounded(s, cfg, info), "ball_rebounded", stop_at)]
    ops.append(CheckpointOp(ckpt, end))       # last: it saves the step's final state
    stop_reason = (drive(sim, end, ops, chunk=CHECK_EVERY)
                   or ("time_cap" if adaptive else "duration"))
    info["checkpoints_written"] = ckpt.saved
    info["checkpoint_seconds"] = ckpt.seconds
    wall = time.perf_counter() - t_wall0
    sim.gather()
    if not sim.is_root:   # MPI: rank 0 writes the results
        return {"status": "done", "steps": int(sim.step)}
    summary = write_results(sim, spec, cfg, info, out, wall, t_setup, stop_reason)
    for p in (ck, out / CHECKPOINT_META):
        if p.exists():
            p.unlink()
    return summary


class SnapshotOp(Operation):
    """The 3D-picture snapshots (and VTK files) at output.snapshot_times / vtk_times."""

    def __init__(self, spec, out, info, snap_steps: dict):
        self.spec, self.out, self.info, self.vtk = spec, out, info, snap_steps
        self.trigger = Trigger(steps=tuple(sorted(snap_steps)))

    def __call__(self, sim):
        sim.gather()
        if sim.is_root:
            _write_snapshot(sim, self.spec, self.out, self.info, vtk=self.vtk[sim.step])


def _write_snapshot(sim, spec, out, info, vtk: bool):
    """The state at this step for the 3D pictures: snapshots/<tag>.npz (positions, radii,
    fragment labels, broken bonds, the voxel stress of Eq. 4.6 from bond and contact
    forces, per voxel and per sphere) and, with vtk, ParaView files of the same."""
    from ..analysis import voxel_stress
    from ..analysis.fragments import fragment_labels
    from ..analysis.stress import von_mises, voxel_grid

    alive = sim.bonds.alive.astype(bool)
    labels = fragment_labels(spec.n_particles, spec.bonds, alive)
    x = sim.particles.x.copy()
    B, C = sim.bonds, sim.contacts
    touching = C.energy > 0
    pi = np.concatenate([B.i[alive], C.i[touching]])
    pj = np.concatenate([B.j[alive], C.j[touching]])
    f = np.concatenate([sim.bond_loads[0][alive], sim.contact_loads[0][touching]])
    # ~100 spheres per voxel as the thesis, fewer in coarse specimens (>= ~50 voxels)
    per_voxel = int(np.clip(spec.n_particles // 50, 8, 100))
    _, h, _, pvox = voxel_grid(x, spec.radii, spheres_per_voxel=per_voxel)
    centres, stress, counts = voxel_stress(x, spec.radii, pi, pj, f, voxel_size_mm=h)
    vm = von_mises(stress)
    t_ms = (sim.step - info["contact_step"]) * sim.dt
    tag = f"t{t_ms:.5f}ms_step{sim.step:08d}"
    folder = out / "snapshots"
    folder.mkdir(exist_ok=True)
    write_npz(folder / f"{tag}.npz", x=x, r=spec.radii, labels=labels, bonds=spec.bonds,
              alive=alive, break_step=sim.bonds.break_step, step=sim.step,
              time_after_contact_ms=t_ms, dt_ms=sim.dt, voxel_centres=centres,
              voxel_von_mises_MPa=vm, particle_von_mises_MPa=vm[pvox])
    if not vtk:
        return
    from ..specimen import write_vtu

    broken = np.bincount(spec.bonds[~alive].ravel(), minlength=spec.n_particles) \
        if spec.n_bonds else np.zeros(spec.n_particles, int)
    vfolder = out / "vtk"
    vfolder.mkdir(exist_ok=True)
    write_vtu(spec, vfolder / f"particles_{tag}.vtu", positions=x,
              point_data={"velocity": sim.particles.v.copy(), "fragment": labels,
                          "broken_bonds": broken}, bond_alive=alive)
    h = float(np.min(np.diff(np.unique(centres[:, 0])))) if len(centres) > 1 else spec.r_max
    vox = Specimen(positions=centres, radii=np.full(len(centres), 0.5 * h))
    write_vtu(vox, vfolder / f"stress_{tag}.vtu",
              point_data={"stress_MPa": stress.reshape(-1, 9), "von_mises_MPa": vm,
                          "spheres": counts})


def input_energy(cfg: dict, meas: dict, info: dict | None = None) -> tuple[float, str]:
    """The energy the test puts in, as a drop-weight test counts it: a dynamic ball's
    kinetic energy at impact (1/2 m v0^2); a kinematic ball has no energy of its own
    (its motion is prescribed), so the work it did on the specimen. An experiment that
    knows its own puts it in info["input_energy_mJ"]."""
    if info and "input_energy_mJ" in info:
        return float(info["input_energy_mJ"]), info["input_energy_source"]
    if cfg["ball"]["mode"] == "dynamic":
        v0 = impact_speed(cfg)
        return 0.5 * cfg["ball"]["mass"] * v0 * v0, "ball kinetic energy at impact"
    return float(meas.get("ball_work_mJ", np.nan)), "work of the prescribed ball"


def breakage_measures(spec, cfg, frag, labels, meas, mass, info=None) -> dict:
    """The comminution columns of the summary (analysis.breakage): the t-family against
    the intact specimen's equivalent diameter (the size measure of the fragments), the
    specific input and fracture energies in kWh/t, and for two-phase specimens each
    fragment's weak-phase content and the liberation spectrum."""
    from ..analysis import equivalent_diameter
    from ..analysis.breakage import (
        fragment_phase_content,
        kwh_per_t,
        liberation_spectrum,
        t_family,
    )

    d0 = float(equivalent_diameter(np.sum(4.0 / 3.0 * np.pi * spec.radii**3)))
    row = t_family(frag, d0, 2.0 * spec.r_max)
    e_in, source = input_energy(cfg, meas, info)
    row.update(input_energy_mJ=e_in, input_energy_source=source,
               specific_input_energy_kWh_per_t=float(kwh_per_t(e_in, mass)),
               specific_fracture_energy_kWh_per_t=float(kwh_per_t(
                   meas.get("fracture_energy_mJ", np.nan), mass)))
    out = {"row": row}
    weak = spec.phase == 1
    if weak.any():
        pc = fragment_phase_content(labels, weak, spec.radii, cfg["material"]["density"])
        lib = liberation_spectrum(pc)
        out["weak_fraction"] = pc.set_index("fragment_id").loc[
            frag["fragment_id"], "weak_fraction"].to_numpy()
        out["liberation"] = lib
        by = lib.set_index("weak_content_class_pct")
        row["weak_phase_liberated_pct"] = float(by.loc["100", "weak_phase_mass_pct"])
        row["strong_phase_liberated_mass_pct"] = float(by.loc["0", "mass_pct"])
    return out


STOP_CRITERIA = {
    "fracture_over": "the rod force collapsed below run.stop_force_fraction x peak and the "
                     "breaking rate fell to run.stop_rate_fraction x its peak",
    "ball_rebounded": "the dynamic ball left the specimen (no contact for "
                      "run.stop_quiet_time) moving up",
    "time_cap": "the cap (run.duration, else the ball's travel through the specimen) came "
                "before the fracture was over",
    "duration": "run.stop: fixed, run.duration after contact",
    "quiet": "drop weight: bonds no longer broke (run.stop_rate_fraction) and the weight "
             "had rebounded clear or come to rest (run.stop_quiet_energy)",
    "left_target": "target impact: bonds no longer broke (run.stop_rate_fraction) and "
                   "nothing had touched the plate for run.stop_quiet_time",
}


def stop_figures(ts: pd.DataFrame, cfg: dict, n_bonds: int, stop_reason: str,
                 time_of_peak_ms) -> dict:
    """The summary's account of the stop: which criterion ended the run, when after the
    peak (and after the collapse of the load), and the breaking rates it compared (share
    of the test's bonds per ms, over run.stop_rate_window)."""
    run = cfg["run"]
    t = ts["time_ms"].to_numpy()
    end = float(t[-1]) if len(t) else NAN
    d = fracture_over(t, ts["rod_force_filtered_N"].to_numpy(), ts["broken_bonds"].to_numpy(),
                      window_ms=run["stop_rate_window"], force_fraction=run["stop_force_fraction"],
                      rate_fraction=run["stop_rate_fraction"])
    per_ms = 100.0 / max(n_bonds, 1) / run["stop_rate_window"]
    peak = float(time_of_peak_ms) if time_of_peak_ms is not None else NAN
    return {"stop_criterion": STOP_CRITERIA.get(stop_reason, stop_reason),
            "stop_time_after_peak_ms": end - peak,
            "collapse_time_after_peak_ms": d["collapse_time_ms"] - peak,
            "breaking_rate_peak_pct_per_ms": d["breaking_rate_peak"] * per_ms,
            "breaking_rate_end_pct_per_ms": d["breaking_rate_now"] * per_ms}


def write_results(sim, spec, cfg, info, out, wall, t_setup, stop_reason,
                  measure_from_step: int | None = None, extra: dict | None = None) -> dict:
    """The run's result files (summary.parquet last). The fracture measures come from the
    records from `measure_from_step` on (repeated impacts: the last impact), `extra`
    adds summary columns."""
    ts = sim.series()
    nb = sim.n_bonds
    ts["broken_bonds"] = nb - ts["intact_bonds"]
    ts["broken_bonds_pct"] = 100.0 * ts["broken_bonds"] / max(nb, 1)
    dt_rec = sim.dt * sim.record_every
    a = cfg["analysis"]
    ts["rod_force_filtered_N"] = lowpass(ts["rod_force_N"].to_numpy(), dt_rec,
                                         a["filter_cutoff"], a["filter_order"])
    density = cfg["material"]["density"]
    mass = specimen_mass(spec, density)
    ts_meas = ts if measure_from_step is None else \
        ts[ts["step"] >= measure_from_step].reset_index(drop=True)
    meas = silc_measures(ts_meas, mass, nb, dt_rec, cutoff_khz=a["filter_cutoff"],
                         order=a["filter_order"], stiffness_range=tuple(a["stiffness_range"]),
                         collapse_fraction=cfg["run"]["stop_force_fraction"])
    meas.update(stop_figures(ts_meas, cfg, nb, stop_reason, meas.get("time_of_peak_ms")))
    alive = sim.bonds.alive.astype(bool)
    frag, labels = fragment_table(spec.n_particles, spec.bonds, alive, spec.radii, density,
                                  positions=sim.particles.x)
    fsum = fragment_summary(frag, a["major_fragment_fraction"])
    sieve = sieve_distribution(frag["equivalent_diameter_mm"].to_numpy(),
                               frag["mass_g"].to_numpy())
    breakage = breakage_measures(spec, cfg, frag, labels, meas, mass, info)
    r = spec.radii
    broken = ~alive
    fsa = float(spec.meta.get("fsa_mm2", 0.0) or 0.0)
    nfsa = new_fracture_surface_area(fsa, r[spec.bonds[broken, 0]], r[spec.bonds[broken, 1]])
    cap_ms, cap_source = time_cap(cfg, info)
    row = {f"config.{k}": v for k, v in flatten(cfg).items()}
    row.update({
        "job_id": config_hash(cfg), **versions(), "status": "done",
        "n_particles": spec.n_particles, "n_bonds": nb,
        "n_rod_tagged": int(np.sum(spec.tags == 2)),
        "n_rod_bonded_start": info["n_rod_bonded_start"],
        "r_min_mm": spec.r_min, "r_max_mm": spec.r_max, "specimen_mass_g": mass,
        "nominal_r_min_mm": info["nominal_r_min_mm"], "nominal_r_max_mm": info["nominal_r_max_mm"],
        "nominal_radii_source": info["nominal_radii_source"],
        "dt_ms": sim.dt, "steps": int(sim.step), "first_step": info["first_step"],
        "contact_step": info["contact_step"], "time_end_ms": sim.time,
        "time_contact_analytic_ms": info["contact_step"] * sim.dt,
        "impact_speed_m_per_s": info["impact_speed_mm_per_ms"],
        "stop_reason": stop_reason, "time_cap_ms": cap_ms,
        "checkpoints_written": info.get("checkpoints_written", 0),
        "checkpoint_seconds": info.get("checkpoint_seconds", 0.0),
        "time_cap_source": cap_source, "wall_time_s": wall, "setup_time_s": t_setup,
        "particle_steps_per_s": (spec.n_particles * (sim.step - info["first_step"])
                                 / max(wall, 1e-9)),
        "damage_pct": float(spec.meta.get("damage_pct", 0.0) or 0.0), "fsa_mm2": fsa,
        "nfsa_mm2": nfsa, "grade_achieved": float(spec.meta.get("grade_achieved", 0.0) or 0.0),
        "solid_fraction": float(spec.meta.get("solid_fraction", np.nan) or np.nan),
        "n_fragments": fsum["n_fragments"], "n_major_fragments": fsum["n_major_fragments"],
        "largest_fragment_mass_fraction": fsum["largest_fragment_mass_fraction"],
        "ball_rebound_speed_m_per_s": (float(sim.ball_velocity[1])
                                       if cfg["ball"]["mode"] == "dynamic" else np.nan),
    })
    row.update(meas)
    row.update(breakage.pop("row"))
    row.update(extra or {})
    if cfg["output"].get("timeseries", True):
        write_parquet(ts, out / TIMESERIES)
    if "weak_fraction" in breakage:
        frag["weak_fraction"] = breakage["weak_fraction"]
        lib = breakage["liberation"]
        lib.insert(0, "job_id", row["job_id"])
        write_parquet(lib, out / LIBERATION)
    frag.insert(0, "job_id", row["job_id"])
    write_parquet(frag, out / FRAGMENTS)
    sieve.insert(0, "job_id", row["job_id"])
    write_parquet(sieve, out / SIEVE)
    write_npz(out / FINAL_STATE, x=sim.particles.x, v=sim.particles.v,
              alive=(sim.bonds.alive != 0).astype(np.uint8), break_step=sim.bonds.break_step,
              labels=labels,
              r=spec.radii, bonds=spec.bonds, x0=spec.positions,
              contact_step=info["contact_step"], dt_ms=sim.dt)
    write_json({k: (v if not isinstance(v, (np.generic,)) else v.item()) for k, v in row.items()
                if not k.startswith("config.")}, out / SUMMARY_JSON)
    write_parquet(pd.DataFrame([row]), out / SUMMARY)   # last: marks the job done
    return row
