# A small campaign that runs end to end in about 30 s on 2 cores (the first run on a
# machine also compiles the engine once, ~1.5-2 min, and says so): the coarse demo
# cylinder (about 550 spheres, configs/demo.yaml) at three beam cohesions and two drop
# heights, 4 specimens (seeds) each = 24 jobs.
#   silcsim run campaigns/demo.yaml            # results in results/demo/
#   silcsim status results/demo
name: demo
description: cohesion x drop height on the coarse demo cylinder
base: ../configs/demo.yaml          # relative to this file
grid:
  material.cohesion: [25 MPa, 37.2 MPa, 50 MPa]
  ball.drop_height: [50 mm, 100 mm]
repeats: 4                          # specimen.seed = 1, 2, 3, 4 (demo.yaml's seed + r)
output: results/demo                # relative to where you run silcsim
slurm: {time: "00:10:00", cpus_per_task: 1, mem: 1G, max_parallel: 24}
