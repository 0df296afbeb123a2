# Barbosa et al. (2019) vertically printed sandstone cylinders (thesis Table 6.1), thesis
# form: each specimen size with the drop height it was tested at (zip), 20 DEM
# specimens per size (the experiments had 16-26 tests per size). Base:
# configs/barbosa-vertical-cylinder.yaml (Yb 3.35 GPa, Cb 40 MPa, 535.25 g ball); length
# = diameter x the table's aspect ratio 1:x.
name: barbosa-vertical-cylinders-thesis
description: DEM vs measured fracture force by size, vertical cylinders (Figs 6.4, 8.2)
base: ../configs/barbosa-vertical-cylinder.yaml
zip:
  specimen.diameter: [5.30 mm, 7.38 mm, 10.18 mm, 12.36 mm]
  specimen.length: [5.19 mm, 7.68 mm, 9.98 mm, 12.24 mm]
  ball.drop_height: [25.07 mm, 63.33 mm, 100 mm, 125.11 mm]
repeats: 20
output: results/barbosa-vertical-cylinders-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
