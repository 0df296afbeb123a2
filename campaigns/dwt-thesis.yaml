# Virtual drop-weight test (docs/breakage.md), full form: the JK test's five energy
# levels at three size fractions scaled to what a small cluster runs (7.5, 10 and 15 mm
# cylinders, lying on the anvil), 10 specimens per cell: 150 jobs. Rmax is a fixed
# 0.3 mm so that t10 is resolved at every size (up to ~50,000 spheres at 15 mm).
#   silcsim expand campaigns/dwt-thesis.yaml     # the cost first
#   silcsim submit campaigns/dwt-thesis.yaml
name: dwt-thesis
description: JK A, b, A*b from drop-weight tests at three sizes
base: ../configs/drop-weight-10mm.yaml
set:
  specimen.r_max: 0.3 mm
  specimen.radius_ratio: 2
grid:
  ball.specific_energy: [0.1 kWh/t, 0.25 kWh/t, 0.4 kWh/t, 1.0 kWh/t, 2.5 kWh/t]
zip:
  specimen.diameter: [7.5 mm, 10 mm, 15 mm]
  specimen.length: [7.5 mm, 10 mm, 15 mm]
repeats: 10
output: results/dwt-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
