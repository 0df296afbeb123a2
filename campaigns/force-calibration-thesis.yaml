# Thesis Fig 8.1 (section 8.3): fracture force of the 7.3 mm vertically printed reference
# cylinder against the beam cohesion, 10-70 MPa, to read off the Cb whose DEM force
# matches the measured 0.519 kN (the thesis found Cb 40 MPa: 0.496 kN). Thesis form: 20
# specimens per cohesion at Rmax/L 0.032 (the thesis does not state its repeat count
# here; 20 as for Tables 6.1-6.3). `silcsim calibrate match-force` finds the root
# directly; this campaign shows the whole curve.
#   silcsim run campaigns/force-calibration-thesis.yaml
#   silcsim report results/force-calibration-thesis
name: force-calibration-thesis
description: fracture force vs beam cohesion, 7.3 mm reference cylinder (Fig 8.1)
base: ../configs/barbosa-vertical-cylinder.yaml
set:
  specimen.diameter: 7.3 mm
  specimen.length: 7.59 mm           # the 7.38 mm cylinder's aspect ratio
  ball.drop_height: 63.33 mm         # its drop height (Table 6.1)
  specimen.resolution: 0.032
grid:
  material.cohesion: [10 MPa, 20 MPa, 30 MPa, 40 MPa, 50 MPa, 60 MPa, 70 MPa]
repeats: 20
output: results/force-calibration-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 8G, max_parallel: 100}
