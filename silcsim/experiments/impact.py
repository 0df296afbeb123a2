"""The other breakage testers (docs/breakage.md): a drop-weight tester and a target-impact
(rotary breakage) tester, both on a rigid, frictional anvil plate y = 0.

    summary = run_drop_weight(cfg, out_dir)    # experiment: drop_weight
    summary = run_target_impact(cfg, out_dir)  # experiment: target_impact

Drop weight: the specimen rests on the anvil; the ball (ball.*: a sphere, or with
ball.shape: flat a flat-faced cylinder as the JK tester's) is a free rigid weight
under gravity that enters at its impact speed (ball.specific_energy, else drop_height /
speed) just above the specimen, crushes it against the anvil, and meets the anvil too.
Target impact: the specimen flies at target.speed (and target.spin) against the anvil
plate. Both run until bonds no longer break and the weight has rebounded or come to rest
(or, target: nothing touches the plate), or the cap (`quiet`), and write the SILC test's
result files (the anvil's force is the rod_force_N channel: the DWT's load cell) plus
the energy balance of the impact.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..analysis import breaking_rate
from ..config import config_hash
from ..engine import Ball, Rod, Simulation, time_step
from ..engine.state import P_BALL_ANVIL_K, P_BALL_FACE, P_BALL_M, P_GY
from ..errors import ConfigError
from ..layout import CHECKPOINT, CHECKPOINT_META
from .common import Progress, load_specimen, materials, specimen_mass, start_run
from .driver import CheckpointOp, ProgressOp, StopRule, Trigger, drive
from .silc import (
    CHECK_EVERY,
    FLIGHT_MARGIN_STEPS,
    SnapshotOp,
    first_contact_travel,
    impact_speed,
    nominal_radii,
    write_results,
)


def anvil_rod(cfg: dict, ball_radius: float = 0.0) -> Rod:
    """The anvil plate as the engine's rod plane: nobody glued, a repulsive normal spring
    k = anvil.stiffness_factor x Yb x pi x r per sphere, Coulomb friction with a
    tangential spring of the spheres' contact ratio ks/kn = 1 / (2 (1 + nu_b))."""
    m, a = cfg["material"], cfg["anvil"]
    Y = m["youngs_modulus"]
    mu = m["friction"] if a["friction"] is None else a["friction"]
    mu_d = a["friction_dynamic"]
    if mu_d is None:
        mu_d = mu if a["friction"] is not None else (m.get("friction_dynamic") or mu)
    return Rod(stiffness=a["stiffness_factor"] * Y, bond_distance=-1.0, contact=True,
               friction=mu, friction_dynamic=mu_d,
               shear_ratio=1.0 / (2.0 * (1.0 + m["poisson_ratio"])),
               ball_stiffness=a["stiffness_factor"] * Y * math.pi * ball_radius)


def on_anvil(spec):
    """The specimen moved so that its lowest sphere touches the plane y = 0."""
    spec.positions[:, 1] -= float(np.min(spec.positions[:, 1] - spec.radii))
    return spec


def weight_speed(cfg: dict, mass_g: float) -> float:
    """The weight's impact speed: from ball.specific_energy (Ecs: 1/2 m_w v^2 = Ecs x
    specimen mass), else drop_height / speed as the SILC test."""
    e = cfg["ball"].get("specific_energy")
    if e is None:
        return impact_speed(cfg)
    return math.sqrt(2.0 * e * mass_g / cfg["ball"]["mass"])


def _radii_and_step(cfg, spec) -> tuple[float, float, float]:
    """(Rmin, Rmax, dt): the nominal radii and the time step they give (as the SILC test)."""
    m, run = cfg["material"], cfg["run"]
    rmin, rmax = nominal_radii(spec, cfg["specimen"])
    return rmin, rmax, run["dt"] or time_step(m["density"], rmin, rmax, m["youngs_modulus"],
                                              run["dt_factor"])


