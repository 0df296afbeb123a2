# Packer comparison for the calibration (docs/calibration.md): the virtual UCS test of
# the Table 3.1 default model (configs/calibration-ucs.yaml, 10 mm x 20 mm cylinder) at
# Rmax 0.64 mm (~10,400 spheres) with platens at 1 m/s, packed by silcsim and by GenGeo
# (needs python3-gengeo), 8 specimens each: macroscopic Young's modulus and UCS on both
# packings (16 jobs, ~20 minutes on 2 cores).
#   silcsim run campaigns/packers-ucs-quick.yaml
#   silcsim report results/packers-ucs-quick
name: packers-ucs-quick
description: macroscopic Y and UCS on silcsim's and GenGeo's packings
base: ../configs/calibration-ucs.yaml
set:
  specimen.r_max: 0.64 mm
  specimen.r_min: 0.16 mm
  platens: {speed: 1 m/s, ramp_steps: 2000}
grid:
  specimen.packer: [silcsim, gengeo]
repeats: 8
output: results/packers-ucs-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
