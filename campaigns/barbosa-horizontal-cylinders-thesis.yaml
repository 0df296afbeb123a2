# Barbosa et al. (2019) horizontally printed sandstone cylinders (thesis Table 6.2), thesis
# form: each specimen size with the drop height it was tested at (zip), 20 DEM
# specimens per size (the experiments had 19 tests per size). Base:
# configs/barbosa-horizontal-cylinder.yaml; length = diameter x the aspect ratio 1:x.
name: barbosa-horizontal-cylinders-thesis
description: DEM vs measured fracture force by size, horizontal cylinders (Figs 6.4, 8.2)
base: ../configs/barbosa-horizontal-cylinder.yaml
zip:
  specimen.diameter: [7.20 mm, 10.01 mm, 12.10 mm]
  specimen.length: [7.27 mm, 11.11 mm, 13.55 mm]
  ball.drop_height: [63.33 mm, 100 mm, 125.11 mm]
repeats: 20
output: results/barbosa-horizontal-cylinders-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
