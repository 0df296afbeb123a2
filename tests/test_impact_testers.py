"""The drop-weight and target-impact testers (docs/breakage.md): the frictional anvil
plate against analytic cases (Coulomb sliding and rolling, elastic rebound, energy
conservation of a weight on a bonded pair), the two experiments end to end, and the
Vogel-Peukert fit on synthetic data."""
import math

import numpy as np
import pytest

from silcsim.analysis.breakage import fit_vogel_peukert, vogel_peukert_probability
from silcsim.config import load_config
from silcsim.engine import Ball, Material, Rod, Simulation
from silcsim.errors import ConfigError
from silcsim.experiments import run_job

Y = 3350.0
RHO = 1.6e-3
G = 9.81e-3


def sphere_on_plate(r, mu, v, gravity=G, y=None, dt=1e-4):
    sim = Simulation(np.array([[0.0, r if y is None else y, 0.0]]), [r], density=RHO,
                     materials=[Material(Y, 0.25)], gravity=gravity, dt=dt, threads=1,
                     rod=Rod(stiffness=0.5 * Y, bond_distance=-1.0, friction=mu,
                             shear_ratio=0.4))
    sim.particles.v[0] = v
    return sim


def test_sliding_on_the_plate_meets_the_coulomb_limit_then_rolls():
    r, mu, v0 = 0.5, 0.5, 0.05
    sim = sphere_on_plate(r, mu, (v0, 0.0, 0.0))
    P = sim.particles
    P.x[0, 1] = r - P.m[0] * G / (0.5 * Y * math.pi * r)     # resting penetration
    t, v, w = [], [], []
    for _ in range(400):
        sim.run(100)
        t.append(sim.time)
        v.append(P.v[0, 0])
        w.append(P.w[0, 2])
    t, v, w = map(np.array, (t, v, w))
    # while it slides: dv/dt = -mu g (the Coulomb limit of the tangential spring)
    sliding = v > 5.0 / 7.0 * v0 * 1.02
    a = np.polyfit(t[sliding][:30], v[sliding][:30], 1)[0]
    assert a == pytest.approx(-mu * G, rel=2e-3)
    # then it rolls without slipping at 5/7 v0 (a solid sphere), w = -v / r
    assert v[-1] == pytest.approx(5.0 / 7.0 * v0, rel=2e-2)
    assert w[-1] == pytest.approx(-v[-1] / r, rel=2e-2)


def test_static_friction_holds_below_the_limit():
    # resting on the plate under gravity, a tangential kick that the spring takes below
    # mu fn: the contact point sticks (the sphere rolls on) instead of sliding
    r, mu = 0.5, 0.6
    sim = sphere_on_plate(r, mu, (1e-6, 0.0, 0.0), dt=2e-5)
    P = sim.particles
    k = 0.5 * Y * math.pi * r
    P.x[0, 1] = r - P.m[0] * G / k
    fn = P.m[0] * G
    T = []
    for _ in range(10):
        sim.run(200)
        T.append(np.hypot(*sim.walls.rod_T[0, [0, 2]]))
    assert 0.0 < max(T) < 0.5 * mu * fn     # the spring never reached the limit
    # a kick beyond what the spring can stop slides: the spring sits at the limit
    P.v[0, 0] = 1e-2
    sim.run(200)
    assert np.hypot(*sim.walls.rod_T[0, [0, 2]]) == pytest.approx(mu * fn, rel=1e-6)


def test_a_sphere_rebounds_elastically_from_the_plate():
    # the contact law has no damping: restitution 1 (to the integration's accuracy)
    r, v = 0.5, 2.0
    sim = sphere_on_plate(r, 0.6, (0.0, -v, 0.0), gravity=0.0, y=r + 0.01, dt=2e-5)
    sim.run(3000)
    assert sim.particles.x[0, 1] > r                         # clear of the plate again
    assert sim.particles.v[0, 1] == pytest.approx(v, rel=1e-3)
    assert abs(sim.particles.v[0, 0]) < 1e-9                 # a normal impact: no spin-up


