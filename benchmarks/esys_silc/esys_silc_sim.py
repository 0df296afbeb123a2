#!/usr/bin/env esysparticle
"""ESyS-Particle 2.3.5 side of benchmarks/bench_silc.py (our own script).

    mpirun --allow-run-as-root -np 2 esysparticle benchmarks/esys_silc/esys_silc_sim.py CASE.json

CASE.json (written by bench_silc.py) names the .geo specimen (tag 2: rod-band particles)
and every parameter of the SILC test as silcsim resolves it: the rod plane y = 0 glued to
the tag-2 particles (normal only, k = factor x pi r), the kinematic ball moved down by
f(k) v0 dt before each step (f = min(k/ramp, 1)), friction between unbonded spheres,
gravity. Writes rod_force.dat (the rod's force every `record_every` steps) and run.json
(steps, wall time of sim.run()) beside CASE.json.
"""
import json
import os
import sys
import time

from esys.lsm import (
    BrittleBeamPrms,
    FrictionPrms,
    GravityPrms,
    LsmMpi,
    NRotElasticSphereBodyPrms,
    NRotSoftBondedWallPrms,
    Runnable,
    WallVectorFieldSaverPrms,
)
from esys.lsm.util import Vec3

case_file = sys.argv[1]
c = json.load(open(case_file))
here = os.path.dirname(os.path.abspath(case_file))
P = lambda name: os.path.join(here, name)
if os.path.exists(P("rod_force.dat")):
    os.remove(P("rod_force.dat"))     # ESyS savers append
n = c["steps"]
dt = c["dt"]
Y = c["youngs_modulus"]
sim = LsmMpi(numWorkerProcesses=1, mpiDimList=[1, 1, 1])
sim.initNeighbourSearch(particleType="RotSphere", gridSpacing=2.5 * c["r_max"],
                        verletDist=c["skin"])
sim.setNumTimeSteps(n)
sim.setTimeStepSize(dt)
sim.readGeometry(c["geo"])
for tag in (1, 2):
    sim.setParticleDensity(tag=tag, mask=-1, Density=c["density"])
sim.createWall(name="rod", posn=Vec3(0, 0, 0), normal=Vec3(0, 1, 0))
sim.createSphereBody(name="ball", posn=Vec3(0, c["ball_y0"], 0), radius=c["ball_radius"])
sim.createInteractionGroup(BrittleBeamPrms(name="bonds", youngsModulus=Y,
                                           poissonsRatio=c["poisson_ratio"],
                                           cohesion=c["cohesion"], tanAngle=c["tan_angle"],
                                           tag=1))
sim.createInteractionGroup(FrictionPrms(name="friction", youngsModulus=Y,
                                        poissonsRatio=c["poisson_ratio"],
                                        dynamicMu=c["friction"], staticMu=c["friction"]))
sim.createExclusion("bonds", "friction")
sim.createInteractionGroup(NRotSoftBondedWallPrms(
    name="rod_glue", wallName="rod", normalK=c["rod_k_factor"], shearK=0.0, particleTag=2,
    tagMask=-1, scaling=True))
sim.createInteractionGroup(NRotElasticSphereBodyPrms(name="ball_contact", sphereName="ball",
                                                     normalK=c["ball_k_factor"]))
sim.createInteractionGroup(GravityPrms(name="gravity", acceleration=Vec3(0, -c["gravity"], 0)))


class BallMover(Runnable):
    """the ball moves down by f(k) v0 dt before step k, f = min(k/ramp, 1)"""

    def __init__(self):
        Runnable.__init__(self)

    def run(self):
        k = sim.getTimeStep()
        f = 1.0 if c["ramp_steps"] <= 0 else min(float(k) / c["ramp_steps"], 1.0)
        sim.moveSphereBodyBy("ball", Vec3(0, -f * c["speed"] * dt, 0))


mover = BallMover()           # keep a reference: ESyS does not own it
sim.addPreTimeStepRunnable(mover)
sim.createFieldSaver(WallVectorFieldSaverPrms(
    wallName=["rod"], fieldName="Force", fileName=P("rod_force.dat"), fileFormat="RAW_SERIES",
    beginTimeStep=0, endTimeStep=n, timeStepIncr=c["record_every"]))
t0 = time.time()
sim.run()
json.dump({"steps": n, "dt": dt, "wall_time_s": time.time() - t0}, open(P("run.json"), "w"),
          indent=1)
