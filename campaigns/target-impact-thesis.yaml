# Virtual target-impact test (docs/breakage.md), full form: three sizes, eight speeds,
# 20 specimens per cell (480 jobs) for Vogel & Peukert's fMat and Wm,min with tight
# intervals. Rmax 0.3 mm keeps t10 resolved at every size.
#   silcsim expand campaigns/target-impact-thesis.yaml     # the cost first
#   silcsim submit campaigns/target-impact-thesis.yaml
name: target-impact-thesis
description: Vogel-Peukert fMat, Wm,min and t10 vs impact speed at three sizes
base: ../configs/target-impact-10mm.yaml
set:
  specimen.r_max: 0.3 mm
  specimen.radius_ratio: 2
grid:
  target.speed: [10 m/s, 15 m/s, 20 m/s, 30 m/s, 40 m/s, 50 m/s, 65 m/s, 80 m/s]
zip:
  specimen.diameter: [7.5 mm, 10 mm, 15 mm]
  specimen.length: [7.5 mm, 10 mm, 15 mm]
repeats: 20
output: results/target-impact-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
