# Mineral grade (thesis section 7.2): weak phase (half the Young's modulus and cohesion,
# weak interfaces) at 0, 10, 25, 50, 75 and 100 % by volume in the 10 mm case-study
# cylinder at Rmax/L 0.032, 30 specimens per grade (180 jobs).
name: grades-thesis
description: fracture force and force histories vs grade (Figs 7.14-7.16)
base: ../configs/silc-cylinder-10mm.yaml
set:
  specimen.phases.weak_factor: 0.5
grid:
  specimen.phases.grade: [0.0, 0.1, 0.25, 0.5, 0.75, 1.0]
repeats: 30
output: results/grades-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