def _simulation(cfg, spec, rod, ball, velocities=None, angular=None, ke_ref=1.0):
    m, run = cfg["material"], cfg["run"]
    rmin, rmax, dt = _radii_and_step(cfg, spec)
    mats = materials(cfg)
    sim = Simulation(spec.positions, spec.radii, density=m["density"], bonds=spec.bonds,
                     bond_material=spec.bond_material, materials=mats,
                     contact_material=mats[0], dt=dt, gravity=cfg["gravity"],
                     skin=run["skin_factor"] * rmin, rod=rod, ball=ball, tags=spec.tags,
                     record_every=run["record_every"], threads=run["threads"],
                     ke_limit=1e3 * max(ke_ref, 1.0),
                     contact_after_break=run["contact_after_break"],
                     velocities=velocities, angular_velocities=angular)
    from ..engine.mpi import distribute
    return distribute(sim, run.get("decomposition_axis", "x")), rmin, rmax, dt


def build_drop_weight(cfg: dict, spec=None):
    """A ready-to-run drop-weight Simulation, the specimen and the set-up facts (the
    weight's settings are checked when the config is read: config.loader)."""
    spec = on_anvil(load_specimen(cfg["specimen"]) if spec is None else spec)
    mass = specimen_mass(spec, cfg["material"]["density"])
    b = cfg["ball"]
    v0 = weight_speed(cfg, mass)
    top = float(np.max(spec.positions[:, 1] + spec.radii))
    flat = b["shape"] == "flat"
    if flat:
        # the face's centre: the first contact is the highest sphere under the face
        y0 = top + b["gap"]
        under = np.hypot(spec.positions[:, 0], spec.positions[:, 2]) <= b["radius"]
        if not under.any():
            raise ConfigError("ball.radius: the flat weight's face misses the specimen; "
                              "give it a radius of at least the specimen's half width")
        travel = y0 - float(np.max((spec.positions[:, 1] + spec.radii)[under]))
    else:
        y0 = top + b["radius"] + b["gap"]
        travel = first_contact_travel(spec, y0, b["radius"])
    _, _, dt = _radii_and_step(cfg, spec)
    centre = (0.0, y0 - travel + FLIGHT_MARGIN_STEPS * v0 * dt, 0.0)
    ball = Ball(radius=b["radius"], centre=centre,
                stiffness=b["stiffness_factor"] * cfg["material"]["youngs_modulus"],
                mode="dynamic", speed=v0, mass=b["mass"], ramp_steps=0,
                shape=b["shape"])
    e_in = 0.5 * b["mass"] * v0 * v0
    sim, rmin, rmax, dt = _simulation(cfg, spec, anvil_rod(cfg, b["radius"]), ball,
                                      ke_ref=e_in)
    height = top
    info = _info(sim, spec, rmin, rmax, dt, v0, height, mass, e_in,
                 "weight's kinetic energy at impact")
    info.update(ball_start_y_mm=centre[1], contact_step=FLIGHT_MARGIN_STEPS,
                first_contact_travel_mm=travel, specimen_top_mm=top)
    return sim, spec, info


def build_target_impact(cfg: dict, spec=None):
    """A ready-to-run target-impact Simulation: the specimen target.gap above the plate,
    every sphere moving at -target.speed along y plus the spin about the z axis through
    the specimen's centre of mass."""
    spec = load_specimen(cfg["specimen"]) if spec is None else spec
    spec = on_anvil(spec)
    t = cfg["target"]
    spec.positions[:, 1] += t["gap"]
    mass = specimen_mass(spec, cfg["material"]["density"])
    v = t["speed"]
    m_i = spec.radii ** 3
    com = (spec.positions * m_i[:, None]).sum(0) / m_i.sum()
    rel = spec.positions - com
    w = t["spin"]
    vel = np.zeros_like(spec.positions)
    vel[:, 0] = -w * rel[:, 1]
    vel[:, 1] = -v + w * rel[:, 0]
    ang = np.zeros_like(spec.positions)
    ang[:, 2] = w
    sim, rmin, rmax, dt = _simulation(cfg, spec, anvil_rod(cfg), None, velocities=vel,
                                      angular=ang, ke_ref=0.5 * mass * v * v)
    P = sim.particles
    e_in = 0.5 * float(np.sum(P.m[:, None] * P.v ** 2) + np.sum(P.inertia[:, None] * P.w ** 2))
    height = float(np.ptp(spec.positions[:, 1])) + 2 * spec.r_max
    info = _info(sim, spec, rmin, rmax, dt, v, height, mass, e_in,
                 "specimen's kinetic energy at impact")
    # first contact: the gap closed at speed v
    info.update(contact_step=int(t["gap"] / max(v * dt, 1e-300)), ball_start_y_mm=np.nan,
                first_contact_travel_mm=t["gap"],
                specimen_top_mm=float(np.max(spec.positions[:, 1] + spec.radii)))
    return sim, spec, info


