# UCS x Young's modulus (thesis section 5.3), quick form: 3 beam cohesions x 2 beam
# moduli at the coarse resolution 0.128, 2 specimens each (12 jobs).
# The macroscopic UCS and Y follow from the beam cohesion and modulus (chapter 3's
# calibration); until campaigns can give macroscopic targets, the beam values are swept.
name: ucs-y-quick
description: fracture force vs beam cohesion (UCS) and beam modulus (Y), coarse
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null
  specimen.r_max: null
  specimen.radius_ratio: 4
  specimen.resolution: 0.128
grid:
  material.youngs_modulus: [50 GPa, 100 GPa]
  material.cohesion: [75 MPa, 175 MPa, 275 MPa]
repeats: 2
output: results/ucs-y-quick
slurm: {time: "00:30:00", cpus_per_task: 1, mem: 2G}
