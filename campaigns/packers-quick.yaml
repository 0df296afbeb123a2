# Packer comparison (docs/reproduction.md, 'Packings'): the chapter-5 cube of
# configs/appendix-cube.yaml at the two coarsest rungs of Table 5.1, packed by silcsim's
# own packer and by GenGeo's InsertGenerator3D (the thesis's packer; needs
# python3-gengeo), 8 specimens each: 32 SILC tests, ~10 minutes on 2 cores.
#   silcsim run campaigns/packers-quick.yaml
#   silcsim report results/packers-quick
name: packers-quick
description: SILC fracture force and stiffness on silcsim's and GenGeo's packings
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null               # radii from the resolution, as in resolution-quick
  specimen.r_max: null
  specimen.radius_ratio: 4
grid:
  specimen.packer: [silcsim, gengeo]
  specimen.resolution: [0.128, 0.096]
repeats: 8
output: results/packers-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
