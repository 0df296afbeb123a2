# A quick demonstration: the case-study cylinder (10 mm x 10 mm on its side, 25.4 mm ball
# from 100 mm) at the coarsest resolution of the thesis's ladder, Rmax/L 0.128 (about 550
# spheres): it runs in seconds. Copy it as a starting point for your own configs; every
# key is described in docs/config.md.
#   silcsim simulate configs/demo.yaml --out runs/demo-1
name: demo
experiment: silc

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
  mode: kinematic
  radius: 25.4 mm
  drop_height: 100 mm

run:
  stop: adaptive               # stop once the fracture is over (the force has collapsed);
                               # capped by the ball's travel through the specimen
  record_every: 5

output:
  # stored states for the report's 3D stress pictures (fragments and broken-bond
  # locations come from every run's final state)
  snapshot_times: [0.05 ms, 0.15 ms, 0.25 ms, 0.35 ms]
  vtk_times: []
