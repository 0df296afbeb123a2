"""The rod plane (docs/model.md §5) and the spherical impactor (docs/model.md §6): contact laws, the
kinematic ball's prescribed path, and a dynamic ball bouncing on a rod-bonded sphere."""
import math

import numpy as np
import pytest

from silcsim.engine import Ball, Material, Rod, Simulation, time_step

Y = 3350.0
RHO = 1.6e-3
HUGE = 1e20


def prescribed(x, r, **kw):
    """Particles with huge masses: they stay where they are put (F/m dt ~ 0)."""
    return Simulation(np.array(x, float), r, masses=[HUGE] * len(r),
                      materials=[Material(Y, 0.25)], dt=1e-5, check_dt=False, threads=1, **kw)


def test_rod_glue_springs_and_repulsive_contact():
    r = [0.5, 0.3, 0.4, 0.6]
    # 0, 1 glued (centre within 2.5*0.6 = 1.5 of y = 0 at t=0); 2, 3 free
    x = [[0, 0.5, 0], [2, 1.2, 0], [4, 1.6, 0], [6, 5.0, 0]]
    kw = 0.1 * Y
    sim = prescribed(x, r, rod=Rod(stiffness=kw, bond_distance=2.5 * 0.6), gravity=0.0)
    np.testing.assert_array_equal(sim.walls.rod_bonded, [1, 1, 0, 0])
    P = sim.particles
    P.x[0, 1] = 0.5 - 0.01      # glue in compression
    P.x[1, 1] = 1.2 + 0.02      # glue in tension (no prestress: displacement since t=0)
    P.x[1, 0] += 0.3            # sideways: the glue has no shear stiffness
    P.x[2, 1] = 0.35            # free sphere penetrating the plane by 0.05
    P.x[3, 1] = 0.7             # free, above the plane: nothing
    sim.run(1)
    k = kw * np.pi * np.array(r)
    f = np.array([k[0] * 0.01, -k[1] * 0.02, k[2] * 0.05, 0.0])   # y force on each sphere
    s = sim.series().iloc[-1]
    assert s["rod_force_N"] == pytest.approx(f.sum(), rel=1e-9)
    assert s["rod_energy_mJ"] == pytest.approx(0.5 * (k[0] * 0.01**2 + k[1] * 0.02**2
                                                      + k[2] * 0.05**2), rel=1e-6)
    # forces actually applied (velocity change of one step)
    F = P.m[:, None] * P.v / sim.dt
    np.testing.assert_allclose(F[:, 1], f, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(F[:, [0, 2]])) < 1e-12
    # free spheres do not meet the plane when rod.contact is off
    sim2 = prescribed(x, r, rod=Rod(stiffness=kw, bond_distance=1.5, contact=False),
                      gravity=0.0)
    sim2.particles.x[2, 1] = 0.35
    sim2.run(1)
    assert sim2.series().iloc[-1]["rod_force_N"] == 0.0


