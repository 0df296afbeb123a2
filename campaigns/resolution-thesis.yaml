# Model resolution (thesis section 5.1, Table 5.1), thesis form: all eight rungs of the
# ladder, 30 specimens each (240 jobs). Rmax/L = 0.032 took ~15 h per run in the thesis
# and 0.016 (~350,000 spheres) about twice that: a cluster campaign
# (`silcsim submit campaigns/resolution-thesis.yaml`).
#   Rmin (mm)  0.32  0.28  0.24  0.20  0.16  0.12  0.08  0.04
#   Rmax (mm)  1.28  1.12  0.96  0.80  0.64  0.48  0.32  0.16
#   spheres    550   900   1500  3000  5500  13000 45000 350000
name: resolution-thesis
description: fracture force vs model resolution Rmax/L (Table 5.1)
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null
  specimen.r_max: null
  specimen.radius_ratio: 4
grid:
  specimen.resolution: [0.128, 0.112, 0.096, 0.080, 0.064, 0.048, 0.032, 0.016]
repeats: 30
output: results/resolution-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 16G, max_parallel: 100}
