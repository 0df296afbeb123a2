# Calibration grid (thesis chapter 3, Tables 3.1-3.2), quick form: virtual uniaxial
# compression and direct-tension tests of the thesis's 10 mm x 20 mm cylinder with coarse
# spheres (Rmax 1.25 mm) and fast platens (2 m/s), varying the parameters in the two
# pairs the thesis used - beam modulus x beam Poisson's ratio (the moduli) and cohesion x
# tan(friction angle) (the strengths) - each pair at 3 levels around the Table 3.1
# defaults: (9 + 9 points) x 2 tests = 36 jobs.
#   silcsim run campaigns/calibration-quick.yaml
#   silcsim calibrate fit results/calibration-quick
name: calibration-quick
description: macroscopic Y, nu, UCS, UTS vs beam parameters (Figs 3.3-3.11), coarse
base:                                 # inline: the Table 3.1 default model
  name: calibration
  experiment: ucs
  specimen: {shape: cylinder, diameter: 10 mm, length: 20 mm, axis: y,
             r_max: 1.25 mm, seed: 0}
  material: {youngs_modulus: 75 GPa, poisson_ratio: 0.25, cohesion: 175 MPa,
             tan_angle: 1.0, friction: 0.6}
  gravity: 0
  platens: {speed: 2 m/s, ramp_steps: 1000}
  run: {duration: 0.3 ms}
grid:
  - experiment: [ucs, tension]
    material.youngs_modulus: [25 GPa, 75 GPa, 125 GPa]
    material.poisson_ratio: [0.1, 0.5, 0.9]
  - experiment: [ucs, tension]
    material.cohesion: [25 MPa, 175 MPa, 325 MPa]
    material.tan_angle: [0.1, 1.1, 2.1]
repeats: 1
output: results/calibration-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
