# Vertically printed sandstone cylinder of Barbosa et al. (2019), thesis Table 6.1, tested
# on the SILC lying on its side (axis z) with a 535.25 g ball.
# All sizes of the table (diameter, aspect ratio diameter:length, tests, drop height):
#   5.30 mm  1:0.98  21 tests  25.07 mm    -> length 5.19 mm
#   7.38 mm  1:1.04  26 tests  63.33 mm    -> length 7.68 mm
#  10.18 mm  1:0.98  26 tests 100.00 mm    -> length 9.98 mm   (this file)
#  12.36 mm  1:0.99  16 tests 125.11 mm    -> length 12.24 mm
# (length = diameter x the table's aspect ratio, our reading of "1:x").
# Another size: --set specimen.diameter=7.38mm --set specimen.length=7.68mm
#               --set ball.drop_height=63.33mm
# Material: the case-study beam parameters (base file) with the cohesion of the thesis's
# section 8.3 calibration, Cb = 40 MPa (a 7.3 mm cylinder's measured 0.519 kN fracture
# force), which the thesis used for its size-dependency comparison (Fig. 8.2). Its first
# comparison (chapter 6) used the UCS-derived 37.2 MPa: --set material.cohesion=37.2MPa
base: silc-cylinder-10mm.yaml
name: barbosa-vertical-cylinder

specimen:
  shape: cylinder
  diameter: 10.18 mm
  length: 9.98 mm
  axis: z

material:
  youngs_modulus: 3.35 GPa
  cohesion: 40 MPa

ball:
  mass: 535.25 g
  drop_height: 100 mm
