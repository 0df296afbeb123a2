# Horizontally printed sandstone cylinder of Barbosa et al. (2019), thesis Table 6.2,
# tested on the SILC lying on its side (axis z) with a 535.25 g ball.
# All sizes of the table (diameter, aspect ratio diameter:length, tests, drop height):
#   7.20 mm  1:1.01  19 tests  63.33 mm    -> length 7.27 mm
#  10.01 mm  1:1.11  19 tests 100.00 mm    -> length 11.11 mm  (this file)
#  12.10 mm  1:1.12  19 tests 125.11 mm    -> length 13.55 mm
# (length = diameter x the table's aspect ratio, our reading of "1:x").
# Another size: --set specimen.diameter=12.1mm --set specimen.length=13.55mm
#               --set ball.drop_height=125.11mm
# Material: as barbosa-vertical-cylinder.yaml (Yb 3.35 GPa, Cb 40 MPa from the thesis's
# section 8.3 calibration; chapter 6 used 37.2 MPa).
base: silc-cylinder-10mm.yaml
name: barbosa-horizontal-cylinder

specimen:
  shape: cylinder
  diameter: 10.01 mm
  length: 11.11 mm
  axis: z

material:
  youngs_modulus: 3.35 GPa
  cohesion: 40 MPa

ball:
  mass: 535.25 g
  drop_height: 100 mm
