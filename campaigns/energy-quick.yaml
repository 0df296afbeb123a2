# JK drop-weight parameters from virtual impacts (docs/breakage.md), quick form: the 10 mm
# cylinder struck by the free (dynamic) 535 g ball from six heights, 2 specimens each =
# 12 jobs, a few minutes on 2 cores. Rmax 0.45 mm keeps t10 resolved (its sieve, a tenth
# of the intact specimen's equivalent diameter ~9.6 mm, is above the largest sphere
# diameter); finer sieves (t25 ... t75) are flagged unresolved at this resolution.
#   silcsim run campaigns/energy-quick.yaml && silcsim report results/energy-quick
name: energy-quick
description: t10 vs specific impact energy (JK A, b) for the 10 mm cylinder, coarse
base: ../configs/silc-cylinder-10mm.yaml
set:
  specimen.r_max: 0.45 mm
  specimen.radius_ratio: 2
  ball.mode: dynamic                # a kinematic ball has no energy limit
  run.record_every: 5
  output.snapshot_times: []
grid:
  ball.drop_height: [25 mm, 50 mm, 100 mm, 200 mm, 400 mm, 800 mm]
repeats: 2
output: results/energy-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
