# Tavares's breakage-probability model over size (docs/breakage.md), quick form: the
# specific fracture energy of D = L cylinders of five sizes at one coarse sphere size
# (Rmax 0.45 mm), 3 specimens each = 15 jobs. Per size the log-normal E50 and sigma;
# over sizes E50(d) = Einf (1 + (d0/d)^phi) (stats.parquet: tavares_*).
#   silcsim run campaigns/tavares-size-quick.yaml && silcsim report results/tavares-size-quick
name: tavares-size-quick
description: median specific fracture energy E50 vs size (Tavares E50(d)), coarse
base: ../configs/silc-cylinder-10mm.yaml
set:
  specimen.r_max: 0.45 mm
  specimen.radius_ratio: 2
  run.record_every: 5
  output.snapshot_times: []
zip:
  specimen.diameter: [4 mm, 6 mm, 8 mm, 10 mm, 12.5 mm]
  specimen.length: [4 mm, 6 mm, 8 mm, 10 mm, 12.5 mm]
repeats: 3
output: results/tavares-size-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
