# Virtual drop-weight test (docs/breakage.md), quick form: the 10 mm cylinder of
# configs/drop-weight-10mm.yaml on the anvil, struck by the 535 g ball as a free weight
# at the JK test's energy levels, 2 specimens each: 8 jobs, ~8 minutes on 2 cores.
# Rmax 0.45 mm / Rmin 0.225 mm keep t10 resolved (its sieve, a tenth of the specimen's
# equivalent diameter, is above the largest sphere diameter), as in energy-quick.
#   silcsim run campaigns/dwt-quick.yaml && silcsim report results/dwt-quick
name: dwt-quick
description: t10 vs Ecs on the anvil (JK A, b, A*b) for the 10 mm cylinder
base: ../configs/drop-weight-10mm.yaml
set:
  specimen.r_max: 0.45 mm
  specimen.radius_ratio: 2
grid:
  ball.specific_energy: [0.1 kWh/t, 0.25 kWh/t, 1.0 kWh/t, 2.5 kWh/t]
repeats: 2
output: results/dwt-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
