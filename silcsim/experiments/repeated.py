"""Repeated impacts (thesis 8.4.2; Tavares & King 2002): the same specimen struck by the
dynamic ball again and again (ball.impacts), its broken bonds and positions carried from
one impact to the next.

Each impact is a phase of the one driver: the ball enters at the impact speed a few steps
above first contact and the phase ends when the ball has rebounded (no contact for
run.stop_quiet_time after touching it) or this impact's fracture is over (the SILC test's
resolution-free rule on the impact's records: load collapsed, breaking rate down to
run.stop_rate_fraction of its peak), capped by the SILC test's time cap. Then the
specimen settles for ball.settle_time (ball parked far above; kinetic damping: every
sphere velocity zeroed every SETTLE_EVERY steps) and the ball is launched again above
the specimen's new top. The run stops at the first impact after which the largest fragment
holds less than analysis.broken_mass_fraction of the mass.

Per impact (impacts.parquet): the peak filtered rod force, the stiffness of the loading
branch (silc_measures on the impact's records), bonds broken, the ball's rebound speed
and the energy the specimen kept, the largest fragment. The damage of impact n is
measured twice: by bonds (share of the intact bonds it broke) and by stiffness (continuum
damage, 1 - k_{n+1} / k_n); the summary carries the number of impacts to fracture and
Tavares & King's damage-accumulation coefficient gamma fitted to the stiffness damages.
"""
from __future__ import annotations

import json
import math
import time
import types
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import fragments as fragment_table
from ..analysis import silc_measures
from ..analysis.fragments import fragment_summary
from ..config import config_hash
from ..engine.state import B_FX, B_FY, B_FZ, B_VX, B_VY, B_VZ, B_X, B_Y, B_Z
from ..errors import ConfigError
from ..layout import CHECKPOINT, CHECKPOINT_META, IMPACTS
from .common import (
    Progress,
    specimen_mass,
    start_run,
    write_json,
    write_parquet,
)
from .driver import CheckpointOp, Operation, ProgressOp, StopRule, Trigger, drive
from .silc import (
    CHECK_EVERY,
    FLIGHT_MARGIN_STEPS,
    ball_out_of_contact,
    build_silc,
    first_contact_travel,
    impact_speed,
    load_over,
    time_cap,
    write_results,
)

SETTLE_EVERY = 50             # steps between the settle phase's velocity resets
PARK_HEIGHT_MM = 1000.0       # the ball waits this far above the specimen while it settles
STATE = "impacts_state.json"  # the impact loop's own state beside a checkpoint


class Quench(Operation):
    """Kinetic damping of the settle phase: all sphere velocities and spins to zero."""

    trigger = Trigger(period=SETTLE_EVERY)

    def __call__(self, sim):
        sim.particles.v[:] = 0.0
        sim.particles.w[:] = 0.0


def _impact_records(sim, start_step: int) -> pd.DataFrame:
    ts = sim.series()
    return ts[ts["step"] >= start_step].reset_index(drop=True)


def ball_left(sim, cfg: dict, start_step: int) -> bool:
    """The ball of this impact has touched the specimen, has not touched it for
    run.stop_quiet_time since, and either moves up (it rebounded) or is below the
    specimen's top (it glanced off and went past)."""
    if not ball_out_of_contact(sim, cfg, start_step):
        return False
    P = sim.particles
    return sim.ball_velocity[1] > 0 or sim.ball_position[1] < float(np.max(P.x[:, 1] + P.r))


def largest_fragment_fraction_now(sim, spec) -> tuple[float, np.ndarray]:
    """The largest fragment's share of the specimen mass now, and the particle labels
    (0 = the largest fragment)."""
    from ..analysis.fragments import fragment_labels

    vol = spec.radii**3
    labels = fragment_labels(spec.n_particles, spec.bonds, sim.bonds.alive.astype(bool),
                             weights=vol)
    return float(vol[labels == 0].sum() / vol.sum()), labels