def _info(sim, spec, rmin, rmax, dt, v0, height, mass, e_in, source) -> dict:
    return dict(n_rod_bonded_start=0, dt_ms=dt, nominal_r_min_mm=rmin, nominal_r_max_mm=rmax,
                nominal_radii_source="specimen.r_min/r_max or packing", first_step=0,
                impact_speed_mm_per_ms=v0, specimen_height_mm=height,
                specimen_mass_g=mass, input_energy_mJ=e_in, input_energy_source=source)


def _cap(cfg, info) -> tuple[float, str]:
    if cfg["run"]["duration"] is not None:
        return float(cfg["run"]["duration"]), "run.duration"
    f = cfg["run"]["duration_factor"]
    return (f * info["specimen_height_mm"] / info["impact_speed_mm_per_ms"],
            "run.duration_factor x the specimen height at impact speed")


def quiet(sim, cfg, info, weight: bool) -> bool:
    """The impact is over: bonds no longer break (over the last run.stop_rate_window at
    most run.stop_rate_fraction of the most broken in any such window), and the weight
    has either rebounded clear of the specimen (moving up, no contact for
    run.stop_quiet_time) or come to rest (over the window its kinetic energy below
    run.stop_quiet_energy x the input and its load within twice its weight); the target
    test: nothing has touched the plate for stop_quiet_time. Fragments that fly off keep
    their kinetic energy (nothing damps them), so they are not waited for, as a
    laboratory tester does not."""
    rec = sim.records()
    ch = sim.channels
    run = cfg["run"]
    n = max(1, int(math.ceil(run["stop_quiet_time"] / (sim.dt * sim.record_every))))
    if len(rec) < n + 1 or sim.n_broken == 0:
        return False
    t = rec[:, ch.index("time_ms")]
    rate = breaking_rate(t, sim.n_bonds - rec[:, ch.index("intact_bonds")],
                         run["stop_rate_window"])
    last = int(np.searchsorted(t, t[-1] - run["stop_rate_window"], side="left"))
    if rate[last:].max() > run["stop_rate_fraction"] * rate.max():
        return False
    if weight:
        f = rec[-n:, ch.index("ball_force_N")]
        clear = sim.ball_velocity[1] > 0 and bool(np.all(f == 0.0))
        # at rest: slow over the whole window, carried by no more than about its own
        # weight (not at the turn of a bounce on the bed) and not on the anvil
        mg = float(sim.prm[P_BALL_M]) * float(-sim.prm[P_GY])
        still = (bool(np.all(rec[last:, ch.index("ball_kinetic_energy_mJ")]
                             < run["stop_quiet_energy"] * info["input_energy_mJ"]))
                 and bool(np.all(np.abs(rec[last:, ch.index("ball_force_N")]) <= 2.0 * mg))
                 and float(sim.ball_position[1]) > float(sim.prm[P_BALL_FACE]))
        return clear or still
    return bool(np.all(rec[-n:, ch.index("rod_force_N")] == 0.0))


