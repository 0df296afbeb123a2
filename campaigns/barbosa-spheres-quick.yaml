# Barbosa et al. (2019) 3D-printed sandstone spheres (thesis Table 6.3), quick form: each
# diameter with the drop height it was tested at (zip), 2 DEM specimens per size (the
# experiments had 20 tests per size). Base: configs/barbosa-sphere.yaml.
name: barbosa-spheres-quick
description: DEM vs measured fracture force by size, spheres (Figs 6.4, 8.3), coarse
base: ../configs/barbosa-sphere.yaml
set:
  specimen.resolution: 0.128
zip:
  specimen.diameter: [5.1 mm, 7.2 mm, 10 mm, 12.2 mm]
  ball.drop_height: [25.07 mm, 63.33 mm, 100 mm, 125.11 mm]
repeats: 2
output: results/barbosa-spheres-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
