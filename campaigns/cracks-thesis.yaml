# Pre-existing cracks (thesis section 7.1, Table 7.1): 0, 30, 90, 180 and 300 square
# cracks of 1.0-1.8 mm (damage 0, 2, 4, 7, 11 %) in the 10 mm case-study cylinder at
# Rmax/L 0.032, 30 specimens per level (150 jobs).
name: cracks-thesis
description: fracture force, NFSA and fragments vs crack count (Figs 7.2-7.10)
base: ../configs/silc-cylinder-10mm.yaml
grid:
  specimen.cracks.count: [0, 30, 90, 180, 300]
repeats: 30
output: results/cracks-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