def energy_balance(sim, info, weight: bool) -> dict:
    """The impact's energy account at the end of the run (mJ). The input: the weight's (or
    the thrown specimen's) kinetic energy at impact. The weight's own account: input +
    the gravity work on it since the start = its kinetic energy left (rebound) + its work
    on the specimen + its spring against the anvil; weight_balance_error_pct is what
    that misses, in % of the input (the integration's error). The specimen's: what it
    was given (the weight's work; the target test: the input) + the gravity work on its
    spheres = what it holds at the end (kinetic, rotational, bonds, contacts, anvil
    springs) + the rest, dissipated (broken bonds' energy, friction)."""
    rec = sim.records()
    ch = sim.channels

    def c(name, row=-1):
        return float(rec[row, ch.index(name)])

    e_in = info["input_energy_mJ"]
    elastic = ("bond_elastic_energy_mJ", "contact_energy_mJ", "rod_energy_mJ",
               "ball_contact_energy_mJ")
    kinetic = c("kinetic_energy_mJ") + c("rotational_energy_mJ")
    held = kinetic + sum(c(k) for k in elastic)
    held0 = sum(c(k, 0) for k in elastic)
    gp = c("gravity_potential_mJ") - c("gravity_potential_mJ", 0)
    out = {"input_energy_mJ": e_in,
           "anvil_peak_force_N": float(np.max(rec[:, ch.index("rod_force_N")]))}
    if weight:
        mb, g = float(sim.ball.mass), float(-sim.prm[P_GY])
        y_end = float(sim.ball_position[1])
        gravity_work = mb * g * (info["ball_start_y_mm"] - y_end)
        rebound = c("ball_kinetic_energy_mJ")
        given = c("ball_work_mJ")
        pen = max(0.0, float(sim.prm[P_BALL_FACE]) - y_end)
        anvil = 0.5 * float(sim.prm[P_BALL_ANVIL_K]) * pen * pen
        held -= anvil                      # rod_energy_mJ holds the weight's spring too
        out.update(weight_gravity_work_mJ=gravity_work, weight_rebound_energy_mJ=rebound,
                   weight_work_on_specimen_mJ=given, weight_anvil_energy_mJ=anvil,
                   weight_balance_error_pct=100.0 * (e_in + gravity_work - rebound - given
                                                     - anvil) / e_in,
                   weight_rebound_speed_m_per_s=float(sim.ball_velocity[1]))
        gp += gravity_work                 # the weight's share of the gravity potential
    else:
        given = e_in                       # (the spheres' kinetic energy at the start)
    sphere_gravity_work = -gp
    dissipated = given + sphere_gravity_work - (held - held0)
    out.update(specimen_energy_given_mJ=given, specimen_gravity_work_mJ=sphere_gravity_work,
               fragments_kinetic_energy_mJ=kinetic, specimen_elastic_energy_mJ=held - kinetic,
               dissipated_energy_mJ=dissipated,
               dissipated_energy_pct=100.0 * dissipated / e_in if e_in > 0 else math.nan)
    return out


def run_drop_weight(cfg: dict, out_dir, **kw) -> dict:
    """Run one drop-weight test into out_dir; returns the summary row."""
    return _run(cfg, out_dir, build_drop_weight, True, **kw)


def run_target_impact(cfg: dict, out_dir, **kw) -> dict:
    """Run one target-impact test into out_dir; returns the summary row."""
    return _run(cfg, out_dir, build_target_impact, False, **kw)


def _run(cfg, out_dir, build, weight: bool, *, progress=None, resume=False,
         checkpoint_every=None) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sim, spec, info = build(cfg)
    t_setup = time.perf_counter() - t0
    ckpt = start_run(sim, cfg, out, config_hash(cfg), resume, checkpoint_every)
    cap, source = _cap(cfg, info)
    info["time_cap"] = (cap, source)
    end = info["contact_step"] + int(math.ceil(cap / info["dt_ms"]))
    if cfg["run"].get("max_steps"):
        end = min(end, int(cfg["run"]["max_steps"]))
    bar = Progress(end * sim.dt, progress if sim.is_root else False)
    ops = [ProgressOp(bar)]
    snaps = {info["contact_step"] + int(round(t / sim.dt)): False
             for t in cfg["output"].get("snapshot_times") or []}
    if snaps:
        ops.append(SnapshotOp(spec, out, info, snaps))
    if cfg["run"]["stop"] == "adaptive":
        at = Trigger(period=CHECK_EVERY, after=info["contact_step"])
        ops.append(StopRule(lambda s: quiet(s, cfg, info, weight),
                            "quiet" if weight else "left_target", at))
    ops.append(CheckpointOp(ckpt, end))
    reason = drive(sim, end, ops, chunk=CHECK_EVERY) or (
        "time_cap" if cfg["run"]["stop"] == "adaptive" else "duration")
    info["checkpoints_written"] = ckpt.saved
    info["checkpoint_seconds"] = ckpt.seconds
    sim.gather()
    extra = energy_balance(sim, info, weight)
    extra["input_energy_source"] = info["input_energy_source"]
    summary = write_results(sim, spec, cfg, info, out, time.perf_counter() - t0, t_setup,
                            reason, extra=extra)
    for p in (out / CHECKPOINT, out / CHECKPOINT_META):
        if p.exists():
            p.unlink()
    return summary
