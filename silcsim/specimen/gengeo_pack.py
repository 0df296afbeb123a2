"""Pack a box, cylinder or sphere with GenGeo's InsertGenerator3D (Debian python3-gengeo,
the packer of the ESyS tutorial and the thesis's Appendix II) and write its .geo. A
script of its own, run by an interpreter that has gengeo (silcsim.specimen.gengeo runs
it; it imports nothing of silcsim):

    /usr/bin/python3 gengeo_pack.py SHAPE X Y Z RMIN RMAX FAILS OUT.geo [SEED [bonds]]

SHAPE box (edges X Y Z), cylinder (diameter X, length Y, along z) or sphere (diameter X),
centred on the origin; InsertGenerator3D(RMIN, RMAX, insertFails FAILS, maxIterations
1000, tolerance 1e-6); SEED an integer (the C library's rand() is seeded with it and
GenGeo's own seeding is off: the same packing for the same seed) or "random" (the
thesis's seed=True: a new packing each time, the default). Bonds are left to silcsim;
"bonds" adds GenGeo's own (generateBonds, tolerance 1e-5, tag 1) to the file. The
neighbour table's grid: cells of 2.5 RMAX from (-H, -H, -H), H = max(X, Y, Z)/2 + 2 RMAX.
"""
import sys

from gengeo import (
    BoxWithPlanes3D,
    CylinderVol,
    InsertGenerator3D,
    MNTable3D,
    Plane,
    SphereVol,
    Vector3,
)


def volume(shape, a, b, c):
    if shape == "box":
        lo, hi = Vector3(-a / 2, -b / 2, -c / 2), Vector3(a / 2, b / 2, c / 2)
        box = BoxWithPlanes3D(lo, hi)
        for origin, normal in ((lo, (1, 0, 0)), (lo, (0, 1, 0)), (lo, (0, 0, 1)),
                               (hi, (-1, 0, 0)), (hi, (0, -1, 0)), (hi, (0, 0, -1))):
            box.addPlane(Plane(origin, Vector3(*normal)))
        return box
    if shape == "cylinder":
        return CylinderVol(origin=Vector3(0.0, 0.0, -b / 2), axis=Vector3(0.0, 0.0, 1.0),
                           length=b, radius=a / 2)
    if shape == "sphere":
        return SphereVol(Vector3(0.0, 0.0, 0.0), a / 2)
    raise SystemExit(f"unknown shape {shape}")


def main():
    shape = sys.argv[1]
    a, b, c, rmin, rmax = (float(v) for v in sys.argv[2:7])
    fails, out = int(sys.argv[7]), sys.argv[8]
    seed = sys.argv[9] if len(sys.argv) > 9 else "random"
    if seed != "random":
        import ctypes

        ctypes.CDLL(None).srand(int(seed) & 0xFFFFFFFF)   # GenGeo draws from rand()
    h = max(a, b, c) / 2.0 + 2.0 * rmax
    table = MNTable3D(minPoint=Vector3(-h, -h, -h), maxPoint=Vector3(h, h, h),
                      gridSize=2.5 * rmax, numGroups=1)
    gen = InsertGenerator3D(minRadius=rmin, maxRadius=rmax, insertFails=fails,
                            maxIterations=1000, tolerance=1.0e-6,
                            seed=seed == "random")
    gen.generatePacking(volume=volume(shape, a, b, c), ntable=table, groupID=0, tag=1)
    table.renumberParticlesContinuous()
    if len(sys.argv) > 10 and sys.argv[10] == "bonds":
        table.generateBonds(groupID=0, tolerance=1.0e-5, bondID=1)
    table.write(out, 1)


if __name__ == "__main__":
    main()
