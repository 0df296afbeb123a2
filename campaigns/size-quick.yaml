# Specimen size (thesis section 5.2), quick form: cubes of 2, 6 and 10 mm at the coarse
# resolution Rmax/L 0.128 (the same number of spheres in each), 3 specimens each.
# Material and ball as in chapter 5 (configs/appendix-cube.yaml).
name: size-quick
description: fracture force and stiffness vs specimen length, coarse
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null
  specimen.r_max: null
  specimen.radius_ratio: 4
  specimen.resolution: 0.128
grid:
  specimen.size: [2 mm, 6 mm, 10 mm]      # one value: a cube of that edge
repeats: 3
output: results/size-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