def broken_and_over(sim, spec, cfg: dict, start_step: int, broken_before: int) -> bool:
    """This impact's fracture is over (silc.load_over on its records) and it broke the
    specimen (largest fragment below analysis.broken_mass_fraction of the mass)."""
    if not load_over(sim, cfg, start_step, broken_before):
        return False
    return largest_fragment_fraction_now(sim, spec)[0] < cfg["analysis"]["broken_mass_fraction"]


def sweep_debris(sim, spec, cfg: dict) -> float:
    """Between impacts, as a tester clears the anvil: every fragment but the largest (and
    those glued to the rod) that lies near the specimen is moved aside, out of the
    ball's path (rigidly: its bonds are unchanged), and stopped. Returns the mass moved
    this time (g)."""
    _, labels = largest_fragment_fraction_now(sim, spec)
    P = sim.particles
    main = labels == 0
    glued = sim.walls.rod_bonded.astype(bool)
    keep = np.zeros(int(labels.max()) + 1, bool)
    keep[0] = True
    keep[np.unique(labels[glued])] = True
    cx, cz = float(P.x[main, 0].mean()), float(P.x[main, 2].mean())
    span = float(np.max(np.hypot(P.x[main, 0] - cx, P.x[main, 2] - cz)))
    reach = cfg["ball"]["radius"] + span + 2.0 * spec.r_max
    near = np.hypot(P.x[:, 0] - cx, P.x[:, 2] - cz) < reach
    move = ~keep[labels]
    move &= np.isin(labels, np.unique(labels[move & near]))      # whole fragments
    if not move.any():
        return 0.0
    P.x[move, 0] += cx + 2.0 * reach - float(np.min(P.x[move, 0]))
    P.v[move] = 0.0
    P.w[move] = 0.0
    vol = 4.0 / 3.0 * np.pi * spec.radii[move] ** 3
    return float(cfg["material"]["density"] * vol.sum())


def launch_ball(sim, spec, cfg: dict, v0: float) -> int:
    """Re-centre the ball over the specimen (the largest fragment's centroid, as a
    tester puts the particle back under the ball) and put it FLIGHT_MARGIN_STEPS of
    travel above its first contact, moving down at v0; returns the step of that
    contact."""
    _, labels = largest_fragment_fraction_now(sim, spec)
    main = labels == 0
    x, r = sim.particles.x, sim.particles.r
    vol = r[main] ** 3
    cx = float(np.sum(x[main, 0] * vol) / vol.sum())
    cz = float(np.sum(x[main, 2] * vol) / vol.sum())
    R = cfg["ball"]["radius"]
    # the first contact on the ball's new vertical line x = cx, z = cz
    shifted = x - np.array([cx, 0.0, cz])
    top = float(np.max(shifted[main, 1] + r[main]))
    y0 = top + R + cfg["ball"]["gap"]
    near = np.hypot(shifted[:, 0], shifted[:, 2]) < R + np.max(r)     # not swept debris
    travel = first_contact_travel(types.SimpleNamespace(positions=shifted[near],
                                                        radii=r[near]), y0, R)
    sim.ball_state[B_X], sim.ball_state[B_Z] = cx, cz
    sim.ball_state[B_Y] = y0 - travel + FLIGHT_MARGIN_STEPS * v0 * sim.dt
    sim.ball_state[[B_VX, B_VZ]] = 0.0
    sim.ball_state[B_VY] = -v0
    sim.ball_state[[B_FX, B_FY, B_FZ]] = 0.0
    return sim.step + FLIGHT_MARGIN_STEPS


def park_ball(sim) -> None:
    sim.ball_state[B_Y] = float(np.max(sim.particles.x[:, 1])) + PARK_HEIGHT_MM
    sim.ball_state[[B_VX, B_VY, B_VZ, B_FX, B_FY, B_FZ]] = 0.0


