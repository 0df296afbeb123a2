# 3D-printed sandstone sphere of Barbosa et al. (2019), thesis Table 6.3, with a 535.25 g
# ball. All sizes of the table (diameter, tests, drop height):
#   5.1 mm  20 tests  25.07 mm
#   7.2 mm  20 tests  63.33 mm
#  10.0 mm  20 tests 100.00 mm    (this file)
#  12.2 mm  20 tests 125.11 mm
# Another size: --set specimen.diameter=5.1mm --set ball.drop_height=25.07mm
# Material: as barbosa-vertical-cylinder.yaml (Yb 3.35 GPa, Cb 40 MPa from the thesis's
# section 8.3 calibration; chapter 6 used 37.2 MPa).
base: silc-cylinder-10mm.yaml
name: barbosa-sphere

specimen:
  shape: sphere
  diameter: 10 mm

material:
  youngs_modulus: 3.35 GPa
  cohesion: 40 MPa

ball:
  mass: 535.25 g
  drop_height: 100 mm
