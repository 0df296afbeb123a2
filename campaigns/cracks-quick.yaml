# Pre-existing cracks (thesis section 7.1, Table 7.1), quick form: the 10 mm case-study
# cylinder at the coarse resolution 0.128 with 0, 30 and 90 cracks, 3 specimens each.
# (At this resolution a crack cuts a large share of the few bonds: a trend check only.)
name: cracks-quick
description: fracture force vs pre-existing crack count, coarse
base: ../configs/silc-cylinder-10mm.yaml
set:
  specimen.resolution: 0.128
grid:
  specimen.cracks.count: [0, 30, 90]
repeats: 3
output: results/cracks-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
