# Tavares's breakage-probability model over size (docs/breakage.md), full form: D = L
# cylinders of seven sizes at the thesis's resolution (Rmax = 0.032 L), 30 specimens
# each = 210 jobs (the thesis's 30 per point).
#   silcsim submit campaigns/tavares-size-thesis.yaml
name: tavares-size-thesis
description: median specific fracture energy E50 vs size (Tavares E50(d)), thesis resolution
base: ../configs/silc-cylinder-10mm.yaml
set:
  output.snapshot_times: []
zip:
  specimen.diameter: [3 mm, 4.5 mm, 6 mm, 8 mm, 10 mm, 15 mm, 20 mm]
  specimen.length: [3 mm, 4.5 mm, 6 mm, 8 mm, 10 mm, 15 mm, 20 mm]
repeats: 30
output: results/tavares-size-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 16G, max_parallel: 100}
