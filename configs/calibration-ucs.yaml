# One virtual uniaxial compression test of the thesis's calibration procedure (chapter
# 3): the Table 3.1 default model, a 10 mm x 20 mm cylinder standing along y, Rmax
# 0.32 mm / Rmin 0.08 mm, platens glued to the spheres within 1.5 mm of each end and
# approaching at 0.25 m/s (reached over 10,000 steps). Direct tension of the same:
#   silcsim simulate configs/calibration-ucs.yaml --out runs/uts --set experiment=tension
# The sweeps of Table 3.2 are campaigns/calibration-thesis.yaml.
name: calibration-ucs
experiment: ucs
specimen: {shape: cylinder, diameter: 10 mm, length: 20 mm, axis: y,
           r_max: 0.32 mm, r_min: 0.08 mm, seed: 0}
material: {youngs_modulus: 75 GPa, poisson_ratio: 0.25, cohesion: 175 MPa,
           tan_angle: 1.0, friction: 0.6}
gravity: 0
platens: {speed: 0.25 m/s, ramp_steps: 10000, bond_distance: 1.5 mm}
run: {duration: 3 ms}               # a cap: the test stops once the specimen has failed