def test_ball_contact_force_law():
    Rs = 5.0
    c = np.array([0.3, 10.0, -0.2])
    rng = np.random.default_rng(4)
    dirs = rng.normal(size=(6, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    r = rng.uniform(0.2, 0.6, 6)
    dist = np.array([-0.05, 0.01, 0.1, 0.19, 0.3, 0.7]) * r / 0.5 + 0   # surface gap
    dist[-1] = r[-1] * 1.01                                             # not touching
    x = c + dirs * (Rs + dist)[:, None]
    ksb = 4 * Y
    sim = prescribed(x, list(r), gravity=0.0, contacts=False,
                     ball=Ball(radius=Rs, centre=tuple(c), stiffness=ksb, mode="kinematic",
                               speed=0.0))
    sim.run(1)
    k = ksb * np.pi * r
    pen = np.maximum(r - dist, 0.0)
    f = (k * pen)[:, None] * dirs
    P = sim.particles
    np.testing.assert_allclose(P.m[:, None] * P.v / sim.dt, f, rtol=1e-9, atol=1e-12)
    s = sim.series().iloc[-1]
    # the ball feels the opposite
    assert s["ball_force_x_N"] == pytest.approx(-f[:, 0].sum(), rel=1e-9)
    assert s["ball_force_N"] == pytest.approx(-f[:, 1].sum(), rel=1e-9)
    assert s["ball_force_z_N"] == pytest.approx(-f[:, 2].sum(), rel=1e-9)
    assert s["ball_contact_energy_mJ"] == pytest.approx((0.5 * k * pen**2).sum(), rel=1e-9)


def expected_kinematic_y(y0, v0, dt, ramp, k):
    """Ball centre y after steps 0..k-1: each step i moves it by min(i/ramp, 1) v0 dt."""
    y = y0
    for i in range(k):
        y += -(min(i / ramp, 1.0) * v0 * dt)
    return y


def test_kinematic_ball_follows_its_prescribed_path_exactly():
    """Also while it presses into a rod-bonded sphere (it never decelerates)."""
    r = 0.5
    Rs = 25.4
    y0 = 2 * r + Rs + 0.2
    v0 = math.sqrt(2 * 9.81e-3 * 100.0)
    ramp = 1000
    sim = Simulation(np.array([[0.0, r, 0.0]]), [r], density=RHO,
                     materials=[Material(Y, 0.25)],
                     rod=Rod(stiffness=0.1 * Y, bond_distance=2.5 * r),
                     ball=Ball(radius=Rs, centre=(0.0, y0, 0.0), stiffness=4 * Y,
                               mode="kinematic", speed=v0, ramp_steps=ramp), threads=1)
    dt = sim.dt
    done = 0
    for chunk in (1, 1, 7, 500, 491, 1, 2000, 3000):
        sim.run(chunk)
        done += chunk
        assert sim.ball_position[1] == pytest.approx(
            expected_kinematic_y(y0, v0, dt, ramp, done), rel=0, abs=1e-12)
    s = sim.series()
    ks = np.arange(len(s))
    want = np.array([expected_kinematic_y(y0, v0, dt, ramp, k + 1) for k in range(0, len(s), 97)])
    np.testing.assert_allclose(s["ball_y_mm"].to_numpy()[::97], want, rtol=0, atol=1e-12)
    vel = -np.minimum(ks / ramp, 1.0) * v0
    np.testing.assert_allclose(s["ball_velocity_mm_per_ms"], vel, rtol=1e-9, atol=1e-12)
    assert s["ball_force_N"].max() > 10.0, "the ball should have pressed into the sphere"
    assert s["ball_velocity_mm_per_ms"].iloc[-1] == pytest.approx(-v0, rel=1e-12)


def test_dynamic_ball_rebounds_with_its_impact_speed_and_conserves_energy():
    r = 0.5
    Rs = 25.4
    mass = 535.25
    v0 = math.sqrt(2 * 9.81e-3 * 100.0)
    gap = 0.2
    y0 = 2 * r + Rs + gap
    sim = Simulation(np.array([[0.0, r, 0.0]]), [r], density=RHO,
                     materials=[Material(Y, 0.25)],
                     rod=Rod(stiffness=0.1 * Y, bond_distance=2.5 * r),
                     ball=Ball(radius=Rs, centre=(0.0, y0, 0.0), stiffness=4 * Y,
                               mode="dynamic", speed=v0, mass=mass), threads=1)
    assert sim.dt == pytest.approx(time_step(RHO, r, r, Y))
    assert sim.walls.rod_bonded[0] == 1

    def left_contact(s):
        ser = s.series()
        f = ser["ball_force_N"].to_numpy()
        return f.max() > 0 and f[-1] == 0.0 and ser["ball_velocity_mm_per_ms"].iloc[-1] > 0

    assert sim.run_until(left_contact, max_steps=100_000, check_every=2000)
    s = sim.series()
    f = s["ball_force_N"].to_numpy()
    vb = s["ball_velocity_mm_per_ms"].to_numpy()
    on = np.nonzero(f > 0)[0]
    first, last = on[0], on[-1]
    v_in = -vb[first - 1]
    v_out = vb[last + 1]
    assert v_in == pytest.approx(math.sqrt(v0**2 + 2 * 9.81e-3 * gap), rel=1e-3)
    assert f.max() > 100.0
    assert v_out == pytest.approx(v_in, rel=0.01), (v_in, v_out)
    # total energy incl. the ball's kinetic and potential energy, through the bounce
    E = sim.total_energy()
    ke_ball = 0.5 * mass * v_in**2
    assert s["ball_kinetic_energy_mJ"].iloc[0] == pytest.approx(0.5 * mass * v0**2, rel=1e-3)
    assert np.max(np.abs(E - E[0])) < 0.01 * ke_ball
    # the rod carried the load during the bounce
    assert s["rod_force_N"].max() == pytest.approx(f.max(), rel=0.05)


def test_kinematic_ball_force_uses_the_position_after_that_steps_move():
    """ESyS moves the ball at the start of step k, before that step's forces."""
    r, Rs, ksb = 0.5, 5.0, 4 * Y
    v0, ramp = 2.0, 10
    y0 = 2 * r + Rs - 0.01          # already 0.01 into the (fixed) sphere
    sim = prescribed([[0.0, r, 0.0]], [r], gravity=0.0,
                     ball=Ball(radius=Rs, centre=(0.0, y0, 0.0), stiffness=ksb,
                               mode="kinematic", speed=v0, ramp_steps=ramp))
    sim.run(30)
    s = sim.series()
    yb = s["ball_y_mm"].to_numpy()
    pen = r - ((yb - r) - Rs)
    np.testing.assert_allclose(s["ball_force_N"], ksb * np.pi * r * pen, rtol=1e-9)
    assert yb[0] == y0 and yb[1] == pytest.approx(y0 - v0 * sim.dt / ramp, rel=1e-14)


def test_esys_rebond_repicks_the_glued_set_at_rebuilds():
    """docs/model.md §5 rod.esys_rebond: at each neighbour-list rebuild the glued set becomes the
    tagged spheres whose centre is within the band; springs act on the displacement since
    t=0; untagged spheres never meet the rod."""
    r = [0.5, 0.5, 0.5, 0.5]
    band = 1.5
    # 0: tagged, starts outside the band; 1: tagged, glued; 2: untagged in the band;
    # 3: tagged, glued, stays
    x0 = np.array([[0.0, 2.0, 0], [3.0, 1.0, 0], [6.0, 0.6, 0], [9.0, 0.5, 0]])
    kw = 0.1 * Y
    sim = prescribed(x0, r, gravity=0.0, skin=0.1,
                     rod=Rod(stiffness=kw, bond_distance=band, contact=False,
                             esys_rebond=True, tagged=np.array([1, 1, 0, 1], bool)))
    np.testing.assert_array_equal(sim.walls.rod_bonded, [0, 1, 0, 1])
    k = kw * np.pi * 0.5
    P = sim.particles
    sim.run(1)
    assert sim.series()["rod_force_N"].iloc[-1] == 0.0
    P.x[0, 1] = 1.2     # into the band: joins already stretched by -0.8
    P.x[1, 1] = 1.7     # out of the band: dropped
    P.x[2, 1] = 0.3     # untagged, through the plane: nothing
    P.x[3, 1] = 0.49    # glued, compressed by 0.01
    sim.run(1)          # moved more than skin/2 -> rebuild flagged for the next step
    f_old = -k * (1.7 - 1.0) + k * 0.01
    assert sim.series()["rod_force_N"].iloc[-1] == pytest.approx(f_old, rel=1e-9)
    sim.run(1)
    np.testing.assert_array_equal(sim.walls.rod_bonded, [1, 0, 0, 1])
    f_new = k * 0.8 + k * 0.01
    assert sim.series()["rod_force_N"].iloc[-1] == pytest.approx(f_new, rel=1e-9)
