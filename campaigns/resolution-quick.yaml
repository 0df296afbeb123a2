# Model resolution (thesis section 5.1, Table 5.1), quick form: the three coarsest rungs
# of the ladder, 3 specimens each (9 jobs, a few minutes on a laptop).
# Chapter 5 used the cube of the Appendix II script (10 mm cube, Yb 90 GPa, Cb 200 MPa,
# 10 mm ball from 250 mm); Rmax = resolution x 10 mm and Rmin = Rmax / 4, as in the table.
name: resolution-quick
description: fracture force vs model resolution Rmax/L (Table 5.1), coarse rungs
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null               # radii from the resolution, not the file's 0.04/0.16
  specimen.r_max: null
  specimen.radius_ratio: 4
grid:
  specimen.resolution: [0.128, 0.112, 0.096]
repeats: 3
output: results/resolution-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
