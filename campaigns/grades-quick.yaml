# Mineral grade (thesis section 7.2), quick form: weak-phase volume fractions 0, 0.5 and
# 1.0 in the 10 mm case-study cylinder at the coarse resolution 0.128, 3 specimens each.
name: grades-quick
description: fracture force vs weak-phase grade, coarse
base: ../configs/silc-cylinder-10mm.yaml
set:
  specimen.resolution: 0.128
  specimen.phases.grains: 40          # fewer spheres, fewer grains
grid:
  specimen.phases.grade: [0.0, 0.5, 1.0]
repeats: 3
output: results/grades-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
