# Calibration grid (thesis chapter 3, Tables 3.1-3.2): virtual uniaxial compression and
# direct-tension tests of a 10 mm x 20 mm cylinder (Rmin 0.08, Rmax 0.32 mm, platens at
# 0.25 m/s), varying the parameters in the pairs the thesis used, the others at the
# Table 3.1 defaults:
#   Yb 25-125 GPa (5 levels) x nu_b 0.1-0.9 (5 levels)        -> Yc, Yt  (Eqs 3.1-3.2)
#   Cb 25-325 MPa (7 levels) x tan(theta) 0.1-2.1 (5 levels)  -> UCS, UTS (Eqs 3.3-3.4)
# (25 + 35 points) x 2 tests = 120 jobs.
name: calibration-thesis
description: macroscopic Y, nu, UCS, UTS vs beam parameters (Table 3.2, Figs 3.3-3.11)
base:                                 # inline: the Table 3.1 default model
  name: calibration
  experiment: ucs
  specimen: {shape: cylinder, diameter: 10 mm, length: 20 mm, axis: y,
             r_max: 0.32 mm, r_min: 0.08 mm, seed: 0}
  material: {youngs_modulus: 75 GPa, poisson_ratio: 0.25, cohesion: 175 MPa,
             tan_angle: 1.0, friction: 0.6}
  gravity: 0
  platens: {speed: 0.25 m/s}
  run: {duration: 3 ms}               # a cap: the test stops once the specimen has failed
grid:
  - experiment: [ucs, tension]
    material.youngs_modulus: [25 GPa, 50 GPa, 75 GPa, 100 GPa, 125 GPa]
    material.poisson_ratio: [0.1, 0.3, 0.5, 0.7, 0.9]
  - experiment: [ucs, tension]
    material.cohesion: [25 MPa, 75 MPa, 125 MPa, 175 MPa, 225 MPa, 275 MPa, 325 MPa]
    material.tan_angle: [0.1, 0.6, 1.1, 1.6, 2.1]
repeats: 1
output: results/calibration-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 120}