def test_a_rigid_specimen_rebounds_from_the_plate_with_its_energy():
    # an unbreakable bonded pair thrown flat at the frictionless plate: the contact law
    # has no damping, so the total energy is conserved and the centre of mass comes back
    # at the impact speed less what went into the pair's own vibration
    r, v = 0.5, 1.0
    x = np.array([[-r, r + 0.01, 0.0], [r, r + 0.01, 0.0]])
    mat = Material(Y, 0.25, cohesion=1e12, tan_angle=1.0, friction=0.0)
    sim = Simulation(x, [r, r], density=RHO, bonds=np.array([[0, 1]]), materials=[mat],
                     gravity=0.0, dt=2e-5, threads=1,
                     velocities=np.array([[0.0, -v, 0.0]] * 2),
                     rod=Rod(stiffness=0.5 * Y, bond_distance=-1.0, friction=0.0))
    sim.run(3000)
    P = sim.particles
    assert np.all(P.x[:, 1] > r)                          # clear of the plate again
    e = sim.total_energy()
    assert np.ptp(e) < 1e-3 * e[0]                        # semi-implicit Euler: bounded
    vcm = float(np.mean(P.v[:, 1]))
    assert 0.9 * v < vcm < v * (1 + 1e-3)                 # restitution of the body ~ 1
    # what the centre of mass did not get back is in the pair's own motion
    ke_cm = 0.5 * float(P.m.sum()) * vcm ** 2
    assert e[-1] - ke_cm == pytest.approx(0.5 * float(P.m.sum()) * v * v - ke_cm,
                                          abs=1e-3 * e[0])


def test_weight_on_a_bonded_pair_on_the_anvil_conserves_energy():
    # two equal spheres bonded side by side on the frictionless anvil, a free weight
    # dropped on them; unbreakable bonds, no damping: the total energy stays put
    r = 0.5
    x = np.array([[-r, r, 0.0], [r, r, 0.0]])
    mat = Material(Y, 0.25, cohesion=1e12, tan_angle=1.0, friction=0.0)
    R = 5.0
    ball = Ball(radius=R, centre=(0.0, 2 * r + R + 0.002, 0.0), stiffness=0.5 * Y,
                mode="dynamic", speed=0.5, mass=50.0, ramp_steps=0)
    sim = Simulation(x, [r, r], density=RHO, bonds=np.array([[0, 1]]), materials=[mat],
                     gravity=G, dt=2e-5, threads=1, ball=ball,
                     rod=Rod(stiffness=0.5 * Y, bond_distance=-1.0, friction=0.0,
                             ball_stiffness=0.5 * Y * math.pi * R))
    sim.run(20000)
    f = sim.channel("ball_force_N")
    assert f.max() > 0                                       # the weight struck them
    e = sim.total_energy()
    assert np.ptp(e) < 1e-5 * abs(e[0])          # measured: 7e-9


def _cfg(kind, **sets):
    base = "configs/drop-weight-10mm.yaml" if kind == "drop_weight" else \
        "configs/target-impact-10mm.yaml"
    over = {"specimen.resolution": 0.2, "run.record_every": 5, "run.threads": 1}
    over.update(sets)
    return load_config(base, [f"{k}={v}" for k, v in over.items()])


def test_drop_weight_run_balances_the_weights_energy(tmp_path):
    row = run_job(_cfg("drop_weight"), tmp_path / "dwt", progress=False)
    assert row["stop_reason"] == "quiet"
    assert row["input_energy_mJ"] == pytest.approx(3600.0 * row["specimen_mass_g"], rel=1e-9)
    assert row["specific_input_energy_kWh_per_t"] == pytest.approx(1.0, rel=1e-9)
    # input + gravity work = rebound + work on the specimen + anvil spring, to 1 %
    assert abs(row["weight_balance_error_pct"]) < 1.0
    assert row["weight_work_on_specimen_mJ"] > 0
    assert row["broken_bonds_end_pct"] > 0
    assert 0 <= row["dissipated_energy_pct"] <= 100


