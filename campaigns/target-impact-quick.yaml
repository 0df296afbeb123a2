# Virtual target-impact (rotary breakage) test (docs/breakage.md), quick form: 7.5 mm
# and 10 mm cylinders thrown at a steel plate at nine speeds (most of them across the
# speeds at which they start to break), 4 specimens each: 72 jobs,
# ~8 minutes on 2 cores. The report fits Vogel & Peukert's breakage probability
# S = 1 - exp(-fMat x (W - Wmin)) per size and the JK t10 curve.
#   silcsim run campaigns/target-impact-quick.yaml && silcsim report results/target-impact-quick
name: target-impact-quick
description: breakage probability and t10 vs impact speed (Vogel-Peukert fMat, Wm,min)
base: ../configs/target-impact-10mm.yaml
set:
  specimen.r_max: 0.45 mm
  specimen.radius_ratio: 2
grid:
  target.speed: [8 m/s, 9 m/s, 10 m/s, 11 m/s, 12 m/s, 14 m/s, 20 m/s, 30 m/s, 50 m/s]
zip:
  specimen.diameter: [7.5 mm, 10 mm]
  specimen.length: [7.5 mm, 10 mm]
repeats: 4
output: results/target-impact-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
