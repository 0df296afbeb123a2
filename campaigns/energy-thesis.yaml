# JK drop-weight parameters from virtual impacts (docs/breakage.md), full form: three
# cylinder sizes (D = L) at the thesis's resolution (Rmax = 0.032 L), the free 535 g
# ball from eight heights, 10 specimens each = 240 jobs. A, b and A*b are fitted per size
# class (stats.parquet: jk_*); t10 is resolved for every size at this resolution.
#   silcsim submit campaigns/energy-thesis.yaml
name: energy-thesis
description: t10 vs specific impact energy (JK A, b, A*b) per size, thesis resolution
base: ../configs/silc-cylinder-10mm.yaml
set:
  ball.mode: dynamic
  run.record_every: 5
  output.snapshot_times: []
zip:
  specimen.diameter: [6 mm, 10 mm, 15 mm]
  specimen.length: [6 mm, 10 mm, 15 mm]
grid:
  ball.drop_height: [25 mm, 50 mm, 100 mm, 150 mm, 200 mm, 300 mm, 500 mm, 800 mm]
repeats: 10
output: results/energy-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
