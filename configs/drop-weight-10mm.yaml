# A virtual drop-weight test (docs/breakage.md): the demo's 10 mm rock cylinder lying on
# its side on a rigid steel anvil, struck by the 535 g steel ball as a free weight with
# the JK test's specific energy Ecs = 1 kWh/t (the weight's energy at impact per unit
# specimen mass). The run ends when the spheres (and the weight) are quiet.
#   silcsim simulate configs/drop-weight-10mm.yaml --out runs/dwt
# The JK energy levels and sizes: campaigns/dwt-quick.yaml.
name: drop-weight-10mm
experiment: drop_weight

specimen:
  shape: cylinder
  diameter: 10 mm
  length: 10 mm
  axis: z
  resolution: 0.128
  seed: 1

material:
  youngs_modulus: 3.35 GPa
  poisson_ratio: 0.25
  cohesion: 37.2 MPa
  tan_angle: 1.0
  friction: 0.6
  density: 1600 kg/m^3

ball:
  mode: dynamic
  radius: 25.4 mm
  mass: 535.25 g
  specific_energy: 1 kWh/t

anvil:
  stiffness_factor: 0.5        # the spheres' own contact law against the steel plate
  friction: 0.6

run:
  stop: adaptive
  record_every: 5
