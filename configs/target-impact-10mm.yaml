# A virtual target-impact (rotary breakage) test (docs/breakage.md): the demo's 10 mm rock
# cylinder thrown at 20 m/s against a rigid steel plate, as a rotor throws particles at
# the target ring of a JK rotary breakage tester. The run ends when the fragments have
# left the plate and bonds no longer break.
#   silcsim simulate configs/target-impact-10mm.yaml --out runs/target
# A speed sweep with the Vogel-Peukert fit: campaigns/target-impact-quick.yaml.
name: target-impact-10mm
experiment: target_impact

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

target:
  speed: 20 m/s
  spin: 0 1/s

anvil:
  stiffness_factor: 0.5
  friction: 0.6

run:
  stop: adaptive
  record_every: 5