def test_target_impact_breaks_more_at_higher_speed(tmp_path):
    slow = run_job(_cfg("target_impact", **{"target.speed": "10 m/s"}), tmp_path / "a",
                   progress=False)
    fast = run_job(_cfg("target_impact", **{"target.speed": "60 m/s"}), tmp_path / "b",
                   progress=False)
    for row in (slow, fast):
        assert row["stop_reason"] == "left_target"
        v = row["impact_speed_m_per_s"]
        assert row["specific_input_energy_kWh_per_t"] == pytest.approx(
            0.5 * v * v / 3600.0, rel=1e-3)
    assert fast["broken_bonds_end_pct"] > slow["broken_bonds_end_pct"]
    assert fast["largest_fragment_mass_fraction"] < slow["largest_fragment_mass_fraction"]


def test_flat_weight_face_force_law():
    from silcsim.engine.walls import flat_face_force
    k, R, c = 100.0, 2.0, (0.5, 3.0, -0.5)
    f, e = flat_face_force((0.5 + 1.9, 2.6, -0.5), 0.5, c, R, k)     # under the face
    assert f == pytest.approx((0.0, -k * 0.1, 0.0)) and e == pytest.approx(0.5 * k * 0.01)
    assert flat_face_force((0.5 + 2.1, 2.6, -0.5), 0.5, c, R, k)[1] == 0.0   # beyond it
    assert flat_face_force((0.5, 2.4, -0.5), 0.5, c, R, k)[1] == 0.0         # below it


def test_flat_drop_weight_crushes_the_bed_and_balances(tmp_path):
    row = run_job(_cfg("drop_weight", **{"ball.shape": "flat", "ball.radius": "10 mm"}),
                  tmp_path / "flat", progress=False)
    assert row["stop_reason"] == "quiet"
    assert abs(row["weight_balance_error_pct"]) < 1.0
    # the face presses the fragments against the anvil: a load far above the first break
    assert row["anvil_peak_force_N"] > 1000.0


def test_bad_tester_settings_are_one_line_config_errors():
    with pytest.raises(ConfigError, match="ball.shape"):
        load_config("configs/demo.yaml", ["ball.shape=flat"])
    with pytest.raises(ConfigError, match="ball.mode"):
        _cfg("drop_weight", **{"ball.mode": "kinematic"})
    with pytest.raises(ConfigError, match="impact speed"):
        _cfg("drop_weight", **{"gravity": 0, "ball.specific_energy": "null"})
    with pytest.raises(ConfigError, match="target.speed"):
        _cfg("target_impact", **{"target.speed": "-3 m/s"})
    with pytest.raises(ConfigError, match="ball.specific_energy"):
        _cfg("drop_weight", **{"ball.specific_energy": "1 kWh"})     # not per mass


def test_vogel_peukert_fit_recovers_known_parameters():
    rng = np.random.default_rng(7)
    f_mat, w_min, x = 0.8, 20.0, 10.0          # kg/(J m), J/kg, mm
    W = np.repeat(np.linspace(10.0, 500.0, 25), 40)
    broken = rng.random(W.size) < vogel_peukert_probability(W, x, f_mat, w_min)
    fit = fit_vogel_peukert(W, broken, x)
    assert abs(fit["f_mat"] - f_mat) < 3 * fit["f_mat_se"]
    assert abs(fit["W_min"] - w_min) < 3 * fit["W_min_se"]
    assert fit["f_mat_se"] < 0.1 * f_mat
    # no unbroken (or no broken) specimen: nothing to fit
    assert math.isnan(fit_vogel_peukert(W[:5], np.ones(5, bool), x)["f_mat"])
