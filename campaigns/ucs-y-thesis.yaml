# UCS x Young's modulus (thesis section 5.3), thesis form: 10 specimens for each of 35
# (UCS, Y) combinations = 350 runs at Rmax/L 0.032, as in the thesis. The thesis does
# not list its levels; these are the beam-modulus (5) and cohesion (7) levels of its
# calibration grid (Table 3.2), which give exactly its 35 combinations.
name: ucs-y-thesis
description: fracture force, stiffness and specific energy vs UCS and Y (Figs 5.8-5.17)
base: ../configs/appendix-cube.yaml
set:
  specimen.r_min: null
  specimen.r_max: null
  specimen.radius_ratio: 4
  specimen.resolution: 0.032
grid:
  material.youngs_modulus: [25 GPa, 50 GPa, 75 GPa, 100 GPa, 125 GPa]
  material.cohesion: [25 MPa, 75 MPa, 125 MPa, 175 MPa, 225 MPa, 275 MPa, 325 MPa]
repeats: 10
output: results/ucs-y-thesis
slurm: {time: auto, cpus_per_task: 4, mem: 16G, max_parallel: 100}