def impact_row(sim, spec, cfg, n: int, start: int, contact: int, reason: str,
               broken_before: int, mass: float, v0: float) -> dict:
    """The measures of impact n from its records and the state at its end."""
    ts = _impact_records(sim, start)
    a = cfg["analysis"]
    dt_rec = sim.dt * sim.record_every
    meas = silc_measures(ts, mass, sim.n_bonds, dt_rec, cutoff_khz=a["filter_cutoff"],
                         order=a["filter_order"], stiffness_range=tuple(a["stiffness_range"]))
    frag, _ = fragment_table(spec.n_particles, spec.bonds, sim.bonds.alive.astype(bool),
                             spec.radii, cfg["material"]["density"])
    fs = fragment_summary(frag, a["major_fragment_fraction"])
    mb = cfg["ball"]["mass"]
    vr = float(sim.ball_velocity[1])
    e_in = 0.5 * mb * v0 * v0
    intact_before = sim.n_bonds - broken_before
    return {
        "impact": n, "start_step": start, "contact_step": contact, "end_step": int(sim.step),
        "stop_reason": reason, "peak_rod_force_N": meas["fracture_force_N"],
        "stiffness_N_per_mm": meas["stiffness_N_per_mm"],
        "deformation_at_peak_mm": meas["deformation_at_peak_mm"],
        "broken_bonds_new": sim.n_broken - broken_before,
        "broken_bonds_total": sim.n_broken,
        "broken_bonds_pct": 100.0 * sim.n_broken / max(sim.n_bonds, 1),
        "bond_damage": (sim.n_broken - broken_before) / max(intact_before, 1),
        "impact_energy_mJ": e_in,
        "rebound_speed_m_per_s": vr if vr > 0 else 0.0,
        "energy_kept_mJ": e_in - 0.5 * mb * max(vr, 0.0) ** 2,
        "n_fragments": fs["n_fragments"],
        "largest_fragment_mass_fraction": fs["largest_fragment_mass_fraction"],
        "broken": bool(fs["largest_fragment_mass_fraction"] < a["broken_mass_fraction"]),
    }


def impact_damage(rows: list) -> pd.DataFrame:
    """The impacts table with the stiffness damage of each impact: 1 - k_{n+1} / k_n
    (the stiffness of impact n+1 is the specimen's after impact n; NaN for the last)."""
    from ..analysis.breakage import stiffness_damage

    df = pd.DataFrame(rows)
    k = df["stiffness_N_per_mm"].to_numpy(dtype=float)
    df["stiffness_damage"] = stiffness_damage(k)
    df["stiffness_loss_cumulative"] = 1.0 - k / k[0] if len(k) else k
    return df


