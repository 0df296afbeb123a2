#!/usr/bin/env esysparticle
"""ESyS-Particle 2.3.5 side of the UCS / direct-tension comparison (our own script).

    mpirun --allow-run-as-root -np 2 esysparticle benchmarks/esys_ucs/esys_ucs_sim.py CASE_DIR

CASE_DIR holds ucs.geo and ucs.json from make_case.py. Two walls, the end spheres
soft-bonded to them (normal only, k = factor x r scaled by ESyS), moved together (apart
for tension) at the relative speed, ramped like silcsim's platens. Writes into CASE_DIR:
wall_force.dat (Fx Fy Fz of both walls every record_every steps), pos_l25.dat and
pos_l75.dat (SUM of the layer centres), nbonds.dat, run.json.
"""
import json
import os
import sys
import time

from esys.lsm import (
    BrittleBeamPrms,
    FrictionPrms,
    InteractionScalarFieldSaverPrms,
    LsmMpi,
    NRotSoftBondedWallPrms,
    Runnable,
    TaggedParticleVectorFieldSaverPrms,
    WallVectorFieldSaverPrms,
)
from esys.lsm.util import Vec3

case = sys.argv[1]
c = json.load(open(os.path.join(case, "ucs.json")))
P = lambda name: os.path.join(case, name)
for f in ("wall_force.dat", "pos_l25.dat", "pos_l75.dat", "nbonds.dat"):
    if os.path.exists(P(f)):
        os.remove(P(f))          # ESyS savers append
n = c["steps"]
dt = c["dt"]
Y = c["youngs_modulus"]
sim = LsmMpi(numWorkerProcesses=1, mpiDimList=[1, 1, 1])
# the grid must reach every glued centre from its wall (bonded-wall pairs come from it)
grid = max(2.5 * c["r_max"], c["band"] + 2.0 * c["r_max"])
sim.initNeighbourSearch(particleType="RotSphere", gridSpacing=grid,
                        verletDist=0.2 * c["r_min"])
sim.setNumTimeSteps(n)
sim.setTimeStepSize(dt)
sim.readGeometry(P("ucs.geo"))
for tag in (1, 2, 4, 8, 16):
    sim.setParticleDensity(tag=tag, mask=-1, Density=c["density"])
sim.createWall(name="bottom", posn=Vec3(0, c["y_bottom_wall"], 0), normal=Vec3(0, 1, 0))
sim.createWall(name="top", posn=Vec3(0, c["y_top_wall"], 0), normal=Vec3(0, -1, 0))
sim.createInteractionGroup(BrittleBeamPrms(name="bonds", youngsModulus=Y,
                                           poissonsRatio=c["poisson_ratio"],
                                           cohesion=c["cohesion"], tanAngle=c["tan_angle"],
                                           tag=1))
sim.createInteractionGroup(FrictionPrms(name="friction", youngsModulus=Y,
                                        poissonsRatio=c["poisson_ratio"],
                                        dynamicMu=c["friction"], staticMu=c["friction"]))
sim.createExclusion("bonds", "friction")
for wall, tag in (("bottom", 2), ("top", 4)):
    sim.createInteractionGroup(NRotSoftBondedWallPrms(
        name=wall + "_glue", wallName=wall, normalK=c["glue_k_factor"], shearK=0.0,
        particleTag=tag, tagMask=-1, scaling=True))


class PlatenMover(Runnable):
    """each wall moves by f(k) (v/2) dt per step, f = min(k/ramp, 1)"""

    def __init__(self):
        Runnable.__init__(self)
        self.sign = 1.0 if c["experiment"] == "ucs" else -1.0

    def run(self):
        k = sim.getTimeStep()
        f = 1.0 if c["ramp_steps"] <= 0 else min(float(k) / c["ramp_steps"], 1.0)
        d = self.sign * f * 0.5 * c["speed"] * dt
        sim.moveWallBy("bottom", Vec3(0, d, 0))
        sim.moveWallBy("top", Vec3(0, -d, 0))


mover = PlatenMover()         # keep a reference: ESyS does not own it
sim.addPreTimeStepRunnable(mover)
inc = c["record_every"]
sim.createFieldSaver(WallVectorFieldSaverPrms(
    wallName=["bottom", "top"], fieldName="Force", fileName=P("wall_force.dat"),
    fileFormat="RAW_SERIES", beginTimeStep=0, endTimeStep=n, timeStepIncr=inc))
for tag, name in ((8, "pos_l25.dat"), (16, "pos_l75.dat")):
    sim.createFieldSaver(TaggedParticleVectorFieldSaverPrms(
        fieldName="position", fileName=P(name), fileFormat="SUM", beginTimeStep=0, endTimeStep=n,
        timeStepIncr=inc, tag=tag, mask=-1))
sim.createFieldSaver(InteractionScalarFieldSaverPrms(
    interactionName="bonds", fieldName="count", fileName=P("nbonds.dat"), fileFormat="SUM",
    beginTimeStep=0, endTimeStep=n, timeStepIncr=inc))
t0 = time.time()
sim.run()
json.dump({"steps": n, "dt": dt, "wall_time_s": time.time() - t0, "grid_spacing": grid},
          open(P("run.json"), "w"), indent=1)
