# Specimen size (thesis section 5.2), thesis form: cubes of 2-10 mm at Rmax/L 0.032,
# 30 specimens per length (150 jobs, ~15 h each on one core in the thesis).
name: size-thesis
description: fracture force and stiffness vs specimen length (Figs 5.5-5.7)
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null
  specimen.r_max: null
  specimen.radius_ratio: 4
  specimen.resolution: 0.032
grid:
  specimen.size: [2 mm, 4 mm, 6 mm, 8 mm, 10 mm]
repeats: 30
output: results/size-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