def _state(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


def run_repeated(cfg: dict, out_dir, *, progress=None, resume=False,
                 checkpoint_every=None) -> dict:
    """Run ball.impacts impacts on one specimen; writes impacts.parquet beside the SILC
    outputs of the final state (fragments, sieve, summary)."""
    from ..analysis.breakage import fit_tavares_king

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sim, spec, info = build_silc(cfg)
    if getattr(sim, "comm", None) is not None:
        raise ConfigError("ball.impacts: repeated impacts run on one MPI rank; start the run "
                          "without mpiexec/srun (or set ball.impacts: 1)")
    t_setup = time.perf_counter() - t0
    chash = config_hash(cfg)
    b = cfg["ball"]
    v0 = impact_speed(cfg)
    mass = specimen_mass(spec, cfg["material"]["density"])
    cap_ms, _ = time_cap(cfg, info)
    cap = int(math.ceil(cap_ms / sim.dt))
    settle = int(math.ceil(b["settle_time"] / sim.dt))
    # the impact loop's state: which impact, which phase, where it ends, the rows so far
    st = {"impact": 1, "phase": "impact", "start": int(sim.step),
          "contact": int(info["contact_step"]), "end": int(info["contact_step"]) + cap,
          "broken_before": 0, "rows": []}
    ckpt = start_run(sim, cfg, out, chash, resume, checkpoint_every,
                     extra=lambda: write_json(st, out / STATE),
                     restore=lambda: st.update(_state(out / STATE) or {}))
    bar = Progress(b["impacts"] * (cap + settle) * sim.dt, progress)
    stop_every = Trigger(period=CHECK_EVERY)
    try:
        while True:
            # the checkpoint comes last: it saves the state after every other operation
            last = [CheckpointOp(ckpt, st["end"], close=False)]
            ops = [ProgressOp(bar, close=False)]
            if st["phase"] == "impact":
                s0, nb0 = st["start"], st["broken_before"]
                ops += [StopRule(lambda s: ball_left(s, cfg, s0), "ball_rebounded",
                                 Trigger(period=CHECK_EVERY, after=st["contact"])),
                        StopRule(lambda s: broken_and_over(s, spec, cfg, s0, nb0),
                                 "fracture_over", stop_every)]
                reason = drive(sim, st["end"], ops + last, chunk=CHECK_EVERY) or "time_cap"
                row = impact_row(sim, spec, cfg, st["impact"], st["start"], st["contact"],
                                 reason, st["broken_before"], mass, v0)
                row["debris_swept_before_g"] = st.get("debris_g", 0.0)
                st["rows"].append({k: v.item() if isinstance(v, np.generic) else v
                                   for k, v in row.items()})
                if row["broken"] or st["impact"] >= b["impacts"]:
                    break
                park_ball(sim)
                st["debris_g"] = st.get("debris_g", 0.0) + sweep_debris(sim, spec, cfg)
                st.update(phase="settle", start=int(sim.step), end=int(sim.step) + settle)
            else:
                drive(sim, st["end"], ops + [Quench()] + last, chunk=CHECK_EVERY)
                contact = launch_ball(sim, spec, cfg, v0)
                st.update(phase="impact", impact=st["impact"] + 1, start=int(sim.step),
                          contact=contact, end=contact + cap, broken_before=sim.n_broken)
    finally:
        ckpt.close()
        bar.close()
    imp = impact_damage(st["rows"])
    last = imp.iloc[-1]
    broke = bool(last["broken"])
    done = imp[~imp["broken"]]
    ek = 0.5 * b["mass"] * v0 * v0 / mass          # mJ/g = J/kg
    extra = {
        "n_impacts": int(len(imp)),
        "impacts_to_fracture": int(last["impact"]) if broke else np.nan,
        "fractured_by_impacts": broke,
        "impact_specific_energy_J_per_kg": ek,
        "cumulative_input_energy_mJ": float(imp["impact_energy_mJ"].sum()),
        # the stiffness loss the specimen had accumulated when the impact that broke it
        # began (its loading branch measures the specimen all earlier impacts left)
        "critical_stiffness_loss": float(last["stiffness_loss_cumulative"]) if broke
        else np.nan,
        "first_impact_peak_force_N": float(imp["peak_rod_force_N"].iloc[0]),
        "first_impact_stiffness_N_per_mm": float(imp["stiffness_N_per_mm"].iloc[0]),
    }
    # Tavares & King: gamma and the initial fracture energy Em0 from the stiffness
    # damages of the impacts that did not break the specimen
    dmg = imp["stiffness_damage"].to_numpy()[:len(done)]
    dmg = dmg[np.isfinite(dmg)]
    fit = fit_tavares_king(ek, dmg) if len(dmg) >= 2 else {}
    extra.update(tk_gamma=fit.get("gamma", np.nan), tk_gamma_se=fit.get("gamma_se", np.nan),
                 tk_fracture_energy_J_per_kg=fit.get("Em0", np.nan),
                 tk_fracture_energy_J_per_kg_se=fit.get("Em0_se", np.nan),
                 tk_fit_note=fit.get("note", "needs the damage of at least 2 impacts that "
                                     "did not break it"))
    imp.insert(0, "job_id", chash)
    write_parquet(imp, out / IMPACTS)
    wall = time.perf_counter() - t0
    row = write_results(sim, spec, cfg, info, out, wall, t_setup, str(last["stop_reason"]),
                        measure_from_step=int(last["start_step"]), extra=extra)
    for p in (out / CHECKPOINT, out / CHECKPOINT_META, out / STATE):
        p.unlink(missing_ok=True)
    return row
