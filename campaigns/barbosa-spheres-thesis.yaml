# Barbosa et al. (2019) 3D-printed sandstone spheres (thesis Table 6.3), thesis form: each
# diameter with the drop height it was tested at (zip), 20 DEM specimens per size (the
# experiments had 20 tests per size). Base: configs/barbosa-sphere.yaml.
name: barbosa-spheres-thesis
description: DEM vs measured fracture force by size, spheres (Figs 6.4, 8.3)
base: ../configs/barbosa-sphere.yaml
zip:
  specimen.diameter: [5.1 mm, 7.2 mm, 10 mm, 12.2 mm]
  ball.drop_height: [25.07 mm, 63.33 mm, 100 mm, 125.11 mm]
repeats: 20
output: results/barbosa-spheres-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
